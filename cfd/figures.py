"""Figures of a flow field: the speed around the piers (the paper's Figs. 9 and 12) and, in 3D,
at several depths (Fig. 18), drawn offscreen with matplotlib's Agg renderer.

The speed is sampled on a regular raster (`RASTER_PX` pixels along x) with the same linear
interpolation as the resampling (`cfd.resample.FlowSampler`: a VTK probe of the mesh, or of a
Delaunay triangulation of a point cloud) and shown with ``imshow``; pixels without data (the
pier holes, outside the field) stay blank. That is as faithful as ``tripcolor`` on the cells
and far cheaper for a 300k-cell mesh. Deterministic output: matplotlib's own defaults, a fixed
size and dpi, and no "Software" stamp in the PNG.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from cfd.resample import FlowSampler, field_extent, pier_array
from pierpath.ground.errors import UserError
from pierpath.ground.plotting import DPI, Style
from pierpath.ground.plotting import save_png as _save

CMAP = "turbo"
RASTER_PX = 700


def _raster(sampler: FlowSampler, lo, hi, z: float | None):
    """Speed on a regular raster over lo..hi (x, y): array (ny, nx), NaN where no data."""
    nx = RASTER_PX
    ny = max(2, round(nx * (hi[1] - lo[1]) / (hi[0] - lo[0])))
    xs = lo[0] + (np.arange(nx) + 0.5) * (hi[0] - lo[0]) / nx
    ys = lo[1] + (np.arange(ny) + 0.5) * (hi[1] - lo[1]) / ny
    gx, gy = np.meshgrid(xs, ys)
    pts = [gx.ravel(), gy.ravel()] + ([] if z is None else [np.full(gx.size, z)])
    vel = sampler(np.column_stack(pts))
    return np.linalg.norm(vel, axis=1).reshape(ny, nx)


def _window_xy(window):
    if window is None:
        return None
    w = [float(c) for c in window]
    if len(w) not in (4, 6):
        raise UserError(f"figure: window {window!r} must be (x0, y0, x1, y1) or "
                        f"(x0, y0, z0, x1, y1, z1) in metres")
    half = len(w) // 2
    return w[0], w[1], w[half], w[half + 1]


def _decorate(ax, image_extent, piers, window):
    for x, y, d in piers:
        ax.add_patch(Circle((x, y), d / 2, facecolor="0.55", edgecolor="black", linewidth=0.8,
                            zorder=3))
    if window is not None:
        x0, y0, x1, y1 = window
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="white",
                               linewidth=1.4, linestyle="--", zorder=4))
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="black",
                               linewidth=0.6, zorder=4, label="planning window"))
    ax.set_xlim(image_extent[0], image_extent[1])
    ax.set_ylim(image_extent[2], image_extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _setup(flow, piers, where="flow field"):
    if len(flow.points) == 0:
        raise UserError(f"{where}: the flow field has no data points")
    lo, hi = field_extent(flow)
    if not (hi[0] > lo[0] and hi[1] > lo[1]):
        raise UserError(f"{where}: the flow field has no extent in x and y to plot")
    return lo, hi, pier_array(piers, flow, where), FlowSampler(flow)


def plot_flow_field(flow, out_png, title: str | None = None, piers=None, window=None) -> Path:
    """Speed colour map of a flow field with the piers as discs and the planning window as a
    rectangle (Figs. 9, 12); a 3D field is shown at mid-depth. Colour bar in m/s."""
    lo, hi, pier, sampler = _setup(flow, piers)
    z = 0.5 * (lo[2] + hi[2]) if flow.ndim == 3 else None
    speed = _raster(sampler, lo, hi, z)
    extent = (lo[0], hi[0], lo[1], hi[1])
    top = float(np.nanmax(speed)) if np.isfinite(speed).any() else 1.0
    with Style():
        aspect = (hi[1] - lo[1]) / (hi[0] - lo[0])
        fig = Figure(figsize=(8.0, max(2.5, 6.6 * aspect + 0.8)), dpi=DPI, layout="constrained")
        ax = fig.add_subplot()
        image = ax.imshow(np.ma.masked_invalid(speed), origin="lower", extent=extent, cmap=CMAP,
                          vmin=0.0, vmax=top or 1.0, interpolation="nearest")
        _decorate(ax, extent, pier, _window_xy(window))
        fig.colorbar(image, ax=ax, label="speed (m/s)", shrink=0.9)
        heading = title or f"flow speed ({flow.metadata.get('source', 'flow field')})"
        ax.set_title(heading if z is None else f"{heading}, z = {z:.3g} m")
        return _save(fig, out_png)


def plot_flow_depths(flow, out_png, depths=None, title: str | None = None, piers=None,
                     window=None) -> Path:
    """Speed of a 3D flow at several depths z (metres), one subplot each, one colour scale
    (Fig. 18). `depths` defaults to 1/6, 1/2 and 5/6 of the field's height."""
    if flow.ndim != 3:
        raise UserError("figure: plot_flow_depths needs a 3D flow field; use plot_flow_field")
    lo, hi, pier, sampler = _setup(flow, piers)
    if depths is None:
        depths = [lo[2] + f * (hi[2] - lo[2]) for f in (1 / 6, 1 / 2, 5 / 6)]
    depths = [float(d) for d in depths]
    if not depths:
        raise UserError("figure: no depths to plot")
    outside = [d for d in depths if not lo[2] <= d <= hi[2]]
    if outside:
        raise UserError(f"figure: depth z = {outside[0]:g} m is outside the field "
                        f"(z {lo[2]:g}..{hi[2]:g} m)")
    rasters = [_raster(sampler, lo, hi, z) for z in depths]
    finite = [r[np.isfinite(r)] for r in rasters]
    top = max((float(f.max()) for f in finite if f.size), default=1.0) or 1.0
    extent = (lo[0], hi[0], lo[1], hi[1])
    ncols = min(len(depths), 3)
    nrows = math.ceil(len(depths) / ncols)
    aspect = (hi[1] - lo[1]) / (hi[0] - lo[0])
    with Style():
        fig = Figure(figsize=(4.2 * ncols + 1.0, nrows * max(1.8, 4.2 * aspect + 0.9)),
                     dpi=DPI, layout="constrained")
        axes = []
        for i, (z, speed) in enumerate(zip(depths, rasters, strict=True)):
            ax = fig.add_subplot(nrows, ncols, i + 1)
            image = ax.imshow(np.ma.masked_invalid(speed), origin="lower", extent=extent,
                              cmap=CMAP, vmin=0.0, vmax=top, interpolation="nearest")
            _decorate(ax, extent, pier, _window_xy(window))
            ax.set_title(f"z = {z:.3g} m")
            axes.append(ax)
        fig.colorbar(image, ax=axes, label="speed (m/s)", shrink=0.9)
        fig.suptitle(title or "flow speed at several depths")
        return _save(fig, out_png)
