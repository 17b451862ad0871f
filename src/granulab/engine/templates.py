"""Clump templates: rigid groups of overlapping spheres, and their mass properties (numpy only).

A template is a list of member spheres (relative radius, relative centre). Its volume, centre of
mass and inertia tensor are those of the *union* of the members (each point counted once):

* **analytic** (exact) when no three members overlap pairwise: by inclusion–exclusion,
  union = Σ spheres − Σ lenses, and each lens of two spheres is the sum of two spherical caps,
  whose volume, first and second moments are polynomials in the cap's bounds (below);
* **grid** otherwise: the midpoint rule on a regular grid of ``GRID_POINTS`` cells per axis over
  the bounding box (relative error about 1e-4 at the default).

Cap of a sphere of radius r beyond the plane at distance a from its centre (z from a to r along
the cap's axis u, disc radius² r² − z²), for unit density:

    V  = π [r²z − z³/3]_a^r              ∫ z dV  = π [r²z²/2 − z⁴/4]_a^r
    ∫ z² dV = π [r²z³/3 − z⁵/5]_a^r      ∫ x² dV = ∫ y² dV = (π/4) [r⁴z − 2r²z³/3 + z⁵/5]_a^r

Templates are normalised to the volume of the unit sphere (4/3·π), so a template scaled by s has
the volume of a sphere of radius s: the "equivalent radius" of a clump is its scale. Members are
stored relative to the centre of mass, in the principal frame (the inertia tensor is diagonal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SpecError

GRID_POINTS = 160
UNIT_SPHERE_VOLUME = 4.0 / 3.0 * math.pi


def _cap_moments(r: float, a: float) -> tuple[float, float, float, float]:
    """(V, ∫z dV, ∫z² dV, ∫x² dV) of the cap z ∈ [a, r] of a sphere of radius r (density 1)."""
    def fv(z):
        return r * r * z - z ** 3 / 3

    def fm(z):
        return r * r * z * z / 2 - z ** 4 / 4

    def fj(z):
        return r * r * z ** 3 / 3 - z ** 5 / 5

    def fa(z):
        return r ** 4 * z - 2 * r * r * z ** 3 / 3 + z ** 5 / 5

    return (math.pi * (fv(r) - fv(a)), math.pi * (fm(r) - fm(a)), math.pi * (fj(r) - fj(a)),
            math.pi / 4 * (fa(r) - fa(a)))


def _body_moments(volume: float, first_along: float, zz: float, xx: float, centre: np.ndarray,
                  axis: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Volume, first moment ∫x dV and second moment ∫x xᵀ dV about the origin of an axisymmetric
    body whose moments about ``centre`` along ``axis`` are (∫z dV, ∫z² dV, ∫x² dV)."""
    uu = np.outer(axis, axis)
    local = xx * (np.eye(3) - uu) + zz * uu
    first_local = first_along * axis
    first = volume * centre + first_local
    second = local + np.outer(centre, first_local) + np.outer(first_local, centre) + volume * np.outer(centre, centre)
    return volume, first, second


def _sphere(r: float, c: np.ndarray):
    v = 4.0 / 3.0 * math.pi * r ** 3
    return _body_moments(v, 0.0, v * r * r / 5, v * r * r / 5, c, np.array([0.0, 0.0, 1.0]))


def _lens(r1: float, c1: np.ndarray, r2: float, c2: np.ndarray):
    """Moments of the intersection of two spheres (None if they do not overlap)."""
    d = float(np.linalg.norm(c2 - c1))
    if d >= r1 + r2:
        return None
    if d <= abs(r1 - r2):  # one inside the other: the lens is the smaller sphere
        return _sphere(r1, c1) if r1 <= r2 else _sphere(r2, c2)
    u = (c2 - c1) / d
    a1 = (d * d + r1 * r1 - r2 * r2) / (2 * d)
    a2 = d - a1
    v1, m1, j1, x1 = _cap_moments(r1, a1)
    v2, m2, j2, x2 = _cap_moments(r2, a2)
    cap1 = _body_moments(v1, m1, j1, x1, c1, u)
    cap2 = _body_moments(v2, m2, j2, x2, c2, -u)
    return cap1[0] + cap2[0], cap1[1] + cap2[1], cap1[2] + cap2[2]


def _overlap(r, c, i, j) -> bool:
    return float(np.linalg.norm(c[i] - c[j])) < r[i] + r[j]


def has_triple_overlap(radii: np.ndarray, centres: np.ndarray) -> bool:
    """True if some three members overlap pairwise (the analytic formula may then miscount)."""
    n = len(radii)
    for i in range(n):
        for j in range(i + 1, n):
            if not _overlap(radii, centres, i, j):
                continue
            for k in range(j + 1, n):
                if _overlap(radii, centres, i, k) and _overlap(radii, centres, j, k):
                    return True
    return False


def union_moments_analytic(radii: np.ndarray, centres: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(V, ∫x dV, ∫x xᵀ dV) of the union, exact when no three members overlap pairwise."""
    volume, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
    for r, c in zip(radii, centres):
        v, f, s = _sphere(float(r), c)
        volume, first, second = volume + v, first + f, second + s
    n = len(radii)
    for i in range(n):
        for j in range(i + 1, n):
            lens = _lens(float(radii[i]), centres[i], float(radii[j]), centres[j])
            if lens is not None:
                volume, first, second = volume - lens[0], first - lens[1], second - lens[2]
    return volume, first, second


def union_moments_grid(radii: np.ndarray, centres: np.ndarray, points: int = GRID_POINTS):
    """(V, ∫x dV, ∫x xᵀ dV) of the union by the midpoint rule on a points³ grid over the bounding box."""
    lo = np.min(centres - radii[:, None], axis=0)
    hi = np.max(centres + radii[:, None], axis=0)
    h = (hi - lo) / points
    axes = [lo[a] + (np.arange(points) + 0.5) * h[a] for a in range(3)]
    cell = float(np.prod(h))
    volume, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
    gy, gz = np.meshgrid(axes[1], axes[2], indexing="ij")
    for x in axes[0]:  # one slab at a time keeps memory small
        pts = np.stack([np.full(gy.size, x), gy.ravel(), gz.ravel()], axis=1)
        inside = np.zeros(len(pts), dtype=bool)
        for r, c in zip(radii, centres):
            inside |= np.sum((pts - c) ** 2, axis=1) < r * r
        p = pts[inside]
        volume += cell * len(p)
        first += cell * p.sum(axis=0)
        second += cell * p.T @ p
    return volume, first, second


@dataclass(frozen=True)
class ClumpTemplate:
    """A clump shape of equivalent radius 1 (volume 4/3·π), members relative to the centre of
    mass in the principal frame.

    radii (M,), offsets (M, 3): the members; inertia (3,): principal moments for density 1 and
    equivalent radius 1 (scale by ρ·s⁵); method: "analytic" or "grid"; name: for reports.
    """

    radii: np.ndarray
    offsets: np.ndarray
    inertia: np.ndarray
    method: str
    name: str = ""

    @property
    def count(self) -> int:
        return len(self.radii)

    @property
    def bounding_radius(self) -> float:
        """Radius of the smallest sphere about the centre of mass that holds every member."""
        return float(np.max(np.linalg.norm(self.offsets, axis=1) + self.radii))

    @classmethod
    def from_spheres(cls, spheres, name: str = "", key: str = "spheres") -> "ClumpTemplate":
        """Template from members [(relative radius, x, y, z), ...] in any frame and scale."""
        data = np.asarray(spheres, dtype=np.float64)
        if data.ndim != 2 or data.shape[1] != 4 or data.shape[0] < 1:
            raise SpecError(key, spheres, "a list of members [relative radius, x, y, z]")
        if not np.all(np.isfinite(data)) or np.any(data[:, 0] <= 0):
            raise SpecError(key, spheres, "finite members with relative radius > 0")
        radii, centres = data[:, 0], data[:, 1:]
        if data.shape[0] == 1:
            return cls(np.ones(1), np.zeros((1, 3)), np.full(3, 0.4 * UNIT_SPHERE_VOLUME), "analytic", name or "sphere")
        # members must form one connected body (a rigid clump of separate pieces is allowed in
        # Yade but is no particle shape; it is almost always a typo)
        n = len(radii)
        linked, frontier = {0}, [0]
        while frontier:
            i = frontier.pop()
            for j in range(n):
                if j not in linked and _overlap(radii, centres, i, j):
                    linked.add(j)
                    frontier.append(j)
        if len(linked) < n:
            raise SpecError(key, spheres, "members that overlap into one connected body")
        method = "grid" if has_triple_overlap(radii, centres) else "analytic"
        moments = union_moments_grid if method == "grid" else union_moments_analytic
        volume, first, second = moments(radii, centres)
        com = first / volume
        second_c = second - volume * np.outer(com, com)
        tensor = np.trace(second_c) * np.eye(3) - second_c
        principal, axes = np.linalg.eigh(tensor)
        if np.linalg.det(axes) < 0:
            axes[:, 2] *= -1.0  # a proper rotation
        scale = (UNIT_SPHERE_VOLUME / volume) ** (1.0 / 3.0)
        offsets = (centres - com) @ axes * scale  # principal-frame coordinates
        return cls(radii * scale, offsets, principal * scale ** 5, method, name)


def particle_a() -> ClumpTemplate:
    """Reference particle A: one sphere."""
    return ClumpTemplate.from_spheres([[1.0, 0.0, 0.0, 0.0]], name="A")


def particle_b(distance: float = 1.0) -> ClumpTemplate:
    """Reference particle B: two equal spheres whose centres are ``distance`` member radii apart
    (default 1: the clump is 1.5 member diameters long; 0 is a sphere)."""
    if not (math.isfinite(distance) and 0 <= distance < 2):
        raise SpecError("particles.b_distance", distance, "a centre distance in member radii in [0, 2)")
    if distance == 0:
        return ClumpTemplate.from_spheres([[1.0, 0.0, 0.0, 0.0]], name="B")
    half = 0.5 * distance
    return ClumpTemplate.from_spheres([[1.0, -half, 0.0, 0.0], [1.0, half, 0.0, 0.0]], name="B")
