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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pierpath.errors import UserError
from pierpath.files import atomic_path, write_text_atomic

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
        self.obstacle = np.asarray(self.obstacle, dtype=bool)
        if self.obstacle.ndim not in (2, 3) or min(self.obstacle.shape) < 1:
            raise UserError(f"grid map: shape {self.obstacle.shape} is not a 2D or 3D grid")
        if self.origin is None:
            self.origin = (0.0,) * self.ndim
        self.origin = tuple(float(o) for o in self.origin)
        self.cell_size = float(self.cell_size)
        if not self.cell_size > 0:
            raise UserError(f"grid map: cell size must be positive, got {self.cell_size}")
        for name in ("u", "v", "w"):
            value = getattr(self, name)
            if value is not None:
                value = np.asarray(value, dtype=float)
                if value.shape != self.shape:
                    raise UserError(f"grid map: {name} has shape {value.shape}, "
                                    f"expected {self.shape}")
                setattr(self, name, value)
        if (self.u is None) != (self.v is None):
            raise UserError("grid map: flow data needs both u and v")
        if self.ndim == 3 and self.has_flow and self.w is None:
            self.w = np.zeros(self.shape)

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
            header += ["u", "v", "w"][: self.ndim] + ["speed"]
        header.append("obstacle")
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(header)
        centres = self.cell_centres()
        velocity = self.velocity if self.has_flow else None
        speed = self.speed if self.has_flow else None
        for idx in np.ndindex(*self.shape):
            row = [i + 1 for i in idx] + [f"{c:.6g}" for c in centres[idx]]
            if velocity is not None:
                row += [f"{c:.6g}" for c in velocity[idx]] + [f"{speed[idx]:.6g}"]
            row.append(int(self.obstacle[idx]))
            writer.writerow(row)
        return buf.getvalue()


def parse_text_map(text: str, source: str = "<map>") -> GridMap:
    """Parse a text map (top row first; '.'/'0' free, '#'/'1' obstacle)."""
    lines = [line.strip() for line in text.splitlines()]
    while lines and not lines[-1]:
        lines.pop()
    while lines and not lines[0]:
        lines.pop(0)
    if not lines:
        raise UserError(f"{source}: the map is empty")
    rows = []
    for number, line in enumerate(lines, start=1):
        cells = line.replace(",", " ").split() if (" " in line or "," in line) else list(line)
        row = []
        for char in cells:
            if char in FREE_CHARS:
                row.append(False)
            elif char in OBSTACLE_CHARS:
                row.append(True)
            else:
                raise UserError(f"{source}: line {number} has the character {char!r}; a map "
                                f"uses '.' or '0' for free and '#' or '1' for obstacle cells")
        if not row:
            raise UserError(f"{source}: line {number} is empty inside the map")
        if rows and len(row) != len(rows[0]):
            raise UserError(f"{source}: line {number} has {len(row)} cells, expected "
                            f"{len(rows[0])} like line 1 (every row must be as long)")
        rows.append(row)
    grid = np.array(rows, dtype=bool)[::-1].T.copy()
    return GridMap(obstacle=grid, provenance={"source": "text map", "file": str(source)})


def load_gridmap(path) -> GridMap:
    """Read a grid map from ``.txt``/``.map``, ``.npz`` or ``.csv``; UserError on any problem."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such map file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npz":
            return _load_npz(path)
        if suffix == ".csv":
            return _load_csv(path)
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise UserError(f"{path}: not a text map (byte {exc.start} is not UTF-8)") from None
        return parse_text_map(text, source=str(path))
    except UserError:
        raise
    except (OSError, ValueError, KeyError, EOFError) as exc:
        raise UserError(f"{path}: cannot read the map ({type(exc).__name__}: {exc})") from None


def _load_npz(path: Path) -> GridMap:
    import zipfile

    try:
        data = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, ValueError, OSError) as exc:
        raise UserError(f"{path}: not a readable .npz grid map ({exc})") from None
    with data:
        if "obstacle" not in data:
            raise UserError(f"{path}: the .npz has no 'obstacle' array (keys: "
                            f"{', '.join(sorted(data.files)) or 'none'})")
        kwargs = {"obstacle": data["obstacle"]}
        if "cell_size" in data:
            kwargs["cell_size"] = float(data["cell_size"])
        if "origin" in data:
            kwargs["origin"] = tuple(np.asarray(data["origin"], dtype=float))
        for name in ("u", "v", "w"):
            if name in data:
                kwargs[name] = data[name]
        if "provenance" in data:
            kwargs["provenance"] = json.loads(str(data["provenance"]))
    return GridMap(**kwargs)


def _load_csv(path: Path) -> GridMap:
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        header = reader.fieldnames or []
        rows = list(reader)
    ndim = 3 if "iz" in header else 2
    needed = ["ix", "iy", "iz"][:ndim] + ["obstacle"]
    missing = [c for c in needed if c not in header]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)} "
                        f"(a grid map CSV has ix,iy[,iz],x,y[,z],u,v[,w],speed,obstacle)")
    if not rows:
        raise UserError(f"{path}: the grid map CSV has no rows")
    idx = np.array([[int(r[c]) for c in needed[:-1]] for r in rows])
    shape = tuple(idx.max(axis=0))
    if idx.min() < 1 or len(rows) != int(np.prod(shape)):
        raise UserError(f"{path}: expected one row per cell of a {shape} grid, "
                        f"found {len(rows)} rows")
    obstacle = np.zeros(shape, dtype=bool)
    where = tuple(idx[:, a] - 1 for a in range(ndim))
    obstacle[where] = [r["obstacle"].strip() in ("1", "True", "true") for r in rows]
    kwargs = {"obstacle": obstacle}
    names = "xyz"[:ndim]
    if all(c in header for c in names) and len(rows) > 1:
        centres = np.array([[float(r[c]) for c in names] for r in rows])
        spans = [np.ptp(centres[:, a]) / max(shape[a] - 1, 1) for a in range(ndim)]
        size = max(spans) if max(spans) > 0 else 1.0
        kwargs["cell_size"] = size
        first = np.argmin(idx.sum(axis=1))
        kwargs["origin"] = tuple(centres[first] - size * (idx[first] - 0.5))
    flow_names = ["u", "v", "w"][:ndim]
    if all(c in header for c in flow_names[:2]):
        for name in flow_names:
            if name in header:
                arr = np.zeros(shape)
                arr[where] = [float(r[name]) for r in rows]
                kwargs[name] = arr
    kwargs["provenance"] = {"source": "grid map CSV", "file": str(path)}
    return GridMap(**kwargs)
