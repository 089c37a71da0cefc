"""cfd.resample.flow_to_gridmap: interpolation, strongest sub-sample, obstacles, 3D, errors."""

import numpy as np
import pytest
import pyvista as pv
from hypothesis import given, settings
from hypothesis import strategies as st

from cfd.artifact import FlowField
from cfd.resample import flow_to_gridmap
from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import load_gridmap
from tests.clouds import mesh_clouds

U0, R, XC, YC = 1.2, 1.0, 15.0, 15.0


def cylinder_velocity(x, y, u0=U0, r0=R, xc=XC, yc=YC):
    """Potential flow past a cylinder: u = U(1 − R²cos2θ/r²), v = −U R² sin2θ/r²."""
    dx, dy = x - xc, y - yc
    r2 = dx**2 + dy**2
    cos2, sin2 = (dx**2 - dy**2) / r2, 2 * dx * dy / r2
    return u0 * (1 - r0**2 * cos2 / r2), -u0 * r0**2 * sin2 / r2


@pytest.fixture(scope="module")
def cylinder_flow():
    rng = np.random.default_rng(20240611)
    pts = rng.uniform(-0.5, 30.5, size=(60000, 2))
    pts = pts[np.hypot(pts[:, 0] - XC, pts[:, 1] - YC) > R]
    theta = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    wall = np.column_stack([XC + R * np.cos(theta), YC + R * np.sin(theta)]) * 1.0
    pts = np.vstack([pts, XC + (wall - XC) * 1.0001])
    u, v = cylinder_velocity(pts[:, 0], pts[:, 1])
    meta = {"source": "analytic", "ndim": 2, "piers": [{"x": XC, "y": YC, "d": 2 * R}]}
    return FlowField(pts, np.column_stack([u, v]), meta)


def uniform_flow(x1=30.0, y1=30.0, step=0.5, piers=(), speed=1.0):
    x = np.arange(0.0, x1 + step / 2, step)
    y = np.arange(0.0, y1 + step / 2, step)
    pts = np.stack(np.meshgrid(x, y, indexing="ij"), -1).reshape(-1, 2)
    vel = np.column_stack([np.full(len(pts), speed), np.zeros(len(pts))])
    meta = {"ndim": 2, "source": "test",
            "piers": [{"x": p[0], "y": p[1], "d": p[2]} for p in piers]}
    return FlowField(pts, vel, meta)


def test_potential_flow_matches_analytic_at_cell_centres(cylinder_flow):
    gm = flow_to_gridmap(cylinder_flow, (0, 0, 30, 30), 30)
    assert gm.shape == (30, 30) and gm.cell_size == 1.0
    c = gm.cell_centres()
    ua, va = cylinder_velocity(c[..., 0], c[..., 1])
    r = np.hypot(c[..., 0] - XC, c[..., 1] - YC)
    far = (r >= 3 * R) & ~gm.obstacle
    assert far.sum() > 800
    err = np.hypot(gm.u - ua, gm.v - va)
    assert err[far].max() <= 0.01 * U0
    closer = (r >= 1.5 * R) & ~gm.obstacle
    assert err[closer].max() <= 0.05 * U0
    assert gm.provenance["n_no_data_cells"] == 0
    assert gm.provenance["n_pier_cells"] == 4


def test_strongest_subsample_lifts_shoulder_cells_toward_2U(cylinder_flow):
    coarse = flow_to_gridmap(cylinder_flow, (0, 0, 30, 30), 30, m=1)
    fine = flow_to_gridmap(cylinder_flow, (0, 0, 30, 30), 30, m=5, near=0.9)
    # the shoulders: the cells just above and below the pier (pier cells are x 14..16)
    shoulder = (slice(14, 16), [13, 16])
    assert coarse.speed[shoulder].max() < 1.45 * U0
    assert fine.speed[shoulder].max() > 1.6 * U0
    assert fine.speed[shoulder].min() > coarse.speed[shoulder].max()
    # the centre is among the samples: no cell gets slower, and far cells are unchanged
    assert np.all(fine.speed >= coarse.speed)
    c = fine.cell_centres()
    far = np.hypot(c[..., 0] - XC, c[..., 1] - YC) > 4 * R
    np.testing.assert_array_equal(fine.u[far], coarse.u[far])
    # each refined cell holds the analytic velocity of its strongest sub-point
    offs = (np.arange(5) + 0.5) / 5 - 0.5
    for ix, iy in [(14, 13), (15, 16), (14, 16), (13, 15)]:
        sx, sy = np.meshgrid(c[ix, iy, 0] + offs, c[ix, iy, 1] + offs, indexing="ij")
        ua, va = cylinder_velocity(sx.ravel(), sy.ravel())
        best = np.argmax(np.hypot(ua, va))
        assert abs(fine.u[ix, iy] - ua[best]) < 0.03 * U0
        assert abs(fine.v[ix, iy] - va[best]) < 0.03 * U0
    assert fine.provenance["n_refined_cells"] == 12


def test_mesh_path_matches_analytic():
    step = 0.25
    grid = pv.ImageData(dimensions=(121, 121, 1), spacing=(step, step, 1.0)) \
        .cast_to_unstructured_grid()
    cc = np.asarray(grid.cell_centers().points)
    grid = grid.extract_cells(np.flatnonzero(np.hypot(cc[:, 0] - XC, cc[:, 1] - YC) > R))
    cc = np.asarray(grid.cell_centers().points)
    u, v = cylinder_velocity(cc[:, 0], cc[:, 1])
    flow = FlowField(cc, np.column_stack([u, v]),
                     {"ndim": 2, "piers": [{"x": XC, "y": YC, "d": 2 * R}]}, mesh=grid)
    gm = flow_to_gridmap(flow, (0, 0, 30, 30), 30)
    assert "pyvista probe of the mesh" in gm.provenance["interpolation"]
    c = gm.cell_centres()
    ua, va = cylinder_velocity(c[..., 0], c[..., 1])
    far = (np.hypot(c[..., 0] - XC, c[..., 1] - YC) >= 3 * R) & ~gm.obstacle
    assert np.hypot(gm.u - ua, gm.v - va)[far].max() <= 0.01 * U0
    # without the pier list, the cells in the mesh's pier hole have no data: counted obstacles
    bare = flow_to_gridmap(flow, (0, 0, 30, 30), 30, piers=[])
    assert bare.provenance["n_pier_cells"] == 0 and bare.provenance["n_no_data_cells"] == 4
    assert bare.obstacle[14:16, 14:16].all() and bare.obstacle.sum() == 4


def brute_force_touches(cx, cy, half, px, py, radius):
    """Positive-area overlap of a square and a disc: the centre is inside the square, or an
    edge of the square passes strictly closer than the radius (segment-point distance)."""
    if abs(px - cx) < half and abs(py - cy) < half:
        return True
    corners = [(cx - half, cy - half), (cx + half, cy - half), (cx + half, cy + half),
               (cx - half, cy + half)]
    for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1], strict=True):
        ex, ey = bx - ax, by - ay
        t = min(max(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
        if np.hypot(ax + t * ex - px, ay + t * ey - py) < radius - 1e-9:
            return True
    return False


@settings(max_examples=25, deadline=None)
@given(px=st.floats(3, 27), py=st.floats(3, 27), d=st.floats(0.3, 4.0),
       inflate=st.floats(0.0, 1.5))
def test_obstacles_are_the_cells_touching_the_inflated_disc(px, py, d, inflate):
    flow = uniform_flow(step=1.0)
    gm = flow_to_gridmap(flow, (0, 0, 30, 30), 30, piers=[(px, py, d)], inflate=inflate)
    c = gm.cell_centres()
    expected = np.array([[brute_force_touches(c[i, j, 0], c[i, j, 1], 0.5, px, py,
                                              d / 2 + inflate)
                          for j in range(30)] for i in range(30)])
    np.testing.assert_array_equal(gm.obstacle, expected)
    assert gm.provenance["n_pier_cells"] == expected.sum()
    assert np.all(gm.u[gm.obstacle] == 0)


@settings(max_examples=25, deadline=None)
@given(px=st.floats(-2, 32), py=st.floats(-2, 32), d=st.floats(0.3, 6.0),
       inflate=st.floats(0.0, 1.5), n=st.sampled_from([7, 30, 45]))
def test_pier_cells_are_the_stage_s_pier_obstacles_without_a_flow(px, py, d, inflate, n):
    """`pier_cells` (the config's check of task points on start) gives the obstacles that
    `flow_to_gridmap` makes of the piers, on a window not aligned with the cells."""
    from cfd.resample import pier_cells

    flow = uniform_flow(step=1.0)
    piers = [(px, py, d), (15.0, 15.0, 2.0)]
    window = (0.4, 1.3, 29.6, 21.7)
    gm = flow_to_gridmap(flow, window, n, piers=piers, inflate=inflate)
    np.testing.assert_array_equal(pier_cells(window, n, piers, inflate), gm.obstacle)


@pytest.mark.parametrize("k, inflate, layers", [(4, 0.0, 4), (None, 0.7, 5)])
def test_pier_cells_in_3d_are_the_pier_columns(k, inflate, layers):
    """k given, or None: cubic cells, 2 m here, so 5 layers of the 10 m depth."""
    from cfd.resample import pier_cells

    flow = layered_flow(mesh=False)
    window = (0.5, 0, 0, 30.5, 30, 10)
    gm = flow_to_gridmap(flow, window, 15, k=k, inflate=inflate, m=2)
    cells = pier_cells(window, 15, [(15.0, 15.0, 2.0)], inflate=inflate, k=k)
    assert cells.shape == gm.obstacle.shape == (15, 15, layers) and cells.any()
    np.testing.assert_array_equal(cells, gm.obstacle)


def test_pier_on_a_grid_vertex_gives_the_squares_of_fig10():
    flow = uniform_flow(step=1.0, piers=[(15, 15, 2), (21, 15, 2)])
    gm = flow_to_gridmap(flow, (0, 0, 30, 30), 30)
    assert gm.obstacle.sum() == 8
    assert gm.obstacle[14:16, 14:16].all() and gm.obstacle[20:22, 14:16].all()
    inflated = flow_to_gridmap(flow, (0, 0, 30, 30), 30, inflate=0.5)
    assert inflated.obstacle.sum() == 32 and inflated.obstacle[13:17, 13:17].all()


def test_cells_outside_the_data_hull_are_counted_obstacles(caplog):
    flow = uniform_flow(x1=20.0, y1=30.0, step=0.5)
    gm = flow_to_gridmap(flow, (0, 0, 25, 25), 25)
    assert gm.provenance["n_no_data_cells"] == 125
    assert gm.provenance["n_pier_cells"] == 0
    assert gm.obstacle[20:].all() and not gm.obstacle[:20].any()
    assert "125 of 625 cells of the window have no flow data and become obstacles" in caplog.text


def test_a_window_a_third_without_data_is_refused():
    flow = uniform_flow(x1=20.0, y1=30.0, step=0.5)
    with pytest.raises(UserError, match=r"300 of 900 cells .* no flow data .more than 25%"):
        flow_to_gridmap(flow, (0, 0, 30, 30), 30)


def test_a_uniform_field_gives_a_uniform_map(tmp_path):
    flow = uniform_flow(speed=1.3)
    gm = flow_to_gridmap(flow, (2, 4, 26, 28), 12, m=3, file="uniform.csv")
    assert gm.shape == (12, 12) and gm.cell_size == 2.0 and gm.origin == (2.0, 4.0)
    np.testing.assert_allclose(gm.u, 1.3, atol=1e-12)
    np.testing.assert_allclose(gm.v, 0.0, atol=1e-12)
    assert not gm.obstacle.any()
    for key in ("flow_source", "file", "window", "n", "m", "inflate", "near", "n_pier_cells",
                "n_no_data_cells", "ndim", "interpolation"):
        assert key in gm.provenance
    gm.save(tmp_path / "g.npz")
    back = load_gridmap(tmp_path / "g.npz")
    assert back.provenance == gm.provenance
    np.testing.assert_array_equal(back.u, gm.u)


def test_rectangular_window_has_square_cells():
    gm = flow_to_gridmap(uniform_flow(), (0, 0, 30, 15), 20)
    assert gm.shape == (20, 10) and gm.cell_size == 1.5


def layered_flow(mesh: bool):
    """A 3D box 0..30 × 0..30 × 0..10 m with u = 0.5 + 0.1 z, w = 0.01 z, one pier column."""
    spacing = 1.0
    if mesh:
        grid = pv.ImageData(dimensions=(31, 31, 11), spacing=(spacing,) * 3) \
            .cast_to_unstructured_grid()
        pts = np.asarray(grid.cell_centers().points)
    else:
        axes = [np.arange(0, 30.1, spacing)] * 2 + [np.arange(0, 10.1, spacing)]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        grid = None
    z = pts[:, 2]
    vel = np.column_stack([0.5 + 0.1 * z, np.zeros(len(z)), 0.01 * z])
    meta = {"ndim": 3, "piers": [{"x": 15.0, "y": 15.0, "d": 2.0}]}
    return FlowField(pts, vel, meta, mesh=grid)


@pytest.mark.parametrize("mesh", [False, True])
def test_3d_layered_field_gives_per_layer_values(mesh):
    flow = layered_flow(mesh)
    gm = flow_to_gridmap(flow, (0, 0, 0, 30, 30, 10), 15, k=5, m=3)
    assert gm.shape == (15, 15, 5) and gm.ndim == 3
    zc = np.array(gm.provenance["z_centres"])
    np.testing.assert_allclose(zc, [1, 3, 5, 7, 9])
    free = ~gm.obstacle
    for layer in range(5):
        f = free[:, :, layer]
        np.testing.assert_allclose(gm.u[:, :, layer][f], 0.5 + 0.1 * zc[layer], atol=1e-9)
        np.testing.assert_allclose(gm.w[:, :, layer][f], 0.01 * zc[layer], atol=1e-9)
    assert np.all(gm.obstacle == gm.obstacle[:, :, :1])
    assert gm.obstacle[7, 7, :].all() and gm.obstacle.sum() == 5
    assert gm.provenance["n_pier_cells"] == 5 and gm.provenance["ndim"] == 3


@pytest.mark.parametrize("kwargs, message", [
    ({"window": (150, 0, 200, 30)}, "x1 = 200 m lies beyond the field's extent (x 0..30 m)"),
    ({"window": (-100, 0, -50, 30)}, "x0 = -100 m lies before the field's extent"),
    ({"window": (0, 0, 50, 50)}, "cells of the window have no flow data"),
    ({"window": (0, 0, 30, 30), "n": 0}, "n (cells along x) must be at least 1"),
    ({"window": (0, 0, 30, 30), "m": 0}, "m (sub-points per cell side) must be at least 1"),
    ({"window": (0, 0, 30, 30), "n": 2.5}, "must be an integer"),
    ({"window": (10, 0, 10, 30)}, "window x1 = 10 m must exceed x0 = 10 m"),
    ({"window": (0, 30, 30, 0)}, "window y1 = 0 m must exceed y0 = 30 m"),
    ({"window": (0, 0, 30)}, "must be 4 numbers"),
    ({"window": (0, 0, 0, 30, 30, 10)}, "needs a 3D flow field"),
    ({"window": (0, 0, 30, 30), "k": 3}, "applies to a 3D window only"),
    ({"window": (0, 0, 30, 30), "inflate": -1}, "inflate must be a non-negative"),
    ({"window": (0, 0, 30, 30), "piers": [(10, 10, 0)]}, "diameter 0 m"),
])
def test_bad_input_raises_one_line_user_error(kwargs, message):
    flow = uniform_flow(step=1.0)
    args = {"n": 30} | kwargs
    with pytest.raises(UserError) as err:
        flow_to_gridmap(flow, file="field.csv", **args)
    text = str(err.value)
    assert message in text and "\n" not in text and text.startswith("field.csv: ")


@pytest.mark.parametrize("kwargs, message", [
    ({"k": 0}, "k (layers) must be at least 1"),
    ({"window": (0, 0, 0, 30, 30, 0)}, "window z1 = 0 m must exceed z0 = 0 m"),
    ({"window": (0, 0, 30, 30)}, "the flow field is 3D"),
    ({"window": (0, 0, 20, 30, 30, 40)}, "z1 = 40 m lies beyond the field's extent (z 0..10 m)"),
])
def test_bad_3d_input_raises_user_error(kwargs, message):
    args = {"window": (0, 0, 0, 30, 30, 10), "n": 15} | kwargs
    with pytest.raises(UserError, match=None) as err:
        flow_to_gridmap(layered_flow(False), **args)
    assert message in str(err.value)


# --- point clouds with holes: a user's export of a mesh's points or cell centres, no cells
#: How far inside a pier's wall a cloud of its mesh points keeps data: the Delaunay triangles
#: between a few consecutive wall points (chords up to HOLE_EDGE_FACTOR wall spacings).
EAR_DEPTH = 0.05
def _clouds(flow):
    """The mesh points and the cell centres, as point clouds (`tests.clouds.mesh_clouds`)."""
    return mesh_clouds(flow, {"source": "test cloud"})


@pytest.fixture(scope="module")
def builtin_meshes():
    from cfd.builtin import solve_builtin
    from cfd.geometry import custom_piers

    return {2: solve_builtin(custom_piers(40, 30, [(15, 15, 2)]), mesh_size=1.0,
                             near_size=0.1, wake=None),
            3: solve_builtin(custom_piers(16, 16, [(8, 8, 2)], height=2.0), mesh_size=1.0,
                             near_size=0.1, wake=None)}


@pytest.mark.parametrize("kind, dv", [("points", 0.01), ("centres", 0.25)])
def test_a_cloud_of_the_builtin_mesh_keeps_the_pier_hole(builtin_meshes, kind, dv):
    """Before: the Delaunay triangulation bridged the pier (a CSV export: 0 obstacles)."""
    flow = builtin_meshes[2]
    cloud = _clouds(flow)[kind]
    for n, wall, inside in ((20, 0.0, 4), (80, 0.15, 52)):     # cell centres in the pier
        mesh = flow_to_gridmap(flow, (5, 5, 25, 25), n, piers=[])
        got = flow_to_gridmap(cloud, (5, 5, 25, 25), n, piers=[])
        assert mesh.obstacle.sum() == inside
        # they differ only in cells within one wall cell of the pier's wall
        c = got.cell_centres()
        off = np.abs(np.hypot(c[..., 0] - 15, c[..., 1] - 15) - 1.0)
        assert np.all(off[got.obstacle != mesh.obstacle] < wall)
        free = ~got.obstacle & ~mesh.obstacle
        assert np.abs(got.speed - mesh.speed)[free].max() < dv
        assert got.provenance["n_no_data_cells"] == got.obstacle.sum()


def test_a_3d_cloud_of_the_builtin_mesh_keeps_the_pier_columns(builtin_meshes):
    flow = builtin_meshes[3]
    window = (4, 4, 0, 12, 12, 2)
    mesh = flow_to_gridmap(flow, window, 8, piers=[])
    got = flow_to_gridmap(_clouds(flow)["points"], window, 8, piers=[])   # centres: benchmarks/
    np.testing.assert_array_equal(got.obstacle, mesh.obstacle)
    assert got.obstacle.sum() == 4 * 2 and got.obstacle[3:5, 3:5].all()
    assert np.abs(got.speed - mesh.speed)[~got.obstacle].max() < 0.01


def test_a_wall_layer_mesh_read_as_a_cloud_loses_no_free_cell_at_the_wall():
    """The single-pier URANS reference's mesh (quad wall layers, first cell 4 mm, aspect ratio
    25 at the wall) with potential flow: its points as a cloud keep every free cell the mesh
    has on 5 cm cells around the pier; the cloud gains only cells inside the wall's polygon."""
    import gzip
    import tempfile
    from pathlib import Path

    import meshio

    msh = Path(__file__).parent.parent / "data" / "references" / "single_u1.2.msh.gz"
    with tempfile.NamedTemporaryFile(suffix=".msh") as fh:
        fh.write(gzip.decompress(msh.read_bytes()))
        fh.flush()
        m = meshio.read(fh.name)
    vol = [c for c in m.cells if c.type in ("wedge", "hexahedron")]
    grid = pv.from_meshio(meshio.Mesh(m.points, vol))
    c = np.asarray(grid.cell_centers().points)
    vel = np.column_stack([*cylinder_velocity(c[:, 0], c[:, 1], xc=30, yc=30), 0 * c[:, 0]])
    flow = FlowField(c, vel, {"ndim": 2}, mesh=grid)
    used = np.asarray(grid.points)[np.unique(grid.cell_connectivity)]
    xy = np.unique(np.round(used[:, :2], 9), axis=0)
    cloud = FlowField(xy, np.column_stack([*cylinder_velocity(xy[:, 0], xy[:, 1], xc=30, yc=30),
                                           0 * xy[:, 0]]), {"ndim": 2})
    window = (28, 28, 32, 32)
    mesh_map = flow_to_gridmap(flow, window, 80, piers=[])
    got = flow_to_gridmap(cloud, window, 80, piers=[])
    assert not (got.obstacle & ~mesh_map.obstacle).any()
    c = got.cell_centres()
    depth = 1.0 - np.hypot(c[..., 0] - 30, c[..., 1] - 30)
    assert depth[mesh_map.obstacle & ~got.obstacle].max() < EAR_DEPTH
    free = ~got.obstacle & ~mesh_map.obstacle
    assert np.abs(got.speed - mesh_map.speed)[free].max() < 0.05 * U0


@pytest.mark.parametrize("aspect", [1, 10, 100])
def test_a_lattice_and_a_random_cloud_without_a_hole_lose_nothing(aspect):
    from scipy.spatial import Delaunay

    from cfd.resample import FlowSampler, hole_simplices

    x, y = np.meshgrid(np.arange(40.0), np.arange(40.0) / aspect)
    lattice = np.column_stack([x.ravel(), y.ravel()])
    assert not hole_simplices(lattice, Delaunay(lattice).simplices).any()
    bank = lattice[(lattice[:, 0] < 20) | (lattice[:, 1] < 20 / aspect)]     # an L: concave
    flow = FlowField(bank, np.ones((len(bank), 2)), {"ndim": 2})
    has = np.isfinite(FlowSampler(flow)(np.array([[10, 30 / aspect], [30, 10 / aspect],
                                                  [30, 30 / aspect], [25, 25 / aspect]])))
    assert has.all(axis=1).tolist() == [True, True, False, False]
    for nd in (2, 3):
        pts = np.random.default_rng(aspect + nd).uniform(0, 1, (2000, nd))
        simp = Delaunay(pts).simplices
        centre = pts[simp].mean(axis=1)
        inner = np.all((centre > 0.1) & (centre < 0.9), axis=1)
        assert not hole_simplices(pts, simp)[inner].any()


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), hole=st.booleans())
def test_a_random_cloud_has_no_data_in_its_hole_only(seed, hole):
    """A random cloud (spacing about 0.5 m) with or without a 3 m circular hole whose wall is
    sampled (as a CFD export's wall is, here every 0.25 m): no point outside the hole loses its
    data, the hole's core has none."""
    from cfd.resample import FlowSampler

    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 20, (1500, 2))
    centre, radius = rng.uniform(8, 12, 2), 3.0
    if hole:
        pts = pts[np.hypot(*(pts - centre).T) > radius]
        t = rng.uniform(0, 2 * np.pi) + np.arange(75) * 2 * np.pi / 75
        pts = np.vstack([pts, centre + radius * np.column_stack([np.cos(t), np.sin(t)])])
    flow = FlowField(pts, np.column_stack([np.ones(len(pts)), np.zeros(len(pts))]),
                     {"ndim": 2})
    q = np.stack(np.meshgrid(np.linspace(2, 18, 81), np.linspace(2, 18, 81)), -1).reshape(-1, 2)
    has = np.isfinite(FlowSampler(flow)(q)).all(axis=1)
    rq = np.hypot(*(q - centre).T)
    assert has[rq > radius].all()
    assert has[rq < radius / 3].all() == (not hole)
    assert hole == (not has[rq < radius / 3].any())


def test_a_gridmap_without_piers_says_so_once(caplog):
    flow = uniform_flow()
    flow_to_gridmap(flow, (0, 0, 30, 30), 30)
    assert caplog.text.count("no piers given") == 1
    caplog.clear()
    flow_to_gridmap(uniform_flow(piers=[(15, 15, 2)]), (0, 0, 30, 30), 30)
    assert "no piers given" not in caplog.text
