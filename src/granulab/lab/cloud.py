"""Random loose clouds of non-overlapping spheres in a box or a cylinder (Yade's ``makeCloud``).

Radii are uniform in [r_mean·(1 − fuzz), r_mean·(1 + fuzz)], or drawn from a grading curve; each sphere, the largest first, is
put at random positions inside the box (fully inside: centre at least r from every face; in a
cylinder, at least r from its surface too) until it overlaps none placed before. Random numbers come from ``numpy.random.default_rng(seed)``, so a
seed reproduces the cloud on any machine.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..config import cell_capacity, count_for_porosity
from ..errors import SpecError

ATTEMPTS_PER_SPHERE = 2000


def cloud_radii(rng: np.random.Generator, count: int, r_mean: float, fuzz: float, grading=None) -> np.ndarray:
    """``count`` radii [m], largest first: uniform in r_mean·(1 ± fuzz), or half the diameters
    the grading curve draws (granulab.grading.GradingCurve.sample)."""
    if grading is None:
        return np.sort(rng.uniform(r_mean * (1 - fuzz), r_mean * (1 + fuzz), count))[::-1].copy()
    return np.sort(0.5 * grading.sample(count, rng))[::-1].copy()


def make_cloud(lo, hi, r_mean: float, fuzz: float = 0.0, count: int | None = None,
               porosity: float | None = None, seed: int = 0, grading=None,
               cylinder: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Centres (N, 3) [m] and radii (N,) [m] of a random cloud in the box [lo, hi], or with
    ``cylinder`` in the cylinder inscribed in it (axis z, its diameter the box's equal x and y
    sides: cylinder_region).

    Give either ``count`` (number of spheres) or ``porosity`` (the cloud's target porosity, which
    sets the count from the mean sphere volume). ``grading`` (a granulab.grading.GradingCurve of
    the diameters) draws the radii from it instead of r_mean·(1 ± fuzz). A cloud too dense to
    place is a SpecError.
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or np.any(hi <= lo):
        raise SpecError("box", (lo.tolist(), hi.tolist()), "two corners with max > min on every axis")
    if not (math.isfinite(r_mean) and r_mean > 0):
        raise SpecError("r_mean", r_mean, "a mean radius > 0 m")
    if not (math.isfinite(fuzz) and 0 <= fuzz < 1):
        raise SpecError("r_rel_fuzz", fuzz, "a relative radius spread in [0, 1)")
    if (count is None) == (porosity is None):
        raise SpecError("count / porosity", (count, porosity), "exactly one of the two")
    disk, volume = cylinder_region(lo, hi, cylinder)
    if porosity is not None:
        if not (math.isfinite(porosity) and 0 < porosity < 1):
            raise SpecError("porosity", porosity, "a cloud porosity in (0, 1)")
        count = count_for_porosity(porosity, volume, r_mean, fuzz, grading)
    if not (isinstance(count, (int, np.integer)) and count >= 1):
        raise SpecError("count", count, "a whole number of spheres >= 1")
    rng = np.random.default_rng(seed)
    radii = cloud_radii(rng, count, r_mean, fuzz, grading)
    if np.any(hi - lo <= 2 * radii[0]):
        raise SpecError("box", (lo.tolist(), hi.tolist()), f"a box wider than the largest sphere ({2 * radii[0]:g} m)")
    cell = 2.0 * radii[0]
    dims = np.maximum(np.floor((hi - lo) / cell).astype(np.int64), 1)
    capacity = cell_capacity(cell, radii[-1])  # (the smallest radius)
    grid = np.full((int(np.prod(dims)), capacity), -1, dtype=np.int64)
    positions = np.zeros((count, 3))
    placed = 0
    while placed < count:
        pool = rng.random((min(count - placed, 256) * ATTEMPTS_PER_SPHERE, 3))
        placed, failed = _place(positions, radii, lo, hi, disk, cell, dims, grid, pool, placed, ATTEMPTS_PER_SPHERE)
        if failed:
            solid = float(np.sum(4.0 / 3.0 * math.pi * radii ** 3))
            raise SpecError("count", count, f"a cloud loose enough to place: sphere {placed + 1} of {count} found no "
                                            f"free place in {ATTEMPTS_PER_SPHERE} tries (cloud porosity "
                                            f"{1 - solid / volume:.3f}; use fewer spheres or a higher porosity)")
    order = rng.permutation(count)  # not sorted by size in the output
    return positions[order], radii[order]


def cylinder_region(lo: np.ndarray, hi: np.ndarray, cylinder: bool) -> tuple[np.ndarray, float]:
    """(disk, volume [m³]) of a cloud's region: disk = (centre x, centre y, radius R) [m] of the
    cylinder inscribed in the box [lo, hi] (x and y sides equal, the diameter 2R), or R = 0 for
    the box itself."""
    size = hi - lo
    if not cylinder:
        return np.zeros(3), float(np.prod(size))
    if not np.isclose(size[0], size[1], rtol=1e-12, atol=0.0):
        raise SpecError("box", (lo.tolist(), hi.tolist()), "equal x and y sides round a cylinder (its diameter)")
    radius = 0.5 * float(size[0])
    disk = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), radius])
    return disk, math.pi * radius ** 2 * float(size[2])


@njit(cache=True, inline="always", error_model="numpy")
def outside_disk(x, y, reach, disk):
    """True where a sphere or body centred at (x, y), reaching ``reach`` [m] from its centre,
    sticks out of the cylinder disk = (cx, cy, R) (never for R = 0: a box)."""
    if disk[2] <= 0.0:
        return False
    dx, dy = x - disk[0], y - disk[1]
    room = disk[2] - reach
    return room <= 0.0 or dx * dx + dy * dy > room * room


@njit(cache=True, error_model="numpy")
def _place(positions, radii, lo, hi, disk, cell, dims, grid, pool, start, attempts):
    """Place spheres start.. with the random numbers of ``pool`` (``attempts`` tries each), inside
    the box [lo, hi] and, where disk's radius is > 0, the cylinder of the disk (outside_disk).

    Returns (spheres placed in total, True if one failed all its tries)."""
    used = 0
    n = radii.shape[0]
    i = start
    while i < n and used + attempts <= pool.shape[0]:
        r = radii[i]
        ok = False
        for _ in range(attempts):
            x = lo[0] + r + pool[used, 0] * (hi[0] - lo[0] - 2 * r)
            y = lo[1] + r + pool[used, 1] * (hi[1] - lo[1] - 2 * r)
            z = lo[2] + r + pool[used, 2] * (hi[2] - lo[2] - 2 * r)
            used += 1
            if outside_disk(x, y, r, disk):
                continue
            if overlaps_none(x, y, z, r, lo, cell, dims, grid, positions, radii):
                grid_insert(i, x, y, z, lo, cell, dims, grid)
                positions[i, 0], positions[i, 1], positions[i, 2] = x, y, z
                ok = True
                break
        if not ok:
            return i, True
        i += 1
    return i, False


@njit(cache=True, inline="always", error_model="numpy")
def _cell_of(x, y, z, lo, cell, dims):
    cx = min(int((x - lo[0]) / cell), dims[0] - 1)
    cy = min(int((y - lo[1]) / cell), dims[1] - 1)
    cz = min(int((z - lo[2]) / cell), dims[2] - 1)
    return cx, cy, cz


@njit(cache=True, error_model="numpy")
def overlaps_none(x, y, z, r, lo, cell, dims, grid, positions, radii):
    """True if the sphere (x, y, z, r) overlaps none of the spheres in the placement grid.

    grid[c] lists (then -1) the indices into positions/radii of the spheres whose centre is in
    cell c of a grid of cubes of side ``cell`` >= the largest diameter, so only the 27 cells
    around the sphere's can hold an overlapping one."""
    cx, cy, cz = _cell_of(x, y, z, lo, cell, dims)
    for ox in range(max(cx - 1, 0), min(cx + 2, dims[0])):
        for oy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
            for oz in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                c = (ox * dims[1] + oy) * dims[2] + oz
                for s in range(grid.shape[1]):
                    j = grid[c, s]
                    if j < 0:
                        break
                    d = r + radii[j]
                    dx, dy, dz = positions[j, 0] - x, positions[j, 1] - y, positions[j, 2] - z
                    if dx * dx + dy * dy + dz * dz < d * d:
                        return False
    return True


@njit(cache=True, error_model="numpy")
def grid_insert(i, x, y, z, lo, cell, dims, grid):
    """Add sphere i, centred at (x, y, z), to the placement grid (see overlaps_none)."""
    cx, cy, cz = _cell_of(x, y, z, lo, cell, dims)
    c = (cx * dims[1] + cy) * dims[2] + cz
    for s in range(grid.shape[1]):
        if grid[c, s] < 0:
            grid[c, s] = i
            return
