"""Membrane load kernels: the pressure on the triangles, the edge springs, the nodes' forces.

A membrane is a set of nodes (point masses) joined into triangles; the triangle edges are axial
springs and the triangles carry the confining pressure. Loads (SI units):

* edge spring between nodes i, j: f = k·(L − L0) [N] (k [N/m], L, L0 [m]), force f·(xj − xi)/L
  on i (zero for L < L0 when tension-only);
* pressure σ [Pa] on the part of a triangle inside the active region (between the platens, and
  between the y walls when they bound the region; the triangle is clipped to it,
  membrane_geometry.clipped_area): area vector A [m²] (outward), follower load F = −σ·A (none on
  a triangle turned inside out, A·d < 0), fixed-direction load F = −σ·(A·d)·d (d the triangle's
  initial outward normal: "σ3 times the area projected on the face plane"; the projection is
  signed, so that the layers of a fold in the membrane cancel and the resultant stays σ times the
  region's projected area however the membrane wrinkles); each node gets F/3;
* inward only (the follower mode and the sleeve): the pressure part P of a node's load is cut to
  its inward component along the node's face normal nf, P ← P − max(P·nf, 0)·nf. A mesh without
  bending stiffness cannot resist a fin: where the grains give way at a corner, the triangles next
  to a node on the ridge overhang, their follower loads sum outward, and the fin would grow
  without bound against springs that, at 40 N/m, carry a few per cent of a node's pressure load;
* a node's force: its springs and pressure (the slow part, which the step loop may refresh only
  every few steps) plus the reactions of its sphere contacts (membrane_contact).

Every sum runs in a fixed order (per node over its edges, triangles and contact slots), so results
do not depend on the thread count.
"""

import math

import numpy as np
from numba import njit, prange

from . import FASTMATH
from .membrane_geometry import _scalar_bounds, clipped_area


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
def node_forces(law, sheet, contacts):
    """Force on every node [N] into sheet.node_force: springs, pressure (sheet.tri_force), then the
    sphere contacts' reactions (the sum node_motion makes with the slow part refreshed every step).
    law, sheet, contacts: bundles.MembraneLaw, MembraneSheet, MembraneContacts."""
    stiffness, tension_only, inward_only = law.stiffness, law.tension_only, law.inward_only
    node_pos, node_normal, node_force, tri_force = sheet.node_pos, sheet.node_normal, sheet.node_force, sheet.tri_force
    edge_start, edge_other, edge_rest = sheet.edge_start, sheet.edge_other, sheet.edge_rest
    tri_start, tri_list = sheet.tri_start, sheet.tri_list
    cand_start, cand_slot, cand_corner, cand_react = contacts.node_start, contacts.node_slot, contacts.node_corner, \
        contacts.react
    for n in prange(node_pos.shape[0]):
        fx, fy, fz = _slow_force(n, node_pos, stiffness, tension_only, edge_start, edge_other, edge_rest, tri_start,
                                 tri_list, tri_force, node_normal, inward_only)
        fx, fy, fz = _add_reactions(n, fx, fy, fz, cand_start, cand_slot, cand_corner, cand_react)
        node_force[n, 0], node_force[n, 1], node_force[n, 2] = fx, fy, fz


def pressure_resultant(node_pos, tri, tri_dir, pressure, follower, lo, hi, use_y, out):
    """Sum of the pressure loads of all triangles [N] into out (3,) (a Python launcher: a parallel
    kernel is not called from a serial compiled one)."""
    f = np.zeros((tri.shape[0], 3))
    pressure_loads(node_pos, tri, tri_dir, pressure, follower, lo, hi, use_y, f, np.empty((tri.shape[0], 16, 3)))
    out[:] = f.sum(axis=0)
