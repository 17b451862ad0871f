"""Broad phase (numba only): counting-sort cell list, CSR half pair list, history carry-over.

A pair (i, j), i < j (slots), is a candidate when |xi − xj| < ri + hi + rj + hj at build time,
hi the travel sphere i may make before the next build (neighbors.NeighborList: skin/2, more for
fast spheres). The list stays valid until some sphere i has moved more than hi since then (two
spheres can close the gap by at most the sum of their displacements).
"""

import math

import numpy as np
from numba import njit, prange

from .wall_geometry import wall_distance


@njit(cache=True, error_model="numpy")
def bounds(pos):
    """(lo, hi): the corners of the bounding box of the points (N, 3)."""
    lo = pos[0].copy()
    hi = pos[0].copy()
    for i in range(1, pos.shape[0]):
        for a in range(3):
            lo[a] = min(lo[a], pos[i, a])
            hi[a] = max(hi[a], pos[i, a])
    return lo, hi


@njit(cache=True, error_model="numpy")
def wall_candidates(pos, reach_radius, wall_kind, wall_axis, wall_side, wall_pos, wall_centre, wall_travel):
    """CSR (start, wall) of the walls each sphere may touch before the next build: surface gap
    d − r_i < h_i + h_w (d the centre's distance from the wall, wall_geometry.wall_distance),
    reach_radius[i] = r_i + h_i the sphere's radius plus the travel it may make, wall_travel = h_w
    the walls' [m]. A (sphere, wall) pair that is no candidate cannot touch before the next build."""
    n, nw = pos.shape[0], wall_axis.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    walls = np.empty(n * nw, dtype=np.int64)
    m = 0
    for i in range(n):
        for w in range(nw):
            d = wall_distance(i, w, pos, wall_kind, wall_axis, wall_side, wall_pos, wall_centre)[0]
            if d - reach_radius[i] < wall_travel:
                walls[m] = w
                m += 1
        start[i + 1] = m
    return start, walls[:m].copy()


@njit(cache=True, error_model="numpy")
def carry_wall_history(new_slot, old_owner, old_list, old_shear, old_active, old_force, old_normal, start, walls,
                       shear, active, force, normal):
    """Move each active sphere–wall contact of the old candidates to its place among the new ones
    (start, walls: wall_candidates'): its shear force, flag, last force and normal. new_slot[old] maps
    the spheres' old slots to new ones. Returns the number of active contacts that found no
    place (0 in practice: a sphere in contact with a wall is its candidate)."""
    lost = 0
    for c in range(old_list.shape[0]):
        if not old_active[c]:
            continue
        i = new_slot[old_owner[c]]
        w = old_list[c]
        found = -1
        for d in range(start[i], start[i + 1]):
            if walls[d] == w:
                found = d
        if found < 0:
            lost += 1
            continue
        active[found] = 1
        for a in range(3):
            shear[found, a] = old_shear[c, a]
            force[found, a] = old_force[c, a]
            normal[found, a] = old_normal[c, a]
    return lost


@njit(cache=True, error_model="numpy")
def cell_sort(pos, lo, cell_size, dims):
    """Counting sort of the spheres into cells of a regular grid.

    Returns (order, cell_start): slot order[k] is the k-th sphere in cell order; the spheres of
    cell c are order[cell_start[c]:cell_start[c + 1]]. Positions outside the grid are clamped.
    """
    n = pos.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    cell = np.empty(n, dtype=np.int64)
    count = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        c = 0
        for a in range(3):
            c = c * dims[a] + _cell_coordinate(pos[i, a], lo[a], cell_size, dims[a])
        cell[i] = c
        count[c + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1
    return order, count


@njit(cache=True, inline="always", error_model="numpy")
def _cell_coordinate(x, lo, cell_size, dim):
    q = int(math.floor((x - lo) / cell_size))
    return min(max(q, 0), dim - 1)


@njit(cache=True, inline="always", error_model="numpy")
def _scan_cells(i, pos, reach_radius, reach_max, clump, lo, cell_size, dims, cell_start, out, base, room):
    """Count the candidates j > i of sphere i, |xi − xj| < e_i + e_j with e = reach_radius (radius
    plus the travel each may make before the next build), and write the first ``room`` of them
    from out[base]. Members of one clump (clump[i] == clump[j] >= 0) are never candidates.

    Sphere i scans the cells within L = ceil((e_i + reach_max)/cell_size) of its own along each axis
    (reach_max: the largest e): L = 1, the 27 cells around it, where cells are as large as the
    largest pair's cut-off; more where cells are smaller than that (samples of very unequal sizes,
    NeighborList._grid).

    out[base + room] is a slack slot that takes the writes past ``room``: the loop stores every
    visited j and advances only on a hit, without a branch. The spheres are in cell order and
    the cells are visited in increasing index, so the candidates come out sorted.
    """
    cx = _cell_coordinate(pos[i, 0], lo[0], cell_size, dims[0])
    cy = _cell_coordinate(pos[i, 1], lo[1], cell_size, dims[1])
    cz = _cell_coordinate(pos[i, 2], lo[2], cell_size, dims[2])
    xi, yi, zi, ei = pos[i, 0], pos[i, 1], pos[i, 2], reach_radius[i]
    layers = max(int(math.ceil((ei + reach_max) / cell_size)), 1)
    ci = clump[i]
    found = 0
    for ox in range(max(cx - layers, 0), min(cx + layers + 1, dims[0])):
        for oy in range(max(cy - layers, 0), min(cy + layers + 1, dims[1])):
            row = (ox * dims[1] + oy) * dims[2]
            # the cells oz-L .. oz+L of one (ox, oy) column are contiguous in the sorted order
            first = max(cell_start[row + max(cz - layers, 0)], i + 1)
            last = cell_start[row + min(cz + layers + 1, dims[2])]
            for j in range(first, last):
                dx = pos[j, 0] - xi
                dy = pos[j, 1] - yi
                dz = pos[j, 2] - zi
                cut = ei + reach_radius[j]
                out[base + min(found, room)] = j
                found += 1 if dx * dx + dy * dy + dz * dz < cut * cut and (ci < 0 or clump[j] != ci) else 0
    return found


@njit(cache=True, parallel=True, error_model="numpy")
def build_half_list(pos, reach_radius, clump, lo, cell_size, dims, cell_start):
    """CSR half list of a cell-ordered packing: (row_start, neighbor), neighbours sorted per row;
    pairs closer than the sum of their reach radii (_scan_cells).

    One scan per sphere into rows of a fixed capacity, then a compaction; a row that overflows
    the capacity (rare: very unequal radii) is scanned again with the exact count.
    """
    n = pos.shape[0]
    capacity = 48
    stride = capacity + 1  # one slack slot per row
    scratch = np.empty(n * stride, dtype=np.uint32)
    counts = np.zeros(n + 1, dtype=np.int64)
    reach_max = reach_radius.max() if n else 0.0
    for i in prange(n):
        counts[i + 1] = _scan_cells(i, pos, reach_radius, reach_max, clump, lo, cell_size, dims, cell_start, scratch,
                                    i * stride, capacity)
    for i in range(n):
        counts[i + 1] += counts[i]
    neighbor = np.empty(counts[n], dtype=np.uint32)
    for i in prange(n):
        first = counts[i]
        count = counts[i + 1] - first
        if count <= capacity:
            for c in range(count):
                neighbor[first + c] = scratch[i * stride + c]
        else:
            row = np.empty(count + 1, dtype=np.uint32)
            _scan_cells(i, pos, reach_radius, reach_max, clump, lo, cell_size, dims, cell_start, row, 0, count)
            neighbor[first:first + count] = row[:count]
    return counts, neighbor


@njit(cache=True, error_model="numpy")
def transpose_list(n, row_start, neighbor):
    """The transposed list: for each sphere j the slots col_start[j] .. col_start[j + 1] − 1, one
    per pair k in which j is the second member; col_slot[k] is the slot of pair k and
    col_owner[slot] its sphere j.

    Returns (col_start, col_slot, col_owner).
    """
    col_start = np.zeros(n + 1, dtype=np.int64)
    for k in range(neighbor.shape[0]):
        col_start[neighbor[k] + 1] += 1
    for j in range(n):
        col_start[j + 1] += col_start[j]
    fill = col_start[:-1].copy()
    col_slot = np.empty(neighbor.shape[0], dtype=np.uint32)
    col_owner = np.empty(neighbor.shape[0], dtype=np.uint32)
    for i in range(n):
        for k in range(row_start[i], row_start[i + 1]):
            j = neighbor[k]
            col_slot[k] = fill[j]
            col_owner[fill[j]] = j
            fill[j] += 1
    return col_start, col_slot, col_owner


@njit(cache=True, error_model="numpy")
def carry_history(new_slot, old, new):
    """Move each active contact of the old list to its new place: its history (shear force, normal,
    stiffness, rolling and twisting moments) and its last force and overlap, so that measures read after a rebuild still see the
    contact forces of the last step (the torque buffer is recomputed before it is read).

    ``new_slot[old]`` maps old slots to new ones. When the order of a pair flips, its normal, shear
    force, force and moments flip sign (exactly). Returns the number of active contacts that found no place
    (they can only be pairs that separated beyond the cut-off, so this is 0 in practice).
    old, new: the lists' bundles.Pairs.
    """
    old_row_start, old_neighbor, old_shear, old_normal = old.row_start, old.neighbor, old.shear, old.normal
    old_active, old_stiffness, old_force, old_overlap = old.active, old.stiffness, old.force, old.overlap
    row_start, neighbor, shear, normal = new.row_start, new.neighbor, new.shear, new.normal
    active, stiffness, force, overlap = new.active, new.stiffness, new.force, new.overlap
    old_moment, old_twist, moment, twist = old.moment, old.twist, new.moment, new.twist
    lost = 0
    for i in range(old_row_start.shape[0] - 1):
        for k in range(old_row_start[i], old_row_start[i + 1]):
            if not old_active[k]:
                continue
            a = new_slot[i]
            b = new_slot[old_neighbor[k]]
            sign = 1.0
            if a > b:
                a, b = b, a
                sign = -1.0
            lo, hi = row_start[a], row_start[a + 1]
            # rows are sorted: binary search for b
            while lo < hi:
                mid = (lo + hi) // 2
                if neighbor[mid] < b:
                    lo = mid + 1
                else:
                    hi = mid
            if lo < row_start[a + 1] and neighbor[lo] == b:
                for c in range(3):
                    shear[lo, c] = sign * old_shear[k, c]
                    normal[lo, c] = sign * old_normal[k, c]
                    force[lo, c] = sign * old_force[k, c]
                    moment[lo, c] = sign * old_moment[k, c]
                    twist[lo, c] = sign * old_twist[k, c]
                overlap[lo] = old_overlap[k]
                stiffness[lo, 0] = old_stiffness[k, 0]
                stiffness[lo, 1] = old_stiffness[k, 1]
                active[lo] = 1
            else:
                lost += 1
    return lost
