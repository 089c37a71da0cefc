"""The workflow configuration: loading, schema validation with one-line errors, sweeps.

The schema is ``workflow/schemas/config.schema.yaml``; config/README.md documents every key.
A scenario's defaults and their merging are `pierpath.app.settings.scenario_settings`.
"""

from __future__ import annotations

import copy
from pathlib import Path

import yaml

from pierpath.app.settings import (
    ROOT,
    STATIC_ALGORITHMS,
    TOUR_STRATEGIES,
    crosscheck_settings,
    scenario_settings,
)
from pierpath.ground.errors import UserError

SCHEMA_PATH = ROOT / "workflow" / "schemas" / "config.schema.yaml"


def load_config(path) -> dict:
    """Read a YAML config file; UserError if it is missing or not YAML."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such config file")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark else ""
        raise UserError(f"{path}:{where} not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(data, dict):
        raise UserError(f"{path}: the config must be a mapping with a 'scenarios' key")
    return data


def _where(path) -> str:
    return ".".join(str(p) for p in path) or "(top level)"


def _schema_message(error) -> str:
    """One line for a jsonschema error: the key's path and what is allowed."""
    where = _where(error.absolute_path)
    if error.validator == "additionalProperties":
        allowed = sorted(error.schema.get("properties", {}))
        extra = sorted(set(error.instance) - set(allowed))
        hint = f" (allowed: {', '.join(allowed)})" if allowed else ""
        return f"{where}: unknown key {', '.join(repr(e) for e in extra)}{hint}"
    if error.validator == "enum":
        return (f"{where}: {error.instance!r} is not one of "
                f"{', '.join(repr(v) for v in error.validator_value)}")
    return f"{where}: {error.message}"


def validate_config(config: dict, source: str = "config") -> dict:
    """Check `config` against the schema and the cross-key rules; UserError naming the key."""
    import jsonschema

    schema = yaml.safe_load(SCHEMA_PATH.read_text(encoding="utf-8"))
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(config), key=lambda e: list(e.absolute_path))
    if errors:
        best = jsonschema.exceptions.best_match(errors)
        raise UserError(f"{source}: {_schema_message(best)}")
    expanded = expand_sweeps(config, source)
    for name in expanded["scenarios"]:
        settings = scenario_settings(expanded, name)
        _check_scenario(name, settings, source)
    for name in crosscheck_settings(config)["scenarios"]:
        if "flow" not in config["scenarios"].get(name, {}):
            raise UserError(f"{source}: crosscheck.scenarios: {name!r} is not a flow scenario "
                            f"of this config")
    if config.get("sweeps"):
        errors = list(validator.iter_errors(expanded))
        if errors:
            best = jsonschema.exceptions.best_match(errors)
            raise UserError(f"{source}: {_schema_message(best)}")
    return config


def _check_scenario(name: str, s: dict, source: str) -> None:
    where = f"{source}: scenarios.{name}"
    has_map, has_flow = "map" in s, "flow" in s
    if has_map == has_flow:
        raise UserError(f"{where}: give exactly one of 'map' (a static grid map) or 'flow' "
                        f"(with 'gridmap')")
    if has_flow and "gridmap" not in s:
        raise UserError(f"{where}: a flow scenario needs a 'gridmap' block (window, n)")
    if has_map and not (ROOT / s["map"]).is_file() and not Path(s["map"]).is_file():
        raise UserError(f"{where}.map: no such file {s['map']!r}")
    if "targets" in s:
        if "start" in s or "goal" in s:
            raise UserError(f"{where}: give either 'targets' (multi-target, the first is the "
                            f"start) or 'start' and 'goal'")
    elif not ("start" in s and "goal" in s):
        raise UserError(f"{where}: needs 'start' and 'goal' (or 'targets')")
    flow = s["flow"] if has_flow else {"source": None, "layout": None}
    if flow["source"] == "export" and "path" not in flow:
        raise UserError(f"{where}.flow: source 'export' needs 'path' (the exported file)")
    if (flow["layout"] == "custom" and flow["source"] != "export"
            and not ("piers" in flow and "domain" in flow)):
        raise UserError(f"{where}.flow: layout 'custom' needs 'domain' [length, width] and "
                        f"'piers' [[x, y, D], …]")
    known = TOUR_STRATEGIES if "targets" in s else STATIC_ALGORITHMS
    for algorithm in s["algorithms"]:
        if algorithm not in known:
            raise UserError(f"{where}.algorithms: unknown planner {algorithm!r} "
                            f"(known: {', '.join(known)})")


INTEGER_PARAMETERS = ("trials", "gridmap.n")


def sweep_scenarios(config: dict, source: str = "config") -> dict[str, list[tuple[float, str]]]:
    """Each sweep's points: [(value, derived scenario name), …], names '<sweep>-<k>'."""
    out = {}
    for sweep, spec in (config.get("sweeps") or {}).items():
        where = f"{source}: sweeps.{sweep}"
        if spec["scenario"] not in config["scenarios"]:
            raise UserError(f"{where}.scenario: unknown scenario {spec['scenario']!r} "
                            f"(configured: {', '.join(config['scenarios'])})")
        if spec["parameter"] in INTEGER_PARAMETERS and any(
                v != int(v) for v in spec["values"]):
            raise UserError(f"{where}.values: {spec['parameter']} takes whole numbers")
        out[sweep] = [(value, f"{sweep}-{k}") for k, value in enumerate(spec["values"])]
    return out


def expand_sweeps(config: dict, source: str = "config") -> dict:
    """A copy of `config` with one scenario per sweep point (the swept key set, no table)."""
    config = copy.deepcopy(config)
    for sweep, points in sweep_scenarios(config, source).items():
        spec = config["sweeps"][sweep]
        for value, name in points:
            if name in config["scenarios"]:
                raise UserError(f"{source}: sweeps.{sweep}: its scenario name {name!r} is "
                                f"taken; rename the sweep")
            derived = copy.deepcopy(config["scenarios"][spec["scenario"]])
            derived.pop("table", None)
            derived["title"] = f"{derived.get('title', spec['scenario'])}, " \
                               f"{spec['parameter']} = {value:g}"
            *parents, key = spec["parameter"].split(".")
            target = derived
            for parent in parents:
                if parent not in target:
                    raise UserError(f"{source}: sweeps.{sweep}.parameter: scenario "
                                    f"{spec['scenario']!r} has no '{parent}' block")
                target = target[parent]
            target[key] = int(value) if spec["parameter"] in INTEGER_PARAMETERS else value
            config["scenarios"][name] = derived
    return config
