"""Speed, memory and quality of the GA family on random block-obstacle maps.

Speed: median seconds and tracemalloc peak of one GAM run (population 50, 50 iterations,
weights (1, 0.05)) on 2D maps 20², 30², 60², 120² and 3D maps 20×20×5, 30×30×10, 60×60×20,
and of one flow-aware GAM run on a 30×30 map with a strong current band; each beside the exact
Dijkstra (`planning.exact.shortest_path`) on the same map in the same run, and their ratio
(issue 16's target: ≤ 20× on 30×30). The first GAM run of the process (numba's start-up and
kernel loading, `planning.kernels`) is timed apart and not counted in the medians.
Quality: on 20 random 30×30 maps (start (1,1), goal (30,30), 20-30 % obstacles as
rectangles), per algorithm: the mean and max gap of its length to the exact shortest path
(`planning.exact.shortest_path`), the mean gap of its E to the exact optimum of E with the same
weights (`planning.exact.fitness_optimal_path`), the mean gap of its E(1, 0.05) to the
E(1, 0.05) optimum (comparable across algorithms), the mean number of inflection points and the
mean convergence iteration. Weights: the project's (1, 0.05) for improved-ga and gam, length
only (1, 0) for ga.

Run: ``python benchmarks/bench_planning.py`` (``--quick``: one repeat per size and one trial
per map; ``--only speed`` or ``--only quality`` for one part).
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from pierpath.ground.gridmap import GridMap
from planning import gridgraph
from planning.algorithms import GAParams, PathProblem
from planning.registry import run_planner

#: the project's default fitness weights (config/config.yaml: weights)
PROJECT_WEIGHTS = (1.0, 0.05)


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
    """The 8/26-connected graph over free cells, edge weight = step length (cells)."""
    return gridgraph.grid_edges(~gm.obstacle).graph()


def flow_map(n=30) -> GridMap:
    """n×n map, current +x 0.4 m/s, a strong band (2.0 m/s) in columns 13-17 except a weak gap
    in rows 20-23, a few blocks; crossing it from (n, 1) to (1, n) goes against the current."""
    rng = np.random.default_rng(7)
    obstacle = block_map((n, n), rng, fraction=0.12, keep=((1, 1), (n, n), (n, 1), (1, n))
                         ).obstacle
    u = np.full((n, n), 0.4)
    u[12:17, :] = 2.0
    u[12:17, 19:23] = 0.2
    obstacle[12:17, 17:25] = False
    return GridMap(obstacle=obstacle, u=u, v=np.zeros((n, n)))


def _timed(problem, params, repeats):
    """Wall and CPU seconds (the CPU time is steadier on a shared machine) and peak memory of
    GAM, and the wall seconds of the exact shortest path on the same map."""
    from planning.exact import shortest_path

    seconds, peaks, exact = [], [], []
    for r in range(repeats):
        t0 = time.perf_counter()
        shortest_path(problem.gridmap, problem.start, problem.goal, vmax=problem.vmax,
                      weights=problem.weights)
        exact.append(time.perf_counter() - t0)
        t0, c0 = time.perf_counter(), time.process_time()
        result = run_planner(problem, "gam", params, np.random.default_rng(r))
        seconds.append((time.perf_counter() - t0, time.process_time() - c0))
        assert result.path is not None
        tracemalloc.start()
        run_planner(problem, "gam", params, np.random.default_rng(r))
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    return seconds, peaks, result, exact


def time_gam(shape, repeats, rng):
    corner = tuple(shape)
    start = (1,) * len(shape)
    seconds, peaks, exact = [], [], []
    for _ in range(repeats):
        gm = block_map(shape, rng, keep=(start, corner))
        problem = PathProblem(gm, start, corner, weights=PROJECT_WEIGHTS)
        s, p, _, e = _timed(problem, GAParams(), 1)
        seconds += s
        peaks += p
        exact += e
    wall, cpu = np.median(np.array(seconds), axis=0)
    return float(wall), float(cpu), float(np.median(peaks)) / 2**20, float(np.median(exact))


def warm_up() -> float:
    """Seconds of the process's first (tiny) GAM run: numba's start-up and kernel loading."""
    gm = GridMap(obstacle=np.zeros((6, 6), dtype=bool))
    t0 = time.perf_counter()
    run_planner(PathProblem(gm, (1, 1), (6, 6)), "gam", GAParams(population=4, iterations=2),
                np.random.default_rng(0))
    return time.perf_counter() - t0


def speed(repeats, rng):
    sizes = [(20, 20), (30, 30), (60, 60), (120, 120), (20, 20, 5), (30, 30, 10), (60, 60, 20)]
    print(f"first GAM run of the process (numba start-up, kernels loaded): {warm_up():.2f} s")
    print("one GAM run, population 50, 50 iterations, weights (1, 0.05), random block maps "
          "(~25 % obstacles), beside the exact Dijkstra on the same map:")
    print(f"{'grid':<12} {'cells':>7} {'median s':>9} {'cpu s':>7} {'peak MiB':>9} "
          f"{'exact s':>8} {'GAM/exact':>9}")
    for shape in sizes:
        wall, cpu, peak, exact = time_gam(shape, repeats, rng)
        print(f"{'x'.join(map(str, shape)):<12} {int(np.prod(shape)):>7} {wall:>9.3f} "
              f"{cpu:>7.3f} {peak:>9.2f} {exact:>8.4f} {wall / exact:>8.0f}x", flush=True)
    problem = PathProblem(flow_map(), (30, 1), (1, 30), weights=PROJECT_WEIGHTS, vmax=1.3)
    seconds, peaks, result, exact = _timed(problem, GAParams(), max(repeats, 3))
    wall, cpu = np.median(np.array(seconds), axis=0)
    exact = float(np.median(exact))
    print(f"{'30x30 flow':<12} {900:>7} {wall:>9.3f} {cpu:>7.3f} "
          f"{np.median(peaks) / 2**20:>9.2f} {exact:>8.4f} {wall / exact:>8.0f}x   "
          f"(flow-aware GAM, vmax 1.3 m/s, exact: the rule-abiding shortest path; "
          f"feasible: {result.feasible})", flush=True)


def quality(n_maps, trials, rng):
    """Gaps to the exact optima, inflections and convergence of each GA (see module doc)."""
    from planning.exact import fitness_optimal_path, shortest_path

    params = GAParams()
    variants = [("ga", (1.0, 0.0)), ("improved-ga", PROJECT_WEIGHTS), ("gam", PROJECT_WEIGHTS)]
    keys = ("len", "e_own", "e_proj", "turns", "conv", "seconds")
    rows = {v: {k: [] for k in keys} for v in variants}
    exact_turns, exact_proj_gap = [], []
    for k in range(n_maps):
        gm = block_map((30, 30), rng, fraction=float(rng.uniform(0.2, 0.3)),
                       keep=((1, 1), (30, 30)))
        shortest = shortest_path(gm, (1, 1), (30, 30)).length_m
        optimum = {w: fitness_optimal_path(gm, (1, 1), (30, 30), weights=w).fitness
                   for w in {w for _, w in variants} | {PROJECT_WEIGHTS}}
        e_proj = fitness_optimal_path(gm, (1, 1), (30, 30), weights=PROJECT_WEIGHTS)
        exact_turns.append(e_proj.inflections)
        exact_proj_gap.append(e_proj.length_m / shortest - 1.0)
        for (name, weights), row in rows.items():
            problem = PathProblem(gm, (1, 1), (30, 30), weights=weights)
            for t in range(trials):
                t0 = time.perf_counter()
                result = run_planner(problem, name, params,
                                     np.random.default_rng(1000 * t + k))
                row["seconds"].append(time.perf_counter() - t0)
                row["len"].append(result.length_m / shortest - 1.0)
                row["e_own"].append(result.fitness / optimum[weights] - 1.0)
                e = PROJECT_WEIGHTS[0] * result.length_m + PROJECT_WEIGHTS[1] * result.smoothness
                row["e_proj"].append(e / optimum[PROJECT_WEIGHTS] - 1.0)
                row["turns"].append(result.inflections)
                row["conv"].append(result.converged_iteration)
    print(f"\nquality on {n_maps} random 30x30 block maps (20-30 % obstacles), {trials} "
          f"trial(s) each, pop 50, 50 iterations, start (1,1), goal (30,30):")
    print(f"exact E(1,0.05) optimum: {np.mean(exact_turns):.2f} inflections, length "
          f"{100 * np.mean(exact_proj_gap):.2f} % above the shortest")
    print(f"{'algorithm':<12} {'weights':<8} {'len gap %':>9} {'max %':>7} {'E gap %':>8} "
          f"{'E(1,.05) %':>10} {'inflections':>11} {'conv. iter':>10} {'s/run':>6}")
    for (name, weights), row in rows.items():
        gaps = 100 * np.array(row["len"])
        print(f"{name:<12} {f'{weights[0]:g},{weights[1]:g}':<8} {gaps.mean():>9.2f} "
              f"{gaps.max():>7.2f} {100 * np.mean(row['e_own']):>8.2f} "
              f"{100 * np.mean(row['e_proj']):>10.2f} {np.mean(row['turns']):>11.2f} "
              f"{np.mean(row['conv']):>10.1f} {np.median(row['seconds']):>6.3f}", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="one repeat per size, one trial per map")
    parser.add_argument("--only", choices=("speed", "quality"), help="run one part only")
    args = parser.parse_args()
    rng = np.random.default_rng(20240601)
    if args.only != "quality":
        speed(1 if args.quick else 5, rng)
    if args.only != "speed":
        quality(20, 1 if args.quick else 3, np.random.default_rng(20240602))


if __name__ == "__main__":
    main()
