"""Grid-path utilities for the GA family: lookup tables, validity, loop removal, Eq. 3.

Inside the GA a path is a read-only 1-D int64 array of cell numbers (Eq. 1, 0-based,
`GridMap.number`) whose consecutive cells are neighbours under `planning.gridgraph.moves(ndim)`
(Eq. 2: max |Δ| == 1 between their coordinates). Coordinates (1-based, shape (n, ndim)) appear
only at the edges: `Grid.to_coords` / `Grid.to_cells`, and the one-path coordinate helpers
(`is_valid_path`, `is_continuous`, `remove_loops`, `connect`, `free_around`,
`common_nodes_many`), which no planner calls: the tests use them as the plain statement of
what the batched kernels must do.

``blocked`` is a boolean array of the grid's shape: True where a path may not go (obstacles,
cells that cannot be reached from the start and, for the flow repair, strong-current cells).
A `Grid` holds the tables of one such mask; everything here works on many paths at once
(the loops compiled in `planning.kernels`).
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from pierpath.ground.gridmap import GridMap
from pierpath.ground.lazy import lazy_module
from planning.gridgraph import (
    DEFAULT_CLEARANCE,
    box_corners,
    check_clearance,
    clearance_table,
    move_lengths,
    moves,
    staircases,
    turn_costs,
)

#: the compiled kernels (numba), loaded at the first GA call: other jobs skip the import
kernels = lazy_module("planning.kernels")


def as_path(nodes) -> np.ndarray:
    """A read-only int64 array of the nodes (cell numbers, or coordinate rows)."""
    path = np.array(nodes, dtype=np.int64)
    path.flags.writeable = False
    return path


#: interpolation levels allowed beyond the log2(longest side) a free straight line needs
LEVEL_SLACK = 3


class Grid:
    """Lookup tables of one planning grid and mask, for paths stored as cell numbers.

    ``coords[num]``: 1-based coordinates; ``blocked[num]``: the mask; ``code(d)``: the move
    code of a step d (0 .. 3**ndim − 1); ``step_length[code]``: Eq. 6's term;
    ``turn_cost[code_in, code_out]``: Eq. 7's cost of the node between two moves;
    ``move_ok[num, code]``: the clearance rule ``clearance`` judged on the mask
    (`planning.gridgraph.clearance_table`, None when every move is allowed).
    """

    def __init__(self, blocked: np.ndarray, clearance: str = DEFAULT_CLEARANCE):
        blocked = np.asarray(blocked, dtype=bool)
        self.clearance = check_clearance(clearance)
        self.shape = tuple(int(s) for s in blocked.shape)
        self.ndim = blocked.ndim
        self.size = int(blocked.size)
        self.strides = np.cumprod((1, *self.shape[:-1])).astype(np.int64)
        self.blocked = np.ascontiguousarray(blocked.ravel(order="F"))
        self.coords = (np.stack(np.unravel_index(np.arange(self.size), self.shape, order="F"),
                                axis=1) + 1).astype(np.int64)
        self.hi = np.array(self.shape, dtype=np.int64)
        # Chebyshev distance of each blocked cell to the nearest free cell (0 where free)
        if blocked.all():
            self.depth = np.full(self.size, max(self.shape), dtype=np.int64)
        else:
            from scipy import ndimage  # here: the jobs that plan no GA skip its import

            self.depth = ndimage.distance_transform_cdt(
                blocked, metric="chessboard").ravel(order="F").astype(np.int64)
        self.pow3 = 3 ** np.arange(self.ndim, dtype=np.int64)
        self.moves = moves(self.ndim)
        codes = self.code(self.moves)
        n_codes = 3 ** self.ndim
        self.step_length = np.zeros(n_codes)
        self.step_length[codes] = np.sqrt((self.moves ** 2).sum(axis=1))
        # Eq. 7 cost for every pair of moves (planning.gridgraph), indexed by move code
        self.turn_cost = np.zeros((n_codes, n_codes))
        self.turn_cost[np.ix_(codes, codes)] = turn_costs(self.ndim)
        self.scratch = np.full(self.size, -1, dtype=np.int64)
        self.move_ok = clearance_table(~blocked, clearance)
        #: what the kernels take: whether moves are judged, and the table (a stand-in if not)
        self.check_moves = self.move_ok is not None
        self.move_table = self.move_ok if self.check_moves else _NO_TABLE
        self._routes: dict = {}

    @functools.cached_property
    def search_tables(self) -> tuple:
        """What the grid-graph searches of `planning.kernels.dijkstra_chains` take: the grid
        graph of the unblocked cells by the moves the clearance rule allows, each move's
        cell-number offset, code and length (Eq. 6's)."""
        steps = self.moves
        return (self.coords, self.blocked, self.move_table, self.check_moves, self.hi,
                steps @ self.strides, steps, self.code(steps), move_lengths(self.ndim))

    # --- conversions -------------------------------------------------------------------------
    def number(self, coords) -> np.ndarray:
        """Cell numbers of 1-based coordinates (Eq. 1)."""
        return (np.asarray(coords, dtype=np.int64) - 1) @ self.strides

    def to_coords(self, cells) -> np.ndarray:
        """(n, ndim) 1-based coordinates of a cell-number path."""
        return self.coords[np.asarray(cells, dtype=np.int64)]

    def to_cells(self, coords) -> np.ndarray:
        """Read-only cell-number path of a coordinate path."""
        return as_path(self.number(coords))

    def code(self, steps) -> np.ndarray:
        """Move code of each step (rows of −1/0/1)."""
        return (np.asarray(steps, dtype=np.int64) + 1) @ self.pow3

    # --- checks of many paths ------------------------------------------------------------------
    def valid_mask(self, paths, start: int, goal: int) -> np.ndarray:
        """Per path: continuous (Eq. 2), unblocked, every move allowed by the clearance rule,
        from `start` to `goal` (loops not checked); paths checked in chunks of about
        `PATH_CHUNK` nodes (compiled: `planning.kernels.valid_kernel`)."""
        parts = [self._valid_mask(paths[a:b], start, goal) for a, b in path_chunks(paths)]
        return np.concatenate(parts) if parts else np.zeros(0, dtype=bool)

    def _valid_mask(self, paths, start: int, goal: int) -> np.ndarray:
        cat, ends = joined(paths)
        return kernels.valid_kernel(cat, ends, int(start), int(goal), self.coords, self.blocked,
                                    self.move_table, self.pow3, self.check_moves)

    def forbidden(self, path: np.ndarray) -> np.ndarray:
        """Indices i of a cell-number path's moves i → i+1 the clearance rule forbids."""
        if self.move_ok is None or len(path) < 2:
            return np.zeros(0, dtype=np.int64)
        step = np.clip(np.diff(self.coords[path], axis=0), -1, 1)
        return np.flatnonzero(~self.move_ok[path[:-1], self.code(step)])

    def routes(self, code: int) -> list[np.ndarray]:
        """Detours inside the box of the move of that code (offsets of the intermediate cells):
        through one corner first, then the staircases of axis moves."""
        if code not in self._routes:
            move = self.moves[np.flatnonzero(self.code(self.moves) == code)[0]]
            self._routes[code] = [c[None] for c in box_corners(move)] + staircases(move)
        return self._routes[code]

    @functools.cached_property
    def route_table(self) -> tuple:
        """`routes` of every move code as `planning.kernels.unsqueeze_kernel` takes them: the
        intermediate cells' cell-number offsets (code, route, cell), each route's length and
        each code's number of routes."""
        n_codes = 3 ** self.ndim
        by_code = {int(c): self.routes(int(c)) for c in self.code(self.moves)}
        most = max(len(r) for r in by_code.values())
        longest = max(len(route) for r in by_code.values() for route in r)
        cells = np.zeros((n_codes, most, longest), dtype=np.int64)
        sizes = np.zeros((n_codes, most), dtype=np.int64)
        count = np.zeros(n_codes, dtype=np.int64)
        for code, routes in by_code.items():
            count[code] = len(routes)
            for r, route in enumerate(routes):
                sizes[code, r] = len(route)
                cells[code, r, :len(route)] = route @ self.strides
        return cells, sizes, count

    def unsqueeze(self, path: np.ndarray) -> np.ndarray | None:
        """The continuous path with each move the clearance rule forbids replaced by a detour
        inside that move's box of allowed moves through free cells (the first of `routes`
        that has one); None when a move has none (compiled:
        `planning.kernels.unsqueeze_kernel`)."""
        if self.move_ok is None or len(path) < 2:
            return path
        nodes, changed, ok = kernels.unsqueeze_kernel(
            _read_only(path), self.coords, self.blocked, self.move_ok, self.pow3,
            *self.route_table)
        if not ok:
            return None
        if not changed:
            return path
        nodes = nodes.copy()                   # not a view of the kernel's longer buffer
        nodes.flags.writeable = False
        return nodes

    def common_nodes_many(self, first, second) -> list:
        """Per pair (first[k], second[k]) of loop-free paths: the indices (ia, ib) of the cells
        both share, their ends excluded (compiled: `planning.kernels.pair_common_kernel`)."""
        count = len(first)
        if not count:
            return []
        cat, ends = joined([*first, *second])
        ia, ib, offs = kernels.pair_common_kernel(cat, ends, np.arange(count, dtype=np.int64),
                                                  np.arange(count, 2 * count, dtype=np.int64),
                                                  self.scratch)
        out, lo = [], 0
        for hi in offs.tolist():
            out.append((ia[lo:hi], ib[lo:hi]))
            lo = hi
        return out


def _read_only(path) -> np.ndarray:
    """The path as a read-only int64 array (a view when it is writable): the kernels then see
    one array type and compile one signature."""
    path = np.asarray(path, dtype=np.int64)
    if path.flags.writeable:
        path = path.view()
        path.flags.writeable = False
    return path


def joined(paths) -> tuple[np.ndarray, np.ndarray]:
    """The paths' nodes joined (int64) and the end index of each path."""
    ends = np.fromiter(itertools.accumulate(map(len, paths)), dtype=np.int64,
                       count=len(paths))
    cat = (np.concatenate(paths).astype(np.int64, copy=False) if len(ends) and ends[-1]
           else np.zeros(0, dtype=np.int64))
    return cat, ends


#: the clearance table's stand-in when every move is allowed
_NO_TABLE = np.ones((1, 1), dtype=bool)


@functools.lru_cache(maxsize=8)
def _grid_cache_key(shape, data: bytes, clearance: str) -> Grid:
    return Grid(np.frombuffer(data, dtype=bool).reshape(shape), clearance)


def grid_of(blocked: np.ndarray, clearance: str = DEFAULT_CLEARANCE) -> Grid:
    """The (cached) `Grid` of a mask and clearance rule."""
    blocked = np.ascontiguousarray(blocked, dtype=bool)
    return _grid_cache_key(blocked.shape, blocked.tobytes(), clearance)


# --- loop removal ------------------------------------------------------------------------------
#: nodes of the paths checked or cut in one kernel call (`Grid.valid_mask`, `cut_loops_many`)
PATH_CHUNK = 1 << 20


def path_chunks(paths, budget: int = PATH_CHUNK) -> list[tuple[int, int]]:
    """Index ranges [a, b) of consecutive paths of about `budget` nodes in all (at least one
    path each)."""
    return weight_chunks([len(p) for p in paths], budget)


def weight_chunks(weights, budget: float) -> list[tuple[int, int]]:
    """Index ranges [a, b) of consecutive items whose weights sum to at most `budget` (at
    least one item each)."""
    if np.sum(weights) <= budget:
        return [(0, len(weights))] if len(weights) else []
    weights = [float(w) for w in weights]
    out, a, total = [], 0, 0.0
    for b, weight in enumerate(weights):
        if b > a and total + weight > budget:
            out.append((a, b))
            a, total = b, 0.0
        total += weight
    if a < len(weights):
        out.append((a, len(weights)))
    return out


def cut_loops_many(paths, size: int) -> list:
    """Loop removal for many cell-number paths: where a cell repeats, jump from its first to its
    last visit (every cycle cut). Paths without a repeated cell are returned as they are.
    Paths are cut in chunks of about `PATH_CHUNK` nodes."""
    paths = list(paths)
    out = []
    for a, b in path_chunks(paths):
        out += _cut_loops(paths[a:b], size)
    return out


def _cut_loops(paths, size: int) -> list:
    return _cut(paths, size)[0] if paths else []


def _cut(paths, size: int):
    """`_cut_loops` and the cut paths joined, with their ends."""
    cat, ends = joined(paths)
    out, out_ends, changed = kernels.cut_loops_kernel(cat, ends, _scratch(size))
    if 2 * len(out) < len(cat):
        # the kernel's result is a view of a buffer as long as the uncut paths: keep only
        # the cut paths (big maps: initial paths lose most of their nodes)
        out = out.copy()
    out.flags.writeable = False
    result, lo = list(paths), 0
    for k, (hi, cut) in enumerate(zip(out_ends.tolist(), changed.tolist(), strict=True)):
        if cut:
            result[k] = out[lo:hi]
        lo = hi
    return result, out, out_ends


def cut_and_check(paths, grid: Grid, start: int, goal: int, cut: bool = True):
    """``cut_loops_many`` (when `cut`) and ``grid.valid_mask`` of the result in one pass per
    chunk of about `PATH_CHUNK` nodes: (paths, mask)."""
    paths = list(paths)
    out, masks = [], []
    for a, b in path_chunks(paths):
        if cut:
            part, cat, ends = _cut(paths[a:b], grid.size)
        else:
            part = paths[a:b]
            cat, ends = joined(part)
        out += part
        masks.append(kernels.valid_kernel(cat, ends, int(start), int(goal), grid.coords,
                                          grid.blocked, grid.move_table, grid.pow3,
                                          grid.check_moves))
    return out, (np.concatenate(masks) if masks else np.zeros(0, dtype=bool))


@functools.lru_cache(maxsize=4)
def _scratch(size: int) -> np.ndarray:
    """One −1 per cell, for the kernels' per-path cell look-ups (left all −1 after each)."""
    return np.full(size, -1, dtype=np.int64)


def remove_loops(path: np.ndarray, gridmap: GridMap) -> np.ndarray:
    """Cut every cycle of a coordinate path: when a cell repeats, jump from its first to its
    last visit. Returns the same object when the path has no repeated cell."""
    cells = gridmap.number(path)
    clean = cut_loops_many([cells], gridmap.n_cells)[0]
    if clean is cells:
        return path
    return as_path(gridmap.coords(clean))


# --- validity of coordinate paths ---------------------------------------------------------------
def is_continuous(path: np.ndarray) -> bool:
    """Eq. 2: every pair of consecutive nodes is adjacent (max |Δ| == 1)."""
    path = np.asarray(path)
    if len(path) < 2:
        return True
    return bool(np.all(np.abs(np.diff(path, axis=0)).max(axis=1) == 1))


def is_valid_path(path, gridmap: GridMap, start, goal, blocked: np.ndarray | None = None,
                  clearance: str = DEFAULT_CLEARANCE) -> bool:
    """True for a continuous, in-bounds, obstacle-free, loop-free coordinate path start→goal
    whose every move keeps the clearance rule (judged on the obstacles)."""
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
    if len(np.unique(nums)) != len(nums):
        return False
    return not len(grid_of(gridmap.obstacle, clearance).forbidden(nums))


# --- mean-value interpolation (Eqs. 2-3), many connections at once ------------------------------
def free_around(mid, p, q, grid: Grid, rng, avoid=None):
    """Replacements for blocked midpoints: a random free cell of the nearest ring around each
    that holds one (ring `Grid.depth`, or the next one when that ring's free cells are only p,
    q and `avoid`), never p, q or `avoid` (the far end of the gap this one was split from, so
    the interpolation does not step back), among those whose detour p→cell→q (Chebyshev
    steps) is within one step of the smallest; one uniform draw per cell of the window searched
    (rings 0 .. deepest + 1 for all midpoints, or, above `_AROUND_CHUNK` candidates, rings
    r, r + 1 for the midpoints of each depth r in turn). Compiled: `planning.kernels`.
    Returns (cells, found)."""
    mid = np.asarray(mid, dtype=np.int64)
    if avoid is None:
        avoid = np.full(len(mid), -1, dtype=np.int64)
    out = kernels.free_around_kernel(
        mid, np.asarray(p, dtype=np.int64).reshape(len(mid), grid.ndim),
        np.asarray(q, dtype=np.int64).reshape(len(mid), grid.ndim),
        np.asarray(avoid, dtype=np.int64), grid.coords, grid.blocked, grid.depth, grid.hi,
        grid.strides, rng, _AROUND_CHUNK)
    return out, out >= 0


#: candidate cells (midpoints × window cells) below which `free_around` searches one window
#: for all midpoints (above: one window per depth); it fixes which uniform draws are made
_AROUND_CHUNK = 20000


def interpolate(seeds, grid: Grid, rng: np.random.Generator, budgets=None) -> list:
    """Mean-value interpolation (Eqs. 2-3) of many node sequences at once.

    Each seed is a sequence of free cell numbers; between every two consecutive nodes that are
    not adjacent (Eq. 2) the floor of their midpoint is inserted (Eq. 3); a midpoint on a
    blocked cell is replaced by a random free cell around it (`free_around`). Repeated level by
    level (all open gaps of all seeds per level) until every consecutive pair is adjacent. A
    seed fails (None) when no free cell is found around a midpoint, when it needs more
    insertions than its budget (default per gap: 8 + half the grid's longest side + twice the
    gap) or more than log2(longest side) + `LEVEL_SLACK` levels, so a wandering connection
    fails fast and the caller retries. A move the clearance rule forbids is replaced by a
    detour inside its box (`Grid.unsqueeze`), or the seed fails. The result may contain
    loops. Compiled: `planning.kernels.interpolate_kernel`; the pieces are read-only views.

    Bounded memory: the kernel keeps every inserted node of its batch until it assembles them
    (about 32 bytes each), so a batch whose gaps sum to more than `INTERP_CHUNK` cells (big
    maps only: a 1000×1000 initialization's gaps sum to about 17 M) is interpolated in
    consecutive chunks of seeds within that sum, one after the other from the same `rng`;
    the draws then follow the chunks, not one level of all seeds at a time.
    """
    count = len(seeds)
    if count == 0:
        return []
    sizes = np.fromiter((len(s) for s in seeds), dtype=np.int64, count=count)
    nodes = (np.concatenate([np.asarray(s, dtype=np.int64) for s in seeds]) if sizes.sum()
             else np.zeros(0, dtype=np.int64))
    budgets = (None if budgets is None else np.asarray(budgets, dtype=float).reshape(count))
    pieces = []
    for out, ends, alive, bad in interpolate_chunks(nodes, sizes, grid, rng, budgets):
        a = 0
        for b, ok, squeezed in zip(ends.tolist(), alive.tolist(), bad.tolist(), strict=True):
            if not ok:
                pieces.append(None)
            elif squeezed:
                pieces.append(grid.unsqueeze(out[a:b]))
            else:
                pieces.append(out[a:b])
            a = b
    return pieces


#: cells of gap (summed Chebyshev distances of the seeds' consecutive nodes) above which
#: `interpolate` works in chunks of seeds; it fixes which uniform draws are made
INTERP_CHUNK = 1 << 24


def interpolate_chunks(nodes, sizes, grid: Grid, rng: np.random.Generator, budgets=None):
    """`interpolate_joined` of the seeds joined in `nodes` (lengths `sizes`) in consecutive
    chunks of seeds whose gaps sum to at most `INTERP_CHUNK` (one chunk below it), one after
    the other from `rng`: yields each chunk's (out, ends, alive, bad), seeds in order."""
    starts = np.cumsum(sizes) - sizes
    for a, b in weight_chunks(_gap_sums(nodes, starts, sizes, grid), INTERP_CHUNK):
        lo, hi = int(starts[a]), int(starts[b - 1] + sizes[b - 1])
        yield interpolate_joined(nodes[lo:hi], sizes[a:b], grid, rng,
                                 None if budgets is None else budgets[a:b])


def _gap_sums(nodes, starts, sizes, grid: Grid) -> np.ndarray:
    """Per seed: the Chebyshev distances of its consecutive nodes, summed (zeros when the
    whole batch cannot exceed `INTERP_CHUNK`)."""
    if len(nodes) * max(grid.shape) <= INTERP_CHUNK:
        return np.zeros(len(sizes))
    steps = np.zeros(len(nodes))
    steps[:-1] = np.abs(np.diff(grid.coords[nodes], axis=0)).max(axis=1)
    total = np.concatenate([[0.0], np.cumsum(steps)])
    last = np.maximum(starts + sizes - 1, 0)
    return np.where(sizes > 0, total[last] - total[starts], 0.0)


def interpolate_joined(nodes, sizes, grid: Grid, rng: np.random.Generator, budgets=None):
    """`interpolate` of the seeds nodes[..] of lengths `sizes` (joined, int64): the pieces
    joined (read-only; a failed seed's piece empty), each piece's end index, which succeeded
    and which still break the clearance rule (to be passed through `Grid.unsqueeze`)."""
    count = len(sizes)
    budgets = (np.full(1, -1.0) if budgets is None
               else np.asarray(budgets, dtype=float).reshape(count))
    out, ends, alive, bad = kernels.interpolate_kernel(
        nodes, sizes, budgets, grid.coords, grid.blocked, grid.depth, grid.hi, grid.strides,
        interpolation_levels(grid), rng, _AROUND_CHUNK, grid.move_table, grid.pow3,
        grid.check_moves, cell_proto(grid))
    out.flags.writeable = False
    return out, ends, alive, bad


def interpolation_levels(grid: Grid) -> int:
    """Levels `interpolate` allows: log2(longest side) + `LEVEL_SLACK`."""
    return math.ceil(math.log2(max(grid.shape) + 1)) + LEVEL_SLACK


def cell_proto(grid: Grid) -> np.ndarray:
    """The dtype of the interpolation's level arrays (int32 on grids below 2**31 cells)."""
    return np.zeros(0, dtype=np.int32 if grid.size < 2**31 else np.int64)


def connect(a: tuple, b: tuple, blocked: np.ndarray, rng: np.random.Generator,
            budget: int | None = None, clearance: str = DEFAULT_CLEARANCE) -> list[tuple] | None:
    """Join cells a and b (1-based coordinates) by mean-value interpolation (Eqs. 2-3); the
    node list a..b (it may contain loops), or None when it fails (see `interpolate`)."""
    grid = grid_of(blocked, clearance)
    seeds = [np.array([grid.number(a), grid.number(b)])]
    piece = interpolate(seeds, grid, rng, None if budget is None else [budget])[0]
    if piece is None:
        return None
    return [tuple(int(v) for v in row) for row in grid.to_coords(piece)]
