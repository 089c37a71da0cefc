"""Reference flow fields on the planning grid, with their provenance (``data/references/``).

A reference is a RANS flow field (the time-averaged pimpleFoam URANS run of
`cfd.openfoam`, or a steady simpleFoam one) resampled where path planning sees it: the
layout's 30 × 30 planning window, as unit cells (m = 1) and with the scenarios' 5 × 5
sub-samples within 2 m of a pier (m = 5), plus a 0.25 m raster of the window for figures and
finer metrics. One ``<name>.npz`` (arrays) and one ``<name>.json`` (provenance: solver, mesh,
iterations, residuals, averaging window, Strouhal number, timings) per layout and solver, so
the tests and the cross-check compare against them without rerunning OpenFOAM.

The layouts of the training / validation protocol (`LAYOUTS`) are fixed here: every knob of
the builtin wake model is fitted on the ``training`` ones only and reported on the
``validation`` ones. D = 2 m, channel 60 m wide (30D), the first pier 15D behind the inlet,
46D of channel behind the last pier (the paper's Fig. 7 proportions).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cfd.geometry import Domain, Pier
from cfd.resample import flow_to_gridmap
from pierpath.ground.errors import UserError
from pierpath.ground.files import atomic_path, write_text_atomic
from pierpath.ground.gridmap import GridMap

D = 2.0
WIDTH = 30 * D
LU, LD = 15 * D, 46 * D
WINDOW_SIZE = 30.0
N = 30
#: The two planning grids every reference is stored on (those of `cfd.resample.flow_to_gridmap`).
GRIDS = {"m1": {"m": 1, "near": None}, "m5": {"m": 5, "near": 2.0}}
RASTER = 0.25
#: Strong-cell threshold as a multiple of the inlet speed (the tandem scenarios: 1.3 / 1.2).
VMAX_PER_U = 1.3 / 1.2
#: The vmax band of the robust IoU: vmax·(1 + b), b = −4 % … +4 % in 1 % steps.
BAND = tuple(round(b, 2) for b in np.linspace(-0.04, 0.04, 9))


@dataclass(frozen=True)
class Layout:
    """A pier group of the protocol: offsets (dx, dy) in D from the first pier, inlet speed."""

    name: str
    role: str                 # "training" | "validation"
    offsets: tuple[tuple[float, float], ...]
    inlet_speed: float = 1.2
    y_first: float | None = None   # centre of the first pier across the channel (m)
    note: str = ""

    def domain(self) -> Domain:
        y0 = WIDTH / 2 - D * (min(o[1] for o in self.offsets) + max(o[1] for o in self.offsets)) / 2
        if self.y_first is not None:
            y0 = self.y_first
        piers = tuple(Pier(LU + dx * D, y0 + dy * D, D) for dx, dy in self.offsets)
        length = LU + max(o[0] for o in self.offsets) * D + LD
        return Domain(length=length, width=WIDTH, piers=piers, inlet_speed=self.inlet_speed,
                      layout=self.name).validate()

    def window(self) -> tuple[float, float, float, float]:
        """The 30 m planning window centred on the group (kept inside the channel)."""
        dom = self.domain()
        xc = 0.5 * (min(p.x for p in dom.piers) + max(p.x for p in dom.piers))
        yc = 0.5 * (min(p.y for p in dom.piers) + max(p.y for p in dom.piers))
        x0 = xc - WINDOW_SIZE / 2
        y0 = float(np.clip(yc - WINDOW_SIZE / 2, 0.0, WIDTH - WINDOW_SIZE))
        return (x0, y0, x0 + WINDOW_SIZE, y0 + WINDOW_SIZE)

    @property
    def mirror_symmetric(self) -> bool:
        """True when the channel and the piers are symmetric about the channel's axis."""
        dom = self.domain()
        own = sorted((round(p.x, 6), round(p.y - WIDTH / 2, 6)) for p in dom.piers)
        mirrored = sorted((round(p.x, 6), round(WIDTH / 2 - p.y, 6)) for p in dom.piers)
        return own == mirrored

    @property
    def vmax(self) -> float:
        return round(VMAX_PER_U * self.inlet_speed, 4)


LAYOUTS = {lay.name: lay for lay in (
    Layout("single_u0.9", "training", ((0, 0),), 0.9, note="one pier, inlet 0.9 m/s"),
    Layout("single_u1.2", "training", ((0, 0),), 1.2, note="one pier, inlet 1.2 m/s"),
    Layout("single_u1.5", "training", ((0, 0),), 1.5, note="one pier, inlet 1.5 m/s"),
    Layout("tandem_3d", "training", ((0, 0), (3, 0)), note="the paper's tandem pair, L = 3D"),
    Layout("tandem_5d", "training", ((0, 0), (5, 0)), note="tandem pair, L = 5D"),
    Layout("side_2.5d", "training", ((0, 0), (0, 2.5)), note="side by side, 2.5D apart"),
    Layout("side_4d", "training", ((0, 0), (0, 4)), note="side by side, 4D apart"),
    Layout("stagger_3x1.5", "training", ((0, 0), (3, 1.5)),
           note="staggered pair, 3D along, 1.5D across"),
    Layout("row3_3d", "training", ((0, 0), (3, 0), (6, 0)),
           note="three in a row, 3D apart (a pier in two wakes)"),
    Layout("grid2x2_5x2.5", "training", ((0, 0), (5, 0), (0, 2.5), (5, 2.5)),
           note="2 × 2 group, 5D along, 2.5D across (a group's outer stream)"),
    Layout("row3_4d", "validation", ((0, 0), (4, 0), (8, 0)), note="three in a row, 4D apart"),
    Layout("grid2x2_4x3", "validation", ((0, 0), (4, 0), (0, 3), (4, 3)),
           note="2 × 2 group, 4D along, 3D across"),
    Layout("diagonal3_3x2", "validation", ((0, -2), (3, 0), (6, 2)),
           note="three staggered piers on a diagonal, 3D along, 2D across"),
    Layout("wall_1.5d", "validation", ((0, 0),), y_first=1.5 * D,
           note="one pier 1.5D from the channel's side (a slip wall: the symmetry plane "
                "'sides'), gap 1D"),
)}
def layout(name: str) -> Layout:
    if name not in LAYOUTS:
        raise UserError(f"references: unknown layout '{name}' (known: {', '.join(LAYOUTS)})")
    return LAYOUTS[name]


# ------------------------------------------------------------------------------- grids
def planning_grids(flow, lay: Layout) -> dict[str, GridMap]:
    """The flow on the layout's planning grids (`GRIDS`)."""
    return {k: flow_to_gridmap(flow, lay.window(), N, file=f"{lay.name} flow", **g)
            for k, g in GRIDS.items()}


def raster(flow, lay: Layout, h: float = RASTER) -> np.ndarray:
    """(u, v) on an h-spaced raster of cell centres over the window, shape (nx, ny, 2), NaN
    inside the piers."""
    from cfd.resample import FlowSampler

    x0, y0, x1, y1 = lay.window()
    nx, ny = round((x1 - x0) / h), round((y1 - y0) / h)
    xs = x0 + (np.arange(nx) + 0.5) * h
    ys = y0 + (np.arange(ny) + 0.5) * h
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    vel = FlowSampler(flow, bounds=(np.array([x0, y0]), np.array([x1, y1])), margin=2.0)(pts)
    vel = np.asarray(vel, dtype=float)[:, :2].reshape(nx, ny, 2)
    for p in lay.domain().piers:
        inside = (gx - p.x) ** 2 + (gy - p.y) ** 2 < p.r ** 2
        vel[inside] = np.nan
    return vel


def write_reference(folder, name: str, grids: dict[str, GridMap], fine: np.ndarray | None,
                    provenance: dict) -> tuple[Path, Path]:
    """Write ``folder/name.npz`` (grids, raster) and ``folder/name.json`` atomically."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    arrays = {}
    for k, g in grids.items():
        arrays[f"{k}_obstacle"] = g.obstacle.astype(np.uint8)
        arrays[f"{k}_u"] = g.u.astype(np.float32)
        arrays[f"{k}_v"] = g.v.astype(np.float32)
        arrays[f"{k}_origin"] = np.asarray(g.origin, dtype=float)
        arrays[f"{k}_cell_size"] = np.asarray(g.cell_size, dtype=float)
    if fine is not None:
        arrays["raster"] = fine.astype(np.float32)
    npz, js = folder / f"{name}.npz", folder / f"{name}.json"
    with atomic_path(npz) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    write_text_atomic(js, json.dumps(provenance, indent=1, sort_keys=True, default=_jsonable)
                      + "\n")
    return npz, js


def _jsonable(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON-serializable: {type(obj).__name__}")


def mirror_average(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mean of a field (axis 1 = y) and its mirror image about the window's mid-line."""
    return 0.5 * (u + u[:, ::-1]), 0.5 * (v - v[:, ::-1])


def read_reference(folder, name: str, symmetrize: bool = False
                   ) -> tuple[dict[str, GridMap], np.ndarray | None, dict]:
    """(planning grids by key, raster or None, provenance) of a stored reference.

    `symmetrize`: for a mirror-symmetric layout (provenance ``mirror_symmetric``), return the
    mean of the field and its mirror image (see the module docstring of `cfd.references`).
    """
    folder = Path(folder)
    npz, js = folder / f"{name}.npz", folder / f"{name}.json"
    if not npz.is_file() or not js.is_file():
        raise UserError(f"{folder}: no reference '{name}' ({npz.name} and {js.name} needed)")
    try:
        prov = json.loads(js.read_text())
        with np.load(npz) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise UserError(f"{npz}: unreadable reference ({exc})") from None
    sym = bool(symmetrize and prov.get("mirror_symmetric"))
    grids = {}
    for k in GRIDS:
        if f"{k}_u" not in arrays:
            raise UserError(f"{npz}: no '{k}' grid")
        u, v = arrays[f"{k}_u"].astype(float), arrays[f"{k}_v"].astype(float)
        if sym:
            u, v = mirror_average(u, v)
        grids[k] = GridMap(obstacle=arrays[f"{k}_obstacle"].astype(bool),
                           cell_size=float(arrays[f"{k}_cell_size"]),
                           origin=tuple(arrays[f"{k}_origin"]), u=u, v=v,
                           provenance={"reference": name, "source": prov.get("solver"),
                                       "mirror_averaged": sym})
    fine = arrays.get("raster")
    if sym and fine is not None:
        fine = np.stack(mirror_average(fine[..., 0], fine[..., 1]), axis=-1)
    return grids, fine, prov
