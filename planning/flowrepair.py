"""Algorithm 2's replanning (section 3.2): paths that break the flow rule re-routed.

A GA step like the operators of `planning.operators` (same contract, `planning.evolution`):
the stretch around a path's first run of infeasible segments (Eqs. 12-13) is replaced by
interpolation through weak-current cells, and, for the best few, by the shortest
rule-abiding detour on the flow graph (`planning.gridgraph`).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import dijkstra

from pierpath.ground.lazy import lazy_module
from planning import gridgraph
from planning import paths as paths_module
from planning.operators import finish_many, path_terms, splice, splice_many
from planning.paths import interpolate_chunks, joined

#: the compiled kernels (numba), loaded at the first repair
kernels = lazy_module("planning.kernels")

#: rounds of the flow repair's random re-routing before the exact detour
REPAIR_ROUNDS = 3
#: a gap of at most this many feasible segments joins two infeasible runs into one stretch
RUN_GAP = 3
#: the random re-routing box grows by 1 .. MARGIN_BASE + (longest side) // MARGIN_DIVISOR
#: cells around the stretch (wider detours on larger grids)
MARGIN_BASE = 2
MARGIN_DIVISOR = 4


def _bad_segments(path, problem) -> np.ndarray:
    """Indices of the path's flow-rule infeasible segments (Eqs. 12-13)."""
    grid = problem.grid
    code = grid.code(np.diff(grid.coords[path], axis=0))
    return np.flatnonzero(problem.flow_bad[path[:-1], code])


def _stretch(path, problem) -> tuple[int, int]:
    """Node indices (a, b) around the path's first run of infeasible segments, out of strong
    cells (compiled: `planning.kernels._stretch`, the rule the random re-routing uses)."""
    path = np.array(path, dtype=np.int64)
    a, b = kernels._stretch(path, 0, len(path), problem.grid.coords, problem.grid.pow3,
                            problem.flow_bad, problem.strong_cells, RUN_GAP)
    return int(a), int(b)


def _reroute_exact(path, a, b, problem):
    """Shortest rule-abiding connection of nodes a→b on the flow graph (scipy csgraph)."""
    src, dst = int(path[a]), int(path[b])
    _, pred = dijkstra(problem.flow_graph(), directed=True, indices=src,
                       return_predecessors=True)
    cells = gridgraph.walk(pred, src, dst)
    if cells is None:
        return None
    return splice(path[:a], cells, path[b + 1:])


def _reroute_random(paths, current, problem, params, rng) -> tuple[list, list]:
    """One round of random re-routing for many paths: the stretch around each path's first
    infeasible run is replaced by interpolation (strong cells treated as blocked) through a
    random cell of a box around it, ``params.bridge_attempts`` draws per path (compiled:
    `planning.kernels.reroute_seeds_kernel`); per path the draw with the fewest infeasible
    segments, then the shortest, if it has fewer than the path, else None
    (`best_children`; `current`: the paths' own numbers of infeasible segments); with its
    number of infeasible segments."""
    fgrid = problem.flow_grid
    cat, ends = joined(paths)
    cells, who, at_a, at_b = kernels.reroute_seeds_kernel(
        cat, ends, problem.grid.coords, problem.grid.pow3, problem.flow_bad,
        problem.strong_cells, fgrid.blocked, fgrid.depth, fgrid.hi, fgrid.strides, rng,
        paths_module._AROUND_CHUNK, int(params.bridge_attempts),
        MARGIN_BASE + max(fgrid.shape) // MARGIN_DIVISOR, RUN_GAP)
    owners = who.tolist()
    if not owners:
        return [None] * len(paths), [None] * len(paths)
    cands = _candidates(cat, ends, cells, who, at_a, at_b, problem, rng)
    return best_children(paths, current, owners, cands, problem)


def best_children(paths, current, owners, cands, problem) -> tuple[list, list]:
    """Per path: of the candidates `cands` (None: failed) whose owner (index into `paths`)
    it is, the one with the fewest infeasible segments, then the shortest, if it has fewer
    infeasible segments than the path has (`current`) (else None); with that number."""
    out, counts = [None] * len(paths), [None] * len(paths)
    good = [(k, c) for k, c in zip(owners, cands, strict=True) if c is not None]
    if not good:
        return out, counts
    length, _, bad = path_terms([c for _, c in good], problem, smooth=False, flow=True)
    best = {}
    for (k, child), nb, d in zip(good, bad.tolist(), length.tolist(), strict=True):
        if k not in best or (nb, d) < best[k][:2]:
            best[k] = (nb, d, child)
    for k, (nb, _, child) in best.items():
        if nb < current[k]:
            out[k], counts[k] = child, nb
    return out, counts


def _candidates(cat, ends, cells, who, at_a, at_b, problem, rng) -> list:
    """The re-routed paths of `_reroute_random`: each seed (path[a], cell, path[b]) of the
    joined paths cat (ends) interpolated on the flow grid, its piece between path[:a] and
    path[b + 1:], spliced, loop-cut and checked in one kernel call (`splice_many`); None
    where the interpolation or the check fails."""
    fgrid = problem.flow_grid
    count = len(who)
    src, offset = [cat], len(cat)
    seg_lo = np.zeros((count, 3), dtype=np.int64)
    seg_hi = np.zeros((count, 3), dtype=np.int64)
    live = np.zeros(count, dtype=bool)
    first = 0
    for pieces, piece_ends, alive, squeezed in interpolate_chunks(
            cells, np.full(count, 3, dtype=np.int64), fgrid, rng):
        src.append(pieces)
        lo = piece_ends - np.diff(piece_ends, prepend=0)
        seg_lo[first:first + len(piece_ends), 1] = offset + lo
        seg_hi[first:first + len(piece_ends), 1] = offset + piece_ends
        live[first:first + len(piece_ends)] = alive
        offset += len(pieces)
        for s in np.flatnonzero(alive & squeezed).tolist():
            fixed = fgrid.unsqueeze(pieces[lo[s]:piece_ends[s]])
            if fixed is None:
                live[first + s] = False
                continue
            src.append(fixed)
            seg_lo[first + s, 1], seg_hi[first + s, 1] = offset, offset + len(fixed)
            offset += len(fixed)
        first += len(piece_ends)
    path_start = ends - np.diff(ends, prepend=0)
    seg_lo[:, 0], seg_hi[:, 0] = path_start[who], path_start[who] + at_a
    seg_lo[:, 2], seg_hi[:, 2] = path_start[who] + at_b + 1, ends[who]
    kept = np.flatnonzero(live)
    out = [None] * count
    if len(kept):
        children = splice_many(np.concatenate(src), seg_lo[kept], seg_hi[kept], problem)
        for m, child in zip(kept.tolist(), children, strict=True):
            out[m] = child
    return out


def _repair_many(paths, counts, problem, params, rng, exact_left: int):
    """Algorithm 2's replanning for many paths (best first): up to `REPAIR_ROUNDS` rounds of
    random re-routing through weak-current cells (`_reroute_random`); a path still infeasible
    then gets, while ``exact_left`` lasts, the shortest rule-abiding detour on the flow graph
    (the whole path re-planned that way when its stretch cannot be). Each result has fewer
    infeasible segments than its input (`counts` of them), or it is the input unchanged."""
    out, current = list(paths), list(counts)
    used = [False] * len(paths)
    pending = list(range(len(paths)))
    for _ in range(REPAIR_ROUNDS):
        if not pending:
            break
        done, found = _reroute_random([out[k] for k in pending],
                                      [current[k] for k in pending], problem, params, rng)
        for k, child, nb in zip(pending, done, found, strict=True):
            if child is not None:
                out[k], current[k] = child, nb
        pending = [k for k, c, nb in zip(pending, done, found, strict=True)
                   if c is not None and nb > 0]
    for k in range(len(paths)):
        if exact_left <= 0:
            break
        path = out[k]
        bad = _bad_segments(path, problem)
        if not len(bad):
            continue
        used[k] = True
        exact_left -= 1
        while len(bad):
            a, b = _stretch(path, problem)
            child = _reroute_exact(path, a, b, problem)
            if child is None:
                child = _reroute_exact(path, 0, len(path) - 1, problem)
            child = None if child is None else finish_many([child], problem)[0]
            if child is None:
                break
            child_bad = _bad_segments(child, problem)
            if len(child_bad) >= len(bad):
                break
            path, bad = child, child_bad
        out[k] = path
    return out, used


def replan_flow(population, costs, problem, params, rng):
    """Algorithm 2: every path with infeasible segments is repaired (`_repair_many`); the
    exact-detour fallback is spent on at most ``params.exact_repairs`` paths per iteration,
    the best-ranked first."""
    if not problem.flow_aware:
        return population
    bad = path_terms(population, problem, smooth=False, flow=True)[2]
    order = [k for k in np.argsort(costs, kind="stable").tolist() if bad[k] > 0]
    if not order:
        return population
    repaired, _ = _repair_many([population[k] for k in order], [bad[k] for k in order],
                               problem, params, rng,
                               int(params.exact_repairs))
    out = list(population)
    for k, path in zip(order, repaired, strict=True):
        out[k] = path
    return out
