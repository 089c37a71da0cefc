"""The reference flows and the protocol cross-check: the builtin solver against stored RANS
references, judged by what planning does with it.

`crosscheck_stage` reads every layout of `cfd.references.LAYOUTS` from ``data/references/``,
solves the builtin on the reference's own mesh (regenerated with the same gmsh settings and
checked cell for cell count), and compares both on the layout's planning grids:

- strong cells (free, speed ≥ vmax): IoU at vmax and its minimum over vmax·(1 ± 4 %);
- velocity RMSE over the free cells;
- plan on the builtin, fly on the reference: for a fixed set of start/goal pairs across the
  window against the current (`PAIR_ROWS`), the `exact-time` path planned on the builtin
  grid is flown on the reference grid (`planning.flight.fly`, as `pierpath fly` does: obstacles
  and unflyable moves both fail it): share flyable, and
  its travel time against the reference's own exact-time optimum.

This module imports both `cfd` and `planning`, so it lives in the application layer.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np

from pierpath.ground.errors import UserError
from pierpath.ground.files import atomic_dir, write_text_atomic
from pierpath.ground.gridmap import at_least_vmax
from planning.flowrule import DEFAULT_THRESHOLD_DEG

log = logging.getLogger("pierpath")

#: The committed reference folder (relative to the repository root).
REFERENCES = "data/references"
#: The mesh study's levels on the tandem layout: (name, mesh_size, near_size) in metres.
MESH_LEVELS = (("coarse", 1.4, 0.14), ("medium", 1.0, 0.10), ("fine", 0.7, 0.07))


def wake():
    """The builtin wake the cross-check judges (the calibrated constants)."""
    from cfd.builtin import CALIBRATED_WAKE

    return CALIBRATED_WAKE


def mesh_study_stage(work_dir, out_json, layout_name: str = "tandem_3d") -> dict:
    """Steady simpleFoam and the builtin on the same meshes at three levels
    (`cfd.crosscheck.mesh_study`), written as JSON."""
    from cfd.crosscheck import mesh_study
    from cfd.references import layout

    lay = layout(layout_name)
    out = mesh_study(lay.domain(), MESH_LEVELS, lay.window(), lay.vmax, work_dir, wake())
    out["layout"] = layout_name
    write_text_atomic(out_json, json.dumps(out, indent=1, sort_keys=True) + "\n")
    return out


#: Whole periods each level of a URANS mesh study averages (fewer than a reference's
#: `cfd.openfoam.urans.PERIODS`: three levels, each alike; its changes between levels carry
#: that window's noise, reported beside them as each level's halves agreement).
MESH_STUDY_PERIODS = 5
#: The URANS mesh study's levels on the single pier (name, mesh_size, near_size): the medium
#: level is the references' mesh.
URANS_LEVELS = (("coarse", 1.4, 0.14), ("medium", 1.0, 0.10), ("fine", 0.8, 0.08))


def urans_mesh_study_stage(work_dir, out_json, layout_name: str = "single_u1.2",
                           levels=URANS_LEVELS, setup=None, transient: float | None = None,
                           periods: int = MESH_STUDY_PERIODS,
                           steady_level: str | None = "medium",
                           reuse: bool = False) -> dict:
    """The URANS reference (`reference_stage`) at three mesh levels: St, Cd, y+, cells,
    seconds per level, and the planning-grid metrics (strong-cell IoU at vmax, its minimum
    over vmax ±4 %, RMSE) between consecutive levels and coarse → fine; on `steady_level`
    also steady simpleFoam with the same set-up and mesh against the URANS mean. `reuse`:
    take a level's (or the steady run's) stored result in `work_dir` instead of rerunning."""
    import itertools

    from cfd.crosscheck import mirror_iou
    from cfd.references import BAND, layout, read_reference

    lay = layout(layout_name)
    work_dir = Path(work_dir)
    out = {"layout": layout_name, "vmax": lay.vmax, "window": list(lay.window()),
           "levels": {}, "changes": {}}
    grids = {}
    for name, ms, ns in levels:
        if reuse and (work_dir / name / f"{layout_name}.json").is_file():
            g, _, prov = read_reference(work_dir / name, layout_name)
        else:
            prov = reference_stage(layout_name, work_dir / f"{name}.openfoam", work_dir / name,
                                   mesh_size=ms, near_size=ns, transient=transient,
                                   periods=periods, setup=setup)
            g, _, _ = read_reference(work_dir / name, layout_name)
        grids[name] = g
        out["levels"][name] = {
            "mesh_size": ms, "near_size": ns, "cells": prov["mesh"]["cells"],
            "boundary_layer": prov["mesh"].get("boundary_layer"),
            **{k: prov.get(k) for k in (
                "strouhal", "cd_mean", "cl_rms", "cl_amplitude_first_period",
                "cl_amplitude_last_period", "whole_periods_averaged", "averaged_periods",
                "y_plus", "time_steps", "seconds", "setup")},
            "mirror_iou": {k: mirror_iou(g[k], lay.vmax) for k in g},
            "halves_agreement": prov["halves_agreement"]}
        if setup is None:
            out["setup"] = prov.get("setup")
    names = [lv[0] for lv in levels]
    if steady_level:
        cached = work_dir / "steady_vs_urans.json"
        if reuse and cached.is_file():
            out["steady_vs_urans"] = json.loads(cached.read_text())
        else:
            out["steady_vs_urans"] = steady_against_urans(lay, work_dir, levels, steady_level,
                                                          grids[steady_level], setup)
            write_text_atomic(cached, json.dumps(out["steady_vs_urans"], default=float))
    for a, b in [*itertools.pairwise(names), (names[0], names[-1])]:
        out["changes"][f"{a}->{b}"] = {
            k: {"iou": compare(grids[b][k], grids[a][k], lay.vmax)["iou"],
                "iou_band_min": band_iou(grids[b][k], grids[a][k], lay.vmax, BAND)["min"],
                "rmse": compare(grids[b][k], grids[a][k], lay.vmax)["rmse"]}
            for k in grids[a]}
    write_text_atomic(out_json, json.dumps(out, indent=1, sort_keys=True, default=float)
                      + "\n")
    return out


def references_report(ref_dir, out_md) -> str:
    """results/references/report.md: what the reference is and why the cross-check uses it,
    every stored reference's St, Cd, periods and set-up against the literature, the URANS
    mesh study."""
    from cfd.openfoam.urans import LITERATURE
    from cfd.references import LAYOUTS

    ref_dir = Path(ref_dir)
    lit = LITERATURE
    lines = [
        "# The RANS references of the cross-check", "",
        "The cross-check's reference is the time mean of an unsteady RANS run (pimpleFoam, "
        "k-ω SST) over whole shedding periods, not a steady simpleFoam run: at Re ≈ 2.4e6 the "
        "steady runs never reach their residual targets and settle lopsided for symmetric "
        "layouts, while the flow sheds vortices; the mean of the unsteady run is the flow a "
        "vehicle meets on average (data/references/README.md).", "",
        f"Literature for a smooth cylinder: experiment ({lit['experiment']['source']}): Cd "
        f"{lit['experiment']['cd_supercritical_below_3.5e6'][0]}–"
        f"{lit['experiment']['cd_supercritical_below_3.5e6'][1]} below Re 3.5e6, "
        f"{lit['experiment']['cd_above_3.5e6']} above with St "
        f"{lit['experiment']['strouhal_above_3.5e6']}; 2D URANS ({lit['urans_2d']['source']}):"
        f" Cd {lit['urans_2d']['cd'][0]}–{lit['urans_2d']['cd'][1]}, St "
        f"{lit['urans_2d']['strouhal'][0]}–{lit['urans_2d']['strouhal'][1]}.", "",
        "| layout | role | set-up | cells | St | Cd | Cl amplitude, first → last quarter | "
        "whole periods averaged | y+ mean | pimpleFoam CPU s |",
        "|---|---|---|---|---|---|---|---|---|---|"]
    for name in LAYOUTS:
        js = ref_dir / f"{name}.json"
        if not js.is_file():
            lines.append(f"| {name} | {LAYOUTS[name].role} | missing | | | | | | | |")
            continue
        p = json.loads(js.read_text())
        setup = reference_setup(p)
        st = p.get("strouhal")
        a0, a1 = p.get("cl_amplitude_first_quarter"), p.get("cl_amplitude_last_quarter")
        amp = "—" if a0 is None or a1 is None else f"{a0:.3f} → {a1:.3f}"
        yp = (p.get("y_plus") or {}).get("mean")
        n = p.get("whole_periods_averaged")
        n = (f"{p['averaged_periods']:.1f} ({'whole' if p.get('whole_periods') else 'not whole'})"
             if n is None else f"{n}")
        lines.append(
            f"| {name} | {p['role']} | {setup} | {p['mesh']['cells']} | "
            f"{'—' if st is None else f'{st:.3f}'} | {p['cd_mean']:.3f} | {amp} | {n} | "
            f"{'—' if yp is None else f'{yp:.0f}'} | "
            f"{p['seconds'].get('cpu_pimpleFoam', float('nan')):.0f} |")
    for study in (ref_dir / f"urans_mesh_study{s}.json" for s in ("", "_tandem_3d")):
        if not study.is_file():
            continue
        m = json.loads(study.read_text())
        lines += ["", f"## URANS mesh study ({m['layout']})", "",
                  "| level | cells | St | Cd | y+ mean | whole periods | mirror IoU m5 |",
                  "|---|---|---|---|---|---|---|"]
        for lv, r in sorted(m["levels"].items(), key=lambda kv: kv[1]["cells"]):
            st, yp = r.get("strouhal"), (r.get("y_plus") or {}).get("mean")
            lines.append(f"| {lv} | {r['cells']} | {'—' if st is None else f'{st:.3f}'} | "
                         f"{r['cd_mean']:.3f} | {'—' if yp is None else f'{yp:.0f}'} |"
                         f" {r.get('whole_periods_averaged')} | {r['mirror_iou']['m5']:.2f} |")
        lines += ["", "| change (planning grid) | IoU m5 | min IoU m5 ±4 % | RMSE m5 (m/s) | "
                  "IoU m1 | RMSE m1 (m/s) |", "|---|---|---|---|---|---|"]
        for pair, c in m["changes"].items():
            lines.append(f"| {pair} | {c['m5']['iou']:.3f} | {c['m5']['iou_band_min']:.3f} | "
                         f"{c['m5']['rmse']:.4f} | {c['m1']['iou']:.3f} | "
                         f"{c['m1']['rmse']:.4f} |")
    text = "\n".join(lines) + "\n"
    write_text_atomic(out_md, text)
    return text


def steady_against_urans(lay, work_dir, levels, level, urans_grids, setup=None,
                         iterations: int = 1500, average_last: int = 500) -> dict:
    """Steady simpleFoam (same set-up, same mesh level) against the URANS mean."""
    from cfd.crosscheck import mirror_iou
    from cfd.openfoam import run_openfoam
    from cfd.openfoam.urans import Setup
    from cfd.references import BAND, planning_grids

    _, ms, ns = next(lv for lv in levels if lv[0] == level)
    t0 = time.perf_counter()
    flow = run_openfoam(lay.domain(), Path(work_dir) / f"{level}.steady", ms, near_size=ns,
                        iterations=iterations, average_last=average_last,
                        setup=setup or Setup())
    g = planning_grids(flow, lay)
    md = flow.metadata
    return {"level": level, "solver": "simpleFoam", "cells": md["cells"],
            "iterations": iterations, "average_last": average_last,
            "converged": md["converged"], "final_residuals": md["final_residuals"],
            "seconds": time.perf_counter() - t0,
            "mirror_iou_steady": {k: mirror_iou(g[k], lay.vmax) for k in g},
            "steady_vs_urans": {
                k: {"iou": compare(urans_grids[k], g[k], lay.vmax)["iou"],
                    "iou_band_min": band_iou(urans_grids[k], g[k], lay.vmax, BAND)["min"],
                    "rmse": compare(urans_grids[k], g[k], lay.vmax)["rmse"]} for k in g}}


def compare(g_ref, g_cand, vmax):
    from cfd.crosscheck import compare_grids

    return compare_grids(g_ref, g_cand, vmax)


#: Rows (1-based) of the start (column n − 1, downstream) and goal (column 2, upstream) cells:
#: every start row with every goal row, 25 pairs across the window against the current.
PAIR_ROWS = (3, 9, 15, 21, 27)


def reference_stage(name: str, case_dir, out_dir, mesh_size: float = 1.0,
                    near_size: float = 0.1, transient: float | None = None,
                    periods: int | None = None, timeout: float | None = None,
                    setup=None) -> dict:
    """Run the URANS reference of layout `name` (`cfd.openfoam.urans.run_urans`, `setup`
    default `cfd.openfoam.urans.Setup()`) and store it on its planning grids with its
    provenance in `out_dir` (`cfd.references`)."""
    import hashlib

    from cfd.crosscheck import compare_grids
    from cfd.openfoam import urans
    from cfd.references import layout, planning_grids, raster, write_reference

    lay = layout(name)
    kw = {k: v for k, v in (("transient", transient), ("periods", periods), ("setup", setup))
          if v is not None}
    flow = urans.run_urans(lay.domain(), case_dir, mesh_size, near_size, timeout=timeout, **kw)
    halves = flow.metadata.pop("halves")
    grids = planning_grids(flow, lay)
    agree = {}
    parts = [planning_grids(type(flow)(flow.points, h, flow.metadata, mesh=flow.mesh), lay)
             for h in halves]
    for key in grids:
        r = compare_grids(parts[0][key], parts[1][key], lay.vmax)
        agree[key] = {"iou": r["iou"], "rmse": r["rmse"]}
    md = flow.metadata
    msh = Path(case_dir) / "mesh.msh"
    prov = {k: md[k] for k in (
        "solver", "kind", "turbulence", "openfoam_version", "openfoam_build", "nu",
        "inlet_intensity", "inlet_k", "inlet_omega", "inlet_length_scale", "start", "max_co",
        "schemes", "time_steps", "transient_end", "averaging_window", "period_transient",
        "period", "averaged_periods", "whole_periods", "strouhal", "strouhal_signal", "cd_mean",
        "cl_rms",
        "cl_amplitude_first_period", "cl_amplitude_last_period", "cl_amplitude_first_quarter",
        "cl_amplitude_last_quarter", "final_residuals",
        "literature", "seconds", "reynolds", "setup", "upstream_turbulence", "y_plus",
        "averaging_window_crossings", "periods_asked", "whole_periods_averaged",
        "force_normalisation", "cd_mean_forceCoeffs")}
    prov.update({
        "layout": name, "role": lay.role, "note": lay.note, "domain": _domain_dict(lay.domain()),
        "mirror_symmetric": lay.mirror_symmetric, "window": list(lay.window()), "n": 30,
        "vmax": lay.vmax, "raster_spacing": 0.25,
        "mesh": {"mesh_size": mesh_size, "near_size": near_size, "cells": md["cells"],
                 "thickness": md["thickness"],
                 "boundary_layer": md["setup"]["boundary_layer"],
                 "builder": ("cfd.openfoam.case.write_msh: cfd.mesh.build_geometry with wall "
                             "layers, extruded one layer (the builtin reads the same file)"
                             if md["setup"]["boundary_layer"] else
                             "cfd.mesh.build_geometry extruded one layer (cfd.openfoam); "
                             "cfd.mesh.mesh_domain(thickness=D/2) gives the same cells"),
                 "msh_sha256": hashlib.sha256(msh.read_bytes()).hexdigest()
                 if msh.is_file() else None},
        "halves_agreement": agree,
    })
    write_reference(out_dir, name, grids, raster(flow, lay), prov)
    if md["setup"]["boundary_layer"] and msh.is_file():
        import gzip

        from pierpath.ground.files import atomic_path

        with atomic_path(Path(out_dir) / f"{name}.msh.gz") as tmp:
            Path(tmp).write_bytes(gzip.compress(msh.read_bytes(), 9, mtime=0))
    return prov


def _domain_dict(domain) -> dict:
    return {"length": domain.length, "width": domain.width, "inlet_speed": domain.inlet_speed,
            "piers": [{"x": p.x, "y": p.y, "d": p.d} for p in domain.piers]}


def reference_pairs(n: int = 30) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    return [((n - 1, a), (2, b)) for a in PAIR_ROWS for b in PAIR_ROWS]


def fly_on_reference(plan_grid, ref_grid, vmax: float, pairs=None,
                     threshold_deg: float = DEFAULT_THRESHOLD_DEG) -> dict:
    """Plan `exact-time` on `plan_grid`, fly each path on `ref_grid` (see the module docstring).

    Returns {"pairs": [...per pair...], "share_flyable", "mean_time_ratio", "max_time_ratio",
    "n_pairs", "n_flyable"}. A pair whose reference optimum does not exist is left out.
    """
    from planning.exact import NoPath, time_optimal_path
    from planning.flight import fly

    pairs = reference_pairs(ref_grid.shape[0]) if pairs is None else pairs
    recs = []
    for start, goal in pairs:
        if any(ref_grid.obstacle[c[0] - 1, c[1] - 1] or plan_grid.obstacle[c[0] - 1, c[1] - 1]
               for c in (start, goal)):
            continue
        try:
            best = time_optimal_path(ref_grid, start, goal, vmax).travel_time_s
        except NoPath:
            continue
        rec = {"start": list(start), "goal": list(goal), "reference_optimum_s": best}
        try:
            plan = time_optimal_path(plan_grid, start, goal, vmax)
        except NoPath:
            rec.update(planned=False, flyable=False, time_s=None, ratio=None)
            recs.append(rec)
            continue
        flight = fly(ref_grid, plan.path, vmax, threshold_deg)
        ok, t = flight.flyable, flight.travel_time_s
        rec.update(planned=True, flyable=ok, time_s=t if ok else None,
                   ratio=t / best if ok else None,
                   paper_rule_breaks=len(flight.paper_rule_infeasible_segments))
        recs.append(rec)
    ratios = [r["ratio"] for r in recs if r["ratio"] is not None]
    n_fly = sum(r["flyable"] for r in recs)
    return {"pairs": recs, "n_pairs": len(recs), "n_flyable": n_fly,
            "share_flyable": n_fly / len(recs) if recs else None,
            "mean_time_ratio": float(np.mean(ratios)) if ratios else None,
            "max_time_ratio": float(np.max(ratios)) if ratios else None}


def band_iou(g_ref, g_cand, vmax: float, band) -> dict:
    """Strong-cell IoU at vmax·(1 + b) for every b of `band`, and its minimum."""
    from cfd.crosscheck import compare_grids

    values = [compare_grids(g_ref, g_cand, vmax * (1.0 + b))["iou"] for b in band]
    return {"values": values, "min": float(min(values))}


def reference_mesh(lay, prov: dict, msh_path, ref_dir=REFERENCES) -> Path:
    """The reference's gmsh mesh, checked by its cell count.

    A mesh with wall layers (``mesh.boundary_layer``) is the stored ``<name>.msh.gz`` (checked
    by its sha256): gmsh's wall-layer meshes are not reproducible from process to process
    (two variants of 20 762 and 20 818 prisms measured for one layout). The others are
    regenerated by `cfd.mesh.mesh_domain`: either way the builtin solves on the reference's
    cells."""
    import gzip
    import hashlib

    mesh = prov["mesh"]
    dom = lay.domain()
    if mesh.get("boundary_layer"):
        stored = Path(ref_dir) / f"{lay.name}.msh.gz"
        if not stored.is_file():
            raise UserError(f"reference {lay.name}: no stored mesh {stored}")
        data = gzip.decompress(stored.read_bytes())
        if mesh.get("msh_sha256") and hashlib.sha256(data).hexdigest() != mesh["msh_sha256"]:
            raise UserError(f"{stored}: not the reference's mesh (sha256 differs)")
        Path(msh_path).parent.mkdir(parents=True, exist_ok=True)
        Path(msh_path).write_bytes(data)
        n_cells = _count_msh_cells(msh_path)
    else:
        from cfd.mesh import mesh_domain

        n_cells = mesh_domain(dom, mesh["mesh_size"], near_size=mesh["near_size"],
                              thickness=max(p.d for p in dom.piers) / 2.0, msh_path=msh_path,
                              msh_version=2.2).n_cells
    if n_cells != mesh["cells"]:
        raise UserError(f"reference {lay.name}: the regenerated mesh has {n_cells} cells, "
                        f"the reference's {mesh['cells']} (another gmsh version?)")
    return Path(msh_path)


def _count_msh_cells(path) -> int:
    import meshio

    return sum(len(c.data) for c in meshio.read(path).cells
               if c.type in ("wedge", "hexahedron"))


def crosscheck_layout(name: str, ref_dir, wake, work_dir, out_png=None) -> dict:
    """Builtin (`wake`) against the stored reference `name` on its planning grids."""
    from cfd.builtin import solve_builtin
    from cfd.crosscheck import compare_grids, plot_comparison
    from cfd.references import BAND, layout, planning_grids, read_reference

    lay = layout(name)
    refs, fine, prov = read_reference(ref_dir, name, symmetrize=True)
    raw, _, _ = read_reference(ref_dir, name, symmetrize=False)
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    t0, c0 = time.perf_counter(), time.process_time()
    msh = reference_mesh(lay, prov, work_dir / f"{name}.msh", ref_dir)
    t_mesh, c_mesh = time.perf_counter() - t0, time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    flow = solve_builtin(lay.domain(), msh_path=msh, wake=wake)
    t_solve, c_solve = time.perf_counter() - t0, time.process_time() - c0
    cand = planning_grids(flow, lay)
    vmax = lay.vmax
    out = {"layout": name, "role": lay.role, "note": lay.note, "vmax": vmax,
           "reference": {k: prov.get(k) for k in (
               "solver", "kind", "turbulence", "mesh", "averaging_window", "averaged_periods",
               "strouhal", "cd_mean", "mirror_symmetric", "seconds")},
           "builtin_cells": int(flow.metadata["n_plane_cells"]),
           "builtin_seconds": t_mesh + t_solve, "builtin_solve_seconds": t_solve,
           "grids": {}}
    ref_seconds = prov.get("seconds") or {}
    out["builtin_cpu_seconds"] = c_mesh + c_solve
    out["builtin_solve_cpu_seconds"] = c_solve
    # wall times with meshing on both sides (this machine's load varies), and the solvers'
    # own CPU times (pimpleFoam's ExecutionTime against the builtin's solve from the .msh)
    out["speed_ratio"] = (ref_seconds["wall"] / (t_mesh + t_solve)
                          if ref_seconds.get("wall") else None)
    out["speed_ratio_cpu"] = (ref_seconds["cpu_pimpleFoam"] / c_solve
                              if ref_seconds.get("cpu_pimpleFoam") else None)
    for key in refs:
        r = compare_grids(refs[key], cand[key], vmax)
        b = band_iou(refs[key], cand[key], vmax, BAND)
        entry = {"iou": r["iou"], "iou_band_min": b["min"], "iou_band": b["values"],
                 "rmse": r["rmse"], "speed_rmse": r["speed_rmse"], "speed_bias": r["speed_bias"],
                 "strong_reference": r["strong_reference"],
                 "strong_candidate": r["strong_candidate"], "strong_both": r["strong_both"],
                 "iou_raw_reference": compare_grids(raw[key], cand[key], vmax)["iou"]}
        if key == "m5":
            entry["fly"] = fly_on_reference(cand[key], refs[key], vmax)
        out["grids"][key] = entry
    if out_png is not None:
        plot_comparison(_raster_flow(fine, lay.window(), flow.metadata["piers"]), flow,
                        refs["m5"], cand["m5"], out_png, vmax, titles=("reference", "builtin"))
    return out


def _raster_flow(fine, window, piers):
    """A FlowField of the reference's stored raster (cell centres of its h-spaced grid)."""
    from cfd.artifact import FlowField

    nx, ny = fine.shape[:2]
    x0, y0, x1, y1 = window
    xs = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    ys = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    vel = fine.reshape(-1, 2).astype(float)
    ok = np.all(np.isfinite(vel), axis=1)
    pts = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])[ok]
    return FlowField(pts, np.column_stack([vel[ok], np.zeros(ok.sum())]),
                     {"piers": piers, "ndim": 2, "source": "reference"})


def _row(r: dict) -> str:
    g5, g1 = r["grids"]["m5"], r["grids"]["m1"]
    fly = g5["fly"]
    ratio = "—" if fly["mean_time_ratio"] is None else f"{fly['mean_time_ratio']:.3f}"
    sp = "—" if r["speed_ratio"] is None else f"{r['speed_ratio']:.0f}×"
    cpu = "—" if r.get("speed_ratio_cpu") is None else f"{r['speed_ratio_cpu']:.0f}×"
    return (f"| {r['layout']} | {r['vmax']:.3f} | {g5['iou']:.3f} | {g5['iou_band_min']:.3f} | "
            f"{g1['iou']:.3f} | {g1['iou_band_min']:.3f} | {g5['rmse']:.3f} | "
            f"{g5['strong_reference']} / {g5['strong_candidate']} | "
            f"{fly['n_flyable']}/{fly['n_pairs']} | {ratio} | {r['builtin_seconds']:.1f} | {sp} | "
            f"{cpu} |")


HEADER = ("| layout | vmax (m/s) | IoU m5 | min IoU m5 ±4 % | IoU m1 | min IoU m1 ±4 % | "
          "RMSE m5 (m/s) | strong ref / builtin (m5) | flyable | time ratio | builtin s | "
          "speed-up (wall) | speed-up (CPU, solvers) |")


def crosscheck_stage(ref_dir, out_dir, wake, work_dir, names=None) -> list[dict]:
    """results/crosscheck/: report.md (training and validation tables), JSON, figures."""
    from cfd.references import LAYOUTS

    names = list(LAYOUTS) if names is None else names
    rows = []
    work_dir = Path(work_dir)
    with atomic_dir(out_dir) as tmp:
        for name in names:
            r = crosscheck_layout(name, ref_dir, wake, work_dir, out_png=tmp / f"{name}.png")
            (tmp / f"{name}.json").write_text(json.dumps(r, indent=1, sort_keys=True,
                                                         default=float) + "\n")
            rows.append(r)
        (tmp / "report.md").write_text(crosscheck_report(rows, names, ref_dir),
                                       encoding="utf-8")
    return rows


def crosscheck_report(rows, names, ref_dir) -> str:
    """report.md of the crosscheck: one table per role (training, then validation), the
    targets on the validation layouts, and the references' provenance."""
    lines = ["# Builtin solver against the RANS references", "",
             "Reference: time-averaged pimpleFoam URANS (k-ω SST), see data/references/ "
             "(provenance per layout). Both solvers on the same gmsh mesh. m5: the "
             "scenarios' planning grid (30 × 30 cells of 1 m, 5 × 5 sub-samples within 2 m "
             "of a pier); m1: plain cell centres. Mirror-symmetric layouts are compared with "
             "the mirror average of the reference (its symmetric mean). Fly: exact-time "
             "paths planned on the builtin grid and flown on the reference, 25 start/goal "
             "pairs across the window against the current; time ratio = flown time / the "
             "reference's own optimum (flyable pairs).", ""]
    lines += _setup_note(names, ref_dir)
    for role in ("training", "validation"):
        sel = [r for r in rows if r["role"] == role]
        if not sel:
            continue
        lines += [f"## {role.capitalize()} layouts", "", HEADER,
                  "|" + "---|" * (HEADER.count("|") - 1)]
        lines += [_row(r) for r in sel]
        lines.append("")
    lines += _targets(rows) + _reference_table(names, ref_dir)
    return "\n".join(lines)


def reference_setup(prov: dict) -> str:
    """'wall layers' for a reference of the fixed URANS set-up, 'legacy' for the first one."""
    return "wall layers" if (prov.get("mesh") or {}).get("boundary_layer") else "legacy"


def _setup_note(names, ref_dir) -> list[str]:
    """Which references come from which URANS set-up, when the committed set mixes them: the
    calibrated wake was fitted on the training references as they were when it was fitted."""
    from cfd.references import read_reference

    setups = {name: reference_setup(read_reference(ref_dir, name)[2]) for name in names}
    fixed = [n for n, s in setups.items() if s != "legacy"]
    if not fixed or len(fixed) == len(setups):
        return []
    return [f"**Mixed reference set.** Recomputed with the fixed URANS set-up (wall layers, "
            f"inlet ν_t/ν = 10; data/references/README.md): {', '.join(fixed)}. The others "
            f"are still the legacy set-up (triangles to the wall, single-pier Cd 0.13, "
            f"St 0.38). The calibrated wake was fitted on the legacy training references, so "
            f"its scores on the recomputed layouts measure it against a reference it was "
            f"not fitted to. Column `set-up` of the last table says which is which.", ""]


#: The targets of issue 14 on the validation layouts.
TARGETS = {"iou": 0.85, "iou_band_min": 0.75, "share_flyable": 0.95, "mean_time_ratio": 1.05,
           "speed_ratio": 50.0}


def _targets(rows) -> list[str]:
    val = [r for r in rows if r["role"] == "validation"]
    if not val:
        return []
    g5 = [r["grids"]["m5"] for r in val]
    n_pairs = sum(g["fly"]["n_pairs"] for g in g5)
    n_fly = sum(g["fly"]["n_flyable"] for g in g5)
    ratios = [p["ratio"] for g in g5 for p in g["fly"]["pairs"] if p["ratio"] is not None]
    speed = [r["speed_ratio_cpu"] for r in val if r.get("speed_ratio_cpu")]
    checks = [
        (f"strong-cell IoU (m5) ≥ {TARGETS['iou']} on each",
         ", ".join(f"{g['iou']:.2f}" for g in g5), all(g["iou"] >= TARGETS["iou"] for g in g5)),
        (f"its minimum over vmax ±4 % ≥ {TARGETS['iou_band_min']}",
         ", ".join(f"{g['iou_band_min']:.2f}" for g in g5),
         all(g["iou_band_min"] >= TARGETS["iou_band_min"] for g in g5)),
        (f"builtin-planned paths flyable on the reference ≥ {TARGETS['share_flyable']:.0%}",
         f"{n_fly}/{n_pairs}", n_pairs > 0 and n_fly / n_pairs >= TARGETS["share_flyable"]),
        (f"mean travel-time ratio ≤ {TARGETS['mean_time_ratio']}",
         f"{np.mean(ratios):.3f}" if ratios else "—",
         bool(ratios) and float(np.mean(ratios)) <= TARGETS["mean_time_ratio"]),
        (f"builtin ≥ {TARGETS['speed_ratio']:.0f}× faster (CPU, same mesh)",
         ", ".join(f"{v:.0f}×" for v in speed),
         bool(speed) and min(speed) >= TARGETS["speed_ratio"]),
    ]
    out = ["## Targets on the validation layouts", "", "| target | value | met |",
           "|---|---|---|"]
    out += [f"| {t} | {v} | {'yes' if ok else 'no'} |" for t, v, ok in checks]
    return [*out, ""]


def _reference_table(names, ref_dir) -> list[str]:
    from cfd.references import read_reference

    out = ["## The references", "",
           "Time-averaged pimpleFoam (k-ω SST) over whole shedding periods (set-up 'wall "
           "layers': quad wall layers, inlet ν_t/ν 10, a potentialFoam start; 'legacy': the "
           "first set-up, triangles to the wall); the steady simpleFoam runs never reach their "
           "residual targets at this Reynolds number (data/references/README.md). Halves: RMSE "
           "between the means of the window's two halves on the m5 grid (the mean's own "
           "statistical uncertainty: a builtin closer to the reference than this cannot be "
           "told apart from it); mirror IoU: the raw mean's strong cells (m5) against their "
           "mirror image (symmetric layouts).", "",
           "| layout | set-up | cells | St | Cd | periods averaged | whole periods | "
           "halves RMSE (m/s) | mirror IoU (raw) | pimpleFoam CPU s |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for name in names:
        grids, _, prov = read_reference(ref_dir, name)
        mirror = "—"
        if prov.get("mirror_symmetric"):
            g = grids["m5"]
            strong = ~g.obstacle & at_least_vmax(g.speed, prov["vmax"])
            union = int((strong | strong[:, ::-1]).sum())
            mirror = f"{(strong & strong[:, ::-1]).sum() / union:.2f}" if union else "1.00"
        st = prov.get("strouhal")
        out.append(f"| {name} | {reference_setup(prov)} | {prov['mesh']['cells']} | "
                   f"{'—' if st is None else f'{st:.3f}'} | {prov['cd_mean']:.3f} | "
                   f"{prov['averaged_periods']:.1f} | "
                   f"{'yes' if prov.get('whole_periods') else 'no'}"
                   f" | {prov['halves_agreement']['m5']['rmse']:.4f} | {mirror} | "
                   f"{prov['seconds'].get('cpu_pimpleFoam', float('nan')):.0f} |")
    return [*out, ""]
