"""Membrane contact kernel: spheres against the membrane's triangles.

For sphere i (centre p, radius r [m]) and each of its candidate triangles (membrane_candidates),
in SI units:

* closest point q of p on the triangle, with its barycentric weights (wa, wb, wc) and region
  (membrane_geometry.closest_on_triangle); a weight below SNAP counts as zero, so that a point
  on a shared edge or vertex has the same feature from every triangle around it;
* contact iff |p − q| < r: n = (p − q)/|p − q| (from the membrane to the sphere), un = r − |p − q|,
  the contact law of the walls (laws.contact_force, linear or Hertz–Mindlin) with the membrane as body 1; its
  reaction F [N] goes to the three nodes as wa·F, wb·F, wc·F;
* one contact per touched *feature* of a sheet: a sphere over a shared edge or vertex gets its
  closest point on that edge/vertex from every triangle around it; only the first (in candidate
  order) counts, and an edge or vertex contact is dropped when a triangle that contains it is
  touched on its face (the face point is the nearer one of the same surface);
* two cheap tests skip the closest point of a pair that cannot touch: the distance bound from
  the candidates' build, d ≥ d0 − |p − p_build| − max node displacement > r, and the distance to
  the triangle's plane, (p − a)·m squared against r²·|m|², m = (b − a) × (e − a), both with the
  relative margin PLANE_MARGIN over r.

Every sum runs in a fixed order (per sphere over its candidates), so results do not depend on the
thread count.
"""

import math

from numba import njit

from . import FASTMATH
from .laws import contact_constants, contact_force, cross, rotate_shear, stiffness_at
from .membrane_geometry import closest_on_triangle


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


# Takes arrays, not bundles: it runs inside a prange loop, where numba loses writes made through a
# named tuple's field (see engine.kernels.bundles). Its 100 lines are the contact law's own: one
# candidate loop with its early exits, kept in one piece. Inlined into its own phase
# (step.membrane_contacts), not into the sphere phase, whose compile time it would double: a call
# per sphere cost about 150 ns (each of its 17 arrays is passed with its reference count taken and
# given back), 300 µs a step for the 2,000 spheres along a 10,000-sphere cylinder's membrane.
@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def sphere_membrane(i, dt, pos, pos_at_build, vel, angvel, radius, material, law, young, poisson, tan_friction,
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
    c1, c2 = contact_constants(law, young[mem_material], r, poisson[mem_material], young[ms], r, poisson[ms])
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
        kn, ks = stiffness_at(law, c1, c2, un)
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
