"""One way to score a finished path, for every planner (GA family, exact references, tours),
and the rounding that keeps run records byte-stable."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pierpath.ground.gridmap import GridMap
from planning import costs, flowrule


def round_sig(value):
    """A float to 10 significant digits (byte-stable JSON); non-finite -> None; None and
    integers pass through (numpy integers become ints)."""
    if value is None or isinstance(value, (bool, int, np.integer)):
        return value if not isinstance(value, np.integer) else int(value)
    value = float(value)
    if not math.isfinite(value):
        return None
    return float(f"{value:.10g}")


@dataclass(frozen=True)
class PathScore:
    """What the tables report of a path: Eq. 5-7 terms, turns and both flow verdicts.

    ``infeasible_segments``: the segments the paper's rule (Eqs. 12-13) forbids;
    ``unflyable_segments``: those the vehicle cannot fly (`planning.flowrule.flyable_steps`),
    None when there is nothing to judge (no vmax, or a map without a current)."""

    length_m: float
    smoothness: float
    inflections: int
    fitness: float
    infeasible_segments: list
    travel_time_s: float | None
    unflyable_segments: list | None = None

    @property
    def paper_feasible(self) -> bool:
        return not self.infeasible_segments

    @property
    def flyable(self) -> bool | None:
        return None if self.unflyable_segments is None else not self.unflyable_segments

    def feasible_under(self, rule: str | None) -> bool:
        """The verdict of the flow rule a planner obeys (`planning.gridgraph.RULES`; None,
        a flow-blind planner: the paper's, as the paper reports it)."""
        if rule == "physics":
            return self.flyable is not False
        return self.paper_feasible

    def result_fields(self, rule: str | None) -> dict:
        """The fields every planner's result (GA run, exact reference, tour) takes from the
        score: the terms, the verdict and segments of the rule it obeys (``feasible``,
        ``infeasible_segments``: the unflyable ones under ``physics``, else the paper's),
        and both rules' segments (``paper_infeasible``, ``unflyable``)."""
        own = (self.unflyable_segments or []) if rule == "physics" else self.infeasible_segments
        return {"length_m": self.length_m, "inflections": self.inflections,
                "smoothness": self.smoothness, "fitness": self.fitness,
                "travel_time_s": self.travel_time_s, "feasible": self.feasible_under(rule),
                "infeasible_segments": own, "paper_infeasible": self.infeasible_segments,
                "unflyable": self.unflyable_segments}


def fitness_terms(path: np.ndarray, cell_size: float, weights) -> tuple[float, float, float]:
    """E = ω1·D + ω2·S (Eq. 5) of a coordinate path, D in metres (Eq. 6) and S (Eq. 7): what
    `score_path` reports, and the GA's per-iteration measure of its best path."""
    length, smooth = costs.path_length(path, cell_size), costs.smoothness(path)
    return weights[0] * length + weights[1] * smooth, length, smooth


def score_path(gridmap: GridMap, path, weights, vmax: float | None = None,
               threshold_deg: float = flowrule.DEFAULT_THRESHOLD_DEG) -> PathScore:
    """Score a path (coordinates): D in metres (Eq. 6), S (Eq. 7), E = ω1·D + ω2·S (Eq. 5),
    inflections, and with `vmax` on a flow map both verdicts (the paper's infeasible segments,
    Eqs. 12-13, and the unflyable ones) and the travel time (finite exactly when flyable)."""
    path = np.asarray(path, dtype=np.int64)
    fitness, length, smooth = fitness_terms(path, gridmap.cell_size, weights)
    bad: list = []
    unflyable = None
    time_s = None
    if vmax is not None and gridmap.has_flow:
        bad = [int(i) for i in flowrule.infeasible_segments(gridmap, path, vmax, threshold_deg)]
        unflyable = [int(i) for i in flowrule.unflyable_segments(gridmap, path, vmax)]
        time_s = flowrule.travel_time(gridmap, path, vmax)
    return PathScore(length_m=length, smoothness=smooth, inflections=costs.inflections(path),
                     fitness=fitness,
                     infeasible_segments=bad, travel_time_s=time_s,
                     unflyable_segments=unflyable)


def path_record(result) -> dict:
    """The JSON fields every planner's result shares (GA run, exact reference, tour): the path
    and its score, floats rounded with `round_sig`, the fitness history included (the own-cost
    history stays in memory).

    Verdicts, each named by its rule: ``paper_rule_feasible`` / ``paper_rule_infeasible_segments``
    (Algorithm 2, Eqs. 12-13, for every planner, flow-blind ones included), ``flyable`` /
    ``unflyable_segments`` (every move flyable: finite ``travel_time_s``; null when there is no
    current or no vmax to judge by); ``flow_rule`` the rule the planner itself obeyed (null for
    a flow-blind planner) and ``clearance`` its clearance rule. A run without a path is neither
    feasible nor flyable."""
    found = result.path is not None
    unflyable = getattr(result, "unflyable", None)
    return {
        "found": bool(found),
        "paper_rule_feasible": bool(found and not result.paper_infeasible),
        "flyable": None if unflyable is None else bool(found and not unflyable),
        "flow_rule": getattr(result, "rule", None),
        "clearance": getattr(result, "clearance", None),
        "path": None if result.path is None else np.asarray(result.path).tolist(),
        "length_m": round_sig(result.length_m),
        "inflections": None if result.inflections is None else int(result.inflections),
        "smoothness": round_sig(result.smoothness),
        "fitness": round_sig(result.fitness),
        "fitness_history": [round_sig(h) for h in result.fitness_history],
        "paper_rule_infeasible_segments": [int(i) for i in result.paper_infeasible],
        "unflyable_segments": None if unflyable is None else [int(i) for i in unflyable],
        "travel_time_s": round_sig(result.travel_time_s),
    }
