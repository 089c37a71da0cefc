"""Exact reference planners: hand-checked optima, flow rule, travel time, properties."""

from __future__ import annotations

import json
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap, parse_text_map
from planning import costs, exact, flowrule, gridgraph, registry

SQ2 = math.sqrt(2.0)
RESULT_KEYS = {"algorithm", "found", "paper_rule_feasible", "flyable", "flow_rule",
               "clearance", "path", "length_m", "inflections", "smoothness", "fitness",
               "converged_iteration", "paper_rule_infeasible_segments",
               "unflyable_segments", "travel_time_s", "fitness_history"}


def _continuous(gridmap, path):
    path = np.asarray(path)
    steps = np.abs(np.diff(path, axis=0))
    return (steps.max(axis=1) == 1).all() and not gridmap.is_obstacle(path).any()


def _uniform_flow(shape, u, v=0.0):
    return GridMap(np.zeros(shape, bool), u=np.full(shape, u), v=np.full(shape, v))


def test_empty_5x5_diagonal():
    g = GridMap(np.zeros((5, 5), bool))
    r = exact.shortest_path(g, (1, 1), (5, 5))
    assert r.length_m == pytest.approx(4 * SQ2)
    assert r.path.tolist() == [[i, i] for i in range(1, 6)]
    assert r.path.dtype == np.int64 and r.travel_time_s is None and r.feasible


def test_cell_size_scales_length():
    g = GridMap(np.zeros((5, 5), bool), cell_size=2.5)
    assert exact.shortest_path(g, (1, 1), (5, 3)).length_m == pytest.approx(2.5 * (2 + 2 * SQ2))


def test_wall_with_one_gap_forces_detour():
    g = parse_text_map("\n".join(["...." + "..."] + ["...#..."] * 6))
    r = exact.shortest_path(g, (1, 1), (7, 1))
    assert r.length_m == pytest.approx(6 + 6 * SQ2)
    assert [4, 7] in r.path.tolist()
    assert _continuous(g, r.path)


def test_3d_empty_grid():
    g = GridMap(np.zeros((4, 4, 4), bool))
    assert exact.shortest_path(g, (1, 1, 1), (4, 4, 4)).length_m == pytest.approx(3 * math.sqrt(3))
    r = exact.shortest_path(g, (1, 1, 1), (4, 2, 1))
    assert r.length_m == pytest.approx(2 + SQ2)
    f = exact.fitness_optimal_path(g, (1, 1, 1), (4, 4, 2))
    assert f.fitness == pytest.approx(f.length_m + costs.smoothness(f.path))
    assert f.fitness <= exact.shortest_path(g, (1, 1, 1), (4, 4, 2)).fitness + 1e-12


def test_exact_fitness_hand_checked():
    # an obstacle at (3, 1) between (1, 1) and (5, 1): both detours of length 2 + 2√2 exist;
    # via (3, 2) costs S = 3 + 15 + 3, via the row y = 2 costs S = 3 + 0 + 3
    g = GridMap(np.zeros((5, 5), bool))
    g.obstacle[2, 0] = True
    r = exact.fitness_optimal_path(g, (1, 1), (5, 1), weights=(1.0, 1.0))
    assert r.length_m == pytest.approx(2 + 2 * SQ2)
    assert r.smoothness == 6.0
    assert r.fitness == pytest.approx(2 + 2 * SQ2 + 6)
    assert r.path.tolist() == [[1, 1], [2, 2], [3, 2], [4, 2], [5, 1]]


def test_exact_fitness_weights():
    g = GridMap(np.zeros((6, 6), bool))
    g.obstacle[2:4, 0:3] = True
    r = exact.fitness_optimal_path(g, (1, 1), (6, 1), weights=(2.0, 0.5))
    assert r.fitness == pytest.approx(2.0 * r.length_m + 0.5 * costs.smoothness(r.path))
    with pytest.raises(UserError, match="ω1"):
        exact.fitness_optimal_path(g, (1, 1), (6, 1), weights=(0.0, 1.0))


def _random_map(seed, size):
    rng = np.random.default_rng(seed)
    obstacle = rng.random(size) < 0.3
    obstacle[0, 0] = obstacle[-1, -1] = False
    return GridMap(obstacle), rng


def _random_walk(gridmap, start, goal, rng, max_steps=4000):
    """A random valid 8-connected walk from start; None if it does not hit the goal."""
    moves = gridgraph.moves(gridmap.ndim)
    node = np.array(start)
    path = [node]
    for _ in range(max_steps):
        cand = node + moves
        ok = gridmap.in_bounds(cand)
        ok[ok] = ~gridmap.is_obstacle(cand[ok])
        if not ok.any():
            return None
        node = cand[rng.choice(np.flatnonzero(ok))]
        path.append(node)
        if tuple(node) == tuple(goal):
            return np.array(path)
    return None


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), nx_=st.integers(2, 7), ny=st.integers(2, 7))
def test_random_maps_exact_is_a_lower_bound(seed, nx_, ny):
    g, rng = _random_map(seed, (nx_, ny))
    start, goal = (1, 1), (nx_, ny)
    graph = nx.Graph()
    for a in np.argwhere(~g.obstacle) + 1:
        for m in gridgraph.moves(2):
            b = a + m
            if g.in_bounds(b) and not g.is_obstacle(b):
                graph.add_edge(tuple(a), tuple(b), weight=float(np.linalg.norm(m)))
    try:
        reference = nx.shortest_path_length(graph, start, goal, weight="weight")
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        with pytest.raises(UserError, match=r"^no path from \(1, 1\)"):
            exact.shortest_path(g, start, goal, clearance="corner-cut")
        return
    r = exact.shortest_path(g, start, goal, weights=(1.0, 1.0), clearance="corner-cut")
    f = exact.fitness_optimal_path(g, start, goal, weights=(1.0, 1.0), clearance="corner-cut")
    assert r.length_m == pytest.approx(reference)
    assert _continuous(g, r.path) and _continuous(g, f.path)
    assert f.fitness <= r.fitness + 1e-9
    assert f.fitness == pytest.approx(f.length_m + costs.smoothness(f.path))
    walk = _random_walk(g, start, goal, rng)
    if walk is not None:
        assert r.length_m <= costs.path_length(walk) + 1e-9
        assert f.fitness <= costs.path_length(walk) + costs.smoothness(walk) + 1e-9


def test_flow_rule_blocks_upstream_and_cross_moves():
    g = _uniform_flow((7, 7), 1.5)
    with pytest.raises(UserError, match=r"under the flow rule \(vmax 1.3 m/s, threshold 90°\)"):
        exact.shortest_path(g, (5, 4), (1, 4), vmax=1.3)
    with pytest.raises(UserError, match="under the flow rule"):
        exact.shortest_path(g, (1, 1), (3, 5), vmax=1.3)  # needs more y than x: a cross move
    with pytest.raises(UserError, match="under the flow rule"):
        exact.fitness_optimal_path(g, (5, 4), (1, 4), vmax=1.3)
    r = exact.shortest_path(g, (1, 1), (7, 3), vmax=1.3)
    assert (np.diff(r.path, axis=0)[:, 0] == 1).all()
    assert r.infeasible_segments == [] and r.feasible
    assert len(flowrule.infeasible_segments(g, r.path, 1.3)) == 0
    assert r.travel_time_s == pytest.approx(flowrule.travel_time(g, r.path, 1.3))
    # below vmax the same current forbids nothing
    assert exact.shortest_path(g, (5, 4), (1, 4), vmax=1.6).length_m == pytest.approx(4.0)


def test_flow_rule_edges_match_infeasible_segments():
    rng = np.random.default_rng(3)
    shape = (6, 5)
    g = GridMap(np.zeros(shape, bool), u=rng.normal(0, 1.2, shape), v=rng.normal(0, 1.2, shape))
    edges = exact._grid_edges(g)
    allowed = exact._flow_allowed(g, edges, 1.3, 90.0)
    a, b = g.coords(edges.src), g.coords(edges.dst)
    for i in range(len(a)):
        bad = flowrule.infeasible_segments(g, np.array([a[i], b[i]]), 1.3, 90.0)
        assert allowed[i] == (len(bad) == 0)


def _sheared(shape=(12, 9)):
    y = np.arange(1, shape[1] + 1)[None, :] * np.ones(shape)
    u = 1.2 * (y - 1) / (shape[1] - 1)          # 0 at the bottom, 1.2 m/s at the top
    v = 0.3 * np.sin(np.arange(shape[0]))[:, None] * np.ones(shape)
    return GridMap(np.zeros(shape, bool), u=u, v=v)


def test_exact_time_beats_exact_on_sheared_current():
    g = _sheared()
    for start, goal in [((1, 9), (12, 9)), ((12, 9), (1, 9)), ((1, 1), (12, 5))]:
        t = exact.time_optimal_path(g, start, goal, vmax=1.3)
        s = exact.shortest_path(g, start, goal, vmax=1.3)
        assert t.travel_time_s <= s.travel_time_s + 1e-9
        assert t.travel_time_s == pytest.approx(flowrule.travel_time(g, t.path, 1.3))
        assert _continuous(g, t.path) and t.algorithm == "exact-time"
    # upstream along the fast top row, the fastest way dives into the slow water
    t = exact.time_optimal_path(g, (12, 9), (1, 9), vmax=1.3)
    assert t.path[:, 1].min() < 9


def test_exact_time_unreachable_against_current():
    g = _uniform_flow((6, 6), 1.5)
    with pytest.raises(UserError, match="against the current"):
        exact.time_optimal_path(g, (5, 3), (1, 3), vmax=1.3)


def test_unreachable_goal_message():
    g = parse_text_map(".#...\n##...\n.....\n.....\n.....")
    with pytest.raises(UserError) as err:
        exact.shortest_path(g, (1, 5), (5, 1))
    assert str(err.value) == "no path from (1, 5) to (5, 1) on this map"
    with pytest.raises(UserError, match=r"^no path from \(1, 5\) to \(5, 1\) on this map$"):
        exact.fitness_optimal_path(g, (1, 5), (5, 1))


@pytest.mark.parametrize("call, message", [
    (lambda g, f: exact.shortest_path(g, (0, 1), (3, 3)), "outside"),
    (lambda g, f: exact.shortest_path(g, (2, 2), (3, 3)), "obstacle"),
    (lambda g, f: exact.shortest_path(g, (1, 1, 1), (3, 3)), "coordinates"),
    (lambda g, f: exact.shortest_path(f, (1, 1), (3, 3), vmax=0.0), "vmax"),
    (lambda g, f: exact.shortest_path(f, (1, 1), (3, 3), vmax=-1.0), "vmax"),
    (lambda g, f: exact.shortest_path(g, (1, 1), (3, 3), vmax=1.3), "no flow data"),
    (lambda g, f: exact.time_optimal_path(g, (1, 1), (3, 3), vmax=1.3), "no flow data"),
    (lambda g, f: registry.run_exact("exact-time", f, (1, 1), (3, 3)), "needs vmax"),
    (lambda g, f: registry.run_exact("dijkstra", f, (1, 1), (3, 3)), "unknown exact algorithm"),
])
def test_bad_input(call, message):
    g = GridMap(np.zeros((4, 4), bool))
    g.obstacle[1, 1] = True
    f = _uniform_flow((4, 4), 0.5)
    with pytest.raises(UserError, match=message):
        call(g, f)


def test_run_exact_and_to_dict():
    g = _sheared()
    for name in registry.names("exact"):
        r = registry.run_exact(name, g, (1, 1), (12, 9), vmax=1.3)
        d = r.to_dict()
        assert set(d) == RESULT_KEYS and d["algorithm"] == name
        assert json.loads(json.dumps(d)) == d
        assert d["length_m"] == float(f"{r.length_m:.10g}")
        assert d["path"][0] == [1, 1] and d["path"][-1] == [12, 9]
    plain = registry.run_exact("exact", GridMap(np.zeros((3, 3), bool)), (1, 1), (3, 1)).to_dict()
    assert plain["travel_time_s"] is None and plain["paper_rule_infeasible_segments"] == []
    assert plain["fitness"] == 2.0


def test_start_equals_goal():
    g = GridMap(np.zeros((3, 3), bool))
    for name in ("exact", "exact-fitness"):
        r = registry.run_exact(name, g, (2, 2), (2, 2))
        assert r.path.tolist() == [[2, 2]] and r.length_m == 0.0


def test_exact_fitness_obeys_the_flow_rule():
    shape = (12, 10)
    u = np.full(shape, 1.0)
    u[3:9, 6:10] = 1.6                                   # a strong band across the top
    g = GridMap(np.zeros(shape, bool), u=u, v=np.zeros(shape))
    f = exact.fitness_optimal_path(g, (10, 9), (2, 9), vmax=1.4)
    s = exact.shortest_path(g, (10, 9), (2, 9), vmax=1.4)
    assert f.infeasible_segments == [] and s.infeasible_segments == []
    assert len(flowrule.infeasible_segments(g, f.path, 1.4)) == 0
    assert f.fitness <= s.fitness + 1e-9
    assert s.length_m > 8.0                              # the straight way is forbidden
    assert exact.shortest_path(g, (2, 9), (10, 9), vmax=1.4).length_m == pytest.approx(8.0)


def test_a_min_e_walk_that_revisits_cells_is_flagged_as_a_lower_bound():
    """Against a current the paper's rule forbids, E's minimum over walks loops rather than
    turn sharply (red team: an empty 17×19 map); the record counts the revisited cells, and
    a loop-free optimum carries no such key."""
    shape = (17, 19)
    gm = GridMap(np.zeros(shape, bool), u=np.full(shape, -0.81227693),
                 v=np.full(shape, 1.8276231))
    result = exact.fitness_optimal_path(gm, (11, 18), (15, 9), weights=(1.0, 0.5), vmax=2.0,
                                        threshold_deg=135.0, rule="paper")
    cells = [tuple(c) for c in result.path.tolist()]
    record = result.to_dict()
    assert len(set(cells)) < len(cells)
    assert record["revisited_cells"] == len(cells) - len(set(cells))
    plain = exact.fitness_optimal_path(GridMap(np.zeros((6, 6), bool)), (1, 1), (6, 6))
    assert "revisited_cells" not in plain.to_dict()
