"""3-D Delaunay tessellation of particle centres (numba, Bowyer–Watson), for the strain field.

scipy's Qhull takes about 0.11 s for 8,300 points; the field output of a test needs one
tessellation per snapshot, so this module builds it in about 0.04 s:

* the points are centred and scaled into [−1, 1]³ and inserted in the order of a Morton curve
  (consecutive points are close, so each point is located by a short walk from the last new
  tetrahedron), inside a large enclosing tetrahedron (its vertices ~300 box sizes away);
* each point removes the cavity of tetrahedra whose circumsphere holds it (a search through the
  neighbours of the one that contains it); the cavity is grown by any tetrahedron behind a boundary
  face that the point does not see strictly (a floating-point guard, which keeps every new
  tetrahedron positively oriented) and is filled by joining the point to the cavity's boundary;
* at the end the tetrahedra with a vertex of the enclosing one are dropped. What is left is the
  Delaunay tessellation of the points less the few flattest hull tetrahedra (circumradius above
  about a hundred box sizes), which the strain field leaves out anyway.

The result is checked (every tetrahedron positively oriented, every face shared by two
tetrahedra, the volumes adding up to the enclosing one's); a check that fails (degenerate input,
e.g. repeated points) falls back to scipy.spatial.Delaunay, so ``delaunay`` always returns a
tessellation. Tetrahedra are returned as (T, 4) int64 point indices, positively oriented:
det[x1 − x0, x2 − x0, x3 − x0] > 0.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_BIG = 300.0  # enclosing tetrahedron: vertices at ±_BIG (the points are in [−1, 1]³)


@njit(cache=True, inline="always")
def _orient(p, a, b, c, d):
    ux, uy, uz = p[b, 0] - p[a, 0], p[b, 1] - p[a, 1], p[b, 2] - p[a, 2]
    vx, vy, vz = p[c, 0] - p[a, 0], p[c, 1] - p[a, 1], p[c, 2] - p[a, 2]
    wx, wy, wz = p[d, 0] - p[a, 0], p[d, 1] - p[a, 1], p[d, 2] - p[a, 2]
    return ux * (vy * wz - vz * wy) - uy * (vx * wz - vz * wx) + uz * (vx * wy - vy * wx)


@njit(cache=True)
def _sphere(p, tv, sph, t):
    """Circumsphere (centre relative to vertex 0, radius²) of tetrahedron t into sph[t]."""
    a, b, c, d = tv[t, 0], tv[t, 1], tv[t, 2], tv[t, 3]
    ux, uy, uz = p[b, 0] - p[a, 0], p[b, 1] - p[a, 1], p[b, 2] - p[a, 2]
    vx, vy, vz = p[c, 0] - p[a, 0], p[c, 1] - p[a, 1], p[c, 2] - p[a, 2]
    wx, wy, wz = p[d, 0] - p[a, 0], p[d, 1] - p[a, 1], p[d, 2] - p[a, 2]
    uu, vv, ww = ux * ux + uy * uy + uz * uz, vx * vx + vy * vy + vz * vz, wx * wx + wy * wy + wz * wz
    # v × w, w × u, u × v
    ax, ay, az = vy * wz - vz * wy, vz * wx - vx * wz, vx * wy - vy * wx
    bx, by, bz = wy * uz - wz * uy, wz * ux - wx * uz, wx * uy - wy * ux
    cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    det = ux * ax + uy * ay + uz * az
    if det <= 0.0:
        sph[t, 0] = 0.0
        sph[t, 1] = 0.0
        sph[t, 2] = 0.0
        sph[t, 3] = np.inf  # flat: any point may remove it
        return
    s = 0.5 / det
    ox = (uu * ax + vv * bx + ww * cx) * s
    oy = (uu * ay + vv * by + ww * cy) * s
    oz = (uu * az + vv * bz + ww * cz) * s
    sph[t, 0] = ox
    sph[t, 1] = oy
    sph[t, 2] = oz
    sph[t, 3] = ox * ox + oy * oy + oz * oz


@njit(cache=True, inline="always")
def _inside(p, tv, sph, t, q):
    a = tv[t, 0]
    dx = p[q, 0] - p[a, 0] - sph[t, 0]
    dy = p[q, 1] - p[a, 1] - sph[t, 1]
    dz = p[q, 2] - p[a, 2] - sph[t, 2]
    return dx * dx + dy * dy + dz * dz < sph[t, 3]


@njit(cache=True)
def _locate(p, tv, nb, t, q, rot):
    """Visibility walk from tetrahedron t to the one that holds point q; returns (tetrahedron,
    rot, ok). ``rot`` turns the order the faces are tried in, so that the walk cannot cycle."""
    steps = 0
    while True:
        moved = False
        for k in range(4):
            i = (k + rot) & 3
            a, b, c = tv[t, (i + 1) & 3], tv[t, (i + 2) & 3], tv[t, (i + 3) & 3]
            # face opposite vertex i; q is beyond it when (a, b, c, q) has the sign that
            # (a, b, c, vertex i) does not: vertex i's is + for odd i, − for even i (a
            # positively oriented tetrahedron, a cyclic shift of its vertices)
            o_q = _orient(p, a, b, c, q)
            if (o_q < 0.0) if (i & 1) == 1 else (o_q > 0.0):
                u = nb[t, i]
                if u >= 0:
                    t = u
                    moved = True
                    break
        rot += 1
        steps += 1
        if not moved:
            return t, rot, True
        if steps > 100000:
            return t, rot, False


@njit(cache=True)
def _cavity(p, tv, nb, sph, stamp, mark, cavity, t, q):
    """The tetrahedra whose circumsphere holds q, connected to t (the tetrahedron that holds q, a
    seed even where q is on its sphere: cospherical points, as in a lattice), into cavity[:nc],
    stamped ``mark``; returns nc, or −1 when the cavity array is full."""
    nc = 1
    cavity[0] = t
    stamp[t] = mark
    head = 0
    while head < nc:
        c = cavity[head]
        head += 1
        for i in range(4):
            u = nb[c, i]
            if u >= 0 and stamp[u] != mark and _inside(p, tv, sph, u, q):
                if nc >= cavity.shape[0]:
                    return -1
                stamp[u] = mark
                cavity[nc] = u
                nc += 1
    return nc


@njit(cache=True)
def _boundary(p, tv, nb, stamp, mark, cavity, nc, q, bt, bi, bu):
    """The boundary faces of the cavity (cavity tetrahedron bt, face bi, outside neighbour bu),
    the cavity grown by the tetrahedron behind any face that q does not see strictly; returns
    (nc, number of faces), or (−1, 0) when something went wrong."""
    while True:
        nbnd = 0
        grown = False
        for ci in range(nc):
            c = cavity[ci]
            for i in range(4):
                u = nb[c, i]
                if u >= 0 and stamp[u] == mark:
                    continue
                a, b, d = tv[c, (i + 1) & 3], tv[c, (i + 2) & 3], tv[c, (i + 3) & 3]
                # the new tetrahedron: c's vertices with vertex i replaced by q
                vol = _orient(p, a, b, d, q) if (i & 1) == 1 else -_orient(p, a, b, d, q)
                # sign: (v0..v3) with v_i = q; permutation parity of (i, i+1, i+2, i+3)
                if not vol > 1e-14:
                    if u < 0 or nc >= cavity.shape[0]:
                        return -1, 0
                    stamp[u] = mark
                    cavity[nc] = u
                    nc += 1
                    grown = True
                    break
                if nbnd >= bt.shape[0]:
                    return -1, 0
                bt[nbnd] = c
                bi[nbnd] = i
                bu[nbnd] = u
                nbnd += 1
            if grown:
                break
        if not grown:
            return nc, nbnd


@njit(cache=True)
def _link(p, tv, nb, sph, alive, stamp, mark, new, bi, nbnd, table):
    """Bring the new tetrahedra to life and link them across their faces through q (each such face
    holds an edge of the boundary, shared by two new tetrahedra): a small hash table of the open
    edges, ``table`` = (ek0, ek1, et, ef, hstamp), entries of the current insertion stamped
    ``mark``."""
    ek0, ek1, et, ef, hstamp = table
    mask = hstamp.shape[0] - 1
    for k in range(nbnd):
        s, i = new[k], bi[k]
        alive[s] = True
        stamp[s] = 0
        _sphere(p, tv, sph, s)
        for j in range(4):
            if j == i:
                continue
            v0, v1 = -1, -1
            for m in range(4):
                if m != i and m != j:
                    if v0 < 0:
                        v0 = tv[s, m]
                    else:
                        v1 = tv[s, m]
            if v0 > v1:
                v0, v1 = v1, v0
            h = ((v0 * 73856093) ^ (v1 * 19349663)) & mask
            while True:
                if hstamp[h] != mark:  # empty: open the edge
                    hstamp[h] = mark
                    ek0[h], ek1[h], et[h], ef[h] = v0, v1, s, j
                    break
                if ek0[h] == v0 and ek1[h] == v1 and et[h] >= 0:
                    nb[s, j] = et[h]
                    nb[et[h], ef[h]] = s
                    et[h] = -1  # closed (the slot stays taken so that probing goes on past it)
                    break
                h = (h + 1) & mask


@njit(cache=True)
def _build(p, order, capacity):
    """Bowyer–Watson over the points p[order] (the last four rows of p are the enclosing
    tetrahedron). Returns (status, tv, nb, alive, count): status 0 = ok, 1 = out of capacity,
    2 = a walk or cavity went wrong. Each insertion: locate the point, its cavity and the
    cavity's boundary faces, a new tetrahedron on each face, the cavity's slots freed, the new
    tetrahedra linked."""
    n_all = p.shape[0]
    tv = np.empty((capacity, 4), dtype=np.int32)
    nb = np.full((capacity, 4), -1, dtype=np.int32)
    sph = np.empty((capacity, 4), dtype=np.float64)
    alive = np.zeros(capacity, dtype=np.bool_)
    stamp = np.zeros(capacity, dtype=np.int64)   # == insertion number: in the current cavity
    free = np.empty(capacity, dtype=np.int64)
    n_free = 0
    count = 1
    s0 = n_all - 4
    tv[0, 0], tv[0, 1], tv[0, 2], tv[0, 3] = s0, s0 + 1, s0 + 2, s0 + 3
    if _orient(p, s0, s0 + 1, s0 + 2, s0 + 3) < 0:
        tv[0, 2], tv[0, 3] = s0 + 3, s0 + 2
    _sphere(p, tv, sph, 0)
    alive[0] = True
    last = 0
    cavity = np.empty(4096, dtype=np.int64)
    bt = np.empty(8192, dtype=np.int64)
    bi = np.empty(8192, dtype=np.int64)
    bu = np.empty(8192, dtype=np.int64)
    new = np.empty(8192, dtype=np.int64)
    # open edges of the new tetrahedra: edge (min, max vertex) → (tet, face)
    size = 16384
    table = (np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64),
             np.empty(size, dtype=np.int64), np.zeros(size, dtype=np.int64))
    rot = 0
    for it in range(order.shape[0]):
        q = order[it]
        mark = it + 1
        t, rot, ok = _locate(p, tv, nb, last, q, rot)
        if not ok:
            return 2, tv, nb, alive, count
        nc = _cavity(p, tv, nb, sph, stamp, mark, cavity, t, q)
        if nc < 0:
            return 2, tv, nb, alive, count
        nc, nbnd = _boundary(p, tv, nb, stamp, mark, cavity, nc, q, bt, bi, bu)
        if nc < 0:
            return 2, tv, nb, alive, count
        for k in range(nbnd):  # the new tetrahedra's slots
            if n_free > 0:
                n_free -= 1
                s = free[n_free]
            elif count < capacity:
                s = count
                count += 1
            else:
                return 1, tv, nb, alive, count
            new[k] = s
        for k in range(nbnd):
            s, c, i, u = new[k], bt[k], bi[k], bu[k]
            for j in range(4):
                tv[s, j] = tv[c, j]
            tv[s, i] = q
            nb[s, 0], nb[s, 1], nb[s, 2], nb[s, 3] = -1, -1, -1, -1
            nb[s, i] = u
            if u >= 0:
                for j in range(4):
                    if nb[u, j] == c:
                        nb[u, j] = s
        for ci in range(nc):  # the cavity goes (its slots are reused)
            c = cavity[ci]
            alive[c] = False
            free[n_free] = c
            n_free += 1
        _link(p, tv, nb, sph, alive, stamp, mark, new, bi, nbnd, table)
        last = new[0]
    return 0, tv, nb, alive, count


@njit(cache=True)
def _check(p, tv, nb, alive, count, n_points):
    """Volume of the alive tetrahedra, and whether all are positively oriented with symmetric
    neighbours."""
    total = 0.0
    for t in range(count):
        if not alive[t]:
            continue
        v = _orient(p, tv[t, 0], tv[t, 1], tv[t, 2], tv[t, 3])
        if not v > 0.0:
            return total, False
        total += v / 6.0
        for i in range(4):
            u = nb[t, i]
            if u < 0:  # only the faces of the enclosing tetrahedron have no neighbour
                for j in range(4):
                    if j != i and tv[t, j] < n_points:
                        return total, False
                continue
            if not alive[u]:
                return total, False
            back = False
            for j in range(4):
                if nb[u, j] == t:
                    back = True
            if not back:
                return total, False
    return total, True


def _morton_order(x: np.ndarray) -> np.ndarray:
    """Indices of the points (in [−1, 1]³) along a Morton (z-order) curve of 2¹⁰ cells a side."""
    cells = np.clip(((x + 1.0) * 512.0).astype(np.int64), 0, 1023)
    code = np.zeros(len(x), dtype=np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return np.argsort(code, kind="stable")


def delaunay(points: np.ndarray) -> np.ndarray:
    """Delaunay tetrahedra (T, 4) of points (N, 3), positively oriented (see the module doc)."""
    pts = np.asarray(points, dtype=np.float64)
    n = pts.shape[0]
    if n < 5:
        return _scipy(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, scale = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    if not scale > 0:
        return _scipy(pts)
    x = (pts - centre) / scale
    big = _BIG
    p = np.vstack([x, [[big, big, big], [big, -big, -big], [-big, big, -big], [-big, -big, big]]])
    order = _morton_order(x)
    capacity = 8 * n + 64
    for _ in range(3):
        status, tv, nb, alive, count = _build(p, order, capacity)
        if status != 1:
            break
        capacity *= 2
    if status == 0:
        volume, ok = _check(p, tv, nb, alive, count, n)
        enclosing = abs(np.linalg.det(p[n + 1:] - p[n])) / 6.0
        if ok and abs(volume - enclosing) <= 1e-9 * enclosing:
            tets = tv[:count][alive[:count]]
            return np.ascontiguousarray(tets[np.all(tets < n, axis=1)], dtype=np.int64)
    return _scipy(pts)


def _scipy(points: np.ndarray) -> np.ndarray:
    from scipy.spatial import Delaunay

    tets = Delaunay(points).simplices.astype(np.int64)
    x = points
    d = np.einsum("ij,ij->i", x[tets[:, 1]] - x[tets[:, 0]],
                  np.cross(x[tets[:, 2]] - x[tets[:, 0]], x[tets[:, 3]] - x[tets[:, 0]]))
    neg = d < 0
    tets[neg, 2], tets[neg, 3] = tets[neg, 3], tets[neg, 2].copy()
    return tets
