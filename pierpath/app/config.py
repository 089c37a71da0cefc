"""The workflow configuration: loading, schema validation with one-line errors, sweeps.

The schema is ``workflow/schemas/config.schema.yaml``; config/README.md documents every key.
A scenario's defaults and their merging are `pierpath.app.settings.scenario_settings`.
"""

from __future__ import annotations

import copy
import functools
import math
from pathlib import Path

import yaml

from pierpath.app.settings import (
    LAYOUT_DEFAULTS,
    ROOT,
    STATIC_ALGORITHMS,
    TOUR_STRATEGIES,
    crosscheck_settings,
    domain_of,
    gridmap_piers,
    resolve,
    scenario_settings,
)
from pierpath.ground.errors import UserError
from pierpath.ground.files import not_a_file, why_missing

SCHEMA_PATH = ROOT / "workflow" / "schemas" / "config.schema.yaml"


class _DuplicateKey(yaml.constructor.ConstructorError):
    """A key given twice in one YAML mapping."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping (YAML itself keeps the
    last one silently: a second `goal:` or sweep of the same name would win unseen)."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":    # `<<: *anchor`: keys it brings
                continue                                     # may be overridden, as YAML says
            try:
                key = self.construct_object(key_node, deep=deep)
                hash(key)
            except (TypeError, yaml.YAMLError):              # left to PyYAML's own message
                continue
            if key in seen:
                raise _DuplicateKey(
                    None, None, f"key {key!r} appears twice in one mapping (lines "
                    f"{seen[key] + 1} and {key_node.start_mark.line + 1}): YAML would keep the "
                    f"last silently; give it once", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def check_config_files(paths) -> None:
    """Each config file read as `load_config` reads it (valid YAML, no key twice in one
    mapping): Snakemake loads them with a loader that keeps the last of two equal keys."""
    for path in paths:
        load_config(path)


def load_config(path) -> dict:
    """Read a YAML config file; UserError if it is missing, not YAML, or gives a key twice in
    one mapping."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such config file")
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)
    except _DuplicateKey as exc:
        raise UserError(f"{path}: {exc.problem}") from None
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


_JSON_TYPES = {"integer": int, "number": (int, float), "boolean": bool, "object": dict,
               "array": list, "null": type(None)}


def _type_errors(errors):
    """The schema's 'type' errors, those inside an 'anyOf' (e.g. ``flow.wake``: a mapping or
    null) included."""
    for error in errors:
        if error.validator == "type":
            yield error
        elif error.context:
            yield from _type_errors(error.context)


def _override_value(text: str):
    """The value of an override string: a number as Python reads it (YAML 1.1 would read
    '010' as 8 and '1:30' as 90, so its other number forms are refused), else its YAML value
    (a list, a mapping, true/false, null)."""
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    value = yaml.safe_load(text)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        raise ValueError(f"{text!r}: not a plain number")
    return value


def coerce_overrides(config: dict, validator) -> int:
    """Type the strings of ``snakemake --config`` overrides in place: Snakemake reads
    ``defaults={"trials": 5}`` with YAML's BaseLoader, so 5 arrives as '5'. A string where the
    schema wants another type is replaced by its YAML value when that value has the type; a
    whole float (``trials: 2.0``, or '2.0') where it wants an integer becomes that integer (the
    stages count with it). Returns how many values were typed."""
    typed = 0
    for _ in range(100):                         # nested strings appear once their parent is typed
        fixes = []
        for error in _type_errors(validator.iter_errors(config)):
            if not error.absolute_path:
                continue
            if isinstance(error.instance, float):
                value = error.instance
            elif not isinstance(error.instance, str):
                continue
            else:
                try:
                    value = _override_value(error.instance)
                except (yaml.YAMLError, ValueError):
                    continue
            wanted = error.validator_value
            wanted = [wanted] if isinstance(wanted, str) else wanted
            if isinstance(value, float) and value.is_integer() and "integer" in wanted:
                value = int(value)
            if any(isinstance(value, _JSON_TYPES[w]) and not (
                    w in ("integer", "number") and isinstance(value, bool)) for w in wanted):
                fixes.append((list(error.absolute_path), value))
        if not fixes:
            return typed
        for path, value in fixes:
            target = config
            for key in path[:-1]:
                target = target[key]
            target[path[-1]] = value
            typed += 1
    return typed


def _validator(schema):
    """The schema's validator, whose 'integer' is an int only (jsonschema's also takes 2.0,
    which `range` and the GA then refuse mid-run): `coerce_overrides` types a whole float."""
    import jsonschema

    base = jsonschema.Draft202012Validator
    checker = base.TYPE_CHECKER.redefine(
        "integer", lambda _, value: isinstance(value, int) and not isinstance(value, bool))
    return jsonschema.validators.extend(base, type_checker=checker)(schema)


def _non_finite(value, path=()):
    """The key path and value of the first NaN or infinite number in `value`, else None
    (YAML's .nan passes every bound of the schema: NaN compares false)."""
    if isinstance(value, float) and not math.isfinite(value):
        return path, value
    items = value.items() if isinstance(value, dict) else \
        enumerate(value) if isinstance(value, list) else ()
    for key, item in items:
        found = _non_finite(item, (*path, key))
        if found:
            return found
    return None


#: The folders of results/ and results/_work/ that the workflow's own rules write: a scenario
#: of one of these names would share its folder with them (tests/test_config.py reads the
#: rules to keep this list whole).
RESERVED_NAMES = ("ablation", "crosscheck", "crosscheck_steady", "flows", "logs", "references",
                  "sweeps", "tables")


def validate_config(config: dict, source: str = "config") -> dict:
    """Check `config` against the schema and the cross-key rules; UserError naming the key.
    Strings from ``--config`` overrides are typed first (`coerce_overrides`)."""
    import jsonschema

    schema = yaml.safe_load(SCHEMA_PATH.read_text(encoding="utf-8"))
    validator = _validator(schema)
    coerce_overrides(config, validator)
    errors = sorted(validator.iter_errors(config), key=lambda e: list(e.absolute_path))
    if errors:
        best = jsonschema.exceptions.best_match(errors)
        raise UserError(f"{source}: {_schema_message(best)}")
    found = _non_finite(config)
    if found:
        raise UserError(f"{source}: {_where(found[0])}: {found[1]} is not a finite number")
    for base in ((config.get("ablation") or {}).get("scenarios") or {}):
        if base not in config["scenarios"]:
            raise UserError(f"{source}: ablation.scenarios: unknown scenario {base!r} "
                            f"(configured: {', '.join(config['scenarios'])})")
    expanded = expand_sweeps(config, source)
    try:
        _check_expanded(config, expanded, source)
    except UserError as error:
        raise UserError(_in_sweep_terms(str(error), config)) from None
    return config


def _in_sweep_terms(message: str, config: dict) -> str:
    """A message about a sweep point's derived scenario ('scenarios.<sweep>-<k>') told in the
    words the user wrote: the sweep's value on its scenario."""
    import re

    for sweep, points in sweep_scenarios(config).items():
        spec = config["sweeps"][sweep]
        for k, (value, name) in enumerate(points):
            found = re.search(rf"scenarios\.{re.escape(name)}(?=[.:\s]|$)", message)
            if found:
                here = (f"sweeps.{sweep}.values[{k}] ({spec['parameter']} = {value:g}): "
                        f"scenarios.{spec['scenario']}")
                return message[:found.start()] + here + message[found.end():]
    return message


def _check_expanded(config: dict, expanded: dict, source: str) -> None:
    """The cross-key rules on every scenario, sweep points included (`expand_sweeps`)."""
    import jsonschema

    validator = _validator(yaml.safe_load(SCHEMA_PATH.read_text(encoding="utf-8")))
    for name in ablation_variants(config):
        if name in expanded["scenarios"]:
            raise UserError(f"{source}: scenarios.{name}: the name of one of the ablation's "
                            f"scenarios ('abl-<scenario>-<variant>'); rename the scenario")
    for name in expanded["scenarios"]:
        if name in RESERVED_NAMES:
            raise UserError(f"{source}: scenarios.{name}: the name of one of the workflow's own "
                            f"result folders ({', '.join(RESERVED_NAMES)}); rename the scenario")
        _check_given_keys(f"{source}: scenarios.{name}", expanded["scenarios"][name])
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


#: Upper bounds on a scenario's GA, checked on start (GAParams takes any size; beyond these a
#: job runs for hours or fills the memory): population, iterations, population × iterations.
MAX_POPULATION, MAX_ITERATIONS, MAX_GA_WORK = 100_000, 1_000_000, 100_000_000


def check_ga_size(population, iterations, labels=("ga.population", "ga.iterations",
                                                 "ga: population × iterations")) -> None:
    """UserError when a GA's population, iterations or their product is above the limits
    (`MAX_POPULATION`, `MAX_ITERATIONS`, `MAX_GA_WORK`); `labels` name the three in the
    message (the config's keys, or the CLI's options)."""
    if isinstance(population, int) and population > MAX_POPULATION:
        raise UserError(f"{labels[0]}: {population} is above the limit {MAX_POPULATION}")
    if isinstance(iterations, int) and iterations > MAX_ITERATIONS:
        raise UserError(f"{labels[1]}: {iterations} is above the limit {MAX_ITERATIONS}")
    if isinstance(population, int) and isinstance(iterations, int) and \
            population * iterations > MAX_GA_WORK:
        raise UserError(f"{labels[2]} = {population * iterations:.3g} is above the limit "
                        f"{MAX_GA_WORK:.3g} path evaluations per trial")


def _check_scenario(name: str, s: dict, source: str) -> None:
    where = f"{source}: scenarios.{name}"
    ga = s.get("ga") or {}
    check_ga_size(ga.get("population"), ga.get("iterations"),
                  (f"{where}.ga.population", f"{where}.ga.iterations",
                   f"{where}.ga: population × iterations"))
    has_map, has_flow = "map" in s, "flow" in s
    if has_map == has_flow:
        raise UserError(f"{where}: give exactly one of 'map' (a static grid map) or 'flow' "
                        f"(with 'gridmap')")
    if has_flow and "gridmap" not in s:
        raise UserError(f"{where}: a flow scenario needs a 'gridmap' block (window, n)")
    if has_map:
        problem = not_a_file(resolve(s["map"]), "map file")
        if problem:
            raise UserError(f"{where}.map: {s['map']!r} {problem}")
    if "targets" in s:
        if "start" in s or "goal" in s:
            raise UserError(f"{where}: give either 'targets' (multi-target, the first is the "
                            f"start) or 'start' and 'goal'")
    elif not ("start" in s and "goal" in s):
        raise UserError(f"{where}: needs 'start' and 'goal' (or 'targets')")
    if has_map:
        _check_points_on_map(where, s)
        if s.get("vmax") is not None and not _static_map(resolve(s["map"])).has_flow:
            raise UserError(f"{where}.vmax: the map {s['map']} has no current (u, v) for a "
                            f"vehicle speed to be judged against; drop vmax or give a map "
                            f"with a current")
    flow = s["flow"] if has_flow else {"source": None, "layout": None}
    if flow["source"] == "export" and "path" not in flow:
        raise UserError(f"{where}.flow: source 'export' needs 'path' (the exported file)")
    if flow["source"] == "export" and not resolve(flow["path"]).exists():
        raise UserError(f"{where}.flow.path: {flow['path']!r}: {why_missing(flow['path'])}")
    if (flow["layout"] == "custom" and flow["source"] != "export"
            and not ("piers" in flow and "domain" in flow)):
        raise UserError(f"{where}.flow: layout 'custom' needs 'domain' [length, width] and "
                        f"'piers' [[x, y, D], …]")
    _check_algorithms(where, s)
    if has_flow:
        _check_points_on_flow_grid(where, s)


def _check_given_keys(where: str, raw: dict) -> None:
    """Keys a scenario gives that its kind of task would ignore, refused (they were read as
    if they applied): a grid-map block on a static map, a domain or piers beside a layout
    that has its own, a diameter beside custom piers that carry theirs, two heights."""
    if "map" in raw and "gridmap" in raw:
        raise UserError(f"{where}.gridmap: a static map scenario has no flow to resample; "
                        f"'gridmap' belongs to a 'flow' scenario")
    flow = raw.get("flow") or {}
    export = flow.get("source") == "export"
    layout = flow.get("layout", LAYOUT_DEFAULTS.get(flow.get("source")))
    if layout not in (None, "custom") and not export:   # an export's piers win (export_piers)
        for key in ("domain", "piers"):
            if key in flow:
                raise UserError(f"{where}.flow.{key}: layout {layout!r} has its own; drop "
                                f"'{key}', or give layout 'custom'")
    domain = flow.get("domain") or []
    # a custom layout's piers carry their diameters; D still sets an inverse-C profile's
    # default depth (5 D) when no height is given
    depth_from_d = flow.get("profile") == "inverse-c" and flow.get("height") is None \
        and len(domain) < 3
    if layout == "custom" and not export and "diameter" in flow and not depth_from_d:
        raise UserError(f"{where}.flow.diameter: a custom layout's piers carry their own "
                        f"diameters ([x, y, D] in flow.piers); drop 'diameter'")
    if len(domain) == 3 and flow.get("height") is not None and flow["height"] != domain[2]:
        raise UserError(f"{where}.flow: domain gives the height {domain[2]:g} m and height "
                        f"{flow['height']:g} m: give it once")


def _check_algorithms(where: str, s: dict) -> None:
    """The scenario's planners: known for its kind of task, each once, and those with the
    physics rule of their own only with a vmax to judge it by."""
    from planning import registry

    known = TOUR_STRATEGIES if "targets" in s else STATIC_ALGORITHMS
    for algorithm in s["algorithms"]:
        if algorithm not in known:
            raise UserError(f"{where}.algorithms: unknown planner {algorithm!r} "
                            f"(known: {', '.join(known)})")
        if registry.get(algorithm).rule == "physics" and s.get("vmax") is None:
            raise UserError(f"{where}.algorithms: {algorithm} obeys the physics rule, which "
                            f"needs the vehicle's speed: give vmax, or leave {algorithm} out")
    twice = sorted({a for a in s["algorithms"] if s["algorithms"].count(a) > 1})
    if twice:
        raise UserError(f"{where}.algorithms: {', '.join(twice)} listed more than once")


def _check_points_on_map(where: str, s: dict) -> None:
    """A static scenario's start, goal or targets checked on its map file on start, as the
    planning jobs would check them: inside the grid, free, and not the same cell twice (a
    mistake there is one line before any job runs, and nothing is written)."""
    _check_points(where, s, _static_map(resolve(s["map"])), f"of {s['map']}")


def _check_points_on_flow_grid(where: str, s: dict) -> None:
    """A flow scenario's task points checked on start against the grid of its window and the
    pier cells the grid-map stage will make (`cfd.resample.pier_cells`, which also applies the
    stage's size limit), so a point on a pier or outside the grid is refused before the flow
    is computed (an OpenFOAM run takes minutes). Cells without flow data, the stage's other
    obstacles, are checked once the grid map exists; so are an export's piers when only the
    file records them (its points are checked against the grid alone)."""
    try:
        piers = gridmap_piers(s)
    except UserError as error:                 # the layout's domain and piers, checked
        raise UserError(f"{where}.flow: {error}") from None
    from cfd.resample import pier_cells
    from pierpath.ground.gridmap import GridMap

    g = s["gridmap"]
    flow = s["flow"]
    if flow["source"] != "export":
        _check_window_in_domain(where, g["window"], domain_of(s))
    mask = pier_cells(g["window"], g["n"], piers or [], g["inflate"], g["k"],
                      where=f"{where}.gridmap")
    if piers is None:
        context = "(the grid of gridmap.window; the export's piers are known once it is read)"
    else:
        given = "piers" in flow and (flow["source"] == "export" or flow["layout"] == "custom")
        whose = "flow.piers" if given else f"layout {flow['layout']!r}"
        context = (f"(the grid of gridmap.window, whose obstacles are the piers of {whose} "
                   f"inflated by {g['inflate']:g} m)")
    _check_points(where, s, GridMap(obstacle=mask), context)


def _check_window_in_domain(where: str, window, domain) -> None:
    """The grid-map window of a computed flow of its dimension and overlapping its domain
    (known before the flow is: the stage would refuse it only after the solve; a window
    partly outside is the stage's to judge, its uncovered cells obstacles)."""
    three_d = domain.height is not None
    if (len(window) == 6) != three_d:
        need = ("a 3D window (x0, y0, z0, x1, y1, z1)" if three_d else
                "a 2D window (x0, y0, x1, y1)")
        why = " (flow.height, a 3-value domain or the inverse-c profile)" if three_d else ""
        raise UserError(f"{where}.gridmap.window: the flow is {'3D' if three_d else '2D'}"
                        f"{why}; give {need}")
    sizes = [domain.length, domain.width] + ([domain.height] if three_d else [])
    k = len(sizes)
    for axis, (lo, hi, size) in enumerate(zip(window[:k], window[k:], sizes, strict=True)):
        if hi <= 0 or lo >= size:
            raise UserError(f"{where}.gridmap.window: {'xyz'[axis]} {lo:g}..{hi:g} m lies "
                            f"outside the flow's domain 0..{size:g} m")


def _check_points(where: str, s: dict, gridmap, context: str) -> None:
    """The start and goal, or the targets, of scenario `s`: each inside `gridmap` and free,
    none the same cell as another; `context` follows the problem in the message."""
    points = ([("start", s["start"]), ("goal", s["goal"])] if "targets" not in s else
              [(f"targets[{k}]", t) for k, t in enumerate(s["targets"])])
    seen = {}
    for what, point in points:
        try:
            cell = gridmap.check_cell(point, what)
        except UserError as error:
            raise UserError(f"{where}: {error} {context}") from None
        if cell in seen:
            raise UserError(f"{where}: {seen[cell]} and {what} are the same cell {cell}")
        seen[cell] = what


def _static_map(path: Path):
    """The static map at `path` (`pierpath.ground.gridmap.load_gridmap`), read once per file
    version: sweeps and ablation variants check the same map."""
    stat = path.stat()
    return _load_map(str(path), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=16)
def _load_map(path: str, mtime_ns: int, size: int):
    from pierpath.ground.gridmap import load_gridmap

    return load_gridmap(path)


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
        flow = config["scenarios"][spec["scenario"]].get("flow") or {}
        if spec["parameter"].startswith("flow.") and flow.get("source") == "export":
            raise UserError(f"{where}.parameter: {spec['parameter']} does not change an export's "
                            f"flow (the file is the flow); sweep vmax, trials or gridmap.n")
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
            # common random numbers: every point draws as the swept scenario does
            derived.setdefault("seed_from", spec["scenario"])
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


def flow_case_name(flow: dict) -> str:
    """The name of the flow case computed from a scenario's (defaulted) `flow` block:
    ``<layout>-<source>-<first 10 hex digits of the SHA-256 of its sorted JSON>``."""
    import hashlib
    import json

    digest = hashlib.sha256(json.dumps(flow, sort_keys=True, default=str).encode()).hexdigest()
    return f"{flow.get('layout') or 'custom'}-{flow['source']}-{digest[:10]}"


#: the tour strategy that plans its legs with each GA (the ablation's tour rows)
TOUR_OF = {"ga": "ga+ga", "improved-ga": "ga+improved-ga", "gam": "tsp-gam+gam"}


def ablation_variants(config: dict) -> dict[str, dict]:
    """The ablation's derived scenarios ('abl-<scenario>-<variant>'): the paper's reading
    (`paper`), each switch flipped alone (`planning.algorithms.FLIPS`), and `ours`
    (`planning.algorithms.OURS`), each with the trials of `ablation.scenarios` and only the
    planners the switch changes (`planning.algorithms.AFFECTS`); `base` names the scenario
    whose grid map, exact references and seeds they share. Every variant sets every switch
    (the paper's value unless it flips it), so a switch set in `defaults.ga` or the
    scenario's `ga` cannot make `paper` something else; the other GA parameters are the
    scenario's."""
    import dataclasses

    from planning.algorithms import AFFECTS, FLIPS, OURS, GAParams

    paper = {f.name: f.default for f in dataclasses.fields(GAParams) if f.name in FLIPS}
    out = {}
    for base, trials in ((config.get("ablation") or {}).get("scenarios") or {}).items():
        if base not in config["scenarios"]:
            raise UserError(f"ablation.scenarios: unknown scenario {base!r}")
        spec = config["scenarios"][base]
        tour = "targets" in spec
        variants = [("paper", paper, ("ga", "improved-ga", "gam"))]
        for switch, planners in AFFECTS.items():
            if planners and not (switch == "exact_repairs" and "flow" not in spec):
                variants.append((switch, {**paper, switch: FLIPS[switch]}, planners))
        variants.append(("ours", {**paper, **OURS}, ("ga", "improved-ga", "gam")))
        for variant, ga, planners in variants:
            derived = copy.deepcopy(spec)
            derived.pop("table", None)
            derived["ga"] = {**derived.get("ga", {}), **ga}
            derived["trials"] = int(trials)
            derived["algorithms"] = [TOUR_OF[p] if tour else p for p in planners]
            derived["base"] = base
            derived["variant"] = variant
            out[f"abl-{base}-{variant.replace('_', '-')}"] = derived
    return out


