"""The pipeline's stages as library calls: what the workflow rules and the CLI both run.

mesh → flow → gridmap → plan (one run per planner and trial, plus the exact references)
→ report. Each function takes a scenario's settings (`pierpath.app.config.scenario_settings`)
and file paths, and writes its outputs atomically.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from pierpath.app.config import ROOT
from pierpath.ground.files import atomic_dir, write_text_atomic
from pierpath.ground.gridmap import GridMap, load_gridmap
from pierpath.ground.seeding import rng_for, seed_int

log = logging.getLogger("pierpath")


def dump_json(data) -> str:
    """The one JSON style of every output: sorted keys, two-space indent, final newline."""
    return json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n"


def write_json(path, data) -> None:
    write_text_atomic(path, dump_json(data))


def _resolve(path: str) -> Path:
    p = Path(path)
    return p if p.is_absolute() or p.exists() else ROOT / p


# --- CFD --------------------------------------------------------------------------------------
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


def mesh_stage(settings: dict, msh_path, vtu_path) -> dict:
    from cfd.mesh import mesh_domain

    flow = settings["flow"]
    domain = domain_of(settings)
    info = mesh_domain(domain, flow.get("mesh_size", 1.0), near_size=flow.get("near_size"),
                       near_radius=flow.get("near_radius"), msh_path=msh_path,
                       vtu_path=vtu_path, layers=flow.get("layers"))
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
                             mesh_size=flow_cfg.get("mesh_size", 1.0),
                             near_size=flow_cfg.get("near_size"), wake=wake_of(settings),
                             profile=flow_cfg.get("profile", "uniform"))
    elif source == "openfoam":
        from cfd.openfoam import run_openfoam

        work_dir = Path(work_dir or Path(out_vtu).with_suffix(".case"))
        flow = run_openfoam(domain_of(settings), work_dir, flow_cfg.get("mesh_size", 1.0),
                            near_size=flow_cfg.get("near_size"),
                            turbulence=flow_cfg.get("turbulence", "kOmegaSST"),
                            iterations=flow_cfg.get("iterations", 2000),
                            average_last=flow_cfg.get("average_last", 200),
                            threads=threads or flow_cfg.get("threads", 1))
    else:
        from cfd.exports import read_export

        flow = read_export(_resolve(flow_cfg["path"]), flow_cfg.get("format", "auto"))
    write_flow(out_vtu, flow)
    if out_png:
        flow_figure(settings, flow, out_png)
    return flow


def flow_figure(settings: dict, flow, out_png) -> None:
    from cfd import figures

    window = settings.get("gridmap", {}).get("window")
    title = f"{settings.get('title', settings['name'])}: current speed"
    if flow.ndim == 3:
        figures.plot_flow_depths(flow, out_png)
    else:
        figures.plot_flow_field(flow, out_png, title=title,
                                window=None if window is None else window[:4])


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


def gridmap_stage(settings: dict, out_npz, out_png=None, flow_path=None) -> GridMap:
    """Build the planning grid: a static map file, or the flow resampled onto the window."""
    if "map" in settings:
        gridmap = load_gridmap(_resolve(settings["map"]))
        gridmap.provenance["file"] = settings["map"]     # as the config gives it, not resolved
    else:
        from cfd.artifact import read_flow
        from cfd.resample import flow_to_gridmap

        g = settings["gridmap"]
        flow = read_flow(flow_path)
        gridmap = flow_to_gridmap(flow, tuple(g["window"]), g["n"], m=g.get("m", 1),
                                  piers=export_piers(settings),
                                  inflate=g.get("inflate", 0.0), near=g.get("near"),
                                  k=g.get("k"),
                                  file=str(flow.metadata.get("file", flow_path)))
    gridmap.save(out_npz)
    if out_png:
        from planning.figures import plot_gridmap

        plot_gridmap(gridmap, out_png, title=settings.get("title", settings["name"]),
                     vmax=settings.get("vmax"))
    return gridmap


# --- planning ---------------------------------------------------------------------------------
def ga_params(settings: dict):
    from planning.algorithms import GAParams

    return GAParams.from_mapping(settings["ga"], source=f"scenarios.{settings['name']}.ga")


def weights_of(settings: dict) -> tuple[float, float]:
    w = settings["weights"]
    return (float(w["length"]), float(w["smoothness"]))


def plan_stage(settings: dict, gridmap, algorithm: str, trial: int, out_json) -> dict:
    """One run of one planner (GA family or tour strategy) on the scenario's grid map (a
    GridMap or its file); writes its JSON."""
    if not isinstance(gridmap, GridMap):
        gridmap = load_gridmap(gridmap)
    name = settings["name"]
    vmax = settings.get("vmax")
    record = {"scenario": name, "algorithm": algorithm, "trial": int(trial),
              "seed": seed_int(name, algorithm, int(trial))}
    if "targets" in settings:
        from planning.registry import plan_tour

        result = plan_tour(gridmap, [tuple(t) for t in settings["targets"]], algorithm,
                           ga_params(settings),
                           lambda *tag: rng_for(name, algorithm, int(trial), *tag),
                           vmax=vmax, threshold_deg=settings["threshold_deg"],
                           weights=weights_of(settings))
    else:
        from planning.algorithms import PathProblem
        from planning.registry import run_planner

        problem = PathProblem(gridmap, tuple(settings["start"]), tuple(settings["goal"]),
                              weights=weights_of(settings), vmax=vmax,
                              threshold_deg=settings["threshold_deg"])
        result = run_planner(problem, algorithm, ga_params(settings),
                             rng_for(name, algorithm, int(trial)))
    record.update(result.to_dict())
    write_json(out_json, record)
    return record


def plan_trials_stage(settings: dict, gridmap_path, algorithm: str, out_dir) -> list[dict]:
    """All trials of one planner: ``out_dir/trial<k>.json`` for k = 0 … trials − 1."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    gridmap = load_gridmap(gridmap_path)
    records = []
    for trial in range(settings["trials"]):
        log.info("%s: %s trial %d of %d", settings["name"], algorithm, trial + 1,
                 settings["trials"])
        records.append(plan_stage(settings, gridmap, algorithm, trial,
                                  out_dir / f"trial{trial}.json"))
    return records


def run_paths(run_dirs) -> list[Path]:
    """The run JSONs in the planners' folders, in a fixed order."""
    return [p for d in run_dirs for p in sorted(Path(d).glob("trial*.json"),
                                                 key=lambda p: int(p.stem[5:]))]


def exact_algorithms(settings: dict) -> list[str]:
    """The exact references a scenario reports."""
    from planning.registry import exact_references

    return exact_references("targets" in settings, settings.get("vmax"))


def exact_stage(settings: dict, gridmap_path, algorithm: str, out_json) -> dict:
    gridmap = load_gridmap(gridmap_path)
    vmax = settings.get("vmax")
    record = {"scenario": settings["name"], "algorithm": algorithm, "trial": None, "seed": None}
    if "targets" in settings:
        from planning.registry import plan_tour

        result = plan_tour(gridmap, [tuple(t) for t in settings["targets"]], algorithm,
                           ga_params(settings), lambda *tag: rng_for(settings["name"], *tag),
                           vmax=vmax, threshold_deg=settings["threshold_deg"],
                           weights=weights_of(settings))
    else:
        from planning.exact import NoPath
        from planning.registry import run_exact

        task = (gridmap, tuple(settings["start"]), tuple(settings["goal"]))
        try:
            result = run_exact(algorithm, *task, weights=weights_of(settings), vmax=vmax,
                               threshold_deg=settings["threshold_deg"])
        except NoPath as blocked:
            if vmax is None:
                raise
            run_exact("exact", *task)          # unreachable even without the rule: an error
            # Only the flow rule blocks it (e.g. a sweep's low vmax): a result, not an error.
            write_json(out_json, {**record, "algorithm": algorithm, "feasible": False,
                                  "path": None, "reason": str(blocked)})
            return record
    record.update(result.to_dict())
    write_json(out_json, record)
    return record


def read_runs(paths) -> list[dict]:
    return [json.loads(Path(p).read_text(encoding="utf-8")) for p in paths]


def report_stage(settings: dict, gridmap_path, run_dirs, exact_paths, out: dict) -> None:
    """The scenario's table (CSV + Markdown), path and convergence figures."""
    from planning import figures, report

    runs = read_runs(run_paths(run_dirs))
    exact = read_runs(exact_paths)
    table = report.scenario_table(settings, runs, exact, report.load_paper_tables())
    write_text_atomic(out["csv"], table.to_csv())
    write_text_atomic(out["md"], table.to_markdown())
    write_json(out["summary"], table.summary())
    gridmap = load_gridmap(gridmap_path)
    best = report.best_runs(runs)
    label = report.LABELS.get
    paths = {label(alg, alg): np.asarray(r["path"]) for alg, r in best.items() if r.get("path")}
    infeasible = {label(alg, alg): r.get("infeasible_segments", []) for alg, r in best.items()}
    if exact and exact[0].get("path"):
        ref = exact[0]
        paths[label(ref["algorithm"], ref["algorithm"])] = np.asarray(ref["path"])
    targets = settings.get("targets")
    figures.plot_paths(gridmap, paths, out["paths_png"], title=settings.get("title"),
                       infeasible=infeasible,
                       start=None if targets else tuple(settings["start"]),
                       goal=None if targets else tuple(settings["goal"]),
                       targets=[tuple(t) for t in targets] if targets else None,
                       vmax=settings.get("vmax"))
    histories = {}
    for r in runs:
        histories.setdefault(label(r["algorithm"], r["algorithm"]), []).append(
            r.get("fitness_history") or r.get("history", []))
    figures.plot_convergence(histories, out["convergence_png"], title=settings.get("title"),
                             ylabel="E = ω1·D + ω2·S of the best path")


FOLDER_README = """# {title}

Generated by `snakemake -c2 results/{name}`; everything here comes from the workflow and is
reproduced byte for byte by a rerun from scratch.

| file | what it is |
|---|---|
| `table.md`, `table.csv`, `summary.json` | the scenario's table{table_ref}: each planner's metrics over its trials beside the paper's values, and the exact references |
| `paths.png` | the map with each planner's best path (infeasible segments marked) |
| `convergence.png` | best fitness E per iteration for each planner (mean over trials, min–max band) |
| `gridmap.png`, `gridmap.npz` | the planning grid (obstacles{flow_ref}) |
{flow_row}| `runs/<planner>/trial<k>.json` | one record per run: path, length, inflections, convergence iteration, history{flow_fields} |
| `exact/<reference>.json` | the exact reference planners' paths |
"""


def assemble_stage(settings: dict, inputs: dict, out_dir) -> None:
    """Assemble the scenario's results folder from the stages' outputs (rename into place)."""
    import shutil

    with atomic_dir(out_dir) as tmp:
        for key, src in inputs.items():
            if key in ("runs", "exact"):
                continue
            shutil.copyfile(src, tmp / Path(src).name)
        for src in run_paths(inputs.get("runs", [])):
            dest = tmp / "runs" / src.parent.name / src.name
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dest)
        for src in inputs.get("exact", []):
            (tmp / "exact").mkdir(exist_ok=True)
            shutil.copyfile(src, tmp / "exact" / Path(src).name)
        flow = "flow" in settings
        text = FOLDER_README.format(
            title=settings.get("title", settings["name"]), name=settings["name"],
            table_ref=f" (the paper's Table {settings['table']})" if settings.get("table") else "",
            flow_ref=", and the current per cell: speed colour, direction arrows" if flow else "",
            flow_row="| `flow.png` | the flow field's speed around the piers, with the planning "
                     "window |\n" if flow else "",
            flow_fields=", infeasible segments, travel time" if flow else "")
        (tmp / "README.md").write_text(text, encoding="utf-8")


def tables_stage(summary_paths, table_dir, report_md) -> None:
    """results/tables/table<N>.md|csv (scenarios grouped by the paper's table) and report.md."""
    from planning import claims, report

    summaries = {}
    for path in summary_paths:
        summary = json.loads(Path(path).read_text(encoding="utf-8"))
        summaries[summary["scenario"]] = summary
    by_table = {}
    for name, summary in summaries.items():
        by_table.setdefault(summary.get("table"), []).append(name)
    table_dir = Path(table_dir)
    index = []
    for number in sorted(n for n in by_table if n is not None):
        names = by_table[number]
        md = [summaries[n]["markdown"] for n in names]
        csv_lines = [summaries[n]["csv"].splitlines() for n in names]
        joined_csv = csv_lines[0][:1] + [line for lines in csv_lines for line in lines[1:]]
        write_text_atomic(table_dir / f"table{number}.md", "\n".join(md))
        write_text_atomic(table_dir / f"table{number}.csv", "\n".join(joined_csv) + "\n")
        index.append(f"- [Table {number}](tables/table{number}.md): "
                     + ", ".join(f"`{n}`" for n in names))
    lines = ["# pierpath: the paper's tables and claims, reproduced", "",
             ("Generated by `snakemake -c2 all`. Each table puts the paper's published values "
             "beside ours; the claims below are the paper's quantitative statements, each "
             "checked against our run. A reduction is *supported* when our change has the "
             "paper's direction, *partly* when it does but by less than half the paper's figure."),
             "", "## Tables", "", *index, "", "## Claims", "",
             "| claim | paper | ours | supported |", "|---|---|---|---|"]
    for claim in claims.CLAIMS:
        result = claims.check(claim, summaries)
        if result is None:
            continue
        lines.append(f"| {claim.text(report.LABELS)} | {result['paper']} | {result['ours']} "
                     f"| {result['supported']} |")
    lines += ["", ("Outputs hold no clock times or library versions: a rerun gives the same "
              "bytes. The flow fields' own metadata (results/_work/flows/) records solver "
              "timings and is not part of the tables."), ""]
    write_text_atomic(report_md, "\n".join(lines))


SWEEP_METRICS = ("success_rate", "average_path_length_m", "travel_time_s", "inflection_points")


def sweep_stage(settings: dict, summary_paths, out_dir) -> None:
    """A sweep's summary table (Markdown + CSV) and figure, from its scenarios' summaries."""
    import csv
    import io

    from planning import figures, report

    summaries = [json.loads(Path(p).read_text(encoding="utf-8")) for p in summary_paths]
    values = [value for value, _ in settings["points"]]
    algorithms = summaries[0]["algorithms"]
    series = {report.LABELS.get(a, a): {m: [s["ours"][a].get(m) for s in summaries]
                                        for m in SWEEP_METRICS} for a in algorithms}
    parameter = settings["parameter"]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([parameter, "algorithm", *SWEEP_METRICS])
    md = [f"# Sweep `{settings['name']}`: {parameter} on scenario `{settings['scenario']}`", "",
          f"| {parameter} | planner | " + " | ".join(report.METRIC_LABELS[m]
                                                      for m in SWEEP_METRICS) + " |",
          "|---|---|" + "---|" * len(SWEEP_METRICS)]
    for i, value in enumerate(values):
        for alg in algorithms:
            ours = summaries[i]["ours"][alg]
            cells = [report.format_metric(m, ours.get(m)) for m in SWEEP_METRICS]
            writer.writerow([f"{value:g}", alg, *cells])
            md.append(f"| {value:g} | {report.LABELS.get(alg, alg)} | " + " | ".join(cells) + " |")
    with atomic_dir(out_dir) as tmp:
        (tmp / "summary.csv").write_text(buf.getvalue(), encoding="utf-8")
        (tmp / "summary.md").write_text("\n".join(md) + "\n", encoding="utf-8")
        figures.plot_sweep(parameter, values, series, tmp / "sweep.png",
                           title=f"{settings['scenario']}: {parameter} sweep")


def crosscheck_case_stage(settings: dict, options: dict, case_dir, out_json, out_png,
                          threads: int = 1) -> dict:
    """Builtin against OpenFOAM on the scenario's domain, mesh size and planning grid."""
    from cfd.crosscheck import crosscheck

    flow, grid = settings["flow"], settings["gridmap"]
    result = crosscheck(domain_of(settings), flow.get("mesh_size", 1.0), tuple(grid["window"]),
                        grid["n"], settings["vmax"], case_dir, wake_of(settings),
                        iterations=options.get("iterations", 2000),
                        average_last=options.get("average_last", 500),
                        near_size=flow.get("near_size"), m=grid.get("m", 1),
                        near=grid.get("near"), threads=threads, out_png=out_png)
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


def crosscheck_report_stage(json_paths, out_dir) -> None:
    """results/crosscheck/: report.md (one row per scenario), the JSON and the figures."""
    import shutil

    rows = [json.loads(Path(p).read_text(encoding="utf-8")) for p in json_paths]
    lines = ["# CFD cross-check: builtin solver against OpenFOAM", "",
             ("Both solvers on the same gmsh mesh size, compared on each scenario's planning "
             "grid (its window, n, m×m sub-samples near the piers): velocity RMSE over the free "
             "cells, peak speed, and the intersection-over-union of the strong cells "
             "(speed ≥ vmax). Wall times include meshing; they are this machine's and differ "
             "from run to run. The wake constants were fitted on the tandem layout only."), "",
             ("| scenario | vmax (m/s) | cells OpenFOAM / builtin | RMSE (m/s) | peak OpenFOAM "
             "/ builtin (m/s) | strong cells OpenFOAM / builtin / both | IoU | OpenFOAM s | "
             "builtin s | ratio |"), "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {r['vmax']:.2f} | {r['openfoam_cells']} / "
            f"{r['builtin_cells']} | {r['rmse']:.3f} | {r['peak_grid_reference']:.2f} / "
            f"{r['peak_grid_candidate']:.2f} | {r['strong_reference']} / "
            f"{r['strong_candidate']} / {r['strong_both']} | {r['iou']:.2f} | "
            f"{r['openfoam_seconds']:.1f} | {r['builtin_seconds']:.2f} | "
            f"{r['speed_ratio']:.0f}× |")
    with atomic_dir(out_dir) as tmp:
        (tmp / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
        for path in json_paths:
            path = Path(path)
            shutil.copyfile(path, tmp / path.name)
            shutil.copyfile(path.with_suffix(".png"), tmp / path.with_suffix(".png").name)
