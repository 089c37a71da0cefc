"""Multi-target layer: exact tours, TSP-GAM operators and recipes, combined strategies."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning import costs, exact, orders, registry, selection, tsp
from planning.algorithms import GAParams, PathProblem
from planning.registry import run_planner

SMALL = GAParams(population=10, iterations=8)


def _random_matrix(rng, n, p_inf=0.0):
    matrix = rng.random((n, n)) * 10
    matrix[rng.random((n, n)) < p_inf] = np.inf
    np.fill_diagonal(matrix, 0.0)
    return matrix


def _is_perm(order, n):
    return sorted(np.asarray(order).tolist()) == list(range(1, n))


def _rng_for(seed):
    return lambda tag: np.random.default_rng([seed, sum(map(ord, tag)), len(tag)])


# --- exact tours ---------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 7), p_inf=st.sampled_from([0.0, 0.3]))
def test_held_karp_matches_enumeration(seed, n, p_inf):
    matrix = _random_matrix(np.random.default_rng(seed), n, p_inf)
    order, cost = orders.held_karp(matrix)
    _, ref_cost = orders.enumerate_tours(matrix)
    assert order[0] == 0 and _is_perm(order[1:], n)
    if math.isinf(ref_cost):
        assert math.isinf(cost)
    else:
        assert cost == pytest.approx(ref_cost)
        assert orders.order_costs(order[1:], matrix)[0] == pytest.approx(cost)


def test_held_karp_hand_checked_asymmetric():
    # 0 -> 2 -> 1 -> 3 costs 1 + 1 + 1; every other order pays a 5 somewhere
    m = np.full((4, 4), 5.0)
    np.fill_diagonal(m, 0)
    m[0, 2] = m[2, 1] = m[1, 3] = 1.0
    assert orders.held_karp(m) == ([0, 2, 1, 3], 3.0)
    assert orders.held_karp(m.T)[1] == 7.0  # reversed: no cheap leg leaves 0; 0 -> 3 -> 1 -> 2
    assert orders.held_karp([[0.0]]) == ([0], 0.0)
    with pytest.raises(UserError, match="at most"):
        orders.held_karp(np.zeros((17, 17)))


# --- operators -----------------------------------------------------------------------------
def test_order_crossover_hand_checked():
    p1 = np.array([1, 2, 3, 4, 5, 6, 7, 8])
    p2 = np.array([8, 6, 4, 2, 7, 5, 3, 1])
    child = orders.order_crossover(p1, p2, 2, 5)         # keeps 3 4 5 at positions 2..4
    assert child.tolist() == [2, 7, 3, 4, 5, 1, 8, 6]
    assert not child.flags.writeable


def test_insert_segment_and_invert_hand_checked():
    immigrant = np.array([5, 4, 3, 2, 1])
    emigrant = np.array([1, 2, 3, 4, 5])
    assert orders.insert_segment(immigrant, emigrant, 1, 3).tolist() == [5, 2, 3, 4, 1]
    assert orders.invert(emigrant, 1, 4).tolist() == [1, 4, 3, 2, 5]


OPERATORS = [orders.migrate_orders, selection.select_roulette, orders.crossover_orders_grouped,
             orders.crossover_orders, orders.mutate_orders_elite_exempt, orders.mutate_orders]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 9), size=st.integers(2, 12))
def test_operators_make_permutations(seed, n, size):
    rng = np.random.default_rng(seed)
    problem = orders.TourProblem(_random_matrix(rng, n, 0.2))
    params = GAParams(population=size, pc=1.0, pm=1.0)
    for init in (orders.initialize_random, orders.initialize_feasible_first):
        population = init(problem, params, rng)
        assert len(population) == size
        for step in OPERATORS:
            cost = orders.evaluate_orders(population, problem, params)
            population = step(population, cost, problem, params, rng)
            assert len(population) == size
            assert all(_is_perm(o, n) and not o.flags.writeable for o in population)


def test_elite_fifth_is_not_mutated():
    rng = np.random.default_rng(0)
    problem = orders.TourProblem(_random_matrix(rng, 7))
    params = GAParams(population=10, pm=1.0)
    population = orders.initialize_random(problem, params, rng)
    cost = orders.evaluate_orders(population, problem, params)
    out = orders.mutate_orders_elite_exempt(population, cost, problem, params, rng)
    best_two = np.argsort(cost)[:2]
    assert all(out[i] is population[i] for i in best_two)
    assert sum(out[i] is not population[i] for i in range(10)) == 8


def test_feasible_orders_come_first_and_penalty_ranks_them():
    m = np.full((5, 5), np.inf)
    np.fill_diagonal(m, 0)
    for a, b in [(0, 3), (3, 1), (1, 4), (4, 2)]:
        m[a, b] = 1.0
    problem = orders.TourProblem(m)
    population = orders.initialize_feasible_first(problem, GAParams(population=6),
                                               np.random.default_rng(1))
    cost = orders.evaluate_orders(population, problem, None)
    feasible = cost < problem.penalty
    assert feasible[0] and not feasible.all()
    assert np.all(np.diff(feasible.astype(int)) <= 0)   # feasible ones first
    assert all(population[i].tolist() == [3, 1, 4, 2] for i in np.flatnonzero(feasible))
    assert np.all(cost[feasible] == 4.0) and np.all(np.isfinite(cost))


# --- order GAs -------------------------------------------------------------------------------
@pytest.mark.parametrize("n, hits_needed", [(5, 10), (8, 5)])
def test_tsp_gam_finds_the_exact_order(n, hits_needed):
    hits = 0
    for seed in range(10):
        matrix = _random_matrix(np.random.default_rng(seed), n)
        _, best = orders.held_karp(matrix)
        found = orders.solve_order(matrix, "tsp-gam", GAParams(),
                                np.random.default_rng(100 + seed))
        assert found.order[0] == 0 and _is_perm(found.order[1:], n)
        assert found.cost >= best - 1e-12
        hits += math.isclose(found.cost, best)
    assert hits >= hits_needed


def test_solve_order_is_reproducible_and_checks_names():
    matrix = _random_matrix(np.random.default_rng(4), 6)
    a = orders.solve_order(matrix, "tsp-ga", GAParams(), np.random.default_rng(9))
    b = orders.solve_order(matrix, "tsp-ga", GAParams(), np.random.default_rng(9))
    assert a == b and len(a.history) == 50
    with pytest.raises(UserError, match="unknown order algorithm"):
        orders.solve_order(matrix, "ant-colony", GAParams(), np.random.default_rng(0))


# --- matrices and tours ------------------------------------------------------------------------
def _flow_map():
    """12×10, one obstacle block, a current of 1.0 m/s along +x with a strong band (1.6 m/s)."""
    shape = (12, 10)
    obstacle = np.zeros(shape, bool)
    obstacle[5:7, 1:4] = True
    u = np.full(shape, 1.0)
    u[3:9, 6:10] = 1.6
    return GridMap(obstacle, u=u, v=np.zeros(shape))


TARGETS = [(2, 2), (11, 3), (10, 9), (2, 9)]


def test_euclidean_matrix():
    m = tsp.euclidean_matrix([(1, 1), (4, 5)], cell_size=2.0)
    assert m.tolist() == [[0.0, 10.0], [10.0, 0.0]]


def test_leg_matrix_is_asymmetric_in_a_current():
    g = _flow_map()
    m, legs = tsp.leg_matrix(TARGETS, lambda i, j: exact.shortest_path(
        g, TARGETS[i], TARGETS[j], vmax=1.4))
    assert set(legs) == set(itertools.permutations(range(4), 2))
    assert np.all(np.diag(m) == 0)
    upstream = legs[(2, 3)]                           # (10, 9) -> (2, 9) against the current
    assert m[2, 3] == pytest.approx(upstream.length_m)
    assert m[2, 3] > m[3, 2]                           # the downstream way is the straight one


def _check_tour(result, gridmap, targets):
    path = result.path
    assert np.all(np.abs(np.diff(path, axis=0)).max(axis=1) == 1)
    assert not gridmap.is_obstacle(path).any()
    assert result.order[0] == 0 and sorted(result.order) == list(range(len(targets)))
    # the targets are visited in the tour's order (a leg may pass over a later target early)
    position = 0
    for k in result.order:
        later = np.flatnonzero(np.all(path[position:] == targets[k], axis=1))
        assert later.size, f"target {k} not visited after node {position}"
        position += int(later[0])
    assert np.all(path[0] == targets[result.order[0]]) and position == len(path) - 1
    assert result.length_m == pytest.approx(sum(leg["length_m"] for leg in result.legs))
    assert len(path) == sum(len(leg["path"]) for leg in result.legs) - (len(result.legs) - 1)
    d = result.to_dict()
    assert json.loads(json.dumps(d)) == d


def test_exact_tour_is_the_best_order():
    g = _flow_map()
    result = registry.plan_tour(g, TARGETS, "exact", SMALL, _rng_for(0), vmax=1.4)
    _check_tour(result, g, TARGETS)
    assert result.feasible and result.infeasible_segments == []
    assert result.converged_iteration is None
    m, _ = tsp.leg_matrix(TARGETS, lambda i, j: exact.shortest_path(
        g, TARGETS[i], TARGETS[j], vmax=1.4))
    for perm in itertools.permutations(range(1, 4)):
        assert result.length_m <= orders.order_costs(perm, m)[0] + 1e-9
    timed = registry.plan_tour(g, TARGETS, "exact-time", SMALL, _rng_for(0), vmax=1.4)
    _check_tour(timed, g, TARGETS)
    assert timed.travel_time_s <= result.travel_time_s + 1e-9
    assert result.fitness == pytest.approx(result.length_m + 0.05 * costs.smoothness(result.path))
    # the min-E tour: Held-Karp over exact min-E legs, never above another order's E sum
    weights = (1.0, 0.5)
    least = registry.plan_tour(g, TARGETS, "exact-fitness", SMALL, _rng_for(0), vmax=1.4,
                               weights=weights)
    _check_tour(least, g, TARGETS)
    e, _ = tsp.leg_matrix(TARGETS, lambda i, j: exact.fitness_optimal_path(
        g, TARGETS[i], TARGETS[j], weights=weights, vmax=1.4), cost="fitness")
    assert least.order_cost == pytest.approx(orders.enumerate_tours(e)[1])
    shortest_e = sum(w * leg[k] for leg in result.legs
                     for w, k in zip(weights, ("length_m", "smoothness"), strict=True))
    assert least.order_cost <= shortest_e + 1e-9


@pytest.mark.parametrize("strategy", ["ga+ga", "ga+improved-ga", "tsp-gam+gam"])
def test_ga_tours_are_continuous_and_reproducible(strategy):
    g = _flow_map()
    targets = TARGETS[:3]
    a = registry.plan_tour(g, targets, strategy, SMALL, _rng_for(1), vmax=1.4)
    _check_tour(a, g, targets)
    assert a.converged_iteration is not None and len(a.history) == SMALL.iterations
    per_leg = sum(leg["paper_rule_infeasible_count"] for leg in a.legs)
    assert per_leg == len(a.paper_infeasible)
    b = registry.plan_tour(g, targets, strategy, SMALL, _rng_for(1), vmax=1.4)
    assert json.dumps(a.to_dict(), sort_keys=True) == json.dumps(b.to_dict(), sort_keys=True)
    if strategy == "tsp-gam+gam":
        assert a.feasible
    else:                                              # flow-blind: order from straight lines
        assert a.order_cost == pytest.approx(orders.order_costs(
            a.order[1:], tsp.euclidean_matrix(targets))[0])


@pytest.mark.parametrize("targets, message", [
    ([(2, 2)], "at least two points"),
    ([(2, 2), (6, 2)], r"target P2 \(6, 2\) is on an obstacle"),
    ([(2, 2), (13, 2)], "outside"),
    ([(2, 2), (4, 4), (2, 2)], "P1 and P3 are the same cell"),
    ([(2, 2), (12, 1), (4, 4)], r"target P2 \(12, 1\) cannot be reached from any other"),
])
def test_bad_targets(targets, message):
    g = _flow_map()
    g.obstacle[10, 1] = g.obstacle[11, 1] = g.obstacle[10, 0] = True  # walls in (12, 1)
    with pytest.raises(UserError, match=message):
        registry.plan_tour(g, targets, "exact", SMALL, _rng_for(0))


def test_bad_settings():
    g = _flow_map()
    plain = GridMap(g.obstacle)
    with pytest.raises(UserError, match="unknown tour strategy"):
        registry.plan_tour(g, TARGETS, "greedy", SMALL, _rng_for(0))
    with pytest.raises(UserError, match="needs vmax"):
        registry.plan_tour(g, TARGETS, "exact-time", SMALL, _rng_for(0))
    with pytest.raises(UserError, match="no flow data"):
        registry.plan_tour(plain, TARGETS, "exact", SMALL, _rng_for(0), vmax=1.4)
    with pytest.raises(UserError, match="vmax"):
        registry.plan_tour(g, TARGETS, "exact", SMALL, _rng_for(0), vmax=0.0)


def test_target_cut_off_by_the_current_is_named():
    shape = (8, 5)
    g = GridMap(np.zeros(shape, bool), u=np.full(shape, 1.6), v=np.zeros(shape))
    # everything flows to +x faster than the vehicle: nothing reaches the leftmost column
    with pytest.raises(UserError, match=r"target P2 \(1, 3\) .* under the flow rule"):
        registry.plan_tour(g, [(4, 3), (1, 3), (8, 3)], "exact", SMALL, _rng_for(0), vmax=1.4)


def test_known_legs_are_used_as_given():
    g = _flow_map()
    fresh = registry.plan_tour(g, TARGETS[:3], "ga+ga", SMALL, _rng_for(2), vmax=1.4)
    known = {(leg["from"], leg["to"]): None for leg in fresh.legs}
    for i, j in known:
        known[(i, j)] = run_planner(PathProblem(g, TARGETS[i], TARGETS[j], vmax=1.4), "ga",
                                    SMALL, _rng_for(2)(f"leg-P{i + 1}-P{j + 1}"))
    again = registry.plan_tour(g, TARGETS[:3], "ga+ga", SMALL, _rng_for(2), vmax=1.4,
                               known_legs=known)
    assert json.dumps(again.to_dict()) == json.dumps(fresh.to_dict())


def test_exact_time_tour_obeys_the_physics_rule_at_a_threshold_the_paper_rule_forbids():
    """The fastest tour's legs are flyable by construction (physics rule): its reachability
    check and its record's flow rule are the physics rule's, not the task's. At a threshold
    of 60° the paper's rule forbids the only move through a current of 1.1 m/s at 62° to it,
    which a 1 m/s vehicle flies (ground speed 0.75 m/s); the single leg is planned, so the
    tour must be too."""
    u, v = np.zeros((5, 1)), np.zeros((5, 1))
    u[2, 0], v[2, 0] = 1.1 * math.cos(math.radians(62)), 1.1 * math.sin(math.radians(62))
    g = GridMap(obstacle=np.zeros((5, 1), bool), u=u, v=v)
    leg = registry.plan("exact-time", g, registry.Task(start=(1, 1), goal=(5, 1), vmax=1.0,
                                                       threshold_deg=60.0, rule="paper"))
    tour = registry.plan("exact-time", g, registry.Task(targets=((1, 1), (5, 1)), vmax=1.0,
                                                        threshold_deg=60.0, rule="paper"))
    assert leg["flow_rule"] == tour["flow_rule"] == "physics"
    assert tour["flyable"] and not tour["paper_rule_feasible"]
    assert tour["travel_time_s"] == leg["travel_time_s"]
    assert tour["path"] == leg["path"] == [[x, 1] for x in range(1, 6)]
