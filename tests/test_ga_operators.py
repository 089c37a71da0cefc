"""Properties and hand-computed values of the GA operators (planning.operators, planning.paths)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning import operators as op
from planning import selection
from planning.algorithms import GAParams, PathProblem
from planning.flowrule import infeasible_segments
from planning.paths import (
    as_path,
    connect,
    cut_loops_many,
    interpolate,
    is_valid_path,
    remove_loops,
)


def random_problem(seed: int, shape, density: float) -> PathProblem:
    rng = np.random.default_rng(seed)
    obstacle = rng.random(shape) < density
    start = (1,) * len(shape)
    goal = tuple(shape)
    obstacle[tuple(c - 1 for c in start)] = False
    obstacle[tuple(c - 1 for c in goal)] = False
    return PathProblem(GridMap(obstacle=obstacle), start, goal)


def assert_valid(paths, problem):
    """GA paths are 1-D int64 arrays of cell numbers (Eq. 1); valid as coordinate paths."""
    for path in paths:
        assert isinstance(path, np.ndarray) and path.dtype == np.int64 and path.ndim == 1
        coords = problem.gridmap.coords(path)
        assert is_valid_path(coords, problem.gridmap, problem.start, problem.goal), coords


shapes = st.one_of(
    st.tuples(st.integers(4, 12), st.integers(4, 12)),
    st.tuples(st.integers(3, 6), st.integers(3, 6), st.integers(2, 4)),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), shape=shapes, density=st.floats(0.0, 0.35))
def test_every_operator_outputs_valid_paths(seed, shape, density):
    problem = random_problem(seed, shape, density)
    params = GAParams(population=12, iterations=1)
    rng = np.random.default_rng(seed)
    population = op.initialize_paths(problem.tables, params, rng)
    if not problem.goal_reachable:
        assert population == []
        return
    assert len(population) > 0
    assert_valid(population, problem)
    costs = op.path_costs(population, problem.tables, problem.weights)
    steps = [op.migrate, selection.select_roulette, op.crossover_common, op.crossover_segmented,
             op.mutate, op.mutate_adaptive]
    for step in steps:
        population = step(population, costs, problem.tables, params, rng)
        assert len(population) > 0
        assert_valid(population, problem)
        costs = op.path_costs(population, problem.tables, problem.weights)
    for path in population[:4]:
        child = op.replace_segment(path, problem.tables, rng)
        if child is not None:
            assert_valid([child], problem)
        other = population[-1]
        child = op.change_path(path, other, problem.tables, params, rng)
        if child is not None:
            assert_valid([child], problem)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), ndim=st.sampled_from([2, 3]))
def test_loop_removal_makes_cells_unique_and_keeps_continuity(seed, ndim):
    rng = np.random.default_rng(seed)
    shape = (6,) * ndim
    gm = GridMap(obstacle=np.zeros(shape, dtype=bool))
    from planning.gridgraph import moves
    steps = moves(ndim)
    nodes = [np.ones(ndim, dtype=np.int64)]
    for _ in range(40):
        nxt = nodes[-1] + steps[rng.integers(len(steps))]
        if np.all((nxt >= 1) & (nxt <= 6)):
            nodes.append(nxt)
    path = as_path(nodes)
    clean = remove_loops(path, gm)
    nums = gm.number(clean)
    assert len(np.unique(nums)) == len(nums)
    assert tuple(clean[0]) == tuple(path[0]) and tuple(clean[-1]) == tuple(path[-1])
    assert np.all(np.abs(np.diff(clean, axis=0)).max(axis=1) == 1) if len(clean) > 1 else True


def test_remove_loops_by_hand():
    gm = GridMap(obstacle=np.zeros((5, 5), dtype=bool))
    path = as_path([(1, 1), (2, 1), (3, 2), (2, 2), (2, 1), (3, 1), (4, 1)])
    assert remove_loops(path, gm).tolist() == [[1, 1], [2, 1], [3, 1], [4, 1]]
    unique = as_path([(1, 1), (2, 2)])
    assert remove_loops(unique, gm) is unique


def test_connect_mean_value_interpolation_free_and_around_obstacle():
    blocked = np.zeros((9, 9), dtype=bool)
    rng = np.random.default_rng(0)
    # Eq. 3 on a free grid: floor midpoints; (1,1)->(5,5) is the diagonal
    assert connect((1, 1), (5, 5), blocked, rng) == [(1, 1), (2, 2), (3, 3), (4, 4), (5, 5)]
    assert connect((1, 1), (5, 1), blocked, rng) == [(i, 1) for i in range(1, 6)]
    blocked[4, 2:7] = True  # a wall x = 5, y = 3..7
    nodes = connect((1, 5), (9, 5), blocked, rng)
    assert nodes is not None
    path = np.array(nodes)
    assert np.all(np.abs(np.diff(path, axis=0)).max(axis=1) == 1)
    assert not np.any(blocked[tuple(path.T - 1)])


def test_fitness_by_hand():
    problem = PathProblem(GridMap(obstacle=np.zeros((5, 5), dtype=bool)), (1, 1), (5, 5))
    cases = [
        ([(1, 1), (2, 2), (3, 3)], 2 * math.sqrt(2), 0.0),           # straight on: 180°
        ([(1, 1), (2, 2), (3, 2)], math.sqrt(2) + 1, 3.0),           # 135°: band (91, 136]
        ([(1, 1), (2, 1), (2, 2)], 2.0, 15.0),                       # 90°: band (46, 91]
        ([(1, 1), (2, 1), (1, 2)], 1 + math.sqrt(2), 200.0),         # 45°: band [0, 46]
        ([(1, 1), (2, 1), (2, 2), (3, 3)], 2 + math.sqrt(2), 18.0),  # 90° then 135°
    ]
    paths = [problem.grid.to_cells(p) for p, _, _ in cases]
    length, smooth, bad = op.path_terms(paths, problem.tables)
    np.testing.assert_allclose(length, [d for _, d, _ in cases])
    np.testing.assert_allclose(smooth, [s for _, _, s in cases])
    assert bad.tolist() == [0] * len(cases)
    e = op.path_costs(paths, problem.tables, (1.0, 2.0))
    np.testing.assert_allclose(e, [d + 2 * s for _, d, s in cases])
    e_length = op.path_costs(paths, problem.tables, (1.0, 0.0))
    np.testing.assert_allclose(e_length, [d for _, d, _ in cases])


def test_migration_rates_eq4():
    costs = np.array([5.0, 1.0, 3.0, 2.0, 4.0])
    lam, mu = selection.migration_rates(costs, GAParams(migration_I=1.0, migration_E=0.5))
    # ranks (best = 0): 4, 0, 2, 1, 3; species S = N - rank
    species = np.array([1, 5, 3, 4, 2])
    np.testing.assert_allclose(lam, 1.0 - species / 5)
    np.testing.assert_allclose(mu, 0.5 * species / 5)


def test_roulette_follows_weights():
    rng = np.random.default_rng(3)
    picks = selection.roulette(np.array([1.0, 0.0, 3.0]), rng, size=20000)
    counts = np.bincount(picks, minlength=3) / 20000
    assert counts[1] == 0
    assert abs(counts[2] - 0.75) < 0.02


@pytest.mark.parametrize("adaptive", [False, True])
@pytest.mark.parametrize("elite_fraction, exempt", [(0.2, 4), (0.5, 10)])
def test_gam_mutation_exempts_the_top_fraction_and_mutates_the_rest(elite_fraction, exempt,
                                                                    adaptive):
    problem = random_problem(1, (12, 12), 0.1)
    params = GAParams(population=20, pm=1.0, elite_fraction=elite_fraction,
                      adaptive_mutation=adaptive)
    rng = np.random.default_rng(0)
    population = op.initialize_paths(problem.tables, params, rng)
    costs = op.path_costs(population, problem.tables, problem.weights)
    out = op.mutate_gam(population, costs, problem.tables, params, rng)
    order = np.argsort(costs, kind="stable")
    assert all(out[k] is population[k] for k in order[:exempt])
    changed = sum(not np.array_equal(out[k], population[k]) for k in order[exempt:])
    assert changed >= (len(population) - exempt) // 2


def test_conventional_mutation_has_no_exempt_top():
    problem = random_problem(1, (12, 12), 0.1)
    params = GAParams(population=20, pm=1.0)
    rng = np.random.default_rng(0)
    population = op.initialize_paths(problem.tables, params, rng)
    costs = op.path_costs(population, problem.tables, problem.weights)
    out = op.mutate(population, costs, problem.tables, params, rng)
    best = np.argsort(costs, kind="stable")[:4]
    assert any(not np.array_equal(out[k], population[k]) for k in best)


def test_ga_cost_is_in_metres_like_the_reported_fitness():
    from planning.scoring import score_path

    gm = GridMap(obstacle=np.zeros((6, 6), dtype=bool), cell_size=2.0)
    problem = PathProblem(gm, (1, 1), (6, 6), weights=(1.0, 0.05))
    rng = np.random.default_rng(3)
    population = op.initialize_paths(problem.tables, GAParams(population=6), rng)
    costs = op.path_costs(population, problem.tables, problem.weights)
    for path, cost in zip(population, costs, strict=True):
        expected = score_path(gm, problem.grid.to_coords(path), problem.weights).fitness
        assert cost == pytest.approx(expected)


def test_initialization_reports_walled_off_goal():
    obstacle = np.zeros((8, 8), dtype=bool)
    obstacle[5, 5:] = True
    obstacle[5:, 5] = True
    problem = PathProblem(GridMap(obstacle=obstacle), (1, 1), (8, 8))
    assert not problem.goal_reachable
    assert op.initialize_paths(problem.tables, GAParams(), np.random.default_rng(0)) == []


def test_problem_validates_points():
    obstacle = np.zeros((5, 5), dtype=bool)
    obstacle[2, 2] = True
    gm = GridMap(obstacle=obstacle)
    with pytest.raises(UserError, match="outside"):
        PathProblem(gm, (0, 1), (5, 5))
    with pytest.raises(UserError, match="obstacle"):
        PathProblem(gm, (1, 1), (3, 3))
    with pytest.raises(UserError, match="same cell"):
        PathProblem(gm, (1, 1), (1, 1))


def test_layer_axis_follows_the_main_direction():
    gm = GridMap(obstacle=np.zeros((10, 6, 4), dtype=bool))
    assert PathProblem(gm, (1, 1, 1), (10, 6, 4)).layer_axis == 0
    assert PathProblem(gm, (1, 1, 1), (4, 6, 4)).layer_axis == 1
    assert PathProblem(gm, (1, 1, 1), (2, 2, 4)).layer_axis == 2
    layers = PathProblem(gm, (10, 1, 1), (1, 6, 4)).layers
    assert [int(layer[0, 0]) for layer in layers] == list(range(9, 1, -1))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), ndim=st.sampled_from([2, 3]))
def test_batched_loop_removal_equals_one_by_one(seed, ndim):
    rng = np.random.default_rng(seed)
    gm = GridMap(obstacle=np.zeros((5,) * ndim, dtype=bool))
    from planning.gridgraph import moves
    steps = moves(ndim)
    paths = []
    for _ in range(4):
        nodes = [np.ones(ndim, dtype=np.int64)]
        for _ in range(int(rng.integers(1, 30))):
            nxt = nodes[-1] + steps[rng.integers(len(steps))]
            if np.all((nxt >= 1) & (nxt <= 5)):
                nodes.append(nxt)
        paths.append(as_path(gm.number(np.array(nodes))))
    batched = cut_loops_many(paths, gm.n_cells)
    for path, cut in zip(paths, batched, strict=True):
        expected = gm.number(remove_loops(gm.coords(path), gm))
        assert cut.tolist() == expected.tolist()


def test_batched_interpolation_gives_continuous_connections():
    problem = random_problem(4, (15, 15), 0.25)
    grid = problem.grid
    rng = np.random.default_rng(0)
    free = np.flatnonzero(~grid.blocked)
    seeds = [rng.choice(free, 3, replace=False) for _ in range(40)]
    pieces = interpolate(seeds, grid, rng)
    assert sum(p is not None for p in pieces) >= 20
    for seed, piece in zip(seeds, pieces, strict=True):
        if piece is None:
            continue
        assert piece[0] == seed[0] and piece[-1] == seed[-1] and seed[1] in piece
        c = grid.to_coords(piece)
        assert np.all(np.abs(np.diff(c, axis=0)).max(axis=1) == 1)
        assert not grid.blocked[piece].any()


def test_flow_table_matches_flow_rule():
    rng = np.random.default_rng(2)
    shape = (7, 6)
    gm = GridMap(obstacle=np.zeros(shape, dtype=bool), u=rng.normal(0, 1.5, shape),
                 v=rng.normal(0, 1.5, shape))
    problem = PathProblem(gm, (1, 1), (7, 6), vmax=1.3)
    population = op.initialize_paths(problem.tables, GAParams(population=20), rng)
    _, _, bad = op.path_terms(population, problem.tables, flow=True)
    for path, count in zip(population, bad, strict=True):
        assert count == len(infeasible_segments(gm, gm.coords(path), 1.3))


def test_plain_mutation_rate_is_pm_outside_the_exempt_top(monkeypatch):
    """Eq. 11 (the default): every non-exempt path is mutated with probability Pm, whatever
    its rank (the adaptive one would mutate the worst twice as often)."""
    problem = random_problem(3, (14, 14), 0.05)
    params = GAParams(population=40, pm=0.3)
    rng = np.random.default_rng(5)
    population = op.initialize_paths(problem.tables, params, rng)
    costs = op.path_costs(population, problem.tables, problem.weights)
    calls = []
    monkeypatch.setattr(op, "_replace_segments",
                        lambda paths, p, r: calls.append(len(paths)) or [None] * len(paths))
    for _ in range(400):
        op.mutate_elite_exempt(population, costs, problem.tables, params, rng)
    exempt = math.ceil(0.2 * len(population))
    assert abs(sum(calls) / (400 * (len(population) - exempt)) - 0.3) < 0.02


def _two_paths_problem():
    problem = PathProblem(GridMap(obstacle=np.zeros((10, 10), dtype=bool)), (1, 1), (10, 10))
    t = problem.tables
    g = problem.grid
    straight = g.to_cells(np.array([(i, i) for i in range(1, 11)]))
    detour = g.to_cells(np.array([(1, 1)] + [(i, 2) for i in range(2, 10)] + [(10, 3)]
                                 + [(10, j) for j in range(4, 11)]))
    return t, straight, detour


@pytest.mark.parametrize("emigrates", [True, False])
def test_the_elite_donates_in_migration_only_when_it_emigrates(emigrates):
    t, straight, detour = _two_paths_problem()
    params = GAParams(population=10, elite_emigrates=emigrates)
    population = [detour] * 9
    costs = op.path_costs(population, t, t.weights)
    elite = (straight, float(op.path_costs([straight], t, t.weights)[0]))
    learned = 0
    for seed in range(20):
        out = op.migrate(population, costs, t, params, np.random.default_rng(seed), elite=elite)
        assert len(out) == 9 and all(p is not straight for p in out)
        learned += sum(not np.array_equal(p, detour) for p in out)
    assert (learned > 0) == emigrates


def test_random_initialization_gives_valid_paths_and_the_baselines_keep_loops():
    problem = random_problem(2, (12, 12), 0.15)
    params = GAParams(population=20)
    paths = op.initialize_random(problem.tables, params, np.random.default_rng(0))
    assert 0 < len(paths) <= 20
    assert_valid(paths, problem)           # the shared tables remove loops
    import dataclasses
    keep = dataclasses.replace(problem.tables, remove_loops=False)
    raw = op.initialize_random(keep, params, np.random.default_rng(0))
    assert problem.grid.valid_mask(raw, problem.start_cell, problem.goal_cell).all()
    assert any(len(np.unique(p)) < len(p) for p in raw)    # random waypoints wander back


def test_initialization_without_fallback_is_valid_and_short_where_the_fallback_fills_it():
    """grid20 has a wall that Eq. 3's midpoints cannot pass from the left half of its last
    rows (config/README.md, `init_fallback`): redrawing alone gives fewer than N valid
    paths, the graph fallback all N."""
    from pierpath.ground.gridmap import load_gridmap

    problem = PathProblem(load_gridmap("config/maps/grid20.txt"), (1, 1), (20, 20))
    for fallback in (False, True):
        params = GAParams(population=20, init_fallback=fallback)
        paths = op.initialize_paths(problem.tables, params, np.random.default_rng(0))
        assert_valid(paths, problem)
        assert (len(paths) == 20) == fallback and len(paths) > 0


@pytest.mark.parametrize("fallback", [True, False])
def test_a_waypoint_on_the_cell_before_it_adds_no_move_and_costs_no_path(fallback):
    """The baselines keep loops: a random waypoint drawn on the start or on the waypoint
    before it must give a stay-free path, not a dropped one (the population stays N; on a
    3-cell strip nearly every waypoint is such a stay)."""
    import dataclasses
    strip = PathProblem(GridMap(obstacle=np.zeros((3, 1), dtype=bool)), (3, 1), (1, 1))
    keep = dataclasses.replace(strip.tables, remove_loops=False)
    params = GAParams(population=10, init_fallback=fallback)
    for seed in range(30):
        paths = op.initialize_random(keep, params, np.random.default_rng(seed))
        assert len(paths) == 10
        for path in paths:
            assert (np.diff(path) != 0).all()
            assert strip.grid.valid_mask([path], strip.start_cell, strip.goal_cell).all()
    problem = random_problem(2, (12, 12), 0.15)
    keep = dataclasses.replace(problem.tables, remove_loops=False)
    for seed in range(10):
        raw = op.initialize_random(keep, GAParams(), np.random.default_rng(seed))
        assert len(raw) == 50
