"""The shared grid map: Eq. 1 numbering, text/npz/csv files, and the errors a user can make."""

import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap, load_gridmap, parse_text_map


@given(st.integers(1, 12), st.integers(1, 12), st.integers(1, 4), st.data())
def test_eq1_round_trip(nx, ny, nz, data):
    shape = (nx, ny) if nz == 1 else (nx, ny, nz)
    gm = GridMap(np.zeros(shape, bool))
    num = data.draw(st.integers(0, gm.n_cells - 1))
    coords = gm.coords(num)
    assert gm.in_bounds(coords)
    assert gm.number(coords) == num


def test_eq1_matches_the_paper_numbering():
    gm = GridMap(np.zeros((20, 20), bool))
    # numbered left to right, bottom to top: Nx = mod(Num, X) + 1, Ny = fix(Num / X) + 1
    assert tuple(gm.coords(0)) == (1, 1)
    assert tuple(gm.coords(19)) == (20, 1)
    assert tuple(gm.coords(20)) == (1, 2)
    assert tuple(gm.coords(399)) == (20, 20)


def test_eq1_on_a_non_square_grid():
    gm = GridMap(np.zeros((5, 3), bool))          # X = 5 columns, Y = 3 rows
    assert tuple(gm.coords(7)) == (3, 2)          # Nx = mod(7, 5) + 1, Ny = fix(7 / 5) + 1
    assert gm.number((5, 3)) == 14


def test_text_map_top_row_first():
    gm = parse_text_map("#..\n...\n..#\n")
    assert gm.shape == (3, 3)
    assert gm.is_obstacle((1, 3)) and gm.is_obstacle((3, 1))
    assert gm.obstacle.sum() == 2
    assert parse_text_map("1 0 0\n0 0 0\n0 0 1").obstacle.tolist() == gm.obstacle.tolist()


@pytest.mark.parametrize("text, message", [
    ("", "empty"),
    ("...\n..\n...", "line 2 has 2 cells, expected 3"),
    ("..x\n...", "character 'x'"),
])
def test_bad_text_maps(text, message):
    with pytest.raises(UserError, match=message):
        parse_text_map(text, "m.txt")


def test_unreadable_and_missing_files(tmp_path):
    with pytest.raises(UserError, match="no such map file"):
        load_gridmap(tmp_path / "absent.txt")
    binary = tmp_path / "b.txt"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(UserError, match="not a text map"):
        load_gridmap(binary)
    bad_npz = tmp_path / "b.npz"
    bad_npz.write_bytes(b"not a zip")
    with pytest.raises(UserError, match=r"not an \.npz archive \(numpy\.savez writes one"):
        load_gridmap(bad_npz)


def test_check_cell():
    gm = parse_text_map("#..\n...\n...")
    assert gm.check_cell((2, 2)) == (2, 2)
    with pytest.raises(UserError, match="outside"):
        gm.check_cell((4, 1), "goal")
    with pytest.raises(UserError, match="on an obstacle"):
        gm.check_cell((1, 3), "start")


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_flow_map_round_trip(tmp_path, suffix):
    rng = np.random.default_rng(1)
    gm = GridMap(rng.random((4, 3)) < 0.3, cell_size=0.5, origin=(10.0, -2.0),
                 u=rng.normal(size=(4, 3)), v=rng.normal(size=(4, 3)))
    gm.save(tmp_path / f"m{suffix}")
    back = load_gridmap(tmp_path / f"m{suffix}")
    assert back.shape == gm.shape
    assert np.array_equal(back.obstacle, gm.obstacle)
    np.testing.assert_allclose(back.u, gm.u, rtol=1e-5)
    np.testing.assert_allclose(back.angle_deg, np.degrees(np.arctan2(gm.v, gm.u)), rtol=1e-4)
    assert back.cell_size == pytest.approx(0.5)
    np.testing.assert_allclose(back.origin, (10.0, -2.0))
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


def test_paper_static_maps_load():
    for name, n in (("grid20", 20), ("grid30", 30)):
        gm = load_gridmap(f"config/maps/{name}.txt")
        assert gm.shape == (n, n)
        assert not gm.is_obstacle((1, 1)) and not gm.is_obstacle((n, n))


@pytest.mark.parametrize("name, text", [
    ("flow.vtu", '<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid">\n'),
    ("fluent.txt", "nodenumber, x-coordinate, y-coordinate, x-velocity\n1, 0, 0, 1\n"),
    ("post.csv", "\n[Name]\nPlane 1\n\n[Data]\nX [ m ], Y [ m ], Velocity u [ m s^-1 ]\n"),
    ("pv.csv", '"U:0","U:1","U:2","Points:0","Points:1","Points:2"\n1,0,0,0,0,0\n'),
])
def test_a_flow_field_given_as_a_map_says_how_to_make_one(tmp_path, name, text):
    """A flow field or CFD export handed to `plan` (red team: 'line 1 has the character
    '<?xml''): one line saying what it is and the command that makes a grid map of it."""
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(UserError, match=r"not a grid map; make one with `pierpath gridmap"):
        load_gridmap(path)


def test_a_mesh_given_as_a_map_says_to_compute_its_flow_first(tmp_path):
    path = tmp_path / "m.msh"
    path.write_bytes(b"$MeshFormat\n4.1 1 8\n")
    with pytest.raises(UserError, match=r"m\.msh: a mesh, not a grid map; compute its flow "
                                        r"with `pierpath flow --mesh"):
        load_gridmap(path)


def test_a_csv_map_keeps_its_grid_and_current_far_from_the_origin(tmp_path):
    """The CSV's centres and currents carry round-trip decimals: a UTM-like origin, cells of
    60/7 m and a current a hair under vmax come back as they were (with 6 digits the cell
    size came back 1.111 m for 1 m, and −1.2999996 m/s became −1.3)."""
    shape = (10, 10)
    g = GridMap(obstacle=np.zeros(shape, bool), u=np.full(shape, -1.2999996),
                v=np.zeros(shape), cell_size=60 / 7, origin=(500000.0, 4000000.0))
    g.save(tmp_path / "m.csv")
    back = load_gridmap(tmp_path / "m.csv")
    assert back.cell_size == pytest.approx(g.cell_size, rel=1e-12)
    assert np.allclose(back.origin, g.origin, rtol=0, atol=1e-9)
    assert np.array_equal(back.u, g.u) and np.array_equal(back.v, g.v)


@pytest.mark.parametrize("text, message", [
    ("ix,iy,x,y,u,obstacle\n1,1,.5,.5,1,0\n2,1,1.5,.5,1,0\n1,2,.5,1.5,1,0\n2,2,1.5,1.5,1,0\n",
     "has column(s) u of the current but not v"),
    ("ix,iy,x,y,obstacle\n1,1,1,.5,0\n2,1,3,.5,0\n1,2,1,1.5,0\n2,2,3,1.5,0\n",
     "the cell centres are 2 m along x and 1 m along y apart"),
    ("ix,iy,u,v,speed,obstacle\n1,1,1,0,nan,0\n2,1,1,0,1,0\n1,2,1,0,1,0\n2,2,1,0,1,0\n",
     "line 2, column 'speed': not a finite number"),
    ("ix,iy,u,v,speed,obstacle\n1,1,1,0,2,0\n2,1,1,0,1,0\n1,2,1,0,1,0\n2,2,1,0,1,0\n",
     "line 2: speed 2 is not the speed of its current (1 m/s)"),
])
def test_csv_map_mistakes_are_refused(tmp_path, text, message):
    (tmp_path / "m.csv").write_text(text)
    with pytest.raises(UserError, match=re.escape(message)):
        load_gridmap(tmp_path / "m.csv")


def test_a_3d_csv_map_may_leave_w_out(tmp_path):
    """w = 0 then, as for an .npz without w and GridMap itself (review: refused for a while)."""
    rows = ["ix,iy,iz,u,v,obstacle"] + [f"{i},{j},{k},1,0,0" for k in (1, 2) for j in (1, 2)
                                        for i in (1, 2)]
    (tmp_path / "m.csv").write_text("\n".join(rows) + "\n")
    g = load_gridmap(tmp_path / "m.csv")
    assert g.ndim == 3 and g.has_flow
    assert np.array_equal(g.velocity[..., 0], np.ones((2, 2, 2)))
    assert not g.velocity[..., 2].any()
