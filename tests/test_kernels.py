"""The compiled kernels (planning.kernels) give what the array formulation they replaced
gives (tests/reference_numpy.py): the same paths and the same random stream afterwards."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planning import gridgraph, kernels, paths
from tests import reference_numpy as ref


def block_grid(seed: int, shape, fraction: float) -> paths.Grid:
    """Random rectangular blocks (up to a third of the shortest side), so midpoints land at
    several depths."""
    rng = np.random.default_rng(seed)
    obstacle = np.zeros(shape, dtype=bool)
    side = max(2, min(shape) // 3)
    while obstacle.mean() < fraction:
        lo = [int(rng.integers(0, s)) for s in shape]
        size = [int(rng.integers(1, side + 1)) for _ in shape]
        obstacle[tuple(slice(a, a + b) for a, b in zip(lo, size, strict=True))] = True
    return paths.Grid(obstacle)


def same(a, b) -> bool:
    return all((x is None and y is None) or (x is not None and y is not None
                                             and np.array_equal(x, y))
               for x, y in zip(a, b, strict=True))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), dims=st.sampled_from([(24, 24), (9, 31), (10, 10, 5)]),
       fraction=st.floats(0.1, 0.5), chunk=st.sampled_from([20000, 60]),
       budget=st.sampled_from([None, 6]))
def test_interpolate_kernel_equals_the_array_formulation(seed, dims, fraction, chunk,
                                                         budget):
    grid = block_grid(seed, dims, fraction)
    free = np.flatnonzero(~grid.blocked)
    if len(free) < 2:
        return
    rng = np.random.default_rng(seed)
    seeds = [free[rng.integers(len(free), size=int(rng.integers(2, 5)))] for _ in range(60)]
    budgets = None if budget is None else np.full(len(seeds), budget)
    r1, r2 = np.random.default_rng(seed + 1), np.random.default_rng(seed + 1)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(paths, "_AROUND_CHUNK", chunk)
        patch.setattr(ref, "_AROUND_CHUNK", chunk)
        patch.setattr(ref, "_AROUND_ELEMENTS", 50)
        expected = ref.interpolate(seeds, ref.Pad(grid), r1, budgets)
        got = paths.interpolate(seeds, grid, r2, budgets)
    assert same(expected, got)
    assert any(p is not None for p in got) or budget is not None
    assert r1.random() == r2.random()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), dims=st.sampled_from([(30, 30), (12, 12, 6)]),
       chunk=st.sampled_from([20000, 40]), with_avoid=st.booleans())
def test_free_around_kernel_equals_the_array_formulation(seed, dims, chunk, with_avoid):
    grid = block_grid(seed, dims, 0.45)
    rng = np.random.default_rng(seed)
    free = np.flatnonzero(~grid.blocked)
    mid = rng.permutation(np.flatnonzero(grid.blocked))[:200]
    p = grid.coords[free[rng.integers(len(free), size=len(mid))]]
    q = grid.coords[free[rng.integers(len(free), size=len(mid))]]
    avoid = free[rng.integers(len(free), size=len(mid))] if with_avoid else None
    r1, r2 = np.random.default_rng(seed + 1), np.random.default_rng(seed + 1)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(paths, "_AROUND_CHUNK", chunk)
        patch.setattr(ref, "_AROUND_CHUNK", chunk)
        want, want_found = ref.free_around(mid, p, q, ref.Pad(grid), r1, avoid)
        got, found = paths.free_around(mid, p, q, grid, r2, avoid)
    assert np.array_equal(want, got) and np.array_equal(want_found, found)
    assert r1.random() == r2.random()


@pytest.mark.parametrize("ndim,low,top", [(2, 0, 0), (2, 0, 3), (2, 2, 2), (3, 0, 1),
                                          (3, 1, 1)])
def test_window_is_the_meshgrid_order(ndim, low, top):
    offsets, radius = ref._window_tables(ndim, low, top, (1,) * ndim)[:2]
    got, got_radius = kernels.window(ndim, low, top)
    assert np.array_equal(offsets, got) and np.array_equal(radius, got_radius)


def test_the_kernel_draws_the_numpy_stream():
    """numba's Generator shares the bit generator: the kernel's draws are numpy's draws."""
    grid = block_grid(5, (20, 20), 0.4)
    mid = np.flatnonzero(grid.blocked)[:50]
    centre = grid.coords[np.flatnonzero(~grid.blocked)[:1]].repeat(len(mid), axis=0)
    rng, twin = np.random.default_rng(9), np.random.default_rng(9)
    paths.free_around(mid, centre, centre, grid, rng)
    ref.free_around(mid, centre, centre, ref.Pad(grid), twin)
    assert np.array_equal(rng.random(5), twin.random(5))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(2, 300), ties=st.booleans(),
       rates=st.sampled_from([(1.0, 1.0), (0.4, 1.0), (1.0, 0.0), (0.7, 0.3)]))
def test_migration_pairs_equal_one_wheel_at_a_time(seed, n, ties, rates):
    from types import SimpleNamespace

    from planning.selection import migration_pairs

    rng = np.random.default_rng(seed)
    costs = rng.random(n) * 10.0 ** rng.uniform(-3, 4)
    if ties:
        costs[: n // 2] = costs[0]
    params = SimpleNamespace(migration_I=rates[0], migration_E=rates[1])
    r1, r2 = np.random.default_rng(seed + 1), np.random.default_rng(seed + 1)
    assert migration_pairs(costs, params, r1) == ref.migration_pairs(costs, params, r2)
    assert r1.random() == r2.random()


def random_walks(grid: paths.Grid, rng, count: int) -> list:
    """Random walks over the grid (loops, blocked cells and now and then a jump or a stay)."""
    steps = paths.moves(grid.ndim)
    out = []
    for _ in range(count):
        c = grid.coords[int(rng.integers(grid.size))].copy()
        nodes = [c.copy()]
        for _ in range(int(rng.integers(0, 40))):
            if rng.random() < 0.03:
                c = c + rng.integers(-2, 3, size=grid.ndim)
            else:
                c = c + steps[rng.integers(len(steps))]
            c = np.clip(c, 1, grid.hi)
            nodes.append(c.copy())
        out.append(paths.as_path(grid.number(np.array(nodes))))
    return out


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), dims=st.sampled_from([(12, 12), (7, 9, 4)]),
       clearance=st.sampled_from(gridgraph.CLEARANCES))
def test_path_kernels_equal_the_array_formulation(seed, dims, clearance):
    from types import SimpleNamespace

    from planning.operators import path_terms

    rng = np.random.default_rng(seed)
    grid = paths.Grid(block_grid(seed, dims, 0.2).blocked.reshape(dims, order="F"), clearance)
    walks = random_walks(grid, rng, 30)
    cut = paths.cut_loops_many(walks, grid.size)
    for want, got, walk in zip(ref.cut_loops(walks, grid.size), cut, walks, strict=True):
        assert np.array_equal(want, got) and (got is walk) == (want is walk)
    start, goal = int(walks[0][0]), int(walks[0][-1])
    ends = [paths.as_path(np.r_[start, w, goal]) for w in cut]
    for batch in (walks, cut, ends):
        assert np.array_equal(grid.valid_mask(batch, start, goal),
                              ref.valid_mask(grid, batch, start, goal))
    flow_bad = rng.random((grid.size, 3 ** grid.ndim)) < 0.3
    flow_bad[:, (3 ** grid.ndim) // 2] = False                  # "no move" breaks nothing
    problem = SimpleNamespace(grid=grid, cell_size=0.7, flow_aware=True, flow_bad=flow_bad)
    steady = [w for w in cut if len(w) < 2 or np.abs(np.diff(grid.coords[w], axis=0)).max() <= 1]
    for smooth, flow in ((True, True), (False, False), (True, False)):
        got = path_terms(steady, problem, smooth, flow)
        want = ref.path_terms(steady, grid, 0.7, flow_bad, smooth, flow)
        for x, y in zip(got, want, strict=True):
            assert np.array_equal(x, y)
    pairs = [(cut[k], cut[k + 1]) for k in range(0, len(cut) - 1, 2)]
    many = grid.common_nodes_many([a for a, _ in pairs], [b for _, b in pairs])
    for (a, b), (ia, ib) in zip(pairs, many, strict=True):
        wa, wb = ref.common_nodes(grid, a, b)
        assert np.array_equal(ia, wa) and np.array_equal(ib, wb)


def diagonal_walks(grid: paths.Grid, rng, count: int) -> list:
    """Continuous random walks of diagonal-heavy moves from free cells (blocked cells allowed
    on the way): the squeezes `Grid.unsqueeze` replaces, with and without a detour."""
    steps = paths.moves(grid.ndim)
    diagonal = steps[np.abs(steps).sum(axis=1) > 1]
    free = np.flatnonzero(~grid.blocked)
    out = []
    for _ in range(count):
        c = grid.coords[int(rng.choice(free))].copy()
        nodes = [c.copy()]
        for _ in range(int(rng.integers(1, 30))):
            pool = diagonal if rng.random() < 0.7 else steps
            nxt = np.clip(c + pool[rng.integers(len(pool))], 1, grid.hi)
            if not np.array_equal(nxt, c):
                c = nxt
                nodes.append(c.copy())
        out.append(paths.as_path(grid.number(np.array(nodes))))
    return out


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), dims=st.sampled_from([(12, 12), (7, 9, 4)]),
       fraction=st.floats(0.1, 0.5), clearance=st.sampled_from(gridgraph.CLEARANCES))
def test_unsqueeze_kernel_equals_the_move_by_move_formulation(seed, dims, fraction, clearance):
    rng = np.random.default_rng(seed)
    grid = paths.Grid(block_grid(seed, dims, fraction).blocked.reshape(dims, order="F"),
                      clearance)
    fixed = replaced = 0
    for walk in diagonal_walks(grid, rng, 40):
        want, got = ref.unsqueeze(grid, walk), grid.unsqueeze(walk)
        assert (want is None) == (got is None)
        if got is not None:
            assert np.array_equal(want, got) and (got is walk) == (want is walk)
            assert not got.flags.writeable
            fixed += got is not walk
        replaced += got is None
    if clearance == "corner-cut":
        assert fixed == replaced == 0


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31), dims=st.sampled_from([(15, 15), (6, 7, 5)]),
       clearance=st.sampled_from(gridgraph.CLEARANCES))
def test_graph_walk_kernels_equal_the_predecessor_walks(seed, dims, clearance):
    from scipy.sparse.csgraph import dijkstra

    rng = np.random.default_rng(seed)
    free_mask = ~block_grid(seed, dims, 0.25).blocked.reshape(dims, order="F")
    grid = paths.Grid(~free_mask, clearance)
    graph = gridgraph.grid_edges(free_mask, clearance).graph()
    free = np.flatnonzero(~grid.blocked)
    root = int(free[0])
    _, pred = dijkstra(graph, directed=True, indices=root, return_predecessors=True)
    reach = free[(pred[free] >= 0) | (free == root)]
    a = reach[rng.integers(len(reach), size=20)]
    b = reach[rng.integers(len(reach), size=20)]
    tree = np.full(grid.size, -1, dtype=np.int64)
    kernels.dijkstra_chains(np.array([root]), np.array([root]), np.full(1, np.inf), True,
                            *grid.search_tables, np.full(grid.size, np.inf), tree,
                            np.zeros(grid.size, dtype=np.int64))
    assert np.array_equal(tree, np.maximum(pred, -1))
    cells, ends = kernels.tree_paths(pred, a, b, np.full(grid.size, -1, dtype=np.int64))
    lo = 0
    for x, y, hi in zip(a.tolist(), b.tolist(), ends.tolist(), strict=True):
        up = gridgraph.walk(pred, root, x)[::-1].tolist()
        where = {cell: i for i, cell in enumerate(up)}
        down = [y]
        while down[-1] not in where:
            down.append(int(pred[down[-1]]))
        assert cells[lo:hi].tolist() == up[:where[down[-1]]] + down[::-1]
        lo = hi
    sources = np.unique(free[rng.integers(len(free), size=4)])
    limits = np.array([6.0, 4.5, 1e9])
    # row s·len(limits) + l: the search from sources[s] within limits[l]
    rows_pred = np.stack([dijkstra(graph, directed=True, indices=sources,
                                   return_predecessors=True, limit=limit)[1]
                          for limit in limits], axis=1).reshape(-1, graph.shape[0])
    # pairs grouped by (source, limit), as `_graph_pieces` sorts them; targets repeat
    rows = np.sort(rng.integers(len(rows_pred), size=30))
    a = np.repeat(sources, len(limits))[rows]
    b = free[rng.integers(len(free), size=30)]
    b[:3] = a[:3]
    b[10:13] = b[9]
    cells, ends, found = kernels.dijkstra_chains(
        a, b, limits[rows % len(limits)], False, *grid.search_tables,
        np.full(grid.size, np.inf), np.full(grid.size, -1, dtype=np.int64),
        np.zeros(grid.size, dtype=np.int64))
    lo = 0
    for r, x, y, hi, ok in zip(rows.tolist(), a.tolist(), b.tolist(), ends.tolist(),
                               found.tolist(), strict=True):
        want = gridgraph.walk(rows_pred[r], x, y)
        assert ok == (want is not None)
        assert cells[lo:hi].tolist() == ([] if want is None else want.tolist())
        lo = hi


# --- the whole-population operators against their per-individual formulation ------------------
def operator_problem(seed: int, dims, fraction: float, clearance: str, loops: bool):
    """Tables of a random block map from corner to corner (`block_grid`), with or without
    the remove-loops operator."""
    import dataclasses

    from pierpath.ground.gridmap import GridMap
    from planning.algorithms import PathProblem

    obstacle = block_grid(seed, dims, fraction).blocked.reshape(dims, order="F").copy()
    start, goal = (1,) * len(dims), tuple(dims)
    for corner in (start, goal):
        obstacle[tuple(slice(max(c - 2, 0), c + 1) for c in corner)] = False
    problem = PathProblem(GridMap(obstacle=obstacle), start, goal, clearance=clearance)
    return dataclasses.replace(problem.tables, remove_loops=loops)


operator_cases = dict(
    seed=st.integers(0, 2**31), dims=st.sampled_from([(16, 16), (11, 23), (8, 8, 4)]),
    fraction=st.floats(0.0, 0.35), clearance=st.sampled_from(gridgraph.CLEARANCES),
    loops=st.booleans())


def twin_rngs(seed):
    return np.random.default_rng(seed), np.random.default_rng(seed)


@settings(max_examples=25, deadline=None)
@given(fallback=st.booleans(), shared=st.booleans(), **operator_cases)
def test_initialization_equals_the_per_path_formulation(seed, dims, fraction, clearance, loops,
                                                         fallback, shared):
    from planning import operators as op
    from planning.algorithms import GAParams

    problem = operator_problem(seed, dims, fraction, clearance, loops)
    params = GAParams(population=12, init_fallback=fallback)
    for new, old in ((op.initialize_paths, ref.initialize_paths),
                     (op.initialize_random, ref.initialize_random)):
        r1, r2 = twin_rngs(seed + 1)
        got, want = new(problem, params, r1), old(problem, params, r2)
        assert len(got) == len(want) and same(want, got)
        assert r1.random() == r2.random()


@settings(max_examples=15, deadline=None)
@given(interp_chunk=st.sampled_from([1, 40, 200]), path_chunk=st.sampled_from([1, 30]),
       **operator_cases)
def test_initialization_in_chunks_equals_the_per_path_formulation(seed, dims, fraction,
                                                                   clearance, loops,
                                                                   interp_chunk, path_chunk):
    """Interpolation in chunks of seeds (`paths.INTERP_CHUNK`, big maps) draws as
    `paths.interpolate` does, and splicing `operators.PATH_CHUNK` nodes at a time changes
    nothing."""
    from planning import operators as op
    from planning.algorithms import GAParams

    problem = operator_problem(seed, dims, fraction, clearance, loops)
    params = GAParams(population=12)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(paths, "INTERP_CHUNK", interp_chunk)
        patch.setattr(op, "PATH_CHUNK", path_chunk)
        r1, r2 = twin_rngs(seed + 1)
        got, want = op.initialize_paths(problem, params, r1), ref.initialize_paths(
            problem, params, r2)
    assert len(got) == len(want) and same(want, got)
    assert r1.random() == r2.random()


def _population(problem, seed, size=16):
    from planning import operators as op
    from planning.algorithms import GAParams

    return op.initialize_paths(problem, GAParams(population=size),
                               np.random.default_rng(seed))


@settings(max_examples=25, deadline=None)
@given(pc=st.sampled_from([0.0, 0.5, 1.0]), **operator_cases)
def test_crossover_kernels_equal_the_per_pair_formulation(seed, dims, fraction, clearance,
                                                          loops, pc):
    from planning import operators as op
    from planning.algorithms import GAParams

    problem = operator_problem(seed, dims, fraction, clearance, loops)
    population = _population(problem, seed)
    if not population:
        return
    costs = op.path_costs(population, problem, (1.0, 0.05))
    params = GAParams(pc=pc, crossover_attempts=6)
    for new, old in ((op.crossover_segmented, ref.crossover_segmented),
                     (op.crossover_common, ref.crossover_common)):
        r1, r2 = twin_rngs(seed + 2)
        got = new(population, costs, problem, params, r1)
        want = old(population, costs, problem, params, r2)
        assert same(want, got)
        assert r1.random() == r2.random()


@settings(max_examples=25, deadline=None)
@given(**operator_cases)
def test_migration_grafts_equal_the_per_pair_formulation(seed, dims, fraction, clearance,
                                                         loops):
    from planning import operators as op
    from planning.algorithms import GAParams

    problem = operator_problem(seed, dims, fraction, clearance, loops)
    pool = _population(problem, seed)
    if not pool:
        return
    rng = np.random.default_rng(seed)
    pairs = [(int(a), int(b)) for a, b in rng.integers(len(pool), size=(12, 2))]
    params = GAParams(bridge_attempts=5)
    r1, r2 = twin_rngs(seed + 3)
    got = op._change_paths(pool, pairs, problem, params, r1)
    want = ref._change_paths([(pool[a], pool[b]) for a, b in pairs], problem, params, r2)
    assert same(want, got)
    assert r1.random() == r2.random()
    assert op._change_paths(pool, [], problem, params, r1) == []


@settings(max_examples=25, deadline=None)
@given(chunk=st.sampled_from([20000, 40]), **operator_cases)
def test_mutation_kernel_equals_the_per_path_formulation(seed, dims, fraction, clearance, loops,
                                                         chunk):
    from planning import operators as op

    problem = operator_problem(seed, dims, fraction, clearance, loops)
    population = _population(problem, seed)
    # short paths too (fewer than three nodes: never mutated) and a repeated one
    population = [*population, *population[:2], paths.as_path([problem.start_cell])]
    r1, r2 = twin_rngs(seed + 4)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(paths, "_AROUND_CHUNK", chunk)
        got = op._replace_segments(population, problem, r1)
        want = ref._replace_segments(population, problem, r2)
    assert same(want, got)
    assert r1.random() == r2.random()


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), dims=st.sampled_from([(12, 12), (7, 9, 4)]),
       clearance=st.sampled_from(gridgraph.CLEARANCES), cut=st.booleans())
def test_splice_and_pair_kernels_equal_splice_and_finish(seed, dims, clearance, cut):
    from types import SimpleNamespace

    from planning import operators as op

    rng = np.random.default_rng(seed)
    grid = paths.Grid(block_grid(seed, dims, 0.2).blocked.reshape(dims, order="F"), clearance)
    walks = random_walks(grid, rng, 30)
    start, goal = int(walks[0][0]), int(walks[0][-1])
    walks = [paths.as_path(np.r_[start, w, goal]) for w in walks]
    problem = SimpleNamespace(grid=grid, start_cell=start, goal_cell=goal, remove_loops=cut)
    cat, ends = paths.joined(walks)
    starts = ends - np.array([len(w) for w in walks])
    first = rng.integers(len(walks), size=20)
    second = rng.integers(len(walks), size=20)
    ia, ib, offs = kernels.pair_common_kernel(cat, ends, first, second, grid.scratch)
    lo = 0
    for k in range(20):
        wa, wb = ref.common_nodes(grid, walks[first[k]], walks[second[k]])
        assert np.array_equal(ia[lo:offs[k]], wa) and np.array_equal(ib[lo:offs[k]], wb)
        lo = offs[k]
    jobs = [(a, b, int(rng.integers(0, len(walks[a]) + 1)),
             int(rng.integers(0, len(walks[b]) + 1)))
            for a, b in zip(first.tolist(), second.tolist(), strict=True)]
    seg_lo = np.array([[starts[a], starts[b] + y] for a, b, _, y in jobs])
    seg_hi = np.array([[starts[a] + x, ends[b]] for a, b, x, _ in jobs])
    got = op.splice_many(cat, seg_lo, seg_hi, problem)
    want = op.finish_many([op.splice(walks[a][:x], walks[b][y:]) for a, b, x, y in jobs],
                          problem)
    assert same(want, got)
    assert any(p is not None for p in got) or not any(p is not None for p in want)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), dims=st.sampled_from([(16, 16), (11, 23), (8, 8, 4)]),
       rule=st.sampled_from(["paper", "physics"]), attempts=st.sampled_from([1, 10]))
def test_reroute_draws_equal_the_per_path_formulation(seed, dims, rule, attempts):
    """The flow repair's seeds (`kernels.reroute_seeds_kernel`) are those of the per-path
    loop it replaced, from the same stream, and one round of re-routing gives the children of
    the list formulation (`ref.reroute_random`), on random currents strong enough that most
    initial paths break the flow rule somewhere."""
    from pierpath.ground.gridmap import GridMap
    from planning import operators as op
    from planning.algorithms import GAParams, PathProblem
    from planning.flowrepair import _bad_segments, _reroute_random, _stretch

    rng = np.random.default_rng(seed)
    obstacle = block_grid(seed, dims, 0.15).blocked.reshape(dims, order="F").copy()
    start, goal = (1,) * len(dims), tuple(dims)
    for corner in (start, goal):
        obstacle[tuple(slice(max(c - 2, 0), c + 1) for c in corner)] = False
    flow = {"u": rng.normal(0.8, 0.7, dims), "v": rng.normal(0.0, 0.7, dims)}
    if len(dims) == 3:
        flow["w"] = np.zeros(dims)
    problem = PathProblem(GridMap(obstacle=obstacle, **flow), start, goal, vmax=1.0,
                          rule=rule).tables
    params = GAParams(population=16, bridge_attempts=attempts)
    paths = [p for p in op.initialize_paths(problem, params, rng)
             if len(_bad_segments(p, problem))]
    if not paths:
        return
    current = [len(_bad_segments(p, problem)) for p in paths]
    for p in paths:                   # the exact repair's stretch: the same compiled rule
        assert _stretch(p, problem) == ref.stretch(p, _bad_segments(p, problem), problem)
    r1, r2 = twin_rngs(seed + 1)
    want, meta = ref.reroute_seeds(paths, problem, params, r1)
    calls, states = [], []
    real = kernels.reroute_seeds_kernel

    def spy(*args):                   # the kernel as the repair calls it, and the stream after
        calls.append(real(*args))
        states.append(r2.bit_generator.state)
        return calls[-1]

    try:
        kernels.reroute_seeds_kernel = spy
        _reroute_random(paths, current, problem, params, r2)
    finally:
        kernels.reroute_seeds_kernel = real
    cells, who, at_a, at_b = calls[0]
    assert cells.reshape(-1, 3).tolist() == want
    assert list(zip(who.tolist(), at_a.tolist(), at_b.tolist(), strict=True)) == meta
    assert states[0] == r1.bit_generator.state
    r1, r2 = twin_rngs(seed + 2)               # the whole round: children, counts, stream
    want_out, want_counts = ref.reroute_random(paths, problem, params, r1)
    got_out, got_counts = _reroute_random(paths, current, problem, params, r2)
    assert got_counts == want_counts and same(got_out, want_out)
    assert r1.random() == r2.random()
