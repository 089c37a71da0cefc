"""The one evolution loop of the GA family (the paper's Algorithm 1 skeleton).

Contract (read this if you write a recipe, e.g. TSP-GAM over permutations):

- An *individual* is any Python object; the loop never looks inside it. The population is a
  plain Python ``list`` of individuals. Individuals are **immutable by contract**: an operator
  that changes one returns a new object and never edits it in place (the loop caches each
  individual's cost by object identity, so an in-place edit would keep a stale cost).
- ``Recipe.initialize(problem, params, rng) -> list``: the initial population. An empty list
  means "no feasible individual could be made": `evolve` then returns an `Evolution` with
  ``best=None`` and ``feasible=False`` instead of raising.
- ``Recipe.evaluate(individuals, problem, params) -> np.ndarray``: one cost per individual,
  float, **lower is better** (roulette selection derives a positive fitness from it, 1/cost).
- ``Recipe.steps``: a tuple of operators, each a plain function
  ``(population, costs, problem, params, rng) -> population`` where ``costs`` is the float
  array of the population's current costs (kept up to date by the loop between steps).
  Operators may change the population size only if the next steps cope with it.
- ``params`` must have an integer ``iterations`` field; everything else in it is the recipe's.
- An operator with the attribute ``sees_elite = True`` is also given the loop's elite as
  ``elite=(individual, cost)`` (e.g. GAM's migration, where the elite may donate); it must
  not put the elite into the population it returns.

One iteration: evaluate → take the best individual out (elitism: it skips the operators) →
apply ``steps`` in order to the rest → put the elite back → record the best cost. The
history holds the best cost after every iteration (length ``params.iterations``).
``on_iteration(iteration, best_cost, best)`` is called after each iteration (1-based).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

Operator = Callable[[list, np.ndarray, Any, Any, np.random.Generator], list]


@dataclass(frozen=True)
class Recipe:
    """A GA variant: how to start, how to score (lower is better) and which operators to run;
    ``keeps_loops``: its operators leave loops in the paths (the paper's baselines, which have
    no remove-loops operator) unless the caller's parameters say otherwise."""

    name: str
    initialize: Callable[[Any, Any, np.random.Generator], list]
    evaluate: Callable[[Sequence, Any, Any], np.ndarray]
    steps: tuple[Operator, ...] = ()
    keeps_loops: bool = False


@dataclass
class Evolution:
    """What one run of `evolve` leaves: the best individual, its cost and the history."""

    best: Any
    best_cost: float
    history: list[float]
    initial_best_cost: float
    initial_best: Any = None

    @property
    def feasible(self) -> bool:
        """True when the run has an individual at all (initialization succeeded)."""
        return self.best is not None

    @property
    def converged_iteration(self) -> int:
        """First 1-based iteration whose best cost equals the final best; 0 if the start had it."""
        if not self.history or self.best is None:
            return 0
        final = self.best_cost
        tol = 1e-9 * max(1.0, abs(final))
        if self.initial_best_cost <= final + tol:
            return 0
        for i, value in enumerate(self.history, start=1):
            if value <= final + tol:
                return i
        return len(self.history)


class _CostCache:
    """Costs of the individuals seen in this iteration, keyed by object identity."""

    def __init__(self, recipe: Recipe, problem, params):
        self.recipe, self.problem, self.params = recipe, problem, params
        self.known: dict[int, float] = {}
        self.alive: list = []

    def costs(self, population: list, last: bool = False) -> np.ndarray:
        """The population's costs (the unknown ones evaluated, in order of first appearance);
        `last`: the iteration's last call, which keeps only this population's costs."""
        ids = list(map(id, population))
        known = self.known
        try:
            values = np.fromiter(map(known.__getitem__, ids), dtype=float, count=len(ids))
        except KeyError:
            missing = {i: ind for i, ind in zip(ids, population, strict=True) if i not in known}
            new = np.asarray(self.recipe.evaluate(list(missing.values()), self.problem,
                                                  self.params), dtype=float)
            known.update(zip(missing, new.tolist(), strict=True))
            values = np.fromiter(map(known.__getitem__, ids), dtype=float, count=len(ids))
        if last:
            self.known = dict(zip(ids, values.tolist(), strict=True))
            self.alive = [population]
        else:
            self.alive.append(population)  # keep objects alive so their ids stay unique
        return values


def evolve(recipe: Recipe, problem, params, rng: np.random.Generator,
           on_iteration: Callable[[int, float, Any], None] | None = None) -> Evolution:
    """Run `recipe` for ``params.iterations`` iterations with elitism; see the module contract."""
    iterations = int(params.iterations)
    population = list(recipe.initialize(problem, params, rng))
    if not population:
        return Evolution(best=None, best_cost=float("inf"), history=[],
                         initial_best_cost=float("inf"))
    cache = _CostCache(recipe, problem, params)
    costs = cache.costs(population)
    initial_best = float(costs.min())
    initial_individual = population[int(np.argmin(costs))]
    history: list[float] = []
    sees = [getattr(step, "sees_elite", False) for step in recipe.steps]
    last = len(recipe.steps) - 1
    for iteration in range(1, iterations + 1):
        elite_index = int(np.argmin(costs))
        elite = population[elite_index]
        rest = population[:elite_index] + population[elite_index + 1:]
        rest_costs = np.concatenate((costs[:elite_index], costs[elite_index + 1:]))
        for k, step in enumerate(recipe.steps):
            if not rest:
                break
            extra = {"elite": (elite, float(costs[elite_index]))} if sees[k] else {}
            rest = list(step(rest, rest_costs, problem, params, rng, **extra))
            if k < last:  # the last step's costs come with the whole population's below
                rest_costs = cache.costs(rest)
        population = [elite, *rest]
        costs = cache.costs(population, last=True)
        best_index = int(np.argmin(costs))
        history.append(float(costs[best_index]))
        if on_iteration is not None:
            on_iteration(iteration, float(costs[best_index]), population[best_index])
    best_index = int(np.argmin(costs))
    return Evolution(best=population[best_index], best_cost=float(costs[best_index]),
                     history=history, initial_best_cost=initial_best,
                     initial_best=initial_individual)


def first_settled(series: Sequence[float], initial: float, final: float) -> int:
    """First 1-based iteration from which every value of `series` equals `final` (relative
    tolerance 1e-9); 0 when `initial` and every value do."""
    tol = 1e-9 * max(1.0, abs(final))
    last = max((i for i, v in enumerate(series) if abs(v - final) > tol), default=-1)
    if last < 0:
        return 0 if abs(initial - final) <= tol else 1
    return min(last + 2, len(series))


def first_within(series: Sequence[float | None], initial: float | None, target: float,
                 share: float) -> int | None:
    """First iteration (0: the initial population) whose value is at most target·(1 + share);
    None when none is."""
    limit = target * (1.0 + share) + 1e-9 * max(1.0, abs(target))
    for i, value in enumerate([initial, *series]):
        if value is not None and value <= limit:
            return i
    return None
