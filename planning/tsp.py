"""Multi-target planning (section 4.1.2): a tour from a visiting order and the legs' paths.

The tour is open: it starts at the first target P1, visits every other target once, in an
order to be chosen, and does not return. A combined strategy (`TourStrategy`, one entry each
in `planning.registry`) builds a cost matrix (straight lines, or a planned leg for every
ordered pair), solves the order (`planning.orders`: TSP-GAM, the conventional order GA or
Held-Karp) and joins the legs of that order into one path, scored like any other.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning.checks import DEFAULT_WEIGHTS, check_task
from planning.exact import NoPath, format_cell, reachable
from planning.flowrule import DEFAULT_THRESHOLD_DEG
from planning.gridgraph import DEFAULT_CLEARANCE, DEFAULT_RULE, check_clearance, check_rule
from planning.orders import OrderResult, held_karp, solve_order
from planning.scoring import path_record, round_sig, score_path

log = logging.getLogger(__name__)


# --- leg matrices ------------------------------------------------------------------------------
def euclidean_matrix(targets, cell_size: float = 1.0) -> np.ndarray:
    """Straight-line distances between the targets' cells, metres (the paper's TSP matrix)."""
    points = np.asarray(targets, dtype=float)
    return np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1) * float(cell_size)


def leg_matrix(targets, plan_leg, cost: str = "length_m"):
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
    ``leg(gridmap, a, b, weights, vmax, threshold_deg, clearance, rule, params, rng, shared)``:
    plans one leg, ``rng()`` giving its generator (called only by legs that draw), ``shared``
    the set-up tables a GA leg may reuse (`planning.algorithms.SharedSetup`, or None);
    ``leg_flow_aware``: whether the legs obey the flow rule (reachability is checked under it);
    ``leg_cost``: the leg result's attribute the matrix holds; ``needs_vmax``: refused without;
    ``rule``: the flow rule the legs obey whatever the task says (None: the task's).
    """

    name: str
    matrix: str
    order: str
    leg: Callable
    leg_flow_aware: bool
    leg_cost: str = "length_m"
    needs_vmax: bool = False
    rule: str | None = None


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
    ``fitness``: E of the joined path, the turns at the targets included; the tables count a
    tour's E as the sum of its legs' (`planning.report.cost_of`), which the exact strategies
    minimize (``order_cost``).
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
    paper_infeasible: list
    unflyable: list | None
    rule: str | None
    clearance: str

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


def _check_reachable(gridmap, cells, vmax, threshold_deg, clearance, rule):
    """UserError naming a target no other target reaches (or the start when it reaches none)."""
    for flow in (False, True):
        if flow and vmax is None:
            break
        ok = reachable(gridmap, cells, vmax if flow else None, threshold_deg, clearance, rule)
        np.fill_diagonal(ok, False)
        why = ((f" under the physics rule (vmax {vmax:g} m/s)" if rule == "physics" else
                f" under the flow rule (vmax {vmax:g} m/s, threshold {threshold_deg:g}°)")
               if flow else "")
        if not ok[0].any():
            raise UserError(f"the start P1 {format_cell(cells[0])} reaches no other target on this "
                            f"map{why}")
        for j in range(1, len(cells)):
            if not ok[:, j].any():
                raise UserError(f"target P{j + 1} {format_cell(cells[j])} cannot be reached "
                                f"from any other target on this map{why}")


def _leg_dict(i, j, result) -> dict:
    record = {"from": int(i), "to": int(j)}
    record.update(result.to_dict())
    record["paper_rule_infeasible_count"] = len(result.paper_infeasible)
    return record


def _join(paths) -> np.ndarray:
    return np.concatenate([paths[0]] + [np.asarray(p)[1:] for p in paths[1:]]).astype(np.int64)


def plan_tour(gridmap: GridMap, targets, strategy: TourStrategy, params, rng_for,
              vmax: float | None = None, threshold_deg: float = DEFAULT_THRESHOLD_DEG,
              weights=DEFAULT_WEIGHTS, known_legs: dict | None = None,
              clearance: str = DEFAULT_CLEARANCE, rule: str = DEFAULT_RULE,
              shared=None) -> TourResult:
    """Plan an open tour over `targets` (the first is the start P1) with a combined strategy.

    - ``tsp-gam+gam``: GAM legs for every ordered pair (flow-aware with vmax) -> their lengths
      (inf if infeasible) -> the TSP-GAM order -> those legs joined;
    - ``ga+ga`` / ``ga+improved-ga``: Euclidean matrix -> conventional order GA -> the legs of
      that order planned by the (flow-blind) conventional / improved GA;
    - ``exact``: exact shortest legs obeying the flow rule -> Held-Karp order;
    - ``exact-fitness``: exact min-E legs -> the order of least summed E (a lower bound on any
      tour's E: the joined path adds the turns at the targets);
    - ``exact-time``: exact fastest legs in the current -> the order of least total time.

    ``params`` are the path GA's (`GAParams`; the order GA uses its population, iterations, Pc,
    Pm and migration rates); ``rng_for(tag)`` gives the generator of a sub-task: ``"order"``
    for the order GA and ``"leg-P<i>-P<j>"`` (1-based) for a leg's GA. ``known_legs``
    ({(i, j): result}, 0-based) are legs already planned (for example in parallel by the
    workflow, with the same generators); they are used as given. ``shared``
    (`planning.algorithms.SharedSetup`): the legs' set-up tables and the reachability check,
    reused between the legs and the calls that pass the same one (no result depends on it).
    """
    cells = _check_targets(gridmap, targets)
    vmax, weights, threshold_deg = check_task(vmax, weights, threshold_deg, flow_map=gridmap)
    clearance = check_clearance(clearance)
    rule = check_rule(strategy.rule or rule)
    if strategy.needs_vmax and vmax is None:
        raise UserError(f"{strategy.name} needs vmax (the vehicle's maximum speed, m/s) and a "
                        f"flow map")
    flow_vmax = vmax if strategy.leg_flow_aware else None

    def check():
        _check_reachable(gridmap, cells, flow_vmax, threshold_deg, clearance, rule)

    if shared is None:
        check()
    else:
        shared.get(("reachable", id(gridmap), tuple(cells), flow_vmax, threshold_deg, clearance,
                    rule), check, gridmap)

    def plan_leg(i, j):
        if known_legs is not None and (i, j) in known_legs:
            return known_legs[(i, j)]
        return strategy.leg(gridmap, cells[i], cells[j], weights, vmax, threshold_deg,
                            clearance, rule, params, lambda: rng_for(f"leg-P{i + 1}-P{j + 1}"),
                            shared=shared)

    legs: dict = {}
    if strategy.matrix == "euclidean":
        matrix = euclidean_matrix(cells, gridmap.cell_size)
    else:
        matrix, legs = leg_matrix(cells, plan_leg, cost=strategy.leg_cost)
    if strategy.order == "held-karp":
        order, order_cost = held_karp(matrix)
        if not math.isfinite(order_cost):
            raise UserError(f"no order of the targets "
                            f"{' '.join(format_cell(c) for c in cells)} can be "
                            f"flown leg by leg on this map"
                            + (f" (vmax {vmax:g} m/s)" if vmax is not None else ""))
        solved = OrderResult(order, order_cost, None, [])
    else:
        solved = solve_order(matrix, strategy.order, params, rng_for("order"))
    pairs = list(itertools.pairwise(solved.order))
    flown = []
    for i, j in pairs:
        if (i, j) not in legs:
            legs[(i, j)] = plan_leg(i, j)
        flown.append(legs[(i, j)])
    own_rule = rule if strategy.leg_flow_aware and vmax is not None and gridmap.has_flow \
        else None
    return _tour_result(strategy.name, gridmap, cells, solved, pairs, flown, weights, vmax,
                        threshold_deg, ga=strategy.order != "held-karp",
                        clearance=clearance, rule=own_rule)


def _summed(histories: list) -> list:
    """Per iteration, the sum over the legs (None once any leg has no value)."""
    if not histories:
        return []
    return [None if any(h[t] is None for h in histories) else float(sum(h[t] for h in histories))
            for t in range(min(len(h) for h in histories))]


def _tour_result(strategy, gridmap, cells, solved, pairs, flown, weights, vmax, threshold_deg,
                 ga: bool, clearance: str, rule: str | None) -> TourResult:
    leg_dicts = [_leg_dict(i, j, r) for (i, j), r in zip(pairs, flown, strict=True)]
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
              "order_history": list(solved.history), "rule": rule, "clearance": clearance}
    if any(r.path is None for r in flown):
        judged = vmax is not None and gridmap.has_flow
        return TourResult(path=None, length_m=None, inflections=None, smoothness=None,
                          fitness=None, infeasible_segments=[], travel_time_s=None,
                          feasible=False, paper_infeasible=[],
                          unflyable=[] if judged else None, **common)
    path = _join([np.asarray(r.path, dtype=np.int64) for r in flown])
    score = score_path(gridmap, path, weights, vmax, threshold_deg)
    return TourResult(path=path, **score.result_fields(rule), **common)
