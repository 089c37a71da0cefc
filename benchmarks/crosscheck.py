"""Cross-check of the builtin solver against OpenFOAM, and calibration of the wake constants.

1. OpenFOAM (simpleFoam, k-ω SST) once on the paper's tandem domain (section 4.1.1, inlet
   1.2 m/s) at mesh_size 1.0; its FlowField is kept in benchmarks/out/ (``--reuse`` reads it).
2. The builtin solver on the same gmsh mesh size, compared on the tandem scenarios' planning
   grid (window x 18..48, y 15..45, n = 30, vmax 1.3 m/s; plain unit cells, m = 1, and the
   scenarios' m = 5 sub-samples within 2 m of a pier): defaults, then a coarse-to-fine search
   of WakeParams that maximizes the strong-cell IoU (mean of both grids; velocity RMSE breaks
   ties), on the tandem layout only.
3. With the calibrated constants fixed, the four-pier layout (window x 18..48, y 13..43,
   vmax 1.4 and 1.3) as an out-of-sample check.

Prints every figure; writes the side-by-side PNGs and a JSON summary to benchmarks/out/.

    python benchmarks/crosscheck.py [--reuse] [--iterations 2000] [--average-last 500]
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from cfd.artifact import read_flow, write_flow
from cfd.builtin import WakeParams, solve_builtin
from cfd.crosscheck import compare_grids, plot_comparison, resample_pair
from cfd.geometry import four_piers, tandem_piers
from cfd.mesh import mesh_domain
from cfd.openfoam import openfoam_available, run_openfoam
from pierpath.ground.files import write_text_atomic

OUT = Path(__file__).resolve().parent / "out"
MESH_SIZE = 1.0
N = 30
TANDEM_WINDOW = (18.0, 15.0, 48.0, 45.0)
FOUR_WINDOW = (18.0, 13.0, 48.0, 43.0)
GRIDS = {"m1": {"m": 1, "near": None}, "m5": {"m": 5, "near": 2.0}}


def openfoam_flow(name, domain, args):
    """The OpenFOAM FlowField of `domain` (reused from OUT with --reuse), with its wall time."""
    path = OUT / f"{name}_openfoam_ms{MESH_SIZE:g}.vtu"
    if args.reuse and path.is_file():
        flow = read_flow(path)
        print(f"{name}: reusing {path.name}")
    else:
        if not openfoam_available():
            raise SystemExit("OpenFOAM not installed (apt-get install -y openfoam)")
        t0 = time.perf_counter()
        flow = run_openfoam(domain, OUT / f"case_{name}", MESH_SIZE, iterations=args.iterations,
                            average_last=args.average_last)
        flow.metadata["wall_seconds"] = time.perf_counter() - t0
        write_flow(path, flow)
    md = flow.metadata
    print(f"{name}: OpenFOAM {md['cells']} cells, {md['iterations_run']} iterations "
          f"(average of the last {md['average_last']}, field {md['field']}), converged "
          f"{md['converged']}, final residuals "
          + ", ".join(f"{k} {v:.1e}" for k, v in md["final_residuals"].items())
          + f"; wall {md['wall_seconds']:.1f} s (simpleFoam {md['seconds']['simpleFoam']:.1f} s)"
          f", peak {flow.speed.max():.3f} m/s")
    return flow


def builtin_times(domain, msh, wake, repeats=3):
    """Median seconds of the builtin: with in-memory gmsh meshing, and the solve from `msh`."""
    full, solve = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        solve_builtin(domain, mesh_size=MESH_SIZE, wake=wake)
        full.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        solve_builtin(domain, msh_path=msh, wake=wake)
        solve.append(time.perf_counter() - t0)
    return statistics.median(full), statistics.median(solve)


class Evaluator:
    """IoU / RMSE of the builtin field for given WakeParams against fixed reference grids."""

    def __init__(self, ref, domain, msh, window, vmax):
        self.ref, self.domain, self.msh, self.window, self.vmax = ref, domain, msh, window, vmax
        self.cache = {}
        self.ref_grids = {k: resample_pair(ref, ref, window, N, **g)[0] for k, g in GRIDS.items()}

    def grids(self, flow):
        return {k: resample_pair(self.ref, flow, self.window, N, **g)[1]
                for k, g in GRIDS.items()}

    def __call__(self, wake):
        key = tuple(sorted(asdict(wake).items()))
        if key not in self.cache:
            flow = solve_builtin(self.domain, msh_path=self.msh, wake=wake)
            res = {k: compare_grids(self.ref_grids[k], g, self.vmax)
                   for k, g in self.grids(flow).items()}
            self.cache[key] = res
        return self.cache[key]


def score(res):
    """Search objective: the mean strong-cell IoU of both grids, then the lower RMSE (m = 1)."""
    return (round(0.5 * (res["m1"]["iou"] + res["m5"]["iou"]), 6), -res["m1"]["rmse"])


def symmetric_ceiling(grid_ref, vmax, axis_y):
    """Best IoU any field symmetric about y = axis_y can reach against the reference grid."""
    free = ~grid_ref.obstacle
    strong = free & (grid_ref.speed >= vmax)
    ys = grid_ref.origin[1] + (np.arange(grid_ref.shape[1]) + 0.5) * grid_ref.cell_size
    mirror = np.argmin(np.abs(ys[None, :] - (2 * axis_y - ys[:, None])), axis=1)
    sym = strong | strong[:, mirror]
    return float((sym & strong).sum() / (sym | strong).sum())


def line(label, res):
    a, b = res["m1"], res["m5"]
    return (f"{label:<28} m=1: IoU {a['iou']:.3f} ({a['strong_both']}/{a['strong_union']}; "
            f"OF {a['strong_reference']}, builtin {a['strong_candidate']}) RMSE "
            f"{a['rmse']:.4f} | m=5: IoU {b['iou']:.3f} ({b['strong_both']}/"
            f"{b['strong_union']}; OF {b['strong_reference']}, builtin "
            f"{b['strong_candidate']}) RMSE {b['rmse']:.4f}")


def search(ev, start):
    """Coarse grid over (cd, k_width, x_origin), then the near wake, then coordinate descent.

    max_deficit stays 1 (the wake may stagnate, as the RANS near wake does): a cap only
    lifts the slow wake core, which the strong-cell IoU cannot see but the flow rule does.
    """
    best = start
    n0 = len(ev.cache)
    for cd, k, xo in itertools.product((0.3, 0.5, 0.7, 1.0), (0.15, 0.25, 0.35, 0.5),
                                       (0.5, 1.0, 2.0, 4.0)):
        w = replace(best, cd=cd, k_width=k, x_origin=xo)
        if score(ev(w)) > score(ev(best)):
            best = w
    print(f"  stage 1 (cd × k_width × x_origin, {len(ev.cache) - n0} solves): {best}")
    base = best
    for nf, nl in itertools.product((1.0, 2.0, 4.0, 6.0), (0.5, 1.0, 3.0)):
        w = replace(base, near_factor=nf, near_length=nl)
        if score(ev(w)) > score(ev(best)):
            best = w
    print(f"  stage 2 (near wake; {len(ev.cache)} solves in all): {best}")
    steps = {"cd": 0.1, "k_width": 0.05, "x_origin": 0.5, "near_factor": 1.0,
             "near_length": 0.5}
    lower = {"cd": 0.05, "k_width": 0.05, "x_origin": 0.25, "near_factor": 1.0,
             "near_length": 0.25}
    for _ in range(3):
        improved = False
        for name, st in steps.items():
            for mult in (-1, 1, -0.5, 0.5):
                v = round(getattr(best, name) + mult * st, 4)
                if v < lower[name]:
                    continue
                w = replace(best, **{name: v})
                if score(ev(w)) > score(ev(best)):
                    best, improved = w, True
        if not improved:
            break
    print(f"  stage 3 (coordinate descent; {len(ev.cache)} solves in all): {best}")
    return best


def sensitivity(ev, wake, label):
    """IoU of both grids at vmax ± 0.05 m/s: how marginal the strong cells are."""
    flow = solve_builtin(ev.domain, msh_path=ev.msh, wake=wake)
    grids = ev.grids(flow)
    parts = []
    for v in (ev.vmax - 0.05, ev.vmax + 0.05):
        r = {k: compare_grids(ev.ref_grids[k], g, v) for k, g in grids.items()}
        parts.append(f"vmax {v:.2f}: m=1 {r['m1']['iou']:.3f}, m=5 {r['m5']['iou']:.3f}")
    print(f"  {label} threshold sensitivity: " + "; ".join(parts))


def figures(tag, ref, flow, window, vmax):
    out = []
    for k, g in GRIDS.items():
        g_ref, g_c = resample_pair(ref, flow, window, N, **g)
        path = OUT / f"crosscheck_{tag}_{k}_v{vmax:g}.png"
        plot_comparison(ref, flow, g_ref, g_c, path, vmax, titles=("OpenFOAM", "builtin"))
        out.append(path.name)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reuse", action="store_true",
                    help="read the OpenFOAM fields from benchmarks/out/ if they are there")
    ap.add_argument("--iterations", type=int, default=2000)
    ap.add_argument("--average-last", type=int, default=500)
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    summary = {}

    # ---------------------------------------------------------------- tandem: calibration
    tandem = tandem_piers()
    ref = openfoam_flow("tandem", tandem, args)
    msh = OUT / f"tandem_ms{MESH_SIZE:g}.msh"
    info = mesh_domain(tandem, MESH_SIZE, msh_path=msh)
    print(f"tandem: builtin mesh {info.n_cells} cells (OpenFOAM {ref.metadata['cells']})")
    ev = Evaluator(ref, tandem, msh, TANDEM_WINDOW, 1.3)
    default = WakeParams()
    res0 = ev(default)
    print(line("tandem, defaults", res0))
    print(line("tandem, potential flow", {
        k: compare_grids(ev.ref_grids[k], g, 1.3)
        for k, g in ev.grids(solve_builtin(tandem, msh_path=msh, wake=None)).items()}))
    t_search = time.perf_counter()
    best = search(ev, default)
    t_search = time.perf_counter() - t_search
    res1 = ev(best)
    print(f"search: {len(ev.cache)} builtin solves in {t_search:.0f} s")
    print(f"calibrated: {best}")
    print(line("tandem, calibrated", res1))
    sensitivity(ev, default, "defaults")
    sensitivity(ev, best, "calibrated")
    ceilings = {k: symmetric_ceiling(ev.ref_grids[k], 1.3, tandem.piers[0].y) for k in GRIDS}
    print("tandem: IoU ceiling of any field symmetric about the axis: "
          + ", ".join(f"{k} {v:.3f}" for k, v in ceilings.items()))
    for k in GRIDS:
        print(f"  {k} cells only OpenFOAM: {res1[k]['only_reference']}; only builtin: "
              f"{res1[k]['only_candidate']}")
    t_full, t_solve = builtin_times(tandem, msh, best)
    t_of = ref.metadata["wall_seconds"]
    t_sf = ref.metadata["seconds"]["simpleFoam"]
    print(f"time: OpenFOAM {t_of:.1f} s wall (simpleFoam {t_sf:.1f} s); builtin {t_full:.2f} s "
          f"with gmsh meshing, {t_solve:.2f} s from the .msh (median of 3); ratio "
          f"{t_of / t_full:.0f}x (both with meshing), {t_sf / t_solve:.0f}x (solvers only)")
    fb = solve_builtin(tandem, msh_path=msh, wake=best)
    f0 = solve_builtin(tandem, msh_path=msh, wake=default)
    figs = figures("tandem_calibrated", ref, fb, TANDEM_WINDOW, 1.3)
    figs += figures("tandem_default", ref, f0, TANDEM_WINDOW, 1.3)
    summary["tandem"] = {
        "default": {"wake": asdict(default), **{k: v for k, v in res0.items()}},
        "calibrated": {"wake": asdict(best), **{k: v for k, v in res1.items()}},
        "symmetric_ceiling": ceilings, "solves": len(ev.cache), "search_seconds": t_search,
        "openfoam_seconds": t_of, "simplefoam_seconds": t_sf, "builtin_seconds": t_full,
        "builtin_solve_seconds": t_solve, "ratio_with_meshing": t_of / t_full,
        "ratio_solvers": t_sf / t_solve, "peak_raw_openfoam": float(ref.speed.max()),
        "peak_raw_builtin": float(fb.speed.max()), "figures": figs,
    }

    # ---------------------------------------------------------- four piers: out of sample
    four = four_piers()
    ref4 = openfoam_flow("four", four, args)
    msh4 = OUT / f"four_ms{MESH_SIZE:g}.msh"
    mesh_domain(four, MESH_SIZE, msh_path=msh4)
    summary["four"] = {}
    for vmax in (1.4, 1.3):
        ev4 = Evaluator(ref4, four, msh4, FOUR_WINDOW, vmax)
        r0, r1 = ev4(default), ev4(best)
        print(line(f"four piers v{vmax:g}, defaults", r0))
        print(line(f"four piers v{vmax:g}, calibrated", r1))
        c4 = {k: symmetric_ceiling(ev4.ref_grids[k], vmax, 30.0) for k in GRIDS}
        print("  symmetric ceiling: " + ", ".join(f"{k} {v:.3f}" for k, v in c4.items()))
        summary["four"][f"v{vmax:g}"] = {"default": {k: v for k, v in r0.items()},
                                         "calibrated": {k: v for k, v in r1.items()},
                                         "symmetric_ceiling": c4}
        figs = figures("four_calibrated", ref4, solve_builtin(four, msh_path=msh4, wake=best),
                       FOUR_WINDOW, vmax)
        figs += figures("four_default", ref4, solve_builtin(four, msh_path=msh4, wake=default),
                        FOUR_WINDOW, vmax)
        summary["four"][f"v{vmax:g}"]["figures"] = figs
    t4_full, t4_solve = builtin_times(four, msh4, best)
    t4_of = ref4.metadata["wall_seconds"]
    print(f"four piers time: OpenFOAM {t4_of:.1f} s wall; builtin {t4_full:.2f} s with meshing, "
          f"{t4_solve:.2f} s from the .msh; ratio {t4_of / t4_full:.0f}x")
    summary["four"].update({"openfoam_seconds": t4_of, "builtin_seconds": t4_full,
                            "builtin_solve_seconds": t4_solve})
    write_text_atomic(OUT / "crosscheck_summary.json", json.dumps(summary, indent=1))
    print(f"figures and crosscheck_summary.json in {OUT}")


if __name__ == "__main__":
    main()
