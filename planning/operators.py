"""The GA operators of the paper (section 3.1, Algorithm 1; section 3.2, Algorithm 2).

Every operator is a plain function ``(population, costs, problem, params, rng) -> population``
(see `planning.evolution` for the loop's contract) and returns valid paths only: continuous
(Eq. 2), in bounds, obstacle-free, loop-free, from ``problem.start`` to ``problem.goal``. A
candidate that fails any of these is dropped and its parent kept.

``problem`` is a `planning.algorithms.PathProblem`; the operators use its ``gridmap``,
``start``, ``goal``, ``blocked`` (obstacles and cells unreachable from the start),
``layers`` (candidate cells per initialization layer) and, for the flow rule, ``vmax``,
``threshold_deg``, ``flow_aware``, ``strong`` and ``flow_graph``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse.csgraph import dijkstra

from planning.costs import node_angles, segment_lengths, smoothness_cost_of_angles
from planning.flowrule import infeasible_segments
from planning.paths import as_path, connect, is_continuous, nearest_free, remove_loops, splice

#: attempts to build one initial individual before giving up on it
INIT_ATTEMPTS = 20
#: draws of a layer's random cell before the individual is restarted
LAYER_ATTEMPTS = 3
#: the mutation's intermediate cell is drawn from the two nodes' bounding box grown by this
MUTATION_MARGIN = 2
#: share of mutations that join the two chosen nodes directly (no intermediate cell)
DIRECT_SHARE = 0.4
#: share of the other mutations whose intermediate cell is a two-run turn (`_octile_corner`)
CORNER_SHARE = 0.5


# --- helpers ----------------------------------------------------------------------------------
def _tuple(node) -> tuple:
    return tuple(int(c) for c in node)


def _ok(path: np.ndarray, problem) -> bool:
    """Cheap validity check of a path built from valid pieces (continuity and blocked cells)."""
    if len(path) < 2 or not is_continuous(path):
        return False
    return not bool(np.any(problem.blocked[tuple(path[:, a] - 1 for a in range(path.shape[1]))]))


def _finish(nodes, problem) -> np.ndarray | None:
    """Loop removal and validation of a candidate path; None when it is not valid."""
    path = remove_loops(as_path(nodes) if not isinstance(nodes, np.ndarray) else nodes,
                        problem.gridmap)
    return path if _ok(path, problem) else None


def _common_nodes(a: np.ndarray, b: np.ndarray, problem):
    """Indices (ia, ib) of the cells two loop-free paths share, start and goal excluded."""
    na = problem.gridmap.number(a[1:-1])
    nb = problem.gridmap.number(b[1:-1])
    _, ia, ib = np.intersect1d(na, nb, assume_unique=True, return_indices=True)
    return ia + 1, ib + 1


def roulette(weights: np.ndarray, rng: np.random.Generator, size=None):
    """Roulette wheel (Eq. 9): indices drawn with probability proportional to `weights`."""
    weights = np.asarray(weights, dtype=float)
    total = weights.sum()
    cumulative = np.cumsum(weights) / total
    draws = rng.random(size)
    return np.minimum(np.searchsorted(cumulative, draws, side="right"), len(weights) - 1)


def fitness_from_costs(costs: np.ndarray) -> np.ndarray:
    """Positive fitness for the roulette: 1/E (lower cost, higher fitness)."""
    costs = np.asarray(costs, dtype=float)
    return 1.0 / np.maximum(costs, 1e-12)


# --- initialization (section 3.1) -------------------------------------------------------------
def _random_path(problem, rng) -> np.ndarray | None:
    """One random layer-by-layer path: a random free cell per layer, each joined to the
    previous node by Eq. 3 interpolation; a layer whose cell cannot be joined is redrawn up to
    `LAYER_ATTEMPTS` times, then joined by `_graph_connect`."""
    nodes = [problem.start]
    targets = list(problem.layers) + [None]
    for cells in targets:
        for _ in range(LAYER_ATTEMPTS if cells is not None else 1):
            q = problem.goal if cells is None else _tuple(cells[rng.integers(len(cells))])
            piece = connect(nodes[-1], q, problem.blocked, rng)
            if piece is not None:
                break
        else:
            piece = _graph_connect(nodes[-1], q, problem)
            if piece is None:
                return None
        nodes.extend(piece[1:])
    return _finish(nodes, problem)


def _graph_connect(a: tuple, b: tuple, problem) -> list | None:
    """Fallback of the initialization when interpolation keeps failing (deep concave
    obstacles): the shortest grid-graph connection a→b (scipy csgraph Dijkstra)."""
    gm = problem.gridmap
    src, dst = int(gm.number(a)), int(gm.number(b))
    _, pred = dijkstra(problem.grid_graph, directed=True, indices=src,
                       return_predecessors=True)
    if pred[dst] < 0:
        return None
    cells = [dst]
    while cells[-1] != src:
        cells.append(int(pred[cells[-1]]))
    return [_tuple(c) for c in gm.coords(np.array(cells[::-1]))]


def initialize_paths(problem, params, rng) -> list:
    """Section 3.1's initialization: one random free cell per layer between the start's and the
    goal's layer (in order), mean-value interpolation (Eqs. 2-3), loop removal.

    An individual that cannot be connected is retried (`INIT_ATTEMPTS` times). Returns [] when
    the goal cannot be reached from the start at all, or when no individual could be built.
    """
    if not problem.goal_reachable:
        return []
    population = []
    for _ in range(int(params.population)):
        for _attempt in range(INIT_ATTEMPTS):
            path = _random_path(problem, rng)
            if path is not None:
                population.append(path)
                break
    return population


# --- evaluation (Eqs. 5-7) --------------------------------------------------------------------
def path_terms(paths, problem, smooth: bool = True, flow: bool = False):
    """Per path: D (Eq. 6, cells), S (Eq. 7) and the number of flow-rule infeasible segments.

    Vectorized over the whole population: the paths are concatenated and the terms that
    straddle two paths are masked out.
    """
    count = len(paths)
    sizes = np.fromiter((len(p) for p in paths), dtype=np.int64, count=count)
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    ends = starts + sizes
    cat = np.concatenate(paths, axis=0)
    seg = segment_lengths(cat)
    seg[ends[:-1] - 1] = 0.0
    length = np.add.reduceat(seg, starts) if len(seg) else np.zeros(count)
    smoothness = np.zeros(count)
    if smooth and len(cat) >= 3:
        with np.errstate(invalid="ignore", divide="ignore"):
            node_cost = np.zeros(len(cat))
            node_cost[1:-1] = smoothness_cost_of_angles(node_angles(cat))
        node_cost[starts] = 0.0
        node_cost[ends - 1] = 0.0
        smoothness = np.add.reduceat(node_cost, starts)
    bad = np.zeros(count, dtype=np.int64)
    if flow and problem.flow_aware:
        idx = infeasible_segments(problem.gridmap, cat, problem.vmax, problem.threshold_deg)
        owner = np.repeat(np.arange(count), sizes)
        junction = np.zeros(len(cat), dtype=bool)
        junction[ends - 1] = True
        idx = idx[~junction[idx]]
        bad = np.bincount(owner[idx], minlength=count)
    return length, smoothness, bad


def path_costs(paths, problem, weights, flow_penalty: float = 0.0) -> np.ndarray:
    """E = ω1·D + ω2·S (Eq. 5) per path, plus `flow_penalty` per infeasible segment (Eq. 12-13)
    when the problem is flow-aware and the penalty is positive."""
    w1, w2 = weights
    flow = flow_penalty > 0 and problem.flow_aware
    length, smooth, bad = path_terms(paths, problem, smooth=w2 != 0, flow=flow)
    return w1 * length + w2 * smooth + flow_penalty * bad


# --- migration (Eqs. 4 and 8) -----------------------------------------------------------------
def migration_rates(costs: np.ndarray, params):
    """Eq. 4: λ_i = I(1 − S_i/S_max), μ_i = E·S_i/S_max with species counts S_i by rank
    (the best path has S = S_max = N, the worst S = 1)."""
    n = len(costs)
    rank = np.empty(n, dtype=np.int64)
    rank[np.argsort(costs, kind="stable")] = np.arange(n)
    species = n - rank
    immigration = params.migration_I * (1.0 - species / n)
    emigration = params.migration_E * species / n
    return immigration, emigration


def change_path(immigrant: np.ndarray, emigrant: np.ndarray, problem, params, rng):
    """T(·) of Eq. 8: the immigrant learns the emigrant's later part.

    With a common node (start and goal excluded) the emigrant's segment after a random common
    node is grafted onto the immigrant; without one, a random front segment of the immigrant is
    bridged by interpolation to a random node of the emigrant (``params.bridge_attempts``
    tries), keeping the emigrant's rest. Loops are removed; None when no valid path results.
    """
    ia, ib = _common_nodes(immigrant, emigrant, problem)
    if len(ia):
        k = rng.integers(len(ia))
        return _finish(splice(immigrant[:ia[k]], emigrant[ib[k]:]), problem)
    for _ in range(int(params.bridge_attempts)):
        i = int(rng.integers(0, len(immigrant) - 1))
        j = int(rng.integers(1, len(emigrant)))
        piece = connect(_tuple(immigrant[i]), _tuple(emigrant[j]), problem.blocked, rng)
        if piece is None:
            continue
        child = _finish(splice(immigrant[:i], piece, emigrant[j + 1:]), problem)
        if child is not None:
            return child
    return None


def migrate(population, costs, problem, params, rng):
    """Migration (Eq. 8): path k immigrates with probability λ_k; its emigrant is chosen by
    roulette on μ (Eq. 4) among the other paths."""
    n = len(population)
    if n < 2:
        return population
    immigration, emigration = migration_rates(costs, params)
    out = list(population)
    for k in np.flatnonzero(rng.random(n) < immigration):
        weights = emigration.copy()
        weights[k] = 0.0
        if weights.sum() <= 0:
            continue
        j = int(roulette(weights, rng))
        child = change_path(population[k], population[j], problem, params, rng)
        if child is not None:
            out[k] = child
    return out


# --- selection (Eq. 9) ------------------------------------------------------------------------
def select_roulette(population, costs, problem, params, rng):
    """Roulette-wheel selection (Eq. 9) on the fitness 1/E, as many draws as paths."""
    picks = roulette(fitness_from_costs(costs), rng, size=len(population))
    return [population[i] for i in picks]


# --- crossover (Eq. 10) -----------------------------------------------------------------------
def _cross_common(a, b, problem, rng):
    """Exchange the tails of two paths at a random common node; None when they share none."""
    ia, ib = _common_nodes(a, b, problem)
    if not len(ia):
        return None
    k = rng.integers(len(ia))
    c1 = _finish(splice(a[:ia[k]], b[ib[k]:]), problem)
    c2 = _finish(splice(b[:ib[k]], a[ia[k]:]), problem)
    return (c1 if c1 is not None else a), (c2 if c2 is not None else b)


def _join_segments(front, back, problem, params, rng):
    """Front segment of one path + back segment of the other joined by interpolation."""
    for _ in range(int(params.crossover_attempts)):
        i = int(rng.integers(0, len(front) - 1))
        j = int(rng.integers(1, len(back)))
        piece = connect(_tuple(front[i]), _tuple(back[j]), problem.blocked, rng)
        if piece is None:
            continue
        child = _finish(splice(front[:i], piece, back[j + 1:]), problem)
        if child is not None:
            return child
    return None


def _pairs(indices, rng):
    order = rng.permutation(indices)
    return [(int(order[i]), int(order[i + 1])) for i in range(0, len(order) - 1, 2)]


def crossover_common(population, costs, problem, params, rng):
    """Conventional crossover: pairs from the whole population; with probability Pc the tails
    are exchanged at a random common node (start and goal excluded); no common node, no cross."""
    out = list(population)
    for i, j in _pairs(np.arange(len(population)), rng):
        if rng.random() >= params.pc:
            continue
        children = _cross_common(population[i], population[j], problem, rng)
        if children is not None:
            out[i], out[j] = children
    return out


def crossover_segmented(population, costs, problem, params, rng):
    """GAM's segmented crossover (Eq. 10): rank by cost, split into good/medium/poor thirds,
    pair within a group; with probability Pc cross at a random common node, or, without one,
    join a front segment of one parent to a back segment of the other by interpolation (up to
    ``params.crossover_attempts`` tries, else the parents are kept)."""
    out = list(population)
    order = np.argsort(costs, kind="stable")
    for group in np.array_split(order, 3):
        for i, j in _pairs(group, rng):
            if rng.random() >= params.pc:
                continue
            a, b = population[i], population[j]
            children = _cross_common(a, b, problem, rng)
            if children is None:
                c1 = _join_segments(a, b, problem, params, rng)
                c2 = _join_segments(b, a, problem, params, rng)
                children = (c1 if c1 is not None else a, c2 if c2 is not None else b)
            out[i], out[j] = children
    return out


# --- mutation (Eq. 11) ------------------------------------------------------------------------
def _octile_corner(a: tuple, b: tuple, rng) -> tuple:
    """A cell where a straight diagonal run from one node meets a straighter run to the other
    (the turn of a two-run path a→b): k diagonal steps from a (or back from b), k one of the
    distinct nonzero |Δ| components."""
    delta = np.subtract(b, a)
    sizes = np.unique(np.abs(delta[delta != 0]))
    k = int(sizes[rng.integers(len(sizes))])
    run = np.sign(delta) * np.minimum(np.abs(delta), k)
    corner = np.add(a, run) if rng.random() < 0.5 else np.subtract(b, run)
    return _tuple(corner)


def replace_segment(path: np.ndarray, problem, rng) -> np.ndarray | None:
    """M_slice of Eq. 11: replace the stretch between two random nodes by a new random
    connection: with probability `DIRECT_SHARE` the two nodes are joined directly by Eq. 3
    interpolation, otherwise through an intermediate cell: with probability `CORNER_SHARE`
    the turn of a two-run path between them (`_octile_corner`), else a random free cell of
    their bounding box (grown by `MUTATION_MARGIN` cells)."""
    n = len(path)
    if n < 3:
        return None
    i = int(rng.integers(0, n - 2))
    j = int(rng.integers(i + 2, n))
    a, b = _tuple(path[i]), _tuple(path[j])
    if rng.random() < DIRECT_SHARE:
        piece = connect(a, b, problem.blocked, rng)
        if piece is None:
            return None
        return _finish(splice(path[:i], piece, path[j + 1:]), problem)
    if rng.random() < CORNER_SHARE:
        m = _octile_corner(a, b, rng)
    else:
        shape = np.array(problem.blocked.shape)
        lo = np.maximum(np.minimum(a, b) - MUTATION_MARGIN, 1)
        hi = np.minimum(np.maximum(a, b) + MUTATION_MARGIN, shape)
        m = _tuple(rng.integers(lo, hi + 1))
    if problem.blocked[tuple(c - 1 for c in m)]:
        m = nearest_free(m, problem.blocked, rng)
        if m is None:
            return None
    if m == a or m == b:
        return None
    first = connect(a, m, problem.blocked, rng)
    if first is None:
        return None
    second = connect(m, b, problem.blocked, rng)
    if second is None:
        return None
    return _finish(splice(path[:i], first, second[1:], path[j + 1:]), problem)


def _mutate_with(population, costs, problem, rng, probabilities):
    out = list(population)
    for k in np.flatnonzero(rng.random(len(population)) < probabilities):
        child = replace_segment(population[k], problem, rng)
        if child is not None:
            out[k] = child
    return out


def _mutable(costs):
    """Rank order and the mask of paths outside the top ceil(N/5) (Eq. 11's exemption)."""
    n = len(costs)
    order = np.argsort(costs, kind="stable")
    mutable = np.ones(n, dtype=bool)
    mutable[order[:math.ceil(n / 5)]] = False
    return order, mutable


def mutate(population, costs, problem, params, rng):
    """Mutation (Eq. 11): the top 1/5 by cost is exempt; every other path undergoes
    path-segment replacement with probability Pm."""
    _, mutable = _mutable(costs)
    return _mutate_with(population, costs, problem, rng, np.where(mutable, params.pm, 0.0))


def mutate_adaptive(population, costs, problem, params, rng):
    """GAM's adaptive mutation: Eq. 11 with a per-path rate that grows with the path's rank,
    Pm_i = Pm·(1 + r_i) for r_i from 0 (just outside the exempt top fifth) to 1 (the worst),
    doubled (capped at 1) when the population has converged (median cost within 1% of the
    best), so a stagnating population explores more."""
    n = len(costs)
    order, mutable = _mutable(costs)
    rank = np.empty(n)
    rank[order] = np.arange(n)
    first = math.ceil(n / 5)
    spread = max(n - 1 - first, 1)
    scale = 1.0 + np.clip((rank - first) / spread, 0.0, 1.0)
    best = float(np.min(costs))
    if np.median(costs) <= best + 0.01 * abs(best):
        scale *= 2.0
    probabilities = np.where(mutable, np.minimum(params.pm * scale, 1.0), 0.0)
    return _mutate_with(population, costs, problem, rng, probabilities)


# --- loop removal -----------------------------------------------------------------------------
def remove_all_loops(population, costs, problem, params, rng):
    """remove-loops: cut the cycle wherever a cell repeats in a path."""
    return [remove_loops(p, problem.gridmap) for p in population]


# --- flow-aware replanning (section 3.2, Algorithm 2) -----------------------------------------
def _bad_segments(path, problem) -> np.ndarray:
    return infeasible_segments(problem.gridmap, path, problem.vmax, problem.threshold_deg)


def _stretch(path, bad, problem):
    """Node indices (a, b) around the first run of infeasible segments, out of strong cells."""
    strong = problem.strong
    s0 = int(bad[0])
    s1 = s0
    for s in bad[1:]:
        if s > s1 + 3:
            break
        s1 = int(s)
    a, b = s0, s1 + 1
    while a > 0 and strong[tuple(path[a] - 1)]:
        a -= 1
    while b < len(path) - 1 and strong[tuple(path[b] - 1)]:
        b += 1
    return a, b


def _reroute_exact(path, a, b, problem):
    """Shortest rule-abiding connection of nodes a→b on the flow graph (scipy csgraph)."""
    gm = problem.gridmap
    src = int(gm.number(path[a]))
    dst = int(gm.number(path[b]))
    _, pred = dijkstra(problem.flow_graph, directed=True, indices=src,
                       return_predecessors=True)
    if pred[dst] < 0:
        return None
    cells = [dst]
    while cells[-1] != src:
        cells.append(int(pred[cells[-1]]))
    piece = gm.coords(np.array(cells[::-1]))
    return splice(path[:a], piece, path[b + 1:])


def repair_flow(path, problem, params, rng, exact: bool = True):
    """Re-route the stretch around a path's infeasible segments through cells where the flow
    rule holds (Algorithm 2's replanning). First by interpolation through random weak-current
    cells (strong cells treated as blocked); else, if `exact`, by the shortest rule-abiding
    detour on the flow graph (the whole path is re-planned that way when the stretch cannot
    be). Returns (path, used_exact): the repaired path has fewer infeasible segments, or it is
    the input unchanged."""
    bad = _bad_segments(path, problem)
    if not len(bad):
        return path, False
    blocked = problem.blocked | problem.strong
    shape = np.array(blocked.shape)
    for _ in range(int(params.bridge_attempts)):
        a, b = _stretch(path, bad, problem)
        margin = int(rng.integers(1, 2 + max(shape) // 4))
        lo = np.maximum(np.minimum(path[a], path[b]) - margin, 1)
        hi = np.minimum(np.maximum(path[a], path[b]) + margin, shape)
        m = _tuple(rng.integers(lo, hi + 1))
        if blocked[tuple(c - 1 for c in m)]:
            m = nearest_free(m, blocked, rng)
            if m is None:
                continue
        first = connect(_tuple(path[a]), m, blocked, rng)
        second = connect(m, _tuple(path[b]), blocked, rng) if first is not None else None
        if second is None:
            continue
        child = _finish(splice(path[:a], first, second[1:], path[b + 1:]), problem)
        if child is None:
            continue
        child_bad = _bad_segments(child, problem)
        if len(child_bad) < len(bad):
            path, bad = child, child_bad
            if not len(bad):
                return path, False
    if not exact:
        return path, False
    while len(bad):
        a, b = _stretch(path, bad, problem)
        child = _reroute_exact(path, a, b, problem)
        if child is None:
            child = _reroute_exact(path, 0, len(path) - 1, problem)
        child = None if child is None else _finish(child, problem)
        if child is None:
            break
        child_bad = _bad_segments(child, problem)
        if len(child_bad) >= len(bad):
            break
        path, bad = child, child_bad
    return path, True


def replan_flow(population, costs, problem, params, rng):
    """Algorithm 2: every path with infeasible segments is repaired by `repair_flow`; the
    exact-detour fallback is spent on at most ``params.exact_repairs`` paths per iteration,
    the best-ranked first."""
    if not problem.flow_aware:
        return population
    out = list(population)
    exact_left = int(params.exact_repairs)
    for k in np.argsort(costs, kind="stable"):
        path = population[k]
        if not len(_bad_segments(path, problem)):
            continue
        repaired, used_exact = repair_flow(path, problem, params, rng, exact=exact_left > 0)
        exact_left -= int(used_exact)
        out[k] = repaired
    return out
