"""Fuzzing the input readers: every mangled map or export gives a result or a UserError.

The inputs are the real sample files (tests/data/, config/maps/) mangled: truncated, random
bytes inserted or overwritten, delimiters swapped, CRLF, lines deleted or duplicated, numbers
replaced by huge or non-finite values, BOMs, huge lines, wrong arrays in an .npz. The property:
the reader returns a valid GridMap / FlowField, or raises a UserError whose message is one line
and names the file; any other exception (or a RuntimeWarning such as an overflow) is a bug.
"""

from __future__ import annotations

import io
import os
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from cfd.artifact import FlowField
from cfd.exports import FORMATS, read_export
from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap, load_gridmap, parse_text_map
from tests.limits import time_limit

ROOT = Path(__file__).parent.parent
DATA = Path(__file__).parent / "data"
MAPS = sorted((ROOT / "config" / "maps").glob("*.txt"))
SAMPLES = sorted(p for p in DATA.iterdir() if p.is_file())
CASE = DATA / "openfoam_case"
CASE_FILES = sorted(p.relative_to(CASE) for p in CASE.rglob("*") if p.is_file())
MAX_BYTES = 200_000          # bound on every mangled input, so no call can take long
CALL_SECONDS = 20            # a reader call slower than this counts as a hang

#: examples per fuzz test; PIERPATH_FUZZ_EXAMPLES=2000 for a long hunt
EXAMPLES = int(os.environ.get("PIERPATH_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow, HealthCheck.data_too_large])

# ----------------------------------------------------------------------------- mangling

NUMBER = re.compile(rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
BAD_NUMBERS = [b"1e308", b"-1e308", b"1e400", b"-1e400", b"1.7976931348623157e308", b"1e200",
               b"nan", b"NaN", b"-nan", b"inf", b"-inf", b"Infinity", b"1e-400", b"0x10",
               b"", b"1,5", b"--1", b"1e", b"\xff\xfe", b"9" * 400]


def _truncate(data, draw):
    return data[: draw(st.integers(0, len(data)))]


def _insert(data, draw):
    at = draw(st.integers(0, len(data)))
    return data[:at] + draw(st.binary(min_size=1, max_size=16)) + data[at:]


def _overwrite(data, draw):
    if not data:
        return data
    at = draw(st.integers(0, len(data) - 1))
    chunk = draw(st.binary(min_size=1, max_size=8))
    return data[:at] + chunk + data[at + len(chunk):]


def _delimiter(data, draw):
    old = draw(st.sampled_from([b",", b" ", b"\n"]))
    new = draw(st.sampled_from([b";", b"\t", b" ", b"", b",,", b"|", b", "]))
    return data.replace(old, new)


def _line_ends(data, draw):
    return data.replace(b"\n", draw(st.sampled_from([b"\r\n", b"\r", b"\n\n", b"\x85"])))


def _lines(data, draw):
    lines = data.split(b"\n")
    i = draw(st.integers(0, len(lines) - 1))
    action = draw(st.sampled_from(["delete", "duplicate", "swap", "blank"]))
    if action == "delete":
        del lines[i]
    elif action == "duplicate":
        lines.insert(i, lines[i])
    elif action == "swap":
        j = draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
    else:
        lines[i] = b"   "
    return b"\n".join(lines)


def _number(data, draw):
    matches = list(NUMBER.finditer(data))
    if not matches:
        return data
    new = draw(st.sampled_from(BAD_NUMBERS))
    if draw(st.booleans()):                      # every number of one value: a whole column
        old = draw(st.sampled_from(matches)).group()
        return re.sub(rb"(?<![\w.])" + re.escape(old) + rb"(?![\w.])", new, data)
    m = draw(st.sampled_from(matches))
    return data[: m.start()] + new + data[m.end():]


def _decorate(data, draw):
    kind = draw(st.sampled_from(["bom", "huge line", "whitespace", "empty", "garbage"]))
    if kind == "bom":
        return b"\xef\xbb\xbf" + data
    if kind == "huge line":
        at = draw(st.integers(0, len(data)))
        return data[:at] + draw(st.sampled_from([b"1,", b".", b"#", b"x", b" "])) * 60_000 + \
            data[at:]
    if kind == "whitespace":
        return draw(st.sampled_from([b"   ", b"\n\n\n", b" \t \r\n ", b"\xef\xbb\xbf \n"]))
    if kind == "empty":
        return b""
    return draw(st.binary(min_size=1, max_size=2000))


MUTATIONS = [_truncate, _insert, _overwrite, _delimiter, _line_ends, _lines, _number, _decorate]


@st.composite
def mangled(draw, data: bytes) -> bytes:
    """`data` with one to three random mutations, at most MAX_BYTES long."""
    for mutate in draw(st.lists(st.sampled_from(MUTATIONS), min_size=1, max_size=3)):
        data = mutate(data, draw)
    return data[:MAX_BYTES]


# ----------------------------------------------------------------------------- the property

def clean(call, name: str):
    """The result of `call()`, or None after a one-line UserError that names `name`.

    Any other exception propagates (the test fails); so do RuntimeWarnings (overflow, invalid
    value, complex cast), turned into errors here.
    """
    with warnings.catch_warnings(), time_limit(CALL_SECONDS, "reader call"):
        warnings.simplefilter("error", RuntimeWarning)
        try:
            return call()
        except UserError as exc:
            message = str(exc)
            assert message and "\n" not in message and "\r" not in message, repr(message)
            assert name in message, f"{name!r} not named in {message!r}"
            return None


def check_gridmap(gm):
    """A GridMap that came back is usable: grid, cell size, origin and flow are all sane."""
    if gm is None:
        return
    assert isinstance(gm, GridMap)
    assert gm.obstacle.dtype == bool and gm.ndim in (2, 3) and min(gm.shape) >= 1
    assert np.isfinite(gm.cell_size) and gm.cell_size > 0
    assert len(gm.origin) == gm.ndim and np.all(np.isfinite(gm.origin))
    assert isinstance(gm.provenance, dict)
    if gm.has_flow:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            assert np.all(np.isfinite(gm.velocity)) and np.all(np.isfinite(gm.speed))
    gm.cell_centres()


def check_flow(flow):
    """A FlowField that came back is usable downstream: finite, consistent, finite speeds."""
    if flow is None:
        return
    assert isinstance(flow, FlowField)
    assert flow.points.shape == flow.velocity.shape and flow.points.shape[1] == 3
    assert len(flow.points) >= 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        assert np.all(np.isfinite(flow.points)) and np.all(np.isfinite(flow.velocity))
        assert np.all(np.isfinite(flow.speed))
        assert np.all(np.isfinite(np.ptp(flow.points, axis=0)))
    assert flow.ndim in (2, 3)


# ----------------------------------------------------------------------------- text maps

MAP_BYTES = [p.read_bytes() for p in MAPS] + [b"1 0 0\n0 0 0\n0 0 1\n", b"#,.,.\n.,.,#\n"]


@FUZZ
@given(st.sampled_from(MAP_BYTES).flatmap(mangled))
def test_parse_text_map_on_mangled_text(data):
    text = data.decode("utf-8", errors="replace")
    check_gridmap(clean(lambda: parse_text_map(text, source="maps/m.txt"), "maps/m.txt"))


@FUZZ
@given(st.sampled_from(MAP_BYTES).flatmap(mangled), st.sampled_from([".txt", ".map", ".TXT"]))
def test_load_gridmap_on_mangled_text_files(tmp_path, data, suffix):
    path = tmp_path / f"fuzzed{suffix}"
    path.write_bytes(data)
    check_gridmap(clean(lambda: load_gridmap(path), path.name))


@pytest.mark.parametrize("text", [
    "\ufeff#..\n...\n..#\n", "#..\r\n...\r\n..#\r\n", "1\t0\t0\n0\t0\t0\n0\t0\t1\n",
    "\n  #..  \n...\n..#\n\n", "#,.,.\n.,.,.\n.,.,#"])
def test_harmless_variants_of_a_text_map_are_read(text):
    gm = parse_text_map(text, "m.txt")
    assert gm.shape == (3, 3) and gm.obstacle.sum() == 2 and gm.is_obstacle((1, 3))


@pytest.mark.parametrize("text, message", [
    ("", "empty"), (" \n\t\n", "empty"), ("#.;.\n", "character ';'"),
    ("...\n" * 3 + "." * 5000 + "\n", "line 4 has 5000 cells, expected 3"),
    ("#..\n\n...\n", "line 2 is empty")])
def test_bad_text_maps_name_the_file_and_line(text, message):
    with pytest.raises(UserError, match=message) as info:
        parse_text_map(text, "m.txt")
    assert str(info.value).startswith("m.txt: ")


# ----------------------------------------------------------------------------- npz maps

def _sample_gridmap(three_d=False):
    base = parse_text_map(MAPS[0].read_text())
    obstacle = base.obstacle[:8, :6]
    if three_d:
        obstacle = np.repeat(obstacle[:, :, None], 2, axis=2)
    rng = np.random.default_rng(7)
    u, v = rng.normal(size=obstacle.shape), rng.normal(size=obstacle.shape)
    w = rng.normal(size=obstacle.shape) if three_d else None
    return GridMap(obstacle, cell_size=0.5, origin=(1.0, 2.0, 0.0)[: obstacle.ndim],
                   u=u, v=v, w=w, provenance={"source": "test"})


def _npz_bytes(arrays, compressed):
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    return buf.getvalue()


def _valid_npz(tmp_path, three_d, compressed):
    path = tmp_path / "valid.npz"
    _sample_gridmap(three_d).save(path)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    return arrays, _npz_bytes(arrays, compressed)


@FUZZ
@given(st.booleans(), st.booleans(), st.data())
def test_load_gridmap_on_mangled_npz_bytes(tmp_path, three_d, compressed, data):
    _, raw = _valid_npz(tmp_path, three_d, compressed)
    path = tmp_path / "fuzzed.npz"
    path.write_bytes(data.draw(mangled(raw)))
    check_gridmap(clean(lambda: load_gridmap(path), path.name))


ARRAY_DTYPES = st.sampled_from([np.bool_, np.int8, np.int64, np.uint8, np.float32, np.float64,
                                np.complex128, np.dtype("<U4"), np.dtype("S3")])


def _arrays(shape=None):
    shapes = hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=5)
    return ARRAY_DTYPES.flatmap(lambda dt: hnp.arrays(dt, shape if shape is not None else shapes))


@FUZZ
@given(st.booleans(), st.dictionaries(
    st.sampled_from(["obstacle", "u", "v", "w", "cell_size", "origin", "provenance",
                     "format_version", "junk"]), _arrays(), max_size=4), st.data())
def test_load_gridmap_on_npz_with_wrong_arrays(tmp_path, three_d, replace, data):
    """A valid .npz with some arrays replaced (wrong dtype/shape), removed or NaN-spiked."""
    arrays, _ = _valid_npz(tmp_path, three_d, False)
    for key, value in replace.items():
        if data.draw(st.booleans(), label=f"drop {key}"):
            arrays.pop(key, None)
        else:
            arrays[key] = value
    if "u" in arrays and arrays["u"].dtype.kind == "f" and arrays["u"].size and \
            data.draw(st.booleans(), label="nan in u"):
        arrays["u"] = arrays["u"].copy()
        arrays["u"].flat[0] = data.draw(st.sampled_from([np.nan, np.inf, -np.inf, 1e308]))
    path = tmp_path / "wrong.npz"
    path.write_bytes(_npz_bytes(arrays, data.draw(st.booleans(), label="compressed")))
    check_gridmap(clean(lambda: load_gridmap(path), path.name))


@pytest.mark.parametrize("change, message", [
    ({"obstacle": np.zeros(5, bool)}, "obstacle"),
    ({"obstacle": np.zeros((2, 2, 2, 2), bool)}, "obstacle"),
    ({"u": np.zeros((3, 3))}, "u has shape"),
    ({"u": np.full((8, 6), np.nan)}, "u"),
    ({"cell_size": np.array([1.0, 2.0])}, "cell_size"),
    ({"origin": np.array(1.0)}, "origin"),
    ({"provenance": np.array("{not json")}, "provenance")])
def test_wrong_npz_arrays_are_named(tmp_path, change, message):
    arrays, _ = _valid_npz(tmp_path, False, False)
    arrays.update(change)
    path = tmp_path / "bad.npz"
    path.write_bytes(_npz_bytes(arrays, False))
    with pytest.raises(UserError, match=message) as info:
        load_gridmap(path)
    assert "bad.npz" in str(info.value)


# ----------------------------------------------------------------------------- csv maps

def _csv_rows(three_d):
    text = _sample_gridmap(three_d)._to_csv()
    return [line.split(",") for line in text.splitlines()]


def _join(rows):
    return ("\n".join(",".join(r) for r in rows) + "\n").encode()


@st.composite
def mangled_csv_map(draw, three_d):
    """A grid-map CSV with cells, rows or columns broken in CSV-specific ways, then mangled."""
    rows = _csv_rows(three_d)
    header, body = rows[0], rows[1:]
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["drop column", "cell", "dup row", "drop row", "index",
                                     "short row", "none"]))
        r = draw(st.integers(0, len(body) - 1))
        c = draw(st.integers(0, len(header) - 1))
        if kind == "drop column" and len(header) > 1:
            header = header[:c] + header[c + 1:]
            body = [row[:c] + row[c + 1:] for row in body]
        elif kind == "cell" and c < len(body[r]):
            body[r][c] = draw(st.sampled_from(["x", "", "nan", "inf", "1e308", "-1e400", "1.5",
                                               "True", "2", " 1 ", "0x1", "-0"]))
        elif kind == "dup row":
            body.insert(r, list(body[r]))
        elif kind == "drop row" and len(body) > 1:
            del body[r]
        elif kind == "index" and len(body[r]) > 2:
            body[r][draw(st.integers(0, 2 if three_d else 1))] = draw(st.sampled_from(
                ["0", "-1", "9" * 30, str(2**63), str(10**9), "1.5", "1e3"]))
        elif kind == "short row":
            body[r] = body[r][: draw(st.integers(0, len(body[r])))]
    data = _join([header, *body])
    if draw(st.booleans()):
        data = draw(mangled(data))
    return data


@FUZZ
@given(st.booleans().flatmap(mangled_csv_map))
def test_load_gridmap_on_mangled_csv(tmp_path, data):
    path = tmp_path / "fuzzed.csv"
    path.write_bytes(data)
    check_gridmap(clean(lambda: load_gridmap(path), path.name))


@pytest.mark.parametrize("edit, message", [
    (lambda rows: rows.insert(2, list(rows[1])), "duplicate"),
    (lambda rows: rows[1].__setitem__(0, "0"), "ix"),
    (lambda rows: rows[1].__setitem__(1, str(10**12)), "iy"),
    (lambda rows: rows[3].__setitem__(-1, "maybe"), "obstacle"),
    (lambda rows: rows[3].__setitem__(4, "fast"), "'u'"),
    (lambda rows: rows[3].__setitem__(5, "nan"), "v"),
    (lambda rows: rows.__setitem__(4, rows[4][:3]), "line 5")])
def test_bad_csv_maps_are_named(tmp_path, edit, message):
    rows = _csv_rows(False)
    edit(rows)
    path = tmp_path / "bad.csv"
    path.write_bytes(_join(rows))
    with pytest.raises(UserError, match=message) as info:
        load_gridmap(path)
    assert "bad.csv" in str(info.value)


# ----------------------------------------------------------------------------- exports

SAMPLE_BYTES = {p.name: p.read_bytes() for p in SAMPLES}


@FUZZ
@given(st.sampled_from(sorted(SAMPLE_BYTES)), st.data(),
       st.sampled_from([None, ".csv", ".vtu", ".vtk", ".txt"]))
def test_read_export_on_mangled_samples(tmp_path, name, data, suffix):
    raw = data.draw(mangled(SAMPLE_BYTES[name]))
    path = tmp_path / ("fuzzed" + (suffix or Path(name).suffix))
    path.write_bytes(raw)
    for fmt in FORMATS:
        check_flow(clean(lambda fmt=fmt: read_export(path, fmt), path.name))


@FUZZ
@given(st.sampled_from(CASE_FILES), st.data())
def test_read_export_on_mangled_openfoam_cases(tmp_path, relative, data):
    case = tmp_path / "case"
    if case.exists():
        shutil.rmtree(case)
    shutil.copytree(CASE, case)
    target = case / relative
    target.write_bytes(data.draw(mangled(target.read_bytes())))
    for fmt, where in (("auto", case), ("openfoam", case / "system" / "controlDict")):
        check_flow(clean(lambda w=where, f=fmt: read_export(w, f), "case"))


@pytest.mark.parametrize("value", ["1e308", "-1e308", "1e200"])
def test_huge_finite_velocities_are_rejected_with_the_file(tmp_path, value):
    """|U| would overflow to inf (FlowField.speed): read_export refuses, naming the file."""
    text = (DATA / "plain_xyuv.csv").read_text().splitlines()
    text[3] = f"30,26,{value},{value}"
    path = tmp_path / "huge.csv"
    path.write_text("\n".join(text) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(UserError, match=r"huge\.csv: .*speed.*line 4") as info:
            read_export(path)
    assert "\n" not in str(info.value)


def test_huge_but_representable_values_still_read(tmp_path):
    text = (DATA / "plain_xyuv.csv").read_text().splitlines()
    text[3] = "1e150,26,1e150,0"
    path = tmp_path / "big.csv"
    path.write_text("\n".join(text) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        flow = read_export(path)
        assert np.all(np.isfinite(flow.speed)) and flow.speed.max() == pytest.approx(1e150)


def test_units_that_overflow_are_rejected(tmp_path):
    text = (DATA / "cfdpost_plane.csv").read_text()
    path = tmp_path / "km.csv"
    path.write_text(text.replace("[ mm ]", "[ km ]").replace("2.60000000e+04", "1.7e308", 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(UserError, match=r"km\.csv: 1 row\(s\) with values too large "
                                            r"once converted to SI.*line 7"):
            read_export(path)


@pytest.mark.parametrize("name", ["flow.csv", "flow.vtu", "flow.vtk", "flow.foam"])
@pytest.mark.parametrize("fmt", FORMATS)
def test_a_folder_where_a_file_is_expected(tmp_path, name, fmt):
    folder = tmp_path / name
    folder.mkdir()
    (folder / "junk.csv").write_text("x,y,u,v\n0,0,1,0\n")
    with pytest.raises(UserError) as info:
        read_export(folder, fmt)
    assert name in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("suffix", [".csv", ".vtu", ".vtk", ".vtp", ".txt"])
@pytest.mark.parametrize("fmt", FORMATS)
def test_binary_garbage_with_a_data_suffix(tmp_path, suffix, fmt):
    path = tmp_path / f"garbage{suffix}"
    path.write_bytes(np.random.default_rng(3).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    assert clean(lambda: read_export(path, fmt), path.name) is None


def test_a_vtk_file_that_crashes_vtk_is_a_user_error(tmp_path):
    """Found by fuzzing: VTK's legacy reader aborts the interpreter on a CELLS line without its
    count; read_export probes the file in a child process first."""
    path = tmp_path / "crash.vtk"
    path.write_text((DATA / "quads_cells.vtk").read_text().replace("CELLS 2 10", "CELLS  10"))
    with pytest.raises(UserError, match=r"crash\.vtk: a malformed VTK file"):
        read_export(path)


@pytest.mark.parametrize("relative, old, new", [
    ("constant/polyMesh/boundary", "    frontAndBack\n    {", "    frontAndBack\n"),
    ("1/U", "boundaryField\n{", "boundaryField\n")])
def test_openfoam_files_that_crash_vtk_are_user_errors(tmp_path, relative, old, new):
    """Found by fuzzing: a missing brace makes VTK's OpenFOAM reader segfault."""
    case = tmp_path / "case"
    shutil.copytree(CASE, case)
    target = case / relative
    text = target.read_text()
    assert old in text
    target.write_text(text.replace(old, new))
    with pytest.raises(UserError, match=rf"{relative}: not a valid OpenFOAM file"):
        read_export(case)
