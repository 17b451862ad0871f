"""The compiled step loop: K steps per call, Python never runs per step (numba only).

``advance`` takes the arrays grouped per object (kernels.bundles) and runs, every step, these
phases in this order (PHASES; tests/unit/test_step_phases.py checks the loop against it):

1. ``membrane_loads``: the membrane nodes' slow force (edge springs and pressure), when due;
2. ``membrane_contacts``: the membrane's force and torque on each sphere near it, and the
   reactions on the triangles' nodes;
3. ``pair_forces``: the sphere–sphere contact forces from the positions of the step; the owner of
   each pair row sets its sphere's force and torque to the row's sum;
4. ``sphere_motion``: each sphere adds what it gets as the second sphere of a pair, its wall
   contacts, the lab's external force and its membrane force, always in the same order (so
   the result does not depend on the thread count); then the leapfrog update of every sphere
   that is not a clump member;
5. ``clump_motion``: each clump sums its members' forces, moves, and puts its members in place;
6. ``node_motion``: the membrane nodes move under their slow force and this step's reactions;
7. ``wall_totals``: the force of the spheres on each wall, summed in slot order;
8. ``wall_motion``: the walls move by their velocities.

The loop returns early when a sphere, a wall or a membrane node has moved beyond its travel
allowance since the last build (bundles.Travel).
"""

import numpy as np
from numba import njit, prange

from . import FASTMATH
from .contacts import CHUNK, pair_forces, wall_contact
from .integrate import leapfrog_clump, leapfrog_sphere
from .membrane_contact import sphere_membrane
from .membrane_geometry import region_bounds
from .membrane_loads import pressure_loads, slow_forces
from .membrane_nodes import node_displacements, node_motion

PHASES = ("membrane_loads", "membrane_contacts", "pair_forces", "sphere_motion", "clump_motion", "node_motion",
          "wall_totals", "wall_motion")

# what a call of ``advance`` leaves to rebuild (engine.simulation.Rebuild names them)
REBUILD_NOTHING = 0
REBUILD_LISTS = 1                # a sphere or a wall moved beyond its travel allowance
REBUILD_MEMBRANE_CANDIDATES = 2  # only membrane nodes did: their contact candidates, not the lists


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def advance(control, materials, spheres, clumps, walls, pairs, travel, law, sheet, contacts, scratch):
    """Run up to ``control.nsteps`` steps (the bundles of kernels.bundles). Returns (steps done,
    what must be rebuilt: REBUILD_NOTHING, REBUILD_LISTS (the neighbour lists) or
    REBUILD_MEMBRANE_CANDIDATES (a membrane node moved far)).

    A sheet without nodes is no membrane. The nodes' distances from their places at the
    candidates' build (scratch.node_moved, for the contacts' skip test) are computed at the start
    of the call (the nodes may have been moved since the last one) and kept up to date by
    node_motion.
    """
    has_membrane = sheet.node_pos.shape[0] > 0
    if has_membrane:
        node_displacements(sheet.node_pos, contacts.node_pos_at_build, scratch.node_moved)
    for step in range(control.nsteps):
        if has_membrane:
            lo, hi, use_y = region_bounds(walls.pos, sheet.region)  # the active region at the step's start
            membrane_loads(control.step0 + step, control.mem_update_every, law, sheet, lo, hi, use_y, scratch.clip)
            membrane_contacts(control.dt, materials, spheres, travel, law, sheet, contacts, scratch)
        pair_forces(control.dt, materials, spheres, pairs, scratch.touching)
        moved_far = sphere_motion(control, materials, spheres, walls, pairs, travel, contacts, has_membrane)
        if clumps.pos.shape[0] > 0:  # no parallel region to open for a sample of spheres
            moved_far += clump_motion(control, spheres, clumps, travel)
        if has_membrane:
            nodes_far = node_motion(control.dt, law, sheet, contacts, travel.node_sq, scratch.node_moved, lo, hi, use_y)
        wall_totals(walls)
        moved_far += wall_motion(control.dt, walls, travel)
        if moved_far > 0:
            return step + 1, REBUILD_LISTS
        if has_membrane and nodes_far > 0:
            return step + 1, REBUILD_MEMBRANE_CANDIDATES
    return control.nsteps, REBUILD_NOTHING


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def membrane_loads(step, update_every, law, sheet, lo, hi, use_y, clip):
    """Refresh the nodes' slow force (springs and pressure: membrane_loads.pressure_loads,
    slow_forces) when step is a multiple of update_every, or when it was never computed
    (sheet.slow_at[0] < 0); slow_at[0] keeps the step of the last refresh."""
    if step % update_every == 0 or sheet.slow_at[0] < 0:
        pressure_loads(sheet.node_pos, sheet.tri, sheet.tri_dir, law.pressure, law.follower, lo, hi, use_y,
                       sheet.tri_force, clip)
        slow_forces(sheet.node_pos, law.stiffness, law.tension_only, sheet.edge_start, sheet.edge_other,
                    sheet.edge_rest, sheet.tri_start, sheet.tri_list, sheet.tri_force, sheet.node_normal,
                    law.inward_only, sheet.node_slow)
        sheet.slow_at[0] = step


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def membrane_contacts(dt, materials, spheres, travel, law, sheet, contacts, scratch):
    """The membrane contacts of every sphere with candidates (membrane_contact.sphere_membrane):
    the force and torque of the membrane on sphere contacts.owners[k] into contacts.load[k], the
    reactions on the triangles' nodes into contacts.react. A sphere's contacts read only the
    positions and velocities at the step's start and write only its own candidates' slots, so the
    spheres are independent of each other and of the thread count."""
    # arrays out of their bundles before the prange loop (see sphere_motion)
    pos, vel, angvel, radius, material = spheres.pos, spheres.vel, spheres.angvel, spheres.radius, spheres.material
    young, poisson, tan_friction, contact_law = materials.young, materials.poisson, materials.tan_friction, materials.law
    pos_at_build, mem_material = travel.sphere_pos_at_build, law.material
    node_pos, node_vel, tri, node_moved = sheet.node_pos, sheet.node_vel, sheet.tri, scratch.node_moved
    owners, load = contacts.owners, contacts.load
    cand_start, cand_tri, cand_dist, cand_region = contacts.start, contacts.tri, contacts.dist, contacts.region
    cand_geom, cand_shear, cand_normal = contacts.geom, contacts.shear, contacts.normal
    cand_active, cand_react = contacts.active, contacts.react
    for k in prange(owners.shape[0]):
        fx, fy, fz, tx, ty, tz = sphere_membrane(
            owners[k], dt, pos, pos_at_build, vel, angvel, radius, material, contact_law, young, poisson,
            tan_friction, node_pos, node_moved, node_vel, tri, mem_material, cand_start, cand_tri, cand_dist,
            cand_region, cand_geom, cand_shear, cand_normal, cand_active, cand_react)
        load[k, 0], load[k, 1], load[k, 2], load[k, 3], load[k, 4], load[k, 5] = fx, fy, fz, tx, ty, tz


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def sphere_motion(control, materials, spheres, walls, pairs, travel, contacts, has_membrane):
    """Gather each sphere's remaining forces (second-sphere pair shares, wall contacts, external
    force, the membrane's force from membrane_contacts) and advance the spheres that are not clump
    members. Returns how many moved beyond their travel allowance. Sphere i is checked only
    against its candidate walls walls.cand_list[cand_start[i]:cand_start[i + 1]]; the force of the
    sphere on the wall of candidate c is kept in walls.contact_force[c] for wall_totals."""
    # every array the loop uses is taken out of its bundle here, before the prange loop: numba
    # loses writes made through a named tuple's field inside one (numba issues 5872 and 7135)
    dt, damping, gx, gy, gz = control.dt, control.damping, control.gx, control.gy, control.gz
    pos, vel, angvel, ori, radius, material = spheres.pos, spheres.vel, spheres.angvel, spheres.ori, spheres.radius, \
        spheres.material
    inv_mass, inv_inertia, fixed, clump = spheres.inv_mass, spheres.inv_inertia, spheres.fixed, spheres.clump
    force, torque, external = spheres.force, spheres.torque, spheres.external
    young, poisson, tan_friction, law = materials.young, materials.poisson, materials.tan_friction, materials.law
    col_start, col_owner, col_force, col_torque = pairs.col_start, pairs.col_owner, pairs.col_force, pairs.col_torque
    wall_kind, wall_axis, wall_side, wall_pos, wall_vel, wall_material, wall_centre = walls.kind, walls.axis, \
        walls.side, walls.pos, walls.vel, walls.material, walls.centre
    wall_start, wall_list, wall_owner = walls.cand_start, walls.cand_list, walls.cand_owner
    wall_shear, wall_active, wall_buffer, wall_normal = walls.shear, walls.active, walls.contact_force, walls.normal
    pos_at_build, travel_sq = travel.sphere_pos_at_build, travel.sphere_sq
    owners, membrane_load = contacts.owners, contacts.load
    n, n_owners = pos.shape[0], owners.shape[0]
    moved_far = 0
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        a = chunk * CHUNK
        b = min(a + CHUNK, n)
        # flat loops over the chunk's transposed-list slots and wall candidates (see contacts)
        for c in range(col_start[a], col_start[b]):
            j = col_owner[c]
            for d in range(3):
                force[j, d] -= col_force[c, d]
                torque[j, d] += col_torque[c, d]
        for c in range(wall_start[a], wall_start[b]):
            i = wall_owner[c]
            w = wall_list[c]
            on, wfx, wfy, wfz, wtx, wty, wtz = wall_contact(
                i, w, c, dt, pos, vel, angvel, radius, material, law, young, poisson, tan_friction,
                wall_kind, wall_axis, wall_side, wall_pos, wall_vel, wall_material, wall_centre, wall_shear,
                wall_active, wall_normal)
            force[i, 0] -= wfx
            force[i, 1] -= wfy
            force[i, 2] -= wfz
            torque[i, 0] += wtx
            torque[i, 1] += wty
            torque[i, 2] += wtz
            wall_buffer[c, 0], wall_buffer[c, 1], wall_buffer[c, 2] = wfx, wfy, wfz
        k = np.searchsorted(owners, a) if has_membrane else n_owners  # the chunk's first sphere near the membrane
        for i in range(a, b):
            for d in range(3):
                force[i, d] += external[i, d]
            if k < n_owners and owners[k] == i:
                for d in range(3):
                    force[i, d] += membrane_load[k, d]
                    torque[i, d] += membrane_load[k, 3 + d]
                k += 1
        far = 0
        for i in range(a, b):
            if clump[i] >= 0:
                continue
            leapfrog_sphere(i, dt, damping, gx, gy, gz, force[i, 0], force[i, 1], force[i, 2],
                            torque[i, 0], torque[i, 1], torque[i, 2],
                            pos, vel, angvel, ori, inv_mass, inv_inertia, fixed)
            far += _is_far(i, pos, pos_at_build, travel_sq)
        moved_far += far
    return moved_far


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def clump_motion(control, spheres, clumps, travel):
    """Advance every clump from its members' forces and put the members in place
    (integrate.leapfrog_clump). Returns how many members moved beyond their travel allowance."""
    dt, damping, gx, gy, gz = control.dt, control.damping, control.gx, control.gy, control.gz
    member_start, members, inv_cmass, cinertia, cfixed = (clumps.member_start, clumps.members, clumps.inv_mass,
                                                          clumps.inertia, clumps.fixed)
    cpos, cvel, cangvel, cangmom, cori = clumps.pos, clumps.vel, clumps.angvel, clumps.angmom, clumps.ori
    cforce, ctorque = clumps.force, clumps.torque
    pos, vel, angvel, force, torque, offset = (spheres.pos, spheres.vel, spheres.angvel, spheres.force, spheres.torque,
                                               spheres.offset)
    pos_at_build, travel_sq = travel.sphere_pos_at_build, travel.sphere_sq
    moved_far = 0
    for c in prange(cpos.shape[0]):
        leapfrog_clump(c, dt, damping, gx, gy, gz, member_start, members,
                       cpos, cvel, cangvel, cangmom, cori, inv_cmass, cinertia, cfixed, cforce, ctorque,
                       pos, vel, angvel, force, torque, offset)
        far = 0
        for k in range(member_start[c], member_start[c + 1]):
            far += _is_far(members[k], pos, pos_at_build, travel_sq)
        moved_far += far
    return moved_far


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def wall_motion(dt, walls, travel):
    """x_w ← x_w + v_w·dt for every wall; returns how many moved beyond their travel allowance."""
    far = 0
    wall_pos, wall_vel, at_build = walls.pos, walls.vel, travel.wall_pos_at_build
    for w in range(wall_pos.shape[0]):
        wall_pos[w] += wall_vel[w] * dt
        if (wall_pos[w] - at_build[w]) ** 2 > travel.wall_sq:
            far += 1
    return far


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _is_far(i, pos, pos_at_build, travel_sq):
    """1 if sphere i is farther than its travel limit sqrt(travel_sq[i]) from its place at the last build (or NaN)."""
    ex = pos[i, 0] - pos_at_build[i, 0]
    ey = pos[i, 1] - pos_at_build[i, 1]
    ez = pos[i, 2] - pos_at_build[i, 2]
    return 0 if ex * ex + ey * ey + ez * ez <= travel_sq[i] else 1  # NaN is far: the rebuild reports it


@njit(cache=True)
def wall_totals(walls):
    """Total force of the spheres on each wall [N], its outward normal part Σ −F·n [N] (what
    pushes a plane back, or a cylinder outwards: ≥ 0 in compression) and its contact count,
    summed in slot order.

    cand_list[c] is the wall of the c-th (sphere, wall) candidate, in sphere order,
    contact_force[c] the force of its sphere on it and normal[c] the contact's normal (towards
    the sphere; the force is 0 where it is not in contact).
    """
    wall_list, wall_active, wall_buffer, wall_normal = walls.cand_list, walls.active, walls.contact_force, \
        walls.normal
    wall_force, wall_normal_force, wall_contacts = walls.force, walls.normal_force, walls.contacts
    for w in range(wall_force.shape[0]):
        wall_force[w, 0] = wall_force[w, 1] = wall_force[w, 2] = 0.0
        wall_normal_force[w] = 0.0
        wall_contacts[w] = 0
    for c in range(wall_list.shape[0]):
        w = wall_list[c]
        wall_force[w, 0] += wall_buffer[c, 0]
        wall_force[w, 1] += wall_buffer[c, 1]
        wall_force[w, 2] += wall_buffer[c, 2]
        if wall_active[c]:
            wall_normal_force[w] -= (wall_buffer[c, 0] * wall_normal[c, 0] + wall_buffer[c, 1] * wall_normal[c, 1]
                                     + wall_buffer[c, 2] * wall_normal[c, 2])
        wall_contacts[w] += wall_active[c]
