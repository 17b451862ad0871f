"""The equivalent-force boundary's grid work (numba kernels): face cells, the outermost surface of
each cell, the tapered loads, the faces' positions and the column volume.

A face grid lies on the plane of the lateral axis b and z; it is shared by the two faces of the
loaded axis a (the faces a− and a+) and its cells are the columns of the volume estimate. It has
nz rows between the platens; row k spans [lo_k, hi_k] along b and has nb cells; cell c = ib·nz +
iz, so its row is c mod nz. Every loop runs in sphere (or cell) order on one thread, so the
results do not depend on the thread count.
"""

import math

import numpy as np
from numba import njit

from ...engine import FASTMATH


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def face_cells(pos, b, lo, hi, nb, z0, z1):
    """Cell of each sphere centre in the grid of nz = len(lo) rows of nb cells (module doc).

    iz = ⌊(z − z0)/(z1 − z0)·nz⌋ and ib = ⌊(x_b − lo_iz)/(hi_iz − lo_iz)·nb⌋, clamped into the
    grid along b; −1 for a centre outside [z0, z1] (between the platens only).
    """
    n, nz = pos.shape[0], lo.shape[0]
    cell = np.empty(n, dtype=np.int64)
    for i in range(n):
        z = pos[i, 2]
        if z < z0 or z > z1:
            cell[i] = -1
            continue
        iz = min(max(int(math.floor((z - z0) / (z1 - z0) * nz)), 0), nz - 1)
        ib = min(max(int(math.floor((pos[i, b] - lo[iz]) / (hi[iz] - lo[iz]) * nb)), 0), nb - 1)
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
def tapered_loads(pos, radius, cell, axis, side, reach, depth, nominal, face, b_lo, b_hi, external):
    """Add one face's load to ``external`` (N, 3) [N]; returns the number of occupied cells.

    The face is the side ``side`` (±1) of ``axis``, row k of it at the outward position face_k
    (its last position times side) [m]; sphere i, in row k, reaches out to ρ_i = side·x_i + r_i,
    its cell c to R_c = reach[c]. Row k carries T_k = Σ over its cells of ``nominal`` (σ × the
    cell's area [N]), an occupied cell nominal_c · T_k / Σ_(occupied in k) nominal (the loads of
    the rows with no occupied cell, if any, go to all occupied cells in proportion), shared by
    the weights

        w_i = max(0, ρ_i − (R_c − δ)) · e_i,   e_i = clip(1 + (D_b,i − D_a,i)/δ, 0, 1),

    normalised over the cell (δ = ``depth`` [m] > 0), along the inward normal −side. A cell with
    no positive weight is not occupied. D_a,i = face_k − ρ_i is how deep the sphere lies behind
    this face, D_b,i how deep behind the nearer face of the other lateral axis b (row k of those
    at ``b_lo``, ``b_hi``; ±inf for rigid walls: e = 1): a sphere on a b face does not carry this
    face's load (the outermost sphere of an edge cell at a rounded corner may be one, far inside
    this face, and would be pushed along that face). Every factor is continuous in the positions
    (R_c is a maximum of continuous functions), so the loads move smoothly from one sphere to the
    next when the outermost one changes.
    """
    b = 1 - axis
    n, ncell, nz = pos.shape[0], reach.shape[0], face.shape[0]
    weight = np.zeros(n)
    weight_sum = np.zeros(ncell)
    for i in range(n):
        c = cell[i]
        if c < 0:
            continue
        rho = side * pos[i, axis] + radius[i]
        taper = rho - (reach[c] - depth)
        if taper <= 0.0:  # most spheres: deeper than δ
            continue
        k = c % nz
        behind_b = min(b_hi[k] - (pos[i, b] + radius[i]), (pos[i, b] - radius[i]) - b_lo[k])
        own = min(max(1.0 + (behind_b - (face[k] - rho)) / depth, 0.0), 1.0)
        weight[i] = taper * own
        weight_sum[c] += weight[i]
    row_total = np.zeros(nz)
    row_carried = np.zeros(nz)
    occupied = 0
    for c in range(ncell):
        row_total[c % nz] += nominal[c]
        if weight_sum[c] > 0.0:
            row_carried[c % nz] += nominal[c]
            occupied += 1
    if occupied == 0:
        return 0
    total = 0.0
    lost = 0.0
    for k in range(nz):
        total += row_total[k]
        if row_carried[k] == 0.0:
            lost += row_total[k]
    row_scale = np.zeros(nz)
    for k in range(nz):
        if row_carried[k] > 0.0:
            row_scale[k] = row_total[k] / row_carried[k] * (total / (total - lost))
    for i in range(n):
        if weight[i] > 0.0:
            c = cell[i]
            external[i, axis] -= side * (nominal[c] * row_scale[c % nz] * (weight[i] / weight_sum[c]))
    return occupied


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def row_medians(reach, nz):
    """Median over each row's occupied cells of their outermost surfaces R_c [m] (nz,) (NaN:
    a row with no occupied cell)."""
    nb = reach.shape[0] // nz
    out = np.full(nz, math.nan)
    values = np.empty(nb)
    for k in range(nz):
        m = 0
        for ib in range(nb):
            r = reach[ib * nz + k]
            if r > -math.inf:
                values[m] = r
                m += 1
        if m > 0:
            out[k] = np.median(values[:m])
    return out


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def column_volume(pos, radius, axis, z0, z1, nz, cell_size):
    """(V [m³], Σ extents [m], occupied columns) of the columns along ``axis`` (Cavalieri).

    The (b, z) plane between the platens has nz rows; row k spans its spheres' outer surfaces
    along b, [min(x_b − r), max(x_b + r)], in nb_k = max(1, round(width_k/``cell_size``)) columns
    (a sphere in the column of its centre). The extent of a column along ``axis`` is max(x + r) −
    min(x − r) over its spheres (an empty column: 0), and V = Σ column area × extent. A grain
    that stands out of a b face widens its row by up to a grain, but only its own short column
    gets the width.
    """
    b = 1 - axis
    n = pos.shape[0]
    row = np.full(n, -1, dtype=np.int64)
    lo = np.full(nz, math.inf)
    hi = np.full(nz, -math.inf)
    for i in range(n):
        z = pos[i, 2]
        if z < z0 or z > z1:
            continue
        k = min(max(int(math.floor((z - z0) / (z1 - z0) * nz)), 0), nz - 1)
        row[i] = k
        lo[k] = min(lo[k], pos[i, b] - radius[i])
        hi[k] = max(hi[k], pos[i, b] + radius[i])
    count = np.zeros(nz, dtype=np.int64)
    start = np.zeros(nz + 1, dtype=np.int64)
    for k in range(nz):
        if hi[k] > lo[k]:
            count[k] = max(1, int(round((hi[k] - lo[k]) / cell_size)))
        start[k + 1] = start[k] + count[k]
    low = np.full(start[nz], math.inf)
    high = np.full(start[nz], -math.inf)
    for i in range(n):
        k = row[i]
        if k < 0:
            continue
        j = min(max(int(math.floor((pos[i, b] - lo[k]) / (hi[k] - lo[k]) * count[k])), 0), count[k] - 1)
        c = start[k] + j
        low[c] = min(low[c], pos[i, axis] - radius[i])
        high[c] = max(high[c], pos[i, axis] + radius[i])
    dz = (z1 - z0) / nz
    volume = 0.0
    total = 0.0
    occupied = 0
    for k in range(nz):
        for c in range(start[k], start[k + 1]):
            if high[c] > -math.inf:
                volume += (hi[k] - lo[k]) / count[k] * dz * (high[c] - low[c])
                total += high[c] - low[c]
                occupied += 1
    return volume, total, occupied


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def face_median(reach):
    """Median over all occupied cells of a face of their outermost surfaces R_c [m] (NaN: none)."""
    values = np.empty(reach.shape[0])
    m = 0
    for c in range(reach.shape[0]):
        if reach[c] > -math.inf:
            values[m] = reach[c]
            m += 1
    if m == 0:
        return math.nan
    return np.median(values[:m])
