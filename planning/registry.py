"""The planners, in one table: name, kind, display label, flow-awareness and one `plan` entry.

Three kinds of planner:

- ``ga``: a recipe of the GA family (`planning.algorithms`) on one start/goal task;
- ``exact``: an exact reference (`planning.exact`) on one start/goal task; each also plans
  tours (exact legs, Held-Karp order over the legs' length, E or travel time, `planning.tsp`);
- ``tour``: a combined multi-target strategy (`planning.tsp`): a leg matrix, an order solver
  and a leg planner.

Every list of planner names (the CLI's choices, the config's allowed names and defaults, the
exact references a scenario reports, the report's labels) derives from `PLANNERS`; adding a
planner is one entry here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning import algorithms, exact, tsp
from planning.algorithms import GAParams, PathProblem
from planning.checks import DEFAULT_WEIGHTS, check_task
from planning.flowrule import DEFAULT_THRESHOLD_DEG
from planning.gridgraph import DEFAULT_CLEARANCE, DEFAULT_RULE

KINDS = ("ga", "exact", "tour")


@dataclass(frozen=True)
class Task:
    """What to plan: a start and a goal cell, or ``targets`` (the first is the start P1) for a
    tour; the vehicle's speed ``vmax`` (m/s, None: flow-blind), the flow rule's
    ``threshold_deg``, the Eq. 5 weights (ω1, ω2), the ``clearance`` rule of every planner and
    the flow ``rule`` of the flow-aware ones (`planning.gridgraph.CLEARANCES`, ``RULES``)."""

    start: tuple | None = None
    goal: tuple | None = None
    targets: tuple | None = None
    vmax: float | None = None
    threshold_deg: float = DEFAULT_THRESHOLD_DEG
    weights: tuple = DEFAULT_WEIGHTS
    clearance: str = DEFAULT_CLEARANCE
    rule: str = DEFAULT_RULE

    @property
    def is_tour(self) -> bool:
        return self.targets is not None


@dataclass(frozen=True)
class Planner:
    """One planner. ``flow_aware``: it obeys the flow rule when vmax is given (the others only
    report infeasible segments); ``tours``: it plans a multi-target task; ``needs_vmax``: it is
    refused without vmax; ``rule``: the flow rule it obeys whatever the task says (None: the
    task's); ``colour``: its colour in every figure (a baseline and its tour strategy share
    one, as GA and GA+GA do)."""

    name: str
    kind: str
    label: str
    flow_aware: bool
    tours: bool = False
    needs_vmax: bool = False
    recipe: algorithms.Recipe | None = None
    exact: Callable | None = None
    strategy: tsp.TourStrategy | None = None
    rule: str | None = None
    colour: str | None = None


def _ga_leg(recipe):
    def leg(gridmap, a, b, weights, vmax, threshold_deg, clearance, rule, params, rng,
            shared=None):
        problem = PathProblem(gridmap, a, b, weights=weights, vmax=vmax,
                              threshold_deg=threshold_deg, clearance=clearance, rule=rule,
                              shared=shared)
        return algorithms.run_planner(problem, recipe, params, rng())
    return leg


def _exact_shortest(gridmap, start, goal, weights, vmax, threshold_deg, clearance, rule):
    return exact.shortest_path(gridmap, start, goal, vmax=vmax, threshold_deg=threshold_deg,
                               weights=weights, clearance=clearance, rule=rule)


def _exact_fitness(gridmap, start, goal, weights, vmax, threshold_deg, clearance, rule):
    return exact.fitness_optimal_path(gridmap, start, goal, weights=weights, vmax=vmax,
                                      threshold_deg=threshold_deg, clearance=clearance,
                                      rule=rule)


def _exact_time(gridmap, start, goal, weights, vmax, threshold_deg, clearance, rule):
    return exact.time_optimal_path(gridmap, start, goal, vmax=vmax, threshold_deg=threshold_deg,
                                   weights=weights, clearance=clearance)


def _exact_leg(runner):
    def leg(gridmap, a, b, weights, vmax, threshold_deg, clearance, rule, params, rng,
            shared=None):
        return runner(gridmap, a, b, weights, vmax, threshold_deg, clearance, rule)
    return leg


_GA_LEG = _ga_leg(algorithms.CONVENTIONAL_GA)
_IMPROVED_LEG = _ga_leg(algorithms.IMPROVED_GA)
_GAM_LEG = _ga_leg(algorithms.GAM)

#: every planner, in the order lists of them are shown (CLI choices, config defaults)
PLANNERS: tuple[Planner, ...] = (
    Planner("ga", "ga", "Conventional GA", flow_aware=False, recipe=algorithms.CONVENTIONAL_GA,
            colour="tab:blue"),
    Planner("improved-ga", "ga", "Improved GA", flow_aware=False,
            recipe=algorithms.IMPROVED_GA, colour="tab:orange"),
    Planner("gam", "ga", "GAM", flow_aware=True, recipe=algorithms.GAM, colour="tab:green"),
    Planner("gam-physics", "ga", "GAM (physics rule)", flow_aware=True, recipe=algorithms.GAM,
            rule="physics", colour="tab:cyan"),
    Planner("exact", "exact", "exact shortest", flow_aware=True, tours=True,
            exact=_exact_shortest,
            strategy=tsp.TourStrategy("exact", "legs", "held-karp", _exact_leg(_exact_shortest),
                                      leg_flow_aware=True), colour="black"),
    Planner("exact-fitness", "exact", "exact min E", flow_aware=True, tours=True,
            exact=_exact_fitness,
            strategy=tsp.TourStrategy("exact-fitness", "legs", "held-karp",
                                      _exact_leg(_exact_fitness), leg_flow_aware=True,
                                      leg_cost="fitness"), colour="tab:gray"),
    Planner("exact-time", "exact", "exact fastest", flow_aware=True, tours=True,
            needs_vmax=True, exact=_exact_time,
            strategy=tsp.TourStrategy("exact-time", "legs", "held-karp", _exact_leg(_exact_time),
                                      leg_flow_aware=True, leg_cost="travel_time_s",
                                      needs_vmax=True, rule="physics"), colour="tab:purple"),
    Planner("ga+ga", "tour", "GA+GA", flow_aware=False, tours=True,
            strategy=tsp.TourStrategy("ga+ga", "euclidean", "tsp-ga", _GA_LEG,
                                      leg_flow_aware=False), colour="tab:blue"),
    Planner("ga+improved-ga", "tour", "GA+improved GA", flow_aware=False, tours=True,
            strategy=tsp.TourStrategy("ga+improved-ga", "euclidean", "tsp-ga", _IMPROVED_LEG,
                                      leg_flow_aware=False), colour="tab:orange"),
    Planner("tsp-gam+gam", "tour", "TSP-GAM+GAM", flow_aware=True, tours=True,
            strategy=tsp.TourStrategy("tsp-gam+gam", "legs", "tsp-gam", _GAM_LEG,
                                      leg_flow_aware=True), colour="tab:green"),
    Planner("tsp-gam+gam-physics", "tour", "TSP-GAM+GAM (physics rule)", flow_aware=True,
            tours=True, rule="physics",
            strategy=tsp.TourStrategy("tsp-gam+gam-physics", "legs", "tsp-gam", _GAM_LEG,
                                      leg_flow_aware=True, rule="physics"), colour="tab:cyan"),
)

#: planners beyond the paper (the tables say so)
BEYOND_PAPER = ("gam-physics", "tsp-gam+gam-physics")

BY_NAME = {p.name: p for p in PLANNERS}
LABELS = {p.name: p.label for p in PLANNERS}
#: a planner's figure colour by name and by label (the figures see labels)
COLOURS = {p.name: p.colour for p in PLANNERS if p.colour}
COLOURS_BY_LABEL = {p.label: p.colour for p in PLANNERS if p.colour}


def names(kind: str | None = None, tours: bool | None = None) -> tuple[str, ...]:
    """Planner names of one kind (all kinds: None), optionally only those that do (True) or do
    not (False) plan tours, in `PLANNERS` order."""
    return tuple(p.name for p in PLANNERS
                 if (kind is None or p.kind == kind) and (tours is None or p.tours == tours))


def get(name: str) -> Planner:
    """The planner called `name`; UserError listing the known names otherwise."""
    try:
        return BY_NAME[name]
    except (KeyError, TypeError):
        raise UserError(f"unknown planner {name!r}; known: {', '.join(BY_NAME)}") from None


def exact_references(tour: bool, vmax: float | None) -> list[str]:
    """The exact references a scenario reports: every exact planner that fits the task."""
    return [p.name for p in PLANNERS if p.kind == "exact" and (p.tours or not tour)
            and (vmax or not p.needs_vmax)]


# --- running by name ---------------------------------------------------------------------------
def problem_for(name: str, gridmap: GridMap, task: Task,
                shared: algorithms.SharedSetup | None = None) -> PathProblem:
    """The GA problem of a single-leg task for the planner called `name` (its own rule, if it
    has one, over the task's); ``shared``: set-up tables to reuse (`SharedSetup`)."""
    return PathProblem(gridmap, task.start, task.goal, weights=task.weights, vmax=task.vmax,
                       threshold_deg=task.threshold_deg, clearance=task.clearance,
                       rule=get(name).rule or task.rule, shared=shared)


def run_planner(problem: PathProblem, name: str, params: GAParams,
                rng: np.random.Generator) -> algorithms.RunResult:
    """Run the GA called `name` on a problem."""
    planner = BY_NAME.get(name) if isinstance(name, str) else None
    if planner is None or planner.kind != "ga":
        raise UserError(f"unknown algorithm {name!r}; known: {', '.join(sorted(names('ga')))}")
    result = algorithms.run_planner(problem, planner.recipe, params, rng)
    result.algorithm = name
    return result


def run_exact(name: str, gridmap: GridMap, start, goal, weights=DEFAULT_WEIGHTS,
              vmax: float | None = None, threshold_deg: float = DEFAULT_THRESHOLD_DEG,
              clearance: str = DEFAULT_CLEARANCE,
              rule: str = DEFAULT_RULE) -> exact.ExactResult:
    """Run the exact planner called `name`."""
    planner = BY_NAME.get(name) if isinstance(name, str) else None
    if planner is None or planner.kind != "exact":
        raise UserError(f"unknown exact algorithm '{name}' (choose from "
                        f"{', '.join(sorted(names('exact')))})")
    return planner.exact(gridmap, start, goal, weights, vmax, threshold_deg, clearance, rule)


def plan_tour(gridmap: GridMap, targets, name: str, params, rng_for,
              vmax: float | None = None, threshold_deg: float = DEFAULT_THRESHOLD_DEG,
              weights=DEFAULT_WEIGHTS, known_legs: dict | None = None,
              clearance: str = DEFAULT_CLEARANCE, rule: str = DEFAULT_RULE,
              shared: algorithms.SharedSetup | None = None) -> tsp.TourResult:
    """Plan a tour with the strategy called `name` (`planning.tsp.plan_tour`)."""
    planner = BY_NAME.get(name) if isinstance(name, str) else None
    if planner is None or not planner.tours:
        raise UserError(f"unknown tour strategy '{name}' (choose from "
                        f"{', '.join(sorted(names(tours=True)))})")
    return tsp.plan_tour(gridmap, targets, planner.strategy, params, rng_for, vmax=vmax,
                         threshold_deg=threshold_deg, weights=weights, known_legs=known_legs,
                         clearance=clearance, rule=rule, shared=shared)


def plan(name: str, gridmap: GridMap, task: Task, params: GAParams | None = None,
         rngs: Callable[..., np.random.Generator] | None = None,
         shared: algorithms.SharedSetup | None = None) -> dict:
    """Plan `task` with the planner called `name`; the JSON-ready record (``to_dict``).

    ``params`` (GA and tour planners; default `GAParams()`) and ``rngs(*tag)``, the generator
    of a sub-task: ``rngs()`` for a GA run, ``rngs("order")`` and ``rngs("leg-P<i>-P<j>")``
    for a tour's order GA and legs. ``shared``: a `planning.algorithms.SharedSetup` the GA
    problems of a job's runs share their set-up tables through (no result depends on it).
    Refuses (UserError) what no planner can plan: the start as goal, a vmax on a map without
    a current, a planner with the physics rule of its own without a vmax. Raises
    `planning.exact.NoPath` when an exact planner finds no path, and for every planner when
    the goal cannot be reached at all (the flow rule aside).
    """
    planner = get(name)
    params = GAParams() if params is None else params
    # a vmax needs a current to judge by, whatever the planner (the CLI's --vmax rule)
    check_task(task.vmax, flow_map=gridmap)
    if planner.rule == "physics" and task.vmax is None:
        raise UserError(f"{name} obeys the physics rule, which needs the vehicle's speed "
                        f"(vmax) on a map with a current")
    if not task.is_tour and planner.kind != "tour":
        start, goal = gridmap.check_cell(task.start, "start"), gridmap.check_cell(task.goal,
                                                                                    "goal")
        if start == goal:
            raise UserError(f"start and goal are the same cell {start}")
    if task.is_tour:
        if not planner.tours:
            raise UserError(f"{name} plans one leg; for a tour use one of "
                            f"{', '.join(names(tours=True))}")
        result = plan_tour(gridmap, [tuple(t) for t in task.targets], name, params, rngs,
                           vmax=task.vmax, threshold_deg=task.threshold_deg,
                           weights=task.weights, clearance=task.clearance,
                           rule=planner.rule or task.rule, shared=shared)
    elif planner.kind == "tour":
        raise UserError(f"{name} plans a tour: give the targets")
    elif planner.kind == "exact":
        result = run_exact(name, gridmap, task.start, task.goal, weights=task.weights,
                           vmax=task.vmax, threshold_deg=task.threshold_deg,
                           clearance=task.clearance, rule=planner.rule or task.rule)
    else:
        problem = problem_for(name, gridmap, task, shared)
        if not problem.goal_reachable:
            # as the exact planners say it: a GA would only report a hopeless run
            run_exact("exact", gridmap, problem.start, problem.goal, clearance=task.clearance)
        result = run_planner(problem, name, params, rngs())
    return result.to_dict()
