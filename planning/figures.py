"""Figures of grid maps, planned paths and GA convergence (the paper's Figs. 2–5, 10, 11, 13–15,
19, 20), drawn offscreen with matplotlib's Agg renderer.

Every function writes one PNG atomically and returns its path. The pictures are deterministic:
matplotlib's own defaults (not the user's matplotlibrc), a fixed size and dpi, and no
"Software" stamp in the PNG, so the same input gives the same bytes. Grid coordinates are
1-based as in `pierpath.ground.gridmap`: cell (x, y) is drawn as the square x ± ½, y ± ½.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.collections import PatchCollection
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import MaxNLocator

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from pierpath.ground.plotting import Style
from pierpath.ground.plotting import new_figure as _figure
from pierpath.ground.plotting import save_png as _save

CMAP = "turbo"
OBSTACLE_COLOUR = "black"
STRONG_COLOUR = "magenta"
INFEASIBLE_COLOUR = "red"
PATH_SPREAD = 0.12
PATH_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink",
                "tab:gray", "tab:olive", "tab:cyan")
#: Layer slices drawn at most by `plot_gridmap` for a 3D map (evenly spread, first and last).
MAX_LAYERS = 8
_STYLE = {"image.interpolation": "nearest"}


def _speed_norm(gridmap: GridMap) -> Normalize:
    top = 1.0
    if gridmap.has_flow:
        free = ~gridmap.obstacle
        if free.any():
            top = float(gridmap.speed[free].max()) or 1.0
    return Normalize(vmin=0.0, vmax=top)


def _layer(gridmap: GridMap, array: np.ndarray, layer: int | None) -> np.ndarray:
    return array if layer is None else array[:, :, layer]


def _draw_layer(ax, gridmap: GridMap, layer: int | None, norm: Normalize, vmax: float | None,
                arrows: bool = True):
    """One x-y slice: speed colours, obstacles, current arrows, strong-current cells."""
    nx, ny = gridmap.shape[:2]
    extent = (0.5, nx + 0.5, 0.5, ny + 0.5)
    obstacle = _layer(gridmap, gridmap.obstacle, layer)
    image = None
    if gridmap.has_flow:
        speed = np.ma.masked_where(obstacle, _layer(gridmap, gridmap.speed, layer))
        image = ax.imshow(speed.T, origin="lower", extent=extent, cmap=CMAP, norm=norm,
                          interpolation="nearest")
    else:
        ax.imshow(np.zeros((ny, nx)), origin="lower", extent=extent,
                  cmap=ListedColormap(["white"]), interpolation="nearest")
        if max(nx, ny) <= 60:
            ax.set_xticks(np.arange(0.5, nx + 1), minor=True)
            ax.set_yticks(np.arange(0.5, ny + 1), minor=True)
            ax.grid(which="minor", color="0.85", linewidth=0.5)
            ax.tick_params(which="minor", length=0)
    ax.imshow(np.ma.masked_where(~obstacle, obstacle).T.astype(float), origin="lower",
              extent=extent, cmap=ListedColormap([OBSTACLE_COLOUR]), vmin=0, vmax=1,
              interpolation="nearest")
    if gridmap.has_flow and arrows:
        step = max(1, math.ceil(max(nx, ny) / 40))
        u = _layer(gridmap, gridmap.u, layer)[::step, ::step]
        v = _layer(gridmap, gridmap.v, layer)[::step, ::step]
        keep = ~obstacle[::step, ::step]
        gx, gy = np.meshgrid(np.arange(1, nx + 1)[::step], np.arange(1, ny + 1)[::step],
                             indexing="ij")
        top = max(float(np.hypot(u, v)[keep].max()) if keep.any() else 0.0, 1e-12)
        ax.quiver(gx[keep], gy[keep], u[keep], v[keep], angles="xy", scale_units="xy",
                  scale=top / (0.85 * step), width=0.003, color="black", pivot="middle")
    if gridmap.has_flow and vmax is not None:
        strong = (_layer(gridmap, gridmap.speed, layer) >= vmax) & ~obstacle
        rects = [Rectangle((ix + 0.5, iy + 0.5), 1, 1) for ix, iy in np.argwhere(strong)]
        if rects:
            ax.add_collection(PatchCollection(rects, facecolor="none", edgecolor=STRONG_COLOUR,
                                              hatch="///", linewidth=0.8))
    ax.set_xlim(0.5, nx + 0.5)
    ax.set_ylim(0.5, ny + 0.5)
    ax.set_aspect("equal")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, nbins=8))
    ax.yaxis.set_major_locator(MaxNLocator(integer=True, nbins=8))
    ax.set_xlabel("x (cell)")
    ax.set_ylabel("y (cell)")
    return image


def _map_legend(gridmap: GridMap, vmax: float | None) -> list:
    handles = [Patch(facecolor=OBSTACLE_COLOUR, label="obstacle")]
    if gridmap.has_flow and vmax is not None:
        handles.append(Patch(facecolor="none", edgecolor=STRONG_COLOUR, hatch="///",
                             label=f"speed ≥ vmax = {vmax:g} m/s"))
    return handles


def _check_vmax(vmax):
    if vmax is not None and not (isinstance(vmax, (int, float)) and vmax > 0):
        raise UserError(f"figure: vmax must be a positive speed in m/s, got {vmax!r}")


def plot_gridmap(gridmap: GridMap, out_png, title: str | None = None,
                 vmax: float | None = None) -> Path:
    """The grid map (Figs. 10, 13; Fig. 19 as a row of layer slices in 3D): cells coloured by
    current speed, obstacles black, arrows along the current, cells with speed ≥ vmax hatched.
    A map without flow shows its obstacles only."""
    _check_vmax(vmax)
    norm = _speed_norm(gridmap)
    with Style(_STYLE):
        if gridmap.ndim == 2:
            nx, ny = gridmap.shape
            fig = _figure(7.0, max(3.0, 6.0 * ny / nx))
            ax = fig.add_subplot()
            image = _draw_layer(ax, gridmap, None, norm, vmax)
            axes = [ax]
        else:
            k = gridmap.shape[2]
            layers = sorted(set(np.linspace(0, k - 1, min(k, MAX_LAYERS)).round().astype(int)))
            ncols = min(len(layers), 4)
            nrows = math.ceil(len(layers) / ncols)
            fig = _figure(3.2 * ncols + 1.0, 3.2 * nrows + 0.6)
            axes = []
            for i, layer in enumerate(layers):
                ax = fig.add_subplot(nrows, ncols, i + 1)
                image = _draw_layer(ax, gridmap, layer, norm, vmax)
                ax.set_title(f"layer z = {layer + 1}")
                axes.append(ax)
        if image is not None:
            fig.colorbar(image, ax=axes, label="current speed (m/s)", shrink=0.85)
        fig.legend(handles=_map_legend(gridmap, vmax), loc="outside lower center",
                   ncols=2, frameon=False)
        if title:
            fig.suptitle(title)
        return _save(fig, out_png)


def _as_coords(gridmap: GridMap, name: str, path) -> np.ndarray:
    """A path as (L, ndim) 1-based coordinates, from coordinates or cell numbers (Eq. 1)."""
    arr = np.asarray(path)
    if arr.ndim == 1 and arr.size:
        arr = gridmap.coords(arr.astype(np.int64))
    if arr.ndim != 2 or arr.shape[1] != gridmap.ndim or len(arr) == 0:
        raise UserError(f"figure: path '{name}' has shape {np.asarray(path).shape}; expected "
                        f"cell numbers or (nodes, {gridmap.ndim}) coordinates")
    if not np.all(gridmap.in_bounds(arr)):
        raise UserError(f"figure: path '{name}' leaves the "
                        f"{'×'.join(map(str, gridmap.shape))} grid")
    return arr.astype(float)


def _point(gridmap: GridMap, what: str, cell) -> np.ndarray:
    arr = np.asarray(cell, dtype=float).ravel()
    if arr.size != gridmap.ndim:
        raise UserError(f"figure: {what} {cell!r} needs {gridmap.ndim} coordinates")
    return arr


def _segments(infeasible, name: str, n_nodes: int) -> list[int]:
    if not infeasible or name not in infeasible:
        return []
    idx = [int(i) for i in infeasible[name]]
    bad = [i for i in idx if not 0 <= i < n_nodes - 1]
    if bad:
        raise UserError(f"figure: path '{name}' has {n_nodes - 1} segments; infeasible segment "
                        f"index {bad[0]} is out of range")
    return idx


def plot_paths(gridmap: GridMap, paths: dict, out_png, title: str | None = None,
               infeasible: dict | None = None, start=None, goal=None, targets=None,
               vmax: float | None = None) -> Path:
    """Planned paths on the map (Figs. 2, 4, 11, 14; Fig. 20 in 3D).

    `paths` maps a label to a path (cell numbers of Eq. 1, or (nodes, ndim) coordinates);
    `infeasible` maps a label to the indices of its infeasible segments (segment i joins node
    i to node i + 1), drawn as thick red dashes; `targets` are labelled P1..Pn.
    """
    _check_vmax(vmax)
    coords = {name: _as_coords(gridmap, name, p) for name, p in paths.items()}
    bad = {name: _segments(infeasible, name, len(c)) for name, c in coords.items()}
    marks = []
    if start is not None:
        marks.append(("start", _point(gridmap, "start", start), "o", "lime"))
    if goal is not None:
        marks.append(("goal", _point(gridmap, "goal", goal), "*", "gold"))
    target_pts = [_point(gridmap, f"target P{i}", t) for i, t in enumerate(targets or (), 1)]
    with Style(_STYLE):
        if gridmap.ndim == 2:
            fig = _paths_2d(gridmap, coords, bad, marks, target_pts, vmax)
        else:
            fig = _paths_3d(gridmap, coords, bad, marks, target_pts)
        if title:
            fig.suptitle(title)
        return _save(fig, out_png)


def _paths_2d(gridmap, coords, bad, marks, target_pts, vmax) -> Figure:
    from matplotlib import patheffects

    nx, ny = gridmap.shape
    fig = _figure(8.2, max(3.5, 6.4 * ny / nx))
    ax = fig.add_subplot()
    image = _draw_layer(ax, gridmap, None, _speed_norm(gridmap), vmax, arrows=True)
    if image is not None:
        image.set_alpha(0.75)
        fig.colorbar(image, ax=ax, label="current speed (m/s)", shrink=0.6, location="bottom")
    handles = _map_legend(gridmap, vmax)
    stroke = [patheffects.withStroke(linewidth=4.0, foreground="white")]
    for i, (name, c) in enumerate(coords.items()):
        colour = PATH_COLOURS[i % len(PATH_COLOURS)]
        # coinciding paths stay visible: each is drawn PATH_SPREAD cells apart along (1, -1)
        c = c + (i - (len(coords) - 1) / 2) * PATH_SPREAD * np.array([1.0, -1.0])
        (line,) = ax.plot(c[:, 0], c[:, 1], color=colour, linewidth=2.0, marker=".",
                          markersize=4, label=name, path_effects=stroke, zorder=4)
        handles.append(line)
        for s in bad[name]:
            ax.plot(c[s:s + 2, 0], c[s:s + 2, 1], color=INFEASIBLE_COLOUR, linewidth=4.0,
                    linestyle=(0, (2, 1)), zorder=5)
    if any(bad.values()):
        handles.append(Line2D([], [], color=INFEASIBLE_COLOUR, linewidth=4.0,
                              linestyle=(0, (2, 1)), label="infeasible segment"))
    for label, p, marker, colour in marks:
        handles.append(ax.plot(p[0], p[1], marker=marker, markersize=13, color=colour,
                               markeredgecolor="black", linestyle="none", label=label,
                               zorder=6)[0])
    for i, p in enumerate(target_pts, 1):
        ax.plot(p[0], p[1], marker="s", markersize=9, color="white", markeredgecolor="black",
                linestyle="none", zorder=6)
        ax.annotate(f"P{i}", (p[0], p[1]), xytext=(6, 6), textcoords="offset points",
                    fontweight="bold", zorder=7,
                    path_effects=[patheffects.withStroke(linewidth=3, foreground="white")])
    if target_pts:
        handles.append(Line2D([], [], marker="s", color="white", markeredgecolor="black",
                              linestyle="none", label="targets P1..Pn"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    return fig


def _paths_3d(gridmap, coords, bad, marks, target_pts) -> Figure:
    fig = _figure(8.0, 6.5)
    ax = fig.add_subplot(projection="3d")
    nx, ny, nz = gridmap.shape
    if gridmap.obstacle.any():
        edges = [np.arange(s + 1) + 0.5 for s in gridmap.shape]
        ex, ey, ez = np.meshgrid(*edges, indexing="ij")
        ax.voxels(ex, ey, ez, gridmap.obstacle, facecolors=(0.95, 0.8, 0.1, 0.35),
                  edgecolors=(0.5, 0.4, 0.0, 0.25), linewidth=0.2)
    handles = [Patch(facecolor=(0.95, 0.8, 0.1), label="obstacle")]
    for i, (name, c) in enumerate(coords.items()):
        colour = PATH_COLOURS[i % len(PATH_COLOURS)]
        (line,) = ax.plot(c[:, 0], c[:, 1], c[:, 2], color=colour, linewidth=2.0, marker=".",
                          markersize=3, label=name)
        handles.append(line)
        for s in bad[name]:
            ax.plot(c[s:s + 2, 0], c[s:s + 2, 1], c[s:s + 2, 2], color=INFEASIBLE_COLOUR,
                    linewidth=4.0, linestyle=(0, (2, 1)))
    if any(bad.values()):
        handles.append(Line2D([], [], color=INFEASIBLE_COLOUR, linewidth=4.0,
                              linestyle=(0, (2, 1)), label="infeasible segment"))
    for label, p, marker, colour in marks:
        handles.append(ax.plot([p[0]], [p[1]], [p[2]], marker=marker, markersize=12,
                               color=colour, markeredgecolor="black", linestyle="none",
                               label=label)[0])
    for i, p in enumerate(target_pts, 1):
        ax.plot([p[0]], [p[1]], [p[2]], marker="s", markersize=8, color="white",
                markeredgecolor="black", linestyle="none")
        ax.text(p[0], p[1], p[2] + 0.5, f"P{i}", fontweight="bold")
    ax.set_xlim(0.5, nx + 0.5)
    ax.set_ylim(0.5, ny + 0.5)
    ax.set_zlim(0.5, nz + 0.5)
    ax.set_box_aspect((nx, ny, max(nz, 0.25 * max(nx, ny))))
    ax.view_init(elev=28, azim=-60)
    ax.set_xlabel("x (cell)")
    ax.set_ylabel("y (cell)")
    ax.set_zlabel("z (cell)")
    ax.legend(handles=handles, loc="upper left", frameon=False)
    return fig


def plot_convergence(histories: dict, out_png, title: str | None = None,
                     ylabel: str = "best fitness E") -> Path:
    """Best cost per iteration for each planner (Figs. 3, 5, 15): the mean over the trials as a
    line and the min–max band over the trials shaded. `histories` maps a planner to its
    trials, each a list of the best cost per iteration; a shorter trial (stopped early) keeps
    its last value; non-finite costs (no feasible path yet) are left out of the statistics."""
    if not histories:
        raise UserError("figure: no convergence history to plot")
    series = {}
    for name, trials in histories.items():
        rows = [np.asarray(t, dtype=float).ravel() for t in trials]
        rows = [r for r in rows if r.size]
        if not rows:
            raise UserError(f"figure: planner '{name}' has no iterations to plot")
        length = max(len(r) for r in rows)
        table = np.vstack([np.pad(r, (0, length - len(r)), mode="edge") for r in rows])
        table[~np.isfinite(table)] = np.nan
        series[name] = table
    with Style(_STYLE):
        fig = _figure(6.4, 4.2)
        ax = fig.add_subplot()
        for i, (name, table) in enumerate(series.items()):
            colour = PATH_COLOURS[i % len(PATH_COLOURS)]
            it = np.arange(1, table.shape[1] + 1)
            counted = np.isfinite(table).any(axis=0)
            mean = np.full(table.shape[1], np.nan)
            low, high = mean.copy(), mean.copy()
            mean[counted] = np.nanmean(table[:, counted], axis=0)
            low[counted] = np.nanmin(table[:, counted], axis=0)
            high[counted] = np.nanmax(table[:, counted], axis=0)
            label = name if len(table) == 1 else f"{name} (mean of {len(table)})"
            ax.plot(it, mean, color=colour, linewidth=1.8, label=label)
            if len(table) > 1:
                ax.fill_between(it, low, high, color=colour, alpha=0.2, linewidth=0)
        ax.set_xlabel("iteration")
        ax.set_ylabel(ylabel)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, color="0.9")
        ax.legend(loc="upper right", frameon=False)
        if title:
            ax.set_title(title)
        return _save(fig, out_png)


def plot_sweep(parameter: str, values, series: dict, out_png, title: str | None = None) -> Path:
    """A parameter sweep: each planner's success rate and mean travel time against the swept
    value. `series` maps a planner to {"success_rate": [...], "travel_time_s": [...]}, one
    entry per value (None, or "unreachable" for a travel time, where there is none)."""
    values = np.asarray(values, dtype=float)
    panels = (("success_rate", "success rate (%)", 100.0),
              ("travel_time_s", "mean travel time (s)", 1.0))
    with Style(_STYLE):
        fig = _figure(10.0, 4.0)
        for k, (metric, ylabel, scale) in enumerate(panels):
            ax = fig.add_subplot(1, 2, k + 1)
            for i, (name, metrics) in enumerate(series.items()):
                # None (not run) and "unreachable" (no finite travel time) are gaps
                y = np.array([v * scale if isinstance(v, (int, float)) else np.nan
                              for v in metrics[metric]], dtype=float)
                ax.plot(values, y, marker="o", color=PATH_COLOURS[i % len(PATH_COLOURS)],
                        label=name)
            ax.set_xlabel(parameter)
            ax.set_ylabel(ylabel)
            ax.grid(True, color="0.9")
        fig.axes[0].legend(frameon=False)
        if title:
            fig.suptitle(title)
        return _save(fig, out_png)
