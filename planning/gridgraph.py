"""The planning grid as a graph: moves, the rules on a move, turn costs, edges, path walks.

Every planner moves on the same graph: a node is a cell, an edge a unit move of the 8-connected
(2D) or 26-connected (3D) grid between two cells a path may use. What decides whether a move
is allowed lives here and only here:

- `clearance_ok`: the clearance rule for diagonal moves (`CLEARANCES`): ``no-squeeze`` (the
  default: a diagonal needs at least one free staircase of axis moves between its two cells,
  so the vehicle never passes between two obstacles that touch at a corner), ``corner-cut``
  (every move between two free cells, the paper's grid) or ``no-corner-cut`` (every
  intermediate cell of the move's box free).
- `breaks_flow`: the flow rule (`RULES`), judged in both end cells: ``paper`` (section 3.2,
  Algorithm 2, Eqs. 12-13) or ``physics`` (the move is flyable: `planning.flowrule.flyable_steps`).

The exact planners (`planning.exact`), `planning.algorithms.PathProblem`, the GA operators and
the flow repair all take their moves, edges, turn-cost table and predecessor walks from here.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

from pierpath.ground.errors import UserError
from planning import flowrule
from planning.costs import smoothness_cost_of_angles


def moves(ndim: int) -> np.ndarray:
    """The unit moves of the 8-connected (2D) or 26-connected (3D) grid, shape (k, ndim)."""
    steps = [m for m in itertools.product((-1, 0, 1), repeat=ndim) if any(m)]
    return np.array(steps, dtype=np.int64)


def move_lengths(ndim: int) -> np.ndarray:
    """Length of each move in cells (1, √2, √3), in `moves` order (Eq. 6's terms)."""
    return np.linalg.norm(moves(ndim).astype(float), axis=1)


#: the clearance rules for a diagonal move (see the module's docstring)
CLEARANCES = ("no-squeeze", "corner-cut", "no-corner-cut")
#: the default: no zero-clearance squeeze between two obstacles
DEFAULT_CLEARANCE = "no-squeeze"
#: the flow rules: the paper's Algorithm 2, or the vehicle can fly the move
RULES = ("paper", "physics")
#: the library's (and the reproduction's) flow rule: the paper's
DEFAULT_RULE = "paper"


def check_clearance(clearance) -> str:
    """The clearance rule's name, refused (UserError) unless one of `CLEARANCES`."""
    if clearance not in CLEARANCES:
        raise UserError(f"clearance {clearance!r} is not one of {', '.join(CLEARANCES)}")
    return clearance


def check_rule(rule) -> str:
    """The flow rule's name, refused (UserError) unless one of `RULES`."""
    if rule not in RULES:
        raise UserError(f"flow rule {rule!r} is not one of {', '.join(RULES)}")
    return rule


def staircases(move) -> list[np.ndarray]:
    """Every staircase of axis moves that makes up `move`: per order of its nonzero axes, the
    intermediate cells' offsets from the move's source, shape (n_axes − 1, ndim)."""
    move = np.asarray(move, dtype=np.int64)
    axes = np.flatnonzero(move)
    out = []
    for order in itertools.permutations(axes.tolist()):
        offset = np.zeros_like(move)
        rows = []
        for axis in order[:-1]:
            offset = offset.copy()
            offset[axis] = move[axis]
            rows.append(offset)
        out.append(np.array(rows, dtype=np.int64).reshape(-1, len(move)))
    return out


def box_corners(move) -> np.ndarray:
    """Offsets of the intermediate cells of the move's box (every corner but its two ends)."""
    move = np.asarray(move, dtype=np.int64)
    axes = np.flatnonzero(move)
    rows = []
    for mask in itertools.product((0, 1), repeat=len(axes)):
        if 0 < sum(mask) < len(axes):
            offset = np.zeros_like(move)
            offset[axes[np.array(mask, dtype=bool)]] = move[axes[np.array(mask, dtype=bool)]]
            rows.append(offset)
    return np.array(rows, dtype=np.int64).reshape(-1, len(move))


def clearance_ok(free: np.ndarray, cells: np.ndarray, move: np.ndarray,
                 clearance: str = DEFAULT_CLEARANCE) -> np.ndarray:
    """Per cell (0-based coordinates, rows of `cells`): whether `move` from it keeps the
    clearance rule from the blocked cells (`free` False); cells outside the grid count as
    blocked. Axis moves are always allowed."""
    check_clearance(clearance)
    move = np.asarray(move, dtype=np.int64)
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, free.ndim)
    if clearance == "corner-cut" or np.count_nonzero(move) < 2:
        return np.ones(len(cells), dtype=bool)
    padded = np.pad(np.asarray(free, dtype=bool), 1, constant_values=False)

    def is_free(offsets):
        at = cells[:, None, :] + 1 + offsets[None, :, :]
        at = np.clip(at, 0, np.array(padded.shape) - 1)
        return padded[tuple(at[..., a] for a in range(free.ndim))].all(axis=1)

    if clearance == "no-corner-cut":
        return is_free(box_corners(move))
    ok = np.zeros(len(cells), dtype=bool)
    for stair in staircases(move):
        ok |= is_free(stair)
    return ok


#: cells per pass of `grid_edges` and `clearance_table` (their (cells × moves) work arrays)
EDGE_CHUNK = 1 << 18


def _cell_chunks(nums: np.ndarray, shape) -> list:
    """(cell numbers, 0-based coordinates) of consecutive chunks of `EDGE_CHUNK` cells."""
    return [(part, np.stack(np.unravel_index(part, shape, order="F"), axis=1))
            for part in (nums[a:a + EDGE_CHUNK] for a in range(0, len(nums), EDGE_CHUNK))]


def clearance_table(free: np.ndarray, clearance: str = DEFAULT_CLEARANCE) -> np.ndarray | None:
    """(n_cells, 3**ndim) bool by cell number and move code: `clearance_ok` for every move
    from every cell (for the GA's path checks, `planning.paths.Grid`); None when every move
    is allowed."""
    check_clearance(clearance)
    free = np.asarray(free, dtype=bool)
    ndim = free.ndim
    steps = moves(ndim)
    codes = (steps + 1) @ (3 ** np.arange(ndim, dtype=np.int64))
    table = np.ones((free.size, 3 ** ndim), dtype=bool)
    for nums, cells in _cell_chunks(np.arange(free.size), free.shape):
        for code, step in zip(codes.tolist(), steps, strict=True):
            table[nums, code] = clearance_ok(free, cells, step, clearance)
    if table.all():
        return None
    return table


def breaks_flow(steps, v_src, v_dst, vmax: float, threshold_deg: float,
                rule: str = DEFAULT_RULE) -> np.ndarray:
    """Per move: the flow rule forbids it, judged in both end cells' current as
    `planning.flowrule.infeasible_segments` does: ``paper`` (Eqs. 12-13) or ``physics`` (not
    flyable, `planning.flowrule.flyable_steps`; the threshold plays no part)."""
    check_rule(rule)
    if rule == "physics":
        return ~(flowrule.flyable_steps(steps, v_src, vmax)
                 & flowrule.flyable_steps(steps, v_dst, vmax))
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
    (`moves` order), ``length[e]`` cells long. Edges are sorted by source cell, then move.
    Compact dtypes: cell numbers int32 (below 2**31 cells), moves int16."""

    src: np.ndarray
    dst: np.ndarray
    k: np.ndarray
    length: np.ndarray
    n_cells: int

    def subset(self, keep: np.ndarray) -> Edges:
        return Edges(self.src[keep], self.dst[keep], self.k[keep], self.length[keep],
                     self.n_cells)

    def graph(self, weight: np.ndarray | None = None) -> csr_matrix:
        """The sparse (n_cells, n_cells) graph for scipy.sparse.csgraph; weight: length.
        Built from the edges' order by source (no coordinate-format copy), then put in
        canonical form as scipy's (data, (row, col)) constructor does."""
        weight = self.length if weight is None else weight
        index_t = np.int32 if max(self.n_cells, len(self.src)) < 2**31 else np.int64
        indptr = np.zeros(self.n_cells + 1, dtype=index_t)
        np.cumsum(np.bincount(self.src, minlength=self.n_cells), out=indptr[1:])
        graph = csr_matrix((np.asarray(weight), self.dst.astype(index_t), indptr),
                           shape=(self.n_cells,) * 2)
        graph.sum_duplicates()
        return graph


def grid_edges(free: np.ndarray, clearance: str = DEFAULT_CLEARANCE) -> Edges:
    """Every move between cells of the mask `free` (grid shape; cell numbers in Fortran order
    as `GridMap.number`) the clearance rule allows, vectorized over moves and over cells in
    chunks of `EDGE_CHUNK`."""
    check_clearance(clearance)
    free = np.asarray(free, dtype=bool)
    shape = np.array(free.shape)
    ndim = free.ndim
    steps = moves(ndim)
    flat = free.ravel(order="F")
    strides = np.cumprod((1, *free.shape[:-1])).astype(np.int64)
    cell_t = np.int32 if free.size < 2**31 else np.int64
    src, dst = ([np.zeros(0, dtype=cell_t)] for _ in range(2))
    ks = [np.zeros(0, dtype=np.int16)]
    for nums, cells in _cell_chunks(np.flatnonzero(flat), free.shape):
        to = cells[:, None, :] + steps[None, :, :]
        inside = np.all((to >= 0) & (to < shape), axis=-1)
        to_num = np.where(inside[..., None], to, 0) @ strides
        ok = inside & flat[to_num]
        for k, step in enumerate(steps):
            ok[:, k] &= clearance_ok(free, cells, step, clearance)
        cell_idx, k = np.nonzero(ok)
        src.append(nums[cell_idx].astype(cell_t))
        dst.append(to_num[cell_idx, k].astype(cell_t))
        ks.append(k.astype(np.int16))
    k = np.concatenate(ks)
    return Edges(src=np.concatenate(src), dst=np.concatenate(dst), k=k,
                 length=move_lengths(ndim)[k], n_cells=int(free.size))


def flow_allowed(edges: Edges, velocity: np.ndarray, vmax: float,
                 threshold_deg: float, rule: str = DEFAULT_RULE) -> np.ndarray:
    """Per edge: the flow rule allows the move; `velocity` is (n_cells, ndim) by cell number."""
    steps = moves(velocity.shape[1])[edges.k]
    return ~breaks_flow(steps, velocity[edges.src], velocity[edges.dst], vmax, threshold_deg,
                        rule)


def flow_bad_table(coords: np.ndarray, hi: np.ndarray, velocity: np.ndarray, vmax: float,
                   threshold_deg: float, rule: str = DEFAULT_RULE) -> np.ndarray:
    """(n_cells, 3**ndim) bool: the move of that code (`planning.paths.Grid.code`) from that
    cell breaks the flow rule; ``coords`` 1-based by cell number, ``hi`` the grid's shape,
    ``velocity`` (n_cells, ndim) by cell number."""
    n, ndim = coords.shape
    pow3 = 3 ** np.arange(ndim, dtype=np.int64)
    strides = np.cumprod((1, *(int(h) for h in hi[:-1]))).astype(np.int64)
    table = np.zeros((n, 3 ** ndim), dtype=bool)
    for m in moves(ndim):
        code = int((m + 1) @ pow3)
        dest = coords + m
        inside = np.all((dest >= 1) & (dest <= hi), axis=1)
        src = np.flatnonzero(inside)
        dst = (dest[inside] - 1) @ strides
        direction = np.broadcast_to(m, (len(src), ndim))
        table[src, code] = breaks_flow(direction, velocity[src], velocity[dst], vmax,
                                       threshold_deg, rule)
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
