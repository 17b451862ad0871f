"""Membrane candidate kernels: the (sphere, triangle) pairs that may touch before the next build,
their distances, and their lists with the contact history carried over.

* candidate pairs: the spheres whose centre is within radius[i] + tri_reach[t] [m] of triangle t
  (closest distance, membrane_geometry.closest_on_triangle), found on a grid of spheres of cell
  r_max + the largest reach [m] that each triangle scans over its widened bounding box; sorted
  by sphere then triangle;
* candidate distances: |p − q| [m] from each candidate's sphere centre to its triangle (d0 of the
  contact kernel's skip test);
* candidate lists: CSR rows by sphere slot, the history (shear [N], normal, active) of the old
  candidate with the same sphere id and triangle carried over, and per node the (candidate,
  corner) entries that receive the contact reactions.

Pairs are counted in parallel per triangle and written at each triangle's offset, so the result
does not depend on the thread count.
"""

import math

import numpy as np
from numba import njit, prange

from .cells import cell_sort
from .membrane_geometry import closest_on_triangle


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
