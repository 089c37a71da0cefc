"""cfd.builtin: exact potential flow past a cylinder, mass balance, the wake law, 3D layers."""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict

import numpy as np
import pytest

from cfd.artifact import read_flow, write_flow
from cfd.builtin import (
    CALIBRATED_WAKE,
    WakeParams,
    inverse_c_factor,
    solve_builtin,
    wake_deficit,
)
from cfd.geometry import Domain, Pier, custom_piers
from cfd.mesh import mesh_domain
from pierpath.ground.errors import UserError

D, R, U = 1.0, 0.5, 1.0
XC, YC = 8.0, 15.0
# W = 30 D wide channel (blockage negligible); three meshes, each halving the sizes
CYL = custom_piers(20.0, 30.0, [(XC, YC, D)], inlet_speed=U)
LEVELS = [(0.6, 0.1), (0.3, 0.05), (0.15, 0.025)]


def _exact(points):
    x, y = points[:, 0] - XC, points[:, 1] - YC
    r2 = x * x + y * y
    th = np.arctan2(y, x)
    return np.column_stack([U * (1 - R * R / r2 * np.cos(2 * th)),
                            -U * R * R / r2 * np.sin(2 * th)]), np.sqrt(r2)


@pytest.fixture(scope="module")
def cylinder_runs(tmp_path_factory):
    out = []
    for ms, ns in LEVELS:
        msh = tmp_path_factory.mktemp("cyl") / "c.msh"
        mesh_domain(CYL, ms, near_size=ns, near_radius=4.0, msh_path=msh)
        out.append(solve_builtin(CYL, msh_path=msh, wake=None))
    return out


def test_cylinder_matches_analytic_potential_flow(cylinder_runs):
    errors = []
    for flow in cylinder_runs:
        exact, r = _exact(flow.points)
        ring = (r >= 1.5 * R) & (r <= 5 * R)
        area = flow.mesh.compute_cell_sizes(length=False, volume=False)["Area"][ring]
        err = np.linalg.norm(flow.velocity[ring, :2] - exact[ring], axis=1) / U
        errors.append(math.sqrt(np.sum(err ** 2 * area) / area.sum()))
    orders = [math.log(errors[i] / errors[i + 1]) / math.log(2) for i in range(len(errors) - 1)]
    print(f"\nring L2 velocity error {[f'{e:.4f}' for e in errors]}, observed order "
          f"{[f'{o:.2f}' for o in orders]}")
    assert errors[-1] <= 0.02
    assert all(a > b for a, b in itertools.pairwise(errors))
    assert min(orders) > 0.5
    peak = cylinder_runs[-1].speed.max()
    assert abs(peak - 2 * U) <= 0.03 * 2 * U
    # the peak sits at the shoulders (θ = ±90°)
    p = cylinder_runs[-1].points[np.argmax(cylinder_runs[-1].speed)]
    assert abs(p[0] - XC) < 0.1 and abs(abs(p[1] - YC) - R) < 0.1


def test_mass_balance_and_no_flux_through_walls(cylinder_runs):
    for flow in cylinder_runs:
        meta = flow.metadata
        assert meta["inflow"] == pytest.approx(U * CYL.width)
        assert meta["mass_balance_error"] < 0.005
        assert meta["wall_normal_velocity_max"] < 0.05
    assert cylinder_runs[-1].metadata["wall_normal_velocity_max"] < 0.02


def test_metadata_and_artifact_roundtrip(cylinder_runs, tmp_path):
    flow = cylinder_runs[0]
    meta = flow.metadata
    assert meta["source"] == "builtin" and meta["ndim"] == 2 and meta["wake"] is None
    assert meta["piers"] == [{"x": XC, "y": YC, "d": D}]
    assert meta["domain"] == {"length": 20.0, "width": 30.0}
    assert meta["n_cells"] == flow.mesh.n_cells == len(flow.velocity)
    assert np.all(flow.velocity[:, 2] == 0)
    write_flow(tmp_path / "f.vtu", flow)
    back = read_flow(tmp_path / "f.vtu")
    assert np.allclose(back.velocity, flow.velocity)
    assert back.metadata["source"] == "builtin"


# --------------------------------------------------------------------------------- wake
WAKE_DOM = custom_piers(40.0, 30.0, [(8.0, 15.0, D)], inlet_speed=U)


@pytest.fixture(scope="module")
def wake_runs(tmp_path_factory):
    msh = tmp_path_factory.mktemp("wake") / "w.msh"
    mesh_domain(WAKE_DOM, 0.4, near_size=0.1, msh_path=msh)
    return {name: solve_builtin(WAKE_DOM, msh_path=msh, wake=w) for name, w in
            (("off", None), ("on", WakeParams()), ("plain", WakeParams(conserve_mass=False)),
             ("near", WakeParams(near_factor=4.0, x_origin=4.0)))}


def test_wake_function_follows_plane_wake_law():
    wp = WakeParams(cd=1.0, k_width=0.25, x_origin=1.0)
    x = np.linspace(5.0, 30.0, 30) + 8.0
    us = wake_deficit(np.column_stack([x, np.full_like(x, 15.0)]), WAKE_DOM, wp)
    xi = x - 8.0 + wp.x_origin * D
    slope = np.polyfit(np.log(xi), np.log(us), 1)[0]
    assert slope == pytest.approx(-0.5, abs=1e-9)
    # the deficit integrates to the drag: ∫u_d dy = U·C_D·D/2
    y = np.linspace(0.0, 30.0, 20001)
    prof = wake_deficit(np.column_stack([np.full_like(y, 20.0), y]), WAKE_DOM, wp)
    assert np.trapezoid(prof, y) == pytest.approx(U * wp.cd * D / 2, rel=1e-6)


def test_wake_deficit_decays_as_the_law_in_the_solved_field(wake_runs):
    off, on = wake_runs["off"], wake_runs["on"]
    p = on.points
    band = (np.abs(p[:, 1] - 15.0) < 0.15) & (p[:, 0] > 8.0 + 8 * D) & (p[:, 0] < 8.0 + 28 * D)
    deficit = off.velocity[band, 0] - on.velocity[band, 0]
    xi = p[band, 0] - 8.0 + WakeParams().x_origin * D
    slope = np.polyfit(np.log(xi), np.log(deficit), 1)[0]
    print(f"\nsolved centreline deficit ∝ ξ^{slope:.3f}")
    assert slope == pytest.approx(-0.5, abs=0.1)


def test_wake_leaves_upstream_unchanged_and_speeds_up_beside(wake_runs):
    off, on, plain = wake_runs["off"], wake_runs["on"], wake_runs["plain"]
    p = on.points
    upstream = p[:, 0] < 8.0 - 3 * D
    change = np.abs(on.speed[upstream] - off.speed[upstream]) / U
    print(f"\nupstream change max {change.max():.4f}")
    assert change.max() < 0.015
    assert np.median(change) < 0.005
    beside = ((p[:, 0] > 8.0 + 2 * D) & (p[:, 0] < 8.0 + 10 * D)
              & (np.abs(p[:, 1] - 15.0) > 2 * D) & (np.abs(p[:, 1] - 15.0) < 4 * D))
    assert on.speed[beside].mean() > off.speed[beside].mean()
    assert on.speed[beside].mean() > plain.speed[beside].mean()
    # a stronger near-wake displacement pushes the outer flow aside harder
    near = wake_runs["near"]
    assert near.speed[beside].mean() > on.speed[beside].mean()
    assert near.metadata["mass_balance_error"] < 0.005
    # and the wake is slow
    centre = (p[:, 0] > 8.0 + 2 * D) & (np.abs(p[:, 1] - 15.0) < 0.2)
    assert on.speed[centre].mean() < off.speed[centre].mean() - 0.1
    # mass still balances with the wake source
    assert on.metadata["mass_balance_error"] < 0.005
    assert on.metadata["wake"]["cd"] == WakeParams().cd


def test_shelter_weakens_the_rear_wake():
    dom = custom_piers(40.0, 30.0, [(8.0, 15.0, D), (11.0, 15.0, D)])
    from cfd.builtin import pier_drag_coefficients
    cd = pier_drag_coefficients(dom, WakeParams())
    assert cd[0] == WakeParams().cd and 0 < cd[1] < cd[0]
    assert np.all(pier_drag_coefficients(dom, WakeParams(shelter=False)) == WakeParams().cd)
    # the shelter's exponent: 0 is no shelter, 1 keeps more of the rear drag than 2
    assert np.all(pier_drag_coefficients(dom, WakeParams(shelter_power=0.0)) == WakeParams().cd)
    weaker = pier_drag_coefficients(dom, WakeParams(shelter_power=1.0))
    assert cd[1] < weaker[1] < cd[0]
    a = cd[1] / cd[0]
    assert weaker[1] / weaker[0] == pytest.approx(a ** 0.5, rel=1e-12)


def test_deterministic(tmp_path):
    dom = custom_piers(20.0, 12.0, [(6.0, 6.0, 1.0)])
    a = solve_builtin(dom, mesh_size=0.8, near_size=0.1)
    b = solve_builtin(dom, mesh_size=0.8, near_size=0.1)
    assert a.velocity.tobytes() == b.velocity.tobytes()
    assert a.metadata["wake"] == asdict(CALIBRATED_WAKE) != asdict(WakeParams())  # the default
    assert ({k: v for k, v in a.metadata.items() if "seconds" not in k}
            == {k: v for k, v in b.metadata.items() if "seconds" not in k})


# ----------------------------------------------------------------------------------- 3D
def test_inverse_c_profile_layers(tmp_path):
    dom = custom_piers(20.0, 12.0, [(6.0, 6.0, 1.0)], height=4.0)
    flat = custom_piers(20.0, 12.0, [(6.0, 6.0, 1.0)])
    msh = tmp_path / "m3.msh"
    info = mesh_domain(dom, 1.0, near_size=0.15, layers=6, msh_path=msh)
    f3 = solve_builtin(dom, msh_path=msh, profile="inverse-c")
    f2 = solve_builtin(flat, mesh_size=1.0, near_size=0.15)
    assert f3.metadata["ndim"] == 3 and f3.metadata["n_cells"] == info.n_cells
    assert np.all(f3.velocity[:, 2] == 0)
    z = np.round(f3.points[:, 2], 6)
    layers = np.unique(z)
    means = np.array([f3.speed[z == lz].mean() for lz in layers])
    assert np.argmax(means) in (2, 3)                       # mid-depth
    assert np.allclose(means, means[::-1], rtol=1e-9)       # symmetric about it
    assert np.mean(means) == pytest.approx(f2.speed.mean(), rel=0.01)  # depth mean = 2D
    s = np.linspace(0, 4.0, 100001)
    assert np.trapezoid(inverse_c_factor(s, 4.0), s) / 4.0 == pytest.approx(1.0, rel=1e-6)
    uni = solve_builtin(dom, msh_path=msh, profile="uniform")
    assert np.allclose([uni.speed[z == lz].mean() for lz in layers], f2.speed.mean(), rtol=0.01)


# ------------------------------------------------------------------------------ errors
@pytest.mark.parametrize("domain, match", [
    (Domain(20.0, 12.0, (Pier(6.0, 6.0, 1.0), Pier(6.5, 6.0, 1.0))), "overlap"),
    (Domain(20.0, 12.0, (Pier(6.0, 11.8, 1.0),)), "crosses the domain boundary"),
    (Domain(20.0, 12.0, (Pier(6.0, 6.0, 0.0),)), "diameter must be positive"),
    (Domain(20.0, 12.0, (Pier(6.0, 6.0, -1.0),)), "diameter must be positive"),
    (Domain(20.0, 12.0, (Pier(6.0, 6.0, 1.0),), inlet_speed=0.0), "inlet speed"),
    (Domain(20.0, 12.0, (Pier(6.0, 6.0, 1.0),), inlet_speed=-1.0), "inlet speed"),
])
def test_bad_domains_raise_and_write_nothing(domain, match, tmp_path):
    with pytest.raises(UserError, match=match):
        mesh_domain(domain, 1.0, msh_path=tmp_path / "m.msh", vtu_path=tmp_path / "m.vtu")
    with pytest.raises(UserError, match=match):
        solve_builtin(domain, mesh_size=1.0)
    assert list(tmp_path.iterdir()) == []


def test_bad_solver_input(tmp_path):
    dom = custom_piers(20.0, 12.0, [(6.0, 6.0, 1.0)])
    with pytest.raises(UserError, match="too coarse"):
        solve_builtin(dom, mesh_size=2.0, near_size=0.5)
    with pytest.raises(UserError, match="give msh_path or mesh_size"):
        solve_builtin(dom)
    with pytest.raises(UserError, match="no such mesh file"):
        solve_builtin(dom, msh_path=tmp_path / "missing.msh")
    with pytest.raises(UserError, match="profile"):
        solve_builtin(dom, mesh_size=1.0, profile="parabolic")
    with pytest.raises(UserError, match="cd must be positive"):
        WakeParams(cd=0.0)
    # a mesh of another domain
    msh = tmp_path / "other.msh"
    mesh_domain(custom_piers(30.0, 12.0, [(6.0, 6.0, 1.0)]), 1.0, msh_path=msh)
    with pytest.raises(UserError, match="spans"):
        solve_builtin(dom, msh_path=msh)
    moved = custom_piers(30.0, 12.0, [(9.0, 6.0, 1.0)])
    with pytest.raises(UserError, match="does not match the domain"):
        solve_builtin(moved, msh_path=msh)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.msh"]


def test_one_solver_many_wakes_equals_fresh_solves():
    """BuiltinSolver reuses the mesh and LU: every wake gives what solve_builtin gives."""
    from cfd.builtin import BuiltinSolver

    dom = custom_piers(30.0, 20.0, [(8.0, 10.0, 1.0), (11.0, 10.5, 1.0)], inlet_speed=U)
    solver = BuiltinSolver(dom, mesh_size=0.6, near_size=0.1)
    for wake in (None, WakeParams(), CALIBRATED_WAKE, WakeParams(cd=0.5, follow_flow=True)):
        once = solve_builtin(dom, mesh_size=0.6, near_size=0.1, wake=wake)
        again = solver.solve(wake)
        assert np.allclose(once.velocity, again.velocity, atol=1e-6)


def test_wakes_follow_the_flow_past_a_downstream_pier():
    """follow_flow: a wake behind a pier that sits beside the axis of a downstream pier
    bends around that pier (the potential streamline); a lone pier's wake stays straight."""
    from cfd.builtin import BuiltinSolver

    lone = custom_piers(30.0, 20.0, [(8.0, 10.0, 1.0)], inlet_speed=U)
    f = BuiltinSolver(lone, mesh_size=0.6, near_size=0.1).solve(WakeParams(follow_flow=True))
    assert abs(f.metadata["wake_centreline_max_offsets"][0]) < 0.15   # tracing noise < 0.15 D
    pair = custom_piers(30.0, 20.0, [(8.0, 10.0, 1.0), (11.0, 10.6, 1.0)], inlet_speed=U)
    f = BuiltinSolver(pair, mesh_size=0.6, near_size=0.1).solve(WakeParams(follow_flow=True))
    assert f.metadata["wake_centreline_max_offsets"][0] < -0.2   # passes below pier 2
    straight = solve_builtin(pair, mesh_size=0.6, near_size=0.1, wake=WakeParams())
    assert "wake_centreline_max_offsets" not in straight.metadata


def test_nested_dissection_path_gives_the_same_flow(monkeypatch, tmp_path):
    """Large meshes order the LU by nested dissection: same flow as RCM + MMD, a permutation."""
    import scipy.sparse as sp

    import cfd.builtin as builtin

    msh = tmp_path / "c.msh"
    mesh_domain(CYL, 0.3, near_size=0.05, near_radius=4.0, msh_path=msh)
    ref = solve_builtin(CYL, msh_path=msh, wake=CALIBRATED_WAKE)
    monkeypatch.setattr(builtin, "ND_ABOVE", 0)
    nd = solve_builtin(CYL, msh_path=msh, wake=CALIBRATED_WAKE)
    assert "nested dissection" in nd.metadata["linear_solver"]
    assert "RCM" in ref.metadata["linear_solver"]
    assert np.allclose(nd.velocity, ref.velocity, atol=1e-6)
    rng = np.random.default_rng(0)
    xy = rng.random((500, 2))
    graph = sp.random(500, 500, density=0.01, random_state=rng)
    up = sp.triu(graph + graph.T, k=1, format="coo")
    order = builtin.nested_dissection(xy, up.row, up.col, leaf=8)
    assert sorted(order.tolist()) == list(range(500))


def test_large_mesh_assembly_matches_the_sparse_products(monkeypatch):
    """Above ND_ABOVE the full matrix is applied face by face and the two-point part built
    from the faces: the same operators as the sparse products of the small meshes, and
    right-preconditioned GMRES reaches the direct solution."""
    import scipy.sparse.linalg as spla

    import cfd.builtin as builtin

    ref = builtin.BuiltinSolver(CYL, mesh_size=0.6, near_size=0.1).potential
    monkeypatch.setattr(builtin, "ND_ABOVE", 0)
    new = builtin._Potential(ref.m, U)
    assert new.K is None and ref.K is not None
    x = np.random.default_rng(1).standard_normal(ref.A.shape[0])
    ax = ref.A @ x
    assert np.abs(new.A @ x - ax).max() <= 1e-12 * np.abs(ax).max()
    flux = ref.C @ x + ref.K @ x
    assert np.abs(new.fluxes(x) - flux).max() <= 1e-12 * np.abs(flux).max()
    assert np.abs(new._divergence(flux) - ref.Dv @ flux).max() <= 1e-12 * np.abs(ax).max()
    g0 = np.random.default_rng(5).standard_normal((len(x), 2))
    known = ref._correction_of(g0[:, 0], g0[:, 1])
    moved = np.abs(new._correction_of(g0[:, 0], g0[:, 1]) - known).max()
    assert moved <= 1e-12 * np.abs(known).max()
    two_point = (ref.Dv @ ref.C).tocsr()
    y = np.random.default_rng(2).standard_normal(len(x))
    assert new.lu_dtype == np.float32                  # a single-precision preconditioner
    assert np.abs(new._precondition(two_point @ y) - y).max() <= 1e-4 * np.abs(y).max()
    exact = spla.spsolve(ref.A.tocsc(), ax)
    phi, iters, ok = builtin.right_gmres(new._apply, new._precondition, ax)
    assert ok and 0 < iters < builtin.GMRES_RESTART
    assert np.abs(phi - exact).max() <= 1e-6 * np.abs(exact).max()


def test_large_mesh_gradient_matches_the_small_mesh_one(monkeypatch):
    """Above ND_ABOVE the least-squares gradient is applied face by face (`cfd.kernels`): the
    same G·φ, Neumann operators and LU matrix as the sparse operators of the small meshes."""
    import cfd.builtin as builtin

    ref = builtin.BuiltinSolver(CYL, mesh_size=0.6, near_size=0.1).potential
    monkeypatch.setattr(builtin, "ND_ABOVE", 0)
    new = builtin._Potential(ref.m, U)
    x = np.random.default_rng(3).standard_normal(ref.A.shape[0])
    g = np.column_stack([ref.Gx @ x, ref.Gy @ x])
    assert np.abs(new.gradient(x) - g).max() <= 1e-12 * np.abs(g).max()
    for a, b in ((ref.Nx, new.Nx), (ref.Ny, new.Ny)):
        assert a.shape == b.shape
        assert abs(a - b).max() <= 1e-12 * abs(a).max()
    two_point = (ref.Dv @ ref.C).tocsc()
    inv = np.empty(len(x), dtype=np.int64)
    inv[new.perm] = np.arange(len(x))
    lu_matrix = two_point[new.perm][:, new.perm].astype(np.float32)
    fP, fN, n_inner = new.faces
    data, indices, indptr = new.kernels.two_point_csc(fP, fN, n_inner, new.coef_f, inv, len(x))
    built = builtin.sp.csc_matrix((data, indices, indptr), shape=lu_matrix.shape)
    lu_matrix.sort_indices()
    assert built.has_sorted_indices and np.array_equal(built.indptr, lu_matrix.indptr)
    assert np.array_equal(built.indices, lu_matrix.indices)
    assert np.array_equal(built.data, lu_matrix.data)


def test_large_mesh_geometry_matches_the_numpy_one(monkeypatch):
    """Above ND_ABOVE the cells and faces come from `cfd.kernels.plane_faces`: the same arrays,
    bit for bit and in the same face order, as the numpy formulation, on triangles and quads
    (some given clockwise) together."""
    import cfd.builtin as builtin

    rng = np.random.default_rng(4)
    xs, ys = np.meshgrid(np.linspace(0, 3, 7), np.linspace(0, 2, 5), indexing="ij")
    nodes = np.column_stack([xs.ravel(), ys.ravel()]) + rng.normal(0, 0.02, (35, 2))
    idx = np.arange(35).reshape(7, 5)
    quads = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(),
                             idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()])
    tris = np.concatenate([quads[:12, [0, 1, 2]], quads[:12, [0, 2, 3]]])
    blocks = [tris, quads[12:]]
    blocks[0][::3] = blocks[0][::3, ::-1]              # some clockwise cells
    ref = builtin._plane_geometry(nodes, blocks)
    monkeypatch.setattr(builtin, "ND_ABOVE", 0)
    new = builtin._plane_geometry(nodes, blocks)
    for a, b in zip(ref, new, strict=True):
        assert np.array_equal(a, b)
    assert len(ref[2]) == 70 and (ref[3] >= 0).sum() == 50   # 38 grid edges + 12 diagonals
    assert ref[6] == 2 and (ref[1] > 0).all()
    doubled = [np.concatenate([tris, tris[:1]]), quads[12:]]  # an edge of 3 cells
    assert builtin._plane_geometry(nodes, doubled)[6] == 3
    flat = nodes.copy()
    flat[idx[1, 1]] = 0.5 * (flat[idx[0, 1]] + flat[idx[2, 1]])   # collinear: zero area
    line = [np.array([[idx[0, 1], idx[1, 1], idx[2, 1]]]), quads[12:]]
    with pytest.raises(UserError, match="degenerate"):    # the kernel raised ZeroDivisionError
        builtin._fv_mesh(flat, line, CYL, "x.msh")


def test_bisection_parts_match_a_recursive_bisection():
    """`cfd.kernels.bisection_parts` against a plain recursive bisection: each part cut across
    the longer side of its box, its first half in the x (or y) order going to part 2p. On a
    lattice with repeated points, where the medians are ties, and on a 16 × 8 grid, whose
    three levels are eight 4 × 4 blocks."""
    from cfd import kernels

    def recursive(ux, uy, by_x, by_y, levels, span):
        part = np.zeros(len(ux), dtype=np.int64)

        def cut(cells, level, code):
            if level == levels:
                part[list(cells)] = code
                return
            if not cells:
                return
            inside = np.zeros(len(ux), dtype=bool)
            inside[list(cells)] = True
            ex = (ux[inside].max() - ux[inside].min()) * span[0]
            ey = (uy[inside].max() - uy[inside].min()) * span[1]
            ordered = [c for c in (by_y if ey > ex else by_x) if inside[c]]
            half = len(ordered) // 2
            cut(ordered[:half], level + 1, 2 * code)
            cut(ordered[half:], level + 1, 2 * code + 1)

        cut(list(range(len(ux))), 0, 0)
        return part

    rng = np.random.default_rng(6)
    xy = rng.integers(0, 6, (300, 2)).astype(float)           # 36 points, each ~8 times
    span = xy.max(axis=0) - xy.min(axis=0)
    ux, uy = ((xy - xy.min(axis=0)) / span * 0.999).T.copy()
    by_x, by_y = np.argsort(ux), np.argsort(uy)
    for levels in (1, 3, 6, 9):                               # 9: parts of 0 and 1 cells
        got = kernels.bisection_parts(ux, uy, by_x, by_y, levels, span[0], span[1])
        assert np.array_equal(got, recursive(ux, uy, by_x, by_y, levels, span))
    xs, ys = np.meshgrid(np.arange(16.0), np.arange(8.0), indexing="ij")
    ux, uy = xs.ravel() / 15 * 0.999, ys.ravel() / 7 * 0.999
    part = kernels.bisection_parts(ux, uy, np.argsort(ux), np.argsort(uy), 3, 15.0, 7.0)
    assert sorted(np.bincount(part).tolist()) == [16] * 8
    for p in range(8):
        assert np.ptp(xs.ravel()[part == p]) == 3 and np.ptp(ys.ravel()[part == p]) == 3
