"""Membrane kernels: sphere–triangle contact, edge springs, pressure loads, node integration.

A membrane is a set of nodes (point masses) joined into triangles; the triangle edges are axial
springs and the triangles carry the confining pressure. Geometry and loads (SI units):

* closest point q of a sphere centre p on triangle (a, b, c), with its barycentric weights
  (wa, wb, wc) and region: 0 face, 1–3 vertex a, b, c, 4 edge ab, 5 edge bc, 6 edge ca
  (Ericson, Real-Time Collision Detection, 5.1.5);
* contact iff |p − q| < r: n = (p − q)/|p − q| (from the membrane to the sphere), un = r − |p − q|,
  the linear FrictPhys law of the walls (laws.contact_force) with the membrane as body 1; its
  reaction F goes to the three nodes as wa·F, wb·F, wc·F;
* one contact per touched *feature* of a sheet: a sphere over a shared edge or vertex gets its
  closest point on that edge/vertex from every triangle around it; only the first (in candidate
  order) counts, and an edge or vertex contact is dropped when a triangle that contains it is
  touched on its face (the face point is the nearer one of the same surface);
* edge spring between nodes i, j: f = k·(L − L0), force f·(xj − xi)/L on i (zero for L < L0 when
  tension-only);
* pressure σ on the part of a triangle inside the active region (between the platens, and between
  the y walls when they bound the region; the triangle is clipped to it): area vector A (outward),
  follower load F = −σ·A (none on a triangle turned inside out, A·d < 0), fixed-direction load F = −σ·(A·d)·d (d the triangle's initial outward
  normal: "σ3 times the area projected on the face plane"; the projection is signed, so that the
  layers of a fold in the membrane cancel and the resultant stays σ times the region's projected
  area however the membrane wrinkles); each node gets F/3;
* inward only (the follower mode and the sleeve): the pressure part P of a node's load is cut to
  its inward component along the node's face normal nf, P ← P − max(P·nf, 0)·nf. A mesh without
  bending stiffness cannot resist a fin: where the grains give way at a corner, the triangles next
  to a node on the ridge overhang, their follower loads sum outward, and the fin would grow
  without bound against springs that, at 40 N/m, carry a few per cent of a node's pressure load.

Every sum runs in a fixed order (per sphere over its candidates, per node over its edges,
triangles and contact slots), so results do not depend on the thread count.
"""

import math

import numpy as np
from numba import njit, prange

from . import FASTMATH
from .cells import cell_sort
from .laws import contact_force, cross, damp, pair_stiffness, rotate_shear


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


SNAP = 1e-9  # a barycentric weight below this is zero: the point is on the edge or vertex


@njit(cache=True, inline="always", error_model="numpy")
def snap_region(wa, wb, wc):
    """The region of a closest point from its weights, a weight below SNAP counting as zero, so
    that a point on a shared edge or vertex has the same feature from every triangle around it
    (round-off would otherwise make it a face point of one and an edge point of another)."""
    a = wa > SNAP
    b = wb > SNAP
    c = wc > SNAP
    if a and b and c:
        return 0
    if a and b:
        return 4
    if b and c:
        return 5
    if c and a:
        return 6
    if a:
        return 1
    return 2 if b else 3


@njit(cache=True, inline="always", error_model="numpy")
def _feature(tri, t, region):
    """Nodes (f0, f1) of the feature of triangle t in ``region`` (a vertex has f1 = -1; a face -1, -1)."""
    if region == 0:
        return -1, -1
    if region <= 3:
        return tri[t, region - 1], -1
    a = tri[t, region - 4]
    b = tri[t, (region - 3) % 3]
    return (a, b) if a < b else (b, a)


@njit(cache=True, inline="always", error_model="numpy")
def _has_node(tri, t, node):
    return tri[t, 0] == node or tri[t, 1] == node or tri[t, 2] == node


@njit(cache=True, inline="always", error_model="numpy")
def _covered(c, start, end, tri, cand_tri, cand_region):
    """True if the edge/vertex contact of candidate c is counted elsewhere (see the module doc)."""
    t = cand_tri[c]
    f0, f1 = _feature(tri, t, cand_region[c])
    for k in range(start, end):
        reg = cand_region[k]
        if k == c or reg < 0:
            continue
        t2 = cand_tri[k]
        if reg == 0:  # a face that contains the feature
            if _has_node(tri, t2, f0) and (f1 < 0 or _has_node(tri, t2, f1)):
                return True
            continue
        g0, g1 = _feature(tri, t2, reg)
        if f1 < 0 and g1 >= 0 and (g0 == f0 or g1 == f0):  # an edge through this vertex
            return True
        if k < c and g0 == f0 and g1 == f1:  # the same feature, from an earlier candidate
            return True
    return False


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _drop(c, cand_active, cand_react):
    """Candidate c is not a counted contact: no history, no reaction (the reactions of an
    inactive candidate are zero already: zeroed when it stopped touching, or at allocation)."""
    if cand_active[c]:
        cand_active[c] = 0
        for k in range(3):
            for d in range(3):
                cand_react[c, k, d] = 0.0


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _lump(c, wa, wb, wc, gx, gy, gz, cand_react):
    """The force G on the membrane of candidate c to the triangle's nodes by barycentric weights."""
    cand_react[c, 0, 0], cand_react[c, 0, 1], cand_react[c, 0, 2] = wa * gx, wa * gy, wa * gz
    cand_react[c, 1, 0], cand_react[c, 1, 1], cand_react[c, 1, 2] = wb * gx, wb * gy, wb * gz
    cand_react[c, 2, 0], cand_react[c, 2, 1], cand_react[c, 2, 2] = wc * gx, wc * gy, wc * gz


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _off_plane(px, py, pz, r, node_pos, a, b, e):
    """True if the point is farther than r from the plane of triangle (a, b, e) (no contact):
    (p − a)·m squared against r²·|m|², m = (b − a) × (e − a); a degenerate triangle (m = 0) is
    never rejected here."""
    ax, ay, az = node_pos[a, 0], node_pos[a, 1], node_pos[a, 2]
    mx, my, mz = cross(node_pos[b, 0] - ax, node_pos[b, 1] - ay, node_pos[b, 2] - az,
                       node_pos[e, 0] - ax, node_pos[e, 1] - ay, node_pos[e, 2] - az)
    h = (px - ax) * mx + (py - ay) * my + (pz - az) * mz
    return h * h > PLANE_MARGIN * r * r * (mx * mx + my * my + mz * mz)


PLANE_MARGIN = 1.0 + 1e-9  # the cheap rejections keep this relative margin over r, far above round-off


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def sphere_membrane(i, dt, pos, pos_at_build, vel, angvel, radius, material, young, poisson, tan_friction,
                    node_pos, node_moved, node_vel, tri, mem_material, cand_start, cand_tri, cand_dist, cand_region,
                    cand_geom, cand_shear, cand_normal, cand_active, cand_react):
    """Membrane contacts of sphere i with its candidate triangles; returns (F, T) on the sphere.

    cand_geom[c] = (qx, qy, qz, wa, wb, wc) is scratch; cand_react[c, k] is the force on node k of
    the triangle [N] (0 when the candidate is not a counted contact); cand_shear, cand_normal,
    cand_active are the contact history of the candidate (sphere, triangle).

    Most candidates are not touching, and two cheap tests skip their closest point. (1) The
    distance d from a sphere centre to a triangle changes by at most the centre's displacement
    plus the largest displacement of the triangle's nodes (every point of the triangle is a convex
    combination of its nodes), so with d0 = cand_dist[c] at the candidates' build,
    d ≥ d0 − |p − pos_at_build[i]| − max node_moved > r means no contact. (2) The distance to the
    triangle's plane exceeds r (_off_plane). Both only skip pairs the exact test finds apart.
    """
    fx = fy = fz = tx = ty = tz = 0.0
    start = cand_start[i]
    end = cand_start[i + 1]
    if start == end:
        return fx, fy, fz, tx, ty, tz
    px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
    r = radius[i]
    ex, ey, ez = px - pos_at_build[i, 0], py - pos_at_build[i, 1], pz - pos_at_build[i, 2]
    apart = PLANE_MARGIN * r + math.sqrt(ex * ex + ey * ey + ez * ez)
    for c in range(start, end):
        t = cand_tri[c]
        a, b, e = tri[t, 0], tri[t, 1], tri[t, 2]
        if (cand_dist[c] - max(node_moved[a], node_moved[b], node_moved[e]) > apart
                or _off_plane(px, py, pz, r, node_pos, a, b, e)):
            cand_region[c] = -1
            continue
        qx, qy, qz, wa, wb, wc, region = closest_on_triangle(
            px, py, pz, node_pos[a, 0], node_pos[a, 1], node_pos[a, 2], node_pos[b, 0], node_pos[b, 1], node_pos[b, 2],
            node_pos[e, 0], node_pos[e, 1], node_pos[e, 2])
        d2 = (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
        cand_region[c] = snap_region(wa, wb, wc) if d2 < r * r else -1
        cand_geom[c, 0], cand_geom[c, 1], cand_geom[c, 2] = qx, qy, qz
        cand_geom[c, 3], cand_geom[c, 4], cand_geom[c, 5] = wa, wb, wc
    ms = material[i]
    kn, ks = pair_stiffness(young[mem_material], r, poisson[mem_material], young[ms], r, poisson[ms])
    tan_phi = tan_friction[mem_material, ms]
    for c in range(start, end):
        region = cand_region[c]
        if region < 0 or (region > 0 and _covered(c, start, end, tri, cand_tri, cand_region)):
            _drop(c, cand_active, cand_react)
            continue
        t = cand_tri[c]
        a, b, e = tri[t, 0], tri[t, 1], tri[t, 2]
        qx, qy, qz = cand_geom[c, 0], cand_geom[c, 1], cand_geom[c, 2]
        wa, wb, wc = cand_geom[c, 3], cand_geom[c, 4], cand_geom[c, 5]
        dx, dy, dz = px - qx, py - qy, pz - qz
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dist > 1e-12 * r:
            nx, ny, nz = dx / dist, dy / dist, dz / dist
        else:  # the centre on the triangle: push along the inward normal
            ux, uy, uz = node_pos[b, 0] - node_pos[a, 0], node_pos[b, 1] - node_pos[a, 1], node_pos[b, 2] - node_pos[a, 2]
            vx, vy, vz = node_pos[e, 0] - node_pos[a, 0], node_pos[e, 1] - node_pos[a, 1], node_pos[e, 2] - node_pos[a, 2]
            nx, ny, nz = cross(ux, uy, uz, vx, vy, vz)
            norm = math.sqrt(nx * nx + ny * ny + nz * nz)
            nx, ny, nz = -nx / norm, -ny / norm, -nz / norm
        un = r - dist
        frictional = tan_phi != 0.0  # frictionless (the default): the normal force alone, no shear, no torque
        if frictional:
            if cand_active[c]:
                ox0, oy0, oz0 = cand_normal[c, 0], cand_normal[c, 1], cand_normal[c, 2]
                ax_, ay_, az_ = cross(ox0, oy0, oz0, nx, ny, nz)
                theta = 0.5 * dt * (ox0 * angvel[i, 0] + oy0 * angvel[i, 1] + oz0 * angvel[i, 2])
                fsx, fsy, fsz = rotate_shear(cand_shear[c, 0], cand_shear[c, 1], cand_shear[c, 2], ax_, ay_, az_,
                                             theta * ox0, theta * oy0, theta * oz0)
            else:
                fsx, fsy, fsz = 0.0, 0.0, 0.0
            lever = r - 0.5 * un
            bx_, by_, bz_ = cross(angvel[i, 0], angvel[i, 1], angvel[i, 2], -lever * nx, -lever * ny, -lever * nz)
            vmx = wa * node_vel[a, 0] + wb * node_vel[b, 0] + wc * node_vel[e, 0]
            vmy = wa * node_vel[a, 1] + wb * node_vel[b, 1] + wc * node_vel[e, 1]
            vmz = wa * node_vel[a, 2] + wb * node_vel[b, 2] + wc * node_vel[e, 2]
            vx = vel[i, 0] + bx_ - vmx
            vy = vel[i, 1] + by_ - vmy
            vz = vel[i, 2] + bz_ - vmz
            fsx, fsy, fsz, gx, gy, gz = contact_force(fsx, fsy, fsz, nx, ny, nz, un, vx, vy, vz, kn, ks, tan_phi, dt)
            cand_shear[c, 0], cand_shear[c, 1], cand_shear[c, 2] = fsx, fsy, fsz
            mx, my, mz = cross(nx, ny, nz, gx, gy, gz)
            tx += lever * mx
            ty += lever * my
            tz += lever * mz
        else:
            fn = kn * un
            gx, gy, gz = -fn * nx, -fn * ny, -fn * nz
        cand_normal[c, 0], cand_normal[c, 1], cand_normal[c, 2] = nx, ny, nz
        cand_active[c] = 1
        # (gx, gy, gz) is the force on the membrane (body 1); the sphere gets the opposite
        _lump(c, wa, wb, wc, gx, gy, gz, cand_react)
        fx -= gx
        fy -= gy
        fz -= gz
    return fx, fy, fz, tx, ty, tz


@njit(cache=True, inline="always", error_model="numpy")
def _scalar_bounds(lo, hi, use_y):
    """(ylo, yhi, zlo, zhi) of the region from lo = (ylo, zlo), hi = (yhi, zhi); ±inf for y unless use_y."""
    return (lo[0] if use_y else -np.inf), (hi[0] if use_y else np.inf), lo[1], hi[1]


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _outside(y, z, ylo, yhi, zlo, zhi):
    """Distance of a point outside the active region across its bounds [m] (≤ 0 inside): the
    largest of lo_z − z, z − hi_z (and lo_y − y, y − hi_y when the y walls bound it)."""
    return max(max(zlo - z, z - zhi), max(ylo - y, y - yhi))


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
def pressure_loads(node_pos, tri, tri_dir, pressure, follower, lo, hi, use_y, tri_force, scratch):
    """Total pressure load on each triangle [N] into tri_force (see the module doc)."""
    ylo, yhi, zlo, zhi = _scalar_bounds(lo, hi, use_y)
    for t in prange(tri.shape[0]):
        ax, ay, az, _ = clipped_area(node_pos, tri, t, ylo, yhi, zlo, zhi, scratch)
        if follower:
            # an inverted triangle (turned inside out, A·d < 0) gets no load: pressed outward it
            # would run away, the mesh having no bending stiffness to turn it back
            s = pressure if ax * tri_dir[t, 0] + ay * tri_dir[t, 1] + az * tri_dir[t, 2] > 0.0 else 0.0
            fx, fy, fz = -s * ax, -s * ay, -s * az
        else:
            dx, dy, dz = tri_dir[t, 0], tri_dir[t, 1], tri_dir[t, 2]
            s = pressure * (ax * dx + ay * dy + az * dz)
            fx, fy, fz = -s * dx, -s * dy, -s * dz
        tri_force[t, 0], tri_force[t, 1], tri_force[t, 2] = fx, fy, fz


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _slow_force(n, node_pos, stiffness, tension_only, edge_start, edge_other, edge_rest, tri_start, tri_list,
                tri_force, node_normal, inward_only):
    """The force on node n [N] from its edge springs and a third of the pressure load of each of
    its triangles (cut to its inward part along node_normal when inward_only), in that order:
    the part of a node's force that changes slowly (the springs are soft, the pressure's
    magnitude is constant), which the step loop may refresh only every few steps."""
    fx = fy = fz = 0.0
    for k in range(edge_start[n], edge_start[n + 1]):
        m = edge_other[k]
        dx = node_pos[m, 0] - node_pos[n, 0]
        dy = node_pos[m, 1] - node_pos[n, 1]
        dz = node_pos[m, 2] - node_pos[n, 2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        stretch = length - edge_rest[k]
        if tension_only and stretch < 0.0:
            continue
        f = stiffness * stretch / length
        fx += f * dx
        fy += f * dy
        fz += f * dz
    px = py = pz = 0.0
    for k in range(tri_start[n], tri_start[n + 1]):
        t = tri_list[k]
        px += tri_force[t, 0]
        py += tri_force[t, 1]
        pz += tri_force[t, 2]
    px, py, pz = px * THIRD, py * THIRD, pz * THIRD
    if inward_only:
        nx, ny, nz = node_normal[n, 0], node_normal[n, 1], node_normal[n, 2]
        out = px * nx + py * ny + pz * nz
        if out > 0.0:
            px -= out * nx
            py -= out * ny
            pz -= out * nz
    return fx + px, fy + py, fz + pz


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _add_reactions(n, fx, fy, fz, cand_start, cand_slot, cand_corner, cand_react):
    """(fx, fy, fz) plus the reactions of the sphere contacts on node n [N]."""
    for k in range(cand_start[n], cand_start[n + 1]):
        c = cand_slot[k]
        j = cand_corner[k]
        fx += cand_react[c, j, 0]
        fy += cand_react[c, j, 1]
        fz += cand_react[c, j, 2]
    return fx, fy, fz


THIRD = 1.0 / 3.0


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def slow_forces(node_pos, stiffness, tension_only, edge_start, edge_other, edge_rest, tri_start, tri_list, tri_force,
                node_normal, inward_only, node_slow):
    """Spring and pressure force on every node [N] into node_slow (_slow_force)."""
    for n in prange(node_pos.shape[0]):
        fx, fy, fz = _slow_force(n, node_pos, stiffness, tension_only, edge_start, edge_other, edge_rest, tri_start,
                                 tri_list, tri_force, node_normal, inward_only)
        node_slow[n, 0], node_slow[n, 1], node_slow[n, 2] = fx, fy, fz


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def node_forces(node_pos, stiffness, tension_only, edge_start, edge_other, edge_rest,
                tri_start, tri_list, tri_force, cand_start, cand_slot, cand_corner, cand_react, node_force,
                node_normal, inward_only):
    """Force on every node [N] into node_force: springs, pressure, then the sphere contacts'
    reactions (the sum step_nodes makes with the slow part refreshed every step)."""
    for n in prange(node_pos.shape[0]):
        fx, fy, fz = _slow_force(n, node_pos, stiffness, tension_only, edge_start, edge_other, edge_rest, tri_start,
                                 tri_list, tri_force, node_normal, inward_only)
        fx, fy, fz = _add_reactions(n, fx, fy, fz, cand_start, cand_slot, cand_corner, cand_react)
        node_force[n, 0], node_force[n, 1], node_force[n, 2] = fx, fy, fz


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _move_node(n, dt, damping, fx, fy, fz, node_pos, node_vel, node_inv_mass, node_normal, node_plane,
               chamfer, node_hold_axis, node_hold_at, ylo, yhi, zlo, zhi, node_pos_at_build):
    """Leapfrog with Cundall damping of node n (node_pos[n], in place) under the force F;
    a node outside the active region is held by the cover plates, which move with the walls
    bounding the region: n·x ≥ plane − c·max(0, 1 − u/c) (position projected back, inward velocity
    removed), u the node's distance outside the region, c the chamfer [m]. The plates are the face
    plane, chamfered at 45° over c along the region's border: a node sunk into the sample's surface
    voids by up to c is pushed out gradually as a platen sweeps past it, not in one jump, and the
    border nodes rest on the sample whichever side of the border round-off puts them. Returns
    the squared distance of the node from its place at the last candidate build [m²]."""
    im = node_inv_mass[n]
    node_vel[n, 0] += dt * damp(fx * im, node_vel[n, 0], dt, damping)
    node_vel[n, 1] += dt * damp(fy * im, node_vel[n, 1], dt, damping)
    node_vel[n, 2] += dt * damp(fz * im, node_vel[n, 2], dt, damping)
    node_pos[n, 0] += dt * node_vel[n, 0]
    node_pos[n, 1] += dt * node_vel[n, 1]
    node_pos[n, 2] += dt * node_vel[n, 2]
    u = _outside(node_pos[n, 1], node_pos[n, 2], ylo, yhi, zlo, zhi)
    if u > 0.0:
        nx, ny, nz = node_normal[n, 0], node_normal[n, 1], node_normal[n, 2]
        depth = chamfer - u if u < chamfer else 0.0
        s = nx * node_pos[n, 0] + ny * node_pos[n, 1] + nz * node_pos[n, 2] - node_plane[n] + depth
        if s < 0.0:
            node_pos[n, 0] -= s * nx
            node_pos[n, 1] -= s * ny
            node_pos[n, 2] -= s * nz
            vn = nx * node_vel[n, 0] + ny * node_vel[n, 1] + nz * node_vel[n, 2]
            if vn < 0.0:
                node_vel[n, 0] -= vn * nx
                node_vel[n, 1] -= vn * ny
                node_vel[n, 2] -= vn * nz
    a = node_hold_axis[n]
    if a >= 0:
        node_pos[n, a] = node_hold_at[n]
        node_vel[n, a] = 0.0
    ex = node_pos[n, 0] - node_pos_at_build[n, 0]
    ey = node_pos[n, 1] - node_pos_at_build[n, 1]
    ez = node_pos[n, 2] - node_pos_at_build[n, 2]
    return ex * ex + ey * ey + ez * ez


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def move_nodes(dt, damping, node_pos, node_vel, node_force, node_inv_mass, node_normal, node_plane, chamfer,
               node_hold_axis, node_hold_at, lo, hi, use_y, node_pos_at_build, travel_sq):
    """Move every node under node_force (_move_node, in place). Returns how many nodes moved
    beyond their travel limits (travel_sq (M,) [m²])."""
    far = 0
    ylo, yhi, zlo, zhi = _scalar_bounds(lo, hi, use_y)
    for n in prange(node_pos.shape[0]):
        moved_sq = _move_node(n, dt, damping, node_force[n, 0], node_force[n, 1], node_force[n, 2], node_pos,
                              node_vel, node_inv_mass, node_normal, node_plane, chamfer, node_hold_axis, node_hold_at,
                              ylo, yhi, zlo, zhi, node_pos_at_build)
        far += 0 if moved_sq <= travel_sq[n] else 1
    return far


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def step_nodes(dt, damping, node_pos, node_vel, node_force, node_inv_mass, node_normal, node_plane,
               chamfer, node_hold_axis, node_hold_at, lo, hi, use_y, node_pos_at_build, travel_sq, node_moved,
               node_slow, cand_start, cand_slot, cand_corner, cand_react):
    """Move every node under its slow force (node_slow: springs and pressure, slow_forces) plus the
    reactions of its sphere contacts, in one parallel loop, in place (every force of the step is
    known before the loop: a node's move reads only its own state). node_moved[n] is set to the
    node's distance from its place at the last candidate build [m]. Returns how many nodes moved
    beyond their travel limits (travel_sq (M,) [m²])."""
    far = 0
    ylo, yhi, zlo, zhi = _scalar_bounds(lo, hi, use_y)
    for n in prange(node_pos.shape[0]):
        fx, fy, fz = _add_reactions(n, node_slow[n, 0], node_slow[n, 1], node_slow[n, 2], cand_start, cand_slot,
                                    cand_corner, cand_react)
        node_force[n, 0], node_force[n, 1], node_force[n, 2] = fx, fy, fz
        moved_sq = _move_node(n, dt, damping, fx, fy, fz, node_pos, node_vel, node_inv_mass, node_normal,
                              node_plane, chamfer, node_hold_axis, node_hold_at, ylo, yhi, zlo, zhi, node_pos_at_build)
        node_moved[n] = math.sqrt(moved_sq)
        far += 0 if moved_sq <= travel_sq[n] else 1
    return far


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def node_displacements(node_pos, node_pos_at_build, node_moved):
    """node_moved[n] = |node_pos[n] − node_pos_at_build[n]| [m] (what step_nodes keeps up to date)."""
    for n in prange(node_pos.shape[0]):
        ex = node_pos[n, 0] - node_pos_at_build[n, 0]
        ey = node_pos[n, 1] - node_pos_at_build[n, 1]
        ez = node_pos[n, 2] - node_pos_at_build[n, 2]
        node_moved[n] = math.sqrt(ex * ex + ey * ey + ez * ez)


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


def pressure_resultant(node_pos, tri, tri_dir, pressure, follower, lo, hi, use_y, out):
    """Sum of the pressure loads of all triangles [N] into out (3,) (a Python launcher: a parallel
    kernel is not called from a serial compiled one)."""
    f = np.zeros((tri.shape[0], 3))
    pressure_loads(node_pos, tri, tri_dir, pressure, follower, lo, hi, use_y, f, np.empty((tri.shape[0], 16, 3)))
    out[:] = f.sum(axis=0)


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


@njit(cache=True, inline="always", error_model="numpy")
def _triangle_cells(node_pos, a, b, c, margin, lo, cell, dims, g0, g1):
    """Grid cells (g0..g1 per axis) that the triangle's box widened by margin overlaps; False if none."""
    for d in range(3):
        tmin = min(node_pos[a, d], node_pos[b, d], node_pos[c, d]) - margin
        tmax = max(node_pos[a, d], node_pos[b, d], node_pos[c, d]) + margin
        g0[d] = max(int(math.floor((tmin - lo[d]) / cell)), 0)
        g1[d] = min(int(math.floor((tmax - lo[d]) / cell)), dims[d] - 1)
        if g1[d] < g0[d]:
            return False
    return True


@njit(cache=True, inline="always", error_model="numpy")
def _triangle_candidates(t, pos, radius, reach, node_pos, tri, margin, lo, cell, dims, members, count, out, fill,
                         room):
    """Spheres within radius + reach of triangle t (box test first, then the exact closest point):
    the first ``room`` of them written to out[fill:]. Returns how many there are."""
    a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
    g0 = np.empty(3, dtype=np.int64)
    g1 = np.empty(3, dtype=np.int64)
    if not _triangle_cells(node_pos, a, b, c, margin, lo, cell, dims, g0, g1):
        return 0
    x0, x1 = min(node_pos[a, 0], node_pos[b, 0], node_pos[c, 0]), max(node_pos[a, 0], node_pos[b, 0], node_pos[c, 0])
    y0, y1 = min(node_pos[a, 1], node_pos[b, 1], node_pos[c, 1]), max(node_pos[a, 1], node_pos[b, 1], node_pos[c, 1])
    z0, z1 = min(node_pos[a, 2], node_pos[b, 2], node_pos[c, 2]), max(node_pos[a, 2], node_pos[b, 2], node_pos[c, 2])
    found = 0
    for gx in range(g0[0], g1[0] + 1):
        for gy in range(g0[1], g1[1] + 1):
            for gz in range(g0[2], g1[2] + 1):
                k = (gx * dims[1] + gy) * dims[2] + gz
                for q in range(count[k], count[k + 1]):
                    i = members[q]
                    lim = radius[i] + reach
                    if (pos[i, 0] < x0 - lim or pos[i, 0] > x1 + lim or pos[i, 1] < y0 - lim or pos[i, 1] > y1 + lim
                            or pos[i, 2] < z0 - lim or pos[i, 2] > z1 + lim):
                        continue
                    qx, qy, qz, _, _, _, _ = closest_on_triangle(
                        pos[i, 0], pos[i, 1], pos[i, 2], node_pos[a, 0], node_pos[a, 1], node_pos[a, 2],
                        node_pos[b, 0], node_pos[b, 1], node_pos[b, 2], node_pos[c, 0], node_pos[c, 1], node_pos[c, 2])
                    d2 = (pos[i, 0] - qx) ** 2 + (pos[i, 1] - qy) ** 2 + (pos[i, 2] - qz) ** 2
                    if d2 <= lim * lim:
                        if found < room:
                            out[fill + found] = i
                        found += 1
    return found


CAPACITY = 32  # candidate spheres per triangle held in the single pass of candidate_pairs


@njit(cache=True, parallel=True, error_model="numpy")
def candidate_pairs(pos, radius, tri_reach, node_pos, tri):
    """(sphere, triangle) pairs whose closest distance is at most radius[i] + tri_reach[t] [m];
    returns (spheres, triangles), sorted by sphere then triangle.

    The spheres are binned on a grid of cell r_max + the largest reach; each triangle visits the
    cells its bounding box, widened by r_max + its reach, overlaps, and tests their spheres (box
    first, then the exact closest point): in parallel over the triangles, counted, then written at
    each triangle's offset, so the result does not depend on the thread count. (Cells of twice
    that size hold the same pairs but make each triangle test 2.4 times as many spheres.)"""
    nt = tri.shape[0]
    r_max = radius.max()
    cell = r_max + (tri_reach.max() if nt > 0 else 0.0)
    lo = np.empty(3)
    dims = np.empty(3, dtype=np.int64)
    for d in range(3):
        lo[d] = pos[:, d].min() - cell
        dims[d] = int((pos[:, d].max() + cell - lo[d]) / cell) + 1
    members, count = cell_sort(pos, lo, cell, dims)
    # one pass into CAPACITY places per triangle; only if a triangle has more, a counting pass
    # and a second one at exact offsets
    found = np.zeros(nt, dtype=np.int64)
    buffer = np.empty(nt * CAPACITY, dtype=np.int64)
    for t in prange(nt):
        found[t] = _triangle_candidates(t, pos, radius, tri_reach[t], node_pos, tri, r_max + tri_reach[t], lo, cell,
                                        dims, members, count, buffer, t * CAPACITY, CAPACITY)
    per_triangle = np.zeros(nt + 1, dtype=np.int64)
    for t in range(nt):
        per_triangle[t + 1] = per_triangle[t] + found[t]
    keys = np.empty(per_triangle[nt], dtype=np.int64)
    if found.max() <= CAPACITY:
        for t in range(nt):
            for k in range(found[t]):
                keys[per_triangle[t] + k] = buffer[t * CAPACITY + k] * nt + t
    else:
        spheres = np.empty(per_triangle[nt], dtype=np.int64)
        for t in prange(nt):
            _triangle_candidates(t, pos, radius, tri_reach[t], node_pos, tri, r_max + tri_reach[t], lo, cell, dims,
                                 members, count, spheres, per_triangle[t], found[t])
        for t in range(nt):
            for k in range(per_triangle[t], per_triangle[t + 1]):
                keys[k] = spheres[k] * nt + t
    keys = np.sort(keys)
    return keys // nt, keys % nt


@njit(cache=True, parallel=True, error_model="numpy")
def candidate_distances(pos, node_pos, tri, spheres, triangles):
    """Distance from the centre of sphere spheres[k] to triangle triangles[k] [m], (C,)."""
    out = np.empty(spheres.shape[0])
    for k in prange(spheres.shape[0]):
        i, t = spheres[k], triangles[k]
        a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
        qx, qy, qz, _, _, _, _ = closest_on_triangle(
            pos[i, 0], pos[i, 1], pos[i, 2], node_pos[a, 0], node_pos[a, 1], node_pos[a, 2],
            node_pos[b, 0], node_pos[b, 1], node_pos[b, 2], node_pos[c, 0], node_pos[c, 1], node_pos[c, 2])
        out[k] = math.sqrt((pos[i, 0] - qx) ** 2 + (pos[i, 1] - qy) ** 2 + (pos[i, 2] - qz) ** 2)
    return out


@njit(cache=True, error_model="numpy")
def index_candidates(first, second, sphere_id, tri, n, m, old_id, old_tri, old_shear, old_normal, old_active,
                     shear, normal, active):
    """Lists of new candidates (sphere slot first[k], triangle second[k], sorted by slot): the
    history (shear, normal, active) of the old candidate with the same sphere id and triangle
    carried over (the old list is sorted by slot too, so each sphere's old candidates are one run:
    found through the first old candidate of each id); returns (start: CSR rows by sphere slot,
    node_start, node_slot, node_corner: the (candidate, corner) entries of every node, in
    candidate order)."""
    c = first.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    for k in range(c):
        start[first[k] + 1] += 1
    for i in range(n):
        start[i + 1] += start[i]
    nold = old_id.shape[0]
    if nold > 0 and c > 0:
        ids = max(old_id.max(), sphere_id.max()) + 1
        first_old = np.full(ids, -1, dtype=np.int64)
        for o in range(nold - 1, -1, -1):
            first_old[old_id[o]] = o
        for k in range(c):
            o = first_old[sphere_id[k]]
            if o < 0:
                continue
            while o < nold and old_id[o] == sphere_id[k]:
                if old_tri[o] == second[k]:
                    for d in range(3):
                        shear[k, d] = old_shear[o, d]
                        normal[k, d] = old_normal[o, d]
                    active[k] = old_active[o]
                    break
                o += 1
    node_start = np.zeros(m + 1, dtype=np.int64)
    for k in range(c):
        for j in range(3):
            node_start[tri[second[k], j] + 1] += 1
    for i in range(m):
        node_start[i + 1] += node_start[i]
    fill = node_start[:-1].copy()
    node_slot = np.empty(3 * c, dtype=np.int64)
    node_corner = np.empty(3 * c, dtype=np.int64)
    for k in range(c):
        for j in range(3):
            v = tri[second[k], j]
            node_slot[fill[v]] = k
            node_corner[fill[v]] = j
            fill[v] += 1
    return start, node_start, node_slot, node_corner
