"""Speed, memory and quality of the GA family on random block-obstacle maps.

Speed: median seconds and tracemalloc peak of one GAM run (population 50, 50 iterations) on
2D maps 20², 30², 60², 120² and 3D maps 20×20×5, 30×30×10, 60×60×20.
Quality: on random 30×30 maps (start (1,1), goal (30,30), ~20-30 % obstacles as rectangles)
the mean gap of each GA's length to the exact shortest 8-connected length (scipy csgraph
Dijkstra), the gap of E = D + S to the exact E optimum (`planning.exact`), the mean number of
inflection points and the mean convergence iteration.

Run: ``python benchmarks/bench_planning.py`` (``--quick`` for fewer maps and repeats).
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from pierpath.gridmap import GridMap
from planning.algorithms import GAParams, PathProblem, run_planner
from planning.costs import moves


def block_map(shape, rng, fraction=0.25, keep=()) -> GridMap:
    """Random axis-aligned rectangular blocks until about `fraction` of the cells are covered;
    the cells in `keep` (and their neighbours) stay free and connected to each other."""
    shape = tuple(shape)
    ndim = len(shape)
    obstacle = np.zeros(shape, dtype=bool)
    n = min(shape[:2])
    while obstacle.mean() < fraction:
        size = [int(rng.integers(1, max(2, n // 6) + 1)) for _ in range(ndim)]
        if ndim == 3:
            size[2] = int(rng.integers(1, shape[2] + 1))
        lo = [int(rng.integers(0, shape[a] - size[a] + 1)) for a in range(ndim)]
        obstacle[tuple(slice(lo[a], lo[a] + size[a]) for a in range(ndim))] = True
        for cell in keep:
            centre = np.array(cell) - 1
            obstacle[tuple(slice(max(c - 1, 0), c + 2) for c in centre)] = False
    gm = GridMap(obstacle=obstacle)
    if len(keep) >= 2:
        graph = grid_graph(gm)
        dist = dijkstra(graph, indices=int(gm.number(keep[0])))
        if not np.isfinite(dist[int(gm.number(keep[1]))]):
            return block_map(shape, rng, fraction, keep)
    return gm


def grid_graph(gm: GridMap) -> sparse.csr_matrix:
    """The 8/26-connected graph over free cells, edge weight = step length."""
    shape = np.array(gm.shape)
    cells = np.argwhere(~gm.obstacle)
    rows, cols, weights = [], [], []
    for m in moves(gm.ndim):
        dest = cells + m
        inside = np.all((dest >= 0) & (dest < shape), axis=1)
        src, dst = cells[inside], dest[inside]
        keep = ~gm.obstacle[tuple(dst.T)]
        rows.append(gm.number(src[keep] + 1))
        cols.append(gm.number(dst[keep] + 1))
        weights.append(np.full(int(keep.sum()), float(np.linalg.norm(m))))
    return sparse.csr_matrix((np.concatenate(weights), (np.concatenate(rows),
                                                        np.concatenate(cols))),
                             shape=(gm.n_cells, gm.n_cells))


def exact_length(gm: GridMap, start, goal) -> float:
    dist = dijkstra(grid_graph(gm), indices=int(gm.number(start)))
    return float(dist[int(gm.number(goal))])


def time_gam(shape, repeats, rng):
    corner = tuple(shape)
    start = (1,) * len(shape)
    seconds, peaks = [], []
    params = GAParams()
    for r in range(repeats):
        gm = block_map(shape, rng, keep=(start, corner))
        problem = PathProblem(gm, start, corner)
        run_rng = np.random.default_rng(r)
        t0 = time.perf_counter()
        result = run_planner(problem, "gam", params, run_rng)
        seconds.append(time.perf_counter() - t0)
        assert result.feasible
        tracemalloc.start()
        run_planner(problem, "gam", params, np.random.default_rng(r))
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    return float(np.median(seconds)), float(np.median(peaks)) / 2**20


def quality(n_maps, rng):
    """Length gap to the exact shortest path, E gap to the exact E optimum (planning.exact),
    inflections and convergence of each GA, with the paper's weights (1, 1) and with the
    length-only fitness (1, 0)."""
    from planning.exact import fitness_optimal_path

    params = GAParams()
    variants = [("ga", (1.0, 1.0)), ("improved-ga", (1.0, 1.0)), ("gam", (1.0, 1.0)),
                ("gam", (1.0, 0.0))]
    rows = {v: ([], [], [], []) for v in variants}
    e_opt_gap, e_opt_turns = [], []
    for k in range(n_maps):
        gm = block_map((30, 30), rng, fraction=float(rng.uniform(0.2, 0.3)),
                       keep=((1, 1), (30, 30)))
        best = exact_length(gm, (1, 1), (30, 30))
        e_best = fitness_optimal_path(gm, (1, 1), (30, 30), weights=(1.0, 1.0))
        e_opt_gap.append(e_best.length_m / best - 1.0)
        e_opt_turns.append(e_best.inflections)
        for (name, weights), (gaps, turns, conv, eratio) in rows.items():
            problem = PathProblem(gm, (1, 1), (30, 30), weights=weights)
            result = run_planner(problem, name, params, np.random.default_rng(1000 + k))
            gaps.append(result.length_m / best - 1.0)
            turns.append(result.inflections)
            conv.append(result.converged_iteration)
            eratio.append((result.length_m + result.smoothness) / e_best.fitness - 1.0)
    print(f"\nquality on {n_maps} random 30x30 block maps (20-30 % obstacles), "
          f"pop 50, 50 iterations, start (1,1), goal (30,30):")
    print(f"exact E optimum (w = 1, 1): its length is {100 * np.mean(e_opt_gap):.2f} % above "
          f"the shortest on average, {np.mean(e_opt_turns):.2f} inflections")
    print(f"{'algorithm':<12} {'weights':<8} {'len gap %':>9} {'max %':>7} {'E(1,1) gap %':>12} "
          f"{'inflections':>11} {'conv. iter':>10}")
    for (name, weights), (gaps, turns, conv, eratio) in rows.items():
        gaps = np.array(gaps)
        print(f"{name:<12} {f'{weights[0]:g},{weights[1]:g}':<8} {100 * gaps.mean():>9.2f} "
              f"{100 * gaps.max():>7.2f} {100 * np.mean(eratio):>12.2f} "
              f"{np.mean(turns):>11.2f} {np.mean(conv):>10.1f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer maps and repeats")
    args = parser.parse_args()
    rng = np.random.default_rng(20240601)
    repeats = 1 if args.quick else 5
    sizes = [(20, 20), (30, 30), (60, 60), (120, 120), (20, 20, 5), (30, 30, 10), (60, 60, 20)]
    print("one GAM run, population 50, 50 iterations, random block maps (~25 % obstacles):")
    print(f"{'grid':<12} {'cells':>7} {'median s':>9} {'peak MiB':>9}")
    for shape in sizes:
        seconds, peak = time_gam(shape, repeats, rng)
        print(f"{'x'.join(map(str, shape)):<12} {int(np.prod(shape)):>7} {seconds:>9.3f} "
              f"{peak:>9.2f}", flush=True)
    quality(5 if args.quick else 20, rng)


if __name__ == "__main__":
    main()
