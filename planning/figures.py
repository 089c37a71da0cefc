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
from planning.flowrule import at_least_vmax
from planning.registry import COLOURS_BY_LABEL

CMAP = "turbo"
OBSTACLE_COLOUR = "black"
STRONG_COLOUR = "magenta"
INFEASIBLE_COLOUR = "red"
PATH_SPREAD = 0.12
#: colours for a label the registry does not know (none of the registry's planners' colours)
SPARE_COLOURS = ("tab:brown", "tab:pink", "tab:olive", "tab:red")
#: the gap floor of the convergence figure's log axis (%): smaller gaps are drawn on it
GAP_FLOOR_PCT = 0.01
#: Layer slices drawn at most by `plot_gridmap` for a 3D map (evenly spread, first and last;
#: the title lists the layers shown when there are more).
MAX_LAYERS = 15
_STYLE = {"image.interpolation": "nearest"}


def planner_colours(names, colours: dict | None = None) -> dict:
    """A fixed colour per label: `colours` (default: the registry's, one per planner in every
    figure), and for an unknown label the next spare colour."""
    colours = COLOURS_BY_LABEL if colours is None else colours
    spare = iter(SPARE_COLOURS * (1 + len(list(names)) // len(SPARE_COLOURS)))
    return {name: colours.get(name) or next(spare) for name in names}


def _speed_norm(gridmap: GridMap) -> Normalize:
    top = 1.0
    if gridmap.has_flow:
        free = ~gridmap.obstacle
        if free.any():
            top = float(gridmap.speed[free].max()) or 1.0
    return Normalize(vmin=0.0, vmax=top)


def _hatch_cells(ax, cells: np.ndarray, linewidth: float) -> None:
    """Hatch the True cells of a 2D mask (strong current: speed ≥ vmax) on grid axes."""
    rects = [Rectangle((ia + 0.5, ib + 0.5), 1, 1) for ia, ib in np.argwhere(cells)]
    if rects:
        ax.add_collection(PatchCollection(rects, facecolor="none", edgecolor=STRONG_COLOUR,
                                          hatch="///", linewidth=linewidth))


def _layer(array: np.ndarray, layer: int | None) -> np.ndarray:
    return array if layer is None else array[:, :, layer]


def _draw_layer(ax, gridmap: GridMap, layer: int | None, norm: Normalize, vmax: float | None,
                arrows: bool = True):
    """One x-y slice: speed colours, obstacles, current arrows, strong-current cells."""
    nx, ny = gridmap.shape[:2]
    extent = (0.5, nx + 0.5, 0.5, ny + 0.5)
    obstacle = _layer(gridmap.obstacle, layer)
    image = None
    if gridmap.has_flow:
        speed = np.ma.masked_where(obstacle, _layer(gridmap.speed, layer))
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
        u = _layer(gridmap.u, layer)[::step, ::step]
        v = _layer(gridmap.v, layer)[::step, ::step]
        keep = ~obstacle[::step, ::step]
        gx, gy = np.meshgrid(np.arange(1, nx + 1)[::step], np.arange(1, ny + 1)[::step],
                             indexing="ij")
        top = max(float(np.hypot(u, v)[keep].max()) if keep.any() else 0.0, 1e-12)
        ax.quiver(gx[keep], gy[keep], u[keep], v[keep], angles="xy", scale_units="xy",
                  scale=top / (0.85 * step), width=0.003, color="black", pivot="middle")
    if gridmap.has_flow and vmax is not None:
        _hatch_cells(ax, at_least_vmax(_layer(gridmap.speed, layer), vmax) & ~obstacle, 0.8)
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
            ncols = min(len(layers), 5)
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
        if gridmap.ndim == 3:
            k = gridmap.shape[2]
            shown = (f"all {k} layers" if len(layers) == k else
                     f"layers {', '.join(str(i + 1) for i in layers)} of {k}")
            title = f"{title}: {shown}" if title else shown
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
               vmax: float | None = None, failed: dict | None = None,
               colours: dict | None = None) -> Path:
    """Planned paths on the map (Figs. 2, 4, 11, 14; Fig. 20 in 3D as a plan view and an x–z
    side view).

    `paths` maps a label to a path (cell numbers of Eq. 1, or (nodes, ndim) coordinates);
    `infeasible` maps a label to the indices of its infeasible segments (segment i joins node
    i to node i + 1), drawn as thick red dashes; `failed` maps a label to the paths of its
    failed trials (drawn thin and dashed in the planner's colour); `targets` are labelled
    P1..Pn; `colours` maps a label to its colour (default: the registry's, `planner_colours`).
    In 2D, coinciding paths are drawn a little apart, and the legend says so.
    """
    _check_vmax(vmax)
    coords = {name: _as_coords(gridmap, name, p) for name, p in paths.items()}
    bad = {name: _segments(infeasible, name, len(c)) for name, c in coords.items()}
    failed_coords = {name: [_as_coords(gridmap, name, p) for p in trials]
                     for name, trials in (failed or {}).items() if trials}
    palette = planner_colours(list(dict.fromkeys([*coords, *failed_coords])), colours)
    marks = []
    if start is not None:
        marks.append(("start", _point(gridmap, "start", start), "o", "lime"))
    if goal is not None:
        marks.append(("goal", _point(gridmap, "goal", goal), "*", "gold"))
    target_pts = [_point(gridmap, f"target P{i}", t) for i, t in enumerate(targets or (), 1)]
    with Style(_STYLE):
        if gridmap.ndim == 2:
            fig = _paths_2d(gridmap, coords, bad, marks, target_pts, vmax, failed_coords,
                            palette)
        else:
            fig = _paths_3d(gridmap, coords, bad, marks, target_pts, vmax, failed_coords,
                            palette)
        if title:
            fig.suptitle(title)
        return _save(fig, out_png)


def _failed_handle(name, trials, colour):
    return Line2D([], [], color=colour, linewidth=1.0, linestyle=(0, (3, 2)), alpha=0.7,
                  label=f"{name}: other failed trials ({len(trials)})")


def _paths_2d(gridmap, coords, bad, marks, target_pts, vmax, failed, palette) -> Figure:
    from matplotlib import patheffects

    nx, ny = gridmap.shape
    fig = _figure(8.6, max(3.5, 6.4 * ny / nx))
    ax = fig.add_subplot()
    image = _draw_layer(ax, gridmap, None, _speed_norm(gridmap), vmax, arrows=True)
    if image is not None:
        image.set_alpha(0.75)
        fig.colorbar(image, ax=ax, label="current speed (m/s)", shrink=0.6, location="bottom")
    handles = _map_legend(gridmap, vmax)
    for name, trials in failed.items():
        for c in trials:
            ax.plot(c[:, 0], c[:, 1], color=palette[name], linewidth=1.0, alpha=0.7,
                    linestyle=(0, (3, 2)), zorder=3)
        handles.append(_failed_handle(name, trials, palette[name]))
    stroke = [patheffects.withStroke(linewidth=4.0, foreground="white")]
    for i, (name, c) in enumerate(coords.items()):
        # coinciding paths stay visible: each is drawn PATH_SPREAD cells apart along (1, -1)
        c = c + (i - (len(coords) - 1) / 2) * PATH_SPREAD * np.array([1.0, -1.0])
        (line,) = ax.plot(c[:, 0], c[:, 1], color=palette[name], linewidth=2.0, marker=".",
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
    note = (f"best paths drawn {PATH_SPREAD:g} cell apart\nalong (1, −1) for legibility"
            if len(coords) > 1 else None)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
              title=note, title_fontsize=7, alignment="left")
    return fig


def _projection(ax, gridmap, axis: int, vmax):
    """Obstacles (and cells with speed ≥ vmax) seen along `axis`: black where every cell of
    the column is blocked, grey where some are; strong cells hatched where any cell is."""
    share = gridmap.obstacle.mean(axis=axis)
    na, nb = share.shape
    extent = (0.5, na + 0.5, 0.5, nb + 0.5)
    shade = np.where(share >= 1.0, 1.0, 0.45)
    ax.imshow(np.ma.masked_where(share == 0, shade).T, origin="lower", extent=extent,
              cmap="Greys", vmin=0.0, vmax=1.0, interpolation="nearest", aspect="equal")
    if gridmap.has_flow and vmax is not None:
        strong = at_least_vmax(gridmap.speed, vmax) & ~gridmap.obstacle
        _hatch_cells(ax, strong.any(axis=axis), 0.6)
    ax.set_xlim(0.5, na + 0.5)
    ax.set_ylim(0.5, nb + 0.5)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, nbins=8))
    ax.yaxis.set_major_locator(MaxNLocator(integer=True, nbins=8))


def _paths_3d(gridmap, coords, bad, marks, target_pts, vmax, failed, palette) -> Figure:
    """A plan view (x–y) above an x–z side view, obstacles projected along the hidden axis."""
    nx, ny, nz = gridmap.shape
    fig = _figure(8.6, 6.0 * ny / nx + 6.0 * max(nz, 4) / nx + 1.2)
    grid = fig.add_gridspec(2, 1, height_ratios=[ny, max(nz, 4)])
    views = ((fig.add_subplot(grid[0]), (0, 1), 2, "plan view (x–y), seen from above"),
             (fig.add_subplot(grid[1]), (0, 2), 1, "side view (x–z), seen along y"))
    shift = {name: (i - (len(coords) - 1) / 2) * PATH_SPREAD * np.array([1.0, -1.0])
             for i, name in enumerate(coords)}
    for ax, (a, b), hidden, heading in views:
        _projection(ax, gridmap, hidden, vmax)
        for name, trials in failed.items():
            for c in trials:
                ax.plot(c[:, a], c[:, b], color=palette[name], linewidth=1.0, alpha=0.7,
                        linestyle=(0, (3, 2)), zorder=3)
        for name, c in coords.items():
            # coinciding paths stay visible: each is drawn PATH_SPREAD cells apart
            xy = c[:, [a, b]] + shift[name]
            ax.plot(xy[:, 0], xy[:, 1], color=palette[name], linewidth=2.0, marker=".",
                    markersize=4, zorder=4)
            for s in bad[name]:
                ax.plot(xy[s:s + 2, 0], xy[s:s + 2, 1], color=INFEASIBLE_COLOUR,
                        linewidth=4.0, linestyle=(0, (2, 1)), zorder=5)
        for _, p, marker, colour in marks:
            ax.plot(p[a], p[b], marker=marker, markersize=12, color=colour,
                    markeredgecolor="black", linestyle="none", zorder=6)
        for i, p in enumerate(target_pts, 1):
            ax.plot(p[a], p[b], marker="s", markersize=8, color="white",
                    markeredgecolor="black", linestyle="none", zorder=6)
            ax.annotate(f"P{i}", (p[a], p[b]), xytext=(5, 5), textcoords="offset points",
                        fontweight="bold", zorder=7)
        ax.set_xlabel("x (cell)")
        ax.set_ylabel(("x", "y", "z")[b] + " (cell)")
        ax.set_title(heading, fontsize=8)
    handles = [Patch(facecolor="black", label="obstacle in every cell seen through"),
               Patch(facecolor="0.55", label="obstacle in some of them")]
    if gridmap.has_flow and vmax is not None:
        handles.append(Patch(facecolor="none", edgecolor=STRONG_COLOUR, hatch="///",
                             label=f"speed ≥ vmax = {vmax:g} m/s (at some depth)"))
    handles += [_failed_handle(name, trials, palette[name]) for name, trials in failed.items()]
    handles += [Line2D([], [], color=palette[name], linewidth=2.0, marker=".", label=name)
                for name in coords]
    if any(bad.values()):
        handles.append(Line2D([], [], color=INFEASIBLE_COLOUR, linewidth=4.0,
                              linestyle=(0, (2, 1)), label="infeasible segment"))
    handles += [Line2D([], [], marker=marker, markersize=10, color=colour,
                       markeredgecolor="black", linestyle="none", label=label)
                for label, _, marker, colour in marks]
    note = (f"best paths drawn {PATH_SPREAD:g} cell apart\nfor legibility"
            if len(coords) > 1 else None)
    fig.legend(handles=handles, loc="outside right upper", frameon=False, title=note,
               title_fontsize=7, alignment="left")
    return fig


def _history_table(name, trials) -> np.ndarray:
    rows = [np.asarray(t, dtype=float).ravel() for t in trials]
    rows = [r for r in rows if r.size]
    if not rows:
        raise UserError(f"figure: planner '{name}' has no iterations to plot")
    length = max(len(r) for r in rows)
    table = np.vstack([np.pad(r, (0, length - len(r)), mode="edge") for r in rows])
    table[~np.isfinite(table)] = np.nan
    return table


def plot_convergence(histories: dict, out_png, title: str | None = None,
                     ylabel: str = "best fitness E", reference: dict | None = None,
                     marked: dict | None = None, colours: dict | None = None) -> Path:
    """Best cost per iteration for each planner (Figs. 3, 5, 15): the mean over the trials as a
    line and the min–max band over the trials shaded. `histories` maps a planner to its
    trials, each a list of the best cost per iteration; a shorter trial (stopped early) keeps
    its last value; non-finite costs (no feasible path yet) are left out of the statistics.

    With `reference` ({planner: exact optimum E*}) the figure shows the endgame instead: the
    gap (E − E*)/E* in % on a log axis, gaps below GAP_FLOOR_PCT on the floor line ("the exact
    optimum"); `marked` ({planner: [bool per trial]}) draws the marked trials (infeasible or
    unflyable at the end) one by one, dotted, with a cross at their last iteration.
    """
    if not histories:
        raise UserError("figure: no convergence history to plot")
    series = {name: _history_table(name, trials) for name, trials in histories.items()}
    palette = planner_colours(list(series), colours)
    gap = reference is not None
    with Style(_STYLE):
        fig = _figure(6.8, 4.4)
        ax = fig.add_subplot()
        for name, table in series.items():
            colour = palette[name]
            if gap:
                if name not in reference:
                    continue
                ref = reference[name]
                table = np.maximum((table - ref) / ref * 100, GAP_FLOOR_PCT)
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
            flags = (marked or {}).get(name) or []
            rows = [row for row, flag in zip(table, flags, strict=False) if flag]
            for row in rows:
                ax.plot(it, row, color=colour, linewidth=0.8, linestyle=":")
                last = np.flatnonzero(np.isfinite(row))
                if last.size:
                    ax.plot(it[last[-1]], row[last[-1]], marker="x", color=colour,
                            markersize=7, markeredgewidth=1.6, linestyle="none")
            if rows:
                ax.plot([], [], color=colour, linewidth=0.8, linestyle=":", marker="x",
                        label=f"{name}: {len(rows)} of {len(table)} infeasible or unflyable")
        ax.set_xlabel("iteration")
        if gap:
            ax.set_yscale("log")
            ax.axhline(GAP_FLOOR_PCT, color="black", linewidth=1.2, linestyle="--",
                       label=f"exact optimum (gap ≤ {GAP_FLOOR_PCT:g}%)")
            ax.set_ylabel(ylabel if ylabel != "best fitness E" else
                          "gap of the best path's E to the exact min E (%)")
        else:
            ax.set_ylabel(ylabel)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, color="0.9", which="both" if gap else "major")
        ax.legend(loc="upper right", frameon=False, fontsize=7)
        if title:
            ax.set_title(title)
        return _save(fig, out_png)


def plot_sweep(parameter: str, values, series: dict, out_png, title: str | None = None) -> Path:
    """A parameter sweep: each planner's success rate and mean travel time against the swept
    value. `series` maps a planner to {"success_rate": [...], "travel_time_s": [...]}, one
    entry per value (None, or "unreachable" for a travel time, where there is none)."""
    values = np.asarray(values, dtype=float)
    palette = planner_colours(list(series))
    panels = (("success_rate", "success rate (%)", 100.0),
              ("travel_time_s", "mean travel time (s)", 1.0))
    with Style(_STYLE):
        fig = _figure(10.0, 4.0)
        for k, (metric, ylabel, scale) in enumerate(panels):
            ax = fig.add_subplot(1, 2, k + 1)
            for name, metrics in series.items():
                # None (not run) and "unreachable" (no finite travel time) are gaps
                y = np.array([v * scale if isinstance(v, (int, float)) else np.nan
                              for v in metrics[metric]], dtype=float)
                ax.plot(values, y, marker="o", color=palette[name], label=name)
            ax.set_xlabel(parameter)
            ax.set_ylabel(ylabel)
            ax.grid(True, color="0.9")
        fig.axes[0].legend(frameon=False)
        if title:
            fig.suptitle(title)
        return _save(fig, out_png)
