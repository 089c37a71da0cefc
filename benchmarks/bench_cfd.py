"""Benchmark of the builtin flow source on the paper's tandem domain (128 m × 60 m).

First the headline row (`--headline`, default mesh size 0.25 m: about 335k cells, the paper's
317,226): potential flow (`wake=None`) including meshing, in memory (`solve_builtin(domain,
mesh_size=…)`: gmsh, FV operators, LU, GMRES, the FlowField) and through the .msh file
(`mesh_domain(msh_path=…)` then `solve_builtin(msh_path=…)`, as the workflow does), and the
calibrated wake in memory; medians of `--repeat` runs. It ends the output as one line
``SUMMARY builtin_335k_cells=… builtin_335k_total_s=… mesh_s=… solve_s=… file_total_s=…
calibrated_total_s=… builtin_335k_cpu_s=… mesh_cpu_s=… file_total_cpu_s=…`` (wall seconds;
the ``_cpu_s`` ones are this process's CPU seconds, steadier on a busy machine).

Then mesh and solve time and peak memory at three mesh sizes (about 20k, 80k and 300k cells; the
paper's Fluent mesh had 317,226), and the strong-current figures the lead compares against
OpenFOAM: peak speed and the number of 1 m cells with speed ≥ 1.3 m/s in the 30 × 30 m window
x 24..54, y 15..45, without the wake, with the textbook law and variants, and with the
calibrated wake (`CALIBRATED_WAKE`, the default).

    python benchmarks/bench_cfd.py [--headline 0.25] [--sizes 1.0 0.5 0.25] [--repeat 1]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import numpy as np

from cfd.builtin import CALIBRATED_WAKE, BuiltinSolver, WakeParams, solve_builtin
from cfd.geometry import tandem_piers
from cfd.mesh import mesh_domain

#: A near-wake displacement variant (see WakeParams.near_factor), for comparison only.
NEAR_WAKE = WakeParams(near_factor=4.0, x_origin=4.0, near_length=4.0)


def window_counts(flow, vmax=1.3, x0=24.0, y0=15.0, n=30):
    """Peak speed in the window and the number of 1 m cells with speed ≥ vmax.

    A 1 m cell takes the speed of the mesh cell containing its centre (0 inside a pier).
    """
    xs = x0 + 0.5 + np.arange(n)
    ys = y0 + 0.5 + np.arange(n)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    probe = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    cells = np.asarray(flow.mesh.find_containing_cell(probe))
    speed = np.where(cells >= 0, flow.speed[np.maximum(cells, 0)], 0.0)
    pts = flow.points
    inside = ((pts[:, 0] >= x0) & (pts[:, 0] <= x0 + n) & (pts[:, 1] >= y0)
              & (pts[:, 1] <= y0 + n))
    return float(flow.speed[inside].max()), int(np.sum(speed >= vmax))


def headline(domain, h: float, repeat: int) -> dict:
    """Seconds of the builtin potential solve including meshing (see the module docstring)."""
    BuiltinSolver(domain, mesh_size=2.0).solve(None)          # imports, caches
    rows = {k: [] for k in ("total", "mesh", "solve", "file", "calibrated", "total_cpu",
                            "mesh_cpu", "file_cpu")}
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        solver = BuiltinSolver(domain, mesh_size=h)
        flow = solver.solve(None)
        rows["total"].append(time.perf_counter() - t0)
        rows["total_cpu"].append(time.process_time() - c0)
        rows["mesh"].append(solver.mesh_seconds)
        rows["mesh_cpu"].append(solver.mesh_cpu_seconds)
        rows["solve"].append(rows["total"][-1] - solver.mesh_seconds)
        cells = flow.metadata["n_cells"]
        c0, t0 = time.process_time(), time.perf_counter()
        info = mesh_domain(domain, h, msh_path=f"/tmp/bench_cfd_headline_{h:g}.msh")
        solve_builtin(domain, msh_path=info.msh_path, wake=None)
        rows["file"].append(time.perf_counter() - t0)
        rows["file_cpu"].append(time.process_time() - c0)
        t0 = time.perf_counter()
        solve_builtin(domain, mesh_size=h, wake=CALIBRATED_WAKE)
        rows["calibrated"].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"headline: mesh size {h:g} m, {cells} cells, potential flow, median of {repeat}")
    print(f"  in memory: total {med['total']:.2f} s wall, {med['total_cpu']:.2f} s CPU (gmsh "
          f"{med['mesh']:.2f} s wall, {med['mesh_cpu']:.2f} s CPU; solve {med['solve']:.2f} s "
          f"wall; {flow.metadata['gmres_iterations']} GMRES iterations, "
          f"{flow.metadata['linear_solver']})")
    print(f"  through the .msh file: {med['file']:.2f} s wall, {med['file_cpu']:.2f} s CPU; "
          f"calibrated wake in memory: {med['calibrated']:.2f} s wall", flush=True)
    return {"builtin_335k_cells": cells, "builtin_335k_total_s": round(med["total"], 3),
            "mesh_s": round(med["mesh"], 3), "solve_s": round(med["solve"], 3),
            "file_total_s": round(med["file"], 3),
            "calibrated_total_s": round(med["calibrated"], 3),
            "builtin_335k_cpu_s": round(med["total_cpu"], 3),
            "mesh_cpu_s": round(med["mesh_cpu"], 3), "file_total_cpu_s": round(med["file_cpu"], 3)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--headline", type=float, default=0.25,
                    help="mesh size (m) of the headline row; 0 skips it")
    ap.add_argument("--sizes", type=float, nargs="*", default=[1.0, 0.5, 0.25])
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    domain = tandem_piers()
    summary = headline(domain, args.headline, args.repeat) if args.headline > 0 else {}
    print(f"tandem domain {domain.length:g} × {domain.width:g} m, D = {domain.piers[0].d:g} m, "
          f"inlet {domain.inlet_speed:g} m/s")
    print(f"{'mesh_size':>9} {'cells':>8} {'mesh s':>7} {'solve s':>8} {'total s':>8} "
          f"{'peak RSS MB':>11} {'mass err':>9} {'gmres':>5}")
    results = {}
    for h in args.sizes:
        tm, ts = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            info = mesh_domain(domain, h, msh_path=f"/tmp/bench_cfd_{h:g}.msh")
            t1 = time.perf_counter()
            flow = solve_builtin(domain, msh_path=info.msh_path, wake=WakeParams())
            t2 = time.perf_counter()
            tm.append(t1 - t0)
            ts.append(t2 - t1)
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        m, s = statistics.median(tm), statistics.median(ts)
        print(f"{h:9.3g} {info.n_cells:8d} {m:7.2f} {s:8.2f} {m + s:8.2f} {rss:11.0f} "
              f"{flow.metadata['mass_balance_error']:9.1e} {flow.metadata['gmres_iterations']:5d}")
        results[h] = info.msh_path
    print("\nstrong current (speed >= 1.3 m/s) in x 24..54, y 15..45, 1 m cells:")
    print(f"{'mesh_size':>9} {'variant':>24} {'peak m/s':>9} {'cells>=1.3':>10}")
    for h, msh in results.items():
        for name, wake in (("potential (no wake)", None),
                           ("wake, no displacement", WakeParams(conserve_mass=False)),
                           ("wake (mass-conserving)", WakeParams()),
                           ("wake + near-wake x4", NEAR_WAKE),
                           ("calibrated (the default)", CALIBRATED_WAKE)):
            flow = solve_builtin(domain, msh_path=msh, wake=wake)
            peak, count = window_counts(flow)
            print(f"{h:9.3g} {name:>24} {peak:9.3f} {count:10d}")
    print("SUMMARY " + " ".join(f"{k}={v}" for k, v in summary.items()))


if __name__ == "__main__":
    main()
