"""The GA operators of the paper (section 3.1, Algorithm 1; section 3.2, Algorithm 2).

Every operator is a plain function ``(population, costs, problem, params, rng) -> population``
(see `planning.evolution` for the loop's contract). A path is a read-only int64 array of cell
numbers (Eq. 1; `planning.paths`). Operators return valid paths only: continuous (Eq. 2), in
bounds, unblocked, loop-free, from ``problem.start`` to ``problem.goal``; a candidate that
fails is dropped and its parent kept. Each operator works on the whole population at once:
its random draws, interpolations (Eq. 3), splices, loop removal and checks are a few kernel
calls over the joined paths (`planning.kernels`: `cross_kernel` for crossover and migration,
`replace_segments_kernel` for mutation, `splice_kernel`), drawing from ``rng`` in the order
and with the values of the per-individual formulation they replaced
(tests/reference_numpy.py).

``problem`` is a `PathTables`, the tables of one `planning.algorithms.PathProblem` the
operators use (built once per problem: ``PathProblem.tables``). The generic selection and
migration helpers are in `planning.selection`, the flow repair in `planning.flowrepair`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import sparse

from pierpath.ground.lazy import lazy_module
from planning import paths as paths_module
from planning.paths import (
    PATH_CHUNK,
    cell_proto,
    cut_and_check,
    interpolate,
    interpolate_chunks,
    interpolation_levels,
    joined,
    weight_chunks,
)
from planning.selection import (
    exempt_count,
    migration_pairs,
    rank_bounds,
)

#: the compiled kernels (numba), loaded at the first GA call: other jobs skip the import
kernels = lazy_module("planning.kernels")

#: rounds of interpolation (the failed connections' layer cells redrawn) before an initial
#: connection falls back to a grid-graph connection (`_graph_pieces`)
LAYER_ATTEMPTS = 3
#: without the graph fallback ("through multiple iterations", section 3.1): failures in a row
#: before a path steps back a node, rounds per connection, rounds of drawing missing paths
REDRAW_ATTEMPTS = 5
REDRAW_ROUNDS = 4
INIT_ROUNDS = 5
#: the initialization's graph fallback first searches up to this many times the gap
GRAPH_LIMIT = 1.5
#: ... plus this many cells (short gaps around an obstacle need a detour longer than 1.5×)
GRAPH_SLACK = 4.0
#: cells of Dijkstra search the fallback may spend on exact connections (then tree paths)
GRAPH_WORK = 2**21
#: ... but at least this many exact connections, however large the grid
GRAPH_MIN_EXACT = 16
#: pairs (by growing gap) that share one search limit: at most GRAPH_CHUNK, fewer on grids
#: above GRAPH_CHUNK_CELLS / GRAPH_CHUNK cells (once the memory of the predecessor rows of one
#: multi-source scipy call; it fixes which connections are found)
GRAPH_CHUNK = 64
GRAPH_CHUNK_CELLS = 2**20
#: the mutation's intermediate cell is drawn from the two nodes' bounding box grown by this
MUTATION_MARGIN = 4
#: share of mutations that join the two chosen nodes directly by Eq. 3 (no intermediate cell)
DIRECT_SHARE = 0.3
#: share of mutations whose intermediate cell is the turn of a two-run path
#: (`planning.kernels._corner`)
CORNER_SHARE = 0.5
#: the population counts as converged when its median cost is within this share of the best
CONVERGED_SPREAD = 0.01
#: ... and the adaptive mutation rates are then multiplied by this (capped at 1)
STAGNATION_BOOST = 2.0


@dataclass(frozen=True)
class PathTables:
    """What the path operators and the flow repair know of a problem.

    ``grid``: the `planning.paths.Grid` of the cells a path may not use (obstacles and cells
    unreachable from the start); ``start_cell`` / ``goal_cell``: cell numbers;
    ``layer_cells``: the candidate cells of each initialization layer; ``cell_size``: metres;
    ``weights``: (ω1, ω2) of Eq. 5. For the flow rule (``flow_aware``): ``flow_bad`` (cell,
    move code) → the move breaks it, ``strong_cells`` (current ≥ vmax), ``flow_grid`` (the grid
    with the strong cells blocked) and ``flow_graph()`` (the moves the rule allows).
    ``remove_loops``: the operators cut loops out of their results (GAM's remove-loops
    operator; off for the baselines unless ``GAParams.baseline_loop_removal``).
    """

    grid: object
    start_cell: int
    goal_cell: int
    goal_reachable: bool
    layer_cells: tuple
    cell_size: float
    weights: tuple
    flow_aware: bool
    flow_bad: np.ndarray
    strong_cells: np.ndarray
    flow_grid: object
    flow_graph: Callable[[], sparse.csr_matrix]
    remove_loops: bool = True


# --- helpers ----------------------------------------------------------------------------------
def finish_many(candidates, problem) -> list:
    """Loop removal (when ``problem.remove_loops``) and validation of candidate paths (None
    entries stay None)."""
    out = [None] * len(candidates)
    idx = [k for k, c in enumerate(candidates) if c is not None]
    if not idx:
        return out
    clean, ok = cut_and_check([candidates[k] for k in idx], problem.grid, problem.start_cell,
                              problem.goal_cell, problem.remove_loops)
    for k, path, good in zip(idx, clean, ok.tolist(), strict=True):
        if good:
            out[k] = path
    return out


def splice(*parts) -> np.ndarray:
    return np.concatenate(parts)


def _joined_population(paths):
    """The paths joined (`planning.paths.joined`), each one's start and end index."""
    cat, ends = joined(paths)
    return cat, np.concatenate((_ZERO, ends[:-1]))[:len(ends)], ends


_ZERO = np.zeros(1, dtype=np.int64)


def _views(out, ends, ok) -> list:
    """Read-only views of the joined paths out[ends[c-1]:ends[c]]; None where not ok."""
    out.flags.writeable = False
    ends = ends.tolist()
    return [out[lo:hi] if good else None
            for lo, hi, good in zip([0, *ends][:-1], ends, ok.tolist(), strict=True)]


def splice_many(src, seg_lo, seg_hi, problem) -> list:
    """Children src[seg_lo[c, s]:seg_hi[c, s]] joined over s, loop-cut (when
    ``problem.remove_loops``) and validated in one kernel call (`planning.kernels.splice_kernel`);
    read-only views, None where invalid."""
    grid = problem.grid
    seg_lo = np.ascontiguousarray(seg_lo, dtype=np.int64)
    seg_hi = np.ascontiguousarray(seg_hi, dtype=np.int64)
    out, ends, ok = kernels.splice_kernel(
        src, seg_lo, seg_hi, bool(problem.remove_loops), grid.scratch, int(problem.start_cell),
        int(problem.goal_cell), grid.coords, grid.blocked, grid.move_table, grid.pow3,
        grid.check_moves)
    if 2 * len(out) < np.maximum(seg_hi - seg_lo, 0).sum():
        # the loop-cut children are a view of a buffer as long as the uncut ones: keep only
        # the cut children (big maps: initial paths lose most of their nodes)
        out = out.copy()
    return _views(out, ends, ok)


def _cross(paths, first, second, both: bool, problem, rng):
    """For pairs (first[k], second[k]) of `paths`: a random common cell each (start and goal
    excluded; one ``rng.integers(count)`` per pair that has one, in pair order) and the child
    first[:ia] + second[ib:] (with `both` also second[:ib] + first[ia:]), loop-cut: the
    children in pair order, and which pairs had a common cell (compiled:
    `planning.kernels.cross_kernel`). The paths are valid, and so are their children: every
    move of a child is a move of a parent."""
    grid = problem.grid
    cat, starts, ends = _joined_population(paths)
    out, out_ends, ok, has = kernels.cross_kernel(
        cat, starts, ends, np.ascontiguousarray(first, dtype=np.int64),
        np.ascontiguousarray(second, dtype=np.int64), both, rng, grid.scratch,
        bool(problem.remove_loops))
    return _views(out, out_ends, ok), has


def _bridge(jobs, problem, rng, attempts: int) -> list:
    """Join a random front segment of one path to a random back segment of another by Eq. 3
    interpolation: for each job (front, back) the child front[:i] + (front[i] → back[j]) +
    back[j+1:], up to `attempts` random (i, j) draws (tried in growing batches, each batch's
    seeds interpolated together, `interpolate_chunks`); None where every draw failed."""
    out = [None] * len(jobs)
    pending = list(range(len(jobs)))
    tried = 0
    batch = 1
    grid = problem.grid
    while pending and tried < attempts:
        batch = min(batch, attempts - tried)
        starts, ends, seeds = [], [], []
        for k in pending:
            front, back = jobs[k]
            i = rng.integers(0, len(front) - 1, size=batch)
            j = rng.integers(1, len(back), size=batch)
            starts.append(i)
            ends.append(j)
            seeds.append(np.stack([front[i], back[j]], axis=1))
        owner = np.repeat(pending, batch).tolist()
        starts, ends = np.concatenate(starts).tolist(), np.concatenate(ends).tolist()
        nodes = np.concatenate(seeds).ravel().astype(np.int64, copy=False)
        first = 0
        for pieces, piece_ends, alive, bad in interpolate_chunks(
                nodes, np.full(len(owner), 2, dtype=np.int64), grid, rng):
            lo = [0, *piece_ends.tolist()]
            for s in np.flatnonzero(alive).tolist():  # the first success of each job wins
                m = first + s
                k = owner[m]
                if out[k] is not None:
                    continue
                piece = pieces[lo[s]:lo[s + 1]]
                if bad[s]:
                    piece = grid.unsqueeze(piece)
                    if piece is None:
                        continue
                front, back = jobs[k]
                out[k] = splice(front[:starts[m]], piece, back[ends[m] + 1:])
            first += len(piece_ends)
        tried += batch
        batch *= 4
        pending = [k for k in pending if out[k] is None]
    return finish_many(out, problem)


# --- initialization (section 3.1) -------------------------------------------------------------
def _graph_pieces(pairs, problem, rng) -> list:
    """Grid-graph connections a→b for interpolations that keep failing (deep concave
    obstacles). The shortest connection (Dijkstra from a, as scipy's csgraph gives it:
    `planning.kernels.dijkstra_chains`, each search limited to `GRAPH_LIMIT` times the largest
    gap of its chunk of `GRAPH_CHUNK` pairs (by growing gap), plus `GRAPH_SLACK`) for as many
    sources as about `GRAPH_WORK` cells of search allow; the rest through the shortest-path
    tree of one random root cell (a → c → b, c the nearest common ancestor; the root is random
    so the fallback carries no knowledge of the route start → goal)."""
    grid = problem.grid
    out = [None] * len(pairs)
    ab = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    gaps = np.abs(grid.coords[ab[:, 0]] - grid.coords[ab[:, 1]]).max(axis=1)
    chunk = int(min(GRAPH_CHUNK, max(1, GRAPH_CHUNK_CELLS // grid.size)))
    exact = np.argsort(gaps, kind="stable")[:max(GRAPH_MIN_EXACT, GRAPH_WORK // grid.size)]
    # each chunk's pairs by source (one search each), with the chunk's limit
    part = np.arange(len(exact)) // chunk
    limits = (GRAPH_LIMIT * np.maximum.reduceat(gaps[exact], np.arange(0, len(exact), chunk))
              + GRAPH_SLACK)[part] if len(exact) else np.zeros(0)
    order = np.lexsort((ab[exact, 0], part))
    exact, limits = exact[order], limits[order]
    cells, ends, found = kernels.dijkstra_chains(
        ab[exact, 0], ab[exact, 1], limits, False, *grid.search_tables,
        np.full(grid.size, np.inf), np.full(grid.size, -1, dtype=np.int64),
        np.zeros(grid.size, dtype=np.int64))
    for k, piece in zip(exact.tolist(), _views(cells, ends, found), strict=True):
        out[k] = piece
    rest = [k for k in range(len(pairs)) if out[k] is None]
    if not rest:
        return out
    free = np.flatnonzero(~grid.blocked)
    root = int(free[rng.integers(len(free))])
    pred = np.full(grid.size, -1, dtype=np.int64)
    kernels.dijkstra_chains(np.array([root]), np.array([root]), np.full(1, np.inf), True,
                            *grid.search_tables, np.full(grid.size, np.inf), pred,
                            np.zeros(grid.size, dtype=np.int64))
    a = np.array([pairs[k][0] for k in rest], dtype=np.int64)
    b = np.array([pairs[k][1] for k in rest], dtype=np.int64)
    cells, ends = kernels.tree_paths(pred, a, b, np.full(grid.size, -1, dtype=np.int64))
    for k, piece in zip(rest, _views(cells, ends, np.ones(len(rest), dtype=bool)),
                        strict=True):
        out[k] = piece
    return out


def initialize_paths(problem, params, rng) -> list:
    """Section 3.1's initialization (GAM's): one random free cell per layer between the start's
    and the goal's layer (in order), consecutive nodes joined by mean-value interpolation
    (Eqs. 2-3), loop removal (see `_initialize`)."""
    layers = problem.layer_cells
    flat = np.concatenate(layers).astype(np.int64) if layers else np.zeros(0, dtype=np.int64)
    sizes = np.array([len(cells) for cells in layers], dtype=np.int64)
    offsets = np.cumsum(sizes) - sizes

    def draw(columns):
        column = np.asarray(columns, dtype=np.int64) - 1
        return flat[offsets[column] + rng.integers(0, sizes[column])]

    return _initialize(problem, params, rng, draw)


def initialize_random(problem, params, rng) -> list:
    """The conventional GA's initialization, "through pure randomness" (section 3.1): as many
    intermediate nodes as `initialize_paths` has layers, each a uniformly random reachable
    free cell, in the order drawn, joined by the same interpolation (see `_initialize`)."""
    free = np.flatnonzero(~problem.grid.blocked)

    def draw(columns):
        return free[rng.integers(0, np.full(len(columns), len(free)))]

    return _initialize(problem, params, rng, draw)


def initialize_baseline(problem, params, rng) -> list:
    """The baselines' initialization: random (`initialize_random`), or GAM's row-by-row one
    (`initialize_paths`) with ``params.shared_initialization``."""
    if params.shared_initialization:
        return initialize_paths(problem, params, rng)
    return initialize_random(problem, params, rng)


def _initialize(problem, params, rng, draw) -> list:
    """N paths start → draw(1) → … → draw(L) → goal, consecutive nodes joined by Eq. 3.
    ``draw(columns)``: one cell for each entry of an array of layer numbers (1 .. L), one
    ``rng.integers`` each, in order.

    All connections of the population are interpolated in one batch; when a connection fails
    the node it leads to is redrawn and both of that node's connections are redone
    (`LAYER_ATTEMPTS` rounds in all; without the fallback node by node, `_draw_sequential`).
    With ``params.init_fallback`` what still fails is joined on the grid graph
    (`_graph_pieces`); without it the path is dropped and a new one drawn, up to `INIT_ROUNDS`
    rounds (the population may then be smaller than N). Returns [] when
    the goal cannot be reached from the start (or no path could be drawn).
    """
    if not problem.goal_reachable:
        return []
    target = int(params.population)
    paths: list = []
    for _ in range(1 if params.init_fallback else INIT_ROUNDS):
        paths += _draw_paths(target - len(paths), problem, params, rng, draw)
        if len(paths) >= target:
            break
    return paths


def _draw_paths(n, problem, params, rng, draw) -> list:
    """`_initialize`'s one round of n paths: the connections are tracked as ranges
    piece_lo/hi of the joined interpolation (and graph) results (`buffers[piece_buf]`;
    `interpolate_chunks`: one kernel call per chunk of seeds), and the paths are spliced,
    loop-cut and checked one kernel call per `PATH_CHUNK` nodes (`splice_many`)."""
    columns = [np.full(n, problem.start_cell)]
    for column in range(1, len(problem.layer_cells) + 1):
        columns.append(draw(np.full(n, column)))
    columns.append(np.full(n, problem.goal_cell))
    nodes = np.stack(columns, axis=1)
    per = nodes.shape[1] - 1
    if not params.init_fallback:
        return _draw_sequential(nodes, problem, rng, draw)
    grid = problem.grid
    piece_buf = np.zeros(n * per, dtype=np.int64)
    piece_lo = np.zeros(n * per, dtype=np.int64)
    piece_hi = np.zeros(n * per, dtype=np.int64)
    have = np.zeros(n * per, dtype=bool)
    buffers = []
    pending = np.arange(n * per)
    for attempt in range(LAYER_ATTEMPTS):
        if attempt:
            # redraw the layer cell each failed connection leads to; its next one is redone
            row, col = np.divmod(pending, per)
            inner = col + 1 < per
            nodes[row[inner], col[inner] + 1] = draw(col[inner] + 1)
            pending = np.unique(np.concatenate([pending, (row * per + col + 1)[inner]]))
            have[pending] = False
        row, col = np.divmod(pending, per)
        seeds = np.stack([nodes[row, col], nodes[row, col + 1]], axis=1)
        chunks = interpolate_chunks(seeds.ravel().astype(np.int64),
                                    np.full(len(pending), 2, dtype=np.int64), grid, rng)
        first = 0
        for out, ends, alive, bad in chunks:
            part = pending[first:first + len(ends)]
            first += len(ends)
            lo = ends - np.diff(ends, prepend=0)
            piece_buf[part], piece_lo[part], piece_hi[part] = len(buffers), lo, ends
            have[part] = alive
            buffers.append(out)
            for s in np.flatnonzero(alive & bad).tolist():
                k = part[s]
                fixed = grid.unsqueeze(out[lo[s]:ends[s]])
                if fixed is None:
                    have[k] = False
                    continue
                piece_buf[k], piece_lo[k], piece_hi[k] = len(buffers), 0, len(fixed)
                buffers.append(fixed)
        pending = pending[~have[pending]]
        if not len(pending):
            break
    if len(pending):
        row, col = np.divmod(pending, per)
        pairs = list(zip(nodes[row, col].tolist(), nodes[row, col + 1].tolist(), strict=True))
        for k, piece in zip(pending.tolist(), _graph_pieces(pairs, problem, rng), strict=True):
            if piece is not None:
                piece_buf[k], piece_lo[k], piece_hi[k] = len(buffers), 0, len(piece)
                buffers.append(piece)
                have[k] = True
    # each complete path: its first piece, then every other piece without its first node;
    # spliced, loop-cut and checked about PATH_CHUNK nodes at a time (big maps: the uncut
    # paths are far longer than the cut ones, so they are never all in memory at once)
    full = np.flatnonzero(have.reshape(n, per).all(axis=1))
    seg_buf = piece_buf.reshape(n, per)[full]
    seg_lo = piece_lo.reshape(n, per)[full].copy()
    seg_lo[:, 1:] += 1
    seg_hi = piece_hi.reshape(n, per)[full]
    size = np.maximum(seg_hi - seg_lo, 0).sum(axis=1)
    done = []
    for a, b in weight_chunks(size, PATH_CHUNK):
        src = np.concatenate([np.zeros(0, dtype=np.int64)] + [
            buffers[f][x:y] for f, x, y in zip(seg_buf[a:b].ravel().tolist(),
                                               seg_lo[a:b].ravel().tolist(),
                                               seg_hi[a:b].ravel().tolist(), strict=True)])
        src, ends = _without_stays(src, np.cumsum(size[a:b]))
        done += splice_many(src, (ends - np.diff(ends, prepend=0))[:, None], ends[:, None],
                            problem)
    return [p for p in done if p is not None]


def _without_stays(cat, ends):
    """Joined paths (each of two nodes or more) without the nodes equal to the node before
    them in the same path: a random waypoint drawn on the cell the path is already at (the
    start, or the waypoint before it) adds no move. Loop removal would cut such a stay; a
    recipe that keeps loops (the baselines) would otherwise drop the path as discontinuous
    and start with fewer than N paths. Returns the nodes and the new ends."""
    if not len(ends):
        return cat, ends
    starts = ends - np.diff(ends, prepend=0)
    keep = np.ones(len(cat), dtype=bool)
    keep[1:] = cat[1:] != cat[:-1]
    keep[starts] = True
    return cat[keep], np.cumsum(np.add.reduceat(keep, starts))


def _draw_sequential(nodes, problem, rng, draw) -> list:
    """The initialization without the graph fallback: each path is built node by node from
    the start. A connection that fails (Eq. 3) redraws the node it leads to; after
    `REDRAW_ATTEMPTS` failures in a row (at once when it leads into the goal) the path steps
    back: the node it leaves from is redrawn and reconnected. All paths advance together, one
    connection per round, for `REDRAW_ROUNDS` × the connections per path rounds; a path still
    unfinished is dropped."""
    n, width = nodes.shape
    per = width - 1
    parts = [[] for _ in range(n)]
    front = np.zeros(n, dtype=np.int64)      # connections done per path
    fails = np.zeros(n, dtype=np.int64)
    for _ in range(REDRAW_ROUNDS * per):
        rows = np.flatnonzero(front < per)
        if not len(rows):
            break
        col = front[rows]
        seeds = list(np.stack([nodes[rows, col], nodes[rows, col + 1]], axis=1))
        for i, c, piece in zip(rows.tolist(), col.tolist(),
                               interpolate(seeds, problem.grid, rng), strict=True):
            if piece is not None:
                parts[i].append(piece)
                front[i] += 1
                fails[i] = 0
                continue
            fails[i] += 1
            if c + 1 < per and fails[i] < REDRAW_ATTEMPTS:
                nodes[i, c + 1] = draw(np.array([c + 1]))[0]
            elif c > 0:
                # step back: redraw the node this connection leaves from
                nodes[i, c] = draw(np.array([c]))[0]
                parts[i].pop()
                front[i] -= 1
                fails[i] = 0
    candidates = [None] * n
    for i, ps in enumerate(parts):
        if front[i] == per:
            path = np.concatenate([ps[0]] + [p[1:] for p in ps[1:]])
            candidates[i] = _without_stays(path, np.array([len(path)]))[0]
    return [p for p in finish_many(candidates, problem) if p is not None]


# --- evaluation (Eqs. 5-7) --------------------------------------------------------------------
def path_terms(paths, problem, smooth: bool = True, flow: bool = False):
    """Per path: D (Eq. 6, cells), S (Eq. 7) and the number of flow-rule infeasible segments.

    Each step is coded as a move and looked up in the grid's tables (`planning.paths.Grid`),
    summed in path order (compiled: `planning.kernels.terms_kernel`).
    """
    grid = problem.grid
    cat, ends = joined(paths)
    flow = bool(flow and problem.flow_aware)
    length, smoothness, bad = kernels.terms_kernel(
        cat, ends, grid.coords, grid.pow3, grid.step_length, grid.turn_cost,
        problem.flow_bad if flow else _NO_FLOW, bool(smooth), flow)
    return length * problem.cell_size, smoothness, bad


#: the flow table's stand-in when the flow rule is not judged
_NO_FLOW = np.zeros((1, 1), dtype=bool)


def path_costs(paths, problem, weights, flow_penalty: float = 0.0) -> np.ndarray:
    """E = ω1·D + ω2·S (Eq. 5) per path, plus `flow_penalty` per infeasible segment (Eq. 12-13)
    when the problem is flow-aware and the penalty is positive."""
    w1, w2 = weights
    flow = flow_penalty > 0 and problem.flow_aware
    length, smooth, bad = path_terms(paths, problem, smooth=w2 != 0, flow=flow)
    cost = w1 * length + w2 * smooth
    # flow-blind: no penalty term (adding 0·bad = +0.0 to the non-negative costs is a no-op)
    return cost + flow_penalty * bad if flow else cost


# --- migration (Eqs. 4 and 8) -----------------------------------------------------------------
def _change_paths(pool, pairs, problem, params, rng) -> list:
    """T(·) of Eq. 8 for many (immigrant, emigrant) index pairs into `pool`: the immigrant's
    front up to a random common node (start and goal excluded) + the emigrant's rest, or,
    without one, a random front segment of the immigrant
    bridged to a random node of the emigrant by interpolation (``params.bridge_attempts``
    draws). The grafts of all pairs are one kernel call (`_cross`)."""
    if not pairs:
        return []
    first, second = np.array(pairs, dtype=np.int64).reshape(-1, 2).T
    grafts, has = _cross(pool, first, second, False, problem, rng)
    out = [None] * len(pairs)
    for k, child in zip(np.flatnonzero(has).tolist(), grafts, strict=True):
        out[k] = child
    lonely = [k for k, c in enumerate(out) if c is None]
    if lonely:
        jobs = [(pool[first[k]], pool[second[k]]) for k in lonely]
        bridged = _bridge(jobs, problem, rng, int(params.bridge_attempts))
        for k, child in zip(lonely, bridged, strict=True):
            out[k] = child
    return out


def change_path(immigrant: np.ndarray, emigrant: np.ndarray, problem, params, rng):
    """T(·) of Eq. 8: the immigrant learns the emigrant's later part (see `_change_paths`);
    None when no valid path results."""
    return _change_paths([immigrant, emigrant], [(0, 1)], problem, params, rng)[0]


def migrate(population, costs, problem, params, rng, elite=None):
    """Migration (Eq. 8): each pair of `migration_pairs` grafts the emigrant's path onto the
    immigrant's (T of Eq. 8, `_change_paths`: all pairs in one batch). ``elite`` (the loop's
    best path and its cost, see `planning.evolution`) joins the emigrants when
    ``params.elite_emigrates``: its rank gives it μ = E and λ = 0 (Eq. 4), so it donates and
    is never changed."""
    pool, pool_costs = list(population), np.asarray(costs, dtype=float)
    if elite is not None and params.elite_emigrates:
        pool.append(elite[0])
        pool_costs = np.append(pool_costs, elite[1])
    n = len(population)
    chosen = [(k, j) for k, j in migration_pairs(pool_costs, params, rng) if k < n]
    who = [k for k, _ in chosen]
    out = list(population)
    for k, child in zip(who, _change_paths(pool, chosen, problem, params, rng), strict=True):
        if child is not None:
            out[k] = child
    return out


migrate.sees_elite = True


# --- crossover (Eq. 10) -----------------------------------------------------------------------
def join_lonely(population, lonely, problem, params, rng) -> tuple[list, list]:
    """Crossover's pairs (i, j) without a common node, joined by `_bridge` in both orders,
    (i, j) then (j, i): the children and the slots they go to."""
    jobs = []
    for i, j in lonely:
        jobs += [(population[i], population[j]), (population[j], population[i])]
    return (_bridge(jobs, problem, rng, int(params.crossover_attempts)),
            [s for pair in lonely for s in pair])


def _cross_pairs(population, first, second, problem, params, rng, join: bool):
    """Exchange the tails of each pair (first[k], second[k]) at a random common node (start
    and goal excluded); without one, if `join`, a front segment of each parent is joined to
    a back segment of the other by interpolation (``params.crossover_attempts`` draws), else
    no cross. The common nodes, splices and loop removal of all pairs are one kernel call
    (`_cross`; the children of valid parents need no check)."""
    out = list(population)
    if not len(first):
        return out
    done, has = _cross(population, first, second, True, problem, rng)
    slots = np.stack([first[has], second[has]], axis=1).ravel().tolist()
    if join:
        lonely = [(i, j) for i, j, h in zip(first.tolist(), second.tolist(), has.tolist(),
                                            strict=True) if not h]
        if lonely:
            children, lonely_slots = join_lonely(population, lonely, problem, params, rng)
            done += children
            slots += lonely_slots
    for slot, child in zip(slots, done, strict=True):
        if child is not None:
            out[slot] = child
    return out


def crossover_common(population, costs, problem, params, rng):
    """Conventional crossover: pairs from the whole population; with probability Pc the tails
    are exchanged at a random common node (start and goal excluded); no common node, no cross."""
    n = len(population)
    first, second = kernels.draw_pairs(np.arange(n), np.array([0, n]), float(params.pc), rng)
    return _cross_pairs(population, first, second, problem, params, rng, join=False)


def crossover_segmented(population, costs, problem, params, rng):
    """GAM's segmented crossover (Eq. 10): rank by cost, split into good/medium/poor thirds,
    pair within a group; with probability Pc cross at a random common node, or, without one,
    join a front segment of one parent to a back segment of the other by interpolation (up to
    ``params.crossover_attempts`` tries, else the parents are kept)."""
    order, bounds = rank_bounds(costs)
    first, second = kernels.draw_pairs(order, bounds, float(params.pc), rng)
    return _cross_pairs(population, first, second, problem, params, rng, join=True)


# --- mutation (Eq. 11) ------------------------------------------------------------------------
def _replace_segments(paths, problem, rng) -> list:
    """M_slice of Eq. 11 for many paths: replace the stretch between two random nodes i < j − 1
    by a new connection: with probability `DIRECT_SHARE` the two nodes are joined directly by
    Eq. 3 interpolation, otherwise through an intermediate cell: with probability
    `CORNER_SHARE` the turn of a two-run path between them (two straight runs, which shorten
    and straighten the stretch), else a random cell of their bounding box grown by
    `MUTATION_MARGIN` cells (a blocked one replaced by a free cell around it, as in Eq. 3).
    The draws and interpolations of all paths are one kernel call
    (`planning.kernels.replace_segments_kernel`), the splices another (`splice_many`)."""
    grid = problem.grid
    out = [None] * len(paths)
    if not out:
        return out
    cat, starts, ends = _joined_population(paths)
    live, seg_lo, seg_hi, pieces, _, alive, bad = kernels.replace_segments_kernel(
        cat, starts, ends, grid.coords, grid.blocked, grid.depth, grid.hi, grid.strides, rng,
        paths_module._AROUND_CHUNK, interpolation_levels(grid), grid.move_table, grid.pow3,
        grid.check_moves, cell_proto(grid), MUTATION_MARGIN, DIRECT_SHARE, CORNER_SHARE)
    src, offset = [cat, pieces], len(cat) + len(pieces)
    for s in np.flatnonzero(alive & bad).tolist():
        fixed = grid.unsqueeze(pieces[seg_lo[s, 1] - len(cat):seg_hi[s, 1] - len(cat)])
        if fixed is None:
            alive[s] = False
            continue
        src.append(fixed)
        seg_lo[s, 1], seg_hi[s, 1] = offset, offset + len(fixed)
        offset += len(fixed)
    done = np.flatnonzero(alive)
    children = splice_many(np.concatenate(src), seg_lo[done], seg_hi[done], problem)
    for k, child in zip(live[done].tolist(), children, strict=True):
        out[k] = child
    return out


def replace_segment(path: np.ndarray, problem, rng) -> np.ndarray | None:
    """M_slice of Eq. 11 on one path (see `_replace_segments`); None when it fails."""
    return _replace_segments([path], problem, rng)[0]


def _mutate_with(population, costs, problem, rng, probabilities):
    out = list(population)
    chosen = np.flatnonzero(rng.random(len(population)) < probabilities).tolist()
    for k, child in zip(chosen, _replace_segments([population[k] for k in chosen], problem,
                                                  rng), strict=True):
        if child is not None:
            out[k] = child
    return out


def _mutable(costs, params):
    """Rank order and the mask of paths outside the exempt top fraction (Eq. 11)."""
    n = len(costs)
    order = np.argsort(costs, kind="stable")
    mutable = np.ones(n, dtype=bool)
    mutable[order[:exempt_count(n, params)]] = False
    return order, mutable


def mutate(population, costs, problem, params, rng):
    """Conventional mutation: every path undergoes path-segment replacement with probability
    Pm (no exempt top fifth; the loop's elite is kept out of the operators anyway)."""
    return _mutate_with(population, costs, problem, rng, np.full(len(costs), params.pm))


def mutate_elite_exempt(population, costs, problem, params, rng):
    """Eq. 11: the top `elite_fraction` (1/5) of the paths by cost are not mutated, every other
    undergoes path-segment replacement with probability Pm."""
    _, mutable = _mutable(costs, params)
    probabilities = np.where(mutable, params.pm, 0.0)
    return _mutate_with(population, costs, problem, rng, probabilities)


def mutate_gam(population, costs, problem, params, rng):
    """GAM's mutation: Eq. 11 (`mutate_elite_exempt`), or `mutate_adaptive` with
    ``params.adaptive_mutation``."""
    if params.adaptive_mutation:
        return mutate_adaptive(population, costs, problem, params, rng)
    return mutate_elite_exempt(population, costs, problem, params, rng)


def mutate_adaptive(population, costs, problem, params, rng):
    """GAM's adaptive mutation: Eq. 11 with a per-path rate that grows with the path's rank,
    Pm_i = Pm·(1 + r_i) for r_i from 0 (just outside the exempt top fifth) to 1 (the worst),
    doubled (capped at 1) when the population has converged (median cost within 1% of the
    best), so a stagnating population explores more."""
    n = len(costs)
    order, mutable = _mutable(costs, params)
    rank = np.empty(n)
    rank[order] = np.arange(n)
    first = exempt_count(n, params)
    spread = max(n - 1 - first, 1)
    scale = 1.0 + np.clip((rank - first) / spread, 0.0, 1.0)
    best = float(np.min(costs))
    if np.median(costs) <= best + CONVERGED_SPREAD * abs(best):
        scale *= STAGNATION_BOOST
    probabilities = np.where(mutable, np.minimum(params.pm * scale, 1.0), 0.0)
    return _mutate_with(population, costs, problem, rng, probabilities)
