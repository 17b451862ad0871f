"""Membrane node kernels: the nodes' motion under their forces, and their displacement since the
candidates' build.

Per node n (SI units):

* leapfrog with Cundall damping (laws.damp) under the force F [N], per component:
  a = F/m, v += dt·a·(1 − λ·sign(a·(v + a·dt/2))), x += dt·v (λ the damping ratio);
* a node outside the active region (u > 0, u its distance outside across the region's bounds
  [m]) is held by the cover plates, which move with the walls bounding the region:
  n·x ≥ plane − c·max(0, 1 − u/c) (position projected back, inward velocity removed), c the
  chamfer [m]; the plates are the face plane, chamfered at 45° over c along the region's border;
* a node with a hold axis keeps that coordinate fixed (zero velocity along it);
* a node clamped to a platen (hold axis CLAMP_BOTTOM or CLAMP_TOP: a membrane's end under its
  O-ring) keeps its x and y and moves with the platen: z = z_platen + hold_at (z_platen the
  region's bound at the step's start), at rest;
* node_moved[n] = |x − x_build| [m], the distance from its place at the last candidate build
  (for the contact kernel's skip test), and a count of the nodes beyond their travel limits
  (travel_sq [m²]) to trigger a rebuild.

Each node's move reads only its own state, so the parallel loops do not depend on the thread count.
"""

import math

from numba import njit, prange

from . import FASTMATH
from .laws import damp
from .membrane_geometry import _scalar_bounds
from .membrane_loads import _add_reactions


# hold axes of the nodes clamped to the bottom (z−) and top (z+) platen (0, 1, 2 hold a coordinate)
CLAMP_BOTTOM, CLAMP_TOP = 3, 4


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _outside(y, z, ylo, yhi, zlo, zhi):
    """Distance of a point outside the active region across its bounds [m] (≤ 0 inside): the
    largest of lo_z − z, z − hi_z (and lo_y − y, y − hi_y when the y walls bound it)."""
    return max(max(zlo - z, z - zhi), max(ylo - y, y - yhi))


# Takes arrays, not bundles: it runs inside a prange loop, where numba loses writes made through a
# named tuple's field (see engine.kernels.bundles); inlined, its arguments cost nothing.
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
    the squared distance of the node from its place at the last candidate build [m²]. A node
    clamped to a platen (CLAMP_BOTTOM, CLAMP_TOP) only follows it (module doc). (Arrays, not
    bundles: it runs inside a prange loop; see kernels.bundles.)"""
    a = node_hold_axis[n]
    if a == CLAMP_BOTTOM or a == CLAMP_TOP:
        node_pos[n, 2] = (zlo if a == CLAMP_BOTTOM else zhi) + node_hold_at[n]
        node_vel[n, 0] = node_vel[n, 1] = node_vel[n, 2] = 0.0
    else:
        _free_node(n, dt, damping, fx, fy, fz, node_pos, node_vel, node_inv_mass, node_normal, node_plane, chamfer,
                   a, node_hold_at, ylo, yhi, zlo, zhi)
    ex = node_pos[n, 0] - node_pos_at_build[n, 0]
    ey = node_pos[n, 1] - node_pos_at_build[n, 1]
    ez = node_pos[n, 2] - node_pos_at_build[n, 2]
    return ex * ex + ey * ey + ez * ez


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _free_node(n, dt, damping, fx, fy, fz, node_pos, node_vel, node_inv_mass, node_normal, node_plane, chamfer, a,
               node_hold_at, ylo, yhi, zlo, zhi):
    """The leapfrog, cover plates and hold axis ``a`` of a node that is not clamped (_move_node)."""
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
    if a >= 0:
        node_pos[n, a] = node_hold_at[n]
        node_vel[n, a] = 0.0


@njit(cache=True, inline="always")
def _node_arrays(sheet):
    """The node arrays _move_node reads and writes, out of the sheet's bundle (before a prange loop:
    see kernels.bundles)."""
    return (sheet.node_pos, sheet.node_vel, sheet.node_force, sheet.node_inv_mass, sheet.node_normal, sheet.node_plane,
            sheet.node_hold_axis, sheet.node_hold_at)


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def move_nodes(dt, law, sheet, lo, hi, use_y, node_pos_at_build, travel_sq):
    """Move every node under sheet.node_force (_move_node, in place; law: bundles.MembraneLaw,
    sheet: bundles.MembraneSheet). Returns how many nodes moved beyond their travel limits
    (travel_sq (M,) [m²])."""
    far = 0
    ylo, yhi, zlo, zhi = _scalar_bounds(lo, hi, use_y)
    damping, chamfer = law.damping, law.chamfer
    node_pos, node_vel, node_force, node_inv_mass, node_normal, node_plane, hold_axis, hold_at = _node_arrays(sheet)
    for n in prange(node_pos.shape[0]):
        moved_sq = _move_node(n, dt, damping, node_force[n, 0], node_force[n, 1], node_force[n, 2], node_pos, node_vel,
                              node_inv_mass, node_normal, node_plane, chamfer, hold_axis, hold_at, ylo, yhi, zlo, zhi,
                              node_pos_at_build)
        far += 0 if moved_sq <= travel_sq[n] else 1
    return far


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def node_motion(dt, law, sheet, contacts, travel_sq, node_moved, lo, hi, use_y):
    """Move every node under its slow force (sheet.node_slow: springs and pressure, slow_forces)
    plus the reactions of its sphere contacts (bundles.MembraneContacts), in one parallel loop, in
    place (every force of the step is known before the loop: a node's move reads only its own
    state). node_moved[n] is set to the node's distance from its place at the last candidate
    build [m]. Returns how many nodes moved beyond their travel limits (travel_sq (M,) [m²])."""
    far = 0
    ylo, yhi, zlo, zhi = _scalar_bounds(lo, hi, use_y)
    damping, chamfer = law.damping, law.chamfer
    node_pos, node_vel, node_force, node_inv_mass, node_normal, node_plane, hold_axis, hold_at = _node_arrays(sheet)
    node_slow, at_build = sheet.node_slow, contacts.node_pos_at_build
    cand_start, cand_slot, cand_corner, cand_react = (contacts.node_start, contacts.node_slot, contacts.node_corner,
                                                      contacts.react)
    for n in prange(node_pos.shape[0]):
        fx, fy, fz = _add_reactions(n, node_slow[n, 0], node_slow[n, 1], node_slow[n, 2], cand_start, cand_slot,
                                    cand_corner, cand_react)
        node_force[n, 0], node_force[n, 1], node_force[n, 2] = fx, fy, fz
        moved_sq = _move_node(n, dt, damping, fx, fy, fz, node_pos, node_vel, node_inv_mass, node_normal, node_plane,
                              chamfer, hold_axis, hold_at, ylo, yhi, zlo, zhi, at_build)
        node_moved[n] = math.sqrt(moved_sq)
        far += 0 if moved_sq <= travel_sq[n] else 1
    return far


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def node_displacements(node_pos, node_pos_at_build, node_moved):
    """node_moved[n] = |node_pos[n] − node_pos_at_build[n]| [m] (what node_motion keeps up to date)."""
    for n in prange(node_pos.shape[0]):
        ex = node_pos[n, 0] - node_pos_at_build[n, 0]
        ey = node_pos[n, 1] - node_pos_at_build[n, 1]
        ez = node_pos[n, 2] - node_pos_at_build[n, 2]
        node_moved[n] = math.sqrt(ex * ex + ey * ey + ez * ez)
