"""Compile planning.kernels' numba kernels into their on-disk cache once, before the test run.

Run by tests/conftest.py ahead of the xdist workers (``python -m tests.warm_kernels``): on a
fresh clone each worker and every Snakemake job would otherwise compile the same kernels at
once. A warm-up only fills the cache; no test depends on it (a kernel it misses compiles on
first use, as without it).
"""

import contextlib
import sys

import numpy as np

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning import kernels, paths, registry
from planning.algorithms import GAParams
from planning.exact import NoPath
from planning.gridgraph import CLEARANCES

TINY = GAParams(population=6, iterations=2)


def _tasks(shape):
    start, goal = (1,) * len(shape), shape
    middle = tuple(max(1, s // 2) for s in shape)
    for clearance in CLEARANCES:
        extra = {"clearance": clearance}
        yield registry.Task(start=start, goal=goal, **extra)
        yield registry.Task(start=start, goal=goal, vmax=1.4, rule="physics", **extra)
        yield registry.Task(start=start, goal=goal, vmax=1.4, **extra)
        yield registry.Task(targets=(start, middle, goal), **extra)
        yield registry.Task(targets=(start, middle, goal), vmax=1.4, **extra)


def main(ndim: int) -> None:
    """Every planner on a small 2-D (``ndim`` 2) or 3-D map."""
    rng = np.random.default_rng(0)
    for shape in {2: [(9, 9)], 3: [(6, 6, 3)]}[ndim]:
        obstacle = rng.random(shape) < 0.15
        obstacle[(0,) * len(shape)] = obstacle[tuple(s - 1 for s in shape)] = False
        middle = tuple(max(1, s // 2) - 1 for s in shape)
        obstacle[middle] = False
        # currents past vmax in places, so the flow repair runs (`kernels.reroute_seeds_kernel`)
        flow = {"u": rng.normal(0.8, 0.7, shape), "v": rng.normal(0.0, 0.7, shape)}
        if len(shape) == 3:
            flow["w"] = np.zeros(shape)
        gridmap = GridMap(obstacle=obstacle, **flow)
        for task in _tasks(shape):
            for name in registry.names(tours=task.is_tour):
                if registry.get(name).kind == "exact" and task.is_tour:
                    continue
                with contextlib.suppress(UserError, NoPath):     # an unplannable task
                    registry.plan(name, gridmap, task, TINY,
                                  lambda *tag: np.random.default_rng(len(tag)))
    # the initialization's grid-graph fallback (deep concave obstacles, not on these maps):
    # its searches, the tree search of one root (`full`) and the tree's paths, as
    # `planning.operators._graph_pieces` calls them
    blocked = np.zeros((3,) * ndim, dtype=bool)
    blocked[(1,) * ndim] = True                      # an obstacle: a table of allowed moves
    grid = paths.Grid(blocked)
    pred = np.full(grid.size, -1, dtype=np.int64)
    for full in (False, True):
        kernels.dijkstra_chains(np.array([0]), np.array([grid.size - 1]), np.full(1, np.inf),
                                full, *grid.search_tables, np.full(grid.size, np.inf), pred,
                                np.zeros(grid.size, dtype=np.int64))
    kernels.tree_paths(pred, np.array([0]), np.array([grid.size - 1]),
                       np.full(grid.size, -1, dtype=np.int64))


if __name__ == "__main__":
    main(int(sys.argv[1]))
