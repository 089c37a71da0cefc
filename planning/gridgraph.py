"""The planning grid as a graph: moves, the rules on a move, turn costs, edges, path walks.

Every planner moves on the same graph: a node is a cell, an edge a unit move of the 8-connected
(2D) or 26-connected (3D) grid between two cells a path may use. What decides whether a move
is allowed lives here and only here:

- `clearance_ok`: the clearance rule for diagonal moves. Today every move between two free
  cells is allowed, a diagonal that passes an obstacle's corner too ("corner-cut").
- `breaks_flow`: the flow rule of section 3.2 (Eqs. 12-13), judged in both end cells.

The exact planners (`planning.exact`), `planning.algorithms.PathProblem`, the GA operators and
the flow repair all take their moves, edges, turn-cost table and predecessor walks from here.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

from planning import flowrule
from planning.costs import smoothness_cost_of_angles


def moves(ndim: int) -> np.ndarray:
    """The unit moves of the 8-connected (2D) or 26-connected (3D) grid, shape (k, ndim)."""
    steps = [m for m in itertools.product((-1, 0, 1), repeat=ndim) if any(m)]
    return np.array(steps, dtype=np.int64)


def move_lengths(ndim: int) -> np.ndarray:
    """Length of each move in cells (1, √2, √3), in `moves` order (Eq. 6's terms)."""
    return np.linalg.norm(moves(ndim).astype(float), axis=1)


def clearance_ok(free: np.ndarray, cells: np.ndarray, move: np.ndarray) -> np.ndarray:
    """Per cell (0-based coordinates, rows of `cells`): whether `move` from it keeps the
    clearance a diagonal move needs from the blocked cells (`free` False). Today every move is
    allowed (corner-cut): the one place to change for a clearance rule."""
    return np.ones(len(cells), dtype=bool)


def clearance_table(free: np.ndarray) -> np.ndarray | None:
    """(n_cells, 3**ndim) bool by cell number and move code: `clearance_ok` for every move
    from every cell (for the GA's path checks, `planning.paths.Grid`); None while every move
    is allowed."""
    free = np.asarray(free, dtype=bool)
    ndim = free.ndim
    cells = np.stack(np.unravel_index(np.arange(free.size), free.shape, order="F"), axis=1)
    steps = moves(ndim)
    allowed = [clearance_ok(free, cells, step) for step in steps]
    if all(a.all() for a in allowed):
        return None
    table = np.ones((free.size, 3 ** ndim), dtype=bool)
    codes = (steps + 1) @ (3 ** np.arange(ndim, dtype=np.int64))
    for code, ok in zip(codes.tolist(), allowed):
        table[:, code] = ok
    return table


def breaks_flow(steps, v_src, v_dst, vmax: float, threshold_deg: float) -> np.ndarray:
    """Per move: the flow rule (Eqs. 12-13) forbids it, judged in both end cells' current as
    `planning.flowrule.infeasible_segments` does."""
    return (flowrule.infeasible_steps(steps, v_src, vmax, threshold_deg)
            | flowrule.infeasible_steps(steps, v_dst, vmax, threshold_deg))


def turn_costs(ndim: int) -> np.ndarray:
    """Eq. 7 cost of the node angle between an arriving move i and a leaving move j, (k, k)
    in `moves` order."""
    steps = moves(ndim).astype(float)
    back = -steps[:, None, :]
    ahead = steps[None, :, :]
    shape = (len(steps),) * 2 + (ndim,)
    cos = np.einsum("ijk,ijk->ij", np.broadcast_to(back, shape),
                    np.broadcast_to(ahead, shape)) / (
        np.linalg.norm(back, axis=-1) * np.linalg.norm(ahead, axis=-1))
    angles = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return smoothness_cost_of_angles(angles)


@dataclass
class Edges:
    """The directed grid graph: edge e goes from cell number src[e] to dst[e] by move k[e]
    (`moves` order), ``length[e]`` cells long. Edges are sorted by source cell, then move."""

    src: np.ndarray
    dst: np.ndarray
    k: np.ndarray
    length: np.ndarray
    n_cells: int

    def subset(self, keep: np.ndarray) -> Edges:
        return Edges(self.src[keep], self.dst[keep], self.k[keep], self.length[keep],
                     self.n_cells)

    def graph(self, weight: np.ndarray | None = None) -> csr_matrix:
        """The sparse (n_cells, n_cells) graph for scipy.sparse.csgraph; weight: length."""
        weight = self.length if weight is None else weight
        return csr_matrix((weight, (self.src, self.dst)), shape=(self.n_cells,) * 2)


def grid_edges(free: np.ndarray) -> Edges:
    """Every allowed move between cells of the mask `free` (grid shape; cell numbers in
    Fortran order as `GridMap.number`), vectorized over cells and moves."""
    free = np.asarray(free, dtype=bool)
    shape = np.array(free.shape)
    ndim = free.ndim
    steps = moves(ndim)
    flat = free.ravel(order="F")
    free_num = np.flatnonzero(flat)
    cells = np.stack(np.unravel_index(free_num, free.shape, order="F"), axis=1)
    strides = np.cumprod((1,) + free.shape[:-1]).astype(np.int64)
    dst = cells[:, None, :] + steps[None, :, :]
    inside = np.all((dst >= 0) & (dst < shape), axis=-1)
    dst_num = np.where(inside[..., None], dst, 0) @ strides
    ok = inside & flat[dst_num]
    for k, step in enumerate(steps):
        ok[:, k] &= clearance_ok(free, cells, step)
    cell_idx, k = np.nonzero(ok)
    return Edges(src=free_num[cell_idx], dst=dst_num[cell_idx, k], k=k,
                 length=move_lengths(ndim)[k], n_cells=int(free.size))


def flow_allowed(edges: Edges, velocity: np.ndarray, vmax: float,
                 threshold_deg: float) -> np.ndarray:
    """Per edge: the flow rule allows the move; `velocity` is (n_cells, ndim) by cell number."""
    steps = moves(velocity.shape[1])[edges.k]
    return ~breaks_flow(steps, velocity[edges.src], velocity[edges.dst], vmax, threshold_deg)


def flow_bad_table(coords: np.ndarray, hi: np.ndarray, velocity: np.ndarray, vmax: float,
                   threshold_deg: float) -> np.ndarray:
    """(n_cells, 3**ndim) bool: the move of that code (`planning.paths.Grid.code`) from that
    cell breaks the flow rule; ``coords`` 1-based by cell number, ``hi`` the grid's shape,
    ``velocity`` (n_cells, ndim) by cell number."""
    n, ndim = coords.shape
    pow3 = 3 ** np.arange(ndim, dtype=np.int64)
    strides = np.cumprod((1,) + tuple(int(h) for h in hi[:-1])).astype(np.int64)
    table = np.zeros((n, 3 ** ndim), dtype=bool)
    for m in moves(ndim):
        code = int((m + 1) @ pow3)
        dest = coords + m
        inside = np.all((dest >= 1) & (dest <= hi), axis=1)
        src = np.flatnonzero(inside)
        dst = (dest[inside] - 1) @ strides
        direction = np.broadcast_to(m, (len(src), ndim))
        table[src, code] = breaks_flow(direction, velocity[src], velocity[dst], vmax,
                                       threshold_deg)
    return table


def walk_back(pred: np.ndarray, node: int) -> list[int]:
    """The chain of Dijkstra predecessors from the search's source to `node`, source first."""
    chain = [int(node)]
    while pred[chain[-1]] >= 0:
        chain.append(int(pred[chain[-1]]))
    return chain[::-1]


def walk(pred: np.ndarray, a: int, b: int) -> np.ndarray | None:
    """The path a→b (int64 cell numbers) of a predecessor row of a search from a; None when
    the search did not reach b."""
    if b != a and pred[b] < 0:
        return None
    return np.array(walk_back(pred, b), dtype=np.int64)
