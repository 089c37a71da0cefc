"""Bounded-memory passes of planning.paths and planning.gridgraph give the unchunked results."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from scipy.sparse import csr_matrix

from pierpath.ground.gridmap import GridMap
from planning import gridgraph, operators, paths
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
        monkeypatch.setattr(operators, "PATH_CHUNK", 30)
        monkeypatch.setattr(gridgraph, "EDGE_CHUNK", 17)
        again = run(block_problem(seed), seed)
        monkeypatch.undo()
        assert again == expected
        ran += 1
    assert ran


def test_interpolation_in_chunks_is_the_chunks_interpolated_in_turn(monkeypatch):
    problem = block_problem(1)
    grid = problem.grid
    rng = np.random.default_rng(3)
    free = np.flatnonzero(~grid.blocked)
    seeds = [free[rng.integers(len(free), size=int(rng.integers(1, 4)))] for _ in range(40)]
    seeds.append(np.zeros(0, dtype=np.int64))
    gaps = [np.abs(np.diff(grid.coords[s], axis=0)).max(axis=1).sum() if len(s) > 1 else 0
            for s in seeds]
    whole = paths.interpolate(seeds, grid, np.random.default_rng(9))
    monkeypatch.setattr(paths, "INTERP_CHUNK", 90)
    chunks = paths.weight_chunks(gaps, 90)
    assert len(chunks) > 3
    got = paths.interpolate(seeds, grid, np.random.default_rng(9))
    monkeypatch.undo()
    again = np.random.default_rng(9)
    expected = [piece for a, b in chunks for piece in paths.interpolate(seeds[a:b], grid, again)]
    assert len(got) == len(expected) == len(whole) == len(seeds)
    assert any(x is None for x in got) and sum(x is not None for x in got) > 10
    for seed, piece, want in zip(seeds, got, expected, strict=True):
        assert (piece is None) == (want is None)
        if piece is not None:
            assert np.array_equal(piece, want)
            if len(seed):
                assert piece[0] == seed[0] and piece[-1] == seed[-1]
            if len(seed) > 1 and np.all(np.diff(seed)):
                assert grid.valid_mask([piece], seed[0], seed[-1])[0]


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
