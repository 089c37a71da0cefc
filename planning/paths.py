"""Grid-path utilities for the GA family: validity, loop removal, mean-value interpolation.

A path is a read-only int64 array of 1-based coordinates, shape (n_nodes, ndim), whose
consecutive nodes are neighbours under `planning.costs.moves(ndim)` (Eq. 2: max |Δ| == 1).
Cell numbers (Eq. 1, `GridMap.number`) are used where cells are hashed or compared.

``blocked`` below is a boolean array of the grid's shape: True where a path may not go
(obstacles, and cells that cannot be reached from the start, and for the flow repair also
strong-current cells).
"""

from __future__ import annotations

import functools
import weakref

import numpy as np

from pierpath.gridmap import GridMap
from planning.costs import moves


def as_path(nodes) -> np.ndarray:
    """A read-only int64 (n, ndim) array of the nodes (tuples or an array)."""
    path = np.array(nodes, dtype=np.int64)
    path.flags.writeable = False
    return path


def numbers(gridmap: GridMap, path: np.ndarray) -> np.ndarray:
    """Cell numbers (Eq. 1) of the path's nodes."""
    return gridmap.number(path)


def is_continuous(path: np.ndarray) -> bool:
    """Eq. 2: every pair of consecutive nodes is adjacent (max |Δ| == 1)."""
    path = np.asarray(path)
    if len(path) < 2:
        return True
    return bool(np.all(np.abs(np.diff(path, axis=0)).max(axis=1) == 1))


def is_valid_path(path, gridmap: GridMap, start, goal, blocked: np.ndarray | None = None) -> bool:
    """True for a continuous, in-bounds, obstacle-free, loop-free path from start to goal."""
    path = np.asarray(path)
    if path.ndim != 2 or path.shape[1] != gridmap.ndim or len(path) < 1:
        return False
    if tuple(path[0]) != tuple(start) or tuple(path[-1]) != tuple(goal):
        return False
    if not np.all(gridmap.in_bounds(path)):
        return False
    mask = gridmap.obstacle if blocked is None else blocked
    if np.any(mask[tuple(path[:, a] - 1 for a in range(gridmap.ndim))]):
        return False
    if not is_continuous(path):
        return False
    nums = gridmap.number(path)
    return len(np.unique(nums)) == len(nums)


def remove_loops(path: np.ndarray, gridmap: GridMap) -> np.ndarray:
    """Cut every cycle: when a cell repeats, jump from its first to its last visit.

    Returns the same object when the path has no repeated cell.
    """
    nums = gridmap.number(path)
    if len(np.unique(nums)) == len(nums):
        return path
    listed = nums.tolist()
    last = {cell: i for i, cell in enumerate(listed)}
    keep = []
    i = 0
    n = len(listed)
    while i < n:
        keep.append(i)
        i = last[listed[i]] + 1
    return as_path(np.asarray(path)[keep])


@functools.cache
def _ring_offsets(ndim: int, r: int) -> tuple:
    """Offsets of the cells at Chebyshev distance exactly r (r = 1: the moves of the grid)."""
    if r == 1:
        return tuple(tuple(int(c) for c in m) for m in moves(ndim))
    grid = np.stack(np.meshgrid(*[np.arange(-r, r + 1)] * ndim, indexing="ij"), -1)
    grid = grid.reshape(-1, ndim)
    ring = grid[np.abs(grid).max(axis=1) == r]
    return tuple(tuple(int(c) for c in m) for m in ring)


#: rings up to this radius are searched cell by cell; wider ones with a numpy window
_SMALL_RING = 4


_RING_CACHES: dict[int, tuple] = {}


def _ring_cache(blocked: np.ndarray) -> dict:
    """Per-mask cache of the free cells of small rings (the mask must not change afterwards)."""
    key = id(blocked)
    entry = _RING_CACHES.get(key)
    if entry is not None and entry[0]() is blocked:
        return entry[1]
    cache: dict = {}
    _RING_CACHES[key] = (weakref.ref(blocked), cache)
    weakref.finalize(blocked, _RING_CACHES.pop, key, None)
    return cache


def _ring_cells(cell, r, blocked, excluded):
    """Free cells (1-based tuples) at Chebyshev distance r from `cell`, minus `excluded`."""
    shape = blocked.shape
    if r <= _SMALL_RING:
        cache = _ring_cache(blocked)
        ring = cache.get((cell, r))
        if ring is None:
            offsets = np.array(_ring_offsets(len(shape), r), dtype=np.int64)
            cand = np.asarray(cell, dtype=np.int64) + offsets
            inside = np.all((cand >= 1) & (cand <= np.array(shape)), axis=1)
            cand = cand[inside]
            cand = cand[~blocked[tuple(cand.T - 1)]]
            ring = tuple(map(tuple, cand.tolist()))
            cache[(cell, r)] = ring
        return [c for c in ring if c not in excluded] if excluded else list(ring)
    centre = np.array(cell, dtype=np.int64) - 1
    lo = np.maximum(centre - r, 0)
    hi = np.minimum(centre + r + 1, np.array(shape))
    window = blocked[tuple(slice(lo[a], hi[a]) for a in range(len(shape)))]
    free = np.argwhere(~window) + lo
    ring = free[np.abs(free - centre).max(axis=1) == r] + 1
    return [c for c in map(tuple, ring.tolist()) if not excluded or c not in excluded]


def nearest_free(cell: tuple, blocked: np.ndarray, rng: np.random.Generator,
                 exclude=(), toward=None, max_radius: int | None = None) -> tuple | None:
    """A random unblocked cell from the nearest Chebyshev ring around `cell` (1-based).

    The paper's "feasible nodes around it" for a mean-value midpoint on an obstacle (Eq. 3);
    rings grow until one holds a free cell (not in `exclude`, a set of 1-based tuples), but
    at most two rings beyond the first one with any free cell (None then). With
    ``toward=(p, q)`` the choice is limited to the ring cells whose detour p→cell→q
    (Chebyshev steps) is within one step of the smallest, so the interpolation makes progress
    around an obstacle.
    """
    shape = blocked.shape
    cell = tuple(int(c) for c in cell)
    excluded = exclude if isinstance(exclude, (set, frozenset)) else {tuple(e) for e in exclude}
    limit = max(shape) if max_radius is None else max_radius
    seen_free = None
    for r in range(1, limit + 1):
        if seen_free is not None and r > seen_free + 2:
            return None
        ring = _ring_cells(cell, r, blocked, excluded)
        if not ring:
            if seen_free is None and _ring_cells(cell, r, blocked, None):
                seen_free = r
            continue
        if toward is not None and len(ring) > 1:
            p, q = toward
            detour = [max(abs(x - y) for x, y in zip(c, p)) + max(abs(x - y) for x, y in zip(c, q))
                      for c in ring]
            best = min(detour)
            ring = [c for c, d in zip(ring, detour) if d <= best + 1]
        return ring[int(rng.integers(len(ring)))]
    return None


def connect(a: tuple, b: tuple, blocked: np.ndarray, rng: np.random.Generator,
            budget: int | None = None) -> list[tuple] | None:
    """Join cells a and b by mean-value interpolation (Eqs. 2-3); None when it fails.

    Between two non-adjacent nodes the floor of their midpoint is inserted (Eq. 3); a midpoint
    on a blocked cell is replaced by a random free cell around it (`nearest_free`, never a cell
    this connection already holds, so it cannot oscillate); repeated
    until every consecutive pair is adjacent (Eq. 2). Returns the node list from a to b
    inclusive (it may contain loops; see `remove_loops`). `budget` bounds the inserted nodes
    (default: 8 + half the grid's longest side + twice the Chebyshev distance a→b), so a
    wandering connection fails fast and the caller retries with another draw.
    """
    a = tuple(int(c) for c in a)
    b = tuple(int(c) for c in b)
    if budget is None:
        budget = 8 + max(blocked.shape) // 2 + 2 * max(abs(x - y) for x, y in zip(a, b))
    out = [a]
    stack = [b]
    seen = {a, b}
    while stack:
        q = stack[-1]
        p = out[-1]
        if max(abs(x - y) for x, y in zip(p, q)) <= 1:
            out.append(stack.pop())
            continue
        budget -= 1
        if budget < 0:
            return None
        m = tuple((x + y) // 2 for x, y in zip(p, q))
        if blocked[tuple(c - 1 for c in m)]:
            m = nearest_free(m, blocked, rng, exclude=seen, toward=(p, q))
            if m is None:
                return None
        seen.add(m)
        stack.append(m)
    return out


def splice(*parts) -> np.ndarray:
    """Concatenate node sequences (arrays or tuple lists) into one path array."""
    arrays = [np.asarray(p, dtype=np.int64).reshape(-1, len(p[0]) if len(p) else 0)
              for p in parts if len(p)]
    return as_path(np.concatenate(arrays, axis=0))
