"""The planning grid: the one artifact that `cfd` writes and `planning` reads.

Conventions (the paper's section 2.1, Eq. 1):

- cells are addressed by 1-based coordinates (x, y[, z]); x grows to the right (the inlet flow
  direction), y upwards, z upwards in depth order; cell (1, 1) is the bottom-left one;
- arrays are indexed ``[x - 1, y - 1(, z - 1)]`` (axis 0 is x);
- the cell number of Eq. 1 is ``num = (x - 1) + X (y - 1) [+ X Y (z - 1)]`` (0-based), so
  ``x = mod(num, X) + 1`` and ``y = fix(num / X) + 1``; paths are integer arrays of cell numbers;
- a text map has one line per grid row, the top row first; ``.`` or ``0`` is free, ``#`` or ``1``
  is an obstacle (cells may be separated by spaces or commas);
- a flow map adds the current per cell: u, v (and w in 3D) in m/s; the flow angle alpha is
  measured from +x, in degrees, counter-clockwise.

Files: ``.txt``/``.map`` (text map, no flow), ``.npz`` (everything) and ``.csv`` (one row per
cell: ``ix,iy[,iz],x,y[,z],u,v[,w],speed,obstacle`` with x, y, z the cell centre in metres).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pierpath.ground.errors import UserError
from pierpath.ground.files import atomic_path, not_a_file, write_text_atomic

FORMAT_VERSION = 1
FREE_CHARS = {".", "0"}
OBSTACLE_CHARS = {"#", "1"}


@dataclass
class GridMap:
    """An n×n (×k) planning grid: obstacles and, optionally, the current in every cell."""

    obstacle: np.ndarray
    cell_size: float = 1.0
    origin: tuple[float, ...] | None = None
    u: np.ndarray | None = None
    v: np.ndarray | None = None
    w: np.ndarray | None = None
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        self.obstacle = _obstacle_array(self.obstacle)
        if self.origin is None:
            self.origin = (0.0,) * self.ndim
        self.origin = tuple(float(o) for o in np.ravel(np.asarray(self.origin, dtype=float)))
        if len(self.origin) != self.ndim or not np.all(np.isfinite(self.origin)):
            raise UserError(f"grid map: origin {self.origin} must be {self.ndim} finite "
                            f"coordinates (m) for a {self.ndim}D grid")
        self.cell_size = float(self.cell_size)
        if not (np.isfinite(self.cell_size) and self.cell_size > 0):
            raise UserError(f"grid map: cell size must be positive and finite, got "
                            f"{self.cell_size}")
        for name in ("u", "v", "w"):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, self._flow_array(name, value))
        if (self.u is None) != (self.v is None) or (self.w is not None and self.u is None):
            raise UserError("grid map: flow data needs both u and v")
        if self.ndim == 3 and self.has_flow and self.w is None:
            self.w = np.zeros(self.shape)
        if self.has_flow:
            with np.errstate(over="ignore"):
                bad = ~np.isfinite(self.speed)
            if bad.any():
                raise UserError(f"grid map: the current speed overflows in {int(bad.sum())} "
                                f"cell(s) (values too large), the first at cell "
                                f"{self._first(bad)}")

    def _flow_array(self, name: str, value) -> np.ndarray:
        """`value` as a finite float array of the grid's shape, else a UserError."""
        value = np.asarray(value)
        if value.dtype.kind not in "biuf":
            raise UserError(f"grid map: {name} must be real numbers (m/s), got dtype "
                            f"{value.dtype}")
        value = value.astype(float)
        if value.shape != self.shape:
            raise UserError(f"grid map: {name} has shape {value.shape}, expected {self.shape}")
        bad = ~np.isfinite(value)
        if bad.any():
            raise UserError(f"grid map: {name} has {int(bad.sum())} NaN or infinite value(s), "
                            f"the first at cell {self._first(bad)}")
        return value

    @staticmethod
    def _first(mask: np.ndarray) -> tuple[int, ...]:
        """1-based coordinates of the first True cell of `mask`."""
        return tuple(int(i) + 1 for i in np.argwhere(mask)[0])

    @property
    def shape(self) -> tuple[int, ...]:
        return self.obstacle.shape

    @property
    def ndim(self) -> int:
        return self.obstacle.ndim

    @property
    def n_cells(self) -> int:
        return int(self.obstacle.size)

    @property
    def has_flow(self) -> bool:
        return self.u is not None

    @property
    def velocity(self) -> np.ndarray:
        """Current per cell, shape ``shape + (ndim,)``, m/s."""
        self._need_flow()
        parts = [self.u, self.v] + ([self.w] if self.ndim == 3 else [])
        return np.stack(parts, axis=-1)

    @property
    def velocity_by_cell(self) -> np.ndarray:
        """`velocity` by cell number (`number`, Eq. 1): shape (cells, ndim), m/s."""
        return self.velocity.reshape(-1, self.ndim, order="F")

    @property
    def speed(self) -> np.ndarray:
        """Current speed per cell, m/s."""
        return np.linalg.norm(self.velocity, axis=-1)

    @property
    def angle_deg(self) -> np.ndarray:
        """Flow angle alpha of each cell, degrees from +x in the x-y plane (Eq. 13)."""
        self._need_flow()
        return np.degrees(np.arctan2(self.v, self.u))

    def _need_flow(self):
        if not self.has_flow:
            raise UserError("grid map has no flow data (u, v); build it with `pierpath gridmap`")

    # --- Eq. 1: cell numbers and coordinates -------------------------------------------------
    def number(self, coords) -> np.ndarray:
        """Cell numbers (0-based, Eq. 1) of 1-based coordinates, shape (..., ndim) → (...)."""
        coords = np.asarray(coords, dtype=np.int64)
        num = coords[..., 0] - 1
        stride = 1
        for axis in range(1, self.ndim):
            stride *= self.shape[axis - 1]
            num = num + stride * (coords[..., axis] - 1)
        return num

    def coords(self, num) -> np.ndarray:
        """1-based coordinates of cell numbers (Eq. 1): shape (...) → (..., ndim)."""
        num = np.asarray(num, dtype=np.int64)
        out = []
        for axis in range(self.ndim):
            out.append(np.mod(num, self.shape[axis]) + 1)
            num = num // self.shape[axis]
        return np.stack(out, axis=-1)

    def in_bounds(self, coords) -> np.ndarray:
        coords = np.asarray(coords)
        return np.all((coords >= 1) & (coords <= np.array(self.shape)), axis=-1)

    def is_obstacle(self, coords) -> np.ndarray:
        coords = np.asarray(coords, dtype=np.int64)
        return self.obstacle[tuple(coords[..., a] - 1 for a in range(self.ndim))]

    def cell_centres(self) -> np.ndarray:
        """Centre of every cell in metres, shape ``shape + (ndim,)``."""
        axes = [self.origin[a] + (np.arange(self.shape[a]) + 0.5) * self.cell_size
                for a in range(self.ndim)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def check_cell(self, coords, what: str = "cell") -> tuple[int, ...]:
        """Validate a task point: raise a UserError unless it is inside the grid and free."""
        coords = tuple(int(c) for c in coords)
        if len(coords) != self.ndim:
            raise UserError(f"{what} {coords} has {len(coords)} coordinates; the map is "
                            f"{self.ndim}D ({'×'.join(map(str, self.shape))})")
        if not self.in_bounds(coords):
            raise UserError(f"{what} {coords} is outside the "
                            f"{'×'.join(map(str, self.shape))} grid (coordinates are 1-based)")
        if self.is_obstacle(coords):
            raise UserError(f"{what} {coords} is on an obstacle")
        return coords

    # --- files --------------------------------------------------------------------------------
    def save(self, path) -> None:
        """Write as ``.npz``, ``.csv`` or ``.txt`` (obstacles only), atomically."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".npz":
            arrays = {"obstacle": self.obstacle, "cell_size": np.float64(self.cell_size),
                      "origin": np.asarray(self.origin, dtype=float),
                      "format_version": np.int64(FORMAT_VERSION),
                      "provenance": np.array(json.dumps(self.provenance, sort_keys=True))}
            if self.has_flow:
                arrays.update(u=self.u, v=self.v)
                if self.ndim == 3:
                    arrays["w"] = self.w
            with atomic_path(path) as tmp, open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)
        elif suffix == ".csv":
            write_text_atomic(path, self._to_csv())
        elif suffix in (".txt", ".map"):
            write_text_atomic(path, self.to_text())
        else:
            raise UserError(f"{path}: unknown grid map format '{suffix}' (use .npz, .csv or .txt)")

    def to_text(self) -> str:
        if self.ndim != 2:
            raise UserError("a text map holds a 2D grid only; save a 3D map as .npz")
        rows = []
        for iy in range(self.shape[1] - 1, -1, -1):
            rows.append("".join("#" if self.obstacle[ix, iy] else "."
                                for ix in range(self.shape[0])))
        return "\n".join(rows) + "\n"

    def _to_csv(self) -> str:
        names = "xyz"[: self.ndim]
        header = [f"i{c}" for c in names] + list(names)
        if self.has_flow:
            header += [*["u", "v", "w"][:self.ndim], "speed"]
        header.append("obstacle")
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(header)
        centres = self.cell_centres()
        velocity = self.velocity if self.has_flow else None
        speed = self.speed if self.has_flow else None
        # shortest round-trip decimals: the reader works cell size and origin back out of the
        # centres, and a current at exactly vmax must stay at vmax
        for idx in np.ndindex(*self.shape):
            row = [i + 1 for i in idx] + [repr(float(c)) for c in centres[idx]]
            if velocity is not None:
                row += [repr(float(c)) for c in velocity[idx]] + [repr(float(speed[idx]))]
            row.append(int(self.obstacle[idx]))
            writer.writerow(row)
        return buf.getvalue()


#: relative rounding of a current's norm under which it still counts as vmax
SPEED_ROUNDING = 1e-12


def at_least_vmax(speed, vmax: float):
    """The paper's "not less than the vehicle" (Eq. 12), the strong cells of every check:
    speed ≥ vmax up to the rounding of the norm (|(−0.3, −0.72)| computes to
    0.7799999999999999, not 0.78)."""
    return np.asarray(speed) >= vmax * (1.0 - SPEED_ROUNDING)


def _obstacle_array(obstacle) -> np.ndarray:
    """`obstacle` as a 2D/3D boolean array (booleans or 0/1 numbers), else a UserError."""
    arr = np.asarray(obstacle)
    if arr.ndim not in (2, 3) or min(arr.shape) < 1:
        raise UserError(f"grid map: obstacle array has shape {arr.shape}; a grid is 2D or 3D "
                        f"with at least one cell per axis")
    if arr.dtype.kind == "b":
        return arr.astype(bool, copy=False)
    if arr.dtype.kind not in "iuf":
        raise UserError(f"grid map: obstacle array has dtype {arr.dtype}; expected booleans "
                        f"or 0/1")
    bad = (arr != 0) & (arr != 1)
    if bad.any():
        where = tuple(int(i) + 1 for i in np.argwhere(bad)[0])
        raise UserError(f"grid map: obstacle values must be 0 or 1, found {arr[bad][0]!r} at "
                        f"cell {where}")
    return arr.astype(bool)


def parse_text_map(text: str, source: str = "<map>") -> GridMap:
    """Parse a text map (top row first; '.'/'0' free, '#'/'1' obstacle).

    Cells may be separated by blanks (spaces, tabs) or commas; a leading BOM, CRLF line ends
    and blank lines before or after the map are ignored. Line numbers in errors are the file's.
    """
    lines = [line.strip() for line in text.removeprefix("\ufeff").splitlines()]
    numbered = [(n, line) for n, line in enumerate(lines, start=1)]
    while numbered and not numbered[-1][1]:
        numbered.pop()
    while numbered and not numbered[0][1]:
        numbered.pop(0)
    if not numbered:
        raise UserError(f"{source}: the map is empty")
    rows: list[list[bool]] = []
    first = numbered[0][0]
    for number, line in numbered:
        cells = line.replace(",", " ").split() if _SEPARATED.search(line) else list(line)
        row = []
        for char in cells:
            if char in FREE_CHARS:
                row.append(False)
            elif char in OBSTACLE_CHARS:
                row.append(True)
            else:
                shown = char if len(char) <= 10 else char[:10] + "…"
                raise UserError(f"{source}: line {number} has the character {shown!r}; a map "
                                f"uses '.' or '0' for free and '#' or '1' for obstacle cells")
        if not row:
            raise UserError(f"{source}: line {number} is empty inside the map")
        if rows and len(row) != len(rows[0]):
            raise UserError(f"{source}: line {number} has {len(row)} cells, expected "
                            f"{len(rows[0])} like line {first} (every row must be as long)")
        rows.append(row)
    grid = np.array(rows, dtype=bool)[::-1].T.copy()
    return GridMap(obstacle=grid, provenance={"source": "text map", "file": str(source)})


_SEPARATED = re.compile(r"[\s,]")


#: suffixes of flow fields (`pierpath flow`, VTK, an OpenFOAM case), never of a grid map
FLOW_FIELD_SUFFIXES = (".vtu", ".vtk", ".vtp", ".vti", ".vtm", ".pvd", ".foam")


def load_gridmap(path) -> GridMap:
    """Read a grid map from ``.txt``/``.map``, ``.npz`` or ``.csv``; UserError on any problem.

    Every error message starts with the file's path.
    """
    path = Path(path)
    problem = not_a_file(path, "map file")
    if problem:
        raise UserError(f"{path}: {problem}")
    suffix = path.suffix.lower()
    if suffix in FLOW_FIELD_SUFFIXES:
        raise UserError(f"{path}: a flow field ({suffix}), not a grid map; make one with "
                        f"`pierpath gridmap {path} --window X0,Y0,X1,Y1 --n N -o MAP.npz`")
    if suffix == ".msh":
        raise UserError(f"{path}: a mesh, not a grid map; compute its flow with `pierpath flow "
                        f"--mesh {path} -o FLOW.vtu`, then make a map with `pierpath gridmap`")
    try:
        if suffix == ".npz":
            return _load_npz(path)
        if suffix == ".csv":
            return _load_csv(path)
        return parse_text_map(_read_text(path, "a text map"), source=str(path))
    except UserError as exc:
        if _looks_like_an_export(path):
            raise UserError(f"{path}: a CFD export (its first line names flow variables), not "
                            f"a grid map; make one with `pierpath gridmap {path} --window "
                            f"X0,Y0,X1,Y1 --n N -o MAP.npz`") from None
        message = str(exc)
        if message.startswith(f"{path}:"):
            raise
        raise UserError(f"{path}: {message.removeprefix('grid map: ')}") from None
    except (OSError, ValueError, KeyError, EOFError, csv.Error) as exc:
        raise UserError(f"{path}: cannot read the map ({type(exc).__name__}: {exc})") from None


#: words of a CFD export's first line (Fluent, CFD-Post, ParaView, OpenFOAM), never of a map
EXPORT_WORDS = ("coordinate", "velocity", "points:0", "[name]", "nodenumber", "cellnumber",
                "foamfile", "u:0")


def _looks_like_an_export(path: Path) -> bool:
    """The file's first line names a CFD export's variables (for the message only)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(400).decode("utf-8", "replace").lower()
    except OSError:
        return False
    first = next((line for line in head.lstrip("\ufeff").splitlines() if line.strip()), "")
    return any(word in first for word in EXPORT_WORDS)


def _read_text(path: Path, what: str) -> str:
    try:
        return path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: not {what} (byte {exc.start} is not UTF-8)") from None


def _load_npz(path: Path) -> GridMap:
    """Read every array of the archive first (a broken zip fails here), then check them."""
    import zipfile

    with open(path, "rb") as fh:
        head = fh.read(6)
    if not zipfile.is_zipfile(path) and not head.startswith(b"\x93NUMPY"):
        raise UserError(f"{path}: not an .npz archive (numpy.savez writes one: a zip of "
                        f"arrays); a text map is .txt, a table of cells .csv")
    try:
        with open(path, "rb") as fh:
            data = np.load(fh, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise UserError(f"{path}: a single .npy array, not an .npz grid map archive")
            with data:
                arrays = {name: data[name] for name in data.files}
    except UserError:
        raise
    except Exception as exc:  # noqa: BLE001 - a broken archive raises BadZipFile, zlib.error, …
        detail = " ".join(str(exc).split())[:160]
        raise UserError(f"{path}: not a readable .npz grid map ({type(exc).__name__}: "
                        f"{detail})") from None
    if "obstacle" not in arrays:
        raise UserError(f"{path}: the .npz has no 'obstacle' array (keys: "
                        f"{', '.join(sorted(arrays)) or 'none'})")
    kwargs = {"obstacle": arrays["obstacle"]}
    if "format_version" in arrays:
        version = _npz_number(path, arrays, "format_version")
        if version != int(version) or not 1 <= version <= FORMAT_VERSION:
            raise UserError(f"{path}: 'format_version' is {version:g}; this pierpath reads "
                            f"grid maps of version 1 to {FORMAT_VERSION}")
    if "cell_size" in arrays:
        kwargs["cell_size"] = _npz_number(path, arrays, "cell_size")
    if "origin" in arrays:
        origin = arrays["origin"]
        if origin.ndim != 1 or origin.dtype.kind not in "biuf":
            raise UserError(f"{path}: 'origin' must be a list of coordinates (m), got an array "
                            f"of shape {origin.shape} ({origin.dtype})")
        kwargs["origin"] = tuple(float(o) for o in origin)
    for name in ("u", "v", "w"):
        if name in arrays:
            kwargs[name] = arrays[name]
    if "provenance" in arrays:
        kwargs["provenance"] = _npz_provenance(path, arrays["provenance"])
    return GridMap(**kwargs)


def _npz_number(path: Path, arrays: dict, name: str) -> float:
    value = arrays[name]
    if value.size != 1 or value.dtype.kind not in "biuf":
        raise UserError(f"{path}: '{name}' must be one number, got an array of shape "
                        f"{value.shape} ({value.dtype})")
    return float(value.reshape(()))


def _npz_provenance(path: Path, value: np.ndarray) -> dict:
    text = value.reshape(()).item() if value.size == 1 and value.dtype.kind in "US" else None
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    try:
        provenance = json.loads(text) if text is not None else None
    except ValueError:
        provenance = None
    if not isinstance(provenance, dict):
        raise UserError(f"{path}: 'provenance' must be one JSON object string")
    return provenance


def _load_csv(path: Path) -> GridMap:
    """Read a grid map CSV (one row per cell); errors name the line and the column."""
    reader = csv.reader(io.StringIO(_read_text(path, "a grid map CSV"), newline=""))
    try:
        table = [(reader.line_num, row) for row in reader if any(c.strip() for c in row)]
    except csv.Error as exc:
        raise UserError(f"{path}: line {reader.line_num}: not a valid CSV ({exc})") from None
    if not table:
        raise UserError(f"{path}: the grid map CSV is empty")
    header = [c.strip() for c in table[0][1]]
    twice = sorted({c for c in header if header.count(c) > 1})
    if twice:
        raise UserError(f"{path}: column(s) {', '.join(twice)} appear more than once")
    ndim = 3 if "iz" in header else 2
    needed = [*["ix", "iy", "iz"][:ndim], "obstacle"]
    missing = [c for c in needed if c not in header]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)} "
                        f"(a grid map CSV has ix,iy[,iz],x,y[,z],u,v[,w],speed,obstacle)")
    rows = table[1:]
    if not rows:
        raise UserError(f"{path}: the grid map CSV has no rows")
    for line, row in rows:
        if len(row) != len(header):
            raise UserError(f"{path}: line {line} has {len(row)} values, expected "
                            f"{len(header)} like the header")
    col = {name: i for i, name in enumerate(header)}
    lines = [line for line, _ in rows]
    idx = _csv_indices(path, rows, lines, col, needed[:-1])
    _, first = np.unique(idx, axis=0, return_index=True)
    if len(first) < len(rows):
        dup = int(np.setdiff1d(np.arange(len(rows)), first)[0])
        raise UserError(f"{path}: line {lines[dup]}: duplicate row for cell "
                        f"{tuple(int(i) for i in idx[dup])}")
    shape = tuple(int(m) for m in idx.max(axis=0))
    if math.prod(shape) != len(rows):
        raise UserError(f"{path}: a {'×'.join(map(str, shape))} grid needs "
                        f"{math.prod(shape)} rows (one per cell), found {len(rows)}")
    obstacle = np.zeros(shape, dtype=bool)
    where = tuple(idx[:, a] - 1 for a in range(ndim))
    obstacle[where] = _csv_flags(path, rows, lines, col["obstacle"])
    kwargs = {"obstacle": obstacle}
    table = (path, rows, lines, col)
    if all(c in header for c in "xyz"[:ndim]) and len(rows) > 1:
        kwargs["cell_size"], kwargs["origin"] = _csv_grid(table, idx, shape)
    kwargs.update(_csv_current(table, header, shape, where))
    kwargs["provenance"] = {"source": "grid map CSV", "file": str(path)}
    return GridMap(**kwargs)


def _csv_grid(table, idx: np.ndarray, shape) -> tuple[float, tuple]:
    """Cell size and origin of a grid map CSV from its cell centres (square cells)."""
    path, rows, lines, col = table
    ndim = len(shape)
    names = "xyz"[:ndim]
    centres = _csv_numbers(path, rows, lines, col, names)
    with np.errstate(over="ignore", invalid="ignore"):
        spans = [np.ptp(centres[:, a]) / max(shape[a] - 1, 1) for a in range(ndim)]
        size = max(spans) if max(spans) > 0 else 1.0
    axes = [a for a in range(ndim) if shape[a] > 1]
    steps = [spans[a] for a in axes]
    if steps and max(steps) - min(steps) > CSV_SQUARE_TOL * max(steps):
        apart = " and ".join(f"{spans[a]:g} m along {names[a]}" for a in axes)
        raise UserError(f"{path}: the cell centres are {apart} apart: a grid map's cells are "
                        f"squares (cubes in 3D) of one size (a CSV that pierpath wrote before "
                        f"it kept full decimals reads so far from the origin: save it again "
                        f"from its .npz or flow)")
    with np.errstate(over="ignore", invalid="ignore"):
        first_cell = np.argmin(idx.sum(axis=1))
        origin = centres[first_cell] - size * (idx[first_cell] - 0.5)
    if not (np.isfinite(size) and np.all(np.isfinite(origin))):
        raise UserError(f"{path}: cell centres {', '.join(names)} are too large to give a "
                        f"finite cell size and origin")
    return size, tuple(origin)


def _csv_current(table, header, shape, where) -> dict:
    """The current's components of a grid map CSV (u and v, in 3D w too or not: then 0; or
    none), the speed column checked against them."""
    path, rows, lines, col = table
    axes = ["u", "v", "w"][:len(shape)]
    flow_names = [c for c in axes if c in header]
    if not flow_names:
        return {}
    if "u" not in flow_names or "v" not in flow_names:
        lacking = [c for c in ("u", "v") if c not in flow_names]
        raise UserError(f"{path}: has column(s) {', '.join(flow_names)} of the current but not "
                        f"{', '.join(lacking)}: give u and v (and w in 3D, else 0), or none "
                        f"for a map without current")
    values = _csv_numbers(path, rows, lines, col, flow_names)
    out = {}
    for a, name in enumerate(flow_names):
        out[name] = np.zeros(shape)
        out[name][where] = values[:, a]
    if "speed" in header:           # written beside the current: it must be the current's
        speed = _csv_numbers(path, rows, lines, col, ["speed"])[:, 0]
        norm = np.linalg.norm(values, axis=1)
        off = np.flatnonzero(np.abs(speed - norm) > CSV_SQUARE_TOL * np.maximum(norm, 1.0))
        if len(off):
            k = int(off[0])
            raise UserError(f"{path}: line {lines[k]}: speed {speed[k]:g} is not the speed of "
                            f"its current ({norm[k]:g} m/s)")
    return out


#: relative tolerance of a grid map CSV's centres (square cells) and speed column: files
#: written before the centres had round-trip decimals carry 6 significant digits
CSV_SQUARE_TOL = 1e-4

_CSV_BOOL = {"0": False, "1": True, "False": False, "True": True, "false": False, "true": True}


def _csv_indices(path: Path, rows, lines, col: dict, names) -> np.ndarray:
    """The 1-based cell indices in columns `names`, shape (rows, len(names)), each checked
    to lie in 1..len(rows)."""
    idx = np.zeros((len(rows), len(names)), dtype=np.int64)
    for k, (_, row) in enumerate(rows):
        for a, name in enumerate(names):
            text = row[col[name]].strip()
            try:
                value = int(text)
            except ValueError:
                raise UserError(f"{path}: line {lines[k]}, column '{name}': not a whole "
                                f"number {text[:20]!r}") from None
            if not 1 <= value <= len(rows):
                raise UserError(f"{path}: line {lines[k]}, column '{name}': index {text[:20]} "
                                f"is outside 1..{len(rows)} (1-based, one row per cell)")
            idx[k, a] = value
    return idx


def _csv_flags(path: Path, rows, lines, column: int) -> list[bool]:
    """The obstacle flag (0/1, False/True) of each row, from column index `column`."""
    flags = []
    for k, (_, row) in enumerate(rows):
        text = row[column].strip()
        if text not in _CSV_BOOL:
            raise UserError(f"{path}: line {lines[k]}, column 'obstacle': {text[:20]!r} is not "
                            f"0 or 1")
        flags.append(_CSV_BOOL[text])
    return flags


def _csv_numbers(path: Path, rows, lines, col: dict, names) -> np.ndarray:
    """The finite float values of columns `names`, shape (rows, len(names))."""
    out = np.zeros((len(rows), len(names)))
    for k, (_, row) in enumerate(rows):
        for a, name in enumerate(names):
            text = row[col[name]].strip()
            try:
                value = float(text)
            except ValueError:
                value = None
            if value is None or not math.isfinite(value):
                raise UserError(f"{path}: line {lines[k]}, column '{name}': not a finite number "
                                f"{text[:20]!r}")
            out[k, a] = value
    return out
