"""Bounded-memory passes of planning.paths and planning.gridgraph give the unchunked results."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from scipy.sparse import csr_matrix

from pierpath.ground.gridmap import GridMap
from planning import gridgraph, paths
from planning.algorithms import GAParams, PathProblem
from planning.registry import run_planner


def block_problem(seed: int, n: int = 48) -> PathProblem:
    """Rectangular blocks of up to 8 cells a side, so midpoints land at several depths."""
    rng = np.random.default_rng(seed)
    obstacle = np.zeros((n, n), dtype=bool)
    while obstacle.mean() < 0.3:
        w, h = rng.integers(1, 9, size=2)
        x, y = rng.integers(0, n - 8, size=2)
        obstacle[x:x + w, y:y + h] = True
    obstacle[:2, :2] = obstacle[-2:, -2:] = False
    return PathProblem(GridMap(obstacle=obstacle), (1, 1), (n, n))


def run(problem, seed):
    result = run_planner(problem, "gam", GAParams(population=20, iterations=8),
                         np.random.default_rng(seed))
    return np.asarray(result.path).tobytes(), tuple(result.fitness_history)


def test_tiny_chunks_give_the_same_gam_run(monkeypatch):
    ran = 0
    for seed in (1, 2):
        problem = block_problem(seed)
        if not problem.goal_reachable:
            continue
        expected = run(problem, seed)
        paths._grid_cache_key.cache_clear()
        monkeypatch.setattr(paths, "PATH_CHUNK", 30)
        monkeypatch.setattr(gridgraph, "EDGE_CHUNK", 17)
        again = run(block_problem(seed), seed)
        monkeypatch.undo()
        assert again == expected
        ran += 1
    assert ran


def test_grid_edges_in_chunks_equal_one_pass(monkeypatch):
    problem = block_problem(3, 30)
    free = ~problem.gridmap.obstacle
    for clearance in gridgraph.CLEARANCES:
        whole = gridgraph.grid_edges(free, clearance)
        monkeypatch.setattr(gridgraph, "EDGE_CHUNK", 7)
        parts = gridgraph.grid_edges(free, clearance)
        monkeypatch.undo()
        for name in ("src", "dst", "k", "length"):
            assert np.array_equal(getattr(whole, name), getattr(parts, name)), name


@given(st.lists(st.integers(0, 20), max_size=30), st.integers(1, 25))
def test_path_chunks_cover_the_paths_in_order_within_the_budget(sizes, budget):
    items = [np.zeros(s) for s in sizes]
    ranges = paths.path_chunks(items, budget)
    assert [i for a, b in ranges for i in range(a, b)] == list(range(len(items)))
    for a, b in ranges:
        assert b > a
        assert b - a == 1 or sum(sizes[a:b]) <= budget


def test_graph_equals_scipys_coordinate_construction():
    rng = np.random.default_rng(5)
    for free in (~block_problem(4, 30).gridmap.obstacle, rng.random((7, 6, 4)) > 0.3):
        for clearance in gridgraph.CLEARANCES:
            edges = gridgraph.grid_edges(free, clearance)
            edges = edges.subset(rng.random(len(edges.src)) < 0.8)
            weight = rng.random(len(edges.src))
            reference = csr_matrix((weight, (edges.src, edges.dst)), shape=(edges.n_cells,) * 2)
            graph = edges.graph(weight)
            for name in ("indptr", "indices", "data"):
                got, want = getattr(graph, name), getattr(reference, name)
                assert got.dtype == want.dtype and np.array_equal(got, want), name
