"""Issue 12: the clearance rules and the physics flow rule, checked against independent code.

Every reference here is written from the definitions, not from `planning`: the clearance of
a diagonal move (a free staircase of axis moves; every cell of the move's box), networkx
Dijkstra on a graph built here, and the travel time integrated here from the ground-speed
formula g = c·e + sqrt(vmax² − |c|² + (c·e)²), half of each move in each of its cells.
"""

import itertools
import json
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pierpath.app.cli import main
from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning import registry
from planning.algorithms import GAParams
from planning.exact import NoPath

CLEARANCES = ("no-squeeze", "corner-cut", "no-corner-cut")
TINY = GAParams(population=8, iterations=3, crossover_attempts=10, bridge_attempts=3)


# --- independent references -----------------------------------------------------------------
def _free(obstacle, cell) -> bool:
    cell = np.asarray(cell)
    return bool(np.all(cell >= 1) and np.all(cell <= obstacle.shape)
                and not obstacle[tuple(cell - 1)])


def move_allowed(obstacle, a, b, clearance) -> bool:
    """The clearance rule of the move a → b (1-based cells, both free), from its definition."""
    a, b = np.asarray(a), np.asarray(b)
    d = b - a
    axes = [i for i in range(len(d)) if d[i]]
    if len(axes) < 2 or clearance == "corner-cut":
        return True
    if clearance == "no-corner-cut":
        for mask in itertools.product((0, 1), repeat=len(axes)):
            corner = a.copy()
            for ax, on in zip(axes, mask, strict=False):
                corner[ax] += d[ax] * on
            if not _free(obstacle, corner):
                return False
        return True
    for order in itertools.permutations(axes):          # no-squeeze: one free staircase
        cur, ok = a.copy(), True
        for ax in order[:-1]:
            cur = cur.copy()
            cur[ax] += d[ax]
            ok &= _free(obstacle, cur)
        if ok:
            return True
    return False


def reference_graph(obstacle, clearance, weight=None) -> nx.DiGraph:
    graph = nx.DiGraph()
    ndim = obstacle.ndim
    for a in np.argwhere(~obstacle) + 1:
        for m in itertools.product((-1, 0, 1), repeat=ndim):
            if not any(m):
                continue
            b = a + np.array(m)
            if _free(obstacle, b) and move_allowed(obstacle, a, b, clearance):
                w = float(np.linalg.norm(m)) if weight is None else weight(a, b)
                if math.isfinite(w):
                    graph.add_edge(tuple(a), tuple(b), weight=w)
    return graph


def reference_time(velocity, path, vmax) -> float:
    """Travel time (s, cell size 1 m) integrated from the formula; inf where a half can't be
    flown."""
    total = 0.0
    for a, b in itertools.pairwise(path):
        a, b = np.asarray(a), np.asarray(b)
        step = b - a
        e = step / np.linalg.norm(step)
        for cell in (a, b):
            c = velocity[tuple(cell - 1)]
            ce = float(c @ e)
            disc = vmax ** 2 - float(c @ c) + ce ** 2
            if disc < 0:
                return math.inf
            g = ce + math.sqrt(disc)
            if g <= 0:
                return math.inf
            total += 0.5 * float(np.linalg.norm(step)) / g
    return total


def _bad_moves(obstacle, path, clearance) -> int:
    return sum(not move_allowed(obstacle, a, b, clearance) for a, b in itertools.pairwise(path))


# --- random maps ----------------------------------------------------------------------------
def _map(seed, shape, density=0.3, flow=False):
    rng = np.random.default_rng(seed)
    obstacle = rng.random(shape) < density
    first, last = (0,) * len(shape), tuple(s - 1 for s in shape)
    obstacle[first] = obstacle[last] = False
    if not flow:
        return GridMap(obstacle)
    base = rng.uniform(-1.5, 1.5, size=len(shape))
    parts = [base[i] + rng.normal(0, 0.4, shape) for i in range(len(shape))]
    keys = dict(zip(("u", "v", "w"), parts, strict=False))
    return GridMap(obstacle, **keys)


MAPS = st.tuples(st.integers(0, 10_000), st.sampled_from([(6, 6), (7, 5), (4, 4, 3)]))


@settings(max_examples=12, deadline=None)
@given(MAPS, st.sampled_from(CLEARANCES))
def test_exact_optimum_equals_networkx_under_each_clearance(case, clearance):
    seed, shape = case
    g = _map(seed, shape)
    start, goal = (1,) * len(shape), shape
    graph = reference_graph(g.obstacle, clearance)
    try:
        reference = nx.shortest_path_length(graph, start, goal, weight="weight")
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        with pytest.raises(NoPath):
            registry.run_exact("exact", g, start, goal, clearance=clearance)
        return
    r = registry.run_exact("exact", g, start, goal, clearance=clearance)
    f = registry.run_exact("exact-fitness", g, start, goal, clearance=clearance)
    assert r.length_m == pytest.approx(reference)
    assert _bad_moves(g.obstacle, r.path, clearance) == 0
    assert _bad_moves(g.obstacle, f.path, clearance) == 0
    assert f.fitness <= r.fitness + 1e-9


@settings(max_examples=8, deadline=None)
@given(MAPS, st.sampled_from(CLEARANCES))
def test_exact_time_equals_networkx_under_each_clearance(case, clearance):
    seed, shape = case
    g = _map(seed, shape, flow=True)
    vmax = 1.6
    velocity = g.velocity
    start, goal = (1,) * len(shape), shape
    graph = reference_graph(g.obstacle, clearance,
                            weight=lambda a, b: reference_time(velocity, [a, b], vmax))
    try:
        reference = nx.shortest_path_length(graph, start, goal, weight="weight")
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        with pytest.raises(NoPath):
            registry.run_exact("exact-time", g, start, goal, vmax=vmax, clearance=clearance)
        return
    r = registry.run_exact("exact-time", g, start, goal, vmax=vmax, clearance=clearance)
    assert r.travel_time_s == pytest.approx(reference)
    assert r.unflyable == [] and _bad_moves(g.obstacle, r.path, clearance) == 0


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(MAPS, st.sampled_from(CLEARANCES), st.sampled_from(["ga", "improved-ga", "gam",
                                                           "gam-physics"]))
def test_no_ga_planner_breaks_the_clearance_rule(case, clearance, name):
    seed, shape = case
    physics = name == "gam-physics"        # its own rule needs a current and a vmax
    g = _map(seed, shape, density=0.35, flow=physics)
    start, goal = (1,) * len(shape), shape
    task = registry.Task(start=start, goal=goal, clearance=clearance,
                         vmax=1.4 if physics else None)
    try:
        record = registry.plan(name, g, task, TINY, lambda *tag: np.random.default_rng(seed))
    except NoPath:                   # the goal cannot be reached under this clearance at all
        with pytest.raises(NoPath):
            registry.plan("exact", g, task)
        return
    assert record["clearance"] == clearance
    if record["path"] is not None:
        assert _bad_moves(g.obstacle, np.array(record["path"]), clearance) == 0


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.sampled_from(CLEARANCES))
def test_no_tour_breaks_the_clearance_rule(seed, clearance):
    g = _map(seed, (7, 7), density=0.25)
    free = [tuple(int(v) for v in c + 1) for c in np.argwhere(~g.obstacle)]
    rng = np.random.default_rng(seed)
    targets = [free[i] for i in rng.choice(len(free), size=3, replace=False)]
    for name in ("exact", "ga+ga", "tsp-gam+gam"):
        task = registry.Task(targets=tuple(targets), clearance=clearance)
        try:
            record = registry.plan(name, g, task, TINY, lambda *tag: np.random.default_rng(seed))
        except UserError:                      # a target unreachable under this clearance
            continue
        if record["path"] is not None:
            assert _bad_moves(g.obstacle, np.array(record["path"]), clearance) == 0


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(MAPS, st.sampled_from(["gam", "gam-physics", "exact", "exact-fitness", "exact-time"]))
def test_physics_flyable_paths_have_the_independent_travel_time(case, name):
    seed, shape = case
    g = _map(seed, shape, density=0.15, flow=True)
    vmax = 1.4
    start, goal = (1,) * len(shape), shape
    task = registry.Task(start=start, goal=goal, vmax=vmax, rule="physics")
    try:
        record = registry.plan(name, g, task, TINY, lambda *tag: np.random.default_rng(seed))
    except UserError:
        # a refusal must be right: no flyable path exists, so the exact fastest planner
        # refuses too, and a path gam-physics still finds cannot be flown (independent time)
        with pytest.raises(UserError):
            registry.plan("exact-time", g, task)
        try:
            other = registry.plan("gam-physics", g, task, TINY,
                                  lambda *tag: np.random.default_rng(seed))
        except UserError:                # not even reachable on the grid
            return
        if other["path"] is not None:
            assert not math.isfinite(reference_time(g.velocity, np.array(other["path"]), vmax))
        return
    json.dumps(record)
    if record["path"] is None:
        assert record["flyable"] is False and record["travel_time_s"] is None
        return
    independent = reference_time(g.velocity, np.array(record["path"]), vmax)
    assert record["flyable"] == math.isfinite(independent)
    if record["flyable"]:
        assert record["travel_time_s"] == pytest.approx(independent)
        assert record["unflyable_segments"] == []
    else:
        assert record["travel_time_s"] is None and record["unflyable_segments"]
    if name != "gam":                       # every planner obeying physics: flyable or refused
        assert record["flow_rule"] in ("physics", None)
        if name.startswith("exact"):
            assert record["flyable"]


# --- the reproductions --------------------------------------------------------------
def test_the_2x2_squeeze_is_refused_by_default(tmp_path, capsys):
    squeeze = tmp_path / "squeeze.txt"
    squeeze.write_text("#.\n.#\n")
    assert main(["plan", str(squeeze), "--start", "1,1", "--goal", "2,2",
                 "--algorithm", "exact"]) == 1
    assert "no path from (1, 1) to (2, 2)" in capsys.readouterr().err
    assert main(["plan", str(squeeze), "--start", "1,1", "--goal", "2,2", "--algorithm", "gam",
                 "--json"]) == 1
    assert "no path from (1, 1) to (2, 2)" in capsys.readouterr().err
    assert main(["plan", str(squeeze), "--start", "1,1", "--goal", "2,2", "--algorithm", "gam",
                 "--clearance", "corner-cut", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["length_m"] == pytest.approx(math.sqrt(2))
    assert main(["plan", str(squeeze), "--start", "1,1", "--goal", "2,2", "--algorithm",
                 "exact", "--clearance", "corner-cut", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["length_m"] == pytest.approx(math.sqrt(2))


def test_a_cross_current_faster_than_the_vehicle_is_not_flyable():
    shape = (8, 8)
    g = GridMap(np.zeros(shape, bool), u=np.zeros(shape), v=np.full(shape, 1.5))
    paper = registry.Task(start=(1, 1), goal=(6, 6), vmax=1.0, rule="paper")
    for name in ("exact", "gam"):   # the paper's GA parameters: GAM finds the diagonal
        record = registry.plan(name, g, paper, GAParams(), lambda *tag: np.random.default_rng(0))
        assert record["paper_rule_feasible"] and not record["flyable"]
        assert record["travel_time_s"] is None and record["unflyable_segments"]
        assert "feasible" not in record
    physics = registry.Task(start=(1, 1), goal=(6, 6), vmax=1.0, rule="physics")
    with pytest.raises(NoPath, match="physics rule"):
        registry.plan("exact", g, physics)
    record = registry.plan("gam-physics", g, paper, TINY, lambda *tag: np.random.default_rng(0))
    assert record["flow_rule"] == "physics" and record["flyable"] is not True


@pytest.mark.parametrize("algorithm", ["exact", "exact-fitness", "exact-time", "gam"])
@pytest.mark.parametrize("threshold", ["nan", "-5", "500"])
def test_threshold_is_refused_once_for_every_planner(tmp_path, capsys, algorithm, threshold):
    path = tmp_path / "m.npz"
    shape = (6, 6)
    GridMap(np.zeros(shape, bool), u=np.full(shape, 0.5), v=np.zeros(shape)).save(path)
    code = main(["plan", str(path), "--start", "1,1", "--goal", "6,6", "--vmax", "1.0",
                 "--algorithm", algorithm, f"--threshold={threshold}"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "threshold" in err


def test_a_current_without_vmax_is_named_on_stderr(tmp_path, capsys):
    path = tmp_path / "m.npz"
    shape = (6, 6)
    GridMap(np.zeros(shape, bool), u=np.full(shape, 0.5), v=np.zeros(shape)).save(path)
    assert main(["plan", str(path), "--start", "1,1", "--goal", "6,6", "--algorithm",
                 "exact"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ignored" in err and "--vmax" in err


def test_exact_fitness_uses_the_given_weights(capsys):
    for w2 in ("0.05", "2"):
        assert main(["plan", "config/maps/grid20.txt", "--start", "1,1", "--goal", "20,20",
                     "--algorithm", "exact", "--w-smoothness", w2, "--json"]) == 0
        r = json.loads(capsys.readouterr().out)
        assert r["fitness"] == pytest.approx(r["length_m"] + float(w2) * r["smoothness"])
