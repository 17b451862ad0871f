"""Membrane geometry kernels: closest point on a triangle, the active region, clipped areas,
the enclosed volume, ray crossings.

A membrane is a set of nodes (point masses, node_pos (M, 3) [m]) joined into triangles (tri
(T, 3) node indices). Geometry (SI units):

* closest point q of a point p on triangle (a, b, c), with its barycentric weights
  (wa, wb, wc) and region: 0 face, 1–3 vertex a, b, c, 4 edge ab, 5 edge bc, 6 edge ca
  (Ericson, Real-Time Collision Detection, 5.1.5);
* the active region: between the platens, and between the y walls when they bound it
  (region_bounds: lo = (ylo, zlo), hi = (yhi, zhi) [m] from the walls' positions, ±inf for y when
  the y walls do not bound it);
* the part of a triangle inside the active region (the triangle clipped to it,
  Sutherland–Hodgman): its area vector A [m²] (outward) and ∫x·n_x dA over it [m³];
* the volume enclosed by the membrane, the platens (and the y walls): V = Σ_t ∫x·n_x dA [m³],
  by the divergence theorem with the field (x, 0, 0), whose flux through those walls is zero;
* a point is enclosed by a sheet that extends beyond it when the ray from it along +x or −x
  crosses an odd number of the sheet's triangles, however the sheet folds.

Every sum runs in a fixed order (the enclosed volume in triangle order), so results do not depend
on the thread count.
"""

import math

import numpy as np
from numba import njit, prange

from . import FASTMATH
from .laws import cross


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _dot(ax, ay, az, bx, by, bz):
    return ax * bx + ay * by + az * bz


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def closest_on_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point q of triangle (a, b, c) to p: (qx, qy, qz, wa, wb, wc, region), see the module doc."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    d1 = _dot(abx, aby, abz, px - ax, py - ay, pz - az)
    d2 = _dot(acx, acy, acz, px - ax, py - ay, pz - az)
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 1.0, 0.0, 0.0, 1
    d3 = _dot(abx, aby, abz, px - bx, py - by, pz - bz)
    d4 = _dot(acx, acy, acz, px - bx, py - by, pz - bz)
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, 0.0, 1.0, 0.0, 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, 1.0 - v, v, 0.0, 4
    d5 = _dot(abx, aby, abz, px - cx, py - cy, pz - cz)
    d6 = _dot(acx, acy, acz, px - cx, py - cy, pz - cz)
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, 0.0, 0.0, 1.0, 3
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, 1.0 - w, 0.0, w, 6
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), 0.0, 1.0 - w, w, 5
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, 1.0 - v - w, v, w, 0


@njit(cache=True, inline="always", error_model="numpy")
def _scalar_bounds(lo, hi, use_y):
    """(ylo, yhi, zlo, zhi) of the region from lo = (ylo, zlo), hi = (yhi, zhi); ±inf for y unless use_y."""
    return (lo[0] if use_y else -np.inf), (hi[0] if use_y else np.inf), lo[1], hi[1]


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _clip(poly, count, axis, bound, keep_above, out):
    """Sutherland–Hodgman: the part of the convex polygon poly[:count] with x_axis ≥ bound
    (keep_above) or ≤ bound, into out; returns its vertex count. (Indexed element by element:
    row views of the arrays would be reference-counted objects in the loop, ten times slower.)"""
    m = 0
    for k in range(count):
        j = (k + 1) % count
        sp = (poly[k, axis] - bound) if keep_above else (bound - poly[k, axis])
        sq = (poly[j, axis] - bound) if keep_above else (bound - poly[j, axis])
        if sp >= 0.0:
            out[m, 0], out[m, 1], out[m, 2] = poly[k, 0], poly[k, 1], poly[k, 2]
            m += 1
        if (sp >= 0.0) != (sq >= 0.0):
            f = sp / (sp - sq)
            for d in range(3):
                out[m, d] = poly[k, d] + f * (poly[j, d] - poly[k, d])
            m += 1
    return m


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def clipped_area(node_pos, tri, t, ylo, yhi, zlo, zhi, scratch):
    """(A, ∫x·nx dA) of the part of triangle t inside the active region: its area vector A [m²]
    (outward) and the integral of x·n_x over it [m³] (x is linear on the triangle, so each fan
    triangle contributes A_x times the mean x of its corners). scratch: (T, 16, 3) work space of
    the clipping (no allocation in the loops). Bounds ylo, yhi, zlo, zhi [m] (±inf: unbounded)."""
    a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
    xa, ya, za = node_pos[a, 0], node_pos[a, 1], node_pos[a, 2]
    xb, yb, zb = node_pos[b, 0], node_pos[b, 1], node_pos[b, 2]
    xc, yc, zc = node_pos[c, 0], node_pos[c, 1], node_pos[c, 2]
    z0, z1, y0, y1 = min(za, zb, zc), max(za, zb, zc), min(ya, yb, yc), max(ya, yb, yc)
    if zlo <= z0 and z1 <= zhi and ylo <= y0 and y1 <= yhi:  # most triangles: wholly inside
        ax, ay, az = cross(xb - xa, yb - ya, zb - za, xc - xa, yc - ya, zc - za)
        return 0.5 * ax, 0.5 * ay, 0.5 * az, 0.5 * ax * (xa + xb + xc) / 3.0
    if z1 < zlo or z0 > zhi or y1 < ylo or y0 > yhi:  # wholly beyond one bound
        return 0.0, 0.0, 0.0, 0.0
    poly = scratch[t, :8]
    work = scratch[t, 8:]
    for k in range(3):
        n = tri[t, k]
        poly[k, 0], poly[k, 1], poly[k, 2] = node_pos[n, 0], node_pos[n, 1], node_pos[n, 2]
    m = _clip(poly, 3, 2, zlo, True, work)
    m = _clip(work, m, 2, zhi, False, poly)
    m = _clip(poly, m, 1, ylo, True, work)  # (an infinite bound keeps the polygon as it is)
    m = _clip(work, m, 1, yhi, False, poly)
    sx = sy = sz = ix = 0.0
    for k in range(1, m - 1):
        ux, uy, uz = poly[k, 0] - poly[0, 0], poly[k, 1] - poly[0, 1], poly[k, 2] - poly[0, 2]
        vx, vy, vz = poly[k + 1, 0] - poly[0, 0], poly[k + 1, 1] - poly[0, 1], poly[k + 1, 2] - poly[0, 2]
        ax, ay, az = cross(ux, uy, uz, vx, vy, vz)
        sx += 0.5 * ax
        sy += 0.5 * ay
        sz += 0.5 * az
        ix += 0.5 * ax * (poly[0, 0] + poly[k, 0] + poly[k + 1, 0]) / 3.0
    return sx, sy, sz, ix


@njit(cache=True, inline="always", error_model="numpy")
def region_bounds(wall_pos, region):
    """((ylo, zlo), (yhi, zhi), use_y) of the active region from the bounding walls' positions;
    region = wall indices (y-, y+, z-, z+), -1 for an unbounded axis."""
    lo = np.empty(2)
    hi = np.empty(2)
    use_y = region[0] >= 0
    lo[0] = wall_pos[region[0]] if use_y else -np.inf
    hi[0] = wall_pos[region[1]] if use_y else np.inf
    lo[1] = wall_pos[region[2]]
    hi[1] = wall_pos[region[3]]
    return lo, hi, use_y


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def enclosed_volume(node_pos, tri, lo, hi, use_y, scratch):
    """Σ over triangles of ∫ x·n_x dA inside the active region [m³]: the volume enclosed by the
    membrane, the platens (and the y walls), by the divergence theorem with the field (x, 0, 0),
    whose flux through those walls is zero. The triangles are clipped in parallel and summed in
    triangle order (the same sum for any thread count)."""
    part = np.empty(tri.shape[0])
    ylo, yhi, zlo, zhi = _scalar_bounds(lo, hi, use_y)
    for t in prange(tri.shape[0]):
        _, _, _, ix = clipped_area(node_pos, tri, t, ylo, yhi, zlo, zhi, scratch)
        part[t] = ix
    v = 0.0
    for t in range(tri.shape[0]):
        v += part[t]
    return v


@njit(cache=True, inline="always", error_model="numpy")
def _grid_index(x, lo, cell, dim):
    return min(max(int(math.floor((x - lo) / cell)), 0), dim - 1)


@njit(cache=True, parallel=True, error_model="numpy")
def ray_crossings(points, direction, node_pos, tri, tri_mask, counts):
    """counts[i] = how many triangles t (tri_mask[t]) the ray from points[i] along +x (direction
    = 1) or −x (−1) crosses. A point is enclosed by a sheet that extends beyond it when the count
    is odd, however the sheet folds. The crossing test is the point-in-triangle test of the
    projection on the y–z plane, half-open (an edge belongs to one side only, so that a ray
    through a shared edge counts once).

    Only the triangles whose y–z box holds the point can be crossed: the triangles are binned on
    a y–z grid of cells as large as the largest box (each box in at most 2 × 2 cells), and each
    point tests those of its cell."""
    nt = tri.shape[0]
    box = np.empty((nt, 4))
    ylo = zlo = np.inf
    yhi = zhi = -np.inf
    size = 0.0
    for t in range(nt):
        if not tri_mask[t]:
            continue
        a, b, e = tri[t, 0], tri[t, 1], tri[t, 2]
        box[t, 0] = min(node_pos[a, 1], node_pos[b, 1], node_pos[e, 1])
        box[t, 1] = max(node_pos[a, 1], node_pos[b, 1], node_pos[e, 1])
        box[t, 2] = min(node_pos[a, 2], node_pos[b, 2], node_pos[e, 2])
        box[t, 3] = max(node_pos[a, 2], node_pos[b, 2], node_pos[e, 2])
        ylo, yhi = min(ylo, box[t, 0]), max(yhi, box[t, 1])
        zlo, zhi = min(zlo, box[t, 2]), max(zhi, box[t, 3])
        size = max(size, box[t, 1] - box[t, 0], box[t, 3] - box[t, 2])
    if not ylo <= yhi:  # no triangle
        counts[:] = 0
        return
    cell = max(size, 1e-300)
    while ((yhi - ylo) / cell + 1.0) * ((zhi - zlo) / cell + 1.0) > 4.0 * nt + 16.0:  # a few huge triangles
        cell *= 2.0
    ny = int((yhi - ylo) / cell) + 1
    nz = int((zhi - zlo) / cell) + 1
    start = np.zeros(ny * nz + 1, dtype=np.int64)
    for t in range(nt):
        if tri_mask[t]:
            for gy in range(_grid_index(box[t, 0], ylo, cell, ny), _grid_index(box[t, 1], ylo, cell, ny) + 1):
                for gz in range(_grid_index(box[t, 2], zlo, cell, nz), _grid_index(box[t, 3], zlo, cell, nz) + 1):
                    start[gy * nz + gz + 1] += 1
    for k in range(ny * nz):
        start[k + 1] += start[k]
    fill = start[:-1].copy()
    members = np.empty(start[ny * nz], dtype=np.int64)
    for t in range(nt):
        if tri_mask[t]:
            for gy in range(_grid_index(box[t, 0], ylo, cell, ny), _grid_index(box[t, 1], ylo, cell, ny) + 1):
                for gz in range(_grid_index(box[t, 2], zlo, cell, nz), _grid_index(box[t, 3], zlo, cell, nz) + 1):
                    members[fill[gy * nz + gz]] = t
                    fill[gy * nz + gz] += 1
    for i in prange(points.shape[0]):
        py, pz, px = points[i, 1], points[i, 2], points[i, 0]
        c = 0
        if ylo <= py <= yhi and zlo <= pz <= zhi:
            k = _grid_index(py, ylo, cell, ny) * nz + _grid_index(pz, zlo, cell, nz)
            for q in range(start[k], start[k + 1]):
                t = members[q]
                if py < box[t, 0] or py > box[t, 1] or pz < box[t, 2] or pz > box[t, 3]:
                    continue
                a, b, e = tri[t, 0], tri[t, 1], tri[t, 2]
                ay, az = node_pos[a, 1], node_pos[a, 2]
                by, bz = node_pos[b, 1], node_pos[b, 2]
                ey, ez = node_pos[e, 1], node_pos[e, 2]
                d = (by - ay) * (ez - az) - (bz - az) * (ey - ay)
                if d == 0.0:
                    continue
                # barycentric weights of the projected point
                wb = ((py - ay) * (ez - az) - (pz - az) * (ey - ay)) / d
                we = ((by - ay) * (pz - az) - (bz - az) * (py - ay)) / d
                wa = 1.0 - wb - we
                if wa < 0.0 or wb < 0.0 or we <= 0.0 or (wa == 0.0 and wb == 0.0):
                    continue
                x = wa * node_pos[a, 0] + wb * node_pos[b, 0] + we * node_pos[e, 0]
                if (x - px) * direction > 0.0:
                    c += 1
        counts[i] = c
