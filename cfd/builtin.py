"""The built-in flow source: finite-volume potential flow on the gmsh mesh plus turbulent wakes.

Model (what it is and what it is not). The paper (section 2.3, 4.1.1) uses RANS k-ω; this is
a cheap, deterministic stand-in that keeps the two features path planning cares about: the
fast zones beside the piers and the slow wake behind them.

1. Potential flow. The velocity is u = ∇φ − u_d·e_x, with u_d the empirical wake deficit of
   step 2, and ∇·u = 0, so φ solves the Poisson problem ∇²φ = ∂u_d/∂x. Boundary conditions:
   total inflow U∞ through the inlet (Neumann), φ = 0 on the outlet (Dirichlet), no total
   flux through the sides and the pier walls. Discretization: cell-centred finite volumes,
   two-point flux with an over-relaxed non-orthogonal correction (Jasak 1996) whose face
   gradients come from a least-squares cell gradient; the correction is implicit (one sparse
   matrix), so the discrete fluxes balance exactly in every cell and the inflow equals the
   outflow to solver precision. Two-point flux alone is inconsistent on non-orthogonal
   triangles; the correction makes it converge. The cell velocity is the least-squares
   gradient (boundary rows: the known normal gradient, the outlet value) minus u_d.
   Linear solver: GMRES on the full matrix, preconditioned by a sparse LU (SuperLU, after a
   reverse Cuthill-McKee renumbering, MMD ordering; above ND_ABOVE cells after a geometric
   nested dissection, BLAS on one thread, single precision, the full matrix applied face by
   face by the numba kernels of `cfd.kernels` and GMRES preconditioned on the right) of the
   symmetric two-point part; about ten iterations (timings and the pyamg comparison:
   benchmarks/README.md).

2. Wake (`WakeParams`). Each pier sheds the turbulent plane wake of Schlichting's similarity
   law (Boundary-Layer Theory, 8th ed., ch. 22 "free turbulent flows", plane wake behind a
   cylinder; Pope, Turbulent Flows, §5.5): with ξ = x − x_pier + x_origin·D,
   half-width b = k·sqrt(C_D·D·ξ) and a Gaussian profile u_d = u_s·exp(−ln2·(y − y_pier)²/b²)
   whose momentum deficit is the drag, ∫u_d dy = U∞·C_D·D/2, hence the centreline deficit
   u_s/U∞ = sqrt(C_D·D/ξ) / (2·k·sqrt(π/ln2)) ≈ 0.94·sqrt(C_D·D/ξ) for k = 0.25
   (Schlichting: 0.98). It fades in over the pier's rear half (x_pier … x_pier + D/2) and is
   capped at `max_deficit`·U∞. A pier in the wake of another sees the slower approach speed
   a·U∞ and sheds a wake of C_D·a^s (`shelter`; s = `shelter_power`, 2 when the drag goes
   with the approach speed squared at an unchanged C_D; a rear pier buffeted by the front
   pier's vortices keeps more of its drag, s < 2, a calibration knob).
   Mass conservation: because u_d enters the continuity equation, the wake's volume deficit
   (C_D·D·U∞/2 per pier) reappears as a distributed source in ∇²φ = ∂u_d/∂x: the classic
   result that a body with drag F is seen by the outer flow as a source of strength
   F/(ρU∞) (Batchelor 1967, §5.12). The wake pushes the outer stream aside and speeds it up
   beside the wake and the rear pier, as RANS does; the upstream field changes by about
   Q/(2πr) only (≈1 % at 3D ahead of the pier). `near_factor` adds the larger displacement
   of the separated near wake (a calibration knob, off by default; see WakeParams).
   The separated near wake itself (`bubble`, off in the textbook law): a closed region about
   1 D long behind each pier, as wide as the pier, with thin edges, where the mean
   streamwise velocity is removed; through the same continuity source its front pushes the
   outer flow aside and its closure draws it back, so the potential flow goes round pier and
   bubble as round one longer body (Roshko's free-streamline picture of a bluff body,
   Roshko 1955; the wake-source model of Parkinson & Jandali 1970): fast flow along the
   bubble's sides behind the shoulders, more blockage between the piers of a group. Far
   wakes are reflected in the side walls (method of images), so a wake beside a wall keeps
   its momentum deficit in the channel.
   Two more pieces of physics, both off in the textbook law: `ambient_nu`, the faster
   spreading (and recovery) of a wake in a turbulent stream, and `follow_flow`, wakes carried
   along the wake-free potential streamlines instead of straight lines (staggered groups).
   `CALIBRATED_WAKE` holds the constants fitted on the training layouts of
   `cfd.references` (benchmarks/crosscheck.py); `BuiltinSolver` keeps a mesh's operators
   and LU for many wakes (the fit's hundreds of solves).

3. 3D (`domain.height` set) is layered 2D: the plane solution scaled per layer by the
   paper's inverse-C profile (section 4.2: largest at mid-depth, symmetric about it),
   f(z) = (1 − a·s²)/(1 − a/3), s = 2z/H − 1, normalized so that the depth-mean speed is
   the inlet speed (the discharge of the uniform inlet is kept); a = `profile_a` (0.3: bed and
   surface at 0.7× mid-depth). w = 0. Not 3D: no vertical velocity, no horseshoe vortex,
   no bed boundary layer beyond the profile, the wake does not vary with depth except by the
   scaling.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import reverse_cuthill_mckee

from cfd.artifact import FlowField
from cfd.boundaries import INLET, INTERIOR, OUTLET, PIER, classify_boxes, tolerance
from cfd.geometry import Domain
from cfd.mesh import mesh_domain
from pierpath.ground.errors import UserError
from pierpath.ground.lazy import lazy_module

log = logging.getLogger(__name__)

PROFILES = ("uniform", "inverse-c")
#: Default inverse-C profile parameter a: bed and surface at 0.7× the mid-depth speed.
INVERSE_C_A = 0.3
#: GMRES on the full FV matrix: relative residual, restart length and restarts; with the LU
#: of the two-point part as preconditioner it converges in about ten iterations.
GMRES_RTOL, GMRES_RESTART, GMRES_MAXITER = 1e-8, 50, 20
LINEAR_SOLVER = ("gmres (rtol 1e-8) preconditioned by SuperLU (RCM + MMD) of the "
                 "two-point part")
#: Above this many plane cells the LU's columns are ordered by `nested_dissection` instead of
#: RCM + MMD: at 335k cells SuperLU then factors 2-3x faster (benchmarks/README.md). Below it
#: the ordering is kept, and with it the scenarios' flows to the last bit.
ND_ABOVE = 50_000
#: Cells per leaf of `nested_dissection`'s bisection tree.
ND_LEAF = 64
LINEAR_SOLVER_ND = ("right-preconditioned gmres (rtol 1e-8, the matrix applied face by face) "
                    "with a single-precision SuperLU (geometric nested dissection) of the "
                    "two-point part")
#: A boundary face lies on a pier wall when its midpoint is between 0.9 r and r from the pier
#: centre (a wall chord of up to ~50° has its midpoint beyond 0.9 r).
WALL_CHORD_MIN = 0.9
_GAUSS = math.sqrt(math.pi / math.log(2.0))  # ∫exp(−ln2·η²)dη


@dataclass(frozen=True)
class WakeParams:
    """Constants of the plane-wake similarity law (see the module docstring).

    cd: drag coefficient of one pier (0.7: round bridge piers; a smooth cylinder at the
        paper's Re = 2.4e6 is supercritical, 0.4–0.7, Roshko 1961 / Achenbach 1968).
    k_width: half-width growth, b = k·sqrt(C_D·D·ξ) (0.25 from Schlichting's plane wake).
    x_origin: virtual origin, in D, upstream of the pier centre (ξ = x − x_pier + x_origin·D).
    max_deficit: cap of the summed deficit as a fraction of U∞ (1: the wake may stagnate).
    shelter: a pier in another's wake sheds a weaker wake (C_D·a^shelter_power, a its
        approach speed/U∞).
    shelter_power: the exponent s of the shelter (2: drag ∝ approach speed², the textbook
        value; 0: no shelter). A calibration knob: a rear pier in a vortex street keeps more
        drag than its mean approach speed says.
    conserve_mass: carry the wake's displacement into the potential (the source); False only
        to compare with plain superposition, which violates continuity.
    near_factor, near_length: near-wake displacement. Behind the pier the separated region
        displaces more fluid than the far-wake momentum relation says (shape factor
        δ*/θ > 1, low base pressure); the deficit is multiplied by
        1 + (near_factor − 1)·exp(−(x − x_pier)/(near_length·D)). 1.0 (default) keeps the
        pure similarity law; about 4 (with x_origin 4) widens the fast band beside the
        piers at the cost of a ~2 % slow-down 3D upstream. A calibration knob, not a law.
    follow_flow: centre each wake on the streamline of the wake-free potential flow that
        leaves the pier's rear (`wake_centrelines`) instead of the straight line y = y_pier:
        a wake is carried by the mean flow, so in a staggered group or near a wall it bends
        with the outer stream (one more potential solve per mesh).
    ambient_nu: eddy viscosity of the surrounding flow (m²/s). A wake in a turbulent stream
        spreads faster than in a quiet one: its Gaussian's variance grows by 2·ν_a·t
        (t = (x − x_pier)/U∞), b² = b_law² + 4·ln2·ν_a·t, at the same momentum deficit, so
        the far wake recovers sooner (0: the similarity law alone). The inlet turbulence of
        the OpenFOAM cases (5 %, mixing length 0.07 D) carries ν_t ≈ 5e-3 m²/s.
    bubble, bubble_length, bubble_width, bubble_edge: the separated near wake as part of the
        body (`bubble_deficit`). Behind a bluff body the shear layers enclose a recirculation
        region about 1 D long (x − x_pier from r to bubble_length·D) and as wide as the body
        (half-width bubble_width·r), with thin edges (bubble_edge·D: a tanh step across the
        shear layer and at the closure). Inside it the mean streamwise velocity is removed,
        u_d = bubble·U∞ (about 1); since u_d enters continuity, the bubble's front is a source
        and its closure a sink of equal strength: the outer potential flow goes around pier and
        bubble as around one longer closed body (a Rankine-type displacement body), which keeps
        the flow fast along the bubble's sides behind the shoulders, raises the blockage
        between piers and pushes a group's outer stream outward. 0 (default): no bubble.
    """

    cd: float = 0.7
    k_width: float = 0.25
    x_origin: float = 1.0
    max_deficit: float = 1.0
    shelter: bool = True
    shelter_power: float = 2.0
    conserve_mass: bool = True
    near_factor: float = 1.0
    near_length: float = 3.0
    follow_flow: bool = False
    ambient_nu: float = 0.0
    bubble: float = 0.0
    bubble_length: float = 1.1
    bubble_width: float = 0.9
    bubble_edge: float = 0.1

    def __post_init__(self):
        for name in ("cd", "k_width", "max_deficit"):
            if not getattr(self, name) > 0:
                raise UserError(f"wake: {name} must be positive, got {getattr(self, name)}")
        if not self.near_factor > 0 or not self.near_length > 0:
            raise UserError(f"wake: near_factor and near_length must be positive, got "
                            f"{self.near_factor}, {self.near_length}")
        if not 0 <= self.shelter_power <= 4:
            raise UserError(f"wake: shelter_power must be in [0, 4], got {self.shelter_power}")
        if not self.ambient_nu >= 0:
            raise UserError(f"wake: ambient_nu must be non-negative, got {self.ambient_nu}")
        if not self.x_origin > 0:
            raise UserError(f"wake: x_origin must be positive (in D), got {self.x_origin}")
        if not 0 <= self.bubble <= 1.5:
            raise UserError(f"wake: bubble must be in [0, 1.5] (a fraction of U∞), got "
                            f"{self.bubble}")
        for name in ("bubble_length", "bubble_width", "bubble_edge"):
            if not getattr(self, name) > 0:
                raise UserError(f"wake: {name} must be positive, got {getattr(self, name)}")


#: The wake constants fitted on the TRAINING layouts of `cfd.references.LAYOUTS` only (single
#: piers at 0.9/1.2/1.5 m/s, tandem 3D/5D, side by side 2.5D/4D, a staggered pair, three in a
#: row at 3D, a 2 × 2 group) against their time-averaged URANS references (all of the fixed
#: set-up, 20 whole shedding periods), by `benchmarks/crosscheck.py fit` then `refine`
#: (potential flow; a coarse grid of C_D, bubble length and the shelter's exponent; Nelder-Mead
#: over every knob; one knob at a time; objective: strong-cell IoU and its minimum over
#: vmax ±4 % on both planning grids, velocity RMSE, and builtin-planned paths flown on the
#: reference; record: data/references/wake_fit.json). Training score 0.816 (potential flow
#: alone 0.279): a stagnant bubble 1.3 D long and 0.83 D wide with edges 0.07 D thick, a far
#: wake of C_D 0.61 (the references' single pier: 0.83–0.92 total drag) that spreads with an
#: ambient eddy viscosity, wakes along the potential streamlines, the rear pier's drag about
#: ∝ its approach speed (exponent 0.97). The validation layouts' figures are in
#: results/crosscheck/report.md. The workflow's and the CLI's default; `WakeParams()` is the
#: textbook law.
CALIBRATED_WAKE = WakeParams(cd=0.6068, k_width=0.2495, x_origin=3.8722, near_factor=1.0545,
                             near_length=2.9935, follow_flow=True, ambient_nu=0.0016,
                             bubble=1.0196, bubble_length=1.3, bubble_width=0.8311,
                             bubble_edge=0.0735, shelter_power=0.9703)


# ------------------------------------------------------------------------------------- wake
def pier_drag_coefficients(domain: Domain, wake: WakeParams, lines=None) -> np.ndarray:
    """Effective C_D of every pier: C_D·a^s with a the approach speed left by upstream wakes
    (`lines`: the wake centrelines of `wake_centrelines`, None for straight wakes)."""
    piers = domain.piers
    cd = np.full(len(piers), wake.cd)
    if not wake.shelter:
        return cd
    for i in sorted(range(len(piers)), key=lambda k: (piers[k].x, piers[k].y)):
        p = piers[i]
        front = np.array([[p.x - p.r, p.y]])
        upstream = [j for j in range(len(piers)) if piers[j].x < p.x - 1e-9]
        deficit = sum(_single_wake(front, piers[j], cd[j], wake, domain.inlet_speed,
                                   None if lines is None else lines[j], domain.width)[0]
                      for j in upstream) if upstream else 0.0
        a = float(np.clip(1.0 - deficit / domain.inlet_speed, 0.0, 1.0))
        cd[i] = wake.cd * a ** wake.shelter_power
    return cd


def _single_wake(xy: np.ndarray, p, cd: float, wake: WakeParams, u_inf: float,
                 line=None, width: float | None = None) -> np.ndarray:
    """One pier's deficit: the far-wake Gaussian (with its images in the side walls y = 0
    and y = `width`, so a wake beside a wall keeps its momentum deficit in the channel, the
    no-flux wall's method of images) plus the near-wake bubble."""
    yc = p.y if line is None else np.interp(xy[:, 0], line[0], line[1])
    xi = xy[:, 0] - p.x + wake.x_origin * p.d
    xi = np.maximum(xi, 1e-12)
    b = wake.k_width * np.sqrt(cd * p.d * xi)
    if wake.ambient_nu > 0:
        # the ambient eddy viscosity spreads the Gaussian (variance 2·ν_a·t, t = x / U∞)
        b = np.sqrt(b * b + 4.0 * math.log(2.0) * wake.ambient_nu
                    * np.maximum(xy[:, 0] - p.x, 0.0) / u_inf)
    us = u_inf * cd * p.d / (2.0 * b * _GAUSS)
    t = np.clip((xy[:, 0] - p.x) / p.r, 0.0, 1.0)
    ramp = t * t * (3.0 - 2.0 * t)
    if wake.near_factor != 1.0:
        ramp = ramp * (1.0 + (wake.near_factor - 1.0)
                       * np.exp(-np.maximum(xy[:, 0] - p.x, 0.0) / (wake.near_length * p.d)))
    y = xy[:, 1]
    images = (y - yc,) if width is None else (y - yc, y + yc, 2.0 * width - y - yc)
    far = ramp * us * sum(np.exp(-math.log(2.0) * (dy / b) ** 2) for dy in images)
    if wake.bubble > 0:
        far = far + bubble_deficit(xy, p, wake, u_inf, yc)
    return far


def bubble_deficit(xy: np.ndarray, p, wake: WakeParams, u_inf: float, yc=None) -> np.ndarray:
    """Deficit of one pier's separated near wake (`WakeParams.bubble`): bubble·U∞ inside the
    region r < x − x_pier < bubble_length·D, |y − yc| < bubble_width·r, with tanh edges of
    thickness bubble_edge·D (yc: the wake centreline, default the pier's y); it fades in over
    the pier's rear half like the far wake, so it starts at the separation line."""
    yc = p.y if yc is None else yc
    x = xy[:, 0] - p.x
    edge = wake.bubble_edge * p.d
    t = np.clip(x / p.r, 0.0, 1.0)
    start = t * t * (3.0 - 2.0 * t)
    close = 0.5 * (1.0 - np.tanh((x - wake.bubble_length * p.d) / edge))
    side = 0.5 * (1.0 - np.tanh((np.abs(xy[:, 1] - yc) - wake.bubble_width * p.r) / edge))
    return wake.bubble * u_inf * start * close * side


def wake_deficit(xy, domain: Domain, wake: WakeParams, lines=None) -> np.ndarray:
    """Streamwise velocity deficit u_d (m/s) of all pier wakes at the points `xy` (N, 2).

    `lines`: per pier the wake centreline (xs, ys) of `wake_centrelines`; None: straight.
    """
    xy = np.asarray(xy, dtype=float)[:, :2]
    cds = pier_drag_coefficients(domain, wake, lines)
    total = np.zeros(len(xy))
    for i, (p, cd) in enumerate(zip(domain.piers, cds, strict=True)):
        if cd > 0:
            total += _single_wake(xy, p, cd, wake, domain.inlet_speed,
                                  None if lines is None else lines[i], domain.width)
    return np.minimum(total, wake.max_deficit * domain.inlet_speed)


def wake_centrelines(centroids: np.ndarray, velocity: np.ndarray, domain: Domain,
                     step: float = 0.25) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per pier the streamline (xs, ys) of `velocity` (cell values at `centroids`) from the
    pier's rear point to the outlet: dy/dx = v/u (explicit steps of `step` m, the velocity the
    mean of the 4 nearest cells, the slope limited to ±1). x < x_pier keeps y = y_pier."""
    from scipy.spatial import cKDTree

    tree = cKDTree(centroids)
    lines = []
    for p in domain.piers:
        xs = np.arange(p.x + p.r, domain.length, step)
        ys = np.empty_like(xs)
        y = p.y
        for k, x in enumerate(xs):
            ys[k] = y
            _, idx = tree.query([x, y], k=4)
            u, v = velocity[idx, :2].mean(axis=0)
            y = float(np.clip(y + step * np.clip(v / max(u, 1e-6), -1.0, 1.0), 0.0,
                              domain.width))
        lines.append((np.r_[p.x, xs], np.r_[p.y, ys]))
    return lines


def inverse_c_factor(z, height: float, a: float = INVERSE_C_A) -> np.ndarray:
    """The inverse-C profile factor f(z) (depth-mean 1, largest at mid-depth; section 4.2)."""
    s = 2.0 * np.asarray(z, dtype=float) / height - 1.0
    return (1.0 - a * s * s) / (1.0 - a / 3.0)


# ------------------------------------------------------------------------------ FV geometry
@dataclass
class _FVMesh:
    centroid: np.ndarray       # (N, 2)
    area: np.ndarray           # (N,)
    owner: np.ndarray          # (F,)
    neigh: np.ndarray          # (F,), -1 on the boundary
    mid: np.ndarray            # (F, 2)
    S: np.ndarray              # (F, 2), outward from the owner, |S| = face length
    kind: np.ndarray           # (F,) INTERIOR, INLET, OUTLET, SIDE, PIER


def _plane_geometry(nodes: np.ndarray, blocks: list[np.ndarray]):
    """Cells and faces of a plane polygon mesh, each cell turned counter-clockwise: (centroid,
    area, owner, neighbour (−1 on the boundary), face midpoint, face normal S, the largest
    number of cells sharing one edge). Faces in the order of a stable sort by (lower node,
    higher node); above ND_ABOVE cells the same arrays come from `cfd.kernels.plane_faces`."""
    if sum(len(c) for c in blocks) > ND_ABOVE:
        cell_nodes = np.concatenate([c.ravel() for c in blocks]).astype(np.int64)
        sizes = np.concatenate([np.full(len(c), c.shape[1]) for c in blocks])
        cell_ptr = np.concatenate([[0], np.cumsum(sizes)])
        return lazy_module("cfd.kernels").plane_faces(np.ascontiguousarray(nodes, dtype=float),
                                                      cell_ptr, cell_nodes)
    cents, areas, edges_a, edges_b, edge_cell = [], [], [], [], []
    offset = 0
    for conn in blocks:
        p = nodes[conn]
        x, y = p[..., 0], p[..., 1]
        xn, yn = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
        cross = x * yn - xn * y
        a2 = cross.sum(axis=1)
        conn = np.where((a2 < 0)[:, None], conn[:, ::-1], conn)
        p = nodes[conn]
        x, y = p[..., 0], p[..., 1]
        xn, yn = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
        cross = x * yn - xn * y
        a2 = cross.sum(axis=1)
        cx = ((x + xn) * cross).sum(axis=1) / (3.0 * a2)
        cy = ((y + yn) * cross).sum(axis=1) / (3.0 * a2)
        cents.append(np.column_stack([cx, cy]))
        areas.append(0.5 * a2)
        k = conn.shape[1]
        edges_a.append(conn.ravel())
        edges_b.append(np.roll(conn, -1, axis=1).ravel())
        edge_cell.append(np.repeat(np.arange(len(conn)) + offset, k))
        offset += len(conn)
    centroid = np.concatenate(cents)
    area = np.concatenate(areas)
    ea, eb, ec = map(np.concatenate, (edges_a, edges_b, edge_cell))
    low = np.minimum(ea, eb).astype(np.int64)          # int64: no overflow for int32 cells
    key = low * len(nodes) + np.maximum(ea, eb)
    order = np.argsort(key, kind="stable")
    key_s = key[order]
    start = np.flatnonzero(np.r_[True, key_s[1:] != key_s[:-1]])
    counts = np.diff(np.r_[start, len(key_s)])
    first = order[start]
    owner = ec[first]
    neigh = np.where(counts == 2, ec[order[np.minimum(start + 1, len(order) - 1)]], -1)
    pa, pb = nodes[ea[first]], nodes[eb[first]]
    S = np.column_stack([pb[:, 1] - pa[:, 1], -(pb[:, 0] - pa[:, 0])])
    mid = 0.5 * (pa + pb)
    return centroid, area, owner, neigh, mid, S, int(counts.max())


def _fv_mesh(nodes: np.ndarray, blocks: list[np.ndarray], domain: Domain, where: str) -> _FVMesh:
    """Faces, normals, centroids and boundary kinds of a plane polygon mesh (CCW fixed here)."""
    centroid, area, owner, neigh, mid, S, shared = _plane_geometry(nodes, blocks)
    if np.any(area <= 0):
        raise UserError(f"{where}: the mesh has degenerate (zero-area) cells")
    if shared > 2:
        raise UserError(f"{where}: the mesh is not manifold (an edge shared by 3+ cells)")
    kind = np.full(len(owner), INTERIOR, dtype=np.int8)
    bnd = neigh < 0
    kind[bnd] = classify_boxes(mid[bnd], mid[bnd], domain)
    tol = tolerance(domain)
    mx, my = mid[:, 0], mid[:, 1]
    rest = kind == PIER
    if rest.any():
        near = np.zeros(rest.sum(), dtype=bool)
        for p in domain.piers:
            r = np.hypot(mx[rest] - p.x, my[rest] - p.y)
            near |= (r > WALL_CHORD_MIN * p.r) & (r < p.r * (1 + 1e-6) + tol)
        if not near.all():
            bad = mid[rest][~near][0]
            raise UserError(f"{where}: the mesh does not match the domain (boundary at "
                            f"({bad[0]:.3g}, {bad[1]:.3g}) m is no pier wall, inlet, outlet "
                            f"or side)")
    for name, k in (("inlet", INLET), ("outlet", OUTLET)):
        if not np.any(kind == k):
            raise UserError(f"{where}: the mesh has no {name} boundary matching the domain")
    return _FVMesh(centroid, area, owner, neigh, mid, S, kind)


# ------------------------------------------------------------------------------ FV operators
def _lsq_gradient(m: _FVMesh):
    """Least-squares cell gradient g = G·φ + g0 as sparse (Gx, Gy) and the boundary rows.

    Rows per cell: each neighbour (unit direction, difference quotient), the outlet face
    centre (φ = 0) and, on Neumann faces, the known normal gradient. Returns (Gx, Gy,
    Nx, Ny) where (Nx, Ny)·q adds the Neumann normal gradients q (per face) to g.
    """
    n = len(m.area)
    inner = m.neigh >= 0
    P = m.owner
    other = np.where(inner, m.neigh, -1)
    xo = np.where(inner[:, None], m.centroid[np.maximum(other, 0)], m.mid)
    d = xo - m.centroid[P]
    dist2 = (d * d).sum(axis=1)
    neu = (~inner) & (m.kind != OUTLET)
    unit_n = m.S / np.linalg.norm(m.S, axis=1)[:, None]
    # normal matrices
    rows = np.where(neu[:, None], unit_n, d / np.sqrt(dist2)[:, None])
    M = np.zeros((n, 2, 2))
    outer = rows[:, :, None] * rows[:, None, :]
    np.add.at(M, P, outer)
    np.add.at(M, m.neigh[inner], outer[inner])
    Minv = np.linalg.inv(M)
    kP = np.einsum("nij,nj->ni", Minv[P], d / dist2[:, None])
    fi = np.flatnonzero(inner)
    kN = np.einsum("nij,nj->ni", Minv[m.neigh[fi]], d[fi] / dist2[fi, None])
    dirich = np.flatnonzero(m.kind == OUTLET)
    r = np.concatenate([P[fi], P[fi], m.neigh[fi], m.neigh[fi], P[dirich]])
    c = np.concatenate([m.neigh[fi], P[fi], m.neigh[fi], P[fi], P[dirich]])
    G = []
    for ax in (0, 1):
        v = np.concatenate([kP[fi, ax], -kP[fi, ax], kN[:, ax], -kN[:, ax], -kP[dirich, ax]])
        G.append(sp.csr_matrix((v, (r, c)), shape=(n, n)))
    fn = np.flatnonzero(neu)
    kq = np.einsum("nij,nj->ni", Minv[P[fn]], unit_n[fn])
    Nq = [sp.csr_matrix((kq[:, ax], (P[fn], fn)), shape=(n, len(m.owner))) for ax in (0, 1)]
    return G[0], G[1], Nq[0], Nq[1]


def _lsq_face_coefficients(m: _FVMesh, fid: np.ndarray, neu: np.ndarray):
    """`_lsq_gradient` for large meshes as per-face coefficients, for `cfd.kernels`: kP
    (len(fid), 2) of the interior and outlet faces, kN of the interior ones (G·φ =
    `cfd.kernels.lsq_gradient`), and the Neumann operators (Nx, Ny) as sparse columns, one
    entry per Neumann face (`neu`) (`cfd.kernels.lsq_coefficients`)."""
    n, nf = len(m.area), len(m.owner)
    kP, kN, kq = lazy_module("cfd.kernels").lsq_coefficients(
        m.centroid, m.mid, m.S, m.owner, m.neigh, neu, fid, n)
    colptr = np.concatenate([[0], np.cumsum(neu)])
    rows = m.owner[neu]
    Nq = [sp.csc_matrix((kq[:, ax], rows, colptr), shape=(n, nf)) for ax in (0, 1)]
    return kP, kN, Nq[0], Nq[1]


@contextlib.contextmanager
def _blas_threads(n_cells: int):
    """Above ND_ABOVE cells, BLAS (SuperLU's kernels, GMRES's vector operations) runs on one
    thread: OpenBLAS's threads spin on the short vector operations, and on a busy 2-core
    machine that made GMRES at 335k cells 1.6x slower (benchmarks/README.md). Smaller meshes
    keep the default, and with it their results to the last bit."""
    if n_cells <= ND_ABOVE:
        yield
        return
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


def nested_dissection(xy: np.ndarray, i: np.ndarray, j: np.ndarray,
                      leaf: int = ND_LEAF) -> np.ndarray:
    """A fill-reducing elimination order of a symmetric matrix on points `xy` (N, 2) whose
    off-diagonal entries are (i[k], j[k]) and (j[k], i[k]), each pair once.

    Geometric nested dissection: the cells are bisected at the median of the longer side of
    their box, recursively, until about `leaf` cells remain per part; of every matrix edge
    that crosses a cut, the cell on the cut's first side joins that cut's separator. Each
    part is ordered before its separator, so the fill stays inside the parts (George 1973).
    The bisections and the separators are `cfd.kernels` (`bisection_parts`,
    `separator_heights`).
    """
    n = len(xy)
    levels = max(1, math.ceil(math.log2(max(n / leaf, 2.0))))
    lo = xy.min(axis=0)
    span = np.maximum(xy.max(axis=0) - lo, 1e-300)
    ux, uy = ((xy - lo) / span * 0.999).T.copy()      # in [0, 1)
    kernels = lazy_module("cfd.kernels")
    part = kernels.bisection_parts(ux, uy, np.argsort(ux), np.argsort(uy), levels, span[0],
                                   span[1])
    height = kernels.separator_heights(part, np.asarray(i, dtype=np.int64),
                                       np.asarray(j, dtype=np.int64))
    last_of_part = ((part >> height) << height) | ((np.int64(1) << height) - 1)
    return np.lexsort((height, last_of_part))


def right_gmres(apply, psolve, b, x0=None, rtol=GMRES_RTOL, restart=GMRES_RESTART,
                maxiter=GMRES_MAXITER):
    """GMRES preconditioned on the right (Saad 2003, Algorithm 9.5): (x, iterations, converged).

    It minimises the true residual ‖b − A·x‖ (`apply`: x ↦ A·x, `psolve`: r ↦ M⁻¹·r), so it
    stops at rtol·‖b‖ with one preconditioner solve per iteration (scipy's left-preconditioned
    gmres checks the preconditioned residual and restarts when the two disagree)."""
    bnorm = float(np.linalg.norm(b))
    x = np.zeros_like(b) if x0 is None else np.array(x0, dtype=float)
    iterations = 0
    if bnorm == 0.0:
        return x, 0, True
    for _ in range(maxiter):
        r = b - apply(x) if x.any() else b.copy()
        beta = float(np.linalg.norm(r))
        if beta <= rtol * bnorm:
            return x, iterations, True
        V, Z = [r / beta], []
        H = np.zeros((restart + 1, restart))
        for j in range(restart):
            Z.append(psolve(V[j]))
            w = apply(Z[j])
            for i in range(j + 1):                  # modified Gram-Schmidt
                H[i, j] = V[i] @ w
                w -= H[i, j] * V[i]
            H[j + 1, j] = np.linalg.norm(w)
            iterations += 1
            e = np.zeros(j + 2)
            e[0] = beta
            y = np.linalg.lstsq(H[:j + 2, :j + 1], e, rcond=None)[0]
            small = np.linalg.norm(H[:j + 2, :j + 1] @ y - e) <= rtol * bnorm
            if small or H[j + 1, j] == 0.0:
                break
            V.append(w / H[j + 1, j])
        for yi, zi in zip(y, Z, strict=True):
            x += yi * zi
    return x, iterations, float(np.linalg.norm(b - apply(x))) <= rtol * bnorm


class _Potential:
    """∇²φ = ∂u_d/∂x on one mesh: the operators and the LU preconditioner are built once
    (they do not depend on the wake), `solve` takes the wake deficit on the faces."""

    def __init__(self, m: _FVMesh, u_inf: float):
        n = len(m.area)
        inner = m.neigh >= 0
        P, N = m.owner, m.neigh
        fi = np.flatnonzero(inner)
        fd = np.flatnonzero(m.kind == OUTLET)
        fid = np.concatenate([fi, fd])
        xo = np.where(inner[:, None], m.centroid[np.maximum(N, 0)], m.mid)
        d = xo - m.centroid[P]
        dS = (d * m.S).sum(axis=1)
        if np.any(dS[fid] <= 0):
            raise UserError("builtin: the mesh has inverted or badly skewed cells (centroid "
                            "line crosses a face backwards)")
        S2 = (m.S * m.S).sum(axis=1)
        coef = S2 / dS                          # over-relaxed orthogonal part |S|²/(d·S)
        T = m.S - coef[:, None] * d             # non-orthogonal remainder
        lam = np.where(inner, ((xo - m.mid) * d).sum(axis=1) / (d * d).sum(axis=1), 1.0)
        # Neumann data: ∇φ·n on inlet (total inflow U∞), sides and walls (no total flux)
        self.neu = (~inner) & (m.kind != OUTLET)
        self.Slen = np.sqrt(S2)
        self.f_neu = np.where(m.kind == INLET, -u_inf * self.Slen, 0.0)  # total flux u·S
        self.Sx, self.T, self.fid, self.fi, self.m = m.S[:, 0], T, fid, fi, m
        if n > ND_ABOVE:
            self.kernels = lazy_module("cfd.kernels")
            self.kP, self.kN, self.Nx, self.Ny = _lsq_face_coefficients(m, fid, self.neu)
        else:
            self.Gx, self.Gy, self.Nx, self.Ny = _lsq_gradient(m)
            nid = len(fid)
            ri = np.arange(nid)
            rows = np.concatenate([ri, ri[:len(fi)]])
            cols = np.concatenate([P[fid], N[fi]])
            # face flux F = C·φ + Tcorr·(interp of G·φ + g0) on interior + outlet faces
            self.C = sp.csr_matrix((np.concatenate([-coef[fid], coef[fi]]), (rows, cols)),
                                   shape=(nid, n))
            self.Ix = sp.csr_matrix((np.concatenate([lam[fid], 1.0 - lam[fi]]),
                                     (rows, cols)), shape=(nid, n))
            self.Dv = sp.csr_matrix((np.concatenate([np.ones(nid), -np.ones(len(fi))]),
                                     (cols, rows)), shape=(n, nid))
        self.neu_flux = np.zeros(n)
        np.add.at(self.neu_flux, P[self.neu], self.f_neu[self.neu])
        t0 = time.perf_counter()
        if n > ND_ABOVE:
            # no sparse operators: G, K and A are applied face by face (`cfd.kernels`), the
            # two-point part is assembled from the faces once, already in the LU's order
            self.faces = (np.ascontiguousarray(P[fid]), np.ascontiguousarray(N[fi]), len(fi))
            self.coef_f, self.lam_f = coef[fid], lam[fid]
            self.Tf = np.ascontiguousarray(T[fid])
            self.K = None
            self.A = spla.LinearOperator((n, n), matvec=self._apply, dtype=float)
            self.perm = nested_dissection(m.centroid, P[fi], N[fi])
            inv = np.empty(n, dtype=np.int64)
            inv[self.perm] = np.arange(n)
            # single precision: a preconditioner needs no more, and its triangular solves
            # move half the bytes (GMRES keeps the double-precision residual)
            fP, fN, n_inner = self.faces
            A0p = sp.csc_matrix(self.kernels.two_point_csc(fP, fN, n_inner, self.coef_f, inv, n),
                                shape=(n, n))
            spec, self.linear_solver = "NATURAL", LINEAR_SOLVER_ND
        else:
            Tx, Ty = sp.diags(T[fid, 0]), sp.diags(T[fid, 1])
            self.K = (Tx @ self.Ix @ self.Gx + Ty @ self.Ix @ self.Gy).tocsr()
            A0 = (self.Dv @ self.C).tocsc()
            self.A = (A0 + self.Dv @ self.K).tocsr()
            self.perm = reverse_cuthill_mckee(A0.tocsr(), symmetric_mode=True)
            A0p = A0[self.perm][:, self.perm].tocsc()
            spec, self.linear_solver = "MMD_AT_PLUS_A", LINEAR_SOLVER
        with _blas_threads(n):
            self.lu = spla.splu(A0p, permc_spec=spec, options={"SymmetricMode": True})
        self.lu_dtype = A0p.dtype
        self.setup_seconds = time.perf_counter() - t0
        self._phi = None
        self._lines = None

    def free_streamlines(self, domain: Domain):
        """`wake_centrelines` of the wake-free potential flow (computed once, then kept)."""
        if self._lines is None:
            _, grad0, _, _ = self.solve(np.zeros(len(self.m.owner)))
            self._lines = wake_centrelines(self.m.centroid, grad0, domain)
        return self._lines

    def gradient(self, phi):
        """G·φ: the least-squares cell gradient (N, 2) without its Neumann rows."""
        if self.K is not None:
            return np.column_stack([self.Gx @ phi, self.Gy @ phi])
        fP, fN, n_inner = self.faces
        return self.kernels.lsq_gradient(phi, fP, fN, n_inner, self.kP, self.kN, len(phi))

    def fluxes(self, phi):
        """C·φ + K·φ: the two-point flux and the non-orthogonal correction T·(face
        interpolation of G·φ) on the interior and outlet faces."""
        if self.K is not None:
            return self.C @ phi + self.K @ phi
        fP, fN, n_inner = self.faces
        return self.kernels.face_fluxes(phi, self.gradient(phi), fP, fN, n_inner,
                                        self.coef_f, self.lam_f, self.Tf)

    def _apply(self, phi):
        """A·φ without A: the divergence of the face fluxes C·φ + K·φ."""
        fP, fN, n_inner = self.faces
        return self.kernels.apply_operator(phi, fP, fN, n_inner, self.kP, self.kN,
                                           self.coef_f, self.lam_f, self.Tf)

    def _correction_of(self, g0x, g0y):
        """T·(face interpolation of g0): the known part of the non-orthogonal correction."""
        if self.K is not None:
            return self.T[self.fid, 0] * (self.Ix @ g0x) + self.T[self.fid, 1] * (self.Ix @ g0y)
        fP, fN, n_inner = self.faces
        return self.kernels.face_fluxes(np.zeros(len(g0x)), np.column_stack([g0x, g0y]), fP,
                                        fN, n_inner, self.coef_f, self.lam_f, self.Tf)

    def _divergence(self, flux):
        """Dv·F: the net outflow of each cell through the interior and outlet faces."""
        if self.K is not None:
            return self.Dv @ flux
        fP, fN, n_inner = self.faces
        return self.kernels.divergence(flux, fP, fN, n_inner, len(self.m.area))

    def _precondition(self, r):
        out = np.empty_like(r)
        out[self.perm] = self.lu.solve(r[self.perm].astype(self.lu_dtype, copy=False))
        return out

    def solve(self, ud_face: np.ndarray):
        """(φ, cell gradient (N, 2), face total flux, solver info) for the face deficit."""
        fid = self.fid
        q = np.where(self.neu, self.f_neu / self.Slen + ud_face * self.Sx / self.Slen, 0.0)
        g0x, g0y = self.Nx @ q, self.Ny @ q   # ∇φ·n = u·n + u_d n_x on Neumann faces
        k0 = self._correction_of(g0x, g0y)
        b = self._divergence(ud_face[fid] * self.Sx[fid]) - self.neu_flux - self._divergence(k0)
        t0 = time.perf_counter()
        iters = [0]

        def count(_):
            iters[0] += 1

        with _blas_threads(len(b)):
            if self.K is None:
                phi, iters[0], ok = right_gmres(self._apply, self._precondition, b, self._phi)
                status = 0 if ok else GMRES_MAXITER
            else:
                M = spla.LinearOperator(self.A.shape, self._precondition)
                phi, status = spla.gmres(self.A, b, x0=self._phi, M=M, rtol=GMRES_RTOL,
                                         atol=0.0, restart=GMRES_RESTART,
                                         maxiter=GMRES_MAXITER, callback=count,
                                         callback_type="pr_norm")
        if status != 0:
            raise RuntimeError(f"builtin: GMRES did not converge (status {status})")
        self._phi = phi
        res = float(np.linalg.norm(self.A @ phi - b) / max(np.linalg.norm(b), 1e-300))
        flux = np.zeros(len(self.m.owner))
        flux[fid] = self.fluxes(phi) + k0 - ud_face[fid] * self.Sx[fid]
        flux[self.neu] = self.f_neu[self.neu]
        info = {"linear_solver": self.linear_solver,
                "gmres_iterations": iters[0], "relative_residual": res,
                "solve_seconds": round(self.setup_seconds + time.perf_counter() - t0, 3)}
        grad = self.gradient(phi)
        grad[:, 0] += g0x
        grad[:, 1] += g0y
        return phi, grad, flux, info


def solve_plane(m: _FVMesh, domain: Domain, wake: WakeParams | None,
                potential: _Potential | None = None):
    """The 2D field at the cell centroids: velocity (N, 2) and solver info.

    `potential`: the mesh's `_Potential` when reused across wakes (built here otherwise).
    """
    u_inf = domain.inlet_speed
    pot = potential or _Potential(m, u_inf)
    lines = None
    if wake is None:
        ud_face = np.zeros(len(m.owner))
        ud_cell = np.zeros(len(m.area))
    else:
        if wake.follow_flow:
            lines = pot.free_streamlines(domain)
        ud_face = wake_deficit(m.mid, domain, wake, lines)
        ud_cell = wake_deficit(m.centroid, domain, wake, lines)
    src = ud_face if (wake is not None and wake.conserve_mass) else np.zeros_like(ud_face)
    _, grad, flux, info = pot.solve(src)
    vel = grad.copy()
    vel[:, 0] -= ud_cell
    inflow = -flux[m.kind == INLET].sum()
    outflow = flux[m.kind == OUTLET].sum()
    info["inflow"] = float(inflow)
    info["outflow"] = float(outflow)
    info["mass_balance_error"] = float(abs(outflow - inflow) / inflow)
    walls = np.flatnonzero(m.kind == PIER)
    if len(walls):
        n_hat = m.S[walls] / np.linalg.norm(m.S[walls], axis=1)[:, None]
        un = np.abs((vel[m.owner[walls]] * n_hat).sum(axis=1))
        info["wall_normal_velocity_max"] = float(un.max() / u_inf)
    if lines is not None:
        info["wake_centreline_max_offsets"] = [round(float(ys[np.argmax(np.abs(ys - ys[0]))]
                                                       - ys[0]), 4) for _, ys in lines]
    return vel, info


# ------------------------------------------------------------------------------- mesh input
def _read_cells(domain: Domain, msh_path, mesh_size, near_size):
    """(points (Np, 3), [(meshio type, conn)]) of the top-dimension cells."""
    import meshio

    if msh_path is None:
        if mesh_size is None:
            raise UserError("builtin: give msh_path or mesh_size")
        mesh = mesh_domain(domain, mesh_size, near_size=near_size).mesh
        where = "builtin mesh"
    else:
        path = Path(msh_path)
        where = str(path)
        if not path.is_file():
            raise UserError(f"{path}: no such mesh file")
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshio prints a blank line
                mesh = meshio.read(path)
        except Exception as exc:  # noqa: BLE001 - meshio raises many types for a bad file
            raise UserError(f"{path}: not a readable gmsh mesh ({exc})") from None
    blocks = [(b.type, b.data) for b in mesh.cells
              if b.type in ("wedge", "hexahedron")]
    if not blocks:
        blocks = [(b.type, b.data) for b in mesh.cells if b.type in ("triangle", "quad")]
    if not blocks:
        raise UserError(f"{where}: no triangle, quad, wedge or hexahedron cells")
    pts = np.asarray(mesh.points, dtype=float)
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    tol = tolerance(domain)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    if (abs(lo[0]) > tol or abs(lo[1]) > tol or abs(hi[0] - domain.length) > tol
            or abs(hi[1] - domain.width) > tol):
        raise UserError(f"{where}: the mesh spans {hi[0] - lo[0]:g} × {hi[1] - lo[1]:g} m "
                        f"but the domain is {domain.length:g} × {domain.width:g} m")
    three_d = blocks[0][0] in ("wedge", "hexahedron")
    if domain.height is not None and not three_d:
        raise UserError(f"{where}: the mesh is 2D but the domain has a height "
                        f"({domain.height:g} m); mesh it with the height")
    if domain.height is not None and abs(hi[2] - lo[2] - domain.height) > tol:
        raise UserError(f"{where}: the mesh is {hi[2] - lo[2]:g} m high but the domain "
                        f"height is {domain.height:g} m")
    return pts, blocks, where


def _plane_blocks(pts, blocks):
    """Plane cells for the FV solve, and for 3D cells the plane cell of each 3D cell."""
    if blocks[0][0] in ("triangle", "quad"):
        return pts[:, :2], [c for _, c in blocks], None
    from scipy.spatial import cKDTree

    zmin = pts[:, 2].min()
    ztol = 1e-9 * max(1.0, np.ptp(pts[:, 2]))
    base, cent3 = [], []
    for t, c in blocks:
        k = 3 if t == "wedge" else 4
        bottom = c[:, :k]
        on_bed = np.all(np.abs(pts[bottom, 2] - zmin) < ztol, axis=1)
        base.append(bottom[on_bed])
        cent3.append(pts[c][:, :, :2].mean(axis=1))
    plane = [b for b in base if len(b)]
    base_cent = np.concatenate([pts[b][:, :, :2].mean(axis=1) for b in plane])
    dist, col = cKDTree(base_cent).query(np.concatenate(cent3))
    if np.any(dist > 1e-6 * max(1.0, np.ptp(pts[:, 0]))):
        raise UserError("builtin: the 3D mesh is not a layered extrusion of a plane mesh")
    return pts[:, :2], plane, col


def _grid(pts, blocks):
    import pyvista as pv

    vtk = {"triangle": pv.CellType.TRIANGLE, "quad": pv.CellType.QUAD,
           "wedge": pv.CellType.WEDGE, "hexahedron": pv.CellType.HEXAHEDRON}
    cells, types = [], []
    for t, c in blocks:
        cells.append(np.column_stack([np.full(len(c), c.shape[1]), c]).ravel())
        types.append(np.full(len(c), vtk[t], dtype=np.uint8))
    return pv.UnstructuredGrid(np.concatenate(cells), np.concatenate(types), pts)


def _centroids_of(grid) -> np.ndarray:
    return np.asarray(grid.cell_centers().points, dtype=float)


# ------------------------------------------------------------------------------------- API
def _check_options(profile: str, profile_a: float, wake, domain: Domain) -> None:
    if profile not in PROFILES:
        raise UserError(f"builtin: profile must be one of {', '.join(PROFILES)}, got "
                        f"{profile!r}")
    if profile == "inverse-c" and domain.height is None:
        raise UserError("builtin: profile 'inverse-c' needs a 3D domain (a height)")
    if profile == "inverse-c" and not 0 <= profile_a < 1:
        raise UserError(f"builtin: profile_a must be in [0, 1), got {profile_a}")
    if wake is not None and not isinstance(wake, WakeParams):
        raise UserError(f"builtin: wake must be WakeParams or None, got {type(wake).__name__}")


class BuiltinSolver:
    """The builtin solver on one mesh, for many wakes: the mesh is read, its FV geometry
    and the potential's operators and LU built once (`solve_builtin` is one solve of it;
    the wake calibration solves hundreds). Arguments as `solve_builtin`."""

    def __init__(self, domain: Domain, msh_path=None, mesh_size: float | None = None,
                 near_size: float | None = None, progress=None):
        t0, c0 = time.perf_counter(), time.process_time()
        say = progress or (lambda _msg: None)
        self.domain = domain.validate()
        self.msh_path, self.mesh_size, self.near_size = msh_path, mesh_size, near_size
        say("mesh")
        pts, blocks, where = _read_cells(domain, msh_path, mesh_size, near_size)
        self.mesh_seconds = time.perf_counter() - t0     # meshing in memory, or the file read
        self.mesh_cpu_seconds = time.process_time() - c0
        xy, plane, column = _plane_blocks(pts, blocks)
        say("geometry")
        self.m = _fv_mesh(xy, plane, domain, where)
        if column is not None and domain.height is None:  # a one-cell slab for a 2D domain
            column = None
            pts = np.column_stack([xy, np.zeros(len(xy))])
            blocks = [("triangle" if c.shape[1] == 3 else "quad", c) for c in plane]
        self.column = column
        self.grid = _grid(pts, blocks)
        self.potential = _Potential(self.m, domain.inlet_speed)
        self.setup_seconds = time.perf_counter() - t0

    def solve(self, wake: WakeParams | None = CALIBRATED_WAKE, profile: str = "uniform",
              profile_a: float = INVERSE_C_A, progress=None) -> FlowField:
        """The flow field for `wake` (see `solve_builtin`)."""
        t0 = time.perf_counter()
        say = progress or (lambda _msg: None)
        domain, m, grid, column = self.domain, self.m, self.grid, self.column
        _check_options(profile, profile_a, wake, domain)
        say("solve")
        vel2, info = solve_plane(m, domain, wake, self.potential)
        if column is None:
            vel = np.column_stack([vel2, np.zeros(len(vel2))])
        else:
            z = _centroids_of(grid)[:, 2]
            f = (inverse_c_factor(z, domain.height, profile_a) if profile == "inverse-c"
                 else np.ones(len(z)))
            vel = np.column_stack([vel2[column] * f[:, None], np.zeros(len(z))])
        if column is None and not np.asarray(grid.points)[:, 2].any():
            points = np.column_stack([m.centroid, np.zeros(len(m.centroid))])  # a plane at z = 0
        else:
            points = _centroids_of(grid)
            if column is None:
                points[:, :2] = m.centroid
        dom = {"length": domain.length, "width": domain.width}
        if domain.height is not None:
            dom["height"] = domain.height
        meta = {
            "source": "builtin", "ndim": domain.ndim, "inlet_speed": domain.inlet_speed,
            "piers": [{"x": p.x, "y": p.y, "d": p.d} for p in domain.piers], "domain": dom,
            "layout": domain.layout, "wake": None if wake is None else asdict(wake),
            "wake_cd_effective": None if wake is None else
            [round(float(c), 6) for c in pier_drag_coefficients(domain, wake)],
            "profile": profile, "profile_a": profile_a if profile == "inverse-c" else None,
            "n_cells": int(grid.n_cells), "n_plane_cells": len(m.area),
            "mesh": None if self.msh_path is None else str(self.msh_path),
            "mesh_size": self.mesh_size, "near_size": self.near_size,
            **info, "seconds": round(self.setup_seconds + time.perf_counter() - t0, 3),
        }
        say("done")
        log.info("builtin: %d cells, mass balance %.2e, %.2f s", grid.n_cells,
                 info["mass_balance_error"], meta["seconds"])
        return FlowField(points, vel, meta, mesh=grid)


def solve_builtin(domain: Domain, msh_path=None, mesh_size: float | None = None,
                  near_size: float | None = None, wake: WakeParams | None = CALIBRATED_WAKE,
                  profile: str = "uniform", progress=None,
                  profile_a: float = INVERSE_C_A) -> FlowField:
    """The built-in flow field (potential flow + mass-conserving wakes) on the gmsh mesh.

    Reads `msh_path` (from `cfd.mesh.mesh_domain`) or meshes in memory with `mesh_size`
    (and `near_size`). `wake` defaults to CALIBRATED_WAKE (as the CLI and the workflow);
    `WakeParams()` is the textbook law, `wake=None` pure potential flow. `profile`
    "inverse-c" scales the layers of a 3D domain by `inverse_c_factor` (a = `profile_a`).
    `progress`, if given, is called with a short message per stage. Returns the canonical
    FlowField: velocity as cell data on the mesh cells (w = 0).
    """

    domain.validate()
    _check_options(profile, profile_a, wake, domain)
    solver = BuiltinSolver(domain, msh_path, mesh_size, near_size, progress=progress)
    return solver.solve(wake, profile=profile, profile_a=profile_a, progress=progress)
