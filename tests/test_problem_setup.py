"""The GA problem's set-up tables against their plain definitions: the start's component
(labelled without the grid graph) against the graph's connected components, the
initialization layers against a scan of every reachable cell, the flow-blind flow table."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import connected_components

from pierpath.ground.gridmap import GridMap
from planning import gridgraph
from planning.algorithms import PathProblem, reach_component
from planning.exact import mask_graph


def graph_component(free: np.ndarray, start: int, clearance: str) -> np.ndarray:
    """The start's component on the grid graph (`planning.gridgraph.grid_edges`)."""
    graph = gridgraph.grid_edges(free, clearance).graph()
    labels = connected_components(graph, directed=False)[1]
    return (labels == labels[start]).reshape(free.shape, order="F") & free


def scanned_layers(problem: PathProblem) -> list[np.ndarray]:
    """Every reachable cell's layer by a scan of all of them (the definition)."""
    axis = problem.layer_axis
    s, g = problem.start[axis], problem.goal[axis]
    step = 1 if g > s else -1
    cells = np.argwhere(problem._component) + 1
    layers = [cells[cells[:, axis] == value] for value in range(s + step, g, step)]
    return [layer for layer in layers if len(layer)]


maps = st.tuples(st.sampled_from([(6, 5), (9, 9), (4, 3, 3), (5, 4, 4)]),
                 st.floats(0.0, 0.6), st.integers(0, 2**32 - 1))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(maps, st.sampled_from(gridgraph.CLEARANCES))
def test_component_matches_graph(case, clearance):
    shape, density, seed = case
    rng = np.random.default_rng(seed)
    free = rng.random(shape) >= density
    start = int(rng.integers(free.size))
    got = reach_component(free, start, clearance)
    assert got.dtype == bool and got.shape == free.shape
    np.testing.assert_array_equal(got, graph_component(free, start, clearance))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(maps, st.sampled_from(gridgraph.CLEARANCES))
def test_layers_match_scan(case, clearance):
    shape, density, seed = case
    rng = np.random.default_rng(seed)
    obstacle = rng.random(shape) < density
    start = tuple(int(rng.integers(1, n + 1)) for n in shape)
    goal = tuple(int(rng.integers(1, n + 1)) for n in shape)
    obstacle[tuple(c - 1 for c in start)] = obstacle[tuple(c - 1 for c in goal)] = False
    if start == goal:
        return
    problem = PathProblem(GridMap(obstacle=obstacle), start, goal, clearance=clearance)
    got, want = problem.layers, scanned_layers(problem)
    assert len(got) == len(want)
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)


def test_flow_blind_table_is_all_false_without_a_table():
    problem = PathProblem(GridMap(obstacle=np.zeros((40, 30), dtype=bool)), (1, 1), (40, 30))
    table = problem.flow_bad
    assert table.shape == (40 * 30, 9) and not table.any()
    assert table.base is not None and table.strides[0] == 0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(maps, st.sampled_from(gridgraph.CLEARANCES))
def test_mask_graph_matches_edge_list(case, clearance):
    shape, density, seed = case
    free = np.random.default_rng(seed).random(shape) >= density
    got = mask_graph(free, clearance)
    want = gridgraph.grid_edges(free, clearance).graph()
    assert got.shape == want.shape and got.dtype == want.dtype
    for name in ("indptr", "indices", "data"):
        a, b = getattr(got, name), getattr(want, name)
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)


def test_shared_setup_is_reused_and_changes_no_result():
    from planning import registry
    from planning.algorithms import GAParams, SharedSetup

    rng = np.random.default_rng(7)
    obstacle = rng.random((12, 12)) < 0.2
    targets = ((1, 1), (12, 12), (1, 12))
    for cell in targets:
        obstacle[cell[0] - 1, cell[1] - 1] = False
    gm = GridMap(obstacle=obstacle)
    if not reach_component(~obstacle, 0, "no-squeeze")[11, 11]:
        obstacle[:, 0] = obstacle[-1, :] = obstacle[0, :] = False
        gm = GridMap(obstacle=obstacle)
    params = GAParams(population=8, iterations=4, crossover_attempts=10, bridge_attempts=3)
    task = registry.Task(targets=targets)
    shared = SharedSetup()

    def rngs(trial):
        return lambda *tag: np.random.default_rng([trial, *map(len, tag)])

    alone = [registry.plan("tsp-gam+gam", gm, task, params, rngs(t)) for t in range(2)]
    together = [registry.plan("tsp-gam+gam", gm, task, params, rngs(t), shared=shared)
                for t in range(2)]
    assert together == alone
    single = registry.Task(start=(1, 1), goal=(12, 12))
    a = registry.problem_for("gam", gm, single, shared)
    b = registry.problem_for("gam", gm, registry.Task(start=(12, 12), goal=(1, 12)), shared)
    assert a.grid is b.grid and a.flow_bad is b.flow_bad and a.grid_graph is b.grid_graph
    assert a.layers is not b.layers
