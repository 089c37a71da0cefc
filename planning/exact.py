"""Exact reference planners on the 8-connected (2D) / 26-connected (3D) grid graph.

Three exact optima, each a shortest path solved by `scipy.sparse.csgraph.dijkstra`:

- ``exact``: the shortest path (D of Eq. 6) over free cells; with ``vmax`` the directed graph
  loses every move the flow rule forbids (``rule``: the paper's, section 3.2, Eqs. 12-13, or
  ``physics``, the move is flyable), judged in both end cells as
  `planning.flowrule.infeasible_segments` judges a segment;
- ``exact-fitness``: the minimum of the paper's fitness E = ω1·D + ω2·S (Eqs. 5-7). S depends on
  consecutive move pairs only, so E is a shortest path on the line graph of the grid graph: a
  state is a move that arrives in a cell (an edge of the grid graph), and a transition
  (a → b) → (b → c) costs ω1·|b − c|·cell_size + ω2·(Eq. 7 cost of the angle at b);
- ``exact-time``: the minimum travel time in the current, each move costing
  `planning.flowrule` segment time (half the step in each end cell's current); moves the
  vehicle cannot make headway on are dropped.

Every graph holds only the moves the clearance rule allows (`planning.gridgraph`). Paths,
lengths, smoothness and times are reported through `planning.scoring`, the same functions
the GA planners use, so the numbers compare directly; ``fitness`` is E with the given weights.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning import flowrule, gridgraph
from planning.checks import DEFAULT_WEIGHTS, check_task
from planning.gridgraph import DEFAULT_CLEARANCE, DEFAULT_RULE, check_clearance, check_rule
from planning.scoring import path_record, score_path

log = logging.getLogger(__name__)


class NoPath(UserError):
    """No path joins the two cells on this map (under the flow rule, when one applies)."""


@dataclass
class ExactResult:
    """The outcome of one exact planner run; `to_dict` has the keys of the GA's RunResult."""

    algorithm: str
    path: np.ndarray
    length_m: float
    fitness: float
    smoothness: float
    inflections: int
    travel_time_s: float | None = None
    infeasible_segments: list = field(default_factory=list)
    feasible: bool = True
    converged_iteration: int | None = None
    history: list = field(default_factory=list)
    fitness_history: list = field(default_factory=list)
    paper_infeasible: list = field(default_factory=list)
    unflyable: list | None = None
    rule: str | None = None
    clearance: str | None = None

    def to_dict(self) -> dict:
        """JSON-ready dict, floats rounded to 10 significant digits; ``revisited_cells`` (only
        where nonzero): how many of the path's nodes repeat an earlier cell, which only the
        minimum of E can (`fitness_optimal_path` minimizes over walks: a loop may turn more
        gently than one sharp corner), so its E is then a lower bound for loop-free paths."""
        record = {"algorithm": self.algorithm, **path_record(self),
                  "converged_iteration": self.converged_iteration}
        if self.path is not None and len(self.path):
            revisited = len(self.path) - len(np.unique(np.asarray(self.path), axis=0))
            if revisited:
                record["revisited_cells"] = int(revisited)
        return record


def format_cell(cell) -> str:
    """A cell as "(x, y[, z])" for messages."""
    return "(" + ", ".join(str(int(c)) for c in cell) + ")"


def mask_graph(free: np.ndarray, clearance: str) -> csr_matrix:
    """The graph ``planning.gridgraph.grid_edges(free, clearance).graph()`` (the same CSR
    arrays), built move by move from shifted masks, each move's cells judged by
    `planning.gridgraph.clearance_ok`: memory of the order of its own entries (int32 column,
    float64 length) instead of the edge list's four int64/float64 columns.

    A row's entries are in the order of its columns when the moves go by increasing cell-
    number offset (Fortran order), so the matrix is built in canonical form."""
    free = np.asarray(free, dtype=bool)
    ndim, size = free.ndim, free.size
    clearance = check_clearance(clearance)
    steps = gridgraph.moves(ndim)
    lengths = gridgraph.move_lengths(ndim)
    strides = np.cumprod((1, *free.shape[:-1])).astype(np.int64)
    offsets = steps @ strides
    padded = np.pad(free, 1, constant_values=False)
    oks = []
    for step in steps:
        # free at the cell and at cell + step (False outside the grid)
        ok = free & padded[tuple(slice(1 + d, 1 + d + n)
                                 for d, n in zip(step, free.shape, strict=True))]
        ok = ok.ravel(order="F")
        rows = np.flatnonzero(ok)
        for a in range(0, len(rows), gridgraph.EDGE_CHUNK):
            part = rows[a:a + gridgraph.EDGE_CHUNK]
            cells = np.stack(np.unravel_index(part, free.shape, order="F"), axis=1)
            ok[part] = gridgraph.clearance_ok(free, cells, step, clearance)
        oks.append(ok)
    counts = np.zeros(size, dtype=np.int64)
    for ok in oks:
        counts += ok
    nnz = int(counts.sum())
    index_t = np.int32 if max(size, nnz) < 2**31 else np.int64
    indptr = np.zeros(size + 1, dtype=index_t)
    np.cumsum(counts, out=indptr[1:])
    del counts
    indices = np.empty(nnz, dtype=index_t)
    data = np.empty(nnz, dtype=float)
    fill = indptr[:-1].copy()
    for k in np.argsort(offsets, kind="stable"):
        rows = np.flatnonzero(oks[k])
        at = fill[rows]
        indices[at] = rows + offsets[k]
        data[at] = lengths[k]
        fill[rows] += 1
    graph = csr_matrix((data, indices, indptr), shape=(size, size))
    graph.has_sorted_indices = True
    return graph


def _grid_edges(gridmap: GridMap, clearance: str = DEFAULT_CLEARANCE) -> gridgraph.Edges:
    """All moves between free cells the clearance rule allows (`planning.gridgraph`), lengths
    in metres."""
    edges = gridgraph.grid_edges(~gridmap.obstacle, clearance)
    edges.length = edges.length * gridmap.cell_size
    return edges


def _flow_allowed(gridmap: GridMap, edges: gridgraph.Edges, vmax: float, threshold_deg: float,
                  rule: str = DEFAULT_RULE):
    """True for moves the flow rule allows (`planning.gridgraph.breaks_flow`)."""
    return gridgraph.flow_allowed(edges, gridmap.velocity_by_cell, vmax, threshold_deg, rule)


def _edge_times(gridmap: GridMap, edges: gridgraph.Edges, vmax: float) -> np.ndarray:
    """Travel time of every move (`planning.flowrule.step_times`); inf = no way."""
    velocity = gridmap.velocity_by_cell
    steps = gridgraph.moves(gridmap.ndim)[edges.k]
    return flowrule.step_times(steps, velocity[edges.src], velocity[edges.dst], vmax,
                               gridmap.cell_size)


def _cell_dijkstra(edges: gridgraph.Edges, weight: np.ndarray, start: int):
    return dijkstra(edges.graph(weight), directed=True, indices=start, return_predecessors=True)


def _validate(gridmap: GridMap, start, goal, vmax, threshold_deg, clearance, rule,
              need_flow: bool = False):
    start = gridmap.check_cell(start, "start")
    goal = gridmap.check_cell(goal, "goal")
    vmax, _, threshold_deg = check_task(vmax, threshold_deg=threshold_deg, flow_map=gridmap)
    if vmax is None and need_flow:
        raise UserError("exact-time needs vmax (the vehicle's maximum speed, m/s) and a flow map")
    return start, goal, vmax, threshold_deg, check_clearance(clearance), check_rule(rule)


def _no_path(start, goal, why: str = "") -> NoPath:
    return NoPath(f"no path from {format_cell(start)} to {format_cell(goal)} on this map{why}")


def _reachable(edges: gridgraph.Edges, start_num: int, goal_num: int) -> bool:
    dist = _cell_dijkstra(edges, edges.length, start_num)[0]
    return bool(np.isfinite(dist[goal_num]))


def reachable(gridmap: GridMap, cells, vmax: float | None = None,
              threshold_deg: float = flowrule.DEFAULT_THRESHOLD_DEG,
              clearance: str = DEFAULT_CLEARANCE, rule: str = DEFAULT_RULE) -> np.ndarray:
    """(n, n) bool: whether cell i reaches cell j over free cells by moves the clearance rule
    allows (obeying the flow rule when vmax is set and the map has flow). Cells must be valid
    (`GridMap.check_cell`)."""
    if vmax is not None and gridmap.has_flow:
        edges = _grid_edges(gridmap, clearance)
        graph = edges.subset(_flow_allowed(gridmap, edges, float(vmax), threshold_deg,
                                           rule)).graph()
    else:
        graph = mask_graph(~gridmap.obstacle, clearance)
    nums = gridmap.number(np.asarray(cells, dtype=np.int64).reshape(-1, gridmap.ndim))
    dist = dijkstra(graph, directed=True, indices=nums)
    return np.isfinite(dist[:, nums])


def _result(algorithm: str, gridmap: GridMap, path: np.ndarray, weights, vmax,
            threshold_deg: float, clearance: str, rule: str | None) -> ExactResult:
    """Score a path with the GA's own cost functions (planning.scoring); ``rule``: the flow
    rule the planner obeyed (None without vmax)."""
    score = score_path(gridmap, path, weights, vmax, threshold_deg)
    rule = rule if vmax is not None and gridmap.has_flow else None
    return ExactResult(algorithm=algorithm, path=path, rule=rule, clearance=clearance,
                       **score.result_fields(rule))


def _rule_text(vmax, threshold_deg, rule) -> str:
    if rule == "physics":
        return f" under the physics rule (every move flyable at vmax {vmax:g} m/s)"
    return f" under the flow rule (vmax {vmax:g} m/s, threshold {threshold_deg:g}°)"


def shortest_path(gridmap: GridMap, start, goal, vmax: float | None = None,
                  threshold_deg: float = flowrule.DEFAULT_THRESHOLD_DEG,
                  weights=DEFAULT_WEIGHTS, clearance: str = DEFAULT_CLEARANCE,
                  rule: str = DEFAULT_RULE) -> ExactResult:
    """The exact shortest path (Eq. 6), avoiding moves the flow rule forbids when vmax is set;
    ``fitness`` is E of that path with ``weights``."""
    start, goal, vmax, threshold_deg, clearance, rule = _validate(
        gridmap, start, goal, vmax, threshold_deg, clearance, rule)
    weights = check_task(weights=weights)[1]
    s, g = int(gridmap.number(start)), int(gridmap.number(goal))
    if vmax is None:
        # flow-blind: the grid graph without the edge list (lean on big maps)
        graph = mask_graph(~gridmap.obstacle, clearance)
        graph.data *= gridmap.cell_size
        dist, pred = dijkstra(graph, directed=True, indices=s, return_predecessors=True)
    else:
        full = _grid_edges(gridmap, clearance)
        edges = full.subset(_flow_allowed(gridmap, full, vmax, threshold_deg, rule))
        dist, pred = _cell_dijkstra(edges, edges.length, s)
    if not np.isfinite(dist[g]):
        why = (_rule_text(vmax, threshold_deg, rule)
               if vmax is not None and _reachable(full, s, g) else "")
        raise _no_path(start, goal, why)
    path = gridmap.coords(np.array(gridgraph.walk_back(pred, g)))
    return _result("exact", gridmap, path, weights, vmax, threshold_deg, clearance, rule)


def fitness_optimal_path(gridmap: GridMap, start, goal, weights=DEFAULT_WEIGHTS,
                         vmax: float | None = None,
                         threshold_deg: float = flowrule.DEFAULT_THRESHOLD_DEG,
                         clearance: str = DEFAULT_CLEARANCE,
                         rule: str = DEFAULT_RULE) -> ExactResult:
    """The exact minimum of E = ω1·D + ω2·S (Eqs. 5-7) by Dijkstra on the move-state graph.

    States are the grid graph's edges (a move arriving in a cell) plus one source state at the
    start; the optimum is the best state arriving at the goal. Memory grows with the number of
    move pairs (about 64 per free cell in 2D, 676 in 3D). The optimum is over walks: where a
    loop costs less than the sharp turn it avoids, the path revisits cells (its record says
    ``revisited_cells``) and its E is a lower bound for the loop-free paths the GAs keep (the
    minimum over loop-free paths is NP-hard in general).
    """
    start, goal, vmax, threshold_deg, clearance, rule = _validate(
        gridmap, start, goal, vmax, threshold_deg, clearance, rule)
    w1, w2 = check_task(weights=weights)[1]
    edges = _grid_edges(gridmap, clearance)
    full = edges
    if vmax is not None:
        edges = edges.subset(_flow_allowed(gridmap, edges, vmax, threshold_deg, rule))
    s, g = int(gridmap.number(start)), int(gridmap.number(goal))
    if s == g:
        return _result("exact-fitness", gridmap, np.array([start], dtype=np.int64), (w1, w2),
                       vmax, threshold_deg, clearance, rule)
    n_edges = len(edges.src)
    first_out = np.searchsorted(edges.src, np.arange(edges.n_cells + 1))
    # transitions, row by row (CSR): edge e (a -> b) followed by each edge f leaving b, i.e.
    # f = first_out[b] + 0 .. out_deg[b] - 1; built in place to keep memory at ~14 B each
    counts = np.diff(first_out)[edges.dst]
    row_start = np.cumsum(counts) - counts
    f_idx = np.arange(int(counts.sum()), dtype=np.int32)
    f_idx -= np.repeat((row_start - first_out[edges.dst]).astype(np.int32), counts)
    n_moves = len(gridgraph.moves(gridmap.ndim))
    table = (w1 * np.linalg.norm(gridgraph.moves(gridmap.ndim).astype(float), axis=1)
             * gridmap.cell_size)[None, :] + w2 * gridgraph.turn_costs(gridmap.ndim)
    pair = np.repeat((edges.k * n_moves).astype(np.int16), counts)
    pair += edges.k.astype(np.int16)[f_idx]
    leave = np.arange(first_out[s], first_out[s + 1], dtype=np.int32)
    data = np.concatenate([table.ravel()[pair], w1 * edges.length[leave]])
    del pair
    indptr = np.concatenate([[0], np.cumsum(counts), [len(f_idx) + len(leave)]])
    graph = csr_matrix((data, np.concatenate([f_idx, leave]), indptr),
                       shape=(n_edges + 1,) * 2)
    del f_idx, data
    source = n_edges
    log.debug("exact-fitness: %d states, %d transitions", n_edges + 1, graph.nnz)
    dist, pred = dijkstra(graph, directed=True, indices=source, return_predecessors=True)
    arriving = np.flatnonzero(edges.dst == g)
    if len(arriving) == 0 or not np.isfinite(dist[arriving]).any():
        why = (_rule_text(vmax, threshold_deg, rule)
               if vmax is not None and _reachable(full, s, g) else "")
        raise _no_path(start, goal, why)
    best = int(arriving[np.argmin(dist[arriving])])
    chain = gridgraph.walk_back(pred, best)[1:]
    cells = np.concatenate([[s], edges.dst[chain]])
    path = gridmap.coords(cells)
    result = _result("exact-fitness", gridmap, path, (w1, w2), vmax, threshold_deg, clearance,
                     rule)
    if not math.isclose(result.fitness, float(dist[best]), rel_tol=1e-9, abs_tol=1e-9):
        raise RuntimeError(f"exact-fitness: recomputed E {result.fitness} differs from the "
                           f"optimum {dist[best]}")
    return result


def time_optimal_path(gridmap: GridMap, start, goal, vmax: float,
                      threshold_deg: float = flowrule.DEFAULT_THRESHOLD_DEG,
                      weights=DEFAULT_WEIGHTS,
                      clearance: str = DEFAULT_CLEARANCE) -> ExactResult:
    """The minimum travel time path in the current (flowrule segment times as edge costs):
    it obeys the physics rule by construction (only flyable moves have a finite time).

    `threshold_deg` only affects which segments are reported as breaking the paper's rule;
    ``fitness`` is E of the path with ``weights``.
    """
    start, goal, vmax, threshold_deg, clearance, _ = _validate(
        gridmap, start, goal, vmax, threshold_deg, clearance, "physics", need_flow=True)
    weights = check_task(weights=weights)[1]
    edges = _grid_edges(gridmap, clearance)
    full = edges
    times = _edge_times(gridmap, edges, vmax)
    keep = np.isfinite(times)
    edges = edges.subset(keep)
    s, g = int(gridmap.number(start)), int(gridmap.number(goal))
    dist, pred = _cell_dijkstra(edges, times[keep], s)
    if not np.isfinite(dist[g]):
        why = (f" against the current (vmax {vmax:g} m/s)" if _reachable(full, s, g) else "")
        raise _no_path(start, goal, why)
    path = gridmap.coords(np.array(gridgraph.walk_back(pred, g)))
    return _result("exact-time", gridmap, path, weights, vmax, threshold_deg, clearance,
                   "physics")
