"""cfd.mesh: gmsh geometry, physical groups, sizes, files, errors, extrusions."""

from __future__ import annotations

import gmsh
import meshio
import numpy as np
import pytest

from cfd import boundaries
from cfd.geometry import custom_piers, tandem_piers
from cfd.mesh import build_geometry, cell_sizes, mesh_domain
from pierpath.ground.errors import UserError


@pytest.fixture
def small():
    return custom_piers(20.0, 12.0, [(6.0, 6.0, 1.0), (9.0, 6.0, 1.0)])


def _groups(path):
    m = meshio.read(path)
    return m, {name: tuple(v) for name, v in m.field_data.items()}


def test_build_geometry_groups_without_meshing(small):
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("t")
        info = build_geometry(small, 1.0)
        names = {gmsh.model.getPhysicalName(d, t) for d, t in gmsh.model.getPhysicalGroups()}
        assert names == {"inlet", "outlet", "sides", "piers", "fluid"}
        assert len(info["inlet"]) == 1 and len(info["outlet"]) == 1
        assert len(info["sides"]) == 2 and len(info["piers"]) == 2
        assert gmsh.model.mesh.getNodes()[0].size == 0  # nothing generated
    finally:
        gmsh.finalize()


def test_mesh_2d_files_groups_and_sizes(small, tmp_path):
    msh, vtu = tmp_path / "m.msh", tmp_path / "m.vtu"
    info = mesh_domain(small, 1.0, near_size=0.05, msh_path=msh, vtu_path=vtu)
    assert not gmsh.isInitialized()
    assert info.ndim == 2 and info.n_cells > 1000 and msh.is_file() and vtu.is_file()
    m, groups = _groups(msh)
    assert set(groups) == {"inlet", "outlet", "sides", "piers", "fluid"}
    assert groups["fluid"][1] == 2 and groups["piers"][1] == 1
    tri = m.get_cells_type("triangle")
    assert len(tri) == info.n_cells
    assert meshio.read(vtu).get_cells_type("triangle").shape == tri.shape
    # refinement: small cells at the walls, big ones far away
    h = cell_sizes(info.mesh)
    assert info.min_size == pytest.approx(h.min())
    assert 0.03 < info.min_size < 0.08 and 0.8 < info.max_size < 1.6
    # every wall node lies on a pier circle
    lines = m.cells_dict["line"]
    wall_nodes = np.unique(lines)
    r = np.min([np.hypot(m.points[wall_nodes, 0] - x, m.points[wall_nodes, 1] - 6.0)
                for x in (6.0, 9.0)], axis=0)
    on_wall = r < 0.6
    assert on_wall.sum() > 2 * np.pi * 0.5 / 0.05  # at least the wall resolution, 2 piers
    assert np.allclose(r[on_wall], 0.5, atol=1e-9)


def test_msh_version_and_determinism(small, tmp_path):
    a, b = tmp_path / "a.msh", tmp_path / "b.msh"
    mesh_domain(small, 1.0, msh_path=a, msh_version=2.2)
    mesh_domain(small, 1.0, msh_path=b, msh_version=2.2)
    assert a.read_text().splitlines()[1].startswith("2.2")
    assert a.read_bytes() == b.read_bytes()


def test_mesh_3d_prisms_and_groups(tmp_path):
    dom = custom_piers(20.0, 12.0, [(6.0, 6.0, 1.0)], height=3.0)
    msh = tmp_path / "m3.msh"
    info = mesh_domain(dom, 1.5, near_size=0.2, layers=4, msh_path=msh)
    m, groups = _groups(msh)
    assert {"bottom", "top", "inlet", "outlet", "sides", "piers", "fluid"} <= set(groups)
    assert groups["fluid"][1] == 3
    wedges = m.get_cells_type("wedge")
    assert info.ndim == 3 and len(wedges) == info.n_cells
    assert len(wedges) % 4 == 0
    z = np.unique(np.round(m.points[:, 2], 9))
    assert np.allclose(z, np.linspace(0.0, 3.0, 5))


def test_one_cell_thick_slab_for_openfoam(small, tmp_path):
    msh = tmp_path / "slab.msh"
    info = mesh_domain(small, 1.0, thickness=0.5, recombine=True, msh_path=msh,
                       msh_version=2.2)
    m, groups = _groups(msh)
    assert {"front", "back", "inlet", "outlet", "sides", "piers", "fluid"} <= set(groups)
    assert "bottom" not in groups
    assert len(m.get_cells_type("hexahedron")) + len(m.get_cells_type("wedge")) == info.n_cells
    assert np.allclose(np.unique(np.round(m.points[:, 2], 9)), [0.0, 0.5])


def test_split_keeps_size_distribution():
    dom = custom_piers(30.0, 20.0, [(10.0, 10.0, 2.0)])
    direct = mesh_domain(dom, 0.5, split=False)
    split = mesh_domain(dom, 0.5, split=True)
    assert abs(split.n_cells / direct.n_cells - 1) < 0.25
    assert split.min_size == pytest.approx(direct.min_size, rel=0.3)


def test_split_is_gmsh_refine(small, tmp_path):
    """The numpy split gives gmsh's own refinement: the same nodes (new wall nodes on the
    circles), the same triangles, the same boundary lines, each group kept in the file."""
    from cfd.mesh import _collect

    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("t")
        build_geometry(small, 1.0, near_size=0.2)
        gmsh.model.mesh.generate(2)
        gmsh.model.mesh.refine()
        ref = _collect(2)
    finally:
        gmsh.finalize()
    got = mesh_domain(small, 0.5, near_size=0.1, split=True, msh_path=tmp_path / "s.msh")

    def signature(points, tri):
        nodes = np.unique(np.round(points[:, :2], 9), axis=0)
        cents = np.unique(np.round(points[tri][:, :, :2].mean(axis=1), 9), axis=0)
        return nodes, cents

    for a, b in zip(signature(ref.points, ref.cells_dict["triangle"]),
                    signature(got.mesh.points, got.mesh.cells_dict["triangle"]), strict=True):
        assert a.shape == b.shape and np.allclose(a, b, atol=1e-9)
    m, groups = _groups(tmp_path / "s.msh")
    assert set(groups) == {"inlet", "outlet", "sides", "piers", "fluid"}
    lines = np.concatenate([c.data for c in m.cells if c.type == "line"])
    pts = m.points[np.unique(lines)]
    r = np.min([np.hypot(pts[:, 0] - p.x, pts[:, 1] - p.y) - p.r for p in small.piers], axis=0)
    on_wall = np.abs(r) < 0.05
    assert on_wall.sum() > 40 and np.abs(r[on_wall]).max() < 1e-12
    tri = m.cells_dict["triangle"]
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, count = np.unique(edges, axis=0, return_counts=True)
    assert len(lines) == np.sum(count == 1)


@pytest.mark.parametrize("kwargs, match", [
    ({"mesh_size": 0.0}, "mesh_size must be positive"),
    ({"mesh_size": -1.0}, "mesh_size must be positive"),
    ({"mesh_size": 1.0, "near_size": 0.0}, "near_size must be positive"),
    ({"mesh_size": 1.0, "near_radius": -2.0}, "near_radius must be positive"),
    ({"mesh_size": 1.0, "near_size": 0.4}, "too coarse .* pier 1"),
    ({"mesh_size": 0.4, "near_size": 1.0}, "mesh_size 0.4 m is too coarse .* pier 1"),
])
def test_bad_sizes_raise_and_write_nothing(small, tmp_path, kwargs, match):
    with pytest.raises(UserError, match=match):
        mesh_domain(small, msh_path=tmp_path / "m.msh", vtu_path=tmp_path / "m.vtu", **kwargs)
    assert list(tmp_path.iterdir()) == []
    assert not gmsh.isInitialized()


def test_paper_tandem_mesh_count():
    info = mesh_domain(tandem_piers(), 2.0)
    assert 4000 < info.n_cells < 12000


# ------------------------------------------------------------------------- boundaries
def test_boundary_rule_on_boxes():
    """One rule for gmsh entities and FV faces: flat-in-x at 0 / length, flat-in-y at a side,
    flat-in-z (layered only) at the bed or the top, anything else a pier wall."""
    dom = custom_piers(20.0, 12.0, [(6.0, 6.0, 1.0)])
    lo = np.array([[0, 2, 0], [20, 0, 0], [3, 0, 0], [3, 12, 0], [5.5, 5.5, 0], [0, 0, 0],
                   [0, 0, 3], [10, 0, 0]], dtype=float)
    hi = np.array([[0, 4, 3], [20, 12, 3], [5, 0, 3], [5, 12, 3], [6.5, 6.5, 3],
                   [20, 12, 0], [20, 12, 3], [10, 12, 3]], dtype=float)
    want = [boundaries.INLET, boundaries.OUTLET, boundaries.SIDE, boundaries.SIDE,
            boundaries.PIER, boundaries.BOTTOM, boundaries.TOP, boundaries.PIER]
    assert boundaries.classify_boxes(lo, hi, dom, layered=True).tolist() == want
    # in a plane mesh a face midpoint is a degenerate box; nothing is bottom or top
    plane = boundaries.classify_boxes(lo[:5, :2], lo[:5, :2], dom)
    assert plane.tolist() == [*want[:4], boundaries.PIER]
    # within the tolerance, not beyond it
    tol = boundaries.tolerance(dom)
    near = np.array([[0.5 * tol, 3.0], [2 * tol, 3.0]])
    assert boundaries.classify_boxes(near, near, dom).tolist() == [boundaries.INLET,
                                                                    boundaries.PIER]


def test_slab_groups_are_the_3d_groups_renamed(small, tmp_path):
    slab, msh = tmp_path / "s.msh", tmp_path / "t.msh"
    mesh_domain(small, 1.0, thickness=0.5, msh_path=slab)
    mesh_domain(custom_piers(small.length, small.width, [(p.x, p.y, p.d) for p in small.piers],
                             height=0.5), 1.0, layers=1, msh_path=msh)
    _, a = _groups(slab)
    _, b = _groups(msh)
    assert sorted(a, key=a.get) == ["inlet", "outlet", "sides", "piers", "back", "front", "fluid"]
    assert sorted(b, key=b.get) == ["inlet", "outlet", "sides", "piers", "bottom", "top", "fluid"]
    assert [a[n][1] for n in sorted(a, key=a.get)] == [2] * 6 + [3]
