"""Compiled kernels (numba) of the builtin solver's large meshes (above `ND_ABOVE` cells,
`cfd.builtin`): the finite-volume operators applied face by face instead of as sparse
matrices, and the two-point matrix assembled straight into compressed columns.

Faces come as `cfd.builtin._Potential` keeps them: the interior faces first (owner `P`,
neighbour `N`), then the outlet faces (owner only; φ = 0 on the face); each operator is one
pass over them, in face order. The mesh's cells and faces (`plane_faces`) and the nested
dissection's parts (`bisection_parts`, `separator_heights`) are here too. Compiled once per
machine (``cache=True``); loaded at the first large mesh (`pierpath.ground.lazy`), so the
workflow's meshes never import numba here.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def lsq_gradient(phi, P, N, n_inner, kP, kN, n_cells):
    """G·φ, the least-squares cell gradient (n_cells, 2) without its Neumann rows: each
    interior face adds kP·(φ_N − φ_P) to its owner and kN·(φ_N − φ_P) to its neighbour, each
    outlet face −kP·φ_P to its owner."""
    g = np.zeros((n_cells, 2))
    for f in range(n_inner):
        p, q = P[f], N[f]
        dphi = phi[q] - phi[p]
        g[p, 0] += kP[f, 0] * dphi
        g[p, 1] += kP[f, 1] * dphi
        g[q, 0] += kN[f, 0] * dphi
        g[q, 1] += kN[f, 1] * dphi
    for f in range(n_inner, len(P)):
        p = P[f]
        g[p, 0] -= kP[f, 0] * phi[p]
        g[p, 1] -= kP[f, 1] * phi[p]
    return g


@njit(cache=True)
def face_fluxes(phi, g, P, N, n_inner, coef, lam, T):
    """C·φ + K·φ on the interior and outlet faces: the two-point flux coef·(φ_N − φ_P) (−coef·φ_P
    on the outlet) plus the non-orthogonal correction T·(λ·g_P + (1 − λ)·g_N), g = G·φ."""
    flux = np.empty(len(P))
    for f in range(n_inner):
        p, q = P[f], N[f]
        a, b = lam[f], 1.0 - lam[f]
        gx = a * g[p, 0] + b * g[q, 0]
        gy = a * g[p, 1] + b * g[q, 1]
        flux[f] = coef[f] * (phi[q] - phi[p]) + T[f, 0] * gx + T[f, 1] * gy
    for f in range(n_inner, len(P)):
        p = P[f]
        flux[f] = -coef[f] * phi[p] + T[f, 0] * g[p, 0] + T[f, 1] * g[p, 1]
    return flux


@njit(cache=True)
def apply_operator(phi, P, N, n_inner, kP, kN, coef, lam, T):
    """A·φ = Dv·(C·φ + K·φ): the `divergence` of the `face_fluxes` of `lsq_gradient`."""
    g = lsq_gradient(phi, P, N, n_inner, kP, kN, len(phi))
    return divergence(face_fluxes(phi, g, P, N, n_inner, coef, lam, T), P, N, n_inner, len(phi))


@njit(cache=True)
def divergence(flux, P, N, n_inner, n_cells):
    """Dv·F: each face's flux leaves its owner and enters its neighbour."""
    out = np.zeros(n_cells)
    for f in range(len(P)):
        out[P[f]] += flux[f]
    for f in range(n_inner):
        out[N[f]] -= flux[f]
    return out


@njit(cache=True)
def two_point_csc(P, N, n_inner, coef, inv, n_cells):
    """(data, indices, indptr) of the symmetric two-point matrix Dv·C in single precision,
    renumbered by `inv` (cell → position), rows sorted within each column: −coef on both
    cells' diagonals (the owner's only on outlet faces), +coef between neighbours."""
    owned, neighboured = np.zeros(n_cells), np.zeros(n_cells)
    for f in range(len(P)):
        owned[P[f]] += coef[f]
    for f in range(n_inner):
        neighboured[N[f]] += coef[f]
    indptr = np.ones(n_cells + 1, dtype=np.int32)
    indptr[0] = 0
    for f in range(n_inner):
        indptr[inv[P[f]] + 1] += 1
        indptr[inv[N[f]] + 1] += 1
    for j in range(n_cells):
        indptr[j + 1] += indptr[j]
    fill = indptr[:-1].copy()
    indices = np.empty(indptr[-1], dtype=np.int32)
    data = np.empty(indptr[-1], dtype=np.float32)
    for i in range(n_cells):
        j = inv[i]
        indices[fill[j]] = j
        data[fill[j]] = -(owned[i] + neighboured[i])
        fill[j] += 1
    for f in range(n_inner):
        a, b = inv[P[f]], inv[N[f]]
        indices[fill[a]] = b
        data[fill[a]] = coef[f]
        fill[a] += 1
        indices[fill[b]] = a
        data[fill[b]] = coef[f]
        fill[b] += 1
    for j in range(n_cells):
        for k in range(indptr[j] + 1, indptr[j + 1]):
            row, value = indices[k], data[k]
            m = k - 1
            while m >= indptr[j] and indices[m] > row:
                indices[m + 1] = indices[m]
                data[m + 1] = data[m]
                m -= 1
            indices[m + 1] = row
            data[m + 1] = value
    return data, indices, indptr


@njit(cache=True, error_model="numpy")
def _turn_and_centre(nodes, cell_ptr, conn):
    """`plane_faces`' cells: each turned counter-clockwise in `conn` (in place), then its
    centroid and area by the shoelace formula, summed in numpy's order."""
    n_cells = len(cell_ptr) - 1
    centroid = np.empty((n_cells, 2))
    area = np.empty(n_cells)
    for c in range(n_cells):
        s, e = cell_ptr[c], cell_ptr[c + 1]
        for turn in range(2):
            a2, cx, cy = 0.0, 0.0, 0.0
            for k in range(s, e):
                i, j = conn[k], conn[k + 1 if k + 1 < e else s]
                cross = nodes[i, 0] * nodes[j, 1] - nodes[j, 0] * nodes[i, 1]
                a2 += cross
                cx += (nodes[i, 0] + nodes[j, 0]) * cross
                cy += (nodes[i, 1] + nodes[j, 1]) * cross
            if turn == 0 and a2 < 0:
                for k in range((e - s) // 2):      # reversed: counter-clockwise
                    conn[s + k], conn[e - 1 - k] = conn[e - 1 - k], conn[s + k]
            else:
                break
        centroid[c, 0] = cx / (3.0 * a2)
        centroid[c, 1] = cy / (3.0 * a2)
        area[c] = 0.5 * a2
    return centroid, area


@njit(cache=True, error_model="numpy")
def plane_faces(nodes, cell_ptr, cell_nodes):
    """Cells and faces of a plane polygon mesh (cell c has nodes cell_nodes[cell_ptr[c]:
    cell_ptr[c + 1]]), as `cfd.builtin._plane_geometry` computes them with numpy: each cell
    turned counter-clockwise, its centroid and area (shoelace), then its edges matched into
    faces in the order of a stable sort by (lower node, higher node). Returns (centroid,
    area, owner, neighbour (−1 on the boundary), face midpoint, face normal S (outward from
    the owner, |S| = length), the largest number of cells sharing one edge). A zero-area cell
    gets a NaN or infinite centroid, as with numpy (`error_model="numpy"`), and is refused by
    the caller."""
    n_nodes = len(nodes)
    conn = cell_nodes.copy()
    n_cells = len(cell_ptr) - 1
    centroid, area = _turn_and_centre(nodes, cell_ptr, conn)
    n_edges = len(conn)
    lo_start = np.zeros(n_nodes + 1, dtype=np.int64)
    edge_a = np.empty(n_edges, dtype=np.int64)
    edge_b = np.empty(n_edges, dtype=np.int64)
    edge_cell = np.empty(n_edges, dtype=np.int64)
    for c in range(n_cells):
        s, e = cell_ptr[c], cell_ptr[c + 1]
        for k in range(s, e):
            edge_a[k], edge_b[k], edge_cell[k] = conn[k], conn[k + 1 if k + 1 < e else s], c
            lo_start[min(edge_a[k], edge_b[k]) + 1] += 1
    for v in range(n_nodes):
        lo_start[v + 1] += lo_start[v]
    fill = lo_start[:-1].copy()
    order = np.empty(n_edges, dtype=np.int64)
    for k in range(n_edges):                     # counting sort by the lower node, stable
        v = min(edge_a[k], edge_b[k])
        order[fill[v]] = k
        fill[v] += 1
    for v in range(n_nodes):                     # then by the higher node, stable
        for m in range(lo_start[v] + 1, lo_start[v + 1]):
            k = order[m]
            hi = max(edge_a[k], edge_b[k])
            t = m - 1
            while t >= lo_start[v] and max(edge_a[order[t]], edge_b[order[t]]) > hi:
                order[t + 1] = order[t]
                t -= 1
            order[t + 1] = k
    owner = np.empty(n_edges, dtype=np.int64)
    neigh = np.empty(n_edges, dtype=np.int64)
    first = np.empty(n_edges, dtype=np.int64)
    n_faces, shared = 0, 1
    m = 0
    while m < n_edges:
        k = order[m]
        key_lo, key_hi = min(edge_a[k], edge_b[k]), max(edge_a[k], edge_b[k])
        run = 1
        while (m + run < n_edges and min(edge_a[order[m + run]], edge_b[order[m + run]]) == key_lo
               and max(edge_a[order[m + run]], edge_b[order[m + run]]) == key_hi):
            run += 1
        shared = max(shared, run)
        first[n_faces] = k
        owner[n_faces] = edge_cell[k]
        neigh[n_faces] = edge_cell[order[m + 1]] if run == 2 else -1
        n_faces += 1
        m += run
    mid = np.empty((n_faces, 2))
    S = np.empty((n_faces, 2))
    for f in range(n_faces):
        a, b = edge_a[first[f]], edge_b[first[f]]
        S[f, 0] = nodes[b, 1] - nodes[a, 1]
        S[f, 1] = -(nodes[b, 0] - nodes[a, 0])
        mid[f, 0] = 0.5 * (nodes[a, 0] + nodes[b, 0])
        mid[f, 1] = 0.5 * (nodes[a, 1] + nodes[b, 1])
    return (centroid, area, owner[:n_faces], neigh[:n_faces], mid, S, shared)


@njit(cache=True)
def bisection_parts(ux, uy, by_x, by_y, levels, span0, span1):
    """The part of each cell after `levels` median bisections (`cfd.builtin.nested_dissection`):
    each part is cut across the longer side of its box, the cells below the median of that
    side going to part 2p, the rest to 2p + 1 (a cell at the median value goes where its
    place in the sorted order puts it). `by_x` and `by_y` order the cells by x and by y;
    both are kept sorted within each part, with the coordinates beside them, so every level
    is a few sequential passes (the primary order is already split, the other one stably
    partitioned), not a sort."""
    n = len(ux)
    cells = np.empty((2, n), dtype=np.int64)        # [order] -> cells
    coords = np.empty((2, 2, n))                    # [order, axis] -> coordinates
    for k in range(n):
        cells[0, k], cells[1, k] = by_x[k], by_y[k]
        coords[0, 0, k], coords[0, 1, k] = ux[by_x[k]], uy[by_x[k]]
        coords[1, 0, k], coords[1, 1, k] = ux[by_y[k]], uy[by_y[k]]
    spare_cells = np.empty(n, dtype=np.int64)
    spare = np.empty((2, n))
    tied_low = np.zeros(n, dtype=np.bool_)
    starts = np.zeros(1, dtype=np.int64)
    codes = np.zeros(1, dtype=np.int64)
    for _ in range(levels):
        new_starts = np.empty(2 * len(starts), dtype=np.int64)
        new_codes = np.empty(2 * len(starts), dtype=np.int64)
        for p in range(len(starts)):
            s = starts[p]
            e = starts[p + 1] if p + 1 < len(starts) else n
            half = s + (e - s) // 2
            new_starts[2 * p], new_starts[2 * p + 1] = s, half
            new_codes[2 * p], new_codes[2 * p + 1] = 2 * codes[p], 2 * codes[p] + 1
            if half == e:                          # an empty part
                continue
            ex = (coords[0, 0, e - 1] - coords[0, 0, s]) * span0
            ey = (coords[1, 1, e - 1] - coords[1, 1, s]) * span1
            axis = 1 if ey > ex else 0
            threshold = coords[axis, axis, half]
            for k in range(half - 1, s - 1, -1):    # cells at the median in the lower half
                if coords[axis, axis, k] != threshold:
                    break
                tied_low[cells[axis, k]] = True
            other = 1 - axis
            low, high = s, half
            for k in range(s, e):
                v = coords[other, axis, k]
                below = v < threshold
                if v == threshold:
                    below = tied_low[cells[other, k]]
                    tied_low[cells[other, k]] = False
                at = low if below else high
                spare_cells[at] = cells[other, k]
                spare[0, at], spare[1, at] = coords[other, 0, k], coords[other, 1, k]
                if below:
                    low += 1
                else:
                    high += 1
            for k in range(s, e):
                cells[other, k] = spare_cells[k]
                coords[other, 0, k], coords[other, 1, k] = spare[0, k], spare[1, k]
        starts, codes = new_starts, new_codes
    part = np.empty(n, dtype=np.int64)
    for p in range(len(starts)):
        e = starts[p + 1] if p + 1 < len(starts) else n
        for k in range(starts[p], e):
            part[cells[0, k]] = codes[p]
    return part


@njit(cache=True)
def separator_heights(part, i, j):
    """Per cell, 0 inside a leaf part, else 1 + the bit of the highest cut that one of its
    matrix edges (i[k], j[k]) crosses with it on the cut's first side (its separator)."""
    height = np.zeros(len(part), dtype=np.int64)
    for k in range(len(i)):
        a, b = i[k], j[k]
        cut = part[a] ^ part[b]
        if cut == 0:
            continue
        bit = 0
        while cut >> (bit + 1):
            bit += 1
        first = a if ((part[a] >> bit) & 1) == 0 else b
        height[first] = max(height[first], bit + 1)
    return height


@njit(cache=True)
def _inverse_times(mxx, mxy, myy, c, vx, vy):
    """M⁻¹_c·(vx, vy) for the symmetric 2×2 matrix M_c = [[mxx, mxy], [mxy, myy]]_c."""
    det = mxx[c] * myy[c] - mxy[c] * mxy[c]
    return (myy[c] * vx - mxy[c] * vy) / det, (-mxy[c] * vx + mxx[c] * vy) / det


@njit(cache=True)
def lsq_coefficients(centroid, mid, S, owner, neigh, neumann, fid, n_cells):
    """The least-squares gradient's per-face coefficients (`cfd.builtin._lsq_gradient`): each
    cell's 2×2 normal matrix M, summed over its faces from the rows r = d/|d| (d from the
    cell to the neighbour's centroid, or to the face midpoint on the boundary) and, on
    Neumann faces, the unit normal n; then kP = M⁻¹_P·d/|d|² on the faces `fid` (interior
    first, then outlet), kN = M⁻¹_N·d/|d|² on the interior ones, kq = M⁻¹_P·n on the
    Neumann faces (in face order)."""
    nf = len(owner)
    mxx, mxy, myy = np.zeros(n_cells), np.zeros(n_cells), np.zeros(n_cells)
    w = np.empty((nf, 2))                       # d/|d|²
    unit = np.empty((nf, 2))                    # the row r
    for f in range(nf):
        p, q = owner[f], neigh[f]
        ox, oy = (centroid[q, 0], centroid[q, 1]) if q >= 0 else (mid[f, 0], mid[f, 1])
        dx, dy = ox - centroid[p, 0], oy - centroid[p, 1]
        dist2 = dx * dx + dy * dy
        w[f, 0], w[f, 1] = dx / dist2, dy / dist2
        if neumann[f]:
            length = np.sqrt(S[f, 0] * S[f, 0] + S[f, 1] * S[f, 1])
            rx, ry = S[f, 0] / length, S[f, 1] / length
        else:
            dist = np.sqrt(dist2)
            rx, ry = dx / dist, dy / dist
        unit[f, 0], unit[f, 1] = rx, ry
        for c in (p, q):
            if c >= 0:
                mxx[c] += rx * rx
                mxy[c] += rx * ry
                myy[c] += ry * ry
    kP = np.empty((len(fid), 2))
    for k in range(len(fid)):
        f = fid[k]
        kP[k, 0], kP[k, 1] = _inverse_times(mxx, mxy, myy, owner[f], w[f, 0], w[f, 1])
    kN = np.empty(((neigh >= 0).sum(), 2))
    kq = np.empty((neumann.sum(), 2))
    a = b = 0
    for f in range(nf):
        if neigh[f] >= 0:
            kN[a, 0], kN[a, 1] = _inverse_times(mxx, mxy, myy, neigh[f], w[f, 0], w[f, 1])
            a += 1
        elif neumann[f]:
            kq[b, 0], kq[b, 1] = _inverse_times(mxx, mxy, myy, owner[f], unit[f, 0], unit[f, 1])
            b += 1
    return kP, kN, kq
