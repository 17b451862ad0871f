"""The compiled step loop: K steps per call, Python never runs per step (numba only).

Per step, in Yade's order: the contact forces from the positions of the step (the owner of each
pair row sets its sphere's force and torque to the row's sum; then each sphere adds what it gets as
the second sphere of a pair and its wall contacts, always in the same order, so the result does
not depend on the thread count), the leapfrog update of every sphere, the wall totals, and
the walls moved by their velocities, and the membrane nodes (if any) moved. The loop returns early
when a sphere, a wall or a node has moved beyond its travel allowance since the last list build.
"""

from numba import njit, prange

from . import FASTMATH
from .contacts import CHUNK, sphere_pair_forces, wall_contact
from .integrate import leapfrog_clump, leapfrog_sphere
from .membrane_contact import sphere_membrane
from .membrane_geometry import region_bounds
from .membrane_loads import pressure_loads, slow_forces
from .membrane_nodes import node_displacements, step_nodes


# what a call of ``advance`` leaves to rebuild (engine.simulation.Rebuild names them)
REBUILD_NOTHING = 0
REBUILD_LISTS = 1                # a sphere or a wall moved beyond its travel allowance
REBUILD_MEMBRANE_CANDIDATES = 2  # only membrane nodes did: their contact candidates, not the lists


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def advance(nsteps, dt, damping, gravity,
            pos, vel, angvel, ori, radius, inv_mass, inv_inertia, material, fixed, force, torque,
            pos_at_build, sphere_travel_sq, wall_travel_sq,
            young, poisson, tan_friction,
            row_start, neighbor, pair_first, col_start, col_slot, col_owner, shear, normal, active, stiffness,
            pair_force, pair_overlap, col_force, col_torque, touching,
            wall_axis, wall_side, wall_pos, wall_vel, wall_material, wall_force, wall_contacts,
            wall_shear, wall_active, wall_buffer, wall_start, wall_list, wall_owner, wall_pos_at_build,
            clump, offset, member_start, members, cpos, cvel, cangvel, cangmom, cori, inv_cmass, cinertia, cfixed,
            cforce, ctorque, external, membrane, mem_stiffness, mem_tension_only, mem_pressure, mem_follower,
            mem_material, mem_damping, mem_chamfer, mem_inward_only, node_travel_sq, step0, mem_update_every):
    """Run up to ``nsteps`` steps. Returns (steps done, what must be rebuilt: REBUILD_NOTHING,
    REBUILD_LISTS (the neighbour lists) or REBUILD_MEMBRANE_CANDIDATES (a node moved far)).

    Spheres with clump[i] >= 0 are clump members: they are not integrated themselves; their clump
    sums their forces, moves and puts them in place (integrate.leapfrog_clump).

    Sphere i is checked only against its candidate walls wall_list[wall_start[i]:wall_start[i+1]]
    (those it may reach before the next build). A sphere i farther than sqrt(sphere_travel_sq[i]),
    or a wall farther than sqrt(wall_travel_sq), from its place at the last build ends the call so
    that the lists are rebuilt.

    external (N, 3) is a constant force on each sphere [N] (the equivalent-force boundary).
    membrane is the tuple of MembraneState and MembraneContacts arrays (Simulation._membrane_args;
    no nodes: no membrane); its contacts are computed with the walls' (kernels.membrane_contact),
    its nodes are moved after the bodies (kernels.membrane_nodes). The nodes' slow force (springs
    and pressure: kernels.membrane_loads.pressure_loads, slow_forces) is refreshed at the start
    of every step whose number (step0 + the steps done) is a multiple of mem_update_every, and
    whenever slow_at[0] < 0 (not computed yet); slow_at[0] holds the step of the last refresh.
    The nodes' distances from their places at the candidates' build (node_moved, for the
    contacts' skip test) are computed at the start of the call and kept up to date by step_nodes.
    """
    (node_pos, node_vel, node_force, node_inv_mass, node_normal, node_plane, node_hold_axis,
     node_hold_at, node_pos_at_build, tri, tri_dir,
     tri_force, edge_start, edge_other, edge_rest, tri_start, tri_list, region, cand_start, cand_tri, cand_dist,
     cand_region, cand_geom, cand_shear, cand_normal, cand_active, cand_react, ncand_start, ncand_slot, ncand_corner,
     node_moved, clip_scratch, node_slow, slow_at) = membrane
    has_membrane = node_pos.shape[0] > 0
    if has_membrane:  # (the nodes may have been moved since the last call)
        node_displacements(node_pos, node_pos_at_build, node_moved)
    n = pos.shape[0]
    nw = wall_axis.shape[0]
    gx, gy, gz = gravity[0], gravity[1], gravity[2]
    for step in range(nsteps):
        if has_membrane:
            lo, hi, use_y = region_bounds(wall_pos, region)  # the active region at the step's start
            if (step0 + step) % mem_update_every == 0 or slow_at[0] < 0:
                pressure_loads(node_pos, tri, tri_dir, mem_pressure, mem_follower, lo, hi, use_y, tri_force,
                               clip_scratch)
                slow_forces(node_pos, mem_stiffness, mem_tension_only, edge_start, edge_other, edge_rest, tri_start,
                            tri_list, tri_force, node_normal, mem_inward_only, node_slow)
                slow_at[0] = step0 + step
        # the pairs' row owners set force and torque; then each sphere adds what it gets as the
        # second sphere of a pair and its wall contacts, always in the same order
        sphere_pair_forces(dt, pos, vel, angvel, radius, material, young, poisson, tan_friction,
                           row_start, neighbor, pair_first, shear, normal, active, stiffness, pair_force,
                           pair_overlap, col_slot, col_force, col_torque, touching, force, torque)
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
                    i, w, dt, pos, vel, angvel, radius, material, young, poisson, tan_friction,
                    wall_axis, wall_side, wall_pos, wall_vel, wall_material, wall_shear, wall_active)
                force[i, 0] -= wfx
                force[i, 1] -= wfy
                force[i, 2] -= wfz
                torque[i, 0] += wtx
                torque[i, 1] += wty
                torque[i, 2] += wtz
                wall_buffer[i, w, 0], wall_buffer[i, w, 1], wall_buffer[i, w, 2] = wfx, wfy, wfz
            for i in range(a, b):
                for d in range(3):
                    force[i, d] += external[i, d]
                if has_membrane and cand_start[i] != cand_start[i + 1]:  # most spheres have no candidate
                    mfx, mfy, mfz, mtx, mty, mtz = sphere_membrane(
                        i, dt, pos, pos_at_build, vel, angvel, radius, material, young, poisson, tan_friction,
                        node_pos, node_moved, node_vel, tri, mem_material, cand_start, cand_tri, cand_dist,
                        cand_region, cand_geom, cand_shear, cand_normal, cand_active, cand_react)
                    force[i, 0] += mfx
                    force[i, 1] += mfy
                    force[i, 2] += mfz
                    torque[i, 0] += mtx
                    torque[i, 1] += mty
                    torque[i, 2] += mtz
            far = 0
            for i in range(a, b):
                if clump[i] >= 0:
                    continue
                leapfrog_sphere(i, dt, damping, gx, gy, gz, force[i, 0], force[i, 1], force[i, 2],
                                torque[i, 0], torque[i, 1], torque[i, 2],
                                pos, vel, angvel, ori, inv_mass, inv_inertia, fixed)
                far += _is_far(i, pos, pos_at_build, sphere_travel_sq)
            moved_far += far
        if cpos.shape[0] > 0:  # no parallel region to open for a sample of spheres
            for c in prange(cpos.shape[0]):
                leapfrog_clump(c, dt, damping, gx, gy, gz, member_start, members,
                               cpos, cvel, cangvel, cangmom, cori, inv_cmass, cinertia, cfixed, cforce, ctorque,
                               pos, vel, angvel, force, torque, offset)
                far = 0
                for k in range(member_start[c], member_start[c + 1]):
                    far += _is_far(members[k], pos, pos_at_build, sphere_travel_sq)
                moved_far += far
        if has_membrane:  # the slow force and this step's contact reactions, then the nodes move
            nodes_far = step_nodes(dt, mem_damping, node_pos, node_vel, node_force, node_inv_mass, node_normal,
                                   node_plane, mem_chamfer, node_hold_axis, node_hold_at, lo, hi, use_y,
                                   node_pos_at_build, node_travel_sq, node_moved, node_slow, ncand_start, ncand_slot,
                                   ncand_corner, cand_react)
        sum_wall_forces(wall_owner, wall_list, wall_active, wall_buffer, wall_force, wall_contacts)
        for w in range(nw):
            wall_pos[w] += wall_vel[w] * dt
            if (wall_pos[w] - wall_pos_at_build[w]) ** 2 > wall_travel_sq:
                moved_far += 1
        if moved_far > 0:
            return step + 1, REBUILD_LISTS
        if has_membrane and nodes_far > 0:
            return step + 1, REBUILD_MEMBRANE_CANDIDATES
    return nsteps, REBUILD_NOTHING


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _is_far(i, pos, pos_at_build, travel_sq):
    """1 if sphere i is farther than its travel limit sqrt(travel_sq[i]) from its place at the last build (or NaN)."""
    ex = pos[i, 0] - pos_at_build[i, 0]
    ey = pos[i, 1] - pos_at_build[i, 1]
    ez = pos[i, 2] - pos_at_build[i, 2]
    return 0 if ex * ex + ey * ey + ez * ez <= travel_sq[i] else 1  # NaN is far: the rebuild reports it


@njit(cache=True)
def sum_wall_forces(wall_owner, wall_list, wall_active, wall_buffer, wall_force, wall_contacts):
    """Total force of the spheres on each wall [N] and its contact count, summed in slot order.

    (wall_owner[c], wall_list[c]) is the c-th (sphere, wall) candidate, in sphere order.
    """
    for w in range(wall_force.shape[0]):
        wall_force[w, 0] = wall_force[w, 1] = wall_force[w, 2] = 0.0
        wall_contacts[w] = 0
    for c in range(wall_list.shape[0]):
        i = wall_owner[c]
        w = wall_list[c]
        wall_force[w, 0] += wall_buffer[i, w, 0]
        wall_force[w, 1] += wall_buffer[i, w, 1]
        wall_force[w, 2] += wall_buffer[i, w, 2]
        wall_contacts[w] += wall_active[i, w]
