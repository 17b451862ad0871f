"""Contact loops: sphere–sphere pairs of the half neighbour list, and one sphere against one wall.

Geometry follows Yade's ``ScGeom`` (``Ig2_Sphere_Sphere_ScGeom``, ``Ig2_Box_Sphere_ScGeom``):

* sphere–sphere: n = (x2 − x1)/|x2 − x1|, un = r1 + r2 − |x2 − x1|, contact iff un ≥ 0. The
  relative velocity at the contact avoids "granular ratcheting":
  vrel = (v2 − v1)·α + ω2 × (−r2·n) − ω1 × (r1·n),  α = (r1 + r2)/(r1 + r2 − un).
* sphere–wall: the wall (a plane, or the inside of a cylinder: wall_geometry) is body 1, n is
  the wall normal towards the sphere, un = r − gap, the contact point is halfway through the
  overlap and vrel = (v + ω × (c − x)) − v_wall.

A contact's history (shear force, last normal, active flag) lives in arrays parallel to the pair
list; a contact that opens (un < 0) forgets its shear force, as Yade erases the interaction.
The rows of the half list are processed in fixed chunks, each by one thread, which sets the first
spheres' forces and torques to their rows' sums; what the second spheres get goes to a buffer
gathered per sphere afterwards. Every sum runs in a fixed order, so the result does not depend on
the number of threads.
"""

import math

from numba import njit, prange

from . import FASTMATH
from .laws import contact_constants, contact_force, cross, rolling_moment, rotate_shear, stiffness_at, twisting_moment
from .wall_geometry import PLANE, wall_distance


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def pair_torque_lever(radius, un):
    """Lever of a contact force about a sphere centre: r − un/2 [m] (the contact point is mid-overlap)."""
    return radius - 0.5 * un


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _open_pair(k, active, pair_force, pair_overlap, col_slot, col_force, col_torque):
    """Pair k is not in contact: forget its history and zero its buffer entries."""
    if active[k]:
        active[k] = 0
        slot = col_slot[k]
        for c in range(3):
            pair_force[k, c] = 0.0
            col_force[slot, c] = 0.0
            col_torque[slot, c] = 0.0
        pair_overlap[k] = 0.0


CHUNK = 128  # spheres per chunk of work; fixed, so that the sums do not depend on the thread count


# One function of 100 lines, the contact law's hottest loop: its two passes share the chunk's locals
# (bounds, the packed list of touching pairs), which a split would pass back and forth.
@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def pair_forces(dt, materials, spheres, pairs, touching):
    """Forces of every candidate pair (i < j) of the half list (bundles.Pairs).

    The work is cut into chunks of CHUNK rows; a chunk belongs to one thread, which sets force[i],
    torque[i] of its rows' first spheres to the sums over their pairs. pair_force[k] is the force F
    on i [N] and pair_overlap[k] the overlap un [m]. For the second sphere j, F (which j subtracts)
    and j's torque (rj − un/2)·(n × F) [N·m] go to col_force and col_torque at slot col_slot[k] of
    the transposed list, so that each sphere's gather afterwards reads one contiguous run. All are
    0 for a pair not in contact, so the gather needs no branch. ``stiffness[k]`` holds the law's
    constants, set when the contact forms (as Yade's FrictPhys and MindlinPhys): (kn, ks) of the
    linear law, (kno, kso) of Hertz–Mindlin (laws.contact_constants). ``shear``, ``normal``, ``active`` are the history
    and are updated; ``touching`` (uint32, one per pair) is scratch space.

    Both passes run over a chunk's pairs as one flat loop, not row by row: rows hold only a few
    pairs, and the mispredicted end of every short loop cost more than the contact law. (The
    kernel is long because its two passes share the chunk's packed list: split into functions,
    the passes would cost a second parallel region per step.)
    """
    pos, vel, angvel, radius, material = spheres.pos, spheres.vel, spheres.angvel, spheres.radius, spheres.material
    force, torque = spheres.force, spheres.torque
    young, poisson, tan_friction, law = materials.young, materials.poisson, materials.tan_friction, materials.law
    alpha_r, eta_r, alpha_t, eta_t = materials.rolling[0], materials.rolling[1], materials.rolling[2], \
        materials.rolling[3]
    with_rolling, with_twisting = eta_r > 0.0, eta_t > 0.0
    with_moments = with_rolling or with_twisting
    moment, twist = pairs.moment, pairs.twist
    row_start, neighbor, pair_first, col_slot = pairs.row_start, pairs.neighbor, pairs.first, pairs.col_slot
    shear, normal, active, stiffness = pairs.shear, pairs.normal, pairs.active, pairs.stiffness
    pair_force, pair_overlap, col_force, col_torque = pairs.force, pairs.overlap, pairs.col_force, pairs.col_torque
    n = pos.shape[0]
    half_dt = dt * 0.5
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        a = chunk * CHUNK
        b = min(a + CHUNK, n)
        first, last = row_start[a], row_start[b]
        # pass 1, branch-free: which candidates touch, packed into the chunk's slice of touching;
        # a pair that stopped touching forgets its history (rare, so that branch predicts well)
        count = 0
        for k in range(first, last):
            i = pair_first[k]
            j = neighbor[k]
            dx = pos[j, 0] - pos[i, 0]
            dy = pos[j, 1] - pos[i, 1]
            dz = pos[j, 2] - pos[i, 2]
            rsum = radius[i] + radius[j]
            touches = dx * dx + dy * dy + dz * dz <= rsum * rsum
            touching[first + count] = k
            count += 1 if touches else 0
            if (not touches) & (active[k] != 0):
                _open_pair(k, active, pair_force, pair_overlap, col_slot, col_force, col_torque)
        for i in range(a, b):
            for c in range(3):
                force[i, c] = 0.0
                torque[i, c] = 0.0
        # pass 2: the law on the touching pairs, in pair order
        for c in range(first, first + count):
            k = touching[c]
            i = pair_first[k]
            j = neighbor[k]
            dx = pos[j, 0] - pos[i, 0]
            dy = pos[j, 1] - pos[i, 1]
            dz = pos[j, 2] - pos[i, 2]
            ri = radius[i]
            rj = radius[j]
            rsum = ri + rj
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            un = rsum - dist
            if un < 0.0:  # round-off at first touch only
                _open_pair(k, active, pair_force, pair_overlap, col_slot, col_force, col_torque)
                continue
            nx, ny, nz = dx / dist, dy / dist, dz / dist
            mi, mj = material[i], material[j]
            mbx = mby = mbz = mtx = mty = mtz = 0.0
            if active[k]:
                ox0, oy0, oz0 = normal[k, 0], normal[k, 1], normal[k, 2]
                ax, ay, az = cross(ox0, oy0, oz0, nx, ny, nz)
                wx = angvel[i, 0] + angvel[j, 0]
                wy = angvel[i, 1] + angvel[j, 1]
                wz = angvel[i, 2] + angvel[j, 2]
                theta = half_dt * (ox0 * wx + oy0 * wy + oz0 * wz)
                fsx, fsy, fsz = rotate_shear(shear[k, 0], shear[k, 1], shear[k, 2], ax, ay, az,
                                             theta * ox0, theta * oy0, theta * oz0)
                c1, c2 = stiffness[k, 0], stiffness[k, 1]
                if with_rolling:  # the moments turn with the contact as the shear force does
                    mbx, mby, mbz = rotate_shear(moment[k, 0], moment[k, 1], moment[k, 2], ax, ay, az,
                                                 theta * ox0, theta * oy0, theta * oz0)
                if with_twisting:
                    mtx, mty, mtz = rotate_shear(twist[k, 0], twist[k, 1], twist[k, 2], ax, ay, az,
                                                 theta * ox0, theta * oy0, theta * oz0)
            else:
                fsx, fsy, fsz = 0.0, 0.0, 0.0
                c1, c2 = contact_constants(law, young[mi], ri, poisson[mi], young[mj], rj, poisson[mj])
                stiffness[k, 0], stiffness[k, 1] = c1, c2
                for c in range(3):  # the moments of a fresh contact, kept at 0 without rolling resistance
                    moment[k, c] = 0.0
                    twist[k, c] = 0.0
            kn, ks = stiffness_at(law, c1, c2, un)
            normal[k, 0], normal[k, 1], normal[k, 2] = nx, ny, nz

            alpha = rsum / (rsum - un)
            b1x, b1y, b1z = cross(angvel[j, 0], angvel[j, 1], angvel[j, 2], -rj * nx, -rj * ny, -rj * nz)
            b2x, b2y, b2z = cross(angvel[i, 0], angvel[i, 1], angvel[i, 2], ri * nx, ri * ny, ri * nz)
            vx = (vel[j, 0] - vel[i, 0]) * alpha + b1x - b2x
            vy = (vel[j, 1] - vel[i, 1]) * alpha + b1y - b2y
            vz = (vel[j, 2] - vel[i, 2]) * alpha + b1z - b2z
            fsx, fsy, fsz, fx, fy, fz = contact_force(fsx, fsy, fsz, nx, ny, nz, un, vx, vy, vz, kn, ks,
                                                      tan_friction[mi, mj], dt)
            shear[k, 0], shear[k, 1], shear[k, 2] = fsx, fsy, fsz
            active[k] = 1
            pair_force[k, 0], pair_force[k, 1], pair_force[k, 2] = fx, fy, fz
            pair_overlap[k] = un
            mx, my, mz = cross(nx, ny, nz, fx, fy, fz)
            lever_i = pair_torque_lever(ri, un)
            lever_j = pair_torque_lever(rj, un)
            slot = col_slot[k]
            col_force[slot, 0], col_force[slot, 1], col_force[slot, 2] = fx, fy, fz
            force[i, 0] += fx
            force[i, 1] += fy
            force[i, 2] += fz
            if not with_moments:
                col_torque[slot, 0], col_torque[slot, 1], col_torque[slot, 2] = lever_j * mx, lever_j * my, lever_j * mz
                torque[i, 0] += lever_i * mx
                torque[i, 1] += lever_i * my
                torque[i, 2] += lever_i * mz
                continue
            # Yade's CohFrictPhys moment law (laws.rolling_moment, laws.twisting_moment); a branch of its
            # own, so that the sums without moments stay as LLVM fuses them (and the linear law's bits)
            wx = angvel[j, 0] - angvel[i, 0]
            wy = angvel[j, 1] - angvel[i, 1]
            wz = angvel[j, 2] - angvel[i, 2]
            lever2 = ri * rj * ks
            cap = min(ri, rj)
            fn = kn * un
            if with_rolling:
                mbx, mby, mbz = rolling_moment(mbx, mby, mbz, nx, ny, nz, wx, wy, wz, lever2 * alpha_r,
                                               eta_r * cap * fn, dt)
                moment[k, 0], moment[k, 1], moment[k, 2] = mbx, mby, mbz
            if with_twisting:
                mtx, mty, mtz = twisting_moment(mtx, mty, mtz, nx, ny, nz, wx, wy, wz, lever2 * alpha_t,
                                                eta_t * cap * fn, dt)
                twist[k, 0], twist[k, 1], twist[k, 2] = mtx, mty, mtz
            col_torque[slot, 0] = lever_j * mx + (mtx + mbx)
            col_torque[slot, 1] = lever_j * my + (mty + mby)
            col_torque[slot, 2] = lever_j * mz + (mtz + mbz)
            torque[i, 0] += lever_i * mx - (mtx + mbx)
            torque[i, 1] += lever_i * my - (mty + mby)
            torque[i, 2] += lever_i * mz - (mtz + mbz)


# Takes arrays, not bundles: it runs inside a prange loop, where numba loses writes made through a
# named tuple's field (see engine.kernels.bundles); inlined, its arguments cost nothing.
@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def wall_contact(i, w, c, dt, pos, vel, angvel, radius, material, law, young, poisson, tan_friction,
                 wall_kind, wall_axis, wall_side, wall_pos, wall_vel, wall_material, wall_centre, wall_shear,
                 wall_active, wall_normal):
    """Contact of sphere i with wall w (a plane or the inside of a cylinder: wall_geometry),
    (sphere, wall) candidate c of the list (its history is wall_shear[c], wall_active[c] and the
    last normal wall_normal[c]); updates the history and returns (on, F, T).

    F is the force on the wall (the sphere gets −F) and T the torque on the sphere [N·m]. The
    contact point is halfway through the overlap, c − x = −(r − un/2)·n; the wall's velocity there
    is v_w·e_a for a plane (v_w = wall_vel[w] along its axis) and −v_w·n for a cylinder (v_w = dR/dt,
    its radius's rate). On a cylinder the normal turns as the sphere moves round the axis, and the
    shear force turns with it, as between two spheres (laws.rotate_shear).
    (Arrays, not bundles: it runs inside a prange loop; see kernels.bundles.)
    """
    a = wall_axis[w]
    r = radius[i]
    d, nx, ny, nz = wall_distance(i, w, pos, wall_kind, wall_axis, wall_side, wall_pos, wall_centre)
    un = r - d
    if un < 0.0:
        wall_active[c] = 0
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    plane = wall_kind[w] == PLANE
    if wall_active[c]:
        if plane:  # the normal never turns (n0 × n = 0); only the twist about n rotates the shear force
            ox0, oy0, oz0 = nx, ny, nz
        else:
            ox0, oy0, oz0 = wall_normal[c, 0], wall_normal[c, 1], wall_normal[c, 2]
        ax, ay, az = cross(ox0, oy0, oz0, nx, ny, nz)
        theta = (dt * 0.5) * (ox0 * angvel[i, 0] + oy0 * angvel[i, 1] + oz0 * angvel[i, 2])
        fsx, fsy, fsz = rotate_shear(wall_shear[c, 0], wall_shear[c, 1], wall_shear[c, 2],
                                     ax, ay, az, theta * ox0, theta * oy0, theta * oz0)
    else:
        fsx, fsy, fsz = 0.0, 0.0, 0.0
    if plane:
        # branch arm c − x from the sphere centre to the contact point, along the normal (written
        # from the wall's position, as Yade computes it)
        arm = 0.5 * (wall_pos[w] + (pos[i, a] - wall_side[w] * r)) - pos[i, a]
        cx = arm if a == 0 else 0.0
        cy = arm if a == 1 else 0.0
        cz = arm if a == 2 else 0.0
        wvx = wall_vel[w] if a == 0 else 0.0
        wvy = wall_vel[w] if a == 1 else 0.0
        wvz = wall_vel[w] if a == 2 else 0.0
    else:
        lever = -(r - 0.5 * un)
        cx, cy, cz = lever * nx, lever * ny, lever * nz
        wvx, wvy, wvz = -wall_vel[w] * nx, -wall_vel[w] * ny, -wall_vel[w] * nz
    bx, by, bz = cross(angvel[i, 0], angvel[i, 1], angvel[i, 2], cx, cy, cz)
    vx = vel[i, 0] + bx - wvx
    vy = vel[i, 1] + by - wvy
    vz = vel[i, 2] + bz - wvz
    mw = wall_material[w]
    ms = material[i]
    c1, c2 = contact_constants(law, young[mw], r, poisson[mw], young[ms], r, poisson[ms])
    kn, ks = stiffness_at(law, c1, c2, un)
    fsx, fsy, fsz, fx, fy, fz = contact_force(fsx, fsy, fsz, nx, ny, nz, un, vx, vy, vz, kn, ks,
                                              tan_friction[mw, ms], dt)
    wall_shear[c, 0], wall_shear[c, 1], wall_shear[c, 2] = fsx, fsy, fsz
    wall_normal[c, 0], wall_normal[c, 1], wall_normal[c, 2] = nx, ny, nz
    wall_active[c] = 1
    tx, ty, tz = cross(nx, ny, nz, fx, fy, fz)
    lever = pair_torque_lever(r, un)
    return True, fx, fy, fz, lever * tx, lever * ty, lever * tz
