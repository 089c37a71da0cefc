"""Geometry of grid paths shared by every planner: moves, lengths, angles, smoothness, turns.

A path is an integer array of 1-based cell coordinates, shape (n_nodes, ndim) (see
`pierpath.ground.gridmap` for the conventions); consecutive nodes are neighbours in the 8-connected
(2D) or 26-connected (3D) grid.
"""

from __future__ import annotations

import numpy as np

#: Eq. 7: smoothness cost of an interior node by the angle (degrees) of its three adjacent
#: nodes: 200 in [0°, 46°], 15 in (46°, 91°], 3 in (91°, 136°], 0 above (straight on is 180°).
SMOOTHNESS_BANDS = ((46.0, 200.0), (91.0, 15.0), (136.0, 3.0))


def segment_lengths(path: np.ndarray, cell_size: float = 1.0) -> np.ndarray:
    """Euclidean length of each segment, metres (the terms of Eq. 6)."""
    path = np.asarray(path, dtype=float)
    return np.linalg.norm(np.diff(path, axis=0), axis=1) * cell_size


def path_length(path: np.ndarray, cell_size: float = 1.0) -> float:
    """D of Eq. 6: the path's Euclidean length, metres."""
    return float(segment_lengths(path, cell_size).sum())


def node_angles(path: np.ndarray) -> np.ndarray:
    """Angle (degrees) at each interior node between its two neighbours (law of cosines, Eq. 7).

    180° is straight on, 135° a 45° turn, 90° a right angle, 45° a sharp turn.
    """
    path = np.asarray(path, dtype=float)
    if len(path) < 3:
        return np.zeros(0)
    back = path[:-2] - path[1:-1]
    ahead = path[2:] - path[1:-1]
    cos = np.einsum("ij,ij->i", back, ahead) / (
        np.linalg.norm(back, axis=1) * np.linalg.norm(ahead, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def smoothness_cost_of_angles(angles: np.ndarray) -> np.ndarray:
    """Eq. 7's cost of each node angle."""
    angles = np.asarray(angles, dtype=float)
    cost = np.zeros(angles.shape)
    for upper, value in reversed(SMOOTHNESS_BANDS):
        cost = np.where(angles <= upper + 1e-9, value, cost)
    return cost


def smoothness(path: np.ndarray) -> float:
    """S of Eq. 7: the summed smoothness cost over the path's interior nodes."""
    return float(smoothness_cost_of_angles(node_angles(path)).sum())


def inflections(path: np.ndarray) -> int:
    """Inflection points: interior nodes where the move direction changes (section 3.1)."""
    path = np.asarray(path, dtype=np.int64)
    if len(path) < 3:
        return 0
    steps = np.diff(path, axis=0)
    return int(np.any(steps[1:] != steps[:-1], axis=1).sum())
