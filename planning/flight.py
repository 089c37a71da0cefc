"""Fly a planned path over a grid map: check a plan against another (better) flow field.

A path planned on one grid map (say the builtin solver's) is judged on another of the same
shape (say a RANS reference's): which of its cells are obstacles there, the paper's verdict
(Algorithm 2, Eqs. 12-13), which diagonal moves squeeze between its obstacles against the
clearance rule (`planning.gridgraph.clearance_ok`), whether every move can be flown
(`planning.flowrule`), the ground speed in both halves of every segment and the travel time.
Beyond the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning import flowrule, gridgraph
from planning.scoring import round_sig


@dataclass(frozen=True)
class Flight:
    """What flying `path` over a grid map gives (segment i joins node i to node i+1).

    ``squeezed_segments``: the diagonal moves that break the clearance rule on this map's
    obstacles (the vehicle would pass between two of them); ``ground_speed_m_s``:
    (segments, 2), the ground speed along the move in the segment's first and second half
    (NaN where the vehicle makes no headway); ``segment_time_s``: inf where a segment cannot
    be flown."""

    path: np.ndarray
    obstacle_nodes: list
    paper_rule_infeasible_segments: list
    unflyable_segments: list
    ground_speed_m_s: np.ndarray
    segment_time_s: np.ndarray
    squeezed_segments: list
    clearance: str = gridgraph.DEFAULT_CLEARANCE

    @property
    def flyable(self) -> bool:
        """No cell on an obstacle, no squeeze between obstacles, every move flown."""
        return not (self.obstacle_nodes or self.squeezed_segments or self.unflyable_segments)

    @property
    def travel_time_s(self) -> float:
        return float(self.segment_time_s.sum()) if self.flyable else float("inf")

    def to_dict(self) -> dict:
        """JSON-ready, floats rounded as in run records (unflyable numbers become null)."""
        return {
            "path": self.path.tolist(),
            "flyable": self.flyable,
            "travel_time_s": round_sig(self.travel_time_s),
            "obstacle_nodes": self.obstacle_nodes,
            "clearance": self.clearance,
            "squeezed_segments": self.squeezed_segments,
            "paper_rule_feasible": not self.paper_rule_infeasible_segments,
            "paper_rule_infeasible_segments": self.paper_rule_infeasible_segments,
            "unflyable_segments": self.unflyable_segments,
            "ground_speed_m_s": [[round_sig(g) for g in pair] for pair in self.ground_speed_m_s],
            "segment_time_s": [round_sig(t) for t in self.segment_time_s],
        }


def check_path_on(gridmap: GridMap, path, where: str = "path") -> np.ndarray:
    """The path as (n, ndim) 1-based coordinates, checked against the map: the right number of
    coordinates, inside the grid, consecutive cells neighbours (Eq. 2). UserError otherwise."""
    grid = "×".join(map(str, gridmap.shape))
    values = [v for cell in path for v in cell] if isinstance(path, list | tuple) and all(
        isinstance(cell, list | tuple) for cell in path) else None
    if values is not None and values and all(type(v) is int for v in values) and \
            max(map(abs, values)) > 2 ** 62:                  # whole, beyond int64
        raise UserError(f"{where}: a cell lies outside the {grid} grid map")
    try:
        raw = np.asarray(path)
    except ValueError:                                        # ragged
        raw = None
    whole = raw is not None and (raw.dtype.kind in "iu" or (raw.dtype.kind == "f" and bool(
        np.all(np.isfinite(raw)) and np.all(raw == np.round(raw)))))
    if not whole or any(isinstance(v, bool | np.bool_) for v in values or ()):
        raise UserError(f"{where}: not a list of integer cells (1.5, '1' or true are no "
                        f"coordinates)")
    coords = raw.astype(np.int64)
    if coords.ndim != 2 or coords.shape[1] != gridmap.ndim or len(coords) < 2:
        raise UserError(f"{where}: needs at least two cells of {gridmap.ndim} coordinates each "
                        f"to fly on a {gridmap.ndim}D map")
    outside = np.flatnonzero(np.any((coords < 1) | (coords > np.array(gridmap.shape)), axis=1))
    if len(outside):
        raise UserError(f"{where}: cell {tuple(coords[outside[0]].tolist())} is outside the "
                        f"{grid} grid map")
    jumps = np.flatnonzero(np.abs(np.diff(coords, axis=0)).max(axis=1) != 1)
    if len(jumps):
        i = int(jumps[0])
        raise UserError(f"{where}: cells {tuple(coords[i].tolist())} and "
                        f"{tuple(coords[i + 1].tolist())} are not neighbours")
    return coords


def squeezed_segments(gridmap: GridMap, coords: np.ndarray, clearance: str) -> list[int]:
    """Indices of the segments of `coords` (1-based cells, checked neighbours) whose move
    breaks the clearance rule against `gridmap`'s obstacles."""
    free = ~np.asarray(gridmap.obstacle, dtype=bool)
    steps = np.diff(coords, axis=0)
    bad = []
    for move in np.unique(steps, axis=0):          # one call per kind of move, not per segment
        rows = np.flatnonzero((steps == move).all(axis=1))
        ok = gridgraph.clearance_ok(free, coords[rows] - 1, move, clearance)
        bad += rows[~ok].tolist()
    return sorted(bad)


def fly(gridmap: GridMap, path, vmax: float,
        threshold_deg: float = flowrule.DEFAULT_THRESHOLD_DEG,
        clearance: str = gridgraph.DEFAULT_CLEARANCE) -> Flight:
    """Fly `path` (1-based coordinates) over `gridmap`'s current at vehicle speed `vmax`,
    its diagonal moves judged by the `clearance` rule (`planning.gridgraph.CLEARANCES`)."""
    gridgraph.check_clearance(clearance)
    if not gridmap.has_flow:
        raise UserError("the grid map carries no current to fly in (make it with "
                        "`pierpath gridmap` from a flow field)")
    coords = check_path_on(gridmap, path)
    on_obstacle = gridmap.obstacle[tuple(coords.T - 1)]
    steps = np.diff(coords, axis=0)
    velocity = gridmap.velocity
    current_a = velocity[tuple(coords[:-1].T - 1)]
    current_b = velocity[tuple(coords[1:].T - 1)]
    speeds = np.stack([flowrule.ground_speed(steps, current_a, vmax),
                       flowrule.ground_speed(steps, current_b, vmax)], axis=1)
    return Flight(
        path=coords,
        obstacle_nodes=[int(i) for i in np.flatnonzero(on_obstacle)],
        paper_rule_infeasible_segments=[
            int(i) for i in flowrule.infeasible_segments(gridmap, coords, vmax, threshold_deg)],
        unflyable_segments=[int(i) for i in flowrule.unflyable_segments(gridmap, coords, vmax)],
        ground_speed_m_s=speeds,
        segment_time_s=flowrule.segment_times(gridmap, coords, vmax),
        squeezed_segments=squeezed_segments(gridmap, coords, clearance),
        clearance=clearance)
