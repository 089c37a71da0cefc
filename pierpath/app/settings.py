"""A scenario's settings: the one owner of their defaults, and their translation into the
libraries' objects (the pier domain, the wake, the export's piers, the GA parameters, the
weights, the exact references it reports).

The config is validated against ``workflow/schemas/config.schema.yaml`` (types and bounds);
`scenario_settings` then fills every default below exactly once, so the stages, the workflow
rules and the CLI read keys without defaults of their own (config/README.md says why).
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

from cfd import geometry
from pierpath.ground.errors import UserError
from planning import gridgraph, registry
from planning.algorithms import GAParams
from planning.checks import DEFAULT_WEIGHTS

ROOT = Path(__file__).resolve().parents[2]

STATIC_ALGORITHMS = registry.names("ga")
TOUR_STRATEGIES = registry.names("tour")

#: The GA family's parameters: the library's own defaults (the paper's section 4.1.1).
GA_DEFAULTS = {f.name: f.default for f in dataclasses.fields(GAParams)}

#: A scenario's defaults, beneath the config's `defaults` block and the scenario's own keys.
#: None means "not set" where the library derives the value (e.g. `vmax`: no flow rule).
SCENARIO_DEFAULTS = {
    "trials": 10,                # independent runs per planner (the paper: 10)
    "ga": GA_DEFAULTS,
    "weights": dict(zip(("length", "smoothness"), DEFAULT_WEIGHTS, strict=True)),  # Eq. 5
    "threshold_deg": 90.0,       # the flow rule's angle
    "clearance": gridgraph.DEFAULT_CLEARANCE,   # diagonal moves: no squeeze between obstacles
    "rule": gridgraph.DEFAULT_RULE,             # flow rule of the flow-aware planners: paper
    "vmax": None,
    "table": None,
}
#: Keys whose mapping merges key by key over the layer beneath.
MERGED_KEYS = ("ga", "weights")

#: A `flow` block's defaults, whatever its source. `height` None: 2D, or Z = 5D with the
#: inverse-c profile; `near_size`, `near_radius` None: D/20 and 3D (cfd.mesh).
FLOW_DEFAULTS = {
    "diameter": geometry.PAPER_D,
    "inlet_speed": 1.2,          # m/s, the paper's (Re = 2.39e6)
    "height": None,
    "layers": None,
    "profile": "uniform",
    "mesh_size": 1.0,
    "near_size": None,
    "near_radius": None,
    "wake": {},                  # builtin: the calibrated wake, nothing overridden
    "format": "auto",            # export: detected from the content
    "turbulence": "kOmegaSST",   # openfoam
    "iterations": 2000,
    "average_last": 200,
    "threads": 1,
}
#: `flow.layout` by source: a solver needs a domain (the paper's tandem piers by default);
#: an export without a layout takes its piers from `flow.piers` or from nothing.
LAYOUT_DEFAULTS = {"builtin": "tandem", "openfoam": "tandem", "export": None}

#: A `gridmap` block's defaults; `near` None: D, `k` None: cubic cells (cfd.resample).
GRIDMAP_DEFAULTS = {"m": 1, "inflate": 0.0, "near": None, "k": None}

#: The `crosscheck` block's defaults: OpenFOAM's iterations and the final ones averaged.
CROSSCHECK_DEFAULTS = {"scenarios": [], "iterations": 2000, "average_last": 500}


def scenario_settings(config: dict, name: str) -> dict:
    """The scenario's settings with every default filled in: built-in defaults, then the
    config's `defaults` block, then the scenario's own keys (`ga`, `weights` merge by key)."""
    if name not in config.get("scenarios", {}):
        known = ", ".join(config.get("scenarios", {})) or "none"
        raise UserError(f"unknown scenario {name!r} (configured: {known})")
    merged = copy.deepcopy(SCENARIO_DEFAULTS)
    for layer in (config.get("defaults") or {}, config["scenarios"][name]):
        for key, value in layer.items():
            if key in MERGED_KEYS and isinstance(value, dict):
                merged[key] = {**merged[key], **value}
            else:
                merged[key] = copy.deepcopy(value)
    merged["name"] = name
    merged.setdefault("title", name)
    # planners with their own flow rule (beyond the paper) only where there is one to obey
    merged.setdefault("algorithms", [
        n for n in (TOUR_STRATEGIES if "targets" in merged else STATIC_ALGORITHMS)
        if registry.get(n).rule is None or merged.get("vmax") is not None])
    if isinstance(merged.get("flow"), dict):
        flow = merged["flow"]
        merged["flow"] = {**copy.deepcopy(FLOW_DEFAULTS),
                          "layout": LAYOUT_DEFAULTS.get(flow.get("source")), **flow}
    if isinstance(merged.get("gridmap"), dict):
        merged["gridmap"] = {**GRIDMAP_DEFAULTS, **merged["gridmap"]}
    return merged


def crosscheck_settings(config: dict) -> dict:
    """The config's `crosscheck` block with its defaults filled in."""
    return {**copy.deepcopy(CROSSCHECK_DEFAULTS), **(config.get("crosscheck") or {})}


def resolve(path: str) -> Path:
    """A config path: absolute, relative to the working directory, or to the repository."""
    p = Path(path)
    return p if p.is_absolute() or p.exists() else ROOT / p


def domain_of(settings: dict):
    """The scenario's pier domain (cfd.geometry.Domain) from its `flow` block."""
    flow = settings["flow"]
    d, inlet, height, layout = flow["diameter"], flow["inlet_speed"], flow["height"], flow["layout"]
    if flow["profile"] == "inverse-c" and height is None:
        height = geometry.PAPER_Z * d
    if layout == "custom":
        dims = flow["domain"]
        return geometry.custom_piers(dims[0], dims[1], flow["piers"], inlet_speed=inlet,
                                     height=dims[2] if len(dims) > 2 else height)
    return geometry.LAYOUTS[layout](d=d, inlet_speed=inlet, height=height)


def wake_of(settings: dict):
    """The builtin solver's wake: the calibrated constants with the config's `flow.wake`
    merged over them; None when `flow.wake` is null (potential flow only)."""
    from cfd.builtin import CALIBRATED_WAKE

    wake_cfg = settings["flow"]["wake"]
    return None if wake_cfg is None else dataclasses.replace(CALIBRATED_WAKE, **wake_cfg)


def export_piers(settings: dict):
    """The piers to inflate for a user's export, which carries none: `flow.piers` or the piers
    of `flow.layout`; None (the flow's own record) for the other sources or when neither is set."""
    flow = settings.get("flow")
    if flow is None or flow["source"] != "export":
        return None
    if "piers" in flow:
        return [tuple(p) for p in flow["piers"]]
    if flow["layout"] not in (None, "custom"):
        return _layout_piers(settings)
    return None


def _layout_piers(settings: dict) -> list[tuple]:
    return [(p.x, p.y, p.d) for p in domain_of(settings).piers]


def gridmap_piers(settings: dict):
    """The piers the grid-map stage will make obstacles of, as (x, y, d): the layout's for the
    builtin and OpenFOAM flows, `export_piers` for an export; None when only the exported file
    knows them (or the scenario has a static map)."""
    flow = settings.get("flow")
    if flow is None:
        return None
    if flow["source"] == "export":
        return export_piers(settings)
    return _layout_piers(settings)


def ga_params(settings: dict) -> GAParams:
    """The scenario's GA parameters (planning.algorithms.GAParams), checked."""
    return GAParams.from_mapping(settings["ga"], source=f"scenarios.{settings['name']}.ga")


def weights_of(settings: dict) -> tuple[float, float]:
    """(ω1, ω2) of Eq. 5."""
    w = settings["weights"]
    return (float(w["length"]), float(w["smoothness"]))


def exact_algorithms(settings: dict) -> list[str]:
    """The exact references a scenario reports."""
    return registry.exact_references("targets" in settings, settings["vmax"])
