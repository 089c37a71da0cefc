"""Which boundary of the pier domain a piece of mesh boundary lies on, and the extrusion.

One rule, used by the mesher (`cfd.mesh`, gmsh curves and surfaces), the OpenFOAM backend
(`cfd.openfoam.case`, extruded surfaces) and the builtin solver (`cfd.builtin`, the faces of
its finite-volume mesh). A piece is classified by its bounding box: flat in z (an extruded
mesh only) → ``bottom`` (z = 0) or ``top``; flat in x at x = 0 → ``inlet``, at x = length →
``outlet``; flat in y at y = 0 or y = width → ``sides``; anything else → ``piers``.
"""

from __future__ import annotations

import numpy as np

from cfd.geometry import Domain

#: Boundary names, in the order of their codes 1, 2, … (0 marks an interior face).
NAMES = ("inlet", "outlet", "sides", "piers", "bottom", "top")
INTERIOR, INLET, OUTLET, SIDE, PIER, BOTTOM, TOP = range(7)
#: Geometric tolerance as a fraction of the domain's larger plane extent: far below any cell
#: size, far above gmsh's/OCC's rounding of coordinates and bounding boxes.
RELATIVE_TOL = 1e-6


def tolerance(domain: Domain) -> float:
    """The absolute geometric tolerance (m) for `domain`."""
    return RELATIVE_TOL * max(domain.length, domain.width)


def classify_boxes(lo, hi, domain: Domain, layered: bool = False) -> np.ndarray:
    """The boundary code of each box (lo, hi: (N, 2) or (N, 3) corners); see the module doc.

    `layered`: the mesh is extruded in z, so boxes flat in z are ``bottom`` / ``top``.
    """
    lo, hi = np.atleast_2d(np.asarray(lo, dtype=float)), np.atleast_2d(np.asarray(hi, float))
    tol = tolerance(domain)
    flat_x = hi[:, 0] - lo[:, 0] < tol
    flat_y = hi[:, 1] - lo[:, 1] < tol
    code = np.full(len(lo), PIER, dtype=np.int8)
    side = flat_y & ((np.abs(lo[:, 1]) < tol) | (np.abs(lo[:, 1] - domain.width) < tol))
    code[side] = SIDE
    code[flat_x & (np.abs(lo[:, 0] - domain.length) < tol)] = OUTLET
    code[flat_x & (np.abs(lo[:, 0]) < tol)] = INLET
    if layered and lo.shape[1] == 3:
        flat_z = hi[:, 2] - lo[:, 2] < tol
        code[flat_z] = np.where(lo[flat_z, 2] < tol, BOTTOM, TOP)
    return code


def classify_entities(dim: int, tags, domain: Domain, layered: bool = False) -> dict:
    """Sort the gmsh entities `tags` of dimension `dim` (current model) into named groups.

    Returns ``{name: [tag, …]}`` with the 2D names (inlet, outlet, sides, piers), plus
    bottom and top when `layered`; tags in increasing order.
    """
    import gmsh

    tags = sorted(tags)
    names = NAMES if layered else NAMES[:4]
    groups: dict[str, list[int]] = {n: [] for n in names}
    if not tags:
        return groups
    boxes = np.array([gmsh.model.getBoundingBox(dim, t) for t in tags], dtype=float)
    codes = classify_boxes(boxes[:, :3], boxes[:, 3:], domain, layered)
    for tag, c in zip(tags, codes):
        groups[NAMES[c - 1]].append(tag)
    return groups


def extrude(domain: Domain, surfaces, height: float, layers: int) -> tuple[list[int], dict]:
    """Extrude the plane fluid `surfaces` by `height` in `layers` recombined layers (gmsh).

    Drops the plane physical groups (the caller names the extruded ones, see
    `add_physical_groups`). Returns (volume tags, boundary groups with bottom/top).
    """
    import gmsh

    gmsh.model.removePhysicalGroups()
    out = gmsh.model.occ.extrude([(2, s) for s in surfaces], 0, 0, height,
                                 numElements=[layers], recombine=True)
    gmsh.model.occ.synchronize()
    volumes = [t for d, t in out if d == 3]
    bnd = gmsh.model.getBoundary([(3, v) for v in volumes], combined=True, oriented=False)
    return volumes, classify_entities(2, [t for _, t in bnd], domain, layered=True)


def add_physical_groups(groups: dict, volumes: list[int]) -> None:
    """Name the non-empty boundary `groups` (surfaces) and the volume ``fluid`` in gmsh."""
    import gmsh

    for name, tags in groups.items():
        if tags:
            gmsh.model.addPhysicalGroup(2, tags, name=name)
    gmsh.model.addPhysicalGroup(3, volumes, name="fluid")
