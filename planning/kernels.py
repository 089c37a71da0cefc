"""Compiled kernels (numba) of the GA's inner loops, called by `planning.paths` and
`planning.operators`.

`interpolate_kernel` is Eq. 3's mean-value interpolation of many seeds, level by level, and
`free_around_kernel` the free cell drawn around a blocked midpoint; then, without random
draws, the checks, loop removal and cost terms of many joined paths and the grid-graph
connections of the initialization's fallback; last the whole-population operators
(`draw_pairs`, `cross_kernel`, `replace_segments_kernel`, `splice_kernel`). They walk the
same gaps, windows, candidates and pairs in the same order as the array and per-individual
formulations they replace (tests/reference_numpy.py), and draw from the caller's
`numpy.random.Generator` (numba shares its bit generator: one ``rng.random()`` per window
cell, the stream of ``rng.random((rows, window))``), so the same seed gives the same paths.
Compiled once per machine (``cache=True``)."""

from __future__ import annotations

import numpy as np
from numba import njit

#: an int64 zero: a counter started from it (not from a literal 0) is typed int64 where it is
#: passed on, so the callee compiles one signature, not one per literal
_INT0 = np.int64(0)
#: pieces up to this many nodes are put in order by insertion sort (`_assemble`)
SMALL_SORT = 64


@njit(cache=True)
def window(ndim, low, top):
    """Offsets of the cells at Chebyshev distance max(low, 1) .. top + 1 (the centre
    excluded), the first axis slowest (`numpy.meshgrid` ij order), and their distances."""
    reach = top + 1
    total = (2 * reach + 1) ** ndim
    offsets = np.empty((total, ndim), dtype=np.int64)
    radius = np.empty(total, dtype=np.int64)
    digit = np.full(ndim, -reach, dtype=np.int64)
    n = 0
    for _ in range(total):
        r = 0
        for a in range(ndim):
            r = max(r, abs(digit[a]))
        if r > 0 and r >= low:
            offsets[n] = digit
            radius[n] = r
            n += 1
        a = ndim - 1
        while a >= 0:
            digit[a] += 1
            if digit[a] <= reach:
                break
            digit[a] = -reach
            a -= 1
    return offsets[:n], radius[:n]


@njit(cache=True)
def _number(c, strides):
    out = 0
    for a in range(len(c)):
        out += (c[a] - 1) * strides[a]
    return out


@njit(cache=True)
def _pick(centre, p, q, avoid, depth, offsets, radius, coords, blocked, shape, strides, rng,
          keys, ring, cell, detour):
    """One midpoint's free cell (or -1): candidates of the window in rings depth, depth + 1,
    not p, q or avoid; the nearest ring; detour p→cell→q within one step of the smallest;
    the candidate with the largest of one uniform draw per window cell (drawn in window
    order, for every cell)."""
    ndim = coords.shape[1]
    pn = _number(p, strides)
    qn = _number(q, strides)
    best_ring = 2
    n = 0
    for k in range(len(offsets)):
        key = rng.random()
        r = radius[k] - depth
        if r < 0 or r > 1:
            continue
        cn = 0
        dp = 0
        dq = 0
        inside = True
        for a in range(ndim):
            x = coords[centre, a] + offsets[k, a]
            if x < 1 or x > shape[a]:
                inside = False
                break
            cn += (x - 1) * strides[a]
            dp = max(dp, abs(x - p[a]))
            dq = max(dq, abs(x - q[a]))
        if not inside or blocked[cn] or cn in (pn, qn, avoid):
            continue
        keys[n], ring[n], cell[n], detour[n] = key, r, cn, dp + dq
        n += 1
        best_ring = min(best_ring, r)
    best_detour = 1 << 30
    for t in range(n):
        if ring[t] == best_ring:
            best_detour = min(best_detour, detour[t])
    pick = -1
    best_key = -1.0
    for t in range(n):
        if ring[t] == best_ring and detour[t] <= best_detour + 1 and keys[t] > best_key:
            best_key = keys[t]
            pick = cell[t]
    return pick


@njit(cache=True)
def free_around_kernel(mid, p, q, avoid, coords, blocked, depth, shape, strides, rng, chunk):
    """`planning.paths.free_around`'s cells (-1: none): one window of rings 0 .. top + 1 for
    all midpoints when midpoints × window ≤ chunk, else the midpoints of each depth r
    (ascending) over the rings r, r + 1."""
    m = len(mid)
    ndim = coords.shape[1]
    out = np.full(m, -1, dtype=np.int64)
    if m == 0:
        return out
    d = np.empty(m, dtype=np.int64)
    for i in range(m):
        d[i] = depth[mid[i]]
    top = d.max()
    single = m * (2 * top + 3) ** ndim <= chunk
    present = np.zeros(top + 1, dtype=np.bool_)
    for i in range(m):
        present[d[i]] = True
    for r in range(top + 1):
        if (single and r < top) or not present[r]:
            continue
        offsets, radius = window(ndim, 0 if single else r, r)
        width = len(offsets)
        keys = np.empty(width)
        ring = np.empty(width, dtype=np.int64)
        cell = np.empty(width, dtype=np.int64)
        detour = np.empty(width, dtype=np.int64)
        for i in range(m):
            if single or d[i] == r:
                out[i] = _pick(mid[i], p[i], q[i], avoid[i], d[i], offsets, radius, coords,
                               blocked, shape, strides, rng, keys, ring, cell, detour)
    return out


@njit(cache=True)
def _cheb(coords, x, y):
    """Chebyshev distance of cells x and y (cell numbers)."""
    g = 0
    for a in range(coords.shape[1]):
        g = max(g, abs(coords[y, a] - coords[x, a]))
    return g


@njit(cache=True)
def _open_gaps(nodes, starts, sizes, budgets, coords, shape, proto):
    """The gaps (consecutive seed nodes not adjacent) in order: their end cells p, q (dtype of
    ``proto``), seed, key of the first node, the cell to avoid (none), and the default budgets
    when budgets[0] < 0."""
    count = len(sizes)
    default = budgets[0] < 0
    if default:
        budgets = np.zeros(count)
    n_open = 0
    for s in range(count):
        for i in range(starts[s], starts[s] + sizes[s] - 1):
            g = _cheb(coords, nodes[i], nodes[i + 1])
            if g > 1:
                n_open += 1
                if default:
                    budgets[s] += 8 + shape.max() // 2 + 2 * g
    p = np.empty(n_open, dtype=proto.dtype)
    q = np.empty(n_open, dtype=proto.dtype)
    who = np.empty(n_open, dtype=proto.dtype)
    lo = np.empty(n_open)
    g = 0
    for s in range(count):
        for i in range(starts[s], starts[s] + sizes[s] - 1):
            if _cheb(coords, nodes[i], nodes[i + 1]) > 1:
                p[g] = nodes[i]
                q[g] = nodes[i + 1]
                who[g] = s
                lo[g] = i - starts[s]
                g += 1
    return p, q, who, lo, np.full(n_open, -1, dtype=proto.dtype), budgets


@njit(cache=True)
def _midpoints(p, q, who, avoid, alive, coords, blocked, depth, shape, strides, rng, chunk):
    """One level's midpoints (Eq. 3: the floor of the mean of the gap's ends), the blocked
    ones replaced by `free_around_kernel`; a seed whose midpoint has no free cell around it
    dies (its midpoint: −1)."""
    n = len(who)
    ndim = coords.shape[1]
    mid = np.empty(n, dtype=p.dtype)
    n_hit = 0
    for g in range(n):
        cell = 0
        for a in range(ndim):
            cell += ((coords[p[g], a] + coords[q[g], a]) // 2 - 1) * strides[a]
        mid[g] = cell
        n_hit += blocked[cell]
    if n_hit:
        hit = np.empty(n_hit, dtype=np.int64)
        h = 0
        for g in range(n):
            if blocked[mid[g]]:
                hit[h] = g
                h += 1
        rep = free_around_kernel(mid[hit].astype(np.int64), coords[p[hit]], coords[q[hit]],
                                 avoid[hit].astype(np.int64), coords, blocked, depth, shape,
                                 strides, rng, chunk)
        for h in range(n_hit):
            mid[hit[h]] = rep[h]
            if rep[h] < 0:
                alive[who[hit[h]]] = False
    return mid


@njit(cache=True)
def _halves(p, q, mid, who, lo, mk, alive, coords):
    """The next level's gaps: the halves p→mid (all first) and mid→q still open, of live
    seeds; each avoids the far end of the gap it was split from."""
    n = len(who)
    first = np.zeros(n, dtype=np.bool_)
    second = np.zeros(n, dtype=np.bool_)
    for g in range(n):
        if alive[who[g]]:
            first[g] = _cheb(coords, p[g], mid[g]) > 1
            second[g] = _cheb(coords, mid[g], q[g]) > 1
    m = first.sum() + second.sum()
    p2 = np.empty(m, dtype=p.dtype)
    q2 = np.empty(m, dtype=p.dtype)
    who2 = np.empty(m, dtype=p.dtype)
    lo2 = np.empty(m)
    avoid2 = np.empty(m, dtype=p.dtype)
    j = 0
    for g in range(n):
        if first[g]:
            p2[j], q2[j], who2[j], lo2[j], avoid2[j] = p[g], mid[g], who[g], lo[g], q[g]
            j += 1
    for g in range(n):
        if second[g]:
            p2[j], q2[j], who2[j], lo2[j], avoid2[j] = mid[g], q[g], who[g], mk[g], p[g]
            j += 1
    return p2, q2, who2, lo2, avoid2


@njit(cache=True)
def _assemble(nodes, starts, sizes, alive, cells, owners, keys):
    """Each live seed's nodes (its own and those inserted, level lists `cells`, `owners`,
    `keys`, emptied as they are copied) in the order of their keys; the end index of each
    seed (dead seeds empty)."""
    count = len(sizes)
    counts = np.zeros(count, dtype=np.int64)
    for s in range(count):
        if alive[s]:
            counts[s] = sizes[s]
    for lv in range(len(owners)):
        for w in owners[lv]:
            counts[w] += alive[w]
    ends = np.cumsum(counts)
    fill = ends - counts
    out = np.empty(ends[-1], dtype=np.int64)
    order_key = np.empty(len(out))
    for s in range(count):
        if alive[s]:
            for i in range(sizes[s]):
                out[fill[s]] = nodes[starts[s] + i]
                order_key[fill[s]] = i
                fill[s] += 1
    for lv in range(len(owners)):
        level_cells, level_owners, level_keys = cells[lv], owners[lv], keys[lv]
        for g in range(len(level_owners)):
            w = level_owners[g]
            if alive[w]:
                out[fill[w]] = level_cells[g]
                order_key[fill[w]] = level_keys[g]
                fill[w] += 1
        cells[lv] = cells[lv][:0]
        owners[lv] = owners[lv][:0]
        keys[lv] = keys[lv][:0]
    for s in range(count):
        _order(out, order_key, ends[s] - counts[s], ends[s])
    return out, ends


@njit(cache=True)
def _order(out, order_key, a, b):
    """out[a:b] in the order of their (distinct) keys order_key[a:b]: insertion sort up to
    `SMALL_SORT` nodes, else an argsort."""
    if b - a > SMALL_SORT:
        piece = out[a:b].copy()
        order = np.argsort(order_key[a:b])
        for i in range(len(order)):
            out[a + i] = piece[order[i]]
        return
    for i in range(a + 1, b):
        key, cell = order_key[i], out[i]
        j = i - 1
        while j >= a and order_key[j] > key:
            order_key[j + 1], out[j + 1] = order_key[j], out[j]
            j -= 1
        order_key[j + 1], out[j + 1] = key, cell


@njit(cache=True)
def _squeezed(out, ends, coords, move_ok, pow3):
    """Per piece: one of its moves breaks the clearance table ``move_ok`` (by move code)."""
    bad = np.zeros(len(ends), dtype=np.bool_)
    a = 0
    for s in range(len(ends)):
        for i in range(a, ends[s] - 1):
            if not move_ok[out[i], _step_code(coords, out[i], out[i + 1], pow3)]:
                bad[s] = True
                break
        a = ends[s]
    return bad


@njit(cache=True)
def interpolate_kernel(nodes, sizes, budgets, coords, blocked, depth, shape, strides, levels,
                       rng, chunk, move_ok, pow3, check_moves, proto):
    """`planning.paths.interpolate`'s level loop and assembly. Returns the joined nodes of
    every seed in order (dead seeds empty), the end index of each seed's nodes, whether it
    succeeded and whether one of its moves breaks the clearance table ``move_ok``. The level
    arrays hold cell numbers of ``proto``'s dtype (int32 on grids below 2**31 cells)."""
    count = len(sizes)
    starts = np.cumsum(sizes) - sizes
    alive = np.ones(count, dtype=np.bool_)
    inserted = np.zeros(count, dtype=np.int64)
    p, q, who, lo, avoid, budgets = _open_gaps(nodes, starts, sizes, budgets, coords, shape,
                                               proto)
    cells = [p[:0]]
    owners = [p[:0]]
    keys = [lo[:0]]
    width = 1.0
    for _ in range(levels):
        if len(who) == 0:
            break
        mid = _midpoints(p, q, who, avoid, alive, coords, blocked, depth, shape, strides, rng,
                         chunk)
        for g in range(len(who)):
            inserted[who[g]] += 1
        for s in range(count):
            alive[s] &= inserted[s] <= budgets[s]
        mk = 0.5 * (lo + (lo + width))
        width *= 0.5
        cells.append(mid)
        owners.append(who)
        keys.append(mk)
        p, q, who, lo, avoid = _halves(p, q, mid, who, lo, mk, alive, coords)
    for g in range(len(who)):
        alive[who[g]] = False
    out, ends = _assemble(nodes, starts, sizes, alive, cells, owners, keys)
    if check_moves:
        bad = _squeezed(out, ends, coords, move_ok, pow3)
    else:
        bad = np.zeros(count, dtype=np.bool_)
    return out, ends, alive, bad


# --- checks and loop removal of many paths (no random draws) -----------------------------------
@njit(cache=True)
def valid_kernel(cat, ends, start, goal, coords, blocked, move_ok, pow3, check_moves):
    """Per path (nodes cat[ends[k-1]:ends[k]]): at least two nodes, from start to goal, no
    blocked cell, every move to a neighbour (Eq. 2) the clearance table ``move_ok`` allows."""
    count = len(ends)
    ndim = coords.shape[1]
    ok = np.zeros(count, dtype=np.bool_)
    a = 0
    for s in range(count):
        b = ends[s]
        good = b - a >= 2 and cat[a] == start and cat[b - 1] == goal
        if good:
            for i in range(a, b):
                if blocked[cat[i]]:
                    good = False
                    break
        if good:
            for i in range(a, b - 1):
                x, y = cat[i], cat[i + 1]
                code = 0
                far = x == y
                for ax in range(ndim):
                    step = coords[y, ax] - coords[x, ax]
                    far |= step > 1 or step < -1
                    code += (step + 1) * pow3[ax]
                if far or (check_moves and not move_ok[x, code]):
                    good = False
                    break
        ok[s] = good
        a = b
    return ok


@njit(cache=True)
def _step_code(coords, x, y, pow3):
    """Move code of the step x → y (its components clipped to −1 .. 1)."""
    code = 0
    for ax in range(coords.shape[1]):
        code += (min(max(coords[y, ax] - coords[x, ax], -1), 1) + 1) * pow3[ax]
    return code


@njit(cache=True)
def unsqueeze_kernel(path, coords, blocked, move_ok, pow3, route_cells, route_len, n_routes):
    """`planning.paths.Grid.unsqueeze` of one continuous path: each move the clearance table
    ``move_ok`` forbids replaced by the first detour of its code (``route_cells[code, r,
    :route_len[code, r]]``, the intermediate cells' cell-number offsets from the move's
    source, ``n_routes[code]`` of them in order) whose cells are all free and whose moves
    are all allowed. Returns the nodes, whether a move was replaced, and False when a
    forbidden move has no such detour."""
    n = len(path)
    out = np.empty(n + (n - 1) * route_cells.shape[2], dtype=np.int64)
    out[0] = path[0]
    m = 1
    changed = False
    for i in range(n - 1):
        a, b = path[i], path[i + 1]
        code = _step_code(coords, a, b, pow3)
        if move_ok[a, code]:
            out[m] = b
            m += 1
            continue
        changed = True
        found = False
        for r in range(n_routes[code]):
            size = route_len[code, r]
            good = not blocked[a]
            prev = a
            for k in range(size + 1):
                if not good:
                    break
                cell = a + route_cells[code, r, k] if k < size else b
                good = not blocked[cell] and move_ok[prev, _step_code(coords, prev, cell, pow3)]
                prev = cell
            if good:
                for k in range(size):
                    out[m] = a + route_cells[code, r, k]
                    m += 1
                out[m] = b
                m += 1
                found = True
                break
        if not found:
            return out[:0], changed, False
    return out[:m], changed, True


@njit(cache=True)
def cut_loops_kernel(cat, ends, scratch):
    """Loop removal per path: from each node the walk goes on after that cell's last visit
    (every cycle cut; a path without a repeated cell is copied). Returns the cut paths
    joined, their ends, and which paths changed. ``scratch``: one int64 per cell, all −1
    (left so)."""
    count = len(ends)
    out = np.empty(len(cat), dtype=np.int64)
    out_ends = np.empty(count, dtype=np.int64)
    changed = np.zeros(count, dtype=np.bool_)
    a = 0
    n = 0
    for s in range(count):
        b = ends[s]
        repeat = False
        for i in range(a, b):
            repeat |= scratch[cat[i]] >= 0
            scratch[cat[i]] = i
        i = a
        while i < b:
            out[n] = cat[i]
            n += 1
            i = scratch[cat[i]] + 1 if repeat else i + 1
        changed[s] = repeat
        for i in range(a, b):
            scratch[cat[i]] = -1
        out_ends[s] = n
        a = b
    return out[:n], out_ends, changed


@njit(cache=True)
def terms_kernel(cat, ends, coords, pow3, step_length, turn_cost, flow_bad, smooth, flow):
    """Per path: the summed step lengths (Eq. 6, cells), turn costs (Eq. 7) and moves the
    flow table ``flow_bad`` marks, each summed in path order."""
    count = len(ends)
    length = np.zeros(count)
    smoothness = np.zeros(count)
    bad = np.zeros(count, dtype=np.int64)
    a = 0
    for s in range(count):
        b = ends[s]
        before = -1
        for i in range(a, b - 1):
            code = 0
            for ax in range(coords.shape[1]):
                code += (coords[cat[i + 1], ax] - coords[cat[i], ax] + 1) * pow3[ax]
            length[s] += step_length[code]
            if smooth and before >= 0:
                smoothness[s] += turn_cost[before, code]
            if flow and flow_bad[cat[i], code]:
                bad[s] += 1
            before = code
        a = b
    return length, smoothness, bad


# --- grid-graph connections of the initialization's fallback -----------------------------------
@njit(cache=True)
def _room(out, n, need):
    """`out` with room for `need` more values after the first n."""
    if n + need <= len(out):
        return out
    grown = np.empty(max(2 * len(out), n + need), dtype=np.int64)
    for i in range(n):
        grown[i] = out[i]
    return grown


@njit(cache=True)
def _sift(keys, cells, pos, i, size):
    """Restore the heap keys/cells[:size] around entry i (up, then down); ``pos[cell]``: the
    entry of a queued cell. Its top: the smallest key, of equal keys the largest cell
    (scipy.sparse.csgraph.dijkstra's queue order: a max-heap of (−distance, cell))."""
    key, cell = keys[i], cells[i]
    while i > 0:
        up = (i - 1) // 2
        if keys[up] < key or (keys[up] == key and cells[up] > cell):
            break
        keys[i], cells[i] = keys[up], cells[up]
        pos[cells[i]] = i
        i = up
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and (keys[c + 1] < keys[c]
                             or (keys[c + 1] == keys[c] and cells[c + 1] > cells[c])):
            c += 1
        if key < keys[c] or (key == keys[c] and cell > cells[c]):
            break
        keys[i], cells[i] = keys[c], cells[c]
        pos[cells[i]] = i
        i = c
    keys[i], cells[i] = key, cell
    pos[cell] = i


@njit(cache=True)
def _may_reach(coords, j, nv, targets, lim, dist):
    """Cell j, reached at distance nv, may lie on a shortest path to some target within the
    limit and within that target's distance found so far: nv plus the octile distance to
    the target (the shortest path on an obstacle-free grid, Σ_k (√k − √(k−1))·|Δ|_(k) over
    the axes' |Δ| in descending order: a consistent lower bound) is at most that bound, plus
    a margin. A cell of a target's chain always may (consistency), and so may every cell
    that reaches a chain cell at its distance, so the chains are the full search's."""
    ndim = coords.shape[1]
    for t in targets:
        d0 = abs(coords[t, 0] - coords[j, 0])
        d1 = abs(coords[t, 1] - coords[j, 1])
        d2 = abs(coords[t, 2] - coords[j, 2]) if ndim == 3 else 0
        top, low = max(d0, d1, d2), min(d0, d1, d2)
        # √2 − 1 and √3 − √2, rounded down
        h = top + 0.4142135623 * (d0 + d1 + d2 - top - low) + 0.3178372451 * low
        if nv + h <= min(lim, dist[t]) + 1e-6:
            return True
    return False


@njit(cache=True)
def _relax(v, d, lim, full, targets, keys, cells, pos, size, dist, pred, touched, n_touched,
           coords, blocked, move_ok, check_moves, hi, offsets, moves, codes, lengths):
    """`dijkstra_chains`' relaxation of the moves from cell v, settled at distance d: each
    neighbour it reaches first or sooner (within the limit, `_may_reach` unless `full`) is
    queued or moved up the queue. Returns the queue's size and the number of cells touched."""
    ndim = coords.shape[1]
    interior = True
    for ax in range(ndim):
        interior &= 1 < coords[v, ax] < hi[ax]
    for m in range(len(offsets)):
        if not interior:
            inside = True
            for ax in range(ndim):
                inside &= 1 <= coords[v, ax] + moves[m, ax] <= hi[ax]
            if not inside:
                continue
        j = v + offsets[m]
        if blocked[j] or (check_moves and not move_ok[v, codes[m]]):
            continue
        nv = d + lengths[m]
        if nv <= lim and dist[j] > nv and (full or _may_reach(coords, j, nv, targets, lim, dist)):
            if dist[j] == np.inf:
                touched[n_touched] = j
                n_touched += 1
            dist[j] = nv
            pred[j] = v
            if pos[j] < 0:
                pos[j] = size
                size += 1
            keys[pos[j]], cells[pos[j]] = nv, j
            _sift(keys, cells, pos, pos[j], size)
    return size, n_touched


@njit(cache=True)
def dijkstra_chains(a, b, limit, full, coords, blocked, move_ok, check_moves, hi, offsets,
                    moves, codes, lengths, dist, pred, want):
    """Per pair k the path a[k] → b[k] that ``scipy.sparse.csgraph.dijkstra(graph,
    indices=a[k], limit=limit[k], return_predecessors=True)`` gives (`planning.gridgraph.walk`
    of its predecessor row) on the grid graph of the unblocked cells by the moves the
    clearance table ``move_ok`` allows (`planning.paths.Grid.search_tables`; the graph of
    `planning.exact.mask_graph`): the same relaxations and the same order of settled cells
    (`_sift`; one queue entry per cell, lowered in place, as scipy's lazy queue pops its
    live entries), so the same predecessors, tie-breaks included. Consecutive pairs with the
    same source and limit share one search, which stops once all their targets are settled
    (a settled cell's chain no longer changes) and never queues a cell too far from every
    target (`_may_reach`, A*'s bound on Dijkstra's order: the chains are those of the full
    search). Joined, each pair's end index and whether b[k] was reached. ``dist`` (inf),
    ``pred`` (−1) and ``want`` (0): one per cell, left so; with `full` one search from a[0]
    over the whole graph instead, its predecessors (and distances) left in ``pred`` (and
    ``dist``; the chains: none)."""
    count = len(a)
    ends = np.zeros(count, dtype=np.int64)
    found = np.zeros(count, dtype=np.bool_)
    out = np.empty(1024, dtype=np.int64)
    keys = np.empty(len(dist))
    cells = np.empty(len(dist), dtype=np.int64)
    pos = np.full(len(dist), -1, dtype=np.int64)
    touched = np.empty(len(dist), dtype=np.int64)
    n = _INT0       # counters typed int64, not literals: one compiled signature per callee
    k0 = 0
    while k0 < count:
        src, lim = a[k0], limit[k0]
        k1 = k0
        while k1 < count and a[k1] == src and limit[k1] == lim:
            want[b[k1]] += 1
            k1 += 1
        targets = b[k0:k1]
        remaining = -1 if full else k1 - k0
        dist[src] = 0.0
        touched[0] = src
        n_touched = _INT0 + 1
        keys[0], cells[0], pos[src] = 0.0, src, 0
        size = _INT0 + 1
        while size > 0:
            d, v = keys[0], cells[0]
            pos[v] = -2  # settled
            size -= 1
            if size > 0:
                keys[0], cells[0] = keys[size], cells[size]
                _sift(keys, cells, pos, _INT0, size)
            remaining -= want[v]
            if remaining == 0:
                break
            size, n_touched = _relax(v, d, lim, full, targets, keys, cells, pos, size, dist,
                                     pred, touched, n_touched, coords, blocked, move_ok,
                                     check_moves, hi, offsets, moves, codes, lengths)
        for k in range(k0, k1):
            want[b[k]] = 0
        for t in range(n_touched):
            pos[touched[t]] = -1
        if full:
            break
        for k in range(k0, k1):
            x = b[k]
            if x == src or pred[x] >= 0:
                found[k] = True
                m = 1
                while pred[x] >= 0:
                    x = pred[x]
                    m += 1
                out = _room(out, n, m)
                x = b[k]
                for j in range(m - 1, -1, -1):
                    out[n + j] = x
                    x = pred[x]
                n += m
            ends[k] = n
        for t in range(n_touched):
            dist[touched[t]] = np.inf
            pred[touched[t]] = -1
        k0 = k1
    return out[:n], ends, found


@njit(cache=True)
def tree_paths(pred, a, b, scratch):
    """Per pair k: a[k] → c → b[k] along the shortest-path tree pred of one root (c the two
    cells' nearest common ancestor); joined, with each pair's end index. ``scratch``: one int64
    per cell, all −1 (left so)."""
    count = len(a)
    ends = np.empty(count, dtype=np.int64)
    out = np.empty(1024, dtype=np.int64)
    n = _INT0
    for k in range(count):
        x = a[k]
        i = 0
        while True:
            scratch[x] = i
            i += 1
            if pred[x] < 0:
                break
            x = pred[x]
        y = b[k]
        m = 0
        while scratch[y] < 0:
            y = pred[y]
            m += 1
        up = scratch[y]
        out = _room(out, n, up + m + 1)
        x = a[k]
        for j in range(up):
            out[n + j] = x
            x = pred[x]
        y = b[k]
        for t in range(m + 1):
            out[n + up + m - t] = y
            y = pred[y]
        n += up + m + 1
        ends[k] = n
        x = a[k]
        while True:
            scratch[x] = -1
            if pred[x] < 0:
                break
            x = pred[x]
    return out[:n], ends


# --- whole-population operator glue (no random draws) ------------------------------------------
@njit(cache=True)
def pair_common_kernel(cat, ends, first, second, scratch):
    """Per pair k of paths of one joined population: the indices (ia, ib) of the cells paths
    first[k] and second[k] share, their ends excluded (ib: the last visit), in the order of
    the first; joined, with each pair's end index. ``scratch``: one int64 per cell, all −1
    (left so)."""
    count = len(first)
    total = 0
    for s in range(count):
        x = first[s]
        total += ends[x] - (ends[x - 1] if x > 0 else 0)
    ia = np.empty(total, dtype=np.int64)
    ib = np.empty(total, dtype=np.int64)
    out_ends = np.empty(count, dtype=np.int64)
    n = 0
    for s in range(count):
        x, y = first[s], second[s]
        a0 = ends[x - 1] if x > 0 else 0
        a1 = ends[x]
        b0 = ends[y - 1] if y > 0 else 0
        b1 = ends[y]
        for j in range(b0 + 1, b1 - 1):
            scratch[cat[j]] = j - b0
        for i in range(a0 + 1, a1 - 1):
            hit = scratch[cat[i]]
            if hit >= 0:
                ia[n] = i - a0
                ib[n] = hit
                n += 1
        for j in range(b0 + 1, b1 - 1):
            scratch[cat[j]] = -1
        out_ends[s] = n
    return ia[:n], ib[:n], out_ends


@njit(cache=True)
def _splice(src, seg_lo, seg_hi, cut, scratch):
    """Children spliced from pieces of one buffer: child c is src[seg_lo[c, s]:seg_hi[c, s]]
    for s in order (empty where hi ≤ lo); then, when `cut`, `cut_loops_kernel`. Returns the
    children joined and their ends."""
    count, width = seg_lo.shape
    total = 0
    for c in range(count):
        for s in range(width):
            total += max(seg_hi[c, s] - seg_lo[c, s], 0)
    raw = np.empty(total, dtype=np.int64)
    raw_ends = np.empty(count, dtype=np.int64)
    n = 0
    for c in range(count):
        for s in range(width):
            for x in range(seg_lo[c, s], seg_hi[c, s]):
                raw[n] = src[x]
                n += 1
        raw_ends[c] = n
    if not cut:
        return raw, raw_ends
    out, out_ends, _ = cut_loops_kernel(raw, raw_ends, scratch)
    return out, out_ends


@njit(cache=True)
def splice_kernel(src, seg_lo, seg_hi, cut, scratch, start, goal, coords, blocked, move_ok,
                  pow3, check_moves):
    """`_splice` and `valid_kernel`: the children joined, their ends and which are valid."""
    out, out_ends = _splice(src, seg_lo, seg_hi, cut, scratch)
    ok = valid_kernel(out, out_ends, start, goal, coords, blocked, move_ok, pow3, check_moves)
    return out, out_ends, ok


@njit(cache=True)
def _segment_draws(cat, starts, ends, live, coords, shape, rng, margin):
    """The mutation's draws for the paths `live`, each kind in turn over all paths: i, j, the
    kind of connection, the corner's side (< 0.5: from a), the box cell (axis by axis)."""
    m = len(live)
    ndim = coords.shape[1]
    i = np.empty(m, dtype=np.int64)
    j = np.empty(m, dtype=np.int64)
    for s in range(m):
        i[s] = rng.integers(0, ends[live[s]] - starts[live[s]] - 2)
    for s in range(m):
        j[s] = rng.integers(i[s] + 2, ends[live[s]] - starts[live[s]])
    a_num = np.empty(m, dtype=np.int64)
    b_num = np.empty(m, dtype=np.int64)
    for s in range(m):
        a_num[s] = cat[starts[live[s]] + i[s]]
        b_num[s] = cat[starts[live[s]] + j[s]]
    kind = np.empty(m)
    for s in range(m):
        kind[s] = rng.random()
    from_a = np.empty(m, dtype=np.bool_)
    for s in range(m):
        from_a[s] = rng.random() < 0.5
    boxed = np.empty((m, ndim), dtype=np.int64)
    for s in range(m):
        for ax in range(ndim):
            x, y = coords[a_num[s], ax], coords[b_num[s], ax]
            boxed[s, ax] = rng.integers(max(min(x, y) - margin, 1),
                                        min(max(x, y) + margin, shape[ax]) + 1)
    return i, j, a_num, b_num, kind, from_a, boxed


@njit(cache=True)
def _corner(coords, x, y, from_a, strides):
    """The turn of a two-run path x → y (cell numbers): a diagonal run of the smallest
    non-zero |Δ| steps from x (or, not `from_a`, back from y) meets a straighter run."""
    ndim = coords.shape[1]
    k = -1
    top = 0
    for ax in range(ndim):
        d = abs(coords[y, ax] - coords[x, ax])
        top = max(top, d)
        if d > 0 and (k < 0 or d < k):
            k = d
    if k < 0:
        k = top
    cell = 0
    for ax in range(ndim):
        run = np.sign(coords[y, ax] - coords[x, ax]) * min(abs(coords[y, ax] - coords[x, ax]), k)
        c = coords[x, ax] + run if from_a else coords[y, ax] - run
        cell += (c - 1) * strides[ax]
    return cell


@njit(cache=True)
def _mutation_seeds(a_num, b_num, mid, kind, direct_share):
    """The seeds a → b (direct share, or mid on a or b) or a → mid → b, joined, and sizes."""
    m = len(a_num)
    sizes = np.empty(m, dtype=np.int64)
    for s in range(m):
        direct = kind[s] < direct_share or mid[s] == a_num[s] or mid[s] == b_num[s]
        sizes[s] = 2 if direct else 3
    nodes = np.empty(sizes.sum(), dtype=np.int64)
    n = 0
    for s in range(m):
        nodes[n] = a_num[s]
        if sizes[s] == 3:
            nodes[n + 1] = mid[s]
        nodes[n + sizes[s] - 1] = b_num[s]
        n += sizes[s]
    return nodes, sizes


@njit(cache=True)
def replace_segments_kernel(cat, starts, ends, coords, blocked, depth, shape, strides, rng,
                            chunk, levels, move_ok, pow3, check_moves, proto, margin,
                            direct_share, corner_share):
    """`planning.operators._replace_segments`'s draws and interpolation for the paths
    cat[starts[k]:ends[k]], in the order the array formulation drew them (`_segment_draws`),
    then `free_around_kernel` for the blocked intermediate cells (the corner, `_corner`, or
    the box cell) and `interpolate_kernel` for all. Returns those paths' indices (the paths
    of at least three nodes), the segments path[:i], piece, path[j + 1:] of each (the pieces
    numbered after cat), the pieces joined, their ends, and which interpolations succeeded
    and which break the clearance table."""
    live = np.flatnonzero(ends - starts >= 3)
    m = len(live)
    seg_lo = np.zeros((m, 3), dtype=np.int64)
    seg_hi = np.zeros((m, 3), dtype=np.int64)
    if m == 0:
        return (live, seg_lo, seg_hi, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
                np.zeros(0, dtype=np.bool_), np.zeros(0, dtype=np.bool_))
    i, j, a_num, b_num, kind, from_a, boxed = _segment_draws(cat, starts, ends, live, coords,
                                                             shape, rng, margin)
    mid = np.empty(m, dtype=np.int64)
    hit = np.zeros(m, dtype=np.bool_)
    for s in range(m):
        if direct_share <= kind[s] < direct_share + corner_share:
            mid[s] = _corner(coords, a_num[s], b_num[s], from_a[s], strides)
        else:
            mid[s] = _number(boxed[s], strides)
        hit[s] = blocked[mid[s]] and kind[s] >= direct_share
    h = np.flatnonzero(hit)
    if len(h):
        rep = free_around_kernel(mid[h], coords[a_num[h]], coords[b_num[h]],
                                 np.full(len(h), -1, dtype=np.int64), coords, blocked, depth,
                                 shape, strides, rng, chunk)
        for t in range(len(h)):
            mid[h[t]] = rep[t] if rep[t] >= 0 else a_num[h[t]]
    nodes, sizes = _mutation_seeds(a_num, b_num, mid, kind, direct_share)
    pieces, piece_ends, alive, bad = interpolate_kernel(
        nodes, sizes, np.full(1, -1.0), coords, blocked, depth, shape, strides, levels, rng,
        chunk, move_ok, pow3, check_moves, proto)
    for s in range(m):
        first = starts[live[s]]
        seg_lo[s, 0], seg_hi[s, 0] = first, first + i[s]
        seg_lo[s, 1] = len(cat) + (piece_ends[s - 1] if s > 0 else 0)
        seg_hi[s, 1] = len(cat) + piece_ends[s]
        seg_lo[s, 2], seg_hi[s, 2] = first + j[s] + 1, ends[live[s]]
    return live, seg_lo, seg_hi, pieces, piece_ends, alive, bad


@njit(cache=True)
def draw_pairs(order, bounds, pc, rng):
    """`planning.selection.random_pairs` of each group order[bounds[g]:bounds[g + 1]] (one
    ``rng.permutation``), each pair kept when one ``rng.random()`` < pc (the group's pairs in
    turn): the kept pairs' first and second members."""
    first = np.empty(len(order) // 2 + 1, dtype=np.int64)
    second = np.empty(len(order) // 2 + 1, dtype=np.int64)
    n = 0
    for g in range(len(bounds) - 1):
        perm = rng.permutation(order[bounds[g]:bounds[g + 1]])
        for t in range(len(perm) // 2):
            if rng.random() < pc:
                first[n] = perm[2 * t]
                second[n] = perm[2 * t + 1]
                n += 1
    return first[:n], second[:n]


@njit(cache=True)
def cross_kernel(cat, starts, ends, first, second, both, rng, scratch, cut):
    """Per pair (first[k], second[k]) of the joined paths: their common cells
    (`pair_common_kernel`); where there are some, one drawn by ``rng.integers(count)`` (pairs
    in order) and the child first[:ia] + second[ib:] (and, when `both`, second[:ib] +
    first[ia:] after it) spliced and loop-cut (`_splice`; the children of valid paths are
    valid). Returns the children joined, their ends, which are valid (all), and which
    pairs had a common cell. The paths must be valid (`valid_kernel`), as a population is."""
    ia, ib, offs = pair_common_kernel(cat, ends, first, second, scratch)
    count = len(first)
    has = np.zeros(count, dtype=np.bool_)
    per = 2 if both else 1
    seg_lo = np.empty((per * count, 2), dtype=np.int64)
    seg_hi = np.empty((per * count, 2), dtype=np.int64)
    n = 0
    lo = 0
    for k in range(count):
        hits = offs[k] - lo
        if hits > 0:
            has[k] = True
            at = lo + rng.integers(0, hits)
            x, y = first[k], second[k]
            seg_lo[n, 0], seg_hi[n, 0] = starts[x], starts[x] + ia[at]
            seg_lo[n, 1], seg_hi[n, 1] = starts[y] + ib[at], ends[y]
            n += 1
            if both:
                seg_lo[n, 0], seg_hi[n, 0] = starts[y], starts[y] + ib[at]
                seg_lo[n, 1], seg_hi[n, 1] = starts[x] + ia[at], ends[x]
                n += 1
        lo = offs[k]
    # every move of a child is a move of one of its valid parents (at the common cell too), and
    # loop removal keeps only moves of the path it cuts: the children are valid unchecked
    out, out_ends = _splice(cat, seg_lo[:n], seg_hi[:n], cut, scratch)
    return out, out_ends, np.ones(n, dtype=np.bool_), has


# --- the flow repair's random re-routing (Algorithm 2) -----------------------------------------
@njit(cache=True)
def _stretch(cat, start, stop, coords, pow3, flow_bad, strong, run_gap):
    """`planning.flowrepair._stretch` of the path cat[start:stop]: node indices (a, b) around
    its first run of flow-infeasible segments (runs at most `run_gap` feasible segments apart
    joined), moved out of the strong cells; (-1, 0) when it has none."""
    s0 = -1
    s1 = -1
    for i in range(start, stop - 1):
        if flow_bad[cat[i], _step_code(coords, cat[i], cat[i + 1], pow3)]:
            if s0 < 0:
                s0 = s1 = i - start
            elif i - start > s1 + run_gap:
                break
            else:
                s1 = i - start
    a, b = s0, s1 + 1
    while a > 0 and strong[cat[start + a]]:
        a -= 1
    while b < stop - start - 1 and strong[cat[start + b]]:
        b += 1
    return a, b


@njit(cache=True)
def _box_cells(ca, cb, coords, fblocked, fdepth, fhi, fstrides, rng, chunk, attempts,
               margin_hi):
    """`attempts` cells around the stretch ca → cb: the margins ``rng.integers(1, margin_hi,
    attempts)``, then per attempt one cell of the box grown by its margin (one
    ``rng.integers(lo, hi + 1)`` per axis), then a free cell around each blocked one
    (`free_around_kernel`; -1: none)."""
    ndim = coords.shape[1]
    margin = rng.integers(1, margin_hi, attempts)
    cells = np.empty(attempts, dtype=np.int64)
    n_hit = 0
    for t in range(attempts):
        cell = 0
        for ax in range(ndim):
            lo = max(min(coords[ca, ax], coords[cb, ax]) - margin[t], 1)
            hi = min(max(coords[ca, ax], coords[cb, ax]) + margin[t], fhi[ax])
            cell += (rng.integers(lo, hi + 1) - 1) * fstrides[ax]
        cells[t] = cell
        n_hit += fblocked[cell]
    if n_hit:
        hit = np.empty(n_hit, dtype=np.int64)
        p = np.empty((n_hit, ndim), dtype=np.int64)
        q = np.empty((n_hit, ndim), dtype=np.int64)
        h = 0
        for t in range(attempts):
            if fblocked[cells[t]]:
                hit[h] = t
                for ax in range(ndim):
                    p[h, ax], q[h, ax] = coords[ca, ax], coords[cb, ax]
                h += 1
        rep = free_around_kernel(cells[hit], p, q, np.full(n_hit, -1, dtype=np.int64), coords,
                                 fblocked, fdepth, fhi, fstrides, rng, chunk)
        for h in range(n_hit):
            cells[hit[h]] = rep[h]
    return cells


@njit(cache=True)
def reroute_seeds_kernel(cat, ends, coords, pow3, flow_bad, strong, fblocked, fdepth, fhi,
                         fstrides, rng, chunk, attempts, margin_hi, run_gap):
    """`planning.flowrepair._reroute_random`'s draws for many paths (nodes cat[ends[k-1]:
    ends[k]], each with an infeasible segment): per path its stretch (a, b) (`_stretch`),
    skipped when an end is blocked on the flow grid (``fblocked`` ...), else `attempts` cells
    of boxes around it (`_box_cells`). Returns the seeds (path[a], cell, path[b]) of the cells
    found and not an end, joined, with each seed's path, a and b."""
    count = len(ends)
    seeds = np.empty(3 * count * attempts, dtype=np.int64)
    who = np.empty(count * attempts, dtype=np.int64)
    at_a = np.empty(count * attempts, dtype=np.int64)
    at_b = np.empty(count * attempts, dtype=np.int64)
    n = 0
    start = _INT0
    for k in range(count):
        stop = ends[k]
        a, b = _stretch(cat, start, stop, coords, pow3, flow_bad, strong, run_gap)
        ca, cb = cat[start + a], cat[start + b]
        if not (fblocked[ca] or fblocked[cb]):
            cells = _box_cells(ca, cb, coords, fblocked, fdepth, fhi, fstrides, rng, chunk,
                               attempts, margin_hi)
            for cell in cells:
                if cell >= 0 and cell != ca and cell != cb:
                    seeds[3 * n], seeds[3 * n + 1], seeds[3 * n + 2] = ca, cell, cb
                    who[n], at_a[n], at_b[n] = k, a, b
                    n += 1
        start = stop
    return seeds[:3 * n], who[:n], at_a[:n], at_b[:n]
