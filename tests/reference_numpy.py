"""The array (numpy) formulation of Eq. 3's interpolation and `free_around` that
`planning.kernels` replaced, kept as the reference the compiled kernels are tested against
(tests/test_kernels.py). `Pad` adds the padded-mask tables it looks cells up in."""

import functools
import math

import numpy as np

from planning.paths import LEVEL_SLACK, as_path


class Pad:
    """A `planning.paths.Grid` with the padded lookup tables of the array formulation."""

    def __init__(self, grid):
        self.grid = grid
        shape = grid.shape
        self.pad = int(grid.depth.max()) + 2
        blocked = grid.blocked.reshape(shape, order="F")
        padded = np.pad(blocked, self.pad, constant_values=True)
        self.pad_strides = np.cumprod((1, *padded.shape[:-1])).astype(np.int64)
        self.pad_blocked = padded.ravel(order="F")
        self.to_pad = (grid.coords - 1 + self.pad) @ self.pad_strides
        self.from_pad = np.full(padded.size, -1, dtype=np.int64)
        self.from_pad[self.to_pad] = np.arange(grid.size)
        self.coords32 = grid.coords.astype(np.int32)

    def __getattr__(self, name):
        return getattr(self.grid, name)


@functools.cache
def _window(ndim: int, r: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets of the cells within Chebyshev distance r (centre excluded) and their distance."""
    grid = np.stack(np.meshgrid(*[np.arange(-r, r + 1)] * ndim, indexing="ij"), -1)
    grid = grid.reshape(-1, ndim)
    radius = np.abs(grid).max(axis=1)
    return grid[radius > 0], radius[radius > 0]



def free_around(mid, p, q, grid: Pad, rng, avoid=None):
    """Replacements for blocked midpoints: a random free cell of the nearest ring around each
    that holds one (ring `Grid.depth`, or the next one when that ring's free cells are only p,
    q and `avoid`), never p, q or `avoid` (the far end of the gap this one was split from, so
    the interpolation does not step back), among those whose detour p→cell→q (Chebyshev
    steps) is within one step of the smallest. Returns (cells, found)."""
    depth = grid.depth[mid]
    if avoid is None:
        avoid = np.full(len(mid), -1, dtype=np.int64)
    top = int(depth.max())
    if len(mid) * (2 * top + 3) ** grid.ndim <= _AROUND_CHUNK:
        out = _around_depth(mid, p, q, avoid, depth, 0, top, grid, rng)
        return out, out >= 0
    out = np.full(len(mid), -1, dtype=np.int64)
    for r in np.unique(depth).tolist():
        sel = np.flatnonzero(depth == r)
        out[sel] = _around_depth(mid[sel], p[sel], q[sel], avoid[sel], depth[sel], r, r, grid,
                                 rng)
    return out, out >= 0


#: candidate cells per vectorized `free_around` pass before midpoints are grouped by depth
_AROUND_CHUNK = 20000


@functools.cache
def _window_tables(ndim: int, low: int, top: int, pad_strides: tuple):
    offsets, radius = _window(ndim, top + 1)
    keep = radius >= low
    offsets, radius = offsets[keep], radius[keep]
    return offsets.astype(np.int32), radius, offsets @ np.array(pad_strides)


def _around_depth(mid, p, q, avoid, depth, low: int, top: int, grid: Pad, rng):
    """`free_around`'s pick for midpoints whose depth is in [low, top], over the window of
    rings low .. top + 1, in chunks of rows of about `_AROUND_ELEMENTS` candidates (the rows'
    random keys are drawn chunk after chunk, the same stream as one draw for all rows)."""
    tables = _window_tables(grid.ndim, low, top, tuple(grid.pad_strides))
    rows = max(1, _AROUND_ELEMENTS // len(tables[0]))
    if len(mid) <= rows:
        return _around_rows(mid, p, q, avoid, depth, tables, grid, rng)
    out = np.empty(len(mid), dtype=np.int64)
    for s in range(0, len(mid), rows):
        part = slice(s, s + rows)
        out[part] = _around_rows(mid[part], p[part], q[part], avoid[part], depth[part],
                                 tables, grid, rng)
    return out


#: candidate cells (midpoints × window offsets) per chunk of `_around_depth`
_AROUND_ELEMENTS = 1 << 18


def _around_rows(mid, p, q, avoid, depth, tables, grid: Pad, rng):
    offsets, radius, pad_off = tables
    pnum = grid.to_pad[mid][:, None] + pad_off[None]
    cnum = grid.from_pad[pnum]
    ring = radius[None] - depth[:, None]
    ok = (ring >= 0) & (ring <= 1) & ~grid.pad_blocked[pnum]
    ok &= ((cnum != grid.number(p)[:, None]) & (cnum != grid.number(q)[:, None])
           & (cnum != avoid[:, None]))
    rings = np.where(ok, ring, 2)
    ok &= rings == rings.min(axis=1, keepdims=True)
    mc = grid.coords32[mid]
    detour = _chebyshev(mc - p.astype(np.int32), offsets) + _chebyshev(
        mc - q.astype(np.int32), offsets)
    detour = np.where(ok, detour, 1 << 30)
    ok &= detour <= detour.min(axis=1, keepdims=True) + 1
    key = np.where(ok, rng.random(ok.shape), -1.0)
    rows = np.arange(len(mid))
    pick = key.argmax(axis=1)
    return np.where(ok[rows, pick], cnum[rows, pick], -1)


def _chebyshev(delta: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(rows, offsets) Chebyshev norm of delta[row] + offsets[k], one axis at a time."""
    out = np.abs(delta[:, :1] + offsets[None, :, 0])
    for a in range(1, delta.shape[1]):
        np.maximum(out, np.abs(delta[:, a:a + 1] + offsets[None, :, a]), out=out)
    return out


def interpolate(seeds, grid: Pad, rng: np.random.Generator, budgets=None) -> list:
    """Mean-value interpolation (Eqs. 2-3) of many node sequences at once.

    Each seed is a sequence of free cell numbers; between every two consecutive nodes that are
    not adjacent (Eq. 2) the floor of their midpoint is inserted (Eq. 3); a midpoint on a
    blocked cell is replaced by a random free cell around it (`free_around`). Repeated level by
    level (one numpy pass over all open gaps of all seeds per level) until every consecutive
    pair is adjacent. A seed fails (None) when no free cell is found around a midpoint, when
    it needs more insertions than its budget (default per gap: 8 + half the grid's longest
    side + twice the gap) or more than log2(longest side) + `LEVEL_SLACK` levels, so a
    wandering connection fails fast and the caller retries. A move the clearance rule forbids
    is replaced by a detour inside its box (`Grid.unsqueeze`), or the seed fails. The result
    may contain loops.
    """
    count = len(seeds)
    if count == 0:
        return []
    sizes = np.fromiter((len(s) for s in seeds), dtype=np.int64, count=count)
    # compact dtypes (cell numbers, owners, coordinates) for the level arrays, which grow with
    # the connections' lengths
    cell_t = np.int32 if grid.size < 2**31 else np.int64
    coord_t = np.int16 if max(grid.shape) < 2**14 else np.int32
    own_t = np.int32 if count < 2**31 else np.int64
    nodes = np.concatenate([np.asarray(s, dtype=np.int64) for s in seeds])
    owner = np.repeat(np.arange(count, dtype=own_t), sizes)
    key = (np.arange(len(nodes)) - np.repeat(np.cumsum(sizes) - sizes, sizes)).astype(float)
    c = grid.coords32[nodes].astype(coord_t)
    gap = np.abs(np.diff(c, axis=0)).max(axis=1)
    gap[owner[1:] != owner[:-1]] = 0
    open_ = np.flatnonzero(gap > 1)
    if budgets is None:
        per_gap = np.where(gap > 1, 8 + max(grid.shape) // 2 + 2 * gap.astype(np.int64), 0)
        budgets = np.bincount(owner[1:], weights=per_gap, minlength=count)
    budgets = np.asarray(budgets)
    p, q = c[open_], c[open_ + 1]
    who, lo = owner[open_], key[open_]
    avoid = np.full(len(who), -1, dtype=cell_t)
    # every gap open at a level spans the same key width (1, then halved per level; exact)
    width = 1.0
    alive = np.ones(count, dtype=bool)
    inserted = np.zeros(count, dtype=np.int64)
    new_nodes, new_owner, new_key = [nodes.astype(cell_t)], [owner], [key]
    levels = math.ceil(math.log2(max(grid.shape) + 1)) + LEVEL_SLACK
    for _ in range(levels):
        if not len(who):
            break
        mc = (p + q) // 2
        mid = (mc - 1) @ grid.strides
        hit = np.flatnonzero(grid.blocked[mid])
        if len(hit):
            rep, found = free_around(mid[hit], p[hit], q[hit], grid, rng, avoid[hit])
            alive[who[hit[~found]]] = False
            mid[hit] = rep
            mc[hit[found]] = grid.coords32[rep[found]]
        inserted += np.bincount(who, minlength=count)
        alive &= inserted <= budgets
        mk = 0.5 * (lo + (lo + width))
        width *= 0.5
        new_nodes.append(mid.astype(cell_t))
        new_owner.append(who)
        new_key.append(mk)
        # the two halves p→mc and mc→q of every gap, those still open and of live seeds kept
        live = alive[who]
        first = (np.abs(mc - p).max(axis=1) > 1) & live
        second = (np.abs(q - mc).max(axis=1) > 1) & live
        avoid = np.concatenate([((q[first] - 1) @ grid.strides).astype(cell_t),
                                ((p[second] - 1) @ grid.strides).astype(cell_t)])
        p, q = np.concatenate([p[first], mc[second]]), np.concatenate([mc[first], q[second]])
        who = np.concatenate([who[first], who[second]])
        lo = np.concatenate([lo[first], mk[second]])
    alive[who] = False
    owner = np.concatenate(new_owner)
    new_owner.clear()
    live = alive[owner]
    owner = owner[live]
    key = np.concatenate(new_key)[live]
    new_key.clear()
    order = np.lexsort((key, owner))
    del key
    nodes = np.concatenate(new_nodes)[live][order]
    new_nodes.clear()
    ends = np.cumsum(np.bincount(owner, minlength=count))
    pieces = np.split(nodes, ends[:-1])
    return [unsqueeze(grid.grid, as_path(piece)) if ok else None
            for piece, ok in zip(pieces, alive.tolist(), strict=True)]


def unsqueeze(grid, path: np.ndarray) -> np.ndarray | None:
    """`Grid.unsqueeze` move by move: each forbidden move replaced by the first of its
    `Grid.routes` whose cells are free and whose moves are allowed; None when none is."""
    bad = grid.forbidden(path)
    if not len(bad):
        return path
    pieces, last = [], 0
    for i in bad.tolist():
        a, b = int(path[i]), int(path[i + 1])
        code = int(grid.code(grid.coords[b] - grid.coords[a]))
        for route in grid.routes(code):
            cells = np.concatenate([[a], grid.number(grid.coords[a] + route), [b]])
            if not grid.blocked[cells].any() and not len(grid.forbidden(cells)):
                break
        else:
            return None
        pieces.append(path[last:i + 1])
        pieces.append(cells[1:-1])
        last = i + 1
    pieces.append(path[last:])
    return as_path(np.concatenate(pieces))


def migration_pairs(costs, params, rng) -> list[tuple[int, int]]:
    """`planning.selection.migration_pairs` one immigrant's roulette wheel at a time."""
    from planning.selection import migration_rates, roulette

    n = len(costs)
    if n < 2:
        return []
    immigration, emigration = migration_rates(costs, params)
    pairs = []
    for k in np.flatnonzero(rng.random(n) < immigration).tolist():
        weights = emigration.copy()
        weights[k] = 0.0
        if weights.sum() > 0:
            pairs.append((k, int(roulette(weights, rng))))
    return pairs


def cut_loops(paths, size: int) -> list:
    """Loop removal of `planning.paths.cut_loops_many` by sorting (owner, cell) keys."""
    count = len(paths)
    if count == 0:
        return []
    sizes = np.fromiter((len(p) for p in paths), dtype=np.int64, count=count)
    cat = np.concatenate(paths)
    owner = np.repeat(np.arange(count), sizes)
    key = owner * size + cat
    order = np.argsort(key, kind="stable")
    sk = key[order]
    repeat = sk[1:] == sk[:-1]
    out = list(paths)
    if not repeat.any():
        return out
    group_end = np.flatnonzero(np.r_[~repeat, True])
    group_of = np.repeat(np.arange(len(group_end)), np.diff(np.r_[-1, group_end]))
    last = np.empty(len(cat), dtype=np.int64)
    last[order] = order[group_end[group_of]]
    again = np.flatnonzero(last != np.arange(len(cat)))
    ends = np.cumsum(sizes)
    starts = ends - sizes
    for k in np.unique(owner[order[1:][repeat]]).tolist():
        i, end = int(starts[k]), int(ends[k])
        runs = []
        while i < end:
            s = int(np.searchsorted(again, i))
            p = int(again[s]) if s < len(again) else end
            if p >= end:
                runs.append(cat[i:end])
                break
            runs.append(cat[i:p + 1])
            i = int(last[p]) + 1
        out[k] = as_path(np.concatenate(runs))
    return out


def valid_mask(grid, paths, start: int, goal: int) -> np.ndarray:
    """`planning.paths.Grid.valid_mask` on the joined paths' coordinate differences."""
    count = len(paths)
    sizes = np.fromiter((len(p) for p in paths), dtype=np.int64, count=count)
    ok = sizes >= 2
    if not ok.any():
        return ok
    cat = np.concatenate(paths)
    ends = np.cumsum(sizes)
    starts = ends - sizes
    nonempty = sizes > 0
    ok[nonempty] &= cat[starts[nonempty]] == start
    ok[nonempty] &= cat[ends[nonempty] - 1] == goal
    c = grid.coords[cat]
    step = np.diff(c, axis=0)
    broken = np.abs(step).max(axis=1) != 1
    if grid.move_ok is not None:
        broken |= ~grid.move_ok[cat[:-1], grid.code(np.clip(step, -1, 1))]
    broken[ends[:-1] - 1] = False
    owner = np.repeat(np.arange(count), sizes)
    bad = np.zeros(count, dtype=bool)
    bad[owner[1:][broken]] = True
    bad[owner[grid.blocked[cat]]] = True
    return ok & ~bad


def path_terms(paths, grid, cell_size, flow_bad, smooth=True, flow=False):
    """`planning.operators.path_terms` by bincounts over the joined paths."""
    count = len(paths)
    sizes = np.fromiter((len(p) for p in paths), dtype=np.int64, count=count)
    cat = np.concatenate(paths)
    owner = np.repeat(np.arange(count), sizes)
    steps = np.diff(grid.coords[cat], axis=0)
    ends = np.cumsum(sizes)[:-1]
    steps[ends - 1] = 0
    code = grid.code(steps)
    length = np.bincount(owner[1:], weights=grid.step_length[code], minlength=count) * cell_size
    smoothness = np.zeros(count)
    if smooth and len(code) >= 2:
        smoothness = np.bincount(owner[1:-1], weights=grid.turn_cost[code[:-1], code[1:]],
                                 minlength=count)
    bad = np.zeros(count, dtype=np.int64)
    if flow:
        breach = flow_bad[cat[:-1], code]
        bad = np.bincount(owner[1:][breach], minlength=count)
    return length, smoothness, bad


def common_nodes(grid, a, b):
    """The former `planning.paths.Grid.common_nodes` (one pair) through a scratch array."""
    s = np.full(grid.size, -1, dtype=np.int64)
    inner = b[1:-1]
    s[inner] = np.arange(1, len(b) - 1)
    hit = s[a[1:-1]]
    ia = np.flatnonzero(hit >= 0)
    return ia + 1, hit[ia]



# --- the operators' per-individual Python formulation (before the population kernels) -------
# `planning.operators` as it was before crossover, migration, mutation and the initialization's
# assembly became whole-population kernel calls (planning.kernels.cross_kernel, draw_pairs,
# replace_segments_kernel, splice_kernel); tests/test_kernels.py checks the same children and
# the same random stream afterwards.
from planning import paths as _paths  # noqa: E402
from planning.operators import (  # noqa: E402
    CORNER_SHARE,
    DIRECT_SHARE,
    INIT_ROUNDS,
    LAYER_ATTEMPTS,
    MUTATION_MARGIN,
    _bridge,
    _graph_pieces,
    finish_many,
    join_lonely,
    splice,
)
from planning.operators import (  # noqa: E402
    _draw_sequential as _draw_sequential_now,
)
from planning.selection import random_pairs, rank_groups  # noqa: E402


def _draw_paths(n, problem, params, rng, draw) -> list:
    columns = [np.full(n, problem.start_cell)]
    for column in range(1, len(problem.layer_cells) + 1):
        columns.append(draw(column, n))
    columns.append(np.full(n, problem.goal_cell))
    nodes = np.stack(columns, axis=1)
    per = nodes.shape[1] - 1
    pieces = [None] * (n * per)
    pending = np.arange(n * per)
    if not params.init_fallback:
        return _draw_sequential(nodes, problem, rng, draw)
    for attempt in range(LAYER_ATTEMPTS):
        if attempt:
            # redraw the layer cell each failed connection leads to; its next one is redone
            row, col = np.divmod(pending, per)
            inner = col + 1 < per
            for i, c in zip(row[inner].tolist(), (col[inner] + 1).tolist(), strict=True):
                nodes[i, c] = draw(c, None)
            redo = np.unique(np.concatenate([pending, (row * per + col + 1)[inner]]))
            for k in redo.tolist():
                pieces[k] = None
            pending = redo
        row, col = np.divmod(pending, per)
        seeds = list(np.stack([nodes[row, col], nodes[row, col + 1]], axis=1))
        pieces_now = _paths.interpolate(seeds, problem.grid, rng)
        for k, piece in zip(pending.tolist(), pieces_now, strict=True):
            pieces[k] = piece
        pending = np.array([k for k in pending.tolist() if pieces[k] is None], dtype=np.int64)
        if not len(pending):
            break
    if len(pending) and params.init_fallback:
        row, col = np.divmod(pending, per)
        pairs = list(zip(nodes[row, col].tolist(), nodes[row, col + 1].tolist(), strict=True))
        for k, piece in zip(pending.tolist(), _graph_pieces(pairs, problem, rng), strict=True):
            pieces[k] = piece
    candidates = []
    for i in range(n):
        parts = pieces[i * per:(i + 1) * per]
        if any(p is None for p in parts):
            candidates.append(None)
            continue
        path = np.concatenate([parts[0]] + [p[1:] for p in parts[1:]]).tolist()
        # a waypoint on the cell before it (a connection of a cell to itself) adds no node
        candidates.append(np.array([c for i, c in enumerate(path) if i == 0 or c != path[i - 1]],
                                   dtype=np.int64))
    return [p for p in finish_many(candidates, problem) if p is not None]


def initialize_paths(problem, params, rng) -> list:
    """Section 3.1's initialization (GAM's): one random free cell per layer between the start's
    and the goal's layer (in order), consecutive nodes joined by mean-value interpolation
    (Eqs. 2-3), loop removal (see `_initialize`)."""
    layers = problem.layer_cells

    def draw(column, size):
        cells = layers[column - 1]
        return cells[rng.integers(len(cells), size=size)]

    return _initialize(problem, params, rng, draw)


def initialize_random(problem, params, rng) -> list:
    """The conventional GA's initialization, "through pure randomness" (section 3.1): as many
    intermediate nodes as `initialize_paths` has layers, each a uniformly random reachable
    free cell, in the order drawn, joined by the same interpolation (see `_initialize`)."""
    free = np.flatnonzero(~problem.grid.blocked)

    def draw(column, size):
        return free[rng.integers(len(free), size=size)]

    return _initialize(problem, params, rng, draw)


def _graft(immigrant, emigrant, common, rng):
    """The immigrant's front up to a random common node + the emigrant's rest; None if the two
    share no cell (start and goal excluded; ``common``: their `Grid.common_nodes_many`)."""
    ia, ib = common
    if not len(ia):
        return None
    k = int(rng.integers(len(ia)))
    return splice(immigrant[:ia[k]], emigrant[ib[k]:])


def _change_paths(pairs, problem, params, rng) -> list:
    """T(·) of Eq. 8 for many (immigrant, emigrant) pairs: graft at a random common node, or,
    without one, bridge a random front segment of the immigrant to a random node of the
    emigrant by interpolation (``params.bridge_attempts`` draws)."""
    common = problem.grid.common_nodes_many([a for a, _ in pairs], [b for _, b in pairs])
    out = [_graft(a, b, c, rng) for (a, b), c in zip(pairs, common, strict=True)]
    out = finish_many(out, problem)
    lonely = [k for k, c in enumerate(out) if c is None]
    if lonely:
        bridged = _bridge([pairs[k] for k in lonely], problem, rng, int(params.bridge_attempts))
        for k, child in zip(lonely, bridged, strict=True):
            out[k] = child
    return out


def _cross_pairs(population, pairs, problem, params, rng, join: bool):
    """Exchange the tails of each pair at a random common node (start and goal excluded);
    without one, if `join`, a front segment of each parent is joined to a back segment of
    the other by interpolation (``params.crossover_attempts`` draws), else no cross."""
    out = list(population)
    children, slots, lonely = [], [], []
    common = problem.grid.common_nodes_many([population[i] for i, _ in pairs],
                                            [population[j] for _, j in pairs])
    for (i, j), (ia, ib) in zip(pairs, common, strict=True):
        a, b = population[i], population[j]
        if len(ia):
            k = int(rng.integers(len(ia)))
            children += [splice(a[:ia[k]], b[ib[k]:]), splice(b[:ib[k]], a[ia[k]:])]
            slots += [i, j]
        elif join:
            lonely.append((i, j))
    done = finish_many(children, problem)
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
    pairs = [p for p in random_pairs(np.arange(len(population)), rng) if rng.random() < params.pc]
    return _cross_pairs(population, pairs, problem, params, rng, join=False)


def crossover_segmented(population, costs, problem, params, rng):
    """GAM's segmented crossover (Eq. 10): rank by cost, split into good/medium/poor thirds,
    pair within a group; with probability Pc cross at a random common node, or, without one,
    join a front segment of one parent to a back segment of the other by interpolation (up to
    ``params.crossover_attempts`` tries, else the parents are kept)."""
    pairs = []
    for group in rank_groups(costs):
        pairs += [p for p in random_pairs(group, rng) if rng.random() < params.pc]
    return _cross_pairs(population, pairs, problem, params, rng, join=True)


def _octile_corners(a: np.ndarray, b: np.ndarray, rng) -> np.ndarray:
    """Per row: the turn of a two-run path a→b, i.e. a straight diagonal run of min |Δ| steps
    from a (or, at random, back from b) meeting a straighter run to the other end (1-based
    coordinates in, coordinates out)."""
    delta = b - a
    mag = np.abs(delta)
    k = np.where(mag > 0, mag, mag.max(axis=1, keepdims=True)).min(axis=1, keepdims=True)
    run = np.sign(delta) * np.minimum(mag, k)
    from_a = rng.random(len(a))[:, None] < 0.5
    return np.where(from_a, a + run, b - run)


def _replace_segments(paths, problem, rng) -> list:
    """M_slice of Eq. 11 for many paths: replace the stretch between two random nodes i < j − 1
    by a new connection: with probability `DIRECT_SHARE` the two nodes are joined directly by
    Eq. 3 interpolation, otherwise through an intermediate cell: with probability
    `CORNER_SHARE` the turn of a two-run path between them (two straight runs, which shorten
    and straighten the stretch), else a random cell of their bounding box grown by
    `MUTATION_MARGIN` cells (a blocked one replaced by a free cell around it, as in Eq. 3)."""
    grid = problem.grid
    count = len(paths)
    out = [None] * count
    live = [k for k, p in enumerate(paths) if len(p) >= 3]
    if not live:
        return out
    sizes = np.array([len(paths[k]) for k in live])
    i = rng.integers(0, sizes - 2)
    j = rng.integers(i + 2, sizes)
    a_num = np.array([paths[k][x] for k, x in zip(live, i.tolist(), strict=True)])
    b_num = np.array([paths[k][x] for k, x in zip(live, j.tolist(), strict=True)])
    a, b = grid.coords[a_num], grid.coords[b_num]
    kind = rng.random(len(live))
    corner = _octile_corners(a, b, rng)
    lo = np.maximum(np.minimum(a, b) - MUTATION_MARGIN, 1)
    hi = np.minimum(np.maximum(a, b) + MUTATION_MARGIN, grid.hi)
    boxed = rng.integers(lo, hi + 1)
    use_corner = (kind >= DIRECT_SHARE) & (kind < DIRECT_SHARE + CORNER_SHARE)
    mid_c = np.where(use_corner[:, None], corner, boxed)
    mid = grid.number(mid_c)
    hit = np.flatnonzero(grid.blocked[mid] & (kind >= DIRECT_SHARE))
    if len(hit):
        rep, found = _paths.free_around(mid[hit], a[hit], b[hit], grid, rng)
        mid[hit] = np.where(found, rep, a_num[hit])
    direct = (kind < DIRECT_SHARE) | (mid == a_num) | (mid == b_num)
    seeds = [np.array([x, y]) if d else np.array([x, m, y])
             for x, m, y, d in zip(a_num.tolist(), mid.tolist(), b_num.tolist(),
                                   direct.tolist(), strict=True)]
    pieces = _paths.interpolate(seeds, grid, rng)
    for k, x, y, piece in zip(live, i.tolist(), j.tolist(), pieces, strict=True):
        if piece is not None:
            out[k] = splice(paths[k][:x], piece, paths[k][y + 1:])
    return finish_many(out, problem)


def _initialize(problem, params, rng, draw) -> list:
    """N paths start → draw(1) → … → draw(L) → goal, consecutive nodes joined by Eq. 3.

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


def _draw_sequential(nodes, problem, rng, draw) -> list:
    """The node-by-node initialization (no kernel of its own): `planning.operators`' one,
    given this module's draw(layer, n) as the draw(columns) it takes (one cell per call
    there, so the same draws in the same order)."""
    return _draw_sequential_now(nodes, problem, rng,
                                lambda cols: np.array([draw(int(c), None) for c in cols]))


def stretch(path, bad, problem):
    """`planning.flowrepair._stretch` from the path's infeasible segments `bad`: node indices
    (a, b) around the first run of them (runs `RUN_GAP` apart joined), out of strong cells."""
    from planning.flowrepair import RUN_GAP

    strong = problem.strong_cells
    s0 = int(bad[0])
    s1 = s0
    for s in bad[1:]:
        if s > s1 + RUN_GAP:
            break
        s1 = int(s)
    a, b = s0, s1 + 1
    while a > 0 and strong[path[a]]:
        a -= 1
    while b < len(path) - 1 and strong[path[b]]:
        b += 1
    return a, b


def reroute_seeds(paths, problem, params, rng):
    """`planning.flowrepair._reroute_random`'s draws path by path: the stretch around the
    first infeasible run, ``params.bridge_attempts`` margins and box cells, a free cell
    around each blocked one; the seeds (path[a], cell, path[b]) and (path, a, b) of each."""
    from planning import paths as paths_module
    from planning.flowrepair import MARGIN_BASE, MARGIN_DIVISOR, _bad_segments

    fgrid = problem.flow_grid
    seeds, meta = [], []
    margin_hi = MARGIN_BASE + max(fgrid.shape) // MARGIN_DIVISOR
    for k, path in enumerate(paths):
        a, b = stretch(path, _bad_segments(path, problem), problem)
        pa, pb = fgrid.coords[path[a]], fgrid.coords[path[b]]
        if fgrid.blocked[path[a]] or fgrid.blocked[path[b]]:
            continue
        n = int(params.bridge_attempts)
        margin = rng.integers(1, margin_hi, size=(n, 1))
        lo = np.maximum(np.minimum(pa, pb) - margin, 1)
        hi = np.minimum(np.maximum(pa, pb) + margin, fgrid.hi)
        m = fgrid.number(rng.integers(lo, hi + 1))
        hit = np.flatnonzero(fgrid.blocked[m])
        if len(hit):
            rep, found = paths_module.free_around(m[hit], np.tile(pa, (len(hit), 1)),
                                                  np.tile(pb, (len(hit), 1)), fgrid, rng)
            m[hit] = np.where(found, rep, -1)
        for cell in m.tolist():
            if cell >= 0 and cell != path[a] and cell != path[b]:
                seeds.append([int(path[a]), cell, int(path[b])])
                meta.append((k, a, b))
    return seeds, meta


def reroute_random(paths, problem, params, rng):
    """`planning.flowrepair._reroute_random` of lists: `reroute_seeds`, the seeds
    interpolated on the flow grid (`planning.paths.interpolate`), each piece spliced into its
    path and finished (`planning.operators.finish_many`), the best per path kept
    (`planning.flowrepair.best_children`); (children or None, their infeasible counts)."""
    from planning.flowrepair import best_children
    from planning.operators import finish_many, path_terms, splice
    from planning.paths import interpolate

    seeds, meta = reroute_seeds(paths, problem, params, rng)
    pieces = interpolate([np.array(x) for x in seeds], problem.flow_grid, rng)
    cands = finish_many([None if piece is None else splice(paths[k][:a], piece, paths[k][b + 1:])
                         for (k, a, b), piece in zip(meta, pieces, strict=True)], problem)
    current = path_terms(paths, problem, smooth=False, flow=True)[2]
    return best_children(paths, current, [k for k, _, _ in meta], cands, problem)
