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
    """What the tables report of a path: Eq. 5-7 terms, turns, and the flow rule's verdict."""

    length_m: float
    smoothness: float
    inflections: int
    fitness: float
    infeasible_segments: list
    travel_time_s: float | None

    @property
    def flow_feasible(self) -> bool:
        return not self.infeasible_segments


def score_path(gridmap: GridMap, path, weights, vmax: float | None = None,
               threshold_deg: float = flowrule.DEFAULT_THRESHOLD_DEG) -> PathScore:
    """Score a path (coordinates): D in metres (Eq. 6), S (Eq. 7), E = ω1·D + ω2·S (Eq. 5),
    inflections, and with `vmax` on a flow map the infeasible segments (Eqs. 12-13) and the
    travel time."""
    path = np.asarray(path, dtype=np.int64)
    length = costs.path_length(path, gridmap.cell_size)
    smooth = costs.smoothness(path)
    bad: list = []
    time_s = None
    if vmax is not None and gridmap.has_flow:
        bad = [int(i) for i in flowrule.infeasible_segments(gridmap, path, vmax, threshold_deg)]
        time_s = flowrule.travel_time(gridmap, path, vmax)
    return PathScore(length_m=length, smoothness=smooth, inflections=costs.inflections(path),
                     fitness=weights[0] * length + weights[1] * smooth,
                     infeasible_segments=bad, travel_time_s=time_s)


def path_record(result) -> dict:
    """The JSON fields every planner's result shares (GA run, exact reference, tour): the path
    and its score, floats rounded with `round_sig`, the fitness history included (the own-cost
    history stays in memory)."""
    return {
        "feasible": bool(result.feasible),
        "path": None if result.path is None else np.asarray(result.path).tolist(),
        "length_m": round_sig(result.length_m),
        "inflections": None if result.inflections is None else int(result.inflections),
        "smoothness": round_sig(result.smoothness),
        "fitness": round_sig(result.fitness),
        "fitness_history": [round_sig(h) for h in result.fitness_history],
        "infeasible_segments": [int(i) for i in result.infeasible_segments],
        "travel_time_s": round_sig(result.travel_time_s),
    }
