"""Random loose clouds of non-overlapping clumps (Yade's ``makeClumpCloud``).

Every body draws an equivalent radius uniform in [r_mean·(1 − fuzz), r_mean·(1 + fuzz)], or from
a grading curve (as the sphere cloud does), and a template by the templates' fractions; the
template is scaled to the volume of the sphere of that radius. The bodies, the largest first, are put at random positions
(every member fully inside the box) and random orientations (uniform over rotations) until no
member overlaps a member placed before. ``numpy.random.default_rng(seed)`` makes it reproducible.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..engine.templates import ClumpTemplate
from ..errors import SpecError
from ..config import cell_capacity, count_for_porosity
from .cloud import cloud_radii, cylinder_region, grid_insert, outside_disk, overlaps_none

ATTEMPTS_PER_BODY = 2000


def assign_templates(rng: np.random.Generator, count: int, fractions) -> np.ndarray:
    """Template index of each of ``count`` bodies: round(fraction·count) of each (the largest
    fraction takes the rounding remainder), in random order."""
    fractions = np.asarray(fractions, dtype=np.float64)
    counts = np.floor(fractions / fractions.sum() * count + 0.5).astype(np.int64)
    counts[np.argmax(fractions)] += count - counts.sum()
    kinds = np.repeat(np.arange(len(fractions)), counts)
    return rng.permutation(kinds)


def make_clump_cloud(lo, hi, r_mean: float, fuzz: float, templates: list[ClumpTemplate], fractions,
                     count: int | None = None, porosity: float | None = None, seed: int = 0, grading=None,
                     cylinder: bool = False):
    """Bodies of a random cloud in the box [lo, hi] (with ``cylinder``: in the cylinder inscribed
    in it, cloud.cylinder_region): (centres (N, 3) [m], orientations (N, 4),
    equivalent radii (N,) [m], template index (N,)). Give ``count`` or the cloud ``porosity``;
    ``grading`` (a granulab.grading.GradingCurve of the volume-equivalent diameters) draws the
    equivalent radii from it instead of r_mean·(1 ± fuzz)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    disk, volume = cylinder_region(lo, hi, cylinder)
    if (count is None) == (porosity is None):
        raise SpecError("count / porosity", (count, porosity), "exactly one of the two")
    if porosity is not None:
        count = count_for_porosity(porosity, volume, r_mean, fuzz, grading)
    if not (isinstance(count, (int, np.integer)) and count >= 1):
        raise SpecError("count", count, "a whole number of bodies >= 1")
    rng = np.random.default_rng(seed)
    scales = cloud_radii(rng, count, r_mean, fuzz, grading)
    kind = assign_templates(rng, count, fractions)
    t_start = np.concatenate([[0], np.cumsum([t.count for t in templates])]).astype(np.int64)
    t_radius = np.concatenate([t.radii for t in templates])
    t_offset = np.ascontiguousarray(np.concatenate([t.offsets for t in templates]))
    bound = scales * np.array([templates[k].bounding_radius for k in kind])
    order = np.argsort(-bound, kind="stable")  # the largest bodies first
    scales, kind, bound = scales[order], kind[order], bound[order]
    if np.any(hi - lo <= 2 * bound[0]):
        raise SpecError("box", (lo.tolist(), hi.tolist()), f"a box wider than the largest particle ({2 * bound[0]:g} m)")
    member_r = scales[:, None] * np.array([t_radius[t_start[k]:t_start[k + 1]].max() for k in kind])[:, None]
    cell = 2.0 * float(member_r.max())
    dims = np.maximum(np.floor((hi - lo) / cell).astype(np.int64), 1)
    r_min = float(np.min(scales * np.array([t_radius[t_start[k]:t_start[k + 1]].min() for k in kind])))
    # members of one clump overlap, so a cell holds up to (largest member count) × the centres of
    # non-overlapping spheres of the smallest member radius at the densest packing fraction
    capacity = max(t.count for t in templates) * cell_capacity(cell, r_min)
    grid = np.full((int(np.prod(dims)), capacity), -1, dtype=np.int64)
    members_total = int(sum(templates[k].count for k in kind))
    m_pos = np.zeros((members_total, 3))
    m_rad = np.zeros(members_total)
    centres = np.zeros((count, 3))
    quats = np.zeros((count, 4))
    placed, used_members = 0, 0
    while placed < count:
        pool = rng.random((min(count - placed, 256) * ATTEMPTS_PER_BODY, 6))
        placed, used_members, failed = _place_bodies(centres, quats, scales, kind, bound, t_start, t_radius, t_offset,
                                                     lo, hi, disk, cell, dims, grid, m_pos, m_rad, pool, placed,
                                                     used_members,
                                                     ATTEMPTS_PER_BODY)
        if failed:
            raise SpecError("count", count, f"a cloud loose enough to place: body {placed + 1} of {count} found no free "
                                            f"place in {ATTEMPTS_PER_BODY} tries (use fewer bodies or a higher porosity)")
    shuffle = rng.permutation(count)
    return centres[shuffle], quats[shuffle], scales[shuffle], kind[shuffle]


@njit(cache=True, error_model="numpy")
def _quaternion(u0, u1, u2):
    """Uniformly random unit quaternion (w, x, y, z) from three uniforms (Shoemake)."""
    a, b = math.sqrt(1 - u0), math.sqrt(u0)
    t1, t2 = 2 * math.pi * u1, 2 * math.pi * u2
    return b * math.cos(t2), a * math.sin(t1), a * math.cos(t1), b * math.sin(t2)


@njit(cache=True, error_model="numpy")
def _place_bodies(centres, quats, scales, kind, bound, t_start, t_radius, t_offset, lo, hi, disk, cell, dims, grid,
                  m_pos, m_rad, pool, start, used_members, attempts):
    """Place bodies start.. with the random numbers of ``pool`` (``attempts`` tries each).
    Returns (bodies placed, members placed, True if one failed all its tries)."""
    used = 0
    n = scales.shape[0]
    i = start
    trial = np.zeros((t_radius.shape[0], 3))
    while i < n and used + attempts <= pool.shape[0]:
        s, k, rb = scales[i], kind[i], bound[i]
        first, last = t_start[k], t_start[k + 1]
        ok = False
        for _ in range(attempts):
            x = lo[0] + rb + pool[used, 0] * (hi[0] - lo[0] - 2 * rb)
            y = lo[1] + rb + pool[used, 1] * (hi[1] - lo[1] - 2 * rb)
            z = lo[2] + rb + pool[used, 2] * (hi[2] - lo[2] - 2 * rb)
            qw, qx, qy, qz = _quaternion(pool[used, 3], pool[used, 4], pool[used, 5])
            used += 1
            if outside_disk(x, y, rb, disk):  # (a cylinder's: the body's bounding sphere inside it)
                continue
            free = True
            for m in range(first, last):
                vx, vy, vz = s * t_offset[m, 0], s * t_offset[m, 1], s * t_offset[m, 2]
                tx, ty, tz = 2 * (qy * vz - qz * vy), 2 * (qz * vx - qx * vz), 2 * (qx * vy - qy * vx)
                px = x + vx + qw * tx + (qy * tz - qz * ty)
                py = y + vy + qw * ty + (qz * tx - qx * tz)
                pz = z + vz + qw * tz + (qx * ty - qy * tx)
                trial[m - first, 0], trial[m - first, 1], trial[m - first, 2] = px, py, pz
                if not overlaps_none(px, py, pz, s * t_radius[m], lo, cell, dims, grid, m_pos, m_rad):
                    free = False
                    break
            if free:
                for m in range(first, last):
                    j = used_members
                    m_pos[j, 0], m_pos[j, 1], m_pos[j, 2] = trial[m - first, 0], trial[m - first, 1], trial[m - first, 2]
                    m_rad[j] = s * t_radius[m]
                    grid_insert(j, m_pos[j, 0], m_pos[j, 1], m_pos[j, 2], lo, cell, dims, grid)
                    used_members += 1
                centres[i, 0], centres[i, 1], centres[i, 2] = x, y, z
                quats[i, 0], quats[i, 1], quats[i, 2], quats[i, 3] = qw, qx, qy, qz
                ok = True
                break
        if not ok:
            return i, used_members, True
        i += 1
    return i, used_members, False
