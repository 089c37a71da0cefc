"""The visiting order of a multi-target tour (section 4.1.2): order GAs and exact orders.

The tour is open: it starts at target 0 (P1), visits every other target once and does not
return. A cost matrix ``C`` (n × n, asymmetric allowed, inf where no feasible leg exists)
scores an order; an individual of the order GA is a read-only int64 permutation of the
targets 1..n-1.

Two GA recipes over the one loop `planning.evolution.evolve` (selection, migration pairs and
pairing from `planning.selection`):

- ``tsp-gam`` (Algorithm 3): feasible random orders first, elitism (the loop's), migration
  (Eq. 4 rates; a random slice of a superior order copied into the inferior one at the same
  positions, the rest kept in the inferior order), roulette selection (Eq. 9), order crossover
  (OX) within good/medium/poor thirds with probability Pc, inversion mutation with the top
  fifth exempt (probability Pm);
- ``tsp-ga``, the conventional GA over the order (the GA+GA and GA+improved-GA baselines):
  random orders, roulette, OX over the whole population, inversion for everyone.

`held_karp` gives the exact best order, `enumerate_tours` the same by brute force (a check).
Tour assembly (leg matrices, strategies, the joined path) is `planning.tsp`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from pierpath.ground.errors import UserError
from planning.evolution import Recipe, evolve
from planning.selection import (
    exempt_count,
    migration_pairs,
    random_pairs,
    rank_groups,
    select_roulette,
)

#: the largest number of targets `held_karp` accepts (2^(n-1)·n² work)
HELD_KARP_MAX = 16
#: random orders drawn per individual while looking for feasible ones (TSP-GAM initialization)
INIT_DRAWS = 20
#: one infeasible leg costs this many times the largest possible tour of feasible legs, so
#: every feasible order ranks above every infeasible one and the roulette still sees a
#: finite cost
INFEASIBLE_FACTOR = 10.0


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
        self.penalty = INFEASIBLE_FACTOR * max(1.0, self.n * largest)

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
    pairs = [p for group in rank_groups(costs) for p in random_pairs(group, rng)]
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
    return _mutate(population, ranked[exempt_count(len(population), params):], params, rng)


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
