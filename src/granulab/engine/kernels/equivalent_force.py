"""The equivalent-force boundary's grid work (numba only): face cells, the outermost surface of
each cell, the tapered loads and the column extents.

A face grid lies on the plane of the lateral axis b and z; it is shared by the two faces of the
loaded axis a (the faces a− and a+) and its cells are the columns of the volume estimate. Every
loop runs in sphere order on one thread, so the results do not depend on the thread count.
"""

import math

import numpy as np
from numba import njit

from . import FASTMATH


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def surface_span(pos, radius, axis):
    """(min(x − r), max(x + r)) over the spheres along ``axis`` [m]."""
    lo = math.inf
    hi = -math.inf
    for i in range(pos.shape[0]):
        lo = min(lo, pos[i, axis] - radius[i])
        hi = max(hi, pos[i, axis] + radius[i])
    return lo, hi


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def face_cells(pos, b, lo, hi, nb, z0, z1, nz):
    """Cell of each sphere centre in the nb × nz grid on [lo, hi] × [z0, z1] of the (b, z) plane.

    Cell index ib·nz + iz with ib = ⌊(x_b − lo)/(hi − lo)·nb⌋ and iz = ⌊(z − z0)/(z1 − z0)·nz⌋,
    clamped into the grid along b; −1 for a centre outside [z0, z1] (between the platens only).
    """
    n = pos.shape[0]
    cell = np.empty(n, dtype=np.int64)
    for i in range(n):
        z = pos[i, 2]
        if z < z0 or z > z1:
            cell[i] = -1
            continue
        ib = min(max(int(math.floor((pos[i, b] - lo) / (hi - lo) * nb)), 0), nb - 1)
        iz = min(max(int(math.floor((z - z0) / (z1 - z0) * nz)), 0), nz - 1)
        cell[i] = ib * nz + iz
    return cell


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def cell_reach(pos, radius, cell, axis, ncell):
    """Outermost surface of each cell on both faces of ``axis`` [m]: (R−, R+) with
    R−_c = max over the cell's spheres of −x + r and R+_c = max of x + r (−inf: an empty cell)."""
    minus = np.full(ncell, -math.inf)
    plus = np.full(ncell, -math.inf)
    for i in range(pos.shape[0]):
        c = cell[i]
        if c < 0:
            continue
        minus[c] = max(minus[c], radius[i] - pos[i, axis])
        plus[c] = max(plus[c], radius[i] + pos[i, axis])
    return minus, plus


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def tapered_loads(pos, radius, cell, axis, side, reach, depth, total, face, b_lo, b_hi, external):
    """Add one face's load to ``external`` (N, 3) [N]; returns the number of occupied cells m.

    The face is the side ``side`` (±1) of ``axis``, at the outward position ``face`` (its last
    position times side) [m]; sphere i reaches out to ρ_i = side·x_i + r_i, its cell c to
    R_c = reach[c]. Each occupied cell carries total/m, shared by the weights

        w_i = max(0, ρ_i − (R_c − δ)) · e_i,   e_i = clip(1 + (D_b,i − D_a,i)/δ, 0, 1),

    normalised over the cell (δ = ``depth`` [m] > 0), along the inward normal −side:
    F_i = −side · (total/m) · w_i / Σ_(j in c) w_j. A cell with no positive weight is not
    occupied. D_a,i = face − ρ_i is how deep the sphere lies behind this face, D_b,i how deep
    behind the nearer face of the other lateral axis b (faces at ``b_lo``, ``b_hi``; ±inf for
    rigid walls: e = 1): a sphere on a b face does not carry this face's load (the outermost
    sphere of an edge cell at a rounded corner may be one, far inside this face, and would be
    pushed along that face). Every factor is continuous in the positions (R_c is a maximum of
    continuous functions), so the loads move smoothly from one sphere to the next when the
    outermost one changes.
    """
    b = 1 - axis
    n, ncell = pos.shape[0], reach.shape[0]
    weight = np.zeros(n)
    weight_sum = np.zeros(ncell)
    for i in range(n):
        c = cell[i]
        if c < 0:
            continue
        rho = side * pos[i, axis] + radius[i]
        behind_b = min(b_hi - (pos[i, b] + radius[i]), (pos[i, b] - radius[i]) - b_lo)
        own = min(max(1.0 + (behind_b - (face - rho)) / depth, 0.0), 1.0)
        weight[i] = max(0.0, rho - (reach[c] - depth)) * own
        weight_sum[c] += weight[i]
    occupied = 0
    for c in range(ncell):
        if weight_sum[c] > 0.0:
            occupied += 1
    if occupied == 0:
        return 0
    cell_load = total / occupied
    for i in range(n):
        if weight[i] > 0.0:
            external[i, axis] -= side * (cell_load * (weight[i] / weight_sum[cell[i]]))
    return occupied


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def column_extents(minus, plus):
    """(Σ extents [m], occupied columns) of the columns of a face grid: the extent of column c
    along the loaded axis is max(x + r) − min(x − r) = R+_c + R−_c over its spheres (empty
    columns count nothing)."""
    total = 0.0
    occupied = 0
    for c in range(plus.shape[0]):
        if plus[c] > -math.inf:
            total += plus[c] + minus[c]
            occupied += 1
    return total, occupied


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def median_reach(reach):
    """Median of the outermost surfaces R_c of the occupied cells of a face [m] (NaN: none)."""
    occupied = 0
    for c in range(reach.shape[0]):
        if reach[c] > -math.inf:
            occupied += 1
    if occupied == 0:
        return math.nan
    values = np.empty(occupied)
    k = 0
    for c in range(reach.shape[0]):
        if reach[c] > -math.inf:
            values[k] = reach[c]
            k += 1
    return np.median(values)
