"""A scenario's settings turned into the libraries' objects: the pier domain, the wake, the
export's piers, the GA parameters, the weights, the exact references it reports."""

from __future__ import annotations

from pathlib import Path

from pierpath.app.config import ROOT


def resolve(path: str) -> Path:
    """A config path: absolute, relative to the working directory, or to the repository."""
    p = Path(path)
    return p if p.is_absolute() or p.exists() else ROOT / p


def domain_of(settings: dict):
    """The scenario's pier domain (cfd.geometry.Domain) from its `flow` block."""
    from cfd import geometry

    flow = settings.get("flow", {})
    d = flow.get("diameter", geometry.PAPER_D)
    inlet = flow.get("inlet_speed", 1.2)
    height = flow.get("height")
    if flow.get("profile") == "inverse-c" and height is None:
        height = geometry.PAPER_Z * d
    layout = flow.get("layout", "tandem")
    if layout == "custom":
        dims = flow["domain"]
        return geometry.custom_piers(dims[0], dims[1], flow["piers"], inlet_speed=inlet,
                                     height=dims[2] if len(dims) > 2 else height)
    return geometry.LAYOUTS[layout](d=d, inlet_speed=inlet, height=height)


def wake_of(settings: dict):
    """The builtin solver's wake: the calibrated constants with the config's `flow.wake`
    merged over them; None when `flow.wake` is null (potential flow only)."""
    import dataclasses

    from cfd.builtin import CALIBRATED_WAKE

    wake_cfg = settings["flow"].get("wake", {})
    return None if wake_cfg is None else dataclasses.replace(CALIBRATED_WAKE, **wake_cfg)


def export_piers(settings: dict):
    """The piers to inflate for a user's export, which carries none: `flow.piers` or the piers
    of `flow.layout`; None (the flow's own record) for the other sources or when neither is set."""
    flow = settings.get("flow", {})
    if flow.get("source") != "export":
        return None
    if "piers" in flow:
        return [tuple(p) for p in flow["piers"]]
    if "layout" in flow and flow["layout"] != "custom":
        return [(p.x, p.y, p.d) for p in domain_of(settings).piers]
    return None


def ga_params(settings: dict):
    from planning.algorithms import GAParams

    return GAParams.from_mapping(settings["ga"], source=f"scenarios.{settings['name']}.ga")


def weights_of(settings: dict) -> tuple[float, float]:
    w = settings["weights"]
    return (float(w["length"]), float(w["smoothness"]))


def exact_algorithms(settings: dict) -> list[str]:
    """The exact references a scenario reports."""
    if "targets" in settings:
        return ["exact", "exact-time"] if settings.get("vmax") else ["exact"]
    names = ["exact", "exact-fitness"]
    if settings.get("vmax"):
        names.append("exact-time")
    return names
