"""Benchmark of the builtin flow source on the paper's tandem domain (128 m × 60 m).

Mesh and solve time and peak memory at three mesh sizes (about 20k, 80k and 300k cells; the
paper's Fluent mesh had 317,226), and the strong-current figures the lead compares against
OpenFOAM: peak speed and the number of 1 m cells with speed ≥ 1.3 m/s in the 30 × 30 m window
x 24..54, y 15..45, without the wake, with the textbook law and variants, and with the
calibrated wake (`CALIBRATED_WAKE`, the default).

    python benchmarks/bench_cfd.py [--sizes 1.0 0.5 0.25] [--repeat 1]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import numpy as np

from cfd.builtin import CALIBRATED_WAKE, WakeParams, solve_builtin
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=float, nargs="+", default=[1.0, 0.5, 0.25])
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    domain = tandem_piers()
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


if __name__ == "__main__":
    main()
