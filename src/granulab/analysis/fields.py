"""Particle fields and porosity.

* Rotation: the rotation from orientation q0 to q1 is Δq = q1 ⊗ q0⁻¹, its angle
  2·atan2(|Δq⃗|, |Δq_w|) [rad] (the magnitude of the rotation vector, in [0, π]). The
  accumulated rotation is the sum of the increments between snapshots (the reference orientation
  is reset at each snapshot).
* Voxel porosity: the sample box is cut into voxels of side h (that tile it exactly, nearly
  cubic); a voxel is solid when its centre is inside a particle (clump members overlap: a voxel
  counts once). The porosity is the share of void voxels; its error is of the order of (surface
  area of the particles)·h / volume, much less in practice (the errors of the voxels cut by a
  surface mostly cancel).
* Local porosity: the same voxels counted per cell of a regular nx × ny × nz grid of the current
  sample box (sample_box: the spheres' extent within the walls), every cell with the same number
  of voxels, so that the grid follows the deformed sample (porosity_maps); each particle gets the
  porosity of the cell that holds its centre.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def rotation_angle(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Angle [rad] of the rotation from unit quaternions q0 to q1 (..., 4), w, x, y, z."""
    w0, v0 = q0[..., 0], q0[..., 1:]
    w1, v1 = q1[..., 0], q1[..., 1:]
    # Δq = q1 ⊗ conj(q0)
    dw = w1 * w0 + np.sum(v1 * v0, axis=-1)
    dv = -w1[..., None] * v0 + w0[..., None] * v1 - np.cross(v1, v0)
    return 2.0 * np.arctan2(np.linalg.norm(dv, axis=-1), np.abs(dw))


@njit(cache=True, error_model="numpy")
def _mark_solid(centres, radii, lo, h, dims, solid):
    """solid[i, j, k] = 1 where the voxel centre lo + (ijk + ½)·h (h per axis) is inside a sphere."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    n = centres.shape[0]
    # the spheres of each slab of voxels i (CSR lists), so that a slab visits only its own
    first = np.zeros(nx + 1, dtype=np.int64)
    i0 = np.empty(n, dtype=np.int64)
    i1 = np.empty(n, dtype=np.int64)
    for s in range(n):
        a = max(int(math.ceil((centres[s, 0] - radii[s] - lo[0]) / h[0] - 0.5)), 0)
        b = min(int(math.floor((centres[s, 0] + radii[s] - lo[0]) / h[0] - 0.5)), nx - 1)
        i0[s], i1[s] = a, b
        for i in range(a, b + 1):
            first[i + 1] += 1
    for i in range(nx):
        first[i + 1] += first[i]
    fill = first[:-1].copy()
    lists = np.empty(first[nx], dtype=np.int64)
    for s in range(n):
        for i in range(i0[s], i1[s] + 1):
            lists[fill[i]] = s
            fill[i] += 1
    for i in range(nx):  # serial: as fast as two threads here (memory-bound), and no waiting on busy cores
        x = lo[0] + (i + 0.5) * h[0]
        for m in range(first[i], first[i + 1]):
            s = lists[m]
            r = radii[s]
            dx = x - centres[s, 0]
            rr = r * r - dx * dx
            if rr <= 0.0:
                continue
            ry = math.sqrt(rr)
            j0 = max(int(math.ceil((centres[s, 1] - ry - lo[1]) / h[1] - 0.5)), 0)
            j1 = min(int(math.floor((centres[s, 1] + ry - lo[1]) / h[1] - 0.5)), ny - 1)
            for j in range(j0, j1 + 1):
                dy = lo[1] + (j + 0.5) * h[1] - centres[s, 1]
                r2 = rr - dy * dy
                if r2 <= 0.0:
                    continue
                rz = math.sqrt(r2)
                # the voxel centres with |z − cz| < rz
                k0 = max(int(math.floor((centres[s, 2] - rz - lo[2]) / h[2] - 0.5)) + 1, 0)
                k1 = min(int(math.ceil((centres[s, 2] + rz - lo[2]) / h[2] - 0.5)) - 1, nz - 1)
                for k in range(k0, k1 + 1):
                    solid[i, j, k] = 1


def solid_voxels(centres, radii, lo, hi, voxel: float | None = None, dims=None) -> np.ndarray:
    """(nx, ny, nz) uint8 array: 1 where the voxel's centre is inside a sphere. The voxels tile
    the box [lo, hi] exactly: ``dims`` voxels per axis, or round(size/voxel) (nearly cubic)."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if dims is None:
        dims = np.round((hi - lo) / voxel)
    dims = np.maximum(np.asarray(dims).astype(np.int64), 1)
    h = (hi - lo) / dims
    solid = np.zeros(tuple(dims), dtype=np.uint8)
    _mark_solid(np.ascontiguousarray(centres, dtype=np.float64), np.ascontiguousarray(radii, dtype=np.float64),
                lo, h, dims, solid)
    return solid


def voxel_porosity(centres, radii, lo, hi, voxel: float) -> float:
    """Porosity of the box [lo, hi] by voxels of side about ``voxel`` [m] (see the module doc)."""
    solid = solid_voxels(centres, radii, lo, hi, voxel)
    return 1.0 - float(solid.mean())


def local_porosity(centres, radii, lo, hi, voxel: float, cells=(4, 1, 8)) -> np.ndarray:
    """Porosity of each cell of a cells[0] × cells[1] × cells[2] grid of the box [lo, hi] (nx, ny,
    nz), by voxels of side at most ``voxel`` [m]: every cell holds the same whole number of
    voxels, so the mean over the cells is the porosity of the box."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    cells = np.maximum(np.asarray(cells, dtype=np.int64), 1)
    per_cell = np.maximum(np.ceil((hi - lo) / cells / voxel - 1e-9), 1).astype(np.int64)
    solid = solid_voxels(centres, radii, lo, hi, dims=cells * per_cell)
    nx, ny, nz = cells
    blocks = solid.reshape(nx, per_cell[0], ny, per_cell[1], nz, per_cell[2])
    counts = blocks.sum(axis=5, dtype=np.int64).sum(axis=(1, 3))
    return 1.0 - counts / float(np.prod(per_cell))


def sample_box(snapshot: dict) -> tuple[np.ndarray, np.ndarray]:
    """The sample's current box (lo, hi) [m]: on each of its six sides, the wall where there is
    one that bounds the sample (the spheres' extent, centre ± radius, within a mean diameter of
    it), else the spheres' extent (a membrane sample, or walls that have been moved away)."""
    pos, r = snapshot["sphere_pos"], snapshot["sphere_radius"]
    lo, hi = (pos - r[:, None]).min(axis=0), (pos + r[:, None]).max(axis=0)
    w = np.asarray(snapshot.get("wall_pos", ()), dtype=np.float64)
    if w.shape == (6,):
        reach = 2.0 * float(np.mean(r))
        lo = np.where(np.abs(lo - w[0::2]) <= reach, w[0::2], lo)
        hi = np.where(np.abs(w[1::2] - hi) <= reach, w[1::2], hi)
    return lo, hi


def default_cells(size, diameter: float, cell_diameters: float = 4.0) -> tuple[int, int, int]:
    """Grid cells (nx, ny, nz) of about ``cell_diameters`` grain diameters a side in a box of
    ``size`` (at least one per axis)."""
    return tuple(max(int(round(float(s) / (cell_diameters * diameter))), 1) for s in size)


def porosity_maps(snapshots: list[dict], cells, voxel: float) -> list[dict]:
    """The local porosity of every snapshot on a grid that follows the sample (the same cells
    over its current box, sample_box): per snapshot ``porosity`` (nx, ny, nz), ``lo``, ``hi`` and
    ``particle`` (N,), the porosity of the cell that holds each sphere's centre."""
    out = []
    cells = np.asarray(cells, dtype=np.int64)
    for snap in snapshots:
        lo, hi = sample_box(snap)
        grid = local_porosity(snap["sphere_pos"], snap["sphere_radius"], lo, hi, voxel, cells)
        idx = np.floor((snap["sphere_pos"] - lo) / (hi - lo) * cells).astype(np.int64)
        idx = np.clip(idx, 0, cells - 1)
        out.append(dict(porosity=grid, lo=lo, hi=hi, particle=grid[idx[:, 0], idx[:, 1], idx[:, 2]]))
    return out


def slab_mask(snapshot: dict, thickness: float) -> np.ndarray:
    """The spheres whose centre lies within thickness/2 of the middle y of the sample's box (sample_box)."""
    y = snapshot["sphere_pos"][:, 1]
    lo, hi = sample_box(snapshot)
    middle = 0.5 * (lo[1] + hi[1])
    return np.abs(y - middle) <= 0.5 * thickness


def body_points(snapshot: dict) -> tuple[np.ndarray, np.ndarray]:
    """The centres of the bodies (points (B, 3)) and each sphere's body (N,): a free-standing
    sphere is its own body; a clump's centre is its centre of mass (clump_pos), or the
    volume-weighted mean of its members' centres in a snapshot without clump positions. Bodies:
    the free spheres in id order, then the clumps in index order."""
    pos = snapshot["sphere_pos"]
    clump = np.asarray(snapshot.get("sphere_clump", np.full(len(pos), -1)))
    members = clump >= 0
    if not members.any():
        return pos, np.arange(len(pos))
    free = np.flatnonzero(~members)
    count = int(clump.max()) + 1
    centres = snapshot.get("clump_pos")
    if centres is None or len(centres) < count:
        w = snapshot["sphere_radius"][members] ** 3
        c = clump[members]
        total = np.bincount(c, weights=w, minlength=count)
        centres = np.stack([np.bincount(c, weights=w * pos[members, a], minlength=count) for a in range(3)], 1)
        centres = centres / total[:, None]
    body = np.empty(len(pos), dtype=np.int64)
    body[free] = np.arange(len(free))
    body[members] = len(free) + clump[members]
    return np.vstack([pos[free], np.asarray(centres)[:count]]), body


def particle_fields(snapshots: list[dict], strain: bool = True) -> list[dict[str, np.ndarray]]:
    """The per-sphere fields of every snapshot, for output and pictures:

    displacement (N, 3) and its magnitude since the first snapshot [m]; velocity (N, 3) [m/s];
    rotation_increment since the previous snapshot and rotation_accumulated (the sum of the
    increments) [rad]; contacts, contacts_change_start, contacts_change_last; with ``strain``,
    shear_strain_increment and shear_strain (cumulative) from the Delaunay tessellation of the
    bodies' centres (analysis.strain, ε_q; body_points: clumps by their centres of mass), and
    volumetric_strain (cumulative). Clump members carry their clump's rotation (their
    orientation is the clump's) and strain. One tessellation per snapshot before the last: the
    reference of the next increment (the first one is also that of the cumulative strain).
    """
    from .delaunay import delaunay
    from .strain import StrainField

    out = []
    first = snapshots[0]
    accumulated = np.zeros(len(first["sphere_radius"]))
    if strain and len(snapshots) > 1:
        first_points, body = body_points(first)
        first_tets = delaunay(first_points)
        prev_points, prev_tets = first_points, first_tets
    for k, snap in enumerate(snapshots):
        prev = snapshots[k - 1] if k else snap
        inc = rotation_angle(prev["sphere_ori"], snap["sphere_ori"]) if k else np.zeros_like(accumulated)
        accumulated = accumulated + inc
        disp = snap["sphere_pos"] - first["sphere_pos"]
        f = dict(displacement=disp, displacement_magnitude=np.linalg.norm(disp, axis=1), velocity=snap["sphere_vel"],
                 rotation_increment=inc, rotation_accumulated=accumulated.copy(),
                 contacts=snap["sphere_contacts"].astype(np.float64),
                 contacts_change_start=(snap["sphere_contacts"] - first["sphere_contacts"]).astype(np.float64),
                 contacts_change_last=(snap["sphere_contacts"] - prev["sphere_contacts"]).astype(np.float64))
        if strain:
            if k:
                points, _ = body_points(snap)
                incr = StrainField().compute(prev_points, points, prev_tets, per_tetrahedron=False)
                total = StrainField().compute(first_points, points, first_tets, per_tetrahedron=False)
                if k + 1 < len(snapshots):
                    prev_points, prev_tets = points, delaunay(points)
                f.update(shear_strain_increment=incr.point_shear[body], shear_strain=total.point_shear[body],
                         volumetric_strain=total.point_volumetric[body])
            else:
                zero = np.zeros_like(accumulated)
                f.update(shear_strain_increment=zero, shear_strain=zero, volumetric_strain=zero)
        out.append(f)
    return out
