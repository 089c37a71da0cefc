"""Cross-check of two flow fields on the planning grid (builtin solver against OpenFOAM).

What path planning sees of a flow field is its grid map (`cfd.resample.flow_to_gridmap`): the
current per cell and, with the paper's flow rule, which free cells are "strong" (speed ≥ the
vehicle's vmax, sections 3 and 4.1.1). So two flow sources are compared where it matters:
both fields are resampled onto the same n×n grid over the same window, with the same
sub-sampling rule, and compared cell by cell:

- velocity RMSE over the free cells, sqrt(mean |u_ref − u_cand|²) (m/s), and the speed RMSE;
- peak speed of each, over the raw field (all cells, and those inside the window) and over
  the grid;
- the strong cells of each (free, speed ≥ vmax), their intersection-over-union (IoU; 1 when
  neither has a strong cell) and the fraction of free cells on whose class (strong or not)
  both agree, with the 1-based coordinates of the cells where they differ.

`crosscheck` runs both solvers on the same gmsh mesh (the builtin reads the OpenFOAM case's
``mesh.msh``, the one-cell-thick extrusion of `cfd.mesh.build_geometry`'s plane mesh, so both
have the same cells) and adds their wall times. `mesh_study` does so at several mesh levels
and reports how the planning-grid metrics change between them.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.patches import Circle, Patch

from cfd.builtin import solve_builtin
from cfd.openfoam import run_openfoam
from cfd.resample import FlowSampler, flow_to_gridmap, pier_array
from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap, at_least_vmax
from pierpath.ground.plotting import Style, new_figure, save_png

log = logging.getLogger(__name__)

RASTER_PX = 360
CMAP = "turbo"
#: Colours of the agreement panel: obstacle, weak in both, both strong, only ref, only cand.
AGREE_COLOURS = ("0.55", "white", "#7b1fa2", "#1f77b4", "#ff7f0e")
#: The speed colour scale reaches at least this multiple of vmax, so strong cells stand out.
VMAX_HEADROOM = 1.2
#: The figure's point-cloud triangulation extends this fraction of the width past the window.
RASTER_MARGIN_FRACTION = 0.1


def resample_pair(reference, candidate, window, n: int, m: int = 1, near: float | None = None,
                  piers=None, inflate: float = 0.0) -> tuple[GridMap, GridMap]:
    """Both flow fields on the same n×n grid map (same window, sub-sampling and obstacles)."""
    if piers is None:
        piers = reference.metadata.get("piers") or candidate.metadata.get("piers")
    kw = {"m": m, "piers": piers, "inflate": inflate, "near": near}
    return (flow_to_gridmap(reference, window, n, file="reference flow", **kw),
            flow_to_gridmap(candidate, window, n, file="candidate flow", **kw))


def compare_grids(grid_ref: GridMap, grid_cand: GridMap, vmax: float) -> dict:
    """Cell-by-cell comparison of two grid maps of the same window (see the module docstring)."""
    if grid_ref.shape != grid_cand.shape:
        raise UserError(f"crosscheck: grid shapes differ ({grid_ref.shape} vs "
                        f"{grid_cand.shape})")
    if not (grid_ref.has_flow and grid_cand.has_flow):
        raise UserError("crosscheck: both grid maps need flow data (u, v)")
    if not (isinstance(vmax, (int, float)) and math.isfinite(vmax) and vmax > 0):
        raise UserError(f"crosscheck: vmax must be a positive speed in m/s, got {vmax!r}")
    free = ~grid_ref.obstacle & ~grid_cand.obstacle
    n_free = int(free.sum())
    if n_free == 0:
        raise UserError("crosscheck: the window has no free cell to compare")
    dv = grid_ref.velocity - grid_cand.velocity
    s_ref, s_cand = grid_ref.speed, grid_cand.speed
    strong_ref = free & at_least_vmax(s_ref, vmax)
    strong_cand = free & at_least_vmax(s_cand, vmax)
    inter = int((strong_ref & strong_cand).sum())
    union = int((strong_ref | strong_cand).sum())
    agree = int((free & (strong_ref == strong_cand)).sum())
    only_ref = np.argwhere(strong_ref & ~strong_cand) + 1
    only_cand = np.argwhere(strong_cand & ~strong_ref) + 1
    return {
        "n_free": n_free,
        "rmse": float(np.sqrt(np.mean(np.sum(dv[free] ** 2, axis=-1)))),
        "speed_rmse": float(np.sqrt(np.mean((s_ref[free] - s_cand[free]) ** 2))),
        "speed_bias": float(np.mean(s_cand[free] - s_ref[free])),
        "peak_grid_reference": float(s_ref[free].max()),
        "peak_grid_candidate": float(s_cand[free].max()),
        "vmax": float(vmax),
        "strong_reference": int(strong_ref.sum()),
        "strong_candidate": int(strong_cand.sum()),
        "strong_both": inter,
        "strong_union": union,
        "iou": 1.0 if union == 0 else inter / union,
        "agreement": agree / n_free,
        "only_reference": [tuple(int(c) for c in row) for row in only_ref],
        "only_candidate": [tuple(int(c) for c in row) for row in only_cand],
    }


def _peak_in(flow, lo, hi) -> float:
    xy = flow.points[:, :2]
    inside = np.all((xy >= lo) & (xy <= hi), axis=1)
    s = flow.speed[inside]
    return float(s.max()) if len(s) else float("nan")


def compare_flows(reference, candidate, window, n: int, vmax: float, m: int = 1,
                  near: float | None = None, piers=None, inflate: float = 0.0) -> dict:
    """Compare two FlowFields on the same n×n planning grid over `window` (unit cells by default).

    `m`, `near`, `piers`, `inflate` are those of `cfd.resample.flow_to_gridmap`, applied to
    both fields alike. Returns the metrics of `compare_grids` plus the raw peak speeds
    (`peak_raw_*`: whole field, `peak_window_*`: cells inside the window).
    """
    g_ref, g_cand = resample_pair(reference, candidate, window, n, m=m, near=near, piers=piers,
                                  inflate=inflate)
    return _compare(reference, candidate, g_ref, g_cand, window, n, vmax, m, near)


def _compare(reference, candidate, g_ref, g_cand, window, n, vmax, m, near) -> dict:
    out = compare_grids(g_ref, g_cand, vmax)
    lo = np.array(g_ref.origin[:2])
    hi = lo + np.array(g_ref.shape[:2]) * g_ref.cell_size
    out.update({
        "window": [float(c) for c in window], "n": int(n), "m": int(m), "near": near,
        "peak_raw_reference": float(reference.speed.max()),
        "peak_raw_candidate": float(candidate.speed.max()),
        "peak_window_reference": _peak_in(reference, lo, hi),
        "peak_window_candidate": _peak_in(candidate, lo, hi),
    })
    return out


# ---------------------------------------------------------------------------------- figure
def _raster(flow, lo, hi, px: int) -> np.ndarray:
    """Speed of `flow` on a px-wide raster over lo..hi, shape (ny, nx), NaN without data."""
    ny = max(2, round(px * (hi[1] - lo[1]) / (hi[0] - lo[0])))
    xs = lo[0] + (np.arange(px) + 0.5) * (hi[0] - lo[0]) / px
    ys = lo[1] + (np.arange(ny) + 0.5) * (hi[1] - lo[1]) / ny
    gx, gy = np.meshgrid(xs, ys)
    vel = FlowSampler(flow, bounds=(lo, hi), margin=RASTER_MARGIN_FRACTION * (hi[0] - lo[0]))(
        np.column_stack([gx.ravel(), gy.ravel()]))
    return np.linalg.norm(vel, axis=1).reshape(ny, px)


def _outline(mask: np.ndarray, origin, h: float) -> np.ndarray:
    """Segments (S, 2, 2) of the boundary of the union of the True cells of `mask` [x, y]."""
    pad = np.pad(mask, 1)
    inner = pad[1:-1, 1:-1]
    segs = []
    x0, y0 = origin
    # vertical edges: a cell differs from its left (dx = 0) or right (dx = 1) neighbour
    for dx, nb in ((0, pad[:-2, 1:-1]), (1, pad[2:, 1:-1])):
        i, j = np.nonzero(inner & ~nb)
        x = x0 + (i + dx) * h
        segs.append(np.stack([np.column_stack([x, y0 + j * h]),
                              np.column_stack([x, y0 + (j + 1) * h])], axis=1))
    for dy, nb in ((0, pad[1:-1, :-2]), (1, pad[1:-1, 2:])):
        i, j = np.nonzero(inner & ~nb)
        y = y0 + (j + dy) * h
        segs.append(np.stack([np.column_stack([x0 + i * h, y]),
                              np.column_stack([x0 + (i + 1) * h, y])], axis=1))
    return np.concatenate(segs) if segs else np.zeros((0, 2, 2))


def plot_comparison(reference, candidate, grid_ref: GridMap, grid_cand: GridMap, out_png,
                    vmax: float, titles=("reference", "candidate")) -> Path:
    """Side-by-side figure: speed of both fields over the grid's window with their strong cells
    (free, speed ≥ vmax) outlined, and the strong-cell agreement (both / only one) per cell.

    Drawn offscreen (Agg), written atomically, byte-stable (no "Software" stamp).
    """
    if grid_ref.shape != grid_cand.shape or grid_ref.ndim != 2:
        raise UserError("crosscheck figure: needs two 2D grid maps of the same shape")
    h = grid_ref.cell_size
    lo = np.array(grid_ref.origin[:2])
    hi = lo + np.array(grid_ref.shape) * h
    free = ~grid_ref.obstacle & ~grid_cand.obstacle
    strong = [free & at_least_vmax(g.speed, vmax) for g in (grid_ref, grid_cand)]
    piers = pier_array(None, reference, "reference flow")
    cls = np.where(~free, 0, 1)
    cls = np.where(strong[0] & strong[1], 2, cls)
    cls = np.where(strong[0] & ~strong[1], 3, cls)
    cls = np.where(strong[1] & ~strong[0], 4, cls)
    rasters = [_raster(f, lo, hi, RASTER_PX) for f in (reference, candidate)]
    top = max(vmax * VMAX_HEADROOM, *(float(np.nanmax(r)) for r in rasters if np.isfinite(r).any()))
    extent = (lo[0], hi[0], lo[1], hi[1])
    with Style():
        fig = new_figure(15.0, 5.0)
        axes = fig.subplots(1, 3)
        for ax, ras, mask, title, g in zip(axes[:2], rasters, strong, titles,
                                           (grid_ref, grid_cand), strict=True):
            im = ax.imshow(ras, origin="lower", extent=extent, cmap=CMAP, vmin=0.0, vmax=top,
                           interpolation="nearest")
            ax.add_collection(LineCollection(_outline(mask, lo, h), colors="white",
                                             linewidths=1.6))
            ax.add_collection(LineCollection(_outline(mask, lo, h), colors="black",
                                             linewidths=0.7))
            ax.set_title(f"{title}: {int(mask.sum())} strong cells (≥ {vmax:g} m/s), "
                         f"peak {float(g.speed[free].max()):.2f} m/s")
        fig.colorbar(im, ax=list(axes[:2]), shrink=0.85, label="speed (m/s)")
        ax = axes[2]
        ax.imshow(cls.T, origin="lower", extent=extent, interpolation="nearest",
                  cmap=ListedColormap(AGREE_COLOURS), vmin=-0.5, vmax=4.5)
        both, union = int((strong[0] & strong[1]).sum()), int((strong[0] | strong[1]).sum())
        iou = 1.0 if union == 0 else both / union
        ax.set_title(f"strong cells: IoU {iou:.2f} ({both} of {union})")
        labels = ("pier (obstacle)", "weak in both", "strong in both", f"only {titles[0]}",
                  f"only {titles[1]}")
        ax.legend(handles=[Patch(facecolor=c, edgecolor="0.3", label=lab)
                           for c, lab in zip(AGREE_COLOURS, labels, strict=True)],
                  loc="upper left", framealpha=0.9)
        for a in axes:
            for x, y, d in piers:
                a.add_patch(Circle((x, y), d / 2, fill=False, edgecolor="black", linewidth=0.8))
            a.set_xlim(lo[0], hi[0])
            a.set_ylim(lo[1], hi[1])
            a.set_aspect("equal")
            a.set_xlabel("x (m)")
            a.set_ylabel("y (m)")
        return save_png(fig, out_png)


# ------------------------------------------------------------------------------- both runs
def crosscheck(domain, mesh_size: float, window, n: int, vmax: float, case_dir, wake,
               iterations: int = 2000, average_last: int = 500, near_size: float | None = None,
               m: int = 1, near: float | None = None, turbulence: str = "kOmegaSST",
               threads: int = 1, out_png=None) -> dict:
    """Run OpenFOAM (reference) and the builtin solver (candidate, `wake` constants) on the
    same gmsh mesh (the case's mesh.msh) and compare them on the planning grid.

    Adds the wall time of each (OpenFOAM: gmsh + gmshToFoam + simpleFoam + conversion; the
    builtin: reading the same mesh + solving) and their ratio, the cell counts (equal), and
    writes `plot_comparison` to `out_png` if given. Returns a JSON-ready dict.
    """
    t0 = time.perf_counter()
    ref = run_openfoam(domain, case_dir, mesh_size, near_size=near_size, turbulence=turbulence,
                       iterations=iterations, average_last=average_last, threads=threads)
    t_of = time.perf_counter() - t0
    t0 = time.perf_counter()
    cand = solve_builtin(domain, msh_path=Path(case_dir) / "mesh.msh", wake=wake)
    t_b = time.perf_counter() - t0
    g_ref, g_cand = resample_pair(ref, cand, window, n, m=m, near=near)
    out = _compare(ref, cand, g_ref, g_cand, window, n, vmax, m, near)
    out.update({
        "openfoam_seconds": t_of, "builtin_seconds": t_b, "speed_ratio": t_of / t_b,
        "openfoam_cells": int(ref.metadata.get("cells", len(ref.points))),
        "builtin_cells": int(cand.metadata.get("n_plane_cells", len(cand.points))),
        "openfoam_converged": bool(ref.metadata.get("converged")),
        "openfoam_averaged": bool(ref.metadata.get("averaged")),
        "openfoam_final_residuals": ref.metadata.get("final_residuals"),
        "mesh_size": float(mesh_size), "near_size": near_size,
    })
    if out_png is not None:
        out["figure"] = str(plot_comparison(ref, cand, g_ref, g_cand, out_png, vmax,
                                            titles=("OpenFOAM", "builtin")))
    log.info("crosscheck: IoU %.3f, RMSE %.3f m/s, OpenFOAM %.1f s, builtin %.2f s",
             out["iou"], out["rmse"], t_of, t_b)
    return out


# ------------------------------------------------------------------------------ mesh study
def mesh_study(domain, levels, window, vmax: float, work_dir, wake, n: int = 30,
               iterations: int = 1500, average_last: int = 500, band=None) -> dict:
    """Steady simpleFoam (the existing backend) and the builtin solver on the SAME gmsh mesh
    (the builtin reads the OpenFOAM case's mesh.msh) at each level (name, mesh_size,
    near_size), both on the planning grids (m = 1 and m = 5 within 2 m of a pier), and the
    change of the planning-grid metrics between consecutive levels and to the finest.
    """
    band = (-0.04, -0.02, 0.0, 0.02, 0.04) if band is None else band
    grids_of = {"m1": {"m": 1, "near": None}, "m5": {"m": 5, "near": 2.0}}
    work_dir = Path(work_dir)
    out = {"levels": {}, "changes": {}, "window": list(window), "vmax": vmax,
           "iterations": iterations, "average_last": average_last}
    grids = {}
    for name, ms, ns in levels:
        t0 = time.perf_counter()
        ref = run_openfoam(domain, work_dir / name, ms, near_size=ns, iterations=iterations,
                           average_last=average_last)
        t_of = time.perf_counter() - t0
        t0 = time.perf_counter()
        cand = solve_builtin(domain, msh_path=work_dir / name / "mesh.msh", wake=wake)
        t_b = time.perf_counter() - t0
        g = {}
        for key, kw in grids_of.items():
            g[key] = resample_pair(ref, cand, window, n, **kw)
        grids[name] = g
        md = ref.metadata
        out["levels"][name] = {
            "mesh_size": ms, "near_size": ns, "cells": md["cells"],
            "builtin_cells": cand.metadata["n_plane_cells"], "openfoam_seconds": t_of,
            "builtin_seconds": t_b, "converged": md["converged"],
            "final_residuals": md["final_residuals"], "field": md["field"],
            "peak_openfoam": float(ref.speed.max()), "peak_builtin": float(cand.speed.max()),
            "builtin_vs_openfoam": {k: _pair_metrics(*g[k], vmax, band) for k in g},
            "mirror_iou_openfoam": {k: mirror_iou(g[k][0], vmax) for k in g},
        }
    names = [lv[0] for lv in levels]
    pairs = [*itertools.pairwise(names), (names[0], names[-1])]
    for a, b in pairs:
        out["changes"][f"{a}->{b}"] = {
            solver: {k: _pair_metrics(grids[b][k][i], grids[a][k][i], vmax, band)
                     for k in grids_of}
            for i, solver in enumerate(("openfoam", "builtin"))}
    return out


def _pair_metrics(g_ref, g_cand, vmax, band) -> dict:
    r = compare_grids(g_ref, g_cand, vmax)
    values = [compare_grids(g_ref, g_cand, vmax * (1.0 + b))["iou"] for b in band]
    return {"iou": r["iou"], "iou_band_min": float(min(values)), "rmse": r["rmse"],
            "speed_rmse": r["speed_rmse"], "strong_reference": r["strong_reference"],
            "strong_candidate": r["strong_candidate"]}


def mirror_iou(grid: GridMap, vmax: float) -> float:
    """IoU of the strong-cell set with its mirror image about the window's mid-line (y)."""
    s = ~grid.obstacle & at_least_vmax(grid.speed, vmax)
    m = s[:, ::-1]
    union = int((s | m).sum())
    return 1.0 if union == 0 else float((s & m).sum() / union)
