"""Readers for flow fields exported by other CFD tools, into the canonical FlowField.

Formats (`FORMATS`, detected from the content when ``fmt="auto"``):

- ``fluent``: Fluent's ASCII export, a header line starting ``nodenumber`` or ``cellnumber``
  then comma- (or space-) separated columns ``x-coordinate, y-coordinate[, z-coordinate],
  x-velocity, y-velocity[, z-velocity], …``; SI units.
- ``cfdpost``: ANSYS CFD-Post CSV with ``[Name]``/``[Data]`` sections, headers with units in
  brackets (``X [ m ]``, ``Velocity u [ m s^-1 ]``); lengths in m/cm/mm/km/in/ft, velocities
  in m/cm/mm per second, km/h and knots are converted to SI; ``[Faces]`` sections are ignored.
- ``paraview``: ParaView's CSV (``"Points:0","Points:1","Points:2","U:0","U:1","U:2"``) or a
  plain ``x,y[,z],u,v[,w]`` CSV.
- ``vtk``: .vtu/.vtk/.vtp/.vtm/.vts/.vtr (pyvista), a vector named U, Velocity or velocity as
  point or cell data.
- ``openfoam``: an OpenFOAM case folder (or its .foam / controlDict file): U at the cell
  centres of the latest time.

Every mistake in the file is a UserError naming the file, the field and the problem. Besides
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
from cfd.openfoam.results import read_foam_case
from cfd.vtkprobe import probe_vtk
from pierpath.ground.errors import UserError

FORMATS = ("auto", "fluent", "cfdpost", "paraview", "vtk", "openfoam")
VTK_SUFFIXES = (".vtu", ".vtk", ".vtp", ".vtm", ".vts", ".vtr", ".pvtu")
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


def read_export(path, fmt: str = "auto") -> FlowField:
    """Read a user's CFD export into a FlowField (metadata: source export, file, format, ndim)."""
    path = Path(path)
    if fmt not in FORMATS:
        raise UserError(f"{path}: unknown export format '{fmt}' (choose from "
                        f"{', '.join(FORMATS)})")
    if not path.exists():
        raise UserError(f"{path}: no such file or folder")
    if fmt == "auto":
        fmt = detect_format(path)
    if fmt == "openfoam":
        flow = _read_openfoam(path)
    elif fmt == "vtk":
        flow = _read_vtk(path)
    else:
        if path.is_dir():
            raise UserError(f"{path}: is a folder, not a {fmt} export file")
        text = _read_text(path)
        reader = {"fluent": _parse_fluent, "cfdpost": _parse_cfdpost,
                  "paraview": _parse_paraview}[fmt]
        names, rows, first_line = reader(path, text)
        flow = _table_to_flow(path, fmt, names, rows, first_line)
    flow.metadata.update({"source": "export", "file": str(path), "format": fmt})
    flow.metadata.setdefault("ndim", flow.ndim)
    return flow


def detect_format(path) -> str:
    """Guess the export format from the content (and the suffix where content is binary)."""
    path = Path(path)
    if path.is_dir():
        if (path / "system" / "controlDict").is_file():
            return "openfoam"
        raise UserError(f"{path}: a folder but not an OpenFOAM case (no system/controlDict)")
    if path.suffix.lower() in (".foam", ".openfoam") or (
            path.name == "controlDict" and path.parent.name == "system"):
        return "openfoam"
    try:
        head = path.read_bytes()[:4096]
    except OSError as exc:
        raise UserError(f"{path}: cannot read the file ({exc.strerror})") from None
    if not head.strip():
        raise UserError(f"{path}: the file is empty")
    text_head = head.lstrip()
    if text_head.startswith((b"# vtk DataFile", b"<?xml", b"<VTKFile")):
        return "vtk"
    if path.suffix.lower() in VTK_SUFFIXES:
        return "vtk"
    if b"\0" in head:
        raise UserError(f"{path}: a binary file of unknown format (expected a Fluent, CFD-Post "
                        f"or ParaView CSV, a VTK file or an OpenFOAM case)")
    try:
        lines = head.decode("utf-8-sig").splitlines()
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text file (not UTF-8) and not a VTK file") from None
    nonblank = [ln.strip() for ln in lines if ln.strip()]
    if not nonblank:
        raise UserError(f"{path}: the file is empty (only blanks)")
    if any(ln.startswith(("[Name]", "[Data]")) for ln in nonblank[:20]):
        return "cfdpost"
    first = nonblank[0].lower()
    if first.startswith(("nodenumber", "cellnumber")):
        return "fluent"
    header = [_normalize(c) for c in _split(nonblank[0])]
    if "x" in _roles(header) and "u" in _roles(header):
        return "paraview"
    raise UserError(f"{path}: unknown export format (first line '{nonblank[0][:60]}'); "
                    f"give the format explicitly, one of {', '.join(FORMATS[1:])}")


# ------------------------------------------------------------------------------ text formats

def _read_text(path: Path) -> str:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UserError(f"{path}: cannot read the file ({exc.strerror})") from None
    if b"\0" in data[:65536]:
        raise UserError(f"{path}: a binary file, not a text export")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        try:
            return data.decode("latin-1")
        except UnicodeDecodeError:
            raise UserError(f"{path}: not a readable text file") from None


def _split(line: str) -> list[str]:
    """Split one line on commas (CSV rules, quotes allowed) or, without commas, on blanks."""
    if "," in line or '"' in line:
        return [c.strip() for c in next(csv.reader(io.StringIO(line), skipinitialspace=True))]
    return line.split()


def _normalize(name: str) -> str:
    return " ".join(name.strip().strip('"').strip().lower().split())


def _strip_unit(name: str) -> tuple[str, str | None]:
    m = re.match(r"^(.*?)\s*\[(.*)\]\s*$", name)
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


def _data_lines(text: str, start: int, stop_at_section: bool):
    """(line number, line) of the non-blank data lines from line index `start` on."""
    lines = text.splitlines()
    for i in range(start, len(lines)):
        line = lines[i].strip()
        if not line:
            if stop_at_section:
                rest = [ln.strip() for ln in lines[i + 1:] if ln.strip()]
                if not rest or rest[0].startswith("["):
                    return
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
                        f"'nodenumber' or 'cellnumber', found '{lines[idx].strip()[:40]}')")
    names = _split(lines[idx])
    return names, list(_data_lines(text, idx + 1, False)), idx + 2


def _parse_cfdpost(path: Path, text: str):
    lines = text.splitlines()
    data_idx = next((i for i, ln in enumerate(lines) if ln.strip() == "[Data]"), None)
    if data_idx is None:
        raise UserError(f"{path}: CFD-Post export without a [Data] section")
    hdr = next((i for i in range(data_idx + 1, len(lines)) if lines[i].strip()), None)
    if hdr is None or lines[hdr].strip().startswith("["):
        raise UserError(f"{path}: CFD-Post [Data] section has no header line (truncated file?)")
    names = _split(lines[hdr])
    return names, list(_data_lines(text, hdr + 1, True)), hdr + 2


def _parse_paraview(path: Path, text: str):
    lines = text.splitlines()
    idx = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if idx is None:
        raise UserError(f"{path}: the file is empty")
    names = _split(lines[idx])
    return names, list(_data_lines(text, idx + 1, False)), idx + 2


def _unit_scale(path: Path, raw: str, role: str) -> float:
    _, unit = _strip_unit(raw)
    if unit is None:
        return 1.0
    table = LENGTH_UNITS if role in ("x", "y", "z") else SPEED_UNITS
    if unit not in table:
        raise UserError(f"{path}: column '{raw.strip()}': unknown unit '[{unit}]' (known: "
                        f"{', '.join(table)})")
    return table[unit]


def _table_to_flow(path: Path, fmt: str, names: list[str], rows, first_line: int) -> FlowField:
    """Check and convert a parsed table (header names, numbered data lines) into a FlowField."""
    normalized = [_normalize(n) for n in names]
    roles = _roles(normalized)
    missing = [r for r in ("x", "y", "u", "v") if r not in roles]
    if missing:
        shown = ", ".join(f"'{DISPLAY[fmt][r]}'" for r in missing)
        raise UserError(f"{path}: missing column{'s' if len(missing) > 1 else ''} {shown} "
                        f"(columns found: {', '.join(n.strip() for n in names) or 'none'})")
    if not rows:
        raise UserError(f"{path}: no data rows after the header (empty or truncated file)")
    ncol = len(names)
    lines = [line for _, line in rows]
    if any("," in line for line in lines[:1]):
        table = list(csv.reader(lines, skipinitialspace=True))
    else:
        table = [line.split() for line in lines]
    for (lineno, _), fields in zip(rows, table):
        if len(fields) != ncol:
            raise UserError(f"{path}: line {lineno} has {len(fields)} values, expected {ncol} "
                            f"(truncated file?)")
    used = [r for r in ROLES if r in roles]
    cols = [roles[r] for r in used]
    raw = np.asarray(table, dtype=object)[:, cols].astype(str)
    try:
        values = raw.astype(float)
    except ValueError:
        for i, row in enumerate(raw):
            for j, cell in enumerate(row):
                try:
                    float(cell)
                except ValueError:
                    raise UserError(f"{path}: line {rows[i][0]}, column "
                                    f"'{names[cols[j]].strip()}': not a number '{cell}'") from None
        raise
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
    _check_duplicates(path, points, [ln for ln, _ in rows])
    ndim = 3 if np.ptp(points[:, 2]) > 0 else 2
    if ndim == 2:
        points[:, 2] = 0.0
    return FlowField(points, vel, {"ndim": ndim, "columns": [n.strip() for n in names],
                                   "rows": len(values)})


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


def _check_duplicates(path: Path, points: np.ndarray, where) -> None:
    """UserError if two samples share a location (how many, and the first line/index)."""
    _, first_idx = np.unique(points, axis=0, return_index=True)
    ndup = int(len(points) - len(first_idx))
    if ndup:
        keep = np.zeros(len(points), dtype=bool)
        keep[first_idx] = True
        at = where[int(np.argmin(keep))]
        raise UserError(f"{path}: {ndup} duplicate point(s) (same coordinates as an earlier "
                        f"row), the first at {at if isinstance(at, str) else f'line {at}'}")


# ---------------------------------------------------------------------------- VTK, OpenFOAM

def _read_vtk(path: Path) -> FlowField:
    import pyvista as pv

    if path.is_dir():
        raise UserError(f"{path}: is a folder, not a VTK file")
    ext = path.suffix.lower() if path.suffix.lower() in VTK_SUFFIXES else _vtk_ext(path)
    probe_vtk(path, ext)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = pv.read(path, force_ext=ext)
    except Exception as exc:  # noqa: BLE001 - VTK raises many types for a bad file
        raise UserError(f"{path}: not a readable VTK file ({exc})") from None
    if isinstance(data, pv.MultiBlock):
        data = data.combine(merge_points=True)
    if data is None or data.n_points == 0:
        raise UserError(f"{path}: the VTK file holds no points (empty or truncated file)")
    for name in VECTOR_NAMES:
        for loc, arrays in (("point", data.point_data), ("cell", data.cell_data)):
            if name in arrays:
                return _vtk_flow(path, data, name, loc, np.asarray(arrays[name], dtype=float))
    names = list(data.point_data) + list(data.cell_data)
    raise UserError(f"{path}: missing velocity vector (one of {', '.join(VECTOR_NAMES)}) "
                    f"(arrays: {', '.join(names) or 'none'})")


_XML_TYPES = {"UnstructuredGrid": ".vtu", "PUnstructuredGrid": ".pvtu", "PolyData": ".vtp",
              "vtkMultiBlockDataSet": ".vtm", "StructuredGrid": ".vts",
              "RectilinearGrid": ".vtr", "ImageData": ".vti"}


def _vtk_ext(path: Path) -> str:
    """The VTK suffix matching the file's content (legacy or the XML type attribute)."""
    head = path.read_bytes()[:4096].lstrip()
    if head.startswith(b"# vtk DataFile"):
        return ".vtk"
    m = re.search(rb'<VTKFile[^>]*type="(\w+)"', head)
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
    if loc == "cell":
        points = np.asarray(data.cell_centers().points, dtype=float)
        mesh = data.cast_to_unstructured_grid() if hasattr(
            data, "cast_to_unstructured_grid") else data
    else:
        points = np.asarray(data.points, dtype=float)
        mesh = None
    if points.shape != (len(vel), 3):
        raise UserError(f"{path}: {len(points)} {loc}(s) but {len(vel)} '{name}' vectors")
    _check_samples(path, points, vel, lambda i: f"{loc} {i}", loc)
    if loc == "point":
        _check_duplicates(path, points, [f"point {i}" for i in range(len(points))])
    ndim = 3 if np.ptp(points[:, 2]) > 0 else 2
    return FlowField(points, vel, {"ndim": ndim, "array": name, "location": loc}, mesh=mesh)


def _read_openfoam(path: Path) -> FlowField:
    case = path
    if path.is_file():
        if path.name == "controlDict":
            case = path.parent.parent
        elif path.suffix.lower() in (".foam", ".openfoam"):
            case = path.parent
        else:
            raise UserError(f"{path}: not an OpenFOAM case (give the case folder, its "
                            f"system/controlDict or a .foam file)")
    _check_foam_files(case)
    try:
        points, vel, mesh, ndim, t = read_foam_case(case, "U")
    except (KeyError, IndexError, ValueError) as exc:
        # a mesh VTK reads but cannot cut at mid-depth (mangled points) leaves no cells or no U
        raise UserError(f"{case}: unreadable OpenFOAM case ({type(exc).__name__}: "
                        f"{' '.join(str(exc).split())[:120]})") from None
    bad = ~np.isfinite(vel).all(axis=1)
    if bad.any():
        raise UserError(f"{case}: {int(bad.sum())} cell(s) with NaN or infinite U at time "
                        f"{t:g}, the first at cell {int(np.argmax(bad))}")
    _check_samples(case, points, vel, lambda i: f"cell {i}", "cell")
    return FlowField(points, vel, {"ndim": ndim, "time": t, "case": str(case)}, mesh=mesh)



def _check_foam_files(case: Path) -> None:
    """UserError unless every file VTK's OpenFOAM reader will open parses (foamlib) and the
    boundary lists patches with nFaces and startFace: on a mangled dictionary (a missing brace,
    a broken boundary) VTK's reader crashes the interpreter with a segfault instead of failing.

    Checked: system/controlDict, constant/polyMesh/{boundary,points,faces,owner,neighbour}
    (or their .gz) and the fields of the latest time; about 0.3 s for a 300k-cell case.
    """
    from foamlib import FoamFile

    mesh = case / "constant" / "polyMesh"
    files = [case / "system" / "controlDict"]
    files += [mesh / n for n in ("boundary", "points", "faces", "owner", "neighbour")]
    times = []
    for entry in case.iterdir() if case.is_dir() else ():
        try:
            value = float(entry.name)
        except ValueError:
            continue
        if value > 0 and entry.is_dir():
            times.append((value, entry))
    if times:
        files += sorted(f for f in max(times)[1].iterdir() if f.is_file())
    for file in files:
        if not file.is_file():
            gz = file.with_name(file.name + ".gz")
            if not gz.is_file():
                continue
            file = gz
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
