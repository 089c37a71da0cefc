"""The canonical flow artifact that every flow source writes and `cfd.resample` reads.

A VTK unstructured grid (``.vtu``) holding:

- ``U``: the velocity, three components in m/s (w = 0 in 2D), and ``speed`` = |U|;
  as *cell data* when the source has a mesh (builtin solver, OpenFOAM: one value per cell,
  located at the cell centre) or as *point data* on a cloud of vertices (user exports);
- field data ``pierpath``: the metadata as JSON, stored as its UTF-8 bytes (a UInt8 array:
  meshio, pyvista and ParaView all read it; a VTK String array makes meshio 5.3 exit):
  ``source`` (builtin | openfoam | export),
  ``ndim`` (2 | 3), ``inlet_speed`` (m/s), ``piers`` (list of {x, y, d}), ``domain`` (length,
  width[, height]) and whatever the source records (solver settings, residuals, file read, …).

`read_flow` returns the data locations and velocities whichever way they were stored (and
still reads the metadata of files written with the former String array).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cfd.vtkprobe import probe_vtk
from pierpath.ground.errors import UserError
from pierpath.ground.files import atomic_path, why_missing

METADATA_KEY = "pierpath"


class NotAnArtifact(UserError):
    """A readable VTK file without pierpath metadata: another tool's export, not ours."""


@dataclass
class FlowField:
    """Velocity samples: `points` (N, 3) metres, `velocity` (N, 3) m/s, and metadata.

    `mesh` is the pyvista grid the samples live on, when there is one (cell data), else None.
    """

    points: np.ndarray
    velocity: np.ndarray
    metadata: dict = field(default_factory=dict)
    mesh: object | None = None

    def __post_init__(self):
        self.points = _as3(np.asarray(self.points, dtype=float))
        self.velocity = _as3(np.asarray(self.velocity, dtype=float))
        if self.points.shape != self.velocity.shape:
            raise UserError(f"flow field: {len(self.points)} points but "
                            f"{len(self.velocity)} velocity vectors")

    @property
    def speed(self) -> np.ndarray:
        return np.linalg.norm(self.velocity, axis=1)

    @property
    def ndim(self) -> int:
        return int(self.metadata.get("ndim", 3 if np.ptp(self.points[:, 2]) > 0 else 2))


def _as3(a: np.ndarray) -> np.ndarray:
    if a.ndim != 2 or a.shape[1] not in (2, 3):
        raise UserError(f"flow field: expected N×2 or N×3 arrays, got shape {a.shape}")
    if a.shape[1] == 2:
        a = np.column_stack([a, np.zeros(len(a))])
    return a


def write_flow(path, flow: FlowField) -> None:
    """Write `flow` as the canonical ``.vtu``, atomically."""
    import pyvista as pv

    path = Path(path)
    if path.suffix.lower() != ".vtu":
        raise UserError(f"{path}: the flow artifact is a .vtu file")
    meta = dict(flow.metadata)
    meta.setdefault("ndim", flow.ndim)
    if flow.mesh is not None:
        grid = flow.mesh.cast_to_unstructured_grid() if not isinstance(
            flow.mesh, pv.UnstructuredGrid) else flow.mesh.copy()
        if grid.n_cells != len(flow.velocity):
            raise UserError(f"flow field: mesh has {grid.n_cells} cells but "
                            f"{len(flow.velocity)} velocity vectors")
        grid.clear_data()
        grid.cell_data["U"] = flow.velocity
        grid.cell_data["speed"] = flow.speed
    else:
        grid = pv.PolyData(flow.points).cast_to_unstructured_grid()
        grid.point_data["U"] = flow.velocity
        grid.point_data["speed"] = flow.speed
    grid.field_data[METADATA_KEY] = np.frombuffer(
        json.dumps(meta, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    with atomic_path(path) as tmp:
        grid.save(tmp, binary=True)


def read_flow(path) -> FlowField:
    """Read a canonical flow artifact written by `write_flow`; UserError for any other file
    (no pierpath metadata, metadata that is not a JSON object, NaN or infinite velocities)."""
    import stat

    import pyvista as pv

    path = Path(path)
    if not path.exists():
        reason = why_missing(path) if path.is_symlink() else "no such flow file"
        raise UserError(f"{path}: {reason}")
    if not stat.S_ISREG(path.stat().st_mode):
        raise UserError(f"{path}: not a regular file (a FIFO or a device), not a flow field")
    probe_vtk(path, path.suffix.lower())      # a malformed file can crash VTK's reader itself
    try:
        grid = pv.read(path)
    except Exception as exc:  # noqa: BLE001  (VTK raises many types for a bad file)
        raise UserError(f"{path}: not a readable VTK file ({exc})") from None
    if METADATA_KEY not in grid.field_data:
        raise NotAnArtifact(f"{path}: not a pierpath flow artifact (no '{METADATA_KEY}' metadata); "
                        f"read other VTK files as exports (`cfd.exports.read_export`)")
    meta = _metadata(path, grid.field_data[METADATA_KEY])
    if "U" in grid.cell_data:
        flow = FlowField(np.asarray(grid.cell_centers().points),
                         np.asarray(grid.cell_data["U"]), meta, mesh=grid)
        where = "cell"
    elif "U" in grid.point_data:
        flow = FlowField(np.asarray(grid.points), np.asarray(grid.point_data["U"]), meta)
        where = "point"
    else:
        raise UserError(f"{path}: no velocity array 'U' in the file (arrays: "
                        f"{', '.join(list(grid.point_data) + list(grid.cell_data)) or 'none'})")
    bad = ~np.isfinite(flow.velocity).all(axis=1)
    if bad.any():
        raise UserError(f"{path}: {int(bad.sum())} {where}(s) with NaN or infinite U, the first "
                        f"at {where} {int(np.argmax(bad))}")
    return flow


def _metadata(path: Path, array) -> dict:
    """The metadata dict from the field-data array (UInt8 JSON bytes, or a former String)."""
    array = np.asarray(array)
    try:
        text = (bytes(array.astype(np.uint8)).decode("utf-8") if array.dtype.kind in "iu"
                else str(array.ravel()[0]))
        meta = json.loads(text)
    except (ValueError, IndexError, UnicodeDecodeError):
        raise UserError(f"{path}: its '{METADATA_KEY}' metadata is not JSON") from None
    if not isinstance(meta, dict):
        raise UserError(f"{path}: its '{METADATA_KEY}' metadata is a JSON "
                        f"{type(meta).__name__}, not an object")
    return meta
