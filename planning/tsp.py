"""Multi-target planning (section 4.1.2): the visiting order (TSP-GAM, Algorithm 3) and the tour.

The tour is open: it starts at the first target P1, visits every other target once, in an
order to be chosen, and does not return. A cost matrix ``C`` (n × n, asymmetric allowed, inf
where no feasible leg exists) scores an order; an individual of the order GA is a read-only
int64 permutation of the targets 1..n-1.

Two GA recipes over the one loop `planning.evolution.evolve`:

- ``tsp-gam`` (Algorithm 3): feasible random orders first, elitism (the loop's), migration
  (Eq. 4 rates; a random slice of a superior order copied into the inferior one at the same
  positions, the rest kept in the inferior order), roulette selection (Eq. 9), order crossover
  (OX) within good/medium/poor thirds with probability Pc, inversion mutation with the top
  fifth exempt (probability Pm);
- ``tsp-ga``, the conventional GA over the order (the GA+GA and GA+improved-GA baselines):
  random orders, roulette, OX over the whole population, inversion for everyone.

`held_karp` gives the exact best order. `plan_tour` combines an order with the legs' paths.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning.evolution import Recipe, evolve
from planning.exact import NoPath, format_cell, reachable
from planning.flowrule import DEFAULT_THRESHOLD_DEG
from planning.operators import (
    migration_pairs,
    random_pairs,
    select_roulette,
)
from planning.scoring import path_record, round_sig, score_path

log = logging.getLogger(__name__)

#: the largest number of targets `held_karp` accepts (2^(n-1)·n² work)
HELD_KARP_MAX = 16
#: random orders drawn per individual while looking for feasible ones (TSP-GAM initialization)
INIT_DRAWS = 20


# --- the order problem -----------------------------------------------------------------------
@dataclass
class TourProblem:
    """An open tour from target 0 over the cost matrix `matrix` (inf = no feasible leg)."""

    matrix: np.ndarray
    penalty: float = field(init=False)

    def __post_init__(self):
        self.matrix = np.asarray(self.matrix, dtype=float)
        if self.matrix.ndim != 2 or self.matrix.shape[0] != self.matrix.shape[1]:
            raise UserError(f"tour cost matrix: shape {self.matrix.shape} is not square")
        finite = self.matrix[np.isfinite(self.matrix)]
        largest = float(np.abs(finite).max()) if finite.size else 1.0
        # one infeasible leg costs more than any tour of feasible legs
        self.penalty = 10.0 * max(1.0, self.n * largest)

    @property
    def n(self) -> int:
        return int(self.matrix.shape[0])


def _perm(values) -> np.ndarray:
    out = np.array(values, dtype=np.int64)
    out.flags.writeable = False
    return out


def order_costs(orders, matrix: np.ndarray) -> np.ndarray:
    """Cost of each order (rows of target indices 1..n-1) from target 0; inf if a leg is."""
    orders = np.atleast_2d(np.asarray(orders, dtype=np.int64))
    matrix = np.asarray(matrix, dtype=float)
    full = np.concatenate([np.zeros((len(orders), 1), dtype=np.int64), orders], axis=1)
    return matrix[full[:, :-1], full[:, 1:]].sum(axis=1)


def evaluate_orders(individuals, problem: TourProblem, params) -> np.ndarray:
    """Tour cost of each order; an infeasible leg counts `problem.penalty` (finite, roulette)."""
    if problem.n < 2:
        return np.zeros(len(individuals))
    orders = np.stack([np.asarray(o) for o in individuals])
    full = np.concatenate([np.zeros((len(orders), 1), dtype=np.int64), orders], axis=1)
    legs = problem.matrix[full[:, :-1], full[:, 1:]]
    return np.where(np.isfinite(legs), legs, problem.penalty).sum(axis=1)


# --- operators ---------------------------------------------------------------------------------
def _cuts(length: int, rng: np.random.Generator, min_span: int = 1):
    """Random slice [a, b) with b - a >= min_span (None when the order is too short)."""
    if length < min_span or length < 1:
        return None
    a = int(rng.integers(0, length - min_span + 1))
    b = int(rng.integers(a + min_span, length + 1))
    return a, b


def _member(values: np.ndarray, subset: np.ndarray) -> np.ndarray:
    """values ∈ subset for small non-negative target indices (faster than np.isin here)."""
    mask = np.zeros(int(max(values.max(), subset.max(initial=0))) + 1, dtype=bool)
    mask[subset] = True
    return mask[values]


def order_crossover(p1: np.ndarray, p2: np.ndarray, a: int, b: int) -> np.ndarray:
    """OX: the child keeps p1[a:b] in place and takes the other targets in p2's order,
    filling the positions from b onwards (wrapping round)."""
    length = len(p1)
    segment = p1[a:b]
    rolled = np.concatenate([p2[b:], p2[:b]])
    fill = rolled[~_member(rolled, segment)]
    child = np.empty(length, dtype=np.int64)
    child[(b + np.arange(length - (b - a))) % length] = fill
    child[a:b] = segment
    return _perm(child)


def insert_segment(immigrant: np.ndarray, emigrant: np.ndarray, a: int, b: int) -> np.ndarray:
    """Migration's T(·) for orders: emigrant[a:b] copied into the immigrant at the same
    positions; the immigrant's other targets keep their own order around it."""
    segment = emigrant[a:b]
    rest = immigrant[~_member(immigrant, segment)]
    return _perm(np.concatenate([rest[:a], segment, rest[a:]]))


def invert(order: np.ndarray, a: int, b: int) -> np.ndarray:
    """Inversion mutation: the slice [a, b) reversed."""
    child = np.array(order)
    child[a:b] = child[a:b][::-1]
    return _perm(child)


def initialize_random(problem: TourProblem, params, rng) -> list:
    """Conventional GA: `population` random orders."""
    targets = np.arange(1, problem.n)
    return [_perm(rng.permutation(targets)) for _ in range(int(params.population))]


def initialize_feasible_first(problem: TourProblem, params, rng) -> list:
    """TSP-GAM initialization: random orders, the feasible ones (every leg finite) first."""
    size = int(params.population)
    targets = np.arange(1, problem.n)
    feasible, other = [], []
    for _ in range(INIT_DRAWS * size):
        order = _perm(rng.permutation(targets))
        (feasible if np.isfinite(order_costs(order, problem.matrix)[0]) else other).append(order)
        if len(feasible) >= size:
            break
    return (feasible + other)[:size]


def migrate_orders(population, costs, problem, params, rng):
    """Migration (Eqs. 4, 8): order k immigrates with probability λ_k from an emigrant chosen
    by roulette on μ among the others, taking a random slice of it (`insert_segment`)."""
    out = list(population)
    for k, j in migration_pairs(costs, params, rng):
        cut = _cuts(len(population[k]), rng)
        if cut is not None:
            out[k] = insert_segment(population[k], population[j], *cut)
    return out


def _cross_pairs(population, pairs, params, rng):
    out = list(population)
    for i, j in pairs:
        if rng.random() >= params.pc:
            continue
        cut = _cuts(len(population[i]), rng)
        if cut is None:
            continue
        out[i] = order_crossover(population[i], population[j], *cut)
        out[j] = order_crossover(population[j], population[i], *cut)
    return out


def crossover_orders_grouped(population, costs, problem, params, rng):
    """TSP-GAM crossover: rank by cost, good/medium/poor thirds, OX pairs within a third (Pc)."""
    ranked = np.argsort(costs, kind="stable")
    pairs = [p for group in np.array_split(ranked, 3) for p in random_pairs(group, rng)]
    return _cross_pairs(population, pairs, params, rng)


def crossover_orders(population, costs, problem, params, rng):
    """Conventional crossover: OX pairs drawn from the whole population (Pc)."""
    return _cross_pairs(population, random_pairs(np.arange(len(population)), rng), params, rng)


def _mutate(population, candidates, params, rng):
    out = list(population)
    for i in candidates:
        if rng.random() < params.pm:
            cut = _cuts(len(population[i]), rng, min_span=2)
            if cut is not None:
                out[i] = invert(population[i], *cut)
    return out


def mutate_orders_elite_exempt(population, costs, problem, params, rng):
    """TSP-GAM mutation: inversion with probability Pm; the top ceil(elite_fraction · N) (the
    paper's 1/5) are exempt (Eq. 11)."""
    ranked = np.argsort(costs, kind="stable")
    exempt = math.ceil(params.elite_fraction * len(population))
    return _mutate(population, ranked[exempt:], params, rng)


def mutate_orders(population, costs, problem, params, rng):
    """Conventional mutation: inversion with probability Pm for every order."""
    return _mutate(population, range(len(population)), params, rng)


TSP_RECIPES = {
    "tsp-gam": Recipe("tsp-gam", initialize_feasible_first, evaluate_orders,
                      (migrate_orders, select_roulette, crossover_orders_grouped,
                       mutate_orders_elite_exempt)),
    "tsp-ga": Recipe("tsp-ga", initialize_random, evaluate_orders,
                     (select_roulette, crossover_orders, mutate_orders)),
}


@dataclass
class OrderResult:
    """The order found by an order GA (or the exact one): targets from 0, cost, convergence."""

    order: list
    cost: float
    converged_iteration: int | None = None
    history: list = field(default_factory=list)


def solve_order(matrix, recipe: str, params, rng: np.random.Generator) -> OrderResult:
    """Run the order GA `recipe` ("tsp-gam" or "tsp-ga") on `matrix`."""
    if recipe not in TSP_RECIPES:
        raise UserError(f"unknown order algorithm '{recipe}' (choose from "
                        f"{', '.join(sorted(TSP_RECIPES))})")
    problem = TourProblem(matrix)
    if problem.n < 2:
        raise UserError("a tour needs at least two targets")
    if problem.n == 2:
        return OrderResult([0, 1], float(problem.matrix[0, 1]), 0, [])
    run = evolve(TSP_RECIPES[recipe], problem, params, rng)
    order = [0] + [int(t) for t in run.best]
    cost = float(order_costs(run.best, problem.matrix)[0])
    history = [float(h) if h < problem.penalty else math.inf for h in run.history]
    return OrderResult(order, cost, run.converged_iteration, history)


# --- exact orders -----------------------------------------------------------------------------
def held_karp(matrix) -> tuple[list, float]:
    """The exact best open tour from target 0 (Held-Karp dynamic programme over subsets).

    Returns (order starting with 0, cost); the cost is inf when no order has all legs finite.
    Ties go to the lexicographically first order found by the programme.
    """
    matrix = np.asarray(matrix, dtype=float)
    n = matrix.shape[0]
    if n < 1 or matrix.shape != (n, n):
        raise UserError(f"tour cost matrix: shape {matrix.shape} is not square")
    if n > HELD_KARP_MAX:
        raise UserError(f"the exact tour handles at most {HELD_KARP_MAX} targets, got {n}")
    if n == 1:
        return [0], 0.0
    m = n - 1                                  # targets 1..n-1 are bits 0..m-1
    full = 1 << m
    best = np.full((full, m), np.inf)
    parent = np.full((full, m), -1, dtype=np.int64)
    for j in range(m):
        best[1 << j, j] = matrix[0, j + 1]
    leg = matrix[1:, 1:]                       # leg[i, j]: target i+1 -> target j+1
    for mask in range(1, full):
        members = [j for j in range(m) if mask >> j & 1]
        if len(members) < 2:
            continue
        for j in members:
            prev = mask ^ (1 << j)
            before = np.array([i for i in members if i != j])
            options = best[prev, before] + leg[before, j]
            k = int(np.argmin(options))
            best[mask, j] = options[k]
            parent[mask, j] = before[k]
    last = int(np.argmin(best[full - 1]))
    cost = float(best[full - 1, last])
    order, mask = [], full - 1
    j = last
    while j >= 0:
        order.append(j + 1)
        prev_j = int(parent[mask, j])
        mask ^= 1 << j
        j = prev_j
    return [0] + order[::-1], cost


def enumerate_tours(matrix) -> tuple[list, float]:
    """The exact best open tour from target 0 by trying every order (small n; a reference)."""
    matrix = np.asarray(matrix, dtype=float)
    n = matrix.shape[0]
    if n > 10:
        raise UserError(f"enumerating tours handles at most 10 targets, got {n}")
    orders = np.array(list(itertools.permutations(range(1, n))), dtype=np.int64)
    if orders.size == 0:
        return [0], 0.0
    total = order_costs(orders, matrix)
    k = int(np.argmin(total))
    return [0] + [int(t) for t in orders[k]], float(total[k])


# --- leg matrices ------------------------------------------------------------------------------
def euclidean_matrix(targets, cell_size: float = 1.0) -> np.ndarray:
    """Straight-line distances between the targets' cells, metres (the paper's TSP matrix)."""
    points = np.asarray(targets, dtype=float)
    return np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1) * float(cell_size)


def leg_matrix(gridmap: GridMap, targets, plan_leg, cost: str = "length_m"):
    """Cost matrix from a planner run for every ordered pair of targets (i -> j ≠ j -> i).

    ``plan_leg(i, j)`` returns a RunResult or ExactResult for the leg from target i to target
    j (or raises `planning.exact.NoPath`). The entry is the result's `cost` attribute, inf when
    the leg has no path or is not feasible. Returns ``(matrix, legs)`` with ``legs[(i, j)]``
    the result (None where NoPath was raised).
    """
    targets = [tuple(int(c) for c in t) for t in targets]
    n = len(targets)
    matrix = np.full((n, n), np.inf)
    np.fill_diagonal(matrix, 0.0)
    legs: dict = {}
    for i, j in itertools.permutations(range(n), 2):
        try:
            result = plan_leg(i, j)
        except NoPath:
            legs[(i, j)] = None
            continue
        legs[(i, j)] = result
        value = getattr(result, cost)
        if result.path is not None and result.feasible and value is not None:
            matrix[i, j] = float(value)
    return matrix, legs


# --- the combined strategies ---------------------------------------------------------------------
@dataclass(frozen=True)
class TourStrategy:
    """How a combined strategy plans a tour (its entry in `planning.registry`).

    ``matrix``: "euclidean" (straight lines) or "legs" (a planned leg for every ordered pair);
    ``order``: the order solver, "tsp-gam", "tsp-ga" or "held-karp";
    ``leg(gridmap, a, b, weights, vmax, threshold_deg, params, rng)``: plans one leg, ``rng()``
    giving its generator (called only by legs that draw);
    ``leg_flow_aware``: whether the legs obey the flow rule (reachability is checked under it);
    ``leg_cost``: the leg result's attribute the matrix holds; ``needs_vmax``: refused without.
    """

    name: str
    matrix: str
    order: str
    leg: Callable
    leg_flow_aware: bool
    leg_cost: str = "length_m"
    needs_vmax: bool = False


def _label(order) -> str:
    return "".join(f"P{i + 1}" for i in order)


@dataclass
class TourResult:
    """A multi-target plan: the order, the legs and the joined path, scored as one path.

    ``converged_iteration`` (GA strategies): the order GA's convergence iteration plus the mean
    convergence iteration of the legs flown (the iterations to fix the order, then those a
    typical leg needs to fix its path); None for the exact strategies. ``history``: the summed
    best cost of the legs flown after every iteration; ``fitness_history`` the same sum of the
    legs' E with the scenario's weights (comparable across strategies; the convergence figure).
    """

    strategy: str
    targets: list
    order: list
    order_cost: float
    legs: list
    path: np.ndarray | None
    length_m: float | None
    inflections: int | None
    smoothness: float | None
    fitness: float | None
    converged_iteration: float | None
    history: list
    fitness_history: list
    order_converged_iteration: int | None
    order_history: list
    infeasible_segments: list
    travel_time_s: float | None
    feasible: bool

    def to_dict(self) -> dict:
        """JSON-ready dict (byte-stable: floats to 10 significant digits, non-finite -> null)."""
        return {
            "algorithm": self.strategy,
            "strategy": self.strategy,
            "targets": [list(t) for t in self.targets],
            "order": [int(i) for i in self.order],
            "order_label": _label(self.order),
            "order_cost": round_sig(self.order_cost),
            **path_record(self),
            "converged_iteration": round_sig(self.converged_iteration),
            "order_converged_iteration": self.order_converged_iteration,
            "order_history": [round_sig(h) for h in self.order_history],
            "legs": self.legs,
        }


def _check_targets(gridmap: GridMap, targets) -> list[tuple]:
    try:
        points = [tuple(t) for t in targets]
    except TypeError:
        raise UserError(f"targets must be a list of grid cells, got {targets!r}") from None
    if len(points) < 2:
        raise UserError(f"a tour needs at least two points (the start P1 and a target), "
                        f"got {len(points)}")
    cells = [gridmap.check_cell(p, f"target P{k + 1}") for k, p in enumerate(points)]
    seen: dict = {}
    for k, cell in enumerate(cells):
        if cell in seen:
            raise UserError(f"targets P{seen[cell] + 1} and P{k + 1} are the same cell "
                            f"{format_cell(cell)}")
        seen[cell] = k
    return cells


def _check_reachable(gridmap, cells, vmax, threshold_deg):
    """UserError naming a target no other target reaches (or the start when it reaches none)."""
    for flow in (False, True):
        if flow and vmax is None:
            break
        ok = reachable(gridmap, cells, vmax if flow else None, threshold_deg)
        np.fill_diagonal(ok, False)
        why = (f" under the flow rule (vmax {vmax:g} m/s, threshold {threshold_deg:g}°)"
               if flow else "")
        if not ok[0].any():
            raise UserError(f"the start P1 {format_cell(cells[0])} reaches no other target on this "
                            f"map{why}")
        for j in range(1, len(cells)):
            if not ok[:, j].any():
                raise UserError(f"target P{j + 1} {format_cell(cells[j])} cannot be reached from any "
                                f"other target on this map{why}")


def _leg_dict(i, j, result) -> dict:
    record = {"from": int(i), "to": int(j)}
    record.update(result.to_dict())
    record["infeasible_count"] = len(result.infeasible_segments)
    return record


def _join(paths) -> np.ndarray:
    return np.concatenate([paths[0]] + [np.asarray(p)[1:] for p in paths[1:]]).astype(np.int64)


def plan_tour(gridmap: GridMap, targets, strategy: TourStrategy, params, rng_for,
              vmax: float | None = None, threshold_deg: float = DEFAULT_THRESHOLD_DEG,
              weights=(1.0, 1.0), known_legs: dict | None = None) -> TourResult:
    """Plan an open tour over `targets` (the first is the start P1) with a combined strategy.

    - ``tsp-gam+gam``: GAM legs for every ordered pair (flow-aware with vmax) -> their lengths
      (inf if infeasible) -> the TSP-GAM order -> those legs joined;
    - ``ga+ga`` / ``ga+improved-ga``: Euclidean matrix -> conventional order GA -> the legs of
      that order planned by the (flow-blind) conventional / improved GA;
    - ``exact``: exact shortest legs obeying the flow rule -> Held-Karp order;
    - ``exact-time``: exact fastest legs in the current -> the order of least total time.

    ``params`` are the path GA's (`GAParams`; the order GA uses its population, iterations, Pc,
    Pm and migration rates); ``rng_for(tag)`` gives the generator of a sub-task: ``"order"``
    for the order GA and ``"leg-P<i>-P<j>"`` (1-based) for a leg's GA. ``known_legs`` ({(i, j): result}, 0-based) are legs already planned (for
    example in parallel by the workflow, with the same generators); they are used as given.
    """
    cells = _check_targets(gridmap, targets)
    if vmax is not None:
        if not float(vmax) > 0:
            raise UserError(f"vmax = {vmax} must be a positive speed in m/s")
        if not gridmap.has_flow:
            raise UserError("the map has no flow data; plan without vmax or use a flow grid "
                            "map (built with `pierpath gridmap`)")
        vmax = float(vmax)
    if strategy.needs_vmax and vmax is None:
        raise UserError(f"{strategy.name} needs vmax (the vehicle's maximum speed, m/s) and a "
                        f"flow map")
    _check_reachable(gridmap, cells, vmax if strategy.leg_flow_aware else None, threshold_deg)

    def plan_leg(i, j):
        if known_legs is not None and (i, j) in known_legs:
            return known_legs[(i, j)]
        return strategy.leg(gridmap, cells[i], cells[j], weights, vmax, threshold_deg, params,
                            lambda: rng_for(f"leg-P{i + 1}-P{j + 1}"))

    legs: dict = {}
    if strategy.matrix == "euclidean":
        matrix = euclidean_matrix(cells, gridmap.cell_size)
    else:
        matrix, legs = leg_matrix(gridmap, cells, plan_leg, cost=strategy.leg_cost)
    if strategy.order == "held-karp":
        order, order_cost = held_karp(matrix)
        if not math.isfinite(order_cost):
            raise UserError(f"no order of the targets {' '.join(format_cell(c) for c in cells)} can be "
                            f"flown leg by leg on this map"
                            + (f" (vmax {vmax:g} m/s)" if vmax is not None else ""))
        solved = OrderResult(order, order_cost, None, [])
    else:
        solved = solve_order(matrix, strategy.order, params, rng_for("order"))
    pairs = list(zip(solved.order[:-1], solved.order[1:]))
    flown = []
    for i, j in pairs:
        if (i, j) not in legs:
            legs[(i, j)] = plan_leg(i, j)
        flown.append(legs[(i, j)])
    return _tour_result(strategy.name, gridmap, cells, solved, pairs, flown, weights, vmax,
                        threshold_deg, ga=strategy.order != "held-karp")


def _summed(histories: list) -> list:
    """Per iteration, the sum over the legs (None once any leg has no value)."""
    if not histories:
        return []
    return [None if any(h[t] is None for h in histories) else float(sum(h[t] for h in histories))
            for t in range(min(len(h) for h in histories))]


def _tour_result(strategy, gridmap, cells, solved, pairs, flown, weights, vmax, threshold_deg,
                 ga: bool) -> TourResult:
    leg_dicts = [_leg_dict(i, j, r) for (i, j), r in zip(pairs, flown)]
    converged = history = fitness_history = None
    if ga:
        converged = (solved.converged_iteration or 0) + float(
            np.mean([r.converged_iteration for r in flown]))
        history = _summed([r.history for r in flown])
        fitness_history = _summed([getattr(r, "fitness_history", []) for r in flown])
    common = {"strategy": strategy, "targets": list(cells), "order": list(solved.order),
              "order_cost": solved.cost, "legs": leg_dicts, "converged_iteration": converged,
              "history": history or [], "fitness_history": fitness_history or [],
              "order_converged_iteration": solved.converged_iteration,
              "order_history": list(solved.history)}
    if any(r.path is None for r in flown):
        return TourResult(path=None, length_m=None, inflections=None, smoothness=None,
                          fitness=None, infeasible_segments=[], travel_time_s=None,
                          feasible=False, **common)
    path = _join([np.asarray(r.path, dtype=np.int64) for r in flown])
    score = score_path(gridmap, path, weights, vmax, threshold_deg)
    return TourResult(path=path, length_m=score.length_m, inflections=score.inflections,
                      smoothness=score.smoothness, fitness=score.fitness,
                      infeasible_segments=score.infeasible_segments,
                      travel_time_s=score.travel_time_s,
                      feasible=score.flow_feasible and all(r.feasible for r in flown),
                      **common)
