"""The paper's flow rule (section 3.2, Algorithm 2, Eqs. 12–13) and a physical travel time.

A segment from cell a to cell b is judged in both of its cells: in each, β is the angle
between the move and the local current (Eq. 13, β = θ − α, wrapped to [0°, 180°]; in 3D the
angle between the two vectors). The segment is **infeasible** when, in either cell,
β ≥ threshold (90° by default: moving against or across the current) and the current's
speed ≥ vmax (the vehicle cannot make headway). At exactly 90° the rule says infeasible,
consistent with the physics below: a current as fast as the vehicle cannot be crossed.

Travel time (beyond the paper): on a segment with unit direction e in a current c, the ground
speed g along e solves |g·e − c| = vmax, so g = c·e + sqrt(vmax² − |c|² + (c·e)²); the
segment's first half is flown in cell a's current and its second half in cell b's, and it
is unreachable when the root is imaginary or g ≤ 0 in either half.

Flyable (issue 12, beyond the paper): a move is **flyable** when that ground speed exists and
is positive in both of its cells (`flyable_steps`): vmax² ≥ |c|² − (c·e)² and g > 0. The
paper's rule misses a current faster than the vehicle across a move at less than 90°; a path
is flyable exactly when its travel time is finite.
"""

from __future__ import annotations

import numpy as np

from pierpath.ground.gridmap import GridMap, at_least_vmax

DEFAULT_THRESHOLD_DEG = 90.0


def _cell_velocity(gridmap: GridMap, cells: np.ndarray) -> np.ndarray:
    """Current (m/s) at each 1-based cell in `cells`, shape (n, ndim)."""
    velocity = gridmap.velocity
    return velocity[tuple(cells[:, a] - 1 for a in range(gridmap.ndim))]


def move_current_angles(directions: np.ndarray, currents: np.ndarray) -> np.ndarray:
    """|β| in degrees, 0..180, between move directions and currents (rows); 0 where c = 0.

    From atan2(|d × c|, d · c), exact to rounding at every angle (arccos of the cosine loses
    about 1e-6° next to 0° and 180°, enough to miss a current straight against a move under a
    180° threshold)."""
    directions = np.asarray(directions, dtype=float)
    currents = np.asarray(currents, dtype=float)
    if directions.shape[-1] == 2:
        cross = np.abs(directions[..., 0] * currents[..., 1]
                       - directions[..., 1] * currents[..., 0])
    else:
        cross = np.linalg.norm(np.cross(directions, currents), axis=-1)
    dot = np.einsum("...i,...i->...", directions, currents)
    return np.degrees(np.arctan2(cross, dot))


#: relative rounding (of vmax², of vmax) under which vmax² − |c|² + (c·e)² and the ground
#: speed g are taken as 0 (a cross-current of exactly vmax; a current of exactly vmax against
#: the move)
DISC_ROUNDING = 1e-12


#: slack of the angle test β ≥ threshold, degrees (β at exactly the threshold counts), never
#: more than a thousandth of the threshold (a tiny threshold must still pass β = 0)
ANGLE_SLACK_DEG = 1e-9


def infeasible_steps(directions: np.ndarray, currents: np.ndarray, vmax: float,
                     threshold_deg: float = DEFAULT_THRESHOLD_DEG) -> np.ndarray:
    """True where a move in `directions` through `currents` breaks the rule (one cell each)."""
    speed = np.linalg.norm(np.asarray(currents, dtype=float), axis=-1)
    beta = move_current_angles(directions, currents)
    slack = min(ANGLE_SLACK_DEG, 1e-3 * threshold_deg)
    return (beta >= threshold_deg - slack) & at_least_vmax(speed, vmax)


def infeasible_segments(gridmap: GridMap, path: np.ndarray, vmax: float,
                        threshold_deg: float = DEFAULT_THRESHOLD_DEG) -> np.ndarray:
    """Indices of the path's infeasible segments (segment i joins node i to node i+1)."""
    path = np.asarray(path, dtype=np.int64)
    if len(path) < 2:
        return np.zeros(0, dtype=np.int64)
    steps = np.diff(path, axis=0)
    bad = (infeasible_steps(steps, _cell_velocity(gridmap, path[:-1]), vmax, threshold_deg)
           | infeasible_steps(steps, _cell_velocity(gridmap, path[1:]), vmax, threshold_deg))
    return np.flatnonzero(bad)


def ground_speed(directions: np.ndarray, currents: np.ndarray, vmax: float) -> np.ndarray:
    """Ground speed g along unit `directions` in `currents` (NaN where unreachable)."""
    e = np.asarray(directions, dtype=float)
    e = e / np.linalg.norm(e, axis=-1, keepdims=True)
    c = np.asarray(currents, dtype=float)
    ce = np.einsum("...i,...i->...", c, e)
    disc = vmax**2 - np.einsum("...i,...i->...", c, c) + ce**2
    # a cross-current of exactly vmax leaves disc 0 up to rounding, of either sign: the vehicle
    # then makes good only the current's own component along e (none straight across it)
    disc = np.where(np.abs(disc) <= DISC_ROUNDING * vmax**2, 0.0, disc)
    with np.errstate(invalid="ignore"):
        g = ce + np.sqrt(disc)
    return np.where((disc >= 0) & (g > DISC_ROUNDING * vmax), g, np.nan)


def flyable_steps(directions: np.ndarray, currents: np.ndarray, vmax: float) -> np.ndarray:
    """True where a move in `directions` through `currents` (one cell each) can be flown: the
    ground speed g of `ground_speed` exists and is positive."""
    return np.isfinite(ground_speed(directions, currents, vmax))


def unflyable_segments(gridmap: GridMap, path: np.ndarray, vmax: float) -> np.ndarray:
    """Indices of the path's segments that cannot be flown (in either of their cells)."""
    path = np.asarray(path, dtype=np.int64)
    if len(path) < 2:
        return np.zeros(0, dtype=np.int64)
    steps = np.diff(path, axis=0)
    ok = (flyable_steps(steps, _cell_velocity(gridmap, path[:-1]), vmax)
          & flyable_steps(steps, _cell_velocity(gridmap, path[1:]), vmax))
    return np.flatnonzero(~ok)


def step_times(steps: np.ndarray, c_from: np.ndarray, c_to: np.ndarray, vmax: float,
               cell_size: float) -> np.ndarray:
    """Travel time of each move (seconds; inf where it cannot be flown): half its length in
    the cell it leaves, at that cell's ground speed, plus half in the cell it enters."""
    half = 0.5 * np.linalg.norm(np.asarray(steps, dtype=float), axis=1) * cell_size
    g_a = ground_speed(steps, c_from, vmax)
    g_b = ground_speed(steps, c_to, vmax)
    with np.errstate(invalid="ignore"):
        times = half / g_a + half / g_b
    return np.where(np.isnan(times), np.inf, times)


def segment_times(gridmap: GridMap, path: np.ndarray, vmax: float) -> np.ndarray:
    """Travel time of each segment, seconds (inf where unreachable)."""
    path = np.asarray(path, dtype=np.int64)
    return step_times(np.diff(path, axis=0), _cell_velocity(gridmap, path[:-1]),
                      _cell_velocity(gridmap, path[1:]), vmax, gridmap.cell_size)


def travel_time(gridmap: GridMap, path: np.ndarray, vmax: float) -> float:
    """Total travel time of the path in the current, seconds (inf if any segment can't be flown)."""
    return float(segment_times(gridmap, path, vmax).sum())
