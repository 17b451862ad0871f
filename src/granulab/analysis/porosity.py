"""Porosity by voxels, and the local porosity of a test's snapshots.

* Voxel porosity: the sample box is cut into voxels of side h (that tile it exactly, nearly
  cubic); a voxel is solid when its centre is inside a particle (clump members overlap: a voxel
  counts once). The porosity is the share of void voxels; its error is of the order of (surface
  area of the particles)·h / volume, much less in practice (the errors of the voxels cut by a
  surface mostly cancel).
* Local porosity: the same voxels counted per cell of a regular nx × ny × nz grid of the current
  sample box (Snapshot.box: the spheres' extent within the walls), every cell with the same number
  of voxels, so that the grid follows the deformed sample (LocalPorosity); each particle gets the
  porosity of the cell that holds its centre.

    maps = LocalPorosity(cells=(4, 1, 8), voxel=2e-4).compute(snapshots)
    maps.maps[-1].porosity        # (4, 1, 8) at the last snapshot
    maps.plot(ax, -1, snapshots[-1], thickness=0.01)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .snapshot import Snapshot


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


def default_cells(size, diameter: float, cell_diameters: float = 4.0) -> tuple[int, int, int]:
    """Grid cells (nx, ny, nz) of about ``cell_diameters`` grain diameters a side in a box of
    ``size`` (at least one per axis)."""
    return tuple(max(int(round(float(s) / (cell_diameters * diameter))), 1) for s in size)


@dataclass(frozen=True, eq=False)
class PorosityMap:
    """The local porosity of one snapshot."""

    porosity: np.ndarray   # (nx, ny, nz) [-]: cell [i, j, k] spans lo + (ijk … ijk + 1)·(hi − lo)/cells
    lo: np.ndarray         # (3,) the box the grid spans [m]
    hi: np.ndarray         # (3,) [m]
    particle: np.ndarray   # (N,) the porosity of the cell that holds each sphere's centre
    axial_strain: float = 0.0


class LocalPorosity:
    """The local porosity of every snapshot on a grid of ``cells`` (nx, ny, nz) that follows the
    sample (the same cells over its current box, Snapshot.box), by voxels of side at most
    ``voxel`` [m]. ``compute(snapshots)`` → self; the result: ``maps``, one PorosityMap each."""

    def __init__(self, cells, voxel: float):
        self.cells = tuple(int(c) for c in cells)
        self.voxel = float(voxel)
        self.maps: list[PorosityMap] = []

    def compute(self, snapshots: list[Snapshot]) -> "LocalPorosity":
        cells = np.asarray(self.cells, dtype=np.int64)
        self.maps = []
        for snap in snapshots:
            lo, hi = snap.box()
            grid = local_porosity(snap.sphere_pos, snap.sphere_radius, lo, hi, self.voxel, cells)
            idx = np.floor((snap.sphere_pos - lo) / (hi - lo) * cells).astype(np.int64)
            idx = np.clip(idx, 0, cells - 1)
            self.maps.append(PorosityMap(porosity=grid, lo=lo, hi=hi, particle=grid[idx[:, 0], idx[:, 1], idx[:, 2]],
                                         axial_strain=float(snap.axial_strain)))
        return self

    def limits(self) -> tuple[float, float]:
        """The colour scale of the maps: the 1st to the 99th percentile of all cells."""
        data = np.concatenate([m.porosity.ravel() for m in self.maps])
        limits = (float(np.percentile(data, 1)), float(np.percentile(data, 99)))
        return limits if limits[1] > limits[0] else (limits[0] - 0.01, limits[1] + 0.01)

    def plot(self, ax, index: int, snapshot: Snapshot, thickness: float, limits=None):
        """The map of snapshot ``index`` on ``ax``: the cells that cross the central slab of
        ``thickness`` [m], averaged over them in y, over the grid's box; returns the mesh."""
        from ..io.field_plots import plot_porosity

        m = self.maps[index]
        title = f"local porosity (cells {'×'.join(str(c) for c in m.porosity.shape)})\nε1 = {100 * m.axial_strain:.2f} %"
        return plot_porosity(ax, snapshot, m, thickness, limits or self.limits(), title)
