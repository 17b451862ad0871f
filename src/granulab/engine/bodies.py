"""Bodies from templates: free-standing spheres and rigid clumps, ready for a Simulation.

Body b is template ``templates[kind[b]]`` scaled by ``scale[b]`` (its equivalent radius: the
clump has the volume of a sphere of that radius), centred at ``centre[b]`` and turned by the
quaternion ``orientation[b]`` (principal frame → global). A one-member template gives a
free-standing sphere; others give a clump whose members are spheres that move with it.

Clump mass M = ρ·V and principal inertia ρ·s⁵·I_template (the union of the members, overlaps
counted once); each member sphere keeps its own sphere mass and inertia, used only for the
critical time step.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SpecError
from .model import MaterialTable
from .state import ClumpState, SphereState, rotation_matrix
from .templates import UNIT_SPHERE_VOLUME, ClumpTemplate


def random_orientations(rng: np.random.Generator, count: int) -> np.ndarray:
    """Uniformly random unit quaternions (count, 4), w, x, y, z (Shoemake's method)."""
    u = rng.random((count, 3))
    a, b = np.sqrt(1 - u[:, 0]), np.sqrt(u[:, 0])
    t1, t2 = 2 * math.pi * u[:, 1], 2 * math.pi * u[:, 2]
    return np.stack([b * np.cos(t2), a * np.sin(t1), a * np.cos(t1), b * np.sin(t2)], axis=1)


def build_bodies(centres, orientations, scales, templates: list[ClumpTemplate], kind, materials: MaterialTable,
                 material_index: int = 0, density_scaling: float = 1.0) -> tuple[SphereState, ClumpState]:
    """(spheres, clumps) for the bodies described in the module doc."""
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    n = centres.shape[0]
    orientations = np.asarray(orientations, dtype=np.float64).reshape(n, 4)
    scales = np.asarray(scales, dtype=np.float64).reshape(n)
    kind = np.asarray(kind, dtype=np.int64).reshape(n)
    if kind.size and (kind.min() < 0 or kind.max() >= len(templates)):
        raise SpecError("template index", int(kind.max()), f"0 .. {len(templates) - 1}")
    members = np.array([templates[k].count for k in kind], dtype=np.int64)
    is_clump = members > 1
    rot = rotation_matrix(orientations)
    pos, radius, offset, clump_of = [], [], [], []
    clump_index = np.cumsum(is_clump) - 1
    for b in range(n):
        t = templates[kind[b]]
        off = t.offsets * scales[b]
        pos.append(centres[b] + off @ rot[b].T)
        radius.append(t.radii * scales[b])
        offset.append(off)
        clump_of.append(np.full(t.count, clump_index[b] if is_clump[b] else -1, dtype=np.int64))
    spheres = SphereState.create(np.concatenate(pos), np.concatenate(radius), materials, material_index,
                                 density_scaling=density_scaling)
    spheres.clump = np.concatenate(clump_of)
    spheres.offset = np.ascontiguousarray(np.concatenate(offset))
    spheres.offset[spheres.clump < 0] = 0.0
    density = materials.materials[material_index].density * density_scaling
    cb = np.flatnonzero(is_clump)
    nc = cb.size
    s = scales[cb]
    inertia = np.array([templates[kind[b]].inertia for b in cb]).reshape(nc, 3) * (density * s[:, None] ** 5)
    clumps = ClumpState(pos=centres[cb].copy(), vel=np.zeros((nc, 3)), angvel=np.zeros((nc, 3)),
                        angmom=np.zeros((nc, 3)), ori=np.ascontiguousarray(orientations[cb]),
                        mass=density * UNIT_SPHERE_VOLUME * s ** 3, inertia=np.ascontiguousarray(inertia),
                        volume=UNIT_SPHERE_VOLUME * s ** 3, fixed=np.zeros(nc, dtype=np.bool_))
    clumps.refresh_members(spheres)
    return spheres, clumps


def solid_volume(spheres: SphereState, clumps: ClumpState) -> float:
    """Volume of the particles [m³]: free-standing spheres plus clumps (overlaps inside a clump
    counted once)."""
    free = spheres.clump < 0
    return float(np.sum(4.0 / 3.0 * math.pi * spheres.radius[free] ** 3) + np.sum(clumps.volume))


def body_diameters(spheres: SphereState, clumps: ClumpState) -> np.ndarray:
    """The diameter of every body [m]: the free-standing spheres' 2·r, then the clumps'
    volume-equivalent 2·(3·V/(4·π))^(1/3)."""
    free = spheres.radius[spheres.clump < 0]
    radii = np.concatenate([free, np.cbrt(3 * clumps.volume / (4 * math.pi))]) if clumps.count else free
    return 2.0 * radii
