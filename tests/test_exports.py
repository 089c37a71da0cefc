"""Readers of users' CFD exports (cfd.exports): formats, detection, units, bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cfd.artifact import read_flow, write_flow
from cfd.exports import FORMATS, detect_format, read_export
from pierpath.ground.errors import UserError
from tests.limits import time_limit

DATA = Path(__file__).parent / "data"


def potential(x, y, u0=1.2, a=1.0, xc=30.0, yc=30.0):
    """The potential flow past a cylinder the sample files were written from."""
    dx, dy = x - xc, y - yc
    r2 = dx * dx + dy * dy
    return u0 * (1 - a * a * (dx * dx - dy * dy) / r2**2), -u0 * 2 * a * a * dx * dy / r2**2


@pytest.mark.parametrize(("name", "fmt"), [
    ("fluent_ascii.csv", "fluent"), ("cfdpost_plane.csv", "cfdpost"),
    ("paraview_points.csv", "paraview"), ("plain_xyuv.csv", "paraview")])
def test_text_formats_read_the_same_2d_field(name, fmt):
    flow = read_export(DATA / name)
    assert flow.metadata["format"] == fmt
    assert flow.metadata["source"] == "export"
    assert flow.metadata["file"] == str(DATA / name)
    assert flow.metadata["ndim"] == 2
    assert flow.points.shape == (24, 3)
    assert np.all(flow.points[:, 2] == 0)
    u, v = potential(flow.points[:, 0], flow.points[:, 1])
    np.testing.assert_allclose(flow.velocity[:, 0], u, atol=1e-5)
    np.testing.assert_allclose(flow.velocity[:, 1], v, atol=1e-5)
    assert np.all(flow.velocity[:, 2] == 0)


def test_cfdpost_converts_mm_and_cm_per_s():
    flow = read_export(DATA / "cfdpost_plane.csv")
    assert flow.points[0, :2].tolist() == [26.0, 26.0]          # 2.6e4 mm
    assert flow.velocity[0, 0] == pytest.approx(1.2)             # 120 cm/s


def test_cfdpost_locations_exported_together_are_all_read(tmp_path):
    """CFD-Post writes a [Name]/[Data] pair per location (and [Faces] after each): the second
    plane was silently dropped; other columns in a later section are refused."""
    header = "X [ m ], Y [ m ], Z [ m ], Velocity u [ m s^-1 ], Velocity v [ m s^-1 ]\n"

    def block(name, xs, head=header):
        rows = "".join(f"{x}, {y}, 0, {1 + 0.1 * x}, 0\n" for y in range(3) for x in xs)
        return f"[Name]\n{name}\n\n[Data]\n{head}{rows}\n[Faces]\n0, 1, 4, 3\n\n"

    path = tmp_path / "planes.csv"
    path.write_text("\n" + block("Plane left", range(3)) + block("Plane right", range(3, 6)))
    flow = read_export(path)
    assert len(flow.points) == 18 and sorted(set(flow.points[:, 0])) == list(range(6))
    np.testing.assert_allclose(flow.velocity[:, 0], 1 + 0.1 * flow.points[:, 0])
    path.write_text("\n" + block("Plane left", range(3))
                    + block("Plane right", range(3, 6), header.replace("[ m ]", "[ mm ]")))
    with pytest.raises(UserError, match=r"planes\.csv: the \[Data\] section at line 23 has other "
                                        r"columns than the first \(line 5\)"):
        read_export(path)


@pytest.mark.parametrize("encoding, cut", [("utf-8", True), ("cp1252", False)])
def test_a_non_ascii_location_name_is_detected(tmp_path, encoding, cut):
    """Detection reads the first 4096 bytes: a UTF-8 'é' cut there, or a Windows code page
    (which the reader itself accepts), was refused as 'not a text file (not UTF-8)'."""
    text = (DATA / "cfdpost_plane.csv").read_text().replace("Plane 1", "Coupe à mi-hauteur")
    if cut:
        at = text.index("à")
        text = text[:at] + "x" * (4095 - len(text[:at].encode())) + text[at:]
        assert text.encode(encoding)[4095:4097] == "à".encode()
    path = tmp_path / "coupe.csv"
    path.write_bytes(text.encode(encoding))
    flow = read_export(path)
    assert flow.metadata["format"] == "cfdpost" and len(flow.points) == 24


def test_cfdpost_blank_lines_between_rows_read_in_linear_time(tmp_path):
    """CR CR LF line endings (a CRLF file converted again) put a blank line after every row:
    each blank line rescanned the rest of the file (40k rows took 48 s). A long run of commas
    cost as much in the trailing-comma regex."""
    import time

    rows = "".join(f"{x}, {y}, 0, 1.2, 0.1\n" for y in range(150) for x in range(200))
    text = ("\n[Name]\nPlane 1\n\n[Data]\nX [ m ], Y [ m ], Z [ m ], Velocity u [ m s^-1 ], "
            "Velocity v [ m s^-1 ]\n" + rows + "\n[Faces]\n0, 1, 2\n")
    path = tmp_path / "crcrlf.csv"
    path.write_bytes(text.replace("\n", "\r\r\n").encode() + b"," * 50_000 + b"x\r\n")
    t0 = time.perf_counter()
    flow = read_export(path)
    assert time.perf_counter() - t0 < 10
    assert len(flow.points) == 30_000 and np.all(flow.velocity[:, 0] == 1.2)


def test_fluent_3d_cellnumber_export():
    flow = read_export(DATA / "fluent_3d.csv")
    assert flow.metadata["ndim"] == 3
    assert sorted(set(flow.points[:, 2])) == [1.0, 3.0]
    np.testing.assert_allclose(flow.velocity[:, 2], 0.01 * flow.points[:, 2])


def test_paraview_tsv_is_read_like_its_csv(tmp_path):
    """ParaView's Save Data writes tabs for a .tsv name (strings quoted, as in its CSV)."""
    csv_text = (DATA / "paraview_points.csv").read_text()
    path = tmp_path / "plane.tsv"
    path.write_text("".join(ln.replace(",", "\t") + "\n" for ln in csv_text.splitlines()))
    flow, expect = read_export(path), read_export(DATA / "paraview_points.csv")
    assert flow.metadata["format"] == "paraview"
    np.testing.assert_array_equal(flow.points, expect.points)
    np.testing.assert_array_equal(flow.velocity, expect.velocity)
    path.write_text('"Points:0"\t"Points:1"\t"U:0"\t"U:1"\t"Block Name"\n'
                    '0\t0\t1\t0\t"block 1"\n1\t0\t1\t0\t"block 1"\n0\t1\t1\t0\t"block 1"\n')
    assert len(read_export(path, "paraview").points) == 3
    # the rows are split as the header is: a comma inside a quoted string is no delimiter
    path.write_text(path.read_text().replace('"block 1"', '"inlet, left"'))
    assert len(read_export(path, "paraview").points) == 3


def test_vtk_cell_data_named_velocity():
    flow = read_export(DATA / "quads_cells.vtk")
    assert flow.metadata["format"] == "vtk"
    np.testing.assert_allclose(flow.points[:, :2], [[0.5, 0.5], [1.5, 0.5]])
    np.testing.assert_allclose(flow.velocity, [[1.2, 0, 0], [1.5, 0.1, 0]], rtol=1e-6)
    assert flow.mesh is not None and flow.mesh.n_cells == 2


def test_vtu_point_data_u():
    flow = read_export(DATA / "cloud_points.vtu")
    assert flow.mesh is None
    np.testing.assert_allclose(flow.points[3], [33, 30, 0])
    np.testing.assert_allclose(flow.velocity[1], [1.3, 0.05, 0])


def test_vtk_xml_named_by_its_content(tmp_path):
    """The type of a VTK XML file under another name (or a .vti) comes from <VTKFile type=…>,
    not from its header_type="UInt64" attribute (which made every such file 'unknown')."""
    import pyvista as pv

    grid = pv.ImageData(dimensions=(4, 3, 1), spacing=(1.0, 1.0, 1.0))
    grid.point_data["U"] = np.tile([1.2, 0.1, 0.0], (grid.n_points, 1))
    grid.save(tmp_path / "image.vti")
    grid.cast_to_unstructured_grid().save(tmp_path / "grid.vtu")
    (tmp_path / "grid.vtu").rename(tmp_path / "grid.xml")
    for name in ("image.vti", "grid.xml"):
        assert b'header_type="UInt' in (tmp_path / name).read_bytes()[:300]
        flow = read_export(tmp_path / name)
        assert flow.metadata["format"] == "vtk" and len(flow.points) == 12
        np.testing.assert_allclose(flow.velocity[:, 0], 1.2)


def test_openfoam_case_folder_and_controldict():
    flow = read_export(DATA / "openfoam_case")
    assert flow.metadata["format"] == "openfoam" and flow.metadata["ndim"] == 2
    order = np.lexsort((flow.points[:, 0], flow.points[:, 1]))
    np.testing.assert_allclose(flow.points[order, :2],
                               [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [0.5, 1.5], [1.5, 1.5],
                                [2.5, 1.5]])
    np.testing.assert_allclose(flow.velocity[order, 0], [1.0, 1.1, 1.2, 1.3, 1.4, 1.5],
                               rtol=1e-6)
    again = read_export(DATA / "openfoam_case" / "system" / "controlDict")
    np.testing.assert_allclose(again.velocity, flow.velocity)


def test_detection_uses_content_not_suffix(tmp_path):
    for name, fmt in [("fluent_ascii.csv", "fluent"), ("cfdpost_plane.csv", "cfdpost"),
                      ("paraview_points.csv", "paraview"), ("cloud_points.vtu", "vtk"),
                      ("quads_cells.vtk", "vtk")]:
        copy = tmp_path / (name + ".txt")
        shutil.copy(DATA / name, copy)
        assert detect_format(copy) == fmt
        assert read_export(copy).metadata["format"] == fmt


def test_round_trip_through_the_canonical_artifact(tmp_path):
    for name in ("cfdpost_plane.csv", "quads_cells.vtk"):
        flow = read_export(DATA / name)
        write_flow(tmp_path / "flow.vtu", flow)
        back = read_flow(tmp_path / "flow.vtu")
        np.testing.assert_allclose(back.velocity, flow.velocity)
        assert back.metadata["format"] == flow.metadata["format"]


def test_formats_tuple():
    assert FORMATS == ("auto", "fluent", "cfdpost", "paraview", "vtk", "openfoam")


# ------------------------------------------------------------------------------- bad input

def write(tmp_path, text, name="f.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_missing_columns_are_named(tmp_path):
    path = write(tmp_path, "nodenumber, x-coordinate, y-coordinate, x-velocity\n1, 0, 0, 1\n")
    with pytest.raises(UserError, match=r"f\.csv: missing column 'y-velocity'"):
        read_export(path)
    path = write(tmp_path, "[Data]\nX [ m ], Velocity u [ m s^-1 ]\n0, 1\n", "p.csv")
    with pytest.raises(UserError, match=r"p\.csv: missing columns 'Y', 'Velocity v'"):
        read_export(path)


def test_paraview_csv_with_half_of_the_columns_names_the_missing_ones(tmp_path):
    """Speed only (U_Magnitude), or cell data (ParaView then writes no Points columns): the
    missing columns are named, not 'unknown export format'."""
    path = write(tmp_path, '"Points:0","Points:1","Points:2","U_Magnitude"\n0,0,0,1\n1,0,0,1\n')
    with pytest.raises(UserError, match=r"f\.csv: missing columns 'U:0 \(or u\)', 'U:1 \(or v\)' "
                                        r"\(columns found: Points:0, .*U_Magnitude\)"):
        read_export(path)
    path = write(tmp_path, '"U:0","U:1","U:2","p","vtkOriginalIndices"\n1,0,0,0,0\n1,0,0,0,1\n')
    with pytest.raises(UserError, match=r"missing columns 'Points:0 \(or x\)', 'Points:1 \(or y\)'"
                                        r".*no coordinates with cell data"):
        read_export(path)


def test_nan_and_inf_are_counted_with_the_first_line(tmp_path):
    path = write(tmp_path, "x,y,u,v\n0,0,1,0\n1,0,nan,0\n2,0,1,0\n3,0,1,inf\n")
    with pytest.raises(UserError, match=r"2 row\(s\) with NaN or infinite values, the first at "
                                        r"line 3"):
        read_export(path)


def test_empty_file(tmp_path):
    with pytest.raises(UserError, match="empty"):
        read_export(write(tmp_path, ""))
    with pytest.raises(UserError, match="empty"):
        read_export(write(tmp_path, "  \n\n"))


def test_header_without_rows(tmp_path):
    with pytest.raises(UserError, match="no data rows"):
        read_export(write(tmp_path, '"Points:0","Points:1","U:0","U:1"\n'))


def test_truncated_file(tmp_path):
    text = (DATA / "fluent_ascii.csv").read_text()
    path = write(tmp_path, text[: text.index("\n", 300) - 20])
    with pytest.raises(UserError, match=r"line \d+ has \d values, expected 7 \(truncated"):
        read_export(path)
    with pytest.raises(UserError, match="no header line"):
        read_export(write(tmp_path, "[Name]\nPlane 1\n\n[Data]\n"), "cfdpost")


def test_a_row_longer_than_the_header_is_not_called_truncated(tmp_path):
    path = write(tmp_path, "x,y,u,v\n0,0,1,0,\n1,0,1,0,\n")
    with pytest.raises(UserError, match=r"line 2 has 5 values, expected 4 \(more than the "
                                        r"header names: a trailing comma"):
        read_export(path)


def test_duplicate_points_are_merged_or_refused_if_they_differ(tmp_path):
    """Two CFD-Post locations sharing an edge repeat its points with the same values: merged;
    a point given two velocities is refused, naming both."""
    path = write(tmp_path, "x,y,u,v\n0,0,1,0\n1,0,1,0\n0,0,1,0\n0,1,2,0\n2,0,1,0\n")
    flow = read_export(path)
    assert flow.points[:, :2].tolist() == [[0, 0], [1, 0], [0, 1], [2, 0]]
    assert flow.metadata["duplicates_merged"] == 1
    path = write(tmp_path, "x,y,u,v\n0,0,1,0\n1,0,1,0\n0,0,1,0\n1,0,2,0\n2,0,1,0\n0,0,3,0\n")
    with pytest.raises(UserError, match=r"f\.csv: 2 duplicate point\(s\) with another velocity "
                                        r"than an earlier sample at the same coordinates, the "
                                        r"first at line 5: \(1, 0, 0\) m has U = \(2, 0, 0\) m/s "
                                        r"there and \(1, 0, 0\) m/s at line 3$"):
        read_export(path)


def test_cfdpost_locations_sharing_an_edge_are_merged(tmp_path):
    header = "X [ m ], Y [ m ], Z [ m ], Velocity u [ m s^-1 ], Velocity v [ m s^-1 ]\n"

    def block(name, xs):
        rows = "".join(f"{x}, {y}, 0, {1 + 0.1 * x}, {0.01 * y}\n" for y in range(3) for x in xs)
        return f"[Name]\n{name}\n\n[Data]\n{header}{rows}\n"

    path = tmp_path / "planes.csv"
    path.write_text(block("left", range(4)) + block("right", range(3, 6)))   # x = 3 shared
    flow = read_export(path)
    assert len(flow.points) == 18 and flow.metadata["duplicates_merged"] == 3


def test_not_a_number(tmp_path):
    with pytest.raises(UserError, match=r"line 3, column 'u': not a number 'fast'"):
        read_export(write(tmp_path, "x,y,u,v\n0,0,1,0\n1,0,fast,0\n"))


def test_unknown_format(tmp_path):
    with pytest.raises(UserError, match="unknown export format"):
        read_export(write(tmp_path, "temperature,pressure\n1,2\n"))
    with pytest.raises(UserError, match="unknown export format 'tecplot'"):
        read_export(DATA / "plain_xyuv.csv", fmt="tecplot")


@pytest.mark.parametrize("head, body", [("x,y,u,v\n", b"1.0,"), ("x,y,u,v", b",p")])
def test_a_line_without_breaks_is_refused_before_it_is_split(tmp_path, head, body):
    """A 3 MB row (or header) without a line break: one line naming it, not millions of fields
    (a 200 MB one took 40 s and 4 GB as a row, hung with 8 GB as a header)."""
    path = tmp_path / "oneline.csv"
    path.write_bytes(head.encode() + body * (3_000_000 // len(body)))
    line = 2 if head.endswith("\n") else 1
    with pytest.raises(UserError, match=rf"oneline\.csv: line {line} is longer than 1 MB without "
                                        r"a line break"):
        read_export(path)
    path.write_bytes(b"x,y,u,v\r" + b"0,0,1,0\r1,0,1,0\r0,1,1,0\r1,1,1,0\r" * 1)
    assert len(read_export(path).points) == 4          # CR line breaks (old Mac) still lines


def test_binary_file(tmp_path):
    path = tmp_path / "flow.dat"
    path.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(UserError, match="binary file"):
        read_export(path)


def test_broken_vtk_file(tmp_path):
    path = tmp_path / "broken.vtu"
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid">\n<Unstr')
    with pytest.raises(UserError, match=r"broken\.vtu"):
        read_export(path)


def test_vtk_without_velocity(tmp_path):
    text = (DATA / "quads_cells.vtk").read_text().replace("VECTORS Velocity", "VECTORS force")
    with pytest.raises(UserError, match=r"missing velocity \(a vector.*force"):
        read_export(write(tmp_path, text, "f.vtk"))


def test_vtk_nan(tmp_path):
    text = (DATA / "quads_cells.vtk").read_text().replace("1.5 0.1 0.0", "nan 0.1 0.0")
    with pytest.raises(UserError, match=r"1 cell\(s\) with NaN or infinite 'Velocity', the first "
                                        r"at cell 1"):
        read_export(write(tmp_path, text, "f.vtk"))


def test_missing_file_and_bad_folder(tmp_path):
    with pytest.raises(UserError, match="no such file"):
        read_export(tmp_path / "nothing.csv")
    with pytest.raises(UserError, match=r"not an OpenFOAM case \(no system/controlDict\)$"):
        read_export(tmp_path)
    vtk = tmp_path / "VTK"                      # foamToVTK's output folder given for the case
    vtk.mkdir()
    shutil.copy(DATA / "cloud_points.vtu", vtk / "case_30.vtm")
    (vtk / "case.vtm.series").write_text('{"files": [{"name": "case_30.vtm", "time": 30}]}')
    with pytest.raises(UserError, match=r"VTK: a folder but not an OpenFOAM case \(no "
                                        r"system/controlDict\); give one of its files instead: "
                                        r"case.vtm.series, case_30.vtm$"):
        read_export(vtk)
    case = tmp_path / "case"
    shutil.copytree(DATA / "openfoam_case", case)
    shutil.rmtree(case / "constant")
    with pytest.raises(UserError, match="without a mesh"):
        read_export(case)
    shutil.copytree(DATA / "openfoam_case" / "constant", case / "constant")
    shutil.rmtree(case / "1")
    with pytest.raises(UserError, match="no results"):
        read_export(case)


def test_links_to_nothing_and_packed_exports_say_so(tmp_path):
    import gzip
    import zipfile

    (tmp_path / "a.csv").symlink_to(tmp_path / "b.csv")
    (tmp_path / "b.csv").symlink_to(tmp_path / "a.csv")
    with pytest.raises(UserError, match=r"a\.csv: a loop of symbolic links"):
        read_export(tmp_path / "a.csv")
    (tmp_path / "c.csv").symlink_to(tmp_path / "gone.csv")
    with pytest.raises(UserError, match=r"c\.csv: a symbolic link to .*gone\.csv, which does "
                                        r"not exist"):
        read_export(tmp_path / "c.csv")
    text = (DATA / "fluent_ascii.csv").read_bytes()
    (tmp_path / "f.csv").write_bytes(gzip.compress(text))
    with zipfile.ZipFile(tmp_path / "f.zip", "w") as archive:
        archive.writestr("fluent_ascii.csv", text)
    (tmp_path / "f.vtu").write_bytes(gzip.compress((DATA / "cloud_points.vtu").read_bytes()))
    for name, kind in (("f.csv", "gzip"), ("f.zip", "zip"), ("f.vtu", "gzip")):
        with pytest.raises(UserError, match=rf"{name}: a compressed file \({kind}\): unpack"):
            read_export(tmp_path / name)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.integers(-500, 500), st.integers(-500, 500),
                          st.floats(-5, 5, allow_nan=False), st.floats(-5, 5, allow_nan=False)),
                min_size=1, max_size=30, unique_by=lambda t: (t[0], t[1])))
def test_plain_csv_round_trip(tmp_path_factory, rows):
    path = tmp_path_factory.mktemp("csv") / "field.csv"
    path.write_text("x,y,u,v\n" + "".join(f"{x * 0.1!r},{y * 0.1!r},{u!r},{v!r}\n"
                                          for x, y, u, v in rows))
    expect = np.array(rows, dtype=float)
    if np.ptp(expect[:, 0]) == 0 or np.ptp(expect[:, 1]) == 0:
        with pytest.raises(UserError, match=r"the export is a (line|surface with no extent)"):
            read_export(path)
        return
    flow = read_export(path)
    np.testing.assert_allclose(flow.points[:, :2], expect[:, :2] * 0.1)
    np.testing.assert_allclose(flow.velocity[:, :2], expect[:, 2:])


def test_cfd_modules_import_no_cycle():
    """artifact and exports once imported each other (hidden in a function): no cycle in cfd."""
    import grimp
    import networkx as nx

    graph = grimp.build_graph("cfd")
    edges = [(m, i) for m in graph.modules for i in graph.find_modules_directly_imported_by(m)]
    assert edges and list(nx.simple_cycles(nx.DiGraph(edges))) == []


def test_rows_converted_in_blocks_name_the_right_line(tmp_path, monkeypatch):
    """Rows become floats TABLE_BLOCK at a time (memory); a bad cell in a later block is
    still named by its own line, and the blocks join into the same field."""
    from cfd import exports

    text = (DATA / "fluent_ascii.csv").read_text()
    whole = read_export(DATA / "fluent_ascii.csv")
    monkeypatch.setattr(exports, "TABLE_BLOCK", 2)
    again = read_export(DATA / "fluent_ascii.csv")
    np.testing.assert_array_equal(again.points, whole.points)
    np.testing.assert_array_equal(again.velocity, whole.velocity)
    lines = text.splitlines()
    last = lines[-1].split(",")
    last[3] = "oops"
    (tmp_path / "bad.csv").write_text("\n".join([*lines[:-1], ",".join(last)]) + "\n")
    with pytest.raises(UserError, match=rf"bad\.csv: line {len(lines)}, column '.*': "
                                        r"not a number 'oops'"):
        read_export(tmp_path / "bad.csv")


_PLAIN = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False, width=64).map(repr),
    st.floats(-1e6, 1e6).map(lambda v: f"{v:16.9E}"),
    st.integers(-10**6, 10**6).map(str))
_ODD = st.sampled_from(["-0.0", "1e400", "nan", "inf", "1_0", "", "x", '"1.5"', "1.0 ", " 2",
                        "0x1p3", "1,5", "# 3", "\u00a01.0", "1d0", "\u0661"])


@settings(max_examples=150, deadline=None)
@given(table=st.lists(st.lists(st.one_of(_PLAIN, _ODD), min_size=3, max_size=3), min_size=1,
                      max_size=6),
       plain=st.lists(st.lists(_PLAIN, min_size=3, max_size=3), min_size=1, max_size=6),
       use_plain=st.booleans(), extra=st.booleans(),
       layout=st.sampled_from([(",", ","), (",", ", "), ("\t", "\t"), (None, " "),
                               (None, "   "), (None, "\t")]))
def test_the_c_reader_reads_every_table_it_takes_as_the_line_by_line_reader(
        table, plain, use_plain, extra, layout):
    """`_plain_table` (numpy's C reader) either declines a table (None) or gives the very
    floats of `_checked_table`, which reads it line by line (or refuses it: UserError); a
    table of plain numbers it always takes. The delimiters are those `_delimiter` gives
    (comma, tab, or runs of spaces as Fluent pads them)."""
    from cfd.exports import _checked_table, _plain_table

    delimiter, joiner = layout
    cells = plain if use_plain else table
    lines = [joiner.join(row + (["7"] if extra and k == len(cells) // 2 else []))
             for k, row in enumerate(cells)]
    rows = [(k + 2, line.strip()) for k, line in enumerate(lines)]
    fast = _plain_table(rows, delimiter, 3, [0, 2])
    try:
        slow = _checked_table(Path("t.csv"), ["x", "y", "u"], rows, delimiter, 3, [0, 2])
    except UserError:
        assert fast is None
        return
    if use_plain and not extra:
        assert fast is not None
    if fast is not None:
        np.testing.assert_array_equal(fast, slow)
        assert np.array_equal(np.signbit(fast), np.signbit(slow))


@settings(max_examples=150, deadline=None)
@given(samples=st.lists(st.tuples(st.tuples(*[st.sampled_from([-1.0, -0.0, 0.0, 0.5, 2.0])] * 3),
                                  st.sampled_from([0.0, -0.0, 1.0, 2.0])),
                        min_size=1, max_size=30))
def test_duplicates_are_merged_or_the_first_conflict_named_as_by_brute_force(samples):
    from cfd.exports import _merge_duplicates

    pts = np.array([p for p, _ in samples], dtype=float)
    vel = np.array([[u, 0.0, 0.0] for _, u in samples])
    lines = list(range(10, 10 + len(pts)))
    earlier = [[j for j in range(i) if (pts[j] == pts[i]).all()] for i in range(len(pts))]
    conflicts = [i for i in range(len(pts)) if any(vel[j, 0] != vel[i, 0] for j in earlier[i])]
    if not conflicts:
        keep = _merge_duplicates(Path("t.csv"), pts, vel, lines)
        firsts = [i for i in range(len(pts)) if not earlier[i]]
        assert (keep is None) == (len(firsts) == len(pts))
        assert keep is None or keep.tolist() == firsts
        return
    first = conflicts[0]
    with pytest.raises(UserError, match=rf"t\.csv: \d+ duplicate point\(s\) .*, the first at "
                                        rf"line {lines[first]}: .* at line "
                                        rf"{lines[earlier[first][-1]]}$"):
        _merge_duplicates(Path("t.csv"), pts, vel, lines)


# ------------------------------------------------------------------- OpenFOAM, interrupted runs

FOAM_HEADER = ("FoamFile\n{{\n    version 2.0;\n    format {fmt};\n    class {cls};\n"
               "    arch \"LSB;label=32;scalar=64\";\n    object {obj};\n}}\n\n")


def foam_vectors(n: int, cls="volVectorField", obj="U") -> str:
    """An ASCII OpenFOAM file whose list holds `n` vectors, one a line, as OpenFOAM writes."""
    body = "".join(f"({1 + 0.001 * i:.7g} {0.01 * (i % 7):.7g} 1.234567e-18)\n"
                   for i in range(n))
    head = FOAM_HEADER.format(fmt="ascii", cls=cls, obj=obj)
    if cls == "vectorField":
        return f"{head}\n{n}\n(\n{body})\n"
    return (f"{head}dimensions [0 1 -1 0 0 0 0];\n\ninternalField   nonuniform List<vector> \n"
            f"{n}\n(\n{body})\n;\n\nboundaryField\n{{\n    inlet\n    {{\n        type "
            f"fixedValue;\n        value uniform (1 0 0);\n    }}\n}}\n")


@pytest.fixture
def foam_case(tmp_path):
    case = tmp_path / "case"
    shutil.copytree(DATA / "openfoam_case", case)
    return case


@pytest.mark.parametrize("where", ["2/U", "constant/polyMesh/points"])
def test_a_foam_file_cut_mid_list_is_refused_at_once(foam_case, where):
    """An interrupted run leaves its latest U (or blockMesh its points) cut mid-list: foamlib's
    list regexes backtracked exponentially on it (1.5 kB: 12 s, 3 kB: minutes)."""
    text = foam_vectors(400, *(("vectorField", "points") if "points" in where else ()))
    target = foam_case / where
    target.parent.mkdir(exist_ok=True)
    start = text.index("(\n(")
    for cut in (start + 700, start + 2500, start + 6000, text.rindex(")\n") - 5):
        target.write_text(text[:cut])
        with time_limit(20), pytest.raises(UserError) as info:
            read_export(foam_case)
        message = str(info.value)
        assert message.startswith(f"{target}: is cut short: 400 entries declared at line ")
        assert message.endswith("the mesh generation was interrupted? rerun it" if "points" in
                                where else "the run was interrupted? rerun or remove that time")
        found = int(message.split("the file ends after ")[1].split(";")[0])
        assert found == text[start:cut].count(")") < 400


@pytest.mark.parametrize("edit, fragment", [
    (lambda t: t.replace("(1.2 0.04 ", "(1.2 x0.04 "), "line 215: '(1.2 x0.04 1.234567e-18)'"),
    (lambda t: t.replace("(1.2 0.04 1.234567e-18)", "(1.2 0.04 1.234567e-18"),
     "line 215: '(1.2 0.04 1.234567e-18'"),
    (lambda t: t.replace("\n400\n", "\n401\n"), "declares 401 entries and holds 400"),
    (lambda t: t.replace("(1.2 0.04 1.234567e-18)", "(1.2 0.04)"), "line 215: '(1.2 0.04)'")])
def test_a_mangled_foam_list_is_refused_at_once(foam_case, edit, fragment):
    """A list foamlib's regexes cannot match (a letter, a lost parenthesis, a wrong count, a
    2-vector among 3-vectors) is refused in linear time naming its line."""
    (foam_case / "2").mkdir()
    (foam_case / "2" / "U").write_text(edit(foam_vectors(400)))
    with time_limit(20), pytest.raises(UserError, match=r"2/U: not a valid OpenFOAM file \(") \
            as info:
        read_export(foam_case)
    assert fragment in str(info.value)


def test_a_binary_foam_field_cut_short_is_named(foam_case):
    import struct

    head = FOAM_HEADER.format(fmt="binary", cls="volVectorField", obj="U").encode()
    data = struct.pack("<1200d", *np.linspace(0, 1, 1200))
    body = b"dimensions [0 1 -1 0 0 0 0];\n\ninternalField nonuniform List<vector> 400("
    (foam_case / "2").mkdir()
    (foam_case / "2" / "U").write_bytes(head + body + data[:5000])
    with pytest.raises(UserError, match=r"2/U: is cut short: 400 entries declared at line 12, "
                                        r"the file ends after 208;"):
        read_export(foam_case)


def test_the_list_check_passes_every_valid_list(tmp_path):
    """Vectors, scalars, faces and labels as OpenFOAM writes them, and an empty list."""
    from cfd.exports import check_foam_lists

    path = tmp_path / "f"
    path.write_text(foam_vectors(50))
    check_foam_lists(path)
    head = FOAM_HEADER.format(fmt="ascii", cls="faceList", obj="faces")
    path.write_text(head + "3\n(\n4(0 1 2 3)\n3(1 2 3)\n5(0 1 2 3 4)\n)\n")
    check_foam_lists(path)
    head = FOAM_HEADER.format(fmt="ascii", cls="volScalarField", obj="p")
    path.write_text(head + "internalField nonuniform List<scalar> 4(1 -2.5e-3 nan 4);\n"
                    "boundaryField { a { type calculated; value nonuniform List<scalar> 0(); } }")
    check_foam_lists(path)
    # a ramped inlet's table of (time (u v w)) rows, counted and not, and a list of words
    # (the reviewer: refused as 'not a valid OpenFOAM file')
    head = FOAM_HEADER.format(fmt="ascii", cls="volVectorField", obj="U")
    for table in ("table\n2\n(\n(0 (0 0 0))\n(10 (1 0 0))\n)\n;",
                  "table ((0 (0 0 0)) (10 (1 0 0)));"):
        path.write_text(head + "internalField uniform (0 0 0);\nboundaryField { inlet { type "
                        f"uniformFixedValue; uniformValue {table} }} }}\n")
        check_foam_lists(path)
    path.write_text(head + "patches 2(inlet outlet);\ninternalField uniform (0 0 0);\n")
    check_foam_lists(path)


def test_a_stale_reconstruction_is_refused_unless_its_time_is_asked(foam_case):
    """The case folder holds time 1 (reconstructed) while processor*/ went on to 2: time 1 was
    read with no note."""
    for k in range(2):
        (foam_case / f"processor{k}" / "2").mkdir(parents=True)
    with pytest.raises(UserError, match=r"case: processor0/ holds time 2, later than time 1 of "
                                        r"the reconstructed case: run reconstructPar \(or pass "
                                        r"--time 1 to read the older one\)$"):
        read_export(foam_case)
    flow = read_export(foam_case, time=1)
    assert flow.metadata["time"] == 1 and "decomposed" not in flow.metadata
    np.testing.assert_allclose(np.sort(flow.velocity[:, 0]), [1.0, 1.1, 1.2, 1.3, 1.4, 1.5],
                               rtol=1e-6)


def test_a_compressed_case_is_read_like_the_plain_one(foam_case):
    """writeCompression on: polyMesh/owner.gz etc. was 'an OpenFOAM case without a mesh'."""
    import gzip

    plain = read_export(foam_case)
    for path in [*(foam_case / "constant" / "polyMesh").iterdir(), foam_case / "1" / "U"]:
        path.with_name(path.name + ".gz").write_bytes(gzip.compress(path.read_bytes()))
        path.unlink()
    flow = read_export(foam_case)
    assert flow.metadata["ndim"] == 2                     # boundary.gz's empty patch seen
    np.testing.assert_array_equal(flow.points, plain.points)
    np.testing.assert_array_equal(flow.velocity, plain.velocity)


def test_potentialfoam_solution_in_0_is_read_with_time_0(foam_case):
    plain = read_export(foam_case)
    (foam_case / "1").rename(foam_case / "0")
    with pytest.raises(UserError, match=r"case: OpenFOAM case has no results \(no time after "
                                        r"0\); only 0/ holds U: pass --time 0 if that is the "
                                        r"solution \(potentialFoam writes there\)$"):
        read_export(foam_case)
    flow = read_export(foam_case, time=0)
    assert flow.metadata["time"] == 0
    np.testing.assert_array_equal(flow.velocity, plain.velocity)


def test_a_collated_case_says_so(foam_case):
    (foam_case / "processors2").mkdir()
    (foam_case / "1").rename(foam_case / "processors2" / "1")
    with pytest.raises(UserError, match=r"case: collated case \(processors2/, a parallel run "
                                        r"written with the collated file handler\): run "
                                        r"reconstructPar first$"):
        read_export(foam_case)


@pytest.mark.parametrize("invalid", ["0,0,0", "nan,nan,nan"])
def test_paraview_resample_points_outside_the_data_are_dropped(tmp_path, invalid):
    """Resample To Image past the data: vtkValidPointMask = 0 rows carry U = 0 (read as still
    water) or NaN (the whole file refused); they are no data."""
    lines = ['"U:0","U:1","U:2","vtkValidPointMask","Points:0","Points:1","Points:2"']
    for y in range(3):
        for x in range(6):
            inside = x < 4
            lines.append(f"{'1.5,0.25,0' if inside else invalid},{int(inside)},{x},{y},0")
    path = write(tmp_path, "\n".join(lines) + "\n")
    flow = read_export(path)
    assert len(flow.points) == 12 and flow.points[:, 0].max() == 3
    np.testing.assert_array_equal(flow.velocity[:, :2], [[1.5, 0.25]] * 12)
    assert flow.metadata["invalid_points_dropped"] == 6
    path = write(tmp_path, lines[0] + "\n" + "".join(f"{invalid},0,{x},{y},0\n"
                                                    for x in range(3) for y in range(3)))
    with pytest.raises(UserError, match=r"f\.csv: every row has vtkValidPointMask = 0: "
                                        r"ParaView's resample found no data at any point"):
        read_export(path)


def test_a_pvd_time_in_several_parts_reads_them_all(tmp_path):
    """ParaView writes a .pvd DataSet per piece (part="0", part="1"): only the last was read."""
    import pyvista as pv

    for k in range(2):
        part = pv.ImageData(dimensions=(4, 3, 1), origin=(3.0 * k, 0, 0))
        part = part.cast_to_unstructured_grid()
        part.point_data["U"] = np.column_stack([1 + 0.1 * part.points[:, 0],
                                                np.zeros((part.n_points, 2))])
        part.save(tmp_path / f"part{k}.vtu")
    (tmp_path / "flow.pvd").write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1"><Collection>\n'
        '<DataSet timestep="2" part="0" file="part0.vtu"/>\n'
        '<DataSet timestep="2" part="1" file="part1.vtu"/>\n</Collection></VTKFile>\n')
    flow = read_export(tmp_path / "flow.pvd")
    assert flow.mesh is not None and flow.mesh.n_cells == 12
    assert sorted(set(flow.points[:, 0])) == [0, 1, 2, 3, 4, 5, 6]     # x = 3 shared, merged
    np.testing.assert_allclose(flow.velocity[:, 0], 1 + 0.1 * flow.points[:, 0])


def test_files_that_are_no_export_say_what_they_are(tmp_path):
    """A grid map .npz or a workbook was 'a compressed file (zip)', UTF-16 text 'a binary
    file'."""
    import zipfile

    np.savez(tmp_path / "map.npz", obstacle=np.zeros((2, 2), bool))
    with pytest.raises(UserError, match=r"map\.npz: a NumPy \.npz archive \(a grid map\?\)"):
        read_export(tmp_path / "map.npz")
    with zipfile.ZipFile(tmp_path / "flow.xlsx", "w") as book:
        book.writestr("[Content_Types].xml", "<Types/>")
        book.writestr("xl/workbook.xml", "<workbook/>")
    with pytest.raises(UserError, match=r"flow\.xlsx: a spreadsheet workbook .*save the sheet "
                                        r"as CSV"):
        read_export(tmp_path / "flow.xlsx")
    path = tmp_path / "unicode.txt"
    path.write_bytes("x\ty\tu\tv\n0\t0\t1\t0\n".encode("utf-16"))
    for fmt in ("auto", "paraview"):
        with pytest.raises(UserError, match=r"unicode\.txt: UTF-16 text \(Excel's 'Unicode "
                                            r"Text'\?\): save it as CSV"):
            read_export(path, fmt)


@pytest.mark.parametrize("header, sep", [("x (m),y (m),u (m/s),v (m/s)", ","),
                                         ("x;y;u;v", ";"), ("x [mm];y [mm];u;v", ";")])
def test_units_in_parentheses_and_semicolons_are_read(tmp_path, header, sep):
    rows = "".join(f"{x}{sep}{y}{sep}1.5{sep}0\n" for x in range(3) for y in range(2))
    flow = read_export(write(tmp_path, header + "\n" + rows))
    scale = 1e-3 if "mm" in header else 1.0
    assert len(flow.points) == 6 and flow.points[:, 0].max() == pytest.approx(2 * scale)
    np.testing.assert_allclose(flow.velocity[:, 0], 1.5)


@pytest.mark.parametrize("arrays", [{"VELOCITY": 3}, {"x-velocity": 1, "y-velocity": 1}])
def test_vtk_velocity_in_capitals_or_as_scalar_components(tmp_path, arrays):
    import pyvista as pv

    grid = pv.ImageData(dimensions=(4, 3, 1)).cast_to_unstructured_grid()
    for name, ncomp in arrays.items():
        value = [1.5, 0.25, 0.0] if ncomp == 3 else 1.5 if name[0] == "x" else 0.25
        grid.point_data[name] = np.tile(value, (grid.n_points, 1)).squeeze()
    grid.save(tmp_path / "f.vtu")
    flow = read_export(tmp_path / "f.vtu")
    np.testing.assert_allclose(flow.velocity, [[1.5, 0.25, 0.0]] * 12)
    assert flow.metadata["array"] == ", ".join(arrays)


def test_a_one_cell_thick_2d_case_saved_as_points_reads_as_2d(tmp_path):
    """ParaView's point data of a 2D OpenFOAM case: the same (x, y) on the front and back
    planes (red team: refused as 3D, 'give a 3D window'). Read as the lower plane, in the
    plane; two levels of other points stay 3D."""
    xy = [(float(x), float(y)) for x in range(5) for y in range(4)]
    lines = ['"U:0","U:1","U:2","Points:0","Points:1","Points:2"']
    for z in (0.0, 0.5):
        lines += [f"{1 + 0.1 * x},{0.2 * y},0,{x},{y},{z}" for x, y in xy]
    flow = read_export(write(tmp_path, "\n".join(lines) + "\n"))
    assert flow.metadata["ndim"] == 2 and len(flow.points) == 20
    assert flow.metadata["one_cell_thick_planes"] == [0.0, 0.5]
    assert np.allclose(flow.points[:, 2], 0.0) and np.allclose(flow.velocity[:, 2], 0.0)
    assert np.allclose(flow.velocity[:, 0], 1 + 0.1 * flow.points[:, 0])
    shifted = lines[:21] + [f"1,0,0,{x + 0.5},{y},0.5" for x, y in xy]
    deep = read_export(write(tmp_path, "\n".join(shifted) + "\n", "deep.csv"))
    assert deep.metadata["ndim"] == 3 and len(deep.points) == 40
    layered = lines[:21] + [f"{1 + 0.1 * x},{0.3 * y},0,{x},{y},0.5" for x, y in xy]
    assert read_export(write(tmp_path, "\n".join(layered) + "\n", "l.csv")).metadata[
        "ndim"] == 3                    # two layers of a 3D field: another flow on each
