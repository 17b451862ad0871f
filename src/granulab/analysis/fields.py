"""Particle fields and porosity (SPEC section 4).

* Rotation: the rotation from orientation q0 to q1 is Δq = q1 ⊗ q0⁻¹, its angle
  2·atan2(|Δq⃗|, |Δq_w|) [rad] (the magnitude of the rotation vector, in [0, π]). The
  accumulated rotation is the sum of the increments between snapshots (the reference orientation
  is reset at each snapshot).
* Voxel porosity: the sample box is cut into voxels of side h; a voxel is solid when its centre
  is inside a particle (clump members overlap: a voxel counts once). The porosity is the share of
  void voxels; its error is of the order of (surface area of the particles)·h / volume.
* Local porosity: the same voxels counted per cell of a regular nx × ny × nz grid of the current
  sample box (the grid follows the deformed sample).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


def rotation_angle(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Angle [rad] of the rotation from unit quaternions q0 to q1 (..., 4), w, x, y, z."""
    w0, v0 = q0[..., 0], q0[..., 1:]
    w1, v1 = q1[..., 0], q1[..., 1:]
    # Δq = q1 ⊗ conj(q0)
    dw = w1 * w0 + np.sum(v1 * v0, axis=-1)
    dv = -w1[..., None] * v0 + w0[..., None] * v1 - np.cross(v1, v0)
    return 2.0 * np.arctan2(np.linalg.norm(dv, axis=-1), np.abs(dw))


@njit(cache=True, parallel=True, error_model="numpy")
def _mark_solid(centres, radii, lo, h, dims, solid):
    """solid[i, j, k] = 1 where the voxel centre lo + (ijk + ½)·h is inside a sphere."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    for i in prange(nx):  # each thread owns a slab of voxels: no write races
        x = lo[0] + (i + 0.5) * h
        for s in range(centres.shape[0]):
            r = radii[s]
            dx = x - centres[s, 0]
            if dx * dx >= r * r:
                continue
            rr = r * r - dx * dx
            ry = math.sqrt(rr)
            j0 = max(int(math.floor((centres[s, 1] - ry - lo[1]) / h - 0.5)), 0)
            j1 = min(int(math.ceil((centres[s, 1] + ry - lo[1]) / h - 0.5)), ny - 1)
            for j in range(j0, j1 + 1):
                y = lo[1] + (j + 0.5) * h
                dy = y - centres[s, 1]
                r2 = rr - dy * dy
                if r2 <= 0.0:
                    continue
                rz = math.sqrt(r2)
                k0 = max(int(math.ceil((centres[s, 2] - rz - lo[2]) / h - 0.5)), 0)
                k1 = min(int(math.floor((centres[s, 2] + rz - lo[2]) / h - 0.5)), nz - 1)
                for k in range(k0, k1 + 1):
                    z = lo[2] + (k + 0.5) * h
                    dz = z - centres[s, 2]
                    if dz * dz < r2:
                        solid[i, j, k] = 1


def solid_voxels(centres, radii, lo, hi, voxel: float) -> np.ndarray:
    """(nx, ny, nz) uint8 array: 1 where the voxel's centre is inside a sphere."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    dims = np.maximum(np.round((hi - lo) / voxel).astype(np.int64), 1)
    h = float(np.min((hi - lo) / dims))
    dims = np.maximum(np.floor((hi - lo) / h + 1e-9).astype(np.int64), 1)
    solid = np.zeros(tuple(dims), dtype=np.uint8)
    _mark_solid(np.ascontiguousarray(centres, dtype=np.float64), np.ascontiguousarray(radii, dtype=np.float64),
                lo, h, dims, solid)
    return solid


def voxel_porosity(centres, radii, lo, hi, voxel: float) -> float:
    """Porosity of the box [lo, hi] by voxels of side ``voxel`` [m] (see the module doc)."""
    solid = solid_voxels(centres, radii, lo, hi, voxel)
    return 1.0 - float(solid.mean())


def local_porosity(centres, radii, lo, hi, voxel: float, cells=(4, 1, 8)) -> np.ndarray:
    """Porosity of each cell of a cells[0] × cells[1] × cells[2] grid of the box (nx, ny, nz)."""
    solid = solid_voxels(centres, radii, lo, hi, voxel).astype(np.float64)
    out = np.empty(tuple(cells))
    edges = [np.linspace(0, solid.shape[a], cells[a] + 1).round().astype(int) for a in range(3)]
    for i in range(cells[0]):
        for j in range(cells[1]):
            for k in range(cells[2]):
                block = solid[edges[0][i]:edges[0][i + 1], edges[1][j]:edges[1][j + 1], edges[2][k]:edges[2][k + 1]]
                out[i, j, k] = 1.0 - block.mean() if block.size else math.nan
    return out


def particle_fields(snapshots: list[dict], strain: bool = True) -> list[dict[str, np.ndarray]]:
    """The per-sphere fields of every snapshot (SPEC section 4), for output and pictures:

    displacement (N, 3) and its magnitude since the first snapshot [m]; velocity (N, 3) [m/s];
    rotation_increment since the previous snapshot and rotation_accumulated (the sum of the
    increments) [rad]; contacts, contacts_change_start, contacts_change_last; with ``strain``,
    shear_strain_increment and shear_strain (cumulative) from the Delaunay tessellation of the
    sphere centres (analysis.strain, ε_q), and volumetric_strain (cumulative). Clump members
    carry their clump's rotation (their orientation is the clump's).
    """
    from .strain import StrainField

    from scipy.spatial import Delaunay

    out = []
    first = snapshots[0]
    accumulated = np.zeros(len(first["sphere_radius"]))
    first_tets = Delaunay(first["sphere_pos"]).simplices if strain and len(snapshots) > 1 else None
    prev_tets = first_tets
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
                # one tessellation per snapshot: it is the reference of the next increment
                incr = StrainField().compute(prev["sphere_pos"], snap["sphere_pos"], prev_tets)
                total = StrainField().compute(first["sphere_pos"], snap["sphere_pos"], first_tets)
                if k + 1 < len(snapshots):
                    prev_tets = Delaunay(snap["sphere_pos"]).simplices
                f.update(shear_strain_increment=incr.point_shear, shear_strain=total.point_shear,
                         volumetric_strain=total.point_volumetric)
            else:
                zero = np.zeros_like(accumulated)
                f.update(shear_strain_increment=zero, shear_strain=zero, volumetric_strain=zero)
        out.append(f)
    return out
