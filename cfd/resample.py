"""Resampling a flow field onto the planning grid (the grid map of the paper's Fig. 10, 13, 19).

Section 4.1.1: "n × n data points are uniformly selected within the region of the flow field.
Obstacle inflation is performed for the piers ... m × m data points near the bridge pier are
selected. The data from each point are assigned to the grid cells". Here:

- the window (x0, y0, x1, y1) [3D: (x0, y0, z0, x1, y1, z1)] is cut into n square cells
  along x; ny = round(n·(y1 − y0)/(x1 − x0)), so the grid covers y0 … y0 + ny·h
  (h = (x1 − x0)/n); in 3D into k layers of thickness (z1 − z0)/k (k defaults to cubic cells);
- a cell's current is the flow at its data point, the cell centre, interpolated linearly;
- a free cell that comes within `near` of a pier wall is sampled at m × m sub-points (the
  centres of an m × m subdivision of the cell, in 3D at the layer's mid-depth) plus its centre,
  and keeps the velocity of its STRONGEST sample (the largest speed), so the narrow speed-up
  beside a pier is not averaged away;
- obstacles are the cells whose square has a positive-area overlap with a pier disc inflated
  by `inflate` (distance from the disc centre to the cell rectangle < r + inflate; a mere
  tangent contact does not count, so a 2 m pier centred on a vertex of 1 m cells gives the 2×2
  square of Fig. 10), extruded through all layers in 3D; and the cells without flow data
  (outside the mesh, outside the cloud's points or in a hole between them, or where the data are
  NaN). Obstacle cells carry a zero current. Without any pier (none recorded in the flow, none
  given) a warning says the obstacles come from the data's holes only.

Interpolation: when the flow has its mesh (cell data from the builtin solver or OpenFOAM), the
cell values are averaged to the mesh points and the queries probed with VTK (``pyvista``
``sample``: linear inside each mesh cell, no data outside the mesh or inside a pier hole). A
point cloud (a user export: ParaView, Fluent, CFD-Post CSV, VTK points without cells) is
triangulated once with scipy's ``Delaunay``, restricted to the window plus a margin; the
triangulation spans the points' convex hull, so the simplices that bridge a hole of the data
(a pier, a concave bank) are dropped (`hole_simplices`: the longest edge over
HOLE_EDGE_FACTOR times the local point spacing), and what remains is probed the same way
(linear per triangle/tetrahedron, no data outside it). A hole is found when it is a few local
spacings wide (a pier resolved by its wall points is; a pier two spacings across is not);
thin triangles between a few consecutive wall points stay, so data reach a few centimetres
inside a finely meshed wall. All queries (cell centres and sub-points) go through one call.
Timings, and why not ``LinearNDInterpolator``: benchmarks/README.md; the hole rule's
measurements: benchmarks/cloud_holes.py.
"""

from __future__ import annotations

import logging
import math
import numbers

import numpy as np

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap

log = logging.getLogger(__name__)

#: Relative tolerance (of the cell size) under which a disc and a cell only touch.
CONTACT_TOL = 1e-9
#: A point cloud is triangulated in the window plus max(3 cells, 10 % of the window's width):
#: enough points beyond the edge cells that their hull does not cut the window.
CLOUD_MARGIN_CELLS, CLOUD_MARGIN_FRACTION = 3, 0.1
#: A Delaunay simplex of a point cloud whose longest edge exceeds this many times the largest
#: local spacing of its points (`local_spacing`) bridges a hole of the data (a pier, a concave
#: bank) and is dropped: the points inside get no data. Measured (benchmarks/cloud_holes.py,
#: benchmarks/README.md): the simplices of the builtin's meshes and of the URANS references'
#: wall-layer meshes (aspect ratio 25) read as clouds reach 1.7 (mesh points) and 4.3 (cell
#: centres), uniform random clouds 3.2, lattices of aspect ratio 100 1.0; those across a pier
#: 5-25, apart from thin triangles between a few wall points (from 1.75, a few cm deep).
HOLE_EDGE_FACTOR = 5.0
#: A window with more than this fraction of its cells without flow data (outside the data,
#: NaN) is refused: those cells would silently become obstacles. Any such cell is reported
#: on stderr (a warning with the count) below the limit.
MAX_NO_DATA_FRACTION = 0.25
#: `flow_to_gridmap` refuses a grid of more cells (n × ny × layers) than this (about 1 GB of
#: queries and arrays); pass a larger `max_cells` (the CLI's ``--max-cells``) to go past.
MAX_GRID_CELLS = 2_000_000


class FlowSampler:
    """Linear interpolation of a flow field's velocity at arbitrary points (NaN = no data).

    Built once per flow (and region) and reused for every query: a VTK probe of the mesh
    when `flow.mesh` is there, else a Delaunay triangulation of the points inside `bounds`
    (lo, hi arrays over the flow's dimensions) expanded by `margin`.
    """

    def __init__(self, flow, bounds=None, margin: float = 0.0):
        self.ndim = 3 if flow.ndim == 3 else 2
        mesh = flow.mesh
        if mesh is not None and mesh.n_cells == len(flow.velocity):
            self._init_mesh(flow, cell_data=True)
        elif mesh is not None and mesh.n_points == len(flow.velocity):
            self._init_mesh(flow, cell_data=False)
        else:
            self._init_cloud(flow, bounds, margin)

    def _init_mesh(self, flow, cell_data: bool):
        grid = flow.mesh.copy(deep=False)
        grid.clear_data()
        if cell_data:
            grid.cell_data["U"] = flow.velocity
            grid = grid.cell_data_to_point_data()
        else:
            grid.point_data["U"] = flow.velocity
        self._grid = grid
        zmin, zmax = grid.bounds[4], grid.bounds[5]
        self._z2d = 0.5 * (zmin + zmax)
        self._mode = "mesh"
        self.method = (f"pyvista probe of the mesh ({grid.n_cells} cells, "
                       f"{'cell data averaged to points' if cell_data else 'point data'}, linear)")

    def _init_cloud(self, flow, bounds, margin):
        import pyvista as pv
        from scipy.spatial import Delaunay, QhullError

        nd = self.ndim
        pts = flow.points[:, :nd]
        vel = flow.velocity
        if bounds is not None:
            lo = np.asarray(bounds[0], dtype=float) - margin
            hi = np.asarray(bounds[1], dtype=float) + margin
            keep = np.all((pts >= lo) & (pts <= hi), axis=1)
            pts, vel = pts[keep], vel[keep]
        simplices = np.zeros((0, nd + 1), dtype=np.int64)
        if len(pts) > nd:
            try:
                simplices = Delaunay(pts).simplices.astype(np.int64)
            except QhullError:
                log.info("flow points inside the window are degenerate; no triangulation")
        bridging = hole_simplices(pts, simplices)
        simplices = simplices[~bridging]
        self.n_dropped = int(bridging.sum())
        cell_type = pv.CellType.TRIANGLE if nd == 2 else pv.CellType.TETRA
        cells = np.column_stack([np.full(len(simplices), nd + 1), simplices]).ravel()
        xyz = np.zeros((len(pts), 3))
        xyz[:, :nd] = pts
        grid = pv.UnstructuredGrid(cells, np.full(len(simplices), cell_type, dtype=np.uint8),
                                   xyz)
        grid.point_data["U"] = vel
        self._grid = grid
        self._z2d = 0.0
        self._mode = "mesh" if len(simplices) else "empty"
        self.method = (f"scipy Delaunay triangulation of {len(pts)} points in the window "
                       f"({self.n_dropped} simplices bridging holes dropped: an edge over "
                       f"{HOLE_EDGE_FACTOR:g} × the local spacing), probed linearly with "
                       f"pyvista")

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Velocity (Q, 3) at `points` (Q, ndim) metres; rows of NaN where there is no data."""
        points = np.asarray(points, dtype=float)
        out = np.full((len(points), 3), np.nan)
        if len(points) == 0:
            return out
        if self._mode == "mesh":
            import pyvista as pv

            q = np.zeros((len(points), 3))
            q[:, : self.ndim] = points[:, : self.ndim]
            if self.ndim == 2:
                q[:, 2] = self._z2d
            probe = pv.PolyData(q).sample(self._grid)
            valid = np.asarray(probe.point_data["vtkValidPointMask"]).astype(bool)
            out[valid] = np.asarray(probe.point_data["U"])[valid]
        return out


def _median_by_point(ends: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Each point's median of the `values` listed against it in `ends` (inf if none)."""
    by_end = values[np.lexsort((values, ends))]             # by point, then by value
    count = np.bincount(ends, minlength=n)
    first = np.cumsum(count) - count
    median = np.full(n, np.inf)
    has = count > 0
    median[has] = 0.5 * (by_end[first[has] + (count[has] - 1) // 2]
                         + by_end[first[has] + count[has] // 2])
    return median


def local_spacing(points: np.ndarray, simplices: np.ndarray, factor: float = HOLE_EDGE_FACTOR):
    """The unique edges (a, b) of `simplices` (S, nd+1), their lengths, each simplex's edges as
    indices into them (S, C(nd+1, 2)), and each point's spacing (inf for a point in no simplex).

    A point's spacing is the median, over the point and its Delaunay neighbours, of their own
    spacings; a point's own spacing is the median length of its edges, leaving out those
    longer than `factor` times the median at their other end. Why each step:

    - a median, not the shortest edge: in a wall layer the short edges run across the layer
      (aspect ratios 10-100), the median runs along it;
    - leaving out the edges long for their other end: a point on a pier's wall can carry a
      fan of edges across the pier (the Delaunay triangulation of the hole), which would make
      its own median as long as they are;
    - the median over the neighbours: a point of a random cloud with a few close neighbours
      has a short median of its own, which would cut its longer edges off."""
    n, k = len(points), simplices.shape[1]
    ii, jj = np.triu_indices(k, 1)
    a, b = simplices[:, ii], simplices[:, jj]
    key = np.minimum(a, b) * np.int64(n) + np.maximum(a, b)
    edges, inverse = np.unique(key.ravel(), return_inverse=True)
    ea, eb = edges // n, edges % n
    length = np.linalg.norm(points[ea] - points[eb], axis=1)
    ends, lengths = np.concatenate([ea, eb]), np.concatenate([length, length])
    own = _median_by_point(ends, lengths, n)
    kept = np.tile(length <= factor * np.minimum(own[ea], own[eb]), 2)
    cut = _median_by_point(ends[kept], lengths[kept], n)
    own = np.where(np.isfinite(cut), cut, own)
    near = _median_by_point(np.concatenate([ends, np.arange(n)]),
                            np.concatenate([own[eb], own[ea], own]), n)
    return ea, eb, length, inverse.reshape(key.shape), near


def hole_simplices(points: np.ndarray, simplices: np.ndarray,
                   factor: float = HOLE_EDGE_FACTOR) -> np.ndarray:
    """Mask of the Delaunay `simplices` (S, nd+1) of `points` (N, nd) that bridge a hole of the
    cloud (a pier, a concave bank): their longest edge exceeds `factor` times the largest
    spacing (`local_spacing`) among their points (the largest: a simplex of a graded mesh
    spans fine and coarse points). In 3D the edges' horizontal (x, y) extents are measured:
    the piers are vertical columns, and a mesh's layers are often far thicker than its
    spacing beside a pier (the builtin's, 1 m, against 0.1 m on the wall), which would hide
    a 2 m pier."""
    if len(simplices) == 0:
        return np.zeros(0, dtype=bool)
    _, _, length, inverse, spacing = local_spacing(points[:, :2], simplices, factor)
    return length[inverse].max(axis=1) > factor * spacing[simplices].max(axis=1)


def _label(flow, file) -> str:
    return str(file or flow.metadata.get("file") or "flow field")


def _count(name: str, value, where: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and float(value).is_integer():
            value = int(value)
        else:
            raise UserError(f"{where}: {name} must be an integer, got {value!r}")
    if value < minimum:
        raise UserError(f"{where}: {name} must be at least {minimum}, got {value}")
    return int(value)


def pier_array(piers, flow, where: str) -> np.ndarray:
    """Piers as an (P, 3) array of x, y, d from tuples, dicts, Pier objects or the metadata."""
    if piers is None:
        piers = flow.metadata.get("piers") or []
    rows = []
    for i, p in enumerate(piers, start=1):
        try:
            if isinstance(p, dict):
                row = (p["x"], p["y"], p["d"])
            elif hasattr(p, "d"):
                row = (p.x, p.y, p.d)
            else:
                row = tuple(p)
            row = tuple(float(c) for c in row)
        except (KeyError, TypeError, ValueError):
            raise UserError(f"{where}: pier {i} is {p!r}; expected (x, y, d) in metres") from None
        if len(row) != 3 or not all(math.isfinite(c) for c in row):
            raise UserError(f"{where}: pier {i} is {p!r}; expected (x, y, d) in metres")
        if row[2] <= 0:
            raise UserError(f"{where}: pier {i} at ({row[0]:g}, {row[1]:g}) has diameter "
                            f"{row[2]:g} m; it must be positive")
        rows.append(row)
    return np.array(rows, dtype=float).reshape(-1, 3)


def _window(window, flow, k, where: str):
    """(lo, hi) arrays of the window, checked for shape, order and the flow's dimension."""
    lo, hi = _window_bounds(window, k, where)
    nd = len(lo)
    if nd == 3 and flow.ndim != 3:
        raise UserError(f"{where}: a 3D window (x0, y0, z0, x1, y1, z1) needs a 3D flow field; "
                        f"this one is 2D, give (x0, y0, x1, y1)")
    if nd == 2 and flow.ndim == 3:
        raise UserError(f"{where}: the flow field is 3D; give a 3D window "
                        f"(x0, y0, z0, x1, y1, z1)")
    return lo, hi


def _window_bounds(window, k, where: str):
    """(lo, hi) arrays of the window, checked for shape and order (and layers `k` only with a
    3D window)."""
    try:
        w = [float(c) for c in window]
    except (TypeError, ValueError):
        raise UserError(f"{where}: window {window!r} must be numbers (x0, y0, x1, y1) or "
                        f"(x0, y0, z0, x1, y1, z1) in metres") from None
    if len(w) not in (4, 6) or not all(math.isfinite(c) for c in w):
        raise UserError(f"{where}: window {window!r} must be 4 numbers (x0, y0, x1, y1) or 6 "
                        f"(x0, y0, z0, x1, y1, z1) in metres")
    nd = len(w) // 2
    lo, hi = np.array(w[:nd]), np.array(w[nd:])
    for a, name in enumerate("xyz"[:nd]):
        if not hi[a] > lo[a]:
            raise UserError(f"{where}: window {name}1 = {hi[a]:g} m must exceed {name}0 = "
                            f"{lo[a]:g} m (the window is empty or inverted)")
    if nd == 2 and k is not None:
        raise UserError(f"{where}: k (layers) = {k} applies to a 3D window only")
    return lo, hi


def _grid_counts(lo, hi, n: int, k: int | None, where: str, limit: int, remedy: str):
    """The grid of a window: cell size h, cells along y and, in 3D, the layers and their
    height (k default: cubic cells), and its number of cells; UserError (ending in
    `remedy`) above `limit` cells, before any array of the grid is made."""
    h = (hi[0] - lo[0]) / n
    ny = round(n * (hi[1] - lo[1]) / (hi[0] - lo[0]))
    if ny < 1:
        raise UserError(f"{where}: the window is {hi[1] - lo[1]:g} m high, under half a cell "
                        f"({h:g} m) for n = {n}; widen it in y or use more cells")
    if len(lo) == 3 and k is None:
        k = max(1, round(n * (hi[2] - lo[2]) / (hi[0] - lo[0])))
    cells = n * ny * (k if len(lo) == 3 else 1)
    if cells > limit:
        raise UserError(f"{where}: a {n} × {ny}{f' × {k}' if len(lo) == 3 else ''} grid is "
                        f"{cells:.3g} cells (limit {limit:.3g}, ~{cells * 500 / 1e9:.2g} GB): "
                        f"{remedy}")
    dz = (hi[2] - lo[2]) / k if len(lo) == 3 else None
    return h, ny, k, dz, cells


def _pier_footprint(lo, h: float, n: int, ny: int, pier: np.ndarray, inflate: float):
    """The cell centres (n, ny), each pier's distance to each cell square (P, n, ny), the
    piers' radii and the pier cells: a positive-area overlap of the cell square with a pier
    disc inflated by `inflate`."""
    xc = lo[0] + (np.arange(n) + 0.5) * h
    yc = lo[1] + (np.arange(ny) + 0.5) * h
    cx, cy = np.meshgrid(xc, yc, indexing="ij")
    dist = _rect_distance(cx[None], cy[None], h / 2, pier[:, 0, None, None],
                          pier[:, 1, None, None])
    radius = pier[:, 2] / 2
    tol = CONTACT_TOL * h
    return cx, cy, dist, radius, np.any(dist < (radius + inflate)[:, None, None] - tol, axis=0)


def pier_cells(window, n: int, piers, inflate: float = 0.0, k: int | None = None,
               where: str = "gridmap") -> np.ndarray:
    """The cells `flow_to_gridmap` makes obstacles of the piers alone, on the same grid and
    by the same overlap rule, without a flow field: a bool (n, ny) or (n, ny, k) array (the
    cells without flow data, its other obstacles, need the field)."""
    n = _count("n (cells along x)", n, where)
    if k is not None:
        k = _count("k (layers)", k, where)
    lo, hi = _window_bounds(window, k, where)
    inflate, _ = _distances(inflate, None, where)
    h, ny, k, _, _ = _grid_counts(lo, hi, n, k, where, MAX_GRID_CELLS,
                                  "use a smaller n (or k), or a smaller window")
    pier = pier_array([] if piers is None else piers, None, where)
    *_, foot = _pier_footprint(lo, h, n, ny, pier, inflate)
    return _columns(foot, k) if len(lo) == 3 else foot


def _columns(foot: np.ndarray, k: int) -> np.ndarray:
    """A footprint (n, ny) as the full-height columns of k layers (n, ny, k)."""
    return np.repeat(foot[:, :, None], k, axis=2)


def field_extent(flow) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) corners (x, y, z) of the flow's data: the mesh bounds, else the finite points."""
    if flow.mesh is not None:
        b = np.asarray(flow.mesh.bounds, dtype=float)
        return b[0::2], b[1::2]
    finite = np.all(np.isfinite(flow.velocity), axis=1)
    pts = flow.points[finite] if finite.any() else flow.points
    return pts.min(axis=0), pts.max(axis=0)


def _uncovered(lo, hi, elo, ehi) -> list[str]:
    """Phrases naming each side of the window that lies outside the field's extent."""
    out = []
    for a, name in enumerate("xyz"[: len(lo)]):
        span = f"({name} {elo[a]:g}..{ehi[a]:g} m)"
        if lo[a] < elo[a] - 1e-9:
            out.append(f"window {name}0 = {lo[a]:g} m lies before the field's extent {span} "
                       f"by {elo[a] - lo[a]:g} m")
        if hi[a] > ehi[a] + 1e-9:
            out.append(f"window {name}1 = {hi[a]:g} m lies beyond the field's extent {span} "
                       f"by {hi[a] - ehi[a]:g} m")
    return out


def _rect_distance(cx, cy, half, px, py):
    """Distance from points (px, py) to axis-aligned squares centred (cx, cy), half-side half."""
    dx = np.maximum(np.abs(px - cx) - half, 0.0)
    dy = np.maximum(np.abs(py - cy) - half, 0.0)
    return np.hypot(dx, dy)


def _distances(inflate, near, where: str) -> tuple[float, float | None]:
    """`inflate` and `near` (None: the default) as non-negative distances in metres."""
    try:
        inflate = float(inflate)
    except (TypeError, ValueError):
        raise UserError(f"{where}: inflate must be a distance in metres, got {inflate!r}") from None
    if not (math.isfinite(inflate) and inflate >= 0):
        raise UserError(f"{where}: inflate must be a non-negative distance, got {inflate!r} m")
    if near is not None:
        try:
            near = float(near)
        except (TypeError, ValueError):
            raise UserError(f"{where}: near must be a distance in metres, got {near!r}") from None
        if not near >= 0:
            raise UserError(f"{where}: near must be a non-negative distance, got {near!r} m")
    return inflate, near


def _check_samples(where: str, cells: int, refined: int, m: int, limit: int) -> None:
    """UserError when the cells and the m × m sub-points of the `refined` ones exceed `limit`
    (before the sub-points' arrays are made: m = 10⁵ asked for 75 GB)."""
    samples = cells + refined * m * m
    if samples > limit:
        raise UserError(f"{where}: {cells:.3g} cells with {m}×{m} sub-points in {refined} near "
                        f"the piers are {samples:.3g} samples (limit {limit:.3g}): use a "
                        f"smaller m or n, or raise the limit (--max-cells)")


def flow_to_gridmap(flow, window, n: int, m: int = 1, piers=None, inflate: float = 0.0,
                    near: float | None = None, k: int | None = None, file=None,
                    max_cells: int | None = None) -> GridMap:
    """Resample `flow` (a `cfd.artifact.FlowField`) onto an n × ny (× k) grid map (Fig. 10).

    `piers`: (x, y, d) triples (default: ``flow.metadata["piers"]``); `inflate`: metres added
    to each pier radius before the obstacle test; `near`: distance from a pier wall within
    which free cells take the strongest of m × m sub-samples (default: one pier diameter);
    `k`: number of layers of a 3D window (default: cubic cells). See the module docstring for
    the rules. Raises UserError on a bad window, counts, a grid (its cells, or its cells plus
    sub-points) above `max_cells` (default MAX_GRID_CELLS, checked before any large array is
    made) or a window mostly without data.
    """
    where = _label(flow, file)
    if len(flow.points) == 0:
        raise UserError(f"{where}: the flow field has no data points")
    n = _count("n (cells along x)", n, where)
    m = _count("m (sub-points per cell side)", m, where)
    if k is not None:
        k = _count("k (layers)", k, where)
    lo, hi = _window(window, flow, k, where)
    nd = len(lo)
    inflate, near = _distances(inflate, near, where)
    pier = pier_array(piers, flow, where)

    limit = MAX_GRID_CELLS if max_cells is None else max_cells
    h, ny, k, dz, cells = _grid_counts(lo, hi, n, k, where, limit,
                                       "use a smaller n, or raise the limit (--max-cells)")
    grid_hi = lo + np.array([n * h, ny * h] + ([k * dz] if nd == 3 else []))

    elo, ehi = field_extent(flow)
    elo, ehi = elo[:nd], ehi[:nd]
    for a, name in enumerate("xyz"[:nd]):
        if grid_hi[a] <= elo[a] or lo[a] >= ehi[a]:
            raise UserError(f"{where}: the window ({name} {lo[a]:g}..{grid_hi[a]:g} m) lies "
                            f"outside the field's extent ({name} {elo[a]:g}..{ehi[a]:g} m): "
                            + "; ".join(_uncovered(lo, grid_hi, elo, ehi)))

    # Obstacles: positive-area overlap of each cell square with an inflated pier disc.
    cx, cy, dist, radius, pier_foot = _pier_footprint(lo, h, n, ny, pier, inflate)
    zc = lo[2] + (np.arange(k) + 0.5) * dz if nd == 3 else np.zeros(1)
    layers = len(zc)
    near_by = radius if near is None else np.full(len(pier), near)
    near_foot = np.zeros_like(pier_foot) if m == 1 else (
        np.any(dist <= (radius + near_by)[:, None, None], axis=0) & ~pier_foot)

    _check_samples(where, cells, layers * int(near_foot.sum()), m, limit)

    # Query points: every cell centre, then the sub-points of the refined cells, one call.
    def with_z(xy: np.ndarray) -> np.ndarray:
        if nd == 2:
            return xy
        rep = np.repeat(xy[None], layers, axis=0)                       # (k, q, 2)
        z = np.broadcast_to(zc[:, None, None], (*rep.shape[:2], 1))
        return np.concatenate([rep, z], axis=2).reshape(-1, 3)

    centres = np.column_stack([cx.ravel(), cy.ravel()])
    offs = (np.arange(m) + 0.5) / m - 0.5
    ox, oy = np.meshgrid(offs * h, offs * h, indexing="ij")
    refined = np.flatnonzero(near_foot.ravel())
    subs = (centres[refined, None, :] + np.column_stack([ox.ravel(), oy.ravel()])[None])
    subs = subs.reshape(-1, 2)
    queries = np.vstack([with_z(centres), with_z(subs)])

    margin = max(CLOUD_MARGIN_CELLS * h, CLOUD_MARGIN_FRACTION * (hi[0] - lo[0]))
    sampler = FlowSampler(flow, bounds=(lo, grid_hi), margin=margin)
    values = sampler(queries)
    n_foot = n * ny
    vel = values[: layers * n_foot].reshape(layers, n_foot, 3)
    if len(refined):
        sub_vals = values[layers * n_foot:].reshape(layers, len(refined), m * m, 3)
        cand = np.concatenate([vel[:, refined, None, :], sub_vals], axis=2)
        speed = np.linalg.norm(cand, axis=-1)
        speed = np.where(np.isfinite(speed), speed, -np.inf)
        best = np.argmax(speed, axis=2)
        vel[:, refined] = np.take_along_axis(cand, best[..., None, None], axis=2)[:, :, 0]

    # Back to the GridMap layout [x, y(, z)].
    vel = vel.reshape(layers, n, ny, 3)
    vel = np.moveaxis(vel, 0, 2) if nd == 3 else vel[0]
    no_data = ~np.all(np.isfinite(vel), axis=-1)
    pier_mask = _columns(pier_foot, layers) if nd == 3 else pier_foot
    no_data &= ~pier_mask
    obstacle = pier_mask | no_data
    vel = np.where(obstacle[..., None], 0.0, vel)
    n_cells = obstacle.size
    n_no_data = int(no_data.sum())
    sides = _uncovered(lo, grid_hi, elo, ehi)
    why = "; ".join(sides) if sides else ("they lie outside the data's mesh or points, or in "
                                          "a hole of a point cloud such as a pier")
    if n_no_data > MAX_NO_DATA_FRACTION * n_cells:
        raise UserError(f"{where}: {n_no_data} of {n_cells} cells of the window have no flow "
                        f"data (more than {MAX_NO_DATA_FRACTION:.0%}): {why}")
    if len(pier) == 0:          # after every refusal: a mistake stays one line on stderr
        log.warning("%s: no piers given (none recorded in the file, none in the config's "
                    "flow.piers or on the command line's --pier): the obstacles are the "
                    "cells without flow data only (the holes of the data)", where)
    if n_no_data:
        log.warning("%s: %d of %d cells of the window have no flow data and become "
                    "obstacles (%s)", where, n_no_data, n_cells, why)

    source_file = file if file is not None else flow.metadata.get("file")
    provenance = {
        "source": "flow field",
        "flow_source": str(flow.metadata.get("source", "unknown")),
        "file": None if source_file is None else str(source_file),
        "window": [float(c) for c in list(lo) + list(hi)],
        "extent": [float(c) for c in list(lo) + list(grid_hi)],
        "ndim": nd, "n": n, "shape": list(obstacle.shape), "cell_size": float(h),
        "m": m, "inflate": inflate, "near": near,
        "near_rule": "one pier diameter" if near is None else "given",
        "piers": pier.tolist(),
        "n_pier_cells": int(pier_mask.sum()), "n_no_data_cells": n_no_data,
        "n_refined_cells": int(len(refined) * layers),
        "sampling": "cell centre; within `near` of a pier wall the strongest of the centre "
                    "and m×m sub-points",
        "interpolation": sampler.method,
    }
    if nd == 3:
        provenance["layer_thickness"] = float(dz)
        provenance["z_centres"] = zc.tolist()
        if not math.isclose(dz, h, rel_tol=1e-9):
            log.info("3D grid map: layers are %.4g m thick, cells %.4g m wide", dz, h)
    log.info("grid map %s from %s: %d pier cells, %d cells without data, %d refined",
             "×".join(map(str, obstacle.shape)), where, provenance["n_pier_cells"], n_no_data,
             provenance["n_refined_cells"])
    u, v = vel[..., 0], vel[..., 1]
    w = vel[..., 2] if nd == 3 else None
    return GridMap(obstacle=obstacle, cell_size=h, origin=tuple(float(c) for c in lo),
                   u=u, v=v, w=w, provenance=provenance)
