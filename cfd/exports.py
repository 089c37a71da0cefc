"""Readers for flow fields exported by other CFD tools, into the canonical FlowField.

Formats (`FORMATS`, detected from the content when ``fmt="auto"``):

- ``fluent``: Fluent's ASCII export, a header line starting ``nodenumber`` or ``cellnumber``
  then comma- (or space-) separated columns ``x-coordinate, y-coordinate[, z-coordinate],
  x-velocity, y-velocity[, z-velocity], …``; SI units.
- ``cfdpost``: ANSYS CFD-Post CSV with ``[Name]``/``[Data]`` sections, headers with units in
  brackets (``X [ m ]``, ``Velocity u [ m s^-1 ]``); lengths in m/cm/mm/km/in/ft, velocities
  in m/cm/mm per second, km/h and knots are converted to SI; ``[Faces]`` sections are ignored;
  several locations exported to one file (a ``[Name]``/``[Data]`` pair each) are read together.
- ``paraview``: ParaView's CSV (``"Points:0","Points:1","Points:2","U:0","U:1","U:2"``; tabs
  instead of commas when saved as .tsv) or a plain ``x,y[,z],u,v[,w]`` CSV (or ``;``-separated,
  units in brackets or parentheses: ``x (m)``); a resample's rows with vtkValidPointMask = 0
  are dropped.
- ``vtk``: .vtu/.vtk/.vtp/.vtm/.vts/.vtr/.vti (pyvista; under another name by its content), a
  vector named U, Velocity or velocity (any case) or scalars x-velocity, y-velocity, as point
  or cell data; a .pvd time in several parts is merged.
- ``openfoam``: an OpenFOAM case folder (or its .foam / controlDict file): U at the cell
  centres of the latest time (``time=0``: potentialFoam's 0/), reconstructed or decomposed,
  gzipped or not.

Every mistake in the file is a UserError naming the file, the field and the problem; samples
repeated at one location with the same velocity are merged. Besides
NaN/inf, a sample whose speed |U| overflows to infinity (huge but finite components such as
1e308, or values that overflow once converted to SI) is rejected, and so are coordinates whose
extent overflows: every FlowField returned has finite points, velocities and speeds.
"""

from __future__ import annotations

import csv
import io
import re
import warnings
from pathlib import Path

import numpy as np

from cfd.artifact import FlowField
from cfd.openfoam.results import has_file, read_foam_case
from cfd.vtkprobe import probe_vtk
from pierpath.ground.errors import UserError
from pierpath.ground.files import why_missing

FORMATS = ("auto", "fluent", "cfdpost", "paraview", "vtk", "openfoam")
VTK_SUFFIXES = (".vtu", ".vtk", ".vtp", ".vtm", ".vts", ".vtr", ".vti", ".pvtu", ".pvd")
#: ParaView's JSON file series (``case.vtm.series``: files with their times).
SERIES_SUFFIX = ".series"
VECTOR_NAMES = ("U", "Velocity", "velocity", "UMean", "U_mean", "vel")

#: Length and speed units as CFD-Post writes them (spaces removed), in SI.
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "km": 1e3, "in": 0.0254, "ft": 0.3048}
SPEED_UNITS = {"ms^-1": 1.0, "m/s": 1.0, "cms^-1": 1e-2, "cm/s": 1e-2, "mms^-1": 1e-3,
               "mm/s": 1e-3, "kmh^-1": 1 / 3.6, "km/h": 1 / 3.6, "kn": 1852 / 3600,
               "knot": 1852 / 3600, "fts^-1": 0.3048, "ft/s": 0.3048}

ROLES = ("x", "y", "z", "u", "v", "w")
_AXIS = {"x": 0, "y": 1, "z": 2, "u": 0, "v": 1, "w": 2}
#: Normalized column names (lower case, single spaces, no units) for each role.
ALIASES = {
    "x": {"x", "x-coordinate", "x coordinate", "points:0", "points_0", "coordinates:0",
          "cellcenters:0"},
    "y": {"y", "y-coordinate", "y coordinate", "points:1", "points_1", "coordinates:1",
          "cellcenters:1"},
    "z": {"z", "z-coordinate", "z coordinate", "points:2", "points_2", "coordinates:2",
          "cellcenters:2"},
}
_VEL_PREFIX = r"(?:u|umean|u_mean|velocity|vel|velocity in stn frame|mean velocity)"
_VEL_PATTERNS = {
    "u": (rf"^{_VEL_PREFIX}[:_ .]?(?:0|u|x)$", r"^x-velocity$", r"^(?:u|ux|vx|velocity-x)$"),
    "v": (rf"^{_VEL_PREFIX}[:_ .]?(?:1|v|y)$", r"^y-velocity$", r"^(?:v|uy|vy|velocity-y)$"),
    "w": (rf"^{_VEL_PREFIX}[:_ .]?(?:2|w|z)$", r"^z-velocity$", r"^(?:w|uz|vz|velocity-z)$"),
}
#: How each format names the required columns, for the error messages.
DISPLAY = {
    "fluent": {"x": "x-coordinate", "y": "y-coordinate", "u": "x-velocity", "v": "y-velocity"},
    "cfdpost": {"x": "X", "y": "Y", "u": "Velocity u", "v": "Velocity v"},
    "paraview": {"x": "Points:0 (or x)", "y": "Points:1 (or y)", "u": "U:0 (or u)",
                 "v": "U:1 (or v)"},
}


def read_export(path, fmt: str = "auto", time: float | None = None) -> FlowField:
    """Read a user's CFD export into a FlowField (metadata: source export, file, format, ndim).

    `time`: the time to read from a time series (``.pvd``, ``.vtm.series``, an OpenFOAM case);
    default the last one. A field without extent in x or y (a line, a vertical plane) is
    refused: the planning grid is a horizontal x-y window.
    """
    path = Path(path)
    if fmt not in FORMATS:
        raise UserError(f"{path}: unknown export format '{fmt}' (choose from "
                        f"{', '.join(FORMATS)})")
    if not path.exists():
        raise UserError(f"{path}: {why_missing(path)}")
    check_regular(path)
    if fmt == "auto":
        fmt = detect_format(path)
    if time is not None and fmt not in ("vtk", "openfoam"):
        raise UserError(f"{path}: a {fmt} export holds one time; a time ({time:g}) applies to "
                        f"a .pvd / .vtm.series series or an OpenFOAM case")
    if fmt == "openfoam":
        flow = _read_openfoam(path, time)
    elif fmt == "vtk":
        flow = _read_vtk(path, time)
    else:
        if path.is_dir():
            raise UserError(f"{path}: is a folder, not a {fmt} export file")
        text = _read_text(path)
        reader = {"fluent": _parse_fluent, "cfdpost": _parse_cfdpost,
                  "paraview": _parse_paraview}[fmt]
        names, rows, delimiter = reader(path, text)
        flow = _table_to_flow(path, fmt, names, rows, delimiter)
    flow.metadata.update({"source": "export", "file": str(path), "format": fmt})
    flow.metadata.setdefault("ndim", flow.ndim)
    _check_extent(path, flow)
    return flow


def check_regular(path: Path) -> None:
    """UserError unless `path` is a folder or a regular file: a FIFO would hang the reader and
    a device such as /dev/zero never ends."""
    import stat

    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(mode) else
                "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
                "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
        raise UserError(f"{path}: is {kind}, not an export file; save the export to a file")


def _check_extent(path: Path, flow: FlowField) -> None:
    """A line (centre-line samples) or a vertical plane cannot give an x-y planning grid."""
    if flow.mesh is not None:
        b = np.asarray(flow.mesh.bounds, dtype=float)
        span = b[1::2] - b[0::2]
    else:
        span = np.ptp(flow.points, axis=0)
    flat = [a for a in "xy" if not span["xyz".index(a)] > 0]
    if len(flat) == 2 or (flat and not span[2] > 0):
        along = next((a for a in "xyz" if span["xyz".index(a)] > 0), None)
        raise UserError(f"{path}: the export is a line ({len(flow.points)} samples "
                        f"{f'along {along}' if along else 'at one point'}), not a field: "
                        f"export a plane (x-y) or a volume")
    if flat:
        raise UserError(f"{path}: the export is a surface with no extent in {flat[0]} (all "
                        f"samples at {flat[0]} = {flow.points[0, 'xyz'.index(flat[0])]:g} m), "
                        f"not a horizontal x-y plane: export a plane of constant z or a volume")


#: The magic bytes of archives and compressed files (a CFD export is often sent packed).
_PACKED = ((b"\x1f\x8b", "gzip"), (b"PK\x03\x04", "zip"), (b"\xfd7zXZ\x00", "xz"))


def _detect_folder(path: Path) -> str:
    """``openfoam`` for a case folder; else a UserError, naming the VTK files in the folder
    (foamToVTK's VTK/ folder given for the case)."""
    if (path / "system" / "controlDict").is_file():
        return "openfoam"
    try:
        inside = sorted(f.name for f in path.iterdir() if f.is_file() and (
            f.suffix.lower() in VTK_SUFFIXES or f.name.lower().endswith(SERIES_SUFFIX)))
    except OSError:
        inside = []
    hint = (f"; give one of its files instead: {', '.join(inside[:3])}"
            f"{', …' if len(inside) > 3 else ''}" if inside else "")
    raise UserError(f"{path}: a folder but not an OpenFOAM case (no system/controlDict){hint}")


def _check_packed(path: Path, head: bytes) -> None:
    """UserError for a compressed file, an archive (what it is, if known) or UTF-16 text."""
    packed = next((k for m, k in _PACKED if head.startswith(m)), None)
    if packed == "zip":
        _zip_kind(path)
    if packed:
        raise UserError(f"{path}: a compressed file ({packed}): unpack the export first and "
                        f"give the file inside")
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise UserError(f"{path}: UTF-16 text (Excel's 'Unicode Text'?): save it as CSV "
                        f"(UTF-8, comma-separated) instead")


def _zip_kind(path: Path) -> None:
    """UserError naming what a zip file is when it is no packed export: a NumPy .npz (a grid
    map), an Excel or OpenDocument workbook."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()[:200]
    except (zipfile.BadZipFile, OSError):
        return
    if names and all(n.endswith(".npy") for n in names):
        raise UserError(f"{path}: a NumPy .npz archive (a grid map?), not a flow export: a grid "
                        f"map is the planner's input (pierpath plan {path.name}); gridmap reads "
                        f"a CFD export")
    if any(n.startswith("xl/") for n in names) or "content.xml" in names:
        raise UserError(f"{path}: a spreadsheet workbook (.xlsx/.ods), not a text export: save "
                        f"the sheet as CSV (comma-separated) and give that")


def detect_format(path) -> str:
    """Guess the export format from the content (and the suffix where content is binary)."""
    path = Path(path)
    if path.is_dir():
        return _detect_folder(path)
    if path.suffix.lower() in (".foam", ".openfoam") or (
            path.name == "controlDict" and path.parent.name == "system"):
        return "openfoam"
    try:
        with path.open("rb") as stream:
            head = stream.read(4096)
    except OSError as exc:
        raise UserError(f"{path}: cannot read the file ({exc.strerror})") from None
    if not head.strip():
        raise UserError(f"{path}: the file is empty")
    text_head = head.lstrip()
    if text_head.startswith((b"# vtk DataFile", b"<?xml", b"<VTKFile")):
        return "vtk"
    _check_packed(path, head)     # before the suffix: a packed `case.vtu.gz` renamed `case.vtu`
    if path.suffix.lower() in VTK_SUFFIXES or path.name.lower().endswith(SERIES_SUFFIX):
        return "vtk"
    if b"\0" in head:
        raise UserError(f"{path}: a binary file of unknown format (expected a Fluent, CFD-Post "
                        f"or ParaView CSV, a VTK file or an OpenFOAM case)")
    text = _decode_head(head)
    if text is None:
        raise UserError(f"{path}: not a text file (not UTF-8) and not a VTK file")
    lines = text.splitlines()
    nonblank = [ln.strip() for ln in lines if ln.strip()]
    if not nonblank:
        raise UserError(f"{path}: the file is empty (only blanks)")
    if any(ln.startswith(("[Name]", "[Data]")) for ln in nonblank[:20]):
        return "cfdpost"
    first = nonblank[0].lower()
    if first.startswith(("nodenumber", "cellnumber")):
        return "fluent"
    roles = _roles([_normalize(c) for c in _split(nonblank[0])])
    if {"x", "u"} <= set(roles) or {"x", "y"} <= set(roles) or {"u", "v"} <= set(roles):
        return "paraview"      # with half of x, y, u, v: the reader names what is missing
    raise UserError(f"{path}: unknown export format: its first line names no x, y (or "
                    f"Points:0, Points:1) and u, v (or U:0, U:1) columns, comma-, tab- or "
                    f"semicolon-separated")


_CONTROL = re.compile(rb"[\x00-\x08\x0e-\x19\x1b-\x1f]")


def _decode_head(head: bytes) -> str | None:
    """The first block of a file as `_read_text` decodes the whole: UTF-8 (a character cut at
    the block's end dropped), else Latin-1 (a Windows tool's code page); None for binary bytes
    (control characters) that are not UTF-8."""
    try:
        return head.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        if exc.reason == "unexpected end of data":
            return head[:exc.start].decode("utf-8-sig", errors="replace")
        return None if _CONTROL.search(head) else head.decode("latin-1")


# ------------------------------------------------------------------------------ text formats

#: The longest line a text export may have: real ones hold a few kB (one value per column); a
#: file without line breaks would otherwise be split into millions of fields (minutes, GBs).
MAX_LINE = 1 << 20


def _read_text(path: Path) -> str:
    try:
        data = _read_lines_bounded(path)
    except OSError as exc:
        raise UserError(f"{path}: cannot read the file ({exc.strerror})") from None
    if b"\0" in data[:65536]:
        _check_packed(path, data[:4])
        raise UserError(f"{path}: a binary file, not a text export")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        try:
            return data.decode("latin-1")
        except UnicodeDecodeError:
            raise UserError(f"{path}: not a readable text file") from None


def _read_lines_bounded(path: Path) -> bytes:
    """The file's bytes, read in blocks of MAX_LINE; UserError at the first line (ended by LF or
    CR) longer than MAX_LINE, before the rest is read."""
    chunks: list[bytes] = []
    run = 0                                         # bytes since the last line break
    with path.open("rb") as stream:
        while chunk := stream.read(MAX_LINE):
            breaks = [i for i in (chunk.find(b"\n"), chunk.find(b"\r")) if i >= 0]
            longest = run + (min(breaks) if breaks else len(chunk))
            if breaks:
                run = len(chunk) - 1 - max(chunk.rfind(b"\n"), chunk.rfind(b"\r"))
            else:
                run = longest
            if longest > MAX_LINE:
                before = b"".join(chunks)
                line = (before.count(b"\n") or before.count(b"\r")) + 1
                raise UserError(f"{path}: line {line} is longer than {MAX_LINE >> 20} MB without "
                                f"a line break: not a text export (binary data, or a file "
                                f"written without line breaks?)")
            chunks.append(chunk)
    return b"".join(chunks)


def _delimiter(line: str) -> str | None:
    """The field delimiter of a line: a comma, else a tab (ParaView's .tsv), else None (blanks:
    Fluent's space-delimited export)."""
    return ("," if "," in line else "\t" if "\t" in line else ";" if ";" in line else
            "," if '"' in line else None)


def _split(line: str) -> list[str]:
    """Split one line on commas or tabs (CSV rules, quotes allowed) or, without either, on
    blanks."""
    delimiter = _delimiter(line)
    if delimiter:
        return [c.strip() for c in next(csv.reader(io.StringIO(line), delimiter=delimiter,
                                                   skipinitialspace=True))]
    return line.split()


def _normalize(name: str) -> str:
    return " ".join(name.strip().strip('"').strip().lower().split())


def _strip_unit(name: str) -> tuple[str, str | None]:
    m = re.match(r"^(.*?)\s*(?:\[(.*)\]|\((.*)\))\s*$", name)
    if m and m.group(3) is not None:                   # `x (m)`, `u (m/s)`
        return m.group(1).strip(), "".join(m.group(3).split())
    if not m:
        return name.strip(), None
    return m.group(1).strip(), "".join(m.group(2).split())


def _roles(names: list[str]) -> dict[str, int]:
    """Map roles x, y, z, u, v, w to column indices from normalized names (first match wins)."""
    found: dict[str, int] = {}
    for i, raw in enumerate(names):
        name, _ = _strip_unit(raw)
        for role in ("x", "y", "z"):
            if name in ALIASES[role] and role not in found:
                found[role] = i
        for role, pats in _VEL_PATTERNS.items():
            if role not in found and any(re.match(p, name) for p in pats):
                found[role] = i
    return found


def _data_lines(lines: list[str], start: int, stop_at_section: bool):
    """(line number, line) of the non-blank data lines from line index `start` on (up to the
    next ``[Section]`` with `stop_at_section`); blank lines are skipped."""
    for i in range(start, len(lines)):
        line = lines[i].strip()
        if not line:
            continue
        if stop_at_section and line.startswith("["):
            return
        yield i + 1, line


def _parse_fluent(path: Path, text: str):
    lines = text.splitlines()
    idx = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if idx is None:
        raise UserError(f"{path}: the file is empty")
    if not lines[idx].strip().lower().startswith(("nodenumber", "cellnumber")):
        raise UserError(f"{path}: not a Fluent ASCII export (the header should start with "
                        f"'nodenumber' or 'cellnumber')")
    return _split(lines[idx]), list(_data_lines(lines, idx + 1, False)), _delimiter(lines[idx])


def _parse_cfdpost(path: Path, text: str):
    # a spreadsheet re-save pads every line with commas (`[Data],,,,,`, `1,2,3,`): drop them
    lines = [ln.rstrip(" \t,") for ln in text.splitlines()]
    sections = [i for i, ln in enumerate(lines) if ln.strip() == "[Data]"]
    if not sections:
        raise UserError(f"{path}: CFD-Post export without a [Data] section")
    # several locations exported together: one [Name]/[Data] pair each, the same columns
    names, rows = None, []
    for data_idx in sections:
        hdr = next((i for i in range(data_idx + 1, len(lines)) if lines[i].strip()), None)
        if hdr is None or lines[hdr].strip().startswith("["):
            raise UserError(f"{path}: CFD-Post [Data] section at line {data_idx + 1} has no "
                            f"header line (truncated file?)")
        if names is None:
            names, delimiter = _split(lines[hdr]), _delimiter(lines[hdr])
        elif [_normalize(n) for n in _split(lines[hdr])] != [_normalize(n) for n in names]:
            raise UserError(f"{path}: the [Data] section at line {data_idx + 1} has other "
                            f"columns than the first (line {sections[0] + 1}); export the "
                            f"same variables for every location")
        rows += _data_lines(lines, hdr + 1, True)
    return names, rows, delimiter



def _parse_paraview(path: Path, text: str):
    lines = text.splitlines()
    idx = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if idx is None:
        raise UserError(f"{path}: the file is empty")
    return _split(lines[idx]), list(_data_lines(lines, idx + 1, False)), _delimiter(lines[idx])


def _unit_scale(path: Path, raw: str, role: str) -> float:
    _, unit = _strip_unit(raw)
    if unit is None:
        return 1.0
    table = LENGTH_UNITS if role in ("x", "y", "z") else SPEED_UNITS
    if unit not in table:
        raise UserError(f"{path}: column '{raw.strip()}': unknown unit '[{unit}]' (known: "
                        f"{', '.join(table)})")
    return table[unit]


#: rows converted to floats at a time: the strings of a whole big export at once took 8× its
#: size in memory
TABLE_BLOCK = 100_000


def _floats(path: Path, picked: list, rows, first: int, names, cols) -> np.ndarray:
    """The picked cells of rows[first:first + len(picked)] as floats; UserError naming the
    line and column of the first cell that is not a number."""
    try:
        return np.asarray(picked, dtype=float)
    except ValueError:
        for i, row in enumerate(picked):
            for j, cell in enumerate(row):
                try:
                    float(cell)
                except ValueError:
                    raise UserError(f"{path}: line {rows[first + i][0]}, column "
                                    f"'{names[cols[j]].strip()}': not a number '{cell}'") from None
        raise


def _plain_table(rows, delimiter: str | None, ncol: int, cols: list[int]):
    """The used columns of a table whose every line is `ncol` plain numbers (numpy's C
    reader, `numpy.loadtxt`: no quotes, comments or empty fields); None for any other table,
    which `_checked_table` then reads (and refuses in one line naming the row and column).
    Both read a number to the same float."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            table = np.loadtxt((line for _, line in rows), dtype=float, delimiter=delimiter,
                               comments=None, ndmin=2, quotechar=None)
    except (ValueError, Warning):
        return None
    if table.shape != (len(rows), ncol):
        return None
    return np.ascontiguousarray(table[:, cols])


def _checked_table(path: Path, names: list[str], rows, delimiter: str | None, ncol: int,
                   cols: list[int]) -> np.ndarray:
    """The used columns of the table line by line (a `TABLE_BLOCK` of rows converted at a
    time): a row of another length, or a cell that is not a number, is a UserError naming
    its line (and column)."""
    lines = (line for _, line in rows)
    if delimiter:
        table = csv.reader(lines, delimiter=delimiter, skipinitialspace=True)
    else:
        table = (line.split() for line in lines)
    blocks, picked = [], []         # only the used columns, as floats a block at a time
    for (lineno, _), fields in zip(rows, table, strict=True):
        if len(fields) != ncol:
            why = ("truncated file?" if len(fields) < ncol else
                   "more than the header names: a trailing comma, or decimal commas?")
            raise UserError(f"{path}: line {lineno} has {len(fields)} values, expected {ncol} "
                            f"({why})")
        picked.append([fields[c] for c in cols])
        if len(picked) == TABLE_BLOCK:
            blocks.append(_floats(path, picked, rows, sum(map(len, blocks)), names, cols))
            picked = []
    if picked:
        blocks.append(_floats(path, picked, rows, sum(map(len, blocks)), names, cols))
    return np.concatenate(blocks)


def _table_to_flow(path: Path, fmt: str, names: list[str], rows,
                   delimiter: str | None) -> FlowField:
    """Check and convert a parsed table (header names, numbered data lines split on the
    header's `delimiter`, `_delimiter`) into a FlowField."""
    normalized = [_normalize(n) for n in names]
    roles = _roles(normalized)
    missing = [r for r in ("x", "y", "u", "v") if r not in roles]
    if missing:
        shown = ", ".join(f"'{DISPLAY[fmt][r]}'" for r in missing)
        found = (f"columns found: {', '.join(n.strip() for n in names) or 'none'}" if roles
                 else "no coordinate or velocity column in the header: not an export?")
        if fmt == "paraview" and "x" not in roles and "u" in roles:
            found += ("; ParaView saves no coordinates with cell data: save point data, or "
                      "apply Cell Centers first")
        raise UserError(f"{path}: missing column{'s' if len(missing) > 1 else ''} {shown} "
                        f"({found})")
    if not rows:
        raise UserError(f"{path}: no data rows after the header (empty or truncated file)")
    ncol = len(names)
    used = [r for r in ROLES if r in roles]
    cols = [roles[r] for r in used]
    mask = next((i for i, n in enumerate(normalized) if n == "vtkvalidpointmask"), None)
    read = cols + ([mask] if mask is not None else [])
    values = _plain_table(rows, delimiter, ncol, read)
    if values is None:
        values = _checked_table(path, names, rows, delimiter, ncol, read)
    total = len(rows)
    if mask is not None:
        values, rows = _valid_points(path, values, rows)
    bad = ~np.isfinite(values).all(axis=1)
    if bad.any():
        first = rows[int(np.argmax(bad))][0]
        raise UserError(f"{path}: {int(bad.sum())} row(s) with NaN or infinite values, the "
                        f"first at line {first}")
    scale = np.array([_unit_scale(path, normalized[roles[r]], r) for r in used])
    with np.errstate(over="ignore"):
        values = values * scale
    bad = ~np.isfinite(values).all(axis=1)
    if bad.any():
        first = rows[int(np.argmax(bad))][0]
        raise UserError(f"{path}: {int(bad.sum())} row(s) with values too large once converted "
                        f"to SI units (infinite), the first at line {first}")
    points = np.zeros((len(values), 3))
    vel = np.zeros((len(values), 3))
    for k, r in enumerate(used):
        (points if r in "xyz" else vel)[:, _AXIS[r]] = values[:, k]
    _check_samples(path, points, vel, lambda i: f"line {rows[i][0]}", "row")
    slab = _one_cell_thick_planes(points, vel)
    if slab is not None:
        # a 2D case's front and back planes (OpenFOAM's empty patches, saved as points):
        # the flow is the lower plane's, in the plane
        lower = points[:, 2] == slab[0]
        points, vel = points[lower], vel[lower]
        rows = [row for row, k in zip(rows, lower, strict=True) if k]
        values = values[lower]
        vel[:, 2] = 0.0
    keep = _merge_duplicates(path, points, vel, [ln for ln, _ in rows])
    if keep is not None:
        points, vel = points[keep], vel[keep]
    ndim = 3 if np.ptp(points[:, 2]) > 0 else 2
    if ndim == 2:
        points[:, 2] = 0.0
    meta = {"ndim": ndim, "columns": [n.strip() for n in names], "rows": len(values)}
    if slab is not None:
        meta["one_cell_thick_planes"] = [float(z) for z in slab]
    if keep is not None:
        meta["duplicates_merged"] = len(values) - len(keep)
    if mask is not None:
        meta["invalid_points_dropped"] = total - len(rows)
    return FlowField(points, vel, meta)


def _one_cell_thick_planes(points: np.ndarray, vel: np.ndarray) -> tuple[float, float] | None:
    """The two z levels of a one-cell-thick slab, or None (a field on one plane, or a 3D
    one): a 2D case's points on its front and back planes, the same (x, y) and the same
    in-plane velocity on both, no w (two layers of a 3D export differ in one of them)."""
    levels = np.unique(points[:, 2])
    if len(levels) != 2:
        return None
    on = [points[:, 2] == z for z in levels]
    if on[0].sum() != on[1].sum():
        return None
    order = [np.lexsort((points[k, 1], points[k, 0])) for k in on]
    xy = [points[k][o, :2] for k, o in zip(on, order, strict=True)]
    uv = [vel[k][o] for k, o in zip(on, order, strict=True)]
    scale = max(float(np.abs(vel).max()), 1e-300)
    if not np.array_equal(xy[0], xy[1]) or np.abs(vel[:, 2]).max() > 1e-6 * scale \
            or not np.allclose(uv[0], uv[1], rtol=1e-6, atol=1e-6 * scale):
        return None
    return float(levels[0]), float(levels[1])


def _valid_points(path: Path, values: np.ndarray, rows):
    """The rows of a ParaView resample (Resample To Image / With Dataset) whose last column,
    vtkValidPointMask, is not 0: the others lie outside the sampled data and carry U = 0 or
    NaN, not a flow."""
    keep = values[:, -1] != 0
    if not keep.any():
        raise UserError(f"{path}: every row has vtkValidPointMask = 0: ParaView's resample "
                        f"found no data at any point (the sampled region lies outside the "
                        f"dataset)")
    if keep.all():
        return values[:, :-1], rows
    return values[keep, :-1], [row for row, k in zip(rows, keep, strict=True) if k]


def _check_samples(path: Path, points: np.ndarray, vel: np.ndarray, label, what: str) -> None:
    """UserError unless the samples are usable downstream: finite locations, finite speeds
    |U| (huge but finite components such as 1e308 overflow when squared) and a finite extent.

    `label(i)` names sample i in the message (``line 12``, ``cell 3``); `what` is its kind.
    """
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise UserError(f"{path}: {int(bad.sum())} {what}(s) with NaN or infinite coordinates, "
                        f"the first at {label(int(np.argmax(bad)))}")
    with np.errstate(over="ignore"):
        speed = np.linalg.norm(vel, axis=1)
        extent = np.ptp(points, axis=0) if len(points) else np.zeros(3)
    bad = ~np.isfinite(speed)
    if bad.any():
        raise UserError(f"{path}: {int(bad.sum())} {what}(s) where the speed |U| overflows "
                        f"(components up to {np.abs(vel).max():.3g} m/s), the first at "
                        f"{label(int(np.argmax(bad)))}")
    if not np.isfinite(extent).all():
        raise UserError(f"{path}: the coordinates span more than the largest float (up to "
                        f"{np.abs(points).max():.3g} m)")


def _merge_duplicates(path: Path, points: np.ndarray, vel: np.ndarray, where):
    """The indices of the samples to keep when some share a location with the same velocity
    (two CFD-Post locations sharing an edge): the first of each; None without duplicates.
    UserError if two at one location differ (how many, the first line/index and both values).
    """
    order = np.lexsort(points.T[::-1])          # by x, then y, then z; stable
    ordered = points[order]
    repeat = np.zeros(len(points), dtype=bool)
    repeat[1:] = (ordered[1:] == ordered[:-1]).all(axis=1)
    if not repeat.any():
        return None
    values = vel[order]
    differ = repeat.copy()
    differ[1:] &= (values[1:] != values[:-1]).any(axis=1)
    if differ.any():
        k = int(np.flatnonzero(differ)[np.argmin(order[differ])])
        first, other = int(order[k]), int(order[k - 1])

        def name(i):
            return where[i] if isinstance(where[i], str) else f"line {where[i]}"

        def shown(v):
            return f"({', '.join(f'{c:.6g}' for c in v)})"

        raise UserError(f"{path}: {int(differ.sum())} duplicate point(s) with another velocity "
                        f"than an earlier sample at the same coordinates, the first at "
                        f"{name(first)}: {shown(points[first])} m has U = {shown(vel[first])} "
                        f"m/s there and {shown(vel[other])} m/s at {name(other)}")
    return np.sort(order[~repeat])


# ---------------------------------------------------------------------------- VTK, OpenFOAM

def _read_vtk(path: Path, time: float | None = None) -> FlowField:
    import pyvista as pv

    if path.is_dir():
        raise UserError(f"{path}: is a folder, not a VTK file")
    if path.name.lower().endswith(SERIES_SUFFIX) or path.suffix.lower() == ".pvd":
        files = _series_files(path, time)
        if len(files) == 1:
            return _read_vtk(files[0], None)
        # the parts (pieces, blocks) of one time: merged like a multiblock's leaves
        data = _main_block(path, pv.MultiBlock([_load_vtk(f) for f in files]))
    else:
        if time is not None:
            raise UserError(f"{path}: one VTK file holds one time; a time applies to a .pvd or "
                            f".vtm.series")
        data = _load_vtk(path)
        if isinstance(data, pv.MultiBlock):
            data = _main_block(path, data)
    if data is None or data.n_points == 0:
        raise UserError(f"{path}: the VTK file holds no points (empty or truncated file)")
    found = _vtk_velocity(data)
    if found:
        return _vtk_flow(path, data, *found)
    names = list(data.point_data) + list(data.cell_data)
    raise UserError(f"{path}: missing velocity (a vector named one of "
                    f"{', '.join(VECTOR_NAMES)}, any case, or scalars x-velocity, y-velocity) "
                    f"(arrays: {', '.join(names) or 'none'})")


def _vtk_velocity(data):
    """(name, location, values) of the velocity in a VTK dataset: a vector of VECTOR_NAMES
    (exact, else in any case: VELOCITY), else scalar components (x-velocity, y-velocity[,
    z-velocity] as Fluent exports them, or u, v[, w]); None if there is none."""
    places = [(loc, arrays) for loc, arrays in (("cell", data.cell_data),
                                                ("point", data.point_data))
              if loc == "point" or data.n_cells > 0]
    for fold in (str, str.lower):
        for name in VECTOR_NAMES:
            for loc, arrays in places:
                match = next((n for n in arrays if fold(n) == fold(name)), None)
                if match is not None:
                    return match, loc, np.asarray(arrays[match], dtype=float)
    for loc, arrays in places:
        names = [n for n in arrays if np.asarray(arrays[n]).ndim == 1]
        roles = _roles([_normalize(n) for n in names])
        if "u" in roles and "v" in roles:
            picked = [names[roles[r]] for r in ("u", "v", "w") if r in roles]
            vel = np.zeros((len(arrays[picked[0]]), 3))
            for k, n in enumerate(picked):
                vel[:, k] = np.asarray(arrays[n], dtype=float)
            return ", ".join(picked), loc, vel
    return None


def _load_vtk(path: Path):
    """The dataset of a VTK file (any type, by suffix or content), read safely."""
    import pyvista as pv

    ext = path.suffix.lower() if path.suffix.lower() in VTK_SUFFIXES else _vtk_ext(path)
    probe_vtk(path, ext)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return pv.read(path, force_ext=ext)
    except Exception as exc:  # noqa: BLE001 - VTK raises many types for a bad file
        raise UserError(f"{path}: not a readable VTK file ({exc})") from None


def _series_files(path: Path, time: float | None) -> list[Path]:
    """The files of a ``.vtm.series`` (JSON) or ``.pvd`` (XML) at `time` (default: the last):
    one, or a .pvd's several parts of that time.

    OpenFOAM v1912's foamToVTK names ``case_30.vtm`` in its series without writing it; the
    ``case_30/internal.vtu`` beside it is read then."""
    try:
        text = path.read_text(encoding="utf-8")
        if path.suffix.lower() == ".pvd":
            import xml.etree.ElementTree as ET

            entries = [(float(e.get("timestep", 0)), e.get("file"))
                       for e in ET.fromstring(text).iter("DataSet")]
        else:
            import json

            entries = [(float(e.get("time", 0)), e["name"]) for e in json.loads(text)["files"]]
    except Exception:  # noqa: BLE001 - broken JSON/XML, missing keys, odd values
        raise UserError(f"{path}: not a readable {'.pvd' if path.suffix == '.pvd' else '.series'}"
                        f" file (expected a list of files with their times)") from None
    entries = [(t, f) for t, f in entries if f]
    if not entries:
        raise UserError(f"{path}: the series lists no file")
    times = sorted({t for t, _ in entries})
    if time is None:
        chosen = times[-1]
    else:
        chosen = next((t for t in times if np.isclose(t, time, rtol=1e-9, atol=1e-12)), None)
        if chosen is None:
            raise UserError(f"{path}: no time {time:g} in the series (times: "
                            f"{', '.join(f'{t:g}' for t in times)})")
    out = []
    for name in dict.fromkeys(f for t, f in entries if t == chosen):
        target = path.parent / name
        if not target.is_file():
            fallback = target.with_suffix("") / "internal.vtu"
            if not fallback.is_file():
                raise UserError(f"{path}: its file for time {chosen:g}, {name}, does not exist")
            target = fallback
        out.append(target)
    return out


def _main_block(path: Path, blocks):
    """The flow part of a multiblock: its leaves of the highest cell dimension that carry a
    velocity (foamToVTK's ``internal``, not the boundary patches), merged if several."""
    leaves, names = [], []

    def walk(block):
        for k, item in enumerate(block):
            if item is None:
                continue
            if hasattr(item, "n_blocks"):
                walk(item)
            elif item.n_points:
                leaves.append(item)
                names.append(block.get_block_name(k) or f"block {k}")

    walk(blocks)
    with_u = [(b, nm) for b, nm in zip(leaves, names, strict=True)
              if _vtk_velocity(b) is not None]
    if not with_u:
        return leaves[0] if leaves else None
    dims = [_cell_dim(b) for b, _ in with_u]
    top = [(b, nm) for (b, nm), d in zip(with_u, dims, strict=True) if d == max(dims)]
    if max(dims) == 2 and len(top) > 1 and any(np.ptp(np.asarray(b.points)[:, 2]) > 0
                                                for b, _ in top):
        shown = ", ".join(nm for _, nm in top)
        raise UserError(f"{path}: its blocks with a velocity are surfaces, not all "
                        f"horizontal planes ({shown}): boundary patches (foamToVTK's "
                        f"boundary.vtm?), not the flow field; give the internal field "
                        f"(foamToVTK's internal.vtu, or the case's .vtm.series)")
    if len(top) == 1:
        return top[0][0]
    import pyvista as pv

    return pv.MultiBlock([b for b, _ in top]).combine(merge_points=True)


def _cell_dim(data) -> int:
    """The largest dimension of the cells (0 vertices, 1 lines, 2 faces, 3 volumes)."""
    from vtkmodules.vtkCommonDataModel import vtkCellTypes

    if data.n_cells == 0:
        return 0
    grid = data.cast_to_unstructured_grid() if hasattr(data, "cast_to_unstructured_grid") \
        else data
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return max(vtkCellTypes.GetDimension(int(t)) for t in np.unique(grid.celltypes))


def one_cell_thick(grid) -> bool:
    """True for a 2D case's mesh: volume cells in one layer between two planes of constant z
    (OpenFOAM's one-cell-thick 2D cases, written by foamToVTK or read from the case)."""
    if grid.n_cells == 0 or _cell_dim(grid) != 3:
        return False
    z = np.asarray(grid.points)[:, 2]
    lo, hi = z.min(), z.max()
    if not hi > lo:
        return False
    tol = 1e-6 * (hi - lo)
    return bool(np.all((np.abs(z - lo) <= tol) | (np.abs(z - hi) <= tol)))


def cut_mid_depth(grid, name: str, loc: str):
    """The one-cell-thick `grid` cut at mid-depth: polygons at z = 0 carrying `name` (w = 0),
    exactly as `cfd.openfoam.results.read_foam_case` reads a 2D case."""
    zmid = 0.5 * (grid.bounds[4] + grid.bounds[5])
    mesh = grid.slice(normal="z", origin=(0.0, 0.0, zmid)).cast_to_unstructured_grid()
    mesh.points[:, 2] = 0.0
    arrays = mesh.cell_data if loc == "cell" else mesh.point_data
    vel = np.asarray(arrays[name], dtype=float).copy()
    vel[:, 2] = 0.0
    return mesh, vel


_XML_TYPES = {"UnstructuredGrid": ".vtu", "PUnstructuredGrid": ".pvtu", "PolyData": ".vtp",
              "vtkMultiBlockDataSet": ".vtm", "StructuredGrid": ".vts",
              "RectilinearGrid": ".vtr", "ImageData": ".vti"}


def _vtk_ext(path: Path) -> str:
    """The VTK suffix matching the file's content (legacy or the XML type attribute)."""
    head = path.read_bytes()[:4096].lstrip()
    if head.startswith(b"# vtk DataFile"):
        return ".vtk"
    m = re.search(rb'<VTKFile[^>]*?\stype="(\w+)"', head)   # not header_type="UInt64"
    if m and m.group(1).decode() in _XML_TYPES:
        return _XML_TYPES[m.group(1).decode()]
    raise UserError(f"{path}: a VTK XML file of unknown type")


def _vtk_flow(path: Path, data, name: str, loc: str, vel: np.ndarray) -> FlowField:
    if vel.ndim != 2 or vel.shape[1] not in (2, 3):
        raise UserError(f"{path}: array '{name}' is not a 2- or 3-component vector")
    bad = ~np.isfinite(vel).all(axis=1)
    if bad.any():
        raise UserError(f"{path}: {int(bad.sum())} {loc}(s) with NaN or infinite '{name}', the "
                        f"first at {loc} {int(np.argmax(bad))}")
    has_cells = data.n_cells > 0 and _cell_dim(data) >= 2
    mesh = None
    if has_cells:
        grid = data.cast_to_unstructured_grid() if hasattr(
            data, "cast_to_unstructured_grid") else data
        if vel.shape[1] == 2:
            vel = np.column_stack([vel, np.zeros(len(vel))])
        if one_cell_thick(grid):
            grid = grid.copy(deep=False)
            grid.clear_data()
            (grid.cell_data if loc == "cell" else grid.point_data)[name] = vel
            mesh, vel = cut_mid_depth(grid, name, loc)
            mesh.clear_data()
            points = np.asarray(mesh.cell_centers().points if loc == "cell" else mesh.points,
                                dtype=float)
            _check_samples(path, points, vel, lambda i: f"{loc} {i}", loc)
            return FlowField(points, vel, {"ndim": 2, "array": name, "location": loc,
                                           "cut": "one cell thick: cut at mid-depth"},
                             mesh=mesh)
        mesh = grid
    if loc == "cell":
        points = np.asarray(data.cell_centers().points, dtype=float)
    else:
        points = np.asarray(data.points, dtype=float)
    if points.shape != (len(vel), 3):
        raise UserError(f"{path}: {len(points)} {loc}(s) but {len(vel)} '{name}' vectors")
    _check_samples(path, points, vel, lambda i: f"{loc} {i}", loc)
    keep = None
    if loc == "point" and mesh is None:
        keep = _merge_duplicates(path, points, vel, [f"point {i}" for i in range(len(points))])
    merged = {} if keep is None else {"duplicates_merged": len(points) - len(keep)}
    if keep is not None:
        points, vel = points[keep], vel[keep]
    ndim = 3 if np.ptp(points[:, 2]) > 0 else 2
    return FlowField(points, vel, {"ndim": ndim, "array": name, "location": loc, **merged},
                     mesh=mesh)


def _read_openfoam(path: Path, time: float | None = None) -> FlowField:
    case = path
    if path.is_file():
        if path.name == "controlDict":
            case = path.parent.parent
        elif path.suffix.lower() in (".foam", ".openfoam"):
            case = path.parent
        else:
            raise UserError(f"{path}: not an OpenFOAM case (give the case folder, its "
                            f"system/controlDict or a .foam file)")
    decomposed = _decomposed(case, time)
    if not decomposed and not _times(case) and any(case.glob("processors[0-9]*")):
        shown = sorted(p.name for p in case.glob("processors[0-9]*"))[0]
        raise UserError(f"{case}: collated case ({shown}/, a parallel run written with the "
                        f"collated file handler): run reconstructPar first")
    _check_foam_files(case, time=time)
    for processor in sorted(case.glob("processor[0-9]*")) if decomposed else ():
        _check_foam_files(processor, control=case / "system" / "controlDict", time=time)
    try:
        points, vel, mesh, ndim, t = read_foam_case(case, "U", time_value=time,
                                                    decomposed=decomposed)
    except (KeyError, IndexError, ValueError) as exc:
        # a mesh VTK reads but cannot cut at mid-depth (mangled points) leaves no cells or no U
        raise UserError(f"{case}: unreadable OpenFOAM case ({type(exc).__name__}: "
                        f"{' '.join(str(exc).split())[:120]})") from None
    bad = ~np.isfinite(vel).all(axis=1)
    if bad.any():
        raise UserError(f"{case}: {int(bad.sum())} cell(s) with NaN or infinite U at time "
                        f"{t:g}, the first at cell {int(np.argmax(bad))}")
    _check_samples(case, points, vel, lambda i: f"cell {i}", "cell")
    meta = {"ndim": ndim, "time": t, "case": str(case)}
    if decomposed:
        meta["decomposed"] = len(list(case.glob("processor[0-9]*")))
    return FlowField(points, vel, meta, mesh=mesh)


def _times(folder: Path) -> list[float]:
    out = []
    for entry in folder.iterdir() if folder.is_dir() else ():
        try:
            value = float(entry.name)
        except ValueError:
            continue
        if value > 0 and entry.is_dir():
            out.append(value)
    return out


def _decomposed(case: Path, time: float | None = None) -> bool:
    """True when the results to read are only in processor*/ (a parallel run not
    reconstructed, or `time` only there; for time 0, processor*/0/ holding U); UserError when
    processor*/ hold a later time than the case folder (a stale reconstruction) and no `time`
    the case folder holds is asked for."""
    processors = sorted(case.glob("processor[0-9]*"))
    if time == 0 and processors:
        # potentialFoam in parallel writes its solution into processor*/0/, leaving the case
        # folder's 0/ the initial field
        return has_file(processors[0] / "0" / "U")
    split = _times(processors[0]) if processors else []
    root = _times(case)
    if not split or not root:
        return bool(split)
    if time is not None:
        if np.isclose(root, time, rtol=1e-9, atol=1e-12).any():
            return False
        return bool(np.isclose(split, time, rtol=1e-9, atol=1e-12).any())
    if max(split) > max(root):
        raise UserError(f"{case}: {processors[0].name}/ holds time {max(split):g}, later than "
                        f"time {max(root):g} of the reconstructed case: run reconstructPar (or "
                        f"pass --time {max(root):g} to read the older one)")
    return False



def _check_foam_files(case: Path, control: Path | None = None,
                      time: float | None = None) -> None:
    """UserError unless every file VTK's OpenFOAM reader will open parses (foamlib) and the
    boundary lists patches with nFaces and startFace: on a mangled dictionary (a missing brace,
    a broken boundary) VTK's reader crashes the interpreter with a segfault instead of failing.

    Checked: system/controlDict, constant/polyMesh/{boundary,points,faces,owner,neighbour}
    (or their .gz) and the fields of `time` (default the latest after 0); about 0.3 s for a
    300k-cell case.
    """
    from foamlib import FoamFile

    mesh = case / "constant" / "polyMesh"
    files = [control or case / "system" / "controlDict"]
    files += [mesh / n for n in ("boundary", "points", "faces", "owner", "neighbour")]
    times = []
    for entry in case.iterdir() if case.is_dir() else ():
        try:
            value = float(entry.name)
        except ValueError:
            continue
        if (value > 0 if time is None else np.isclose(value, time, rtol=1e-9, atol=1e-12)) \
                and entry.is_dir():
            times.append((value, entry))
    if times:
        files += sorted(f for f in max(times)[1].iterdir() if f.is_file())
    for file in files:
        if not file.is_file():
            gz = file.with_name(file.name + ".gz")
            if not gz.is_file():
                continue
            file = gz
        if not file.name.startswith(("boundary", "controlDict")):
            check_foam_lists(file)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                content = FoamFile(file).as_dict()
            if file.name.startswith("boundary"):
                for name, spec in content[None]:
                    spec = dict(spec)
                    for key in ("nFaces", "startFace"):
                        if not isinstance(spec.get(key), int) or spec[key] < 0:
                            raise ValueError(f"patch '{name}' needs a whole number {key} >= 0")
        except Exception as exc:  # noqa: BLE001 - foamlib raises its own types on a broken file
            detail = " ".join(str(exc).split())[:120]
            raise UserError(f"{file}: not a valid OpenFOAM file ({detail})") from None


# A number as OpenFOAM writes it (a subset of what foamlib's list parser takes), possessive: the
# checks below run in linear time whatever the bytes.
_NUM = rb"(?:[-+]?+(?:\d++\.?+\d*+|\.\d++)(?:[eE][-+]?+\d++)?+|[-+]?+(?i:nan|inf(?:inity)?+))"
_LIST_TOKEN = re.compile(rb"(?<![\w.+-])(\d++)\s*+\(|[()]|//[^\n]*+|/\*(?:[^*]|\*(?!/))*+\*/"
                         rb'|"[^"\n]*+"')
_SCALARS = re.compile(rb"\s*+(?:" + _NUM + rb"(?:\s++" + _NUM + rb")*+)?+")
_FACES = re.compile(rb"(?:\s*+\d++\s*+\(\s*+\d++(?:\s++\d++)*+\s*+\))*+")
_ENTRY_DIM = re.compile(rb"\s*+\(\s*+(" + _NUM + rb"(?:\s++" + _NUM + rb")*+)\s*+\)")
_BINARY_SIZE = {"List<scalar>": 1, "List<vector>": 3, "List<symmTensor>": 6,
                "List<tensor>": 9, "List<sphericalTensor>": 1}


def _vectors(dim: int) -> re.Pattern:
    return re.compile(rb"(?>\s*+\(\s*+" + _NUM + (rb"\s++" + _NUM) * (dim - 1) + rb"\s*+\))*+")


def check_foam_lists(file: Path) -> None:
    """UserError unless every counted list ``N( … )`` of an OpenFOAM mesh or field file holds
    its N entries and its closing ``)`` (ASCII) or its N entries' bytes (binary).

    foamlib's list regexes backtrack exponentially on a list they cannot match (a file cut
    mid-list by an interrupted run ran for minutes); this check is linear in the file's size
    and lets through only lists that those regexes match at once."""
    import gzip

    try:
        data = file.read_bytes()
        if file.suffix == ".gz":
            data = gzip.decompress(data)
    except (OSError, EOFError, gzip.BadGzipFile) as exc:
        why = "the gzip stream ends early" if isinstance(exc, EOFError) else exc
        raise UserError(f"{file}: is cut short or unreadable ({why}); the run was "
                        f"interrupted? rerun or remove that time") from None
    header = re.search(rb"FoamFile\s*+\{([^}]*+)\}", data[:4096])
    head = header.group(1) if header else b""
    binary = re.search(rb"format\s++binary", head) is not None
    pos, opened = header.end() if header else 0, []
    while m := _LIST_TOKEN.search(data, pos):
        pos = m.end()
        if m.group(1) is None:
            if m.group(0) == b"(":
                opened.append(m.start())
            elif m.group(0) == b")" and opened:
                opened.pop()
            continue
        count = int(m.group(1))
        if data[max(0, m.start() - 64):m.start()].rstrip()[-1:] == b"(":
            # the first element of a tuple such as a table's (t (u v w)) row: no count
            opened.append(pos - 1)
            continue
        if not binary:
            if _OTHER_ENTRY.match(data, pos):
                # a list of words or of tuples (a table): foamlib judges it, if it is short
                closed = _closing(data, pos, pos + OTHER_LIST_BYTES)
                if closed is None:
                    _cut_short(file, data, m.start(), count, None) if _closing(
                        data, pos, len(data)) is None else _too_long(file, data, m.start())
                pos = closed
                continue
            pos = _check_ascii_list(file, data, m.start(), pos, count)
            continue
        kind = data[max(0, m.start() - 40):m.start()].split()
        size = _binary_size(head, kind[-1].decode("ascii", "replace") if kind else "")
        if size is None:
            return                        # a list of unknown size: foamlib judges it
        end = pos + count * size
        if end >= len(data):
            _cut_short(file, data, m.start(), count, (len(data) - pos) // size)
        if data[end:end + 1] != b")":
            return
        pos = end + 1
    if opened:
        _cut_short(file, data, opened[0], None, None)


def _binary_size(head: bytes, kind: str) -> int | None:
    """The bytes per entry of a binary list after the token `kind` (``List<vector>``), or
    of a file's standalone list by its class; None if unknown."""
    label = 8 if b"label=64" in head else 4
    scalar = 4 if b"scalar=32" in head else 8
    if kind in _BINARY_SIZE:
        return _BINARY_SIZE[kind] * scalar
    if kind == "List<label>":
        return label
    if kind.startswith("List<"):
        return None
    cls = re.search(rb"class\s++(\w+)", head)
    cls = cls.group(1).decode() if cls else ""
    return {"labelList": label, "faceCompactList": label, "vectorField": 3 * scalar}.get(cls)


def _check_ascii_list(file: Path, data: bytes, at: int, pos: int, count: int) -> int:
    """The position after the ASCII list of `count` entries declared at `at` (its ``(`` ends
    at `pos`); UserError if it is cut short, holds a malformed entry or another count."""
    first = data[pos:pos + 64].lstrip()
    if first.startswith(b"("):
        dim = _ENTRY_DIM.match(data, pos)
        entries = _vectors(len(dim.group(1).split()) if dim else 3).match(data, pos)
        found = data.count(b"(", pos, entries.end())
    elif re.match(rb"\d++\s*+\(", first):
        entries = _FACES.match(data, pos)
        found = data.count(b"(", pos, entries.end())
    else:
        entries = _SCALARS.match(data, pos)
        found = len(entries.group(0).split()) if count < 10_000 else _tokens(entries.group(0))
    end = entries.end()
    line = _line(data, at)
    rest = re.compile(rb"\s*+\)").match(data, end)
    if rest is None:
        if b"\n" not in data[end:].lstrip():
            _cut_short(file, data, at, count, found)
        bad = re.compile(rb"\s*+").match(data, end).end()
        shown = data[bad:bad + 40].split(b"\n")[0].strip().decode("ascii", "replace")
        raise UserError(f"{file}: not a valid OpenFOAM file (line "
                        f"{_line(data, bad)}: "
                        f"'{shown}' in the list of {count} entries at line {line})")
    if found != count:
        raise UserError(f"{file}: not a valid OpenFOAM file (the list at line {line} declares "
                        f"{count} entries and holds {found})")
    return rest.end()


#: a counted list whose first entry is a word or a tuple of tuples (a table's (t (u v w))
#: rows, patch names), not a number, vector or face, is left to foamlib when it closes within
#: this many bytes; a longer one could send foamlib's regexes into their exponential
#: backtracking
OTHER_LIST_BYTES = 1 << 16
_PARENS = re.compile(rb"[()]")
_OTHER_ENTRY = re.compile(rb"\s*+(?:(?![-+]?(?i:nan|inf))[A-Za-z_\"]|\(\s*+[^()\s]++\s++\()")


def _too_long(file: Path, data: bytes, at: int):
    raise UserError(f"{file}: the list at line {_line(data, at)} of words or tuples is longer "
                    f"than {OTHER_LIST_BYTES} bytes, more than this reader checks; convert the "
                    f"case to VTK (foamToVTK) and give the .vtu")


def _closing(data: bytes, pos: int, limit: int) -> int | None:
    """The position after the ``)`` that closes the list whose ``(`` ends at `pos`, if it
    closes before `limit`; None otherwise."""
    depth = 1
    for m in _PARENS.finditer(data, pos, min(limit, len(data))):
        depth += 1 if m.group() == b"(" else -1
        if depth == 0:
            return m.end()
    return None


def _line(data: bytes, at: int) -> int:
    return data.count(b"\n", 0, at) + 1


def _tokens(text: bytes) -> int:
    """The number of blank-separated tokens in `text` (without a list of them)."""
    blank = np.frombuffer(text, dtype=np.uint8)
    blank = (blank == 32) | (blank == 10) | (blank == 9) | (blank == 13)
    return int(np.count_nonzero(~blank[1:] & blank[:-1]) + (len(blank) > 0 and not blank[0]))


def _cut_short(file: Path, data: bytes, at: int, count: int | None, found: int | None):
    line = _line(data, at)
    what = (f"{count} entries declared at line {line}, the file ends after {found}"
            if count is not None else f"the list opened at line {line} never closes")
    fix = ("the mesh generation was interrupted? rerun it" if file.parent.name == "polyMesh"
           else "the run was interrupted? rerun or remove that time")
    raise UserError(f"{file}: is cut short: {what}; {fix}")
