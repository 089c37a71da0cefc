"""The pipeline's stages as library calls: what the workflow rules run.

mesh and flow → gridmap → plan (one run per planner and trial) and the exact references →
report and its results folder. Each function takes a scenario's settings
(`pierpath.app.settings.scenario_settings`) and file paths, and writes its outputs atomically.
The settings become library objects in `pierpath.app.settings`; the report text is written
by `pierpath.app.reports`.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np

from pierpath.app.reports import folder_readme
from pierpath.app.settings import (
    domain_of,
    export_piers,
    ga_params,
    resolve,
    wake_of,
    weights_of,
)
from pierpath.ground.errors import UserError
from pierpath.ground.files import atomic_dir, write_text_atomic
from pierpath.ground.gridmap import GridMap, load_gridmap
from pierpath.ground.seeding import rng_for, seed_int
from planning import registry
from planning.algorithms import SharedSetup, within_iteration
from planning.exact import NoPath

log = logging.getLogger("pierpath")


def dump_json(data) -> str:
    """The one JSON style of every output: sorted keys, two-space indent, final newline; a
    list of numbers (or of lists of numbers, e.g. a path) on one line."""
    return _compact(data, 0) + "\n"


def _flat(value) -> bool:
    return not isinstance(value, (dict, list)) or (
        isinstance(value, list) and all(not isinstance(v, (dict, list)) for v in value))


def _compact(value, depth: int) -> str:
    pad, inner = "  " * depth, "  " * (depth + 1)
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [f"{inner}{json.dumps(str(k))}: {_compact(value[k], depth + 1)}"
                 for k in sorted(value)]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list) and value and not all(_flat(v) for v in value):
        items = [f"{inner}{_compact(v, depth + 1)}" for v in value]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(value, allow_nan=False)


def write_json(path, data) -> None:
    write_text_atomic(path, dump_json(data))


# --- CFD --------------------------------------------------------------------------------------
def mesh_stage(settings: dict, msh_path, vtu_path) -> dict:
    from cfd.mesh import mesh_domain

    flow = settings["flow"]
    domain = domain_of(settings)
    info = mesh_domain(domain, flow["mesh_size"], near_size=flow["near_size"],
                       near_radius=flow["near_radius"], msh_path=msh_path,
                       vtu_path=vtu_path, layers=flow["layers"])
    return info


def flow_stage(settings: dict, out_vtu, out_png=None, msh_path=None, work_dir=None,
               threads=None):
    """Compute or read the scenario's flow field and write the canonical artifact."""
    from cfd.artifact import write_flow

    flow_cfg = settings["flow"]
    source = flow_cfg["source"]
    if source == "builtin":
        from cfd.builtin import solve_builtin

        flow = solve_builtin(domain_of(settings), msh_path=msh_path,
                             mesh_size=flow_cfg["mesh_size"],
                             near_size=flow_cfg["near_size"], wake=wake_of(settings),
                             profile=flow_cfg["profile"])
    elif source == "openfoam":
        from cfd.openfoam import run_openfoam

        work_dir = Path(work_dir or Path(out_vtu).with_suffix(".case"))
        flow = run_openfoam(domain_of(settings), work_dir, flow_cfg["mesh_size"],
                            near_size=flow_cfg["near_size"],
                            turbulence=flow_cfg["turbulence"],
                            iterations=flow_cfg["iterations"],
                            average_last=flow_cfg["average_last"],
                            threads=threads or flow_cfg["threads"])
    else:
        from cfd.exports import read_export

        flow = read_export(resolve(flow_cfg["path"]), flow_cfg["format"],
                           time=flow_cfg.get("time"))
    write_flow(out_vtu, flow)
    if out_png:
        flow_figure(settings, flow, out_png)
    return flow


def flow_figure(settings: dict, flow, out_png) -> None:
    from cfd import figures

    window = settings["gridmap"]["window"]
    title = f"{settings['title']}: current speed"
    if flow.ndim == 3:
        figures.plot_flow_depths(flow, out_png, title=title, window=window)
    else:
        figures.plot_flow_field(flow, out_png, title=title,
                                window=window[:4])


def gridmap_stage(settings: dict, out_npz, out_png=None, flow_path=None) -> GridMap:
    """Build the planning grid: a static map file, or the flow resampled onto the window."""
    if "map" in settings:
        gridmap = load_gridmap(resolve(settings["map"]))
        gridmap.provenance["file"] = settings["map"]     # as the config gives it, not resolved
    else:
        from cfd.artifact import read_flow
        from cfd.resample import flow_to_gridmap

        g = settings["gridmap"]
        flow = read_flow(flow_path)
        gridmap = flow_to_gridmap(flow, tuple(g["window"]), g["n"], m=g["m"],
                                  piers=export_piers(settings),
                                  inflate=g["inflate"], near=g["near"], k=g["k"],
                                  file=str(flow.metadata.get("file", flow_path)))
    gridmap.save(out_npz)
    if out_png:
        from planning.figures import plot_gridmap

        plot_gridmap(gridmap, out_png, title=settings["title"], vmax=settings["vmax"])
    return gridmap


# --- planning ---------------------------------------------------------------------------------
def _task(settings: dict) -> registry.Task:
    """The scenario's planning task: start and goal, or the tour's targets."""
    common = {"vmax": settings["vmax"], "threshold_deg": settings["threshold_deg"],
              "weights": weights_of(settings), "clearance": settings["clearance"],
              "rule": settings["rule"]}
    if "targets" in settings:
        return registry.Task(targets=tuple(tuple(t) for t in settings["targets"]), **common)
    return registry.Task(start=tuple(settings["start"]), goal=tuple(settings["goal"]), **common)


def plan_stage(settings: dict, gridmap, algorithm: str, trial: int, out_json,
               exact_fitness: float | None = None, shared: SharedSetup | None = None) -> dict:
    """One run of one planner (GA family or tour strategy) on the scenario's grid map (a
    GridMap or its file); writes its JSON. The seed is the scenario's, or the one named by its
    `seed_from` (a sweep point's: its sweep's scenario), or an ablation variant's `base`
    scenario's, so their runs pair with that scenario's (common random numbers). With
    ``exact_fitness`` (the exact min E) a GA run's ``convergence`` gets ``within_2pct_e``.
    ``shared``: set-up tables reused between the trials of one job
    (`planning.algorithms.SharedSetup`; no result depends on it)."""
    if not isinstance(gridmap, GridMap):
        gridmap = load_gridmap(gridmap)
    name = settings["name"]
    seed_name = settings.get("seed_from") or settings.get("base", name)
    record = {"scenario": name, "algorithm": algorithm, "trial": int(trial),
              "seed": seed_int(seed_name, algorithm, int(trial))}
    record.update(registry.plan(algorithm, gridmap, _task(settings), ga_params(settings),
                                lambda *tag: rng_for(seed_name, algorithm, int(trial), *tag),
                                shared=shared))
    if "convergence" in record:
        record["convergence"]["exact_fitness"] = exact_fitness
        record["convergence"]["within_2pct_e"] = within_iteration(record, exact_fitness)
    write_json(out_json, record)
    return record


def reference_fitness(exact_json) -> float | None:
    """The exact min E of an exact-fitness record (None: no file, or no path)."""
    if not exact_json:
        return None
    record = json.loads(Path(exact_json).read_text(encoding="utf-8"))
    return record.get("fitness") if record.get("path") else None


def own_rule_task(settings: dict, algorithm: str):
    """The scenario's task under the flow rule `algorithm` obeys where that is not the task's:
    without the current for a flow-blind planner on a flow task, under the physics rule for a
    planner with its own physics rule on a task of the paper's; None otherwise."""
    if settings["vmax"] is None:
        return None
    planner = registry.get(algorithm)
    if not planner.flow_aware:
        return dataclasses.replace(_task(settings), vmax=None)
    if planner.rule == "physics" and settings["rule"] != "physics":
        return dataclasses.replace(_task(settings), rule="physics")
    return None


def convergence_reference(settings: dict, gridmap, algorithm: str, exact_json) -> float | None:
    """The exact min E a planner's within-2% measure counts against: the optimum under the rule
    it obeys (as its gaps in the table, planning.report), which is the scenario's own
    (`exact_json`) unless `own_rule_task` says otherwise; None without a reference."""
    if not exact_json:
        return None
    task = own_rule_task(settings, algorithm)
    if task is None:
        return reference_fitness(exact_json)
    try:
        record = registry.plan("exact-fitness", gridmap, task, ga_params(settings),
                               lambda *tag: rng_for(settings["name"], *tag))
    except UserError:                 # NoPath too: no path obeys that rule
        return None
    return record.get("fitness") if record.get("path") else None


def plan_trials_stage(settings: dict, gridmap_path, algorithm: str, out_dir,
                      exact_json=None) -> list[dict]:
    """All trials of one planner: ``out_dir/trial<k>.json`` for k = 0 … trials − 1;
    ``exact_json``: the scenario's exact min-E reference (the within-2% measure, taken under
    the rule the planner obeys: `convergence_reference`).

    The trials are written into a temporary folder beside `out_dir`, renamed into place once
    all are done: a killed run leaves no `out_dir` with some of the trials (which a rerun
    without Snakemake's metadata would take as complete)."""
    out_dir = Path(out_dir)
    gridmap = load_gridmap(gridmap_path)
    exact_fitness = convergence_reference(settings, gridmap, algorithm, exact_json)
    shared = SharedSetup()
    records = []
    with atomic_dir(out_dir) as tmp:
        for trial in range(settings["trials"]):
            log.info("%s: %s trial %d of %d", settings["name"], algorithm, trial + 1,
                     settings["trials"])
            records.append(plan_stage(settings, gridmap, algorithm, trial,
                                      tmp / f"trial{trial}.json", exact_fitness, shared))
    return records


def clear_stale_parts(paths) -> list[Path]:
    """Remove the temporary files and folders a killed job left beside its outputs `paths`
    (the ``.<name>.*`` siblings of `pierpath.ground.files` atomic writes); returns them."""
    import shutil

    removed = []
    for path in map(Path, paths):
        if not path.parent.is_dir():
            continue
        patterns = [f".{path.name}.*"] if not path.suffix else [
            f".{path.stem}.*{path.suffix}.part{path.suffix}"]
        for pattern in patterns:
            for stale in path.parent.glob(pattern):
                if stale.is_dir():
                    shutil.rmtree(stale, ignore_errors=True)
                else:
                    stale.unlink(missing_ok=True)
                removed.append(stale)
    return removed


def run_paths(run_dirs) -> list[Path]:
    """The run JSONs in the planners' folders, in a fixed order."""
    return [p for d in run_dirs for p in sorted(Path(d).glob("trial*.json"),
                                                 key=lambda p: int(p.stem[5:]))]


def exact_stage(settings: dict, gridmap, algorithm: str, out_json) -> dict:
    """One exact reference on the scenario's task (its grid map: a GridMap or its file);
    writes its JSON. When only the flow rule blocks every path (e.g. a sweep's low vmax) the
    record says so instead of failing."""
    if not isinstance(gridmap, GridMap):
        gridmap = load_gridmap(gridmap)
    task = _task(settings)
    record = {"scenario": settings["name"], "algorithm": algorithm, "trial": None, "seed": None}
    try:
        record.update(registry.plan(algorithm, gridmap, task, ga_params(settings),
                                    lambda *tag: rng_for(settings["name"], *tag)))
    except NoPath as blocked:
        if task.is_tour or task.vmax is None:
            raise
        # unreachable even without the rule: an error
        registry.plan("exact", gridmap, registry.Task(start=task.start, goal=task.goal,
                                                      clearance=task.clearance))
        record.update(found=False, paper_rule_feasible=False, flyable=False, path=None,
                      reason=str(blocked))
    write_json(out_json, record)
    return record


def exact_references_stage(settings: dict, gridmap_path, algorithms, out_dir) -> list[dict]:
    """Every exact reference of the scenario (`algorithms`, as
    `pierpath.app.settings.exact_algorithms` lists them) in one job:
    ``out_dir/<reference>.json``, the folder renamed into place once all are written."""
    gridmap = load_gridmap(gridmap_path)
    with atomic_dir(Path(out_dir)) as tmp:
        return [exact_stage(settings, gridmap, name, tmp / f"{name}.json") for name in algorithms]


def read_runs(paths) -> list[dict]:
    return [json.loads(Path(p).read_text(encoding="utf-8")) for p in paths]


def references_under(settings: dict, gridmap, task) -> list[dict]:
    """The exact shortest and min-E references of the scenario under `task` (its task under
    another rule, `own_rule_task`); a reference no path obeys is left out."""
    records = []
    for name in ("exact", "exact-fitness"):
        record = {"scenario": settings["name"], "algorithm": name}
        try:
            record.update(registry.plan(name, gridmap, task, ga_params(settings),
                                        lambda *tag: rng_for(settings["name"], *tag)))
        except UserError:         # NoPath too: no path obeys the rule
            continue
        records.append(record)
    return records


def blind_references(settings: dict, gridmap) -> list[dict]:
    """The exact shortest and min-E references without the flow rule, for a flow task with
    flow-blind planners (the optima those planners obey); [] otherwise."""
    blind = [a for a in settings["algorithms"] if not registry.get(a).flow_aware]
    if settings["vmax"] is None or not blind:
        return []
    return references_under(settings, gridmap, own_rule_task(settings, blind[0]))


def physics_references(settings: dict, gridmap) -> list[dict]:
    """The exact shortest and min-E references under the physics rule, for a flow task of
    another rule with planners of their own physics rule (the optima those obey); []
    otherwise."""
    own = [a for a in settings["algorithms"] if registry.get(a).flow_aware
           and registry.get(a).rule == "physics"]
    task = own_rule_task(settings, own[0]) if own else None
    return references_under(settings, gridmap, task) if task is not None else []


def report_stage(settings: dict, gridmap_path, run_dirs, exact_paths, out: dict) -> None:
    """The scenario's table (CSV + Markdown), path and convergence figures."""
    from planning import figures, report

    runs = read_runs(run_paths(run_dirs))
    exact = read_runs(exact_paths)
    gridmap = load_gridmap(gridmap_path)
    blind = blind_references(settings, gridmap)
    table = report.scenario_table(settings, runs, exact, report.load_paper_tables(), blind,
                                  physics_references(settings, gridmap))
    write_text_atomic(out["csv"], table.to_csv())
    write_text_atomic(out["md"], table.to_markdown())
    write_json(out["summary"], table.summary())
    found = report.best_runs(runs)
    best = {alg: found[alg] for alg in settings["algorithms"] if alg in found}
    label = report.LABELS.get
    paths = {label(alg, alg): np.asarray(r["path"]) for alg, r in best.items() if r.get("path")}
    infeasible = {label(alg, alg): report.infeasible_segments(r) for alg, r in best.items()}
    failed = {}
    for r in runs:
        if r.get("path") and report.marked(r) and r is not best.get(r["algorithm"]):
            failed.setdefault(label(r["algorithm"], r["algorithm"]), []).append(
                np.asarray(r["path"]))
    if exact and exact[0].get("path"):
        ref = exact[0]
        paths[label(ref["algorithm"], ref["algorithm"])] = np.asarray(ref["path"])
    targets = settings.get("targets")
    figures.plot_paths(gridmap, paths, out["paths_png"], title=settings["title"],
                       infeasible=infeasible, failed=failed,
                       start=None if targets else tuple(settings["start"]),
                       goal=None if targets else tuple(settings["goal"]),
                       targets=[tuple(t) for t in targets] if targets else None,
                       vmax=settings["vmax"])
    histories, marked, reference = {}, {}, {}
    for r in runs:
        name = label(r["algorithm"], r["algorithm"])
        histories.setdefault(name, []).append(r.get("fitness_history") or r.get("history", []))
        marked.setdefault(name, []).append(report.marked(r))
    for alg in settings["algorithms"]:
        refs = report.references_for(alg, table.exact, table.blind, table.physics)
        if "exact-fitness" in refs:
            reference[label(alg, alg)] = refs["exact-fitness"]["fitness"]
    title = settings["title"] + ("\n(flow-blind planners: gap to the optimum without the "
                                 "flow rule)" if table.blind else "")
    figures.plot_convergence(histories, out["convergence_png"], title=title,
                             reference=reference or None, marked=marked,
                             ylabel="gap of the best path's E to the exact min E (%)"
                             if reference else "E = ω1·D + ω2·S of the best path")


def assemble_stage(settings: dict, files, run_dirs, exact_paths, out_dir) -> None:
    """Assemble the scenario's results folder (renamed into place once complete): `files`
    (table, summary, figures, grid map) at its top, the runs under ``runs/<planner>/``, the
    exact references under ``exact/``, and its README."""
    import shutil

    with atomic_dir(out_dir) as tmp:
        for src in files:
            shutil.copyfile(src, tmp / Path(src).name)
        for src in run_paths(run_dirs):
            dest = tmp / "runs" / src.parent.name / src.name
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dest)
        for src in exact_paths:
            (tmp / "exact").mkdir(exist_ok=True)
            shutil.copyfile(src, tmp / "exact" / Path(src).name)
        (tmp / "README.md").write_text(folder_readme(settings), encoding="utf-8")


def crosscheck_case_stage(settings: dict, options: dict, case_dir, out_json, out_png,
                          threads: int = 1) -> dict:
    """Builtin against OpenFOAM on the scenario's domain, mesh size and planning grid."""
    from cfd.crosscheck import crosscheck

    flow, grid = settings["flow"], settings["gridmap"]
    result = crosscheck(domain_of(settings), flow["mesh_size"], tuple(grid["window"]),
                        grid["n"], settings["vmax"], case_dir, wake_of(settings),
                        iterations=options["iterations"],
                        average_last=options["average_last"],
                        near_size=flow["near_size"], m=grid["m"],
                        near=grid["near"], threads=threads, out_png=out_png)
    result["scenario"] = settings["name"]
    result.pop("figure", None)
    write_json(out_json, _finite(result))
    return result


def _finite(value):
    """JSON-safe: non-finite floats become None, numpy scalars plain numbers."""
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


