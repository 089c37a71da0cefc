"""gmsh meshes of the pier domain (the paper's Fig. 7/8 in 2D, Fig. 16/17 in 3D).

`build_geometry` puts the fluid surface (channel rectangle minus the pier discs, OCC kernel),
the wall-refinement size fields and the named physical groups into the *current* gmsh model;
it neither meshes nor writes, so the OpenFOAM backend can extrude it for its own case. Which
boundary a curve or surface lies on, and the extrusion, come from `cfd.boundaries`.
`mesh_domain` owns a whole gmsh session: geometry, optional extrusion, meshing, and the
``.msh`` / ``.vtu`` files (both written atomically).

Physical groups. 2D: curves ``inlet`` (x = 0), ``outlet`` (x = length), ``sides`` (y = 0 and
y = width), ``piers`` (all pier walls); surface ``fluid``. Extruded (3D domain, or a 2D domain
with ``thickness``): the same names on the extruded surfaces, ``bottom``/``top`` (3D) or
``back``/``front`` (one-cell-thick 2D slab, z = 0 / z = thickness), volume ``fluid``.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cfd.boundaries import add_physical_groups, classify_entities, extrude
from cfd.geometry import Domain
from pierpath.ground.errors import UserError
from pierpath.ground.files import atomic_path

log = logging.getLogger(__name__)

#: Default wall refinement, as multiples of each pier's diameter D.
NEAR_SIZE_PER_D = 1.0 / 20.0
NEAR_RADIUS_PER_D = 3.0
#: Coarsest element size allowed on a pier wall, as a fraction of D.
MAX_WALL_SIZE_PER_D = 0.25
#: `mesh_domain` splits (see there) a plane mesh expected to have more cells than this,
#: and splits it twice above SPLIT_TWICE_ABOVE (where the walls stay fine enough).
SPLIT_ABOVE = 50_000
SPLIT_TWICE_ABOVE = 200_000
#: Default number of layers of a 3D extrusion.
DEFAULT_LAYERS = 10
#: Area of an equilateral triangle of unit edge (√3/4): cells ≈ area / (0.433·size²).
TRIANGLE_AREA_FACTOR = 0.433
#: Fewest points at which a Distance field samples the pier walls (more for fine wall sizes).
MIN_WALL_SAMPLES = 100
#: `mesh_domain` and `build_geometry` refuse a mesh estimated (`estimate_cells`) above this
#: many cells (about 1 GB and minutes of gmsh); pass a larger `max_cells` (the CLI's
#: ``--max-cells``) to go past.
MAX_CELLS = 2_000_000
#: Largest domain side (and mesh size) taken, metres: beyond it OpenCASCADE's tolerances fail.
MAX_EXTENT = 1e7
#: File formats `mesh_domain` writes (gmsh chooses by suffix).
MSH_SUFFIX = ".msh"
#: gmsh's 2D algorithm 5, "Delaunay": robust and fast with a background size field.
PLANE_ALGORITHM = 5

_GMSH_TYPES = {2: ("triangle", 3), 3: ("quad", 4), 6: ("wedge", 6), 5: ("hexahedron", 8)}


@dataclass
class MeshInfo:
    """What `mesh_domain` produced: counts, in-plane cell sizes (longest edge, m), files."""

    n_cells: int
    n_nodes: int
    min_size: float
    max_size: float
    ndim: int
    msh_path: str | None
    vtu_path: str | None
    seconds: float
    mesh: object = field(default=None, repr=False)  # meshio.Mesh of the top-dimension cells


def _per_pier(value, n: int, name: str) -> list:
    values = list(value) if isinstance(value, (list, tuple)) else [value] * n
    if len(values) != n:
        raise UserError(f"mesh: {name} has {len(values)} values for {n} piers")
    for v in values:
        if v is not None and not float(v) > 0:
            raise UserError(f"mesh: {name} must be positive, got {v}")
    return values


def estimate_cells(domain: Domain, mesh_size: float, per_pier, layers: int = 1) -> float:
    """Cells gmsh will make: the plane's area over a triangle of `mesh_size`, plus each pier's
    refinement ring (size growing linearly from near_size at the wall to mesh_size at
    near_radius), times the extrusion layers. Within about 30 % of gmsh's count."""
    h = float(mesh_size)
    cells = domain.length * domain.width / (TRIANGLE_AREA_FACTOR * h * h)
    for p, (ns, nr) in zip(domain.piers, per_pier, strict=True):
        rho = np.linspace(p.r, p.r + nr, 200)
        size = np.minimum(min(ns, h) + (h - min(ns, h)) * (rho - p.r) / nr, h)
        ring = 2 * np.pi * rho * (1 / (TRIANGLE_AREA_FACTOR * size ** 2) -
                                  1 / (TRIANGLE_AREA_FACTOR * h * h))
        cells += float(np.sum((ring[1:] + ring[:-1]) / 2 * np.diff(rho)))
    return cells * layers


def _check_count(domain: Domain, mesh_size, per_pier, layers: int, max_cells) -> None:
    limit = MAX_CELLS if max_cells is None else max_cells
    cells = estimate_cells(domain, mesh_size, per_pier, layers)
    if cells > limit:
        raise UserError(f"mesh: about {cells:.3g} cells for a {domain.length:g} × "
                        f"{domain.width:g} m domain at mesh size {float(mesh_size):g} m (limit "
                        f"{limit:.3g}, ~{cells * 600 / 1e9:.2g} GB): use a coarser mesh size "
                        f"or a smaller domain, or raise the limit (--max-cells)")


def _check_sizes(domain: Domain, mesh_size, near_size, near_radius) -> list[tuple[float, float]]:
    """Validate the sizes; return (near_size, near_radius) per pier.

    `near_size` and `near_radius` are one value for all piers or one per pier (None: default).
    """
    domain.validate()
    try:
        ok = mesh_size is not None and float(mesh_size) > 0 and math.isfinite(float(mesh_size))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise UserError(f"mesh: mesh_size must be positive and finite, got {mesh_size}")
    sides = [domain.length, domain.width] + ([domain.height] if domain.height else [])
    if max([*sides, float(mesh_size)]) > MAX_EXTENT:
        raise UserError(f"mesh: a domain of {' × '.join(f'{v:g}' for v in sides)} m (mesh size "
                        f"{float(mesh_size):g} m) exceeds {MAX_EXTENT:g} m; give metres")
    n = len(domain.piers)
    out = []
    sizes = _per_pier(near_size, n, "near_size")
    radii = _per_pier(near_radius, n, "near_radius")
    for i, (p, ns, nr) in enumerate(zip(domain.piers, sizes, radii, strict=True), start=1):
        ns = p.d * NEAR_SIZE_PER_D if ns is None else float(ns)
        nr = p.d * NEAR_RADIUS_PER_D if nr is None else float(nr)
        wall = min(ns, float(mesh_size))
        if wall > MAX_WALL_SIZE_PER_D * p.d:
            which = "near_size" if ns <= float(mesh_size) else "mesh_size"
            raise UserError(f"mesh: {which} {wall:g} m is too coarse to resolve pier {i} at "
                            f"({p.x:g}, {p.y:g}) with D = {p.d:g} m (at most D/4 = "
                            f"{MAX_WALL_SIZE_PER_D * p.d:g} m on the wall)")
        out.append((ns, nr))
    return out


def build_geometry(domain: Domain, mesh_size: float, near_size: float | None = None,
                   near_radius: float | None = None, max_cells: float | None = None) -> dict:
    """Build the 2D fluid surface, size fields and physical groups in the current gmsh model.

    Needs an initialized gmsh session with a current model; generates and writes nothing.
    The element size is `near_size` on the pier walls (default D/20 per pier), growing
    linearly to `mesh_size` at `near_radius` from the wall (default 3D). Returns
    ``{"surface": tag, "inlet": [...], "outlet": [...], "sides": [...], "piers": [...],
    "fields": [...], "groups": {name: physical tag}}``.
    """
    import gmsh

    per_pier = _check_sizes(domain, mesh_size, near_size, near_radius)
    if max_cells is not False:
        _check_count(domain, mesh_size, per_pier, 1, max_cells)
    occ = gmsh.model.occ
    try:
        rect = occ.addRectangle(0.0, 0.0, 0.0, domain.length, domain.width)
        discs = [(2, occ.addDisk(p.x, p.y, 0.0, p.r, p.r)) for p in domain.piers]
        out, _ = occ.cut([(2, rect)], discs)
        occ.synchronize()
    except Exception as exc:  # noqa: BLE001 - OpenCASCADE raises a bare Exception
        raise UserError(f"mesh: OpenCASCADE cannot build the {domain.length:g} × "
                        f"{domain.width:g} m domain with its piers "
                        f"({' '.join(str(exc).split())[:100]})") from None
    surfaces = [t for d, t in out if d == 2]
    if len(surfaces) != 1:
        raise UserError(f"mesh: the fluid region splits into {len(surfaces)} parts; "
                        f"check the pier positions")
    surface = surfaces[0]
    curves = [t for _, t in gmsh.model.getBoundary([(2, surface)], oriented=False)]
    groups = classify_entities(1, curves, domain)

    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("General.NumThreads", 1)
    fields = []
    field_api = gmsh.model.mesh.field
    by_size: dict[tuple[float, float], list[int]] = {}
    for p, (ns, nr) in zip(domain.piers, per_pier, strict=True):
        by_size.setdefault((min(ns, float(mesh_size)), nr), []).extend(
            t for t in groups["piers"] if _near_pier(gmsh.model.getBoundingBox(1, t), p))
    for (ns, nr), pier_curves in by_size.items():
        dist = field_api.add("Distance")
        field_api.setNumbers(dist, "CurvesList", pier_curves)
        d_max = max(p.d for p in domain.piers)
        field_api.setNumber(dist, "Sampling", max(MIN_WALL_SAMPLES, int(2 * math.pi * d_max / ns)))
        thr = field_api.add("Threshold")
        field_api.setNumber(thr, "InField", dist)
        field_api.setNumber(thr, "SizeMin", ns)
        field_api.setNumber(thr, "SizeMax", float(mesh_size))
        field_api.setNumber(thr, "DistMin", 0.0)
        field_api.setNumber(thr, "DistMax", nr)
        fields += [dist, thr]
    if len(fields) > 2:
        fmin = field_api.add("Min")
        field_api.setNumbers(fmin, "FieldsList", fields[1::2])
        fields.append(fmin)
    field_api.setAsBackgroundMesh(fields[-1])
    gmsh.option.setNumber("Mesh.Algorithm", PLANE_ALGORITHM)

    phys = {}
    for name in ("inlet", "outlet", "sides", "piers"):
        phys[name] = gmsh.model.addPhysicalGroup(1, groups[name], name=name)
    phys["fluid"] = gmsh.model.addPhysicalGroup(2, [surface], name="fluid")
    return {"surface": surface, **groups, "fields": fields, "groups": phys}


def _near_pier(bbox, pier) -> bool:
    x0, y0, _, x1, y1, _ = bbox
    tol = 1e-6 * pier.d + 1e-9
    return (x0 >= pier.x - pier.r - tol and x1 <= pier.x + pier.r + tol
            and y0 >= pier.y - pier.r - tol and y1 <= pier.y + pier.r + tol)


def _extrude(domain: Domain, surface: int, height: float, layers: int, slab: bool) -> None:
    """Extrude the fluid surface by `height` in `layers` recombined layers; regroup."""
    volumes, groups = extrude(domain, [surface], height, layers)
    if slab:
        groups["back"] = groups.pop("bottom")
        groups["front"] = groups.pop("top")
    add_physical_groups(groups, volumes)


def _split_in_four(domain: Domain, pier_curves) -> None:
    """Split every triangle and boundary line of the current 2D gmsh mesh at its edge
    midpoints (4 and 2 children) in numpy and put the mesh back into gmsh; a new node on a
    pier wall moves radially onto the circle. What ``gmsh.model.mesh.refine`` does for a
    plane triangle mesh, in a fraction of its time (benchmarks/README.md)."""
    import gmsh

    api = gmsh.model.mesh
    surfaces = [t for _, t in gmsh.model.getEntities(2)]
    if len(surfaces) != 1:
        raise UserError(f"mesh: cannot split a mesh of {len(surfaces)} surfaces")
    tags, coords, _ = api.getNodes(returnParametricCoord=False)
    n = int(tags.max()) + 1
    xyz = np.zeros((n, 3))
    xyz[tags] = coords.reshape(-1, 3)
    nodes = {e: api.getNodes(*e, returnParametricCoord=False)[0]
             for e in gmsh.model.getEntities()}
    lines = {c: api.getElementsByType(1, c)[1].reshape(-1, 2).astype(np.int64)
             for _, c in gmsh.model.getEntities(1)}
    tri = api.getElementsByType(2, surfaces[0])[1].reshape(-1, 3).astype(np.int64)
    # one new node per triangle edge (every boundary line is one), numbered after the old
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    key = np.unique(np.concatenate([np.minimum(a, b) * n + np.maximum(a, b),
                                    np.minimum(b, c) * n + np.maximum(b, c),
                                    np.minimum(c, a) * n + np.maximum(c, a)]))
    mid = 0.5 * (xyz[key // n] + xyz[key % n])
    mid_tag = n + np.arange(len(key))

    def mids(p, q):
        return np.searchsorted(key, np.minimum(p, q) * n + np.maximum(p, q))

    curve_of = np.zeros(len(key), dtype=np.int64)          # 0: inside the surface
    walls = set(pier_curves)
    centres = np.array([[p.x, p.y, p.r] for p in domain.piers])
    for cv, ln in lines.items():
        k = mids(ln[:, 0], ln[:, 1])
        curve_of[k] = cv
        if cv in walls:
            dx = mid[k, None, 0] - centres[None, :, 0]
            dy = mid[k, None, 1] - centres[None, :, 1]
            r = np.hypot(dx, dy)
            near = np.argmin(np.abs(r - centres[None, :, 2]), axis=1)
            rows = np.arange(len(k))
            scale = centres[near, 2] / r[rows, near]
            mid[k, 0] = centres[near, 0] + dx[rows, near] * scale
            mid[k, 1] = centres[near, 1] + dy[rows, near] * scale
    api.clear()
    for (d, t), old in nodes.items():
        new = (np.flatnonzero(curve_of == t) if d == 1 else
               np.flatnonzero(curve_of == 0) if d == 2 else np.zeros(0, dtype=np.int64))
        api.addNodes(d, t, np.concatenate([old, mid_tag[new]]),
                     np.concatenate([xyz[old], mid[new]]).ravel())
    etag = 1
    for d, t in gmsh.model.getEntities(0):
        api.addElementsByType(t, 15, [etag], nodes[(d, t)][:1])
        etag += 1
    for cv, ln in lines.items():
        m = mid_tag[mids(ln[:, 0], ln[:, 1])]
        api.addElementsByType(cv, 1, np.arange(etag, etag + 2 * len(ln)),
                              np.column_stack([ln[:, 0], m, m, ln[:, 1]]).ravel())
        etag += 2 * len(ln)
    ab, bc, ca = mid_tag[mids(a, b)], mid_tag[mids(b, c)], mid_tag[mids(c, a)]
    conn = np.column_stack([a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca]).ravel()
    api.addElementsByType(surfaces[0], 2, np.arange(etag, etag + 4 * len(tri)), conn)


def _collect(dim: int):
    """The current gmsh mesh as a meshio.Mesh of its `dim`-dimensional cells."""
    import gmsh
    import meshio

    tags, coords, _ = gmsh.model.mesh.getNodes(returnParametricCoord=False)
    order = np.argsort(tags)
    tags = tags[order]
    points = coords.reshape(-1, 3)[order]
    index = np.zeros(int(tags[-1]) + 1, dtype=np.int64)   # node tag -> row of `points`
    index[tags] = np.arange(len(tags))
    etypes, _, enodes = gmsh.model.mesh.getElements(dim)
    cells = []
    for et, nodes in sorted(zip(etypes, enodes, strict=True), key=lambda t: int(t[0])):
        name, nn = _GMSH_TYPES[int(et)]
        cells.append((name, index[nodes].reshape(-1, nn)))
    is_used = np.zeros(len(points), dtype=bool)
    for _, c in cells:
        is_used[c.ravel()] = True
    used = np.flatnonzero(is_used)
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    cells = [(n, remap[c]) for n, c in cells]
    return meshio.Mesh(points[used], cells)


def cell_sizes(mesh) -> np.ndarray:
    """Longest in-plane edge of every cell of a meshio mesh (triangles, quads, wedges, hexes)."""
    out = []
    for block in mesh.cells:
        conn = block.data
        base = conn[:, :3] if block.type in ("triangle", "wedge") else conn[:, :4]
        p = mesh.points[base][:, :, :2]
        e = np.linalg.norm(p - np.roll(p, -1, axis=1), axis=2)
        out.append(e.max(axis=1))
    return np.concatenate(out)


def _split_levels(domain: Domain, mesh_size, per_pier, extruded: bool, split) -> int:
    """How many times `mesh_domain` splits (see there): `split` itself unless None."""
    if split is not None:
        return int(split)
    walls = [min(ns, float(mesh_size)) / p.d
             for p, (ns, _) in zip(domain.piers, per_pier, strict=True)]
    cells = domain.length * domain.width / (TRIANGLE_AREA_FACTOR * float(mesh_size) ** 2)
    levels = 0
    for k, above in ((1, SPLIT_ABOVE), (2, SPLIT_TWICE_ABOVE)):
        if not extruded and max(walls) * 2 ** k <= MAX_WALL_SIZE_PER_D and cells > above:
            levels = k
    return levels


def mesh_domain(domain: Domain, mesh_size: float, near_size: float | None = None,
                near_radius: float | None = None, msh_path=None, vtu_path=None,
                layers: int | None = None, msh_version: float = 4.1, recombine: bool = False,
                thickness: float | None = None, split: bool | int | None = None,
                max_cells: float | None = None) -> MeshInfo:
    """Mesh `domain` with gmsh; write `msh_path` (format `msh_version`: 4.1 binary, 2.2
    ASCII) and `vtu_path`.

    2D domain: triangles (quads with `recombine`). A 2D domain with `thickness` gives the
    one-cell-thick slab OpenFOAM wants (`layers` layers, default 1, groups back/front).
    3D domain (``domain.height``): the plane mesh extruded to the height in `layers` layers
    (default 10) of prisms, groups bottom/top. Returns a MeshInfo (its `mesh` is the
    meshio.Mesh of the cells, for in-memory use).

    `split`: generate at twice the sizes and split every element in four (`_split_in_four`,
    new wall nodes on the true circle; ``gmsh.model.mesh.refine`` for quads); an integer k
    splits k times from 2^k times the sizes. Same size distribution, several times faster
    for big meshes; default (None) splits a non-extruded mesh expected to exceed SPLIT_ABOVE
    cells once, above SPLIT_TWICE_ABOVE twice if the coarse wall size stays within
    MAX_WALL_SIZE_PER_D. `max_cells`: the refusal limit (default MAX_CELLS) on the
    estimated count, checked before gmsh starts. `msh_path` must end in ``.msh``.
    """
    import gmsh

    t0 = time.perf_counter()
    per_pier = _check_sizes(domain, mesh_size, near_size, near_radius)
    if msh_path is not None and Path(msh_path).suffix.lower() != MSH_SUFFIX:
        raise UserError(f"{msh_path}: a mesh is written as gmsh {MSH_SUFFIX} (the .vtu copy "
                        f"goes beside it)")
    extrude_h = domain.height if domain.height is not None else thickness
    if thickness is not None and not float(thickness) > 0:
        raise UserError(f"mesh: thickness must be positive, got {thickness}")
    if layers is not None and (int(layers) != layers or layers < 1):
        raise UserError(f"mesh: layers must be a positive integer, got {layers}")
    if msh_version not in (2.2, 4.1):
        raise UserError(f"mesh: msh_version must be 2.2 or 4.1, got {msh_version}")
    nlayers = int(layers) if layers else (DEFAULT_LAYERS if domain.height is not None else 1)
    _check_count(domain, mesh_size, per_pier, nlayers, max_cells)
    split = _split_levels(domain, mesh_size, per_pier, extrude_h is not None, split)
    factor = 2.0 ** split

    initialized_here = not gmsh.isInitialized()
    if initialized_here:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("pierpath_mesh")
        if split:
            near_size = [factor * ns for ns, _ in per_pier]
            near_radius = [nr for _, nr in per_pier]
        info = build_geometry(domain, factor * float(mesh_size), near_size, near_radius,
                              max_cells=False)
        if recombine:
            gmsh.model.mesh.setRecombine(2, info["surface"])
        dim = 2
        if extrude_h is not None:
            _extrude(domain, info["surface"], float(extrude_h), nlayers,
                     slab=domain.height is None)
            dim = 3
        try:
            gmsh.model.mesh.generate(dim)
        except Exception as exc:  # noqa: BLE001 - gmsh raises a bare Exception
            raise UserError(f"mesh: gmsh failed to mesh the domain ({exc})") from None
        for _ in range(split):
            if recombine:
                gmsh.model.mesh.refine()
            else:
                _split_in_four(domain, info["piers"])
        mesh = _collect(dim)
        if msh_path is not None:
            gmsh.option.setNumber("Mesh.MshFileVersion", float(msh_version))
            gmsh.option.setNumber("Mesh.SaveAll", 0)
            # 4.1 binary: read about 9× faster (0.07 s against 0.63 s at 335k cells, meshio);
            # 2.2 stays ASCII, the format OpenFOAM's gmshToFoam reads
            gmsh.option.setNumber("Mesh.Binary", 1 if msh_version == 4.1 else 0)
            with atomic_path(msh_path) as tmp:
                gmsh.write(str(tmp))
    finally:
        if initialized_here:
            gmsh.finalize()
        else:
            gmsh.model.remove()
    if vtu_path is not None:
        import meshio

        with atomic_path(vtu_path) as tmp:
            meshio.write(tmp, mesh, file_format="vtu")
    sizes = cell_sizes(mesh)
    out = MeshInfo(n_cells=int(sum(len(b.data) for b in mesh.cells)), n_nodes=len(mesh.points),
                   min_size=float(sizes.min()), max_size=float(sizes.max()), ndim=dim,
                   msh_path=None if msh_path is None else str(Path(msh_path)),
                   vtu_path=None if vtu_path is None else str(Path(vtu_path)),
                   seconds=time.perf_counter() - t0, mesh=mesh)
    log.info("mesh: %d cells, %d nodes, sizes %.3g..%.3g m, %.2f s", out.n_cells, out.n_nodes,
             out.min_size, out.max_size, out.seconds)
    return out
