"""One particle snapshot of a test, as the analyses take it.

A snapshot is read from ``snapshots.h5`` (io.snapshots.read_snapshots) or made from arrays. The
spheres are in id order, the clumps in index order; the arrays a snapshot file does not hold (or
that were not asked for) are None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True, eq=False)
class Snapshot:
    """The particles, contacts, walls and membrane at one step of a test."""

    sphere_pos: np.ndarray                       # (N, 3) centres [m]
    sphere_radius: np.ndarray                    # (N,) [m]
    step: int = 0                                # step of the test
    time: float = 0.0                            # time since the start of the test [s]
    axial_strain: float = 0.0                    # ε1 [-]
    sphere_clump: np.ndarray | None = None       # (N,) clump of each sphere, −1: free-standing
    sphere_ori: np.ndarray | None = None         # (N, 4) orientation quaternions (a member's is its clump's)
    sphere_vel: np.ndarray | None = None         # (N, 3) [m/s]
    sphere_angvel: np.ndarray | None = None      # (N, 3) [rad/s]
    sphere_contacts: np.ndarray | None = None    # (N,) particle and wall contacts of each sphere
    clump_pos: np.ndarray | None = None          # (C, 3) centres of mass [m]
    clump_ori: np.ndarray | None = None          # (C, 4)
    clump_vel: np.ndarray | None = None          # (C, 3) [m/s]
    clump_angvel: np.ndarray | None = None       # (C, 3) [rad/s]
    clump_volume: np.ndarray | None = None       # (C,) [m³]
    contact_pair: np.ndarray | None = None       # (K, 2) sphere ids of the particle contacts
    contact_normal_force: np.ndarray | None = None  # (K,) [N]
    contact_shear_force: np.ndarray | None = None   # (K,) [N]
    contact_point: np.ndarray | None = None      # (K, 3) midway between the surfaces [m]
    wall_pos: np.ndarray | None = None           # (W,) x−, x+, y−, y+, z−, z+ [m]; a cylinder's: z−, z+, R
    wall_kind: np.ndarray | None = None          # (W,) 0: a plane, 1: the inside of a cylinder (None: planes)
    wall_centre: np.ndarray | None = None        # (W, 3) a point on a cylinder's axis [m]
    wall_force: np.ndarray | None = None         # (W, 3) force of the particles on each wall, last step [N]
    wall_stress: np.ndarray | None = None        # (W,) normal stress on each wall, compression + [Pa]
    membrane_pos: np.ndarray | None = None       # (M, 3) membrane nodes [m]
    membrane_tri: np.ndarray | None = None       # (T, 3) membrane triangles (node indices)
    membrane_force: np.ndarray | None = None     # (M, 3) total force on each node, last step [N]
    membrane_grain_force: np.ndarray | None = None  # (M, 3) contact force of the particles on each node [N]

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The names of the snapshot's attributes (the datasets and attributes of a snapshot group)."""
        return tuple(f.name for f in fields(cls))

    @property
    def count(self) -> int:
        """Number of spheres N."""
        return len(self.sphere_radius)

    @property
    def clump_of(self) -> np.ndarray:
        """(N,) clump of each sphere (−1: free-standing), all −1 without sphere_clump."""
        return self.sphere_clump if self.sphere_clump is not None else np.full(self.count, -1, dtype=np.int64)

    @property
    def cylinder(self) -> tuple[float, float, float, float, float] | None:
        """(x, y of its axis, radius R, z of the platens z−, z+) [m] of a cylindrical sample's
        walls, or None for a box."""
        if self.wall_kind is None or not np.any(np.asarray(self.wall_kind) == 1):
            return None
        k = int(np.flatnonzero(np.asarray(self.wall_kind) == 1)[0])
        platens = [float(p) for j, p in enumerate(self.wall_pos) if j != k]
        return (float(self.wall_centre[k][0]), float(self.wall_centre[k][1]), float(self.wall_pos[k]),
                min(platens), max(platens))

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """The sample's current box (lo, hi) [m]: on each of its six sides, the wall where there is
        one that bounds the sample (the spheres' extent, centre ± radius, within a mean diameter
        of it), else the spheres' extent (a membrane sample, or walls that have been moved away).
        A cylinder's box is the one it is inscribed in, centre ± R across its axis."""
        pos, r = self.sphere_pos, self.sphere_radius
        lo, hi = (pos - r[:, None]).min(axis=0), (pos + r[:, None]).max(axis=0)
        w = np.asarray(self.wall_pos if self.wall_pos is not None else (), dtype=np.float64)
        if self.cylinder is not None:
            cx, cy, radius, z0, z1 = self.cylinder
            w = np.array([cx - radius, cx + radius, cy - radius, cy + radius, z0, z1])
        if w.shape == (6,):
            reach = 2.0 * float(np.mean(r))
            lo = np.where(np.abs(lo - w[0::2]) <= reach, w[0::2], lo)
            hi = np.where(np.abs(w[1::2] - hi) <= reach, w[1::2], hi)
        return lo, hi

    def slab(self, thickness: float) -> np.ndarray:
        """(N,) the spheres whose centre lies within thickness/2 [m] of the middle y of the box."""
        lo, hi = self.box()
        return np.abs(self.sphere_pos[:, 1] - 0.5 * (lo[1] + hi[1])) <= 0.5 * thickness

    def mean_grain_diameter(self) -> float:
        """Mean diameter of the particles [m]: free-standing spheres' diameters and clumps'
        volume-equivalent diameters (from the member radii alone without clump volumes)."""
        free = self.clump_of < 0
        diameters = list(2.0 * self.sphere_radius[free])
        volume = self.clump_volume
        if volume is not None and len(volume):
            diameters += list(2.0 * (3.0 * np.asarray(volume) / (4.0 * math.pi)) ** (1.0 / 3.0))
        elif np.any(~free):
            diameters += list(2.0 * self.sphere_radius[~free])
        return float(np.mean(diameters))

    def bodies(self) -> tuple[np.ndarray, np.ndarray]:
        """The centres of the bodies (points (B, 3) [m]) and each sphere's body (N,): a
        free-standing sphere is its own body; a clump's centre is its centre of mass (clump_pos),
        or the volume-weighted mean of its members' centres without clump positions. Bodies: the
        free spheres in id order, then the clumps in index order."""
        pos, clump = self.sphere_pos, np.asarray(self.clump_of)
        members = clump >= 0
        if not members.any():
            return pos, np.arange(len(pos))
        free = np.flatnonzero(~members)
        count = int(clump.max()) + 1
        centres = self.clump_pos
        if centres is None or len(centres) < count:
            w = self.sphere_radius[members] ** 3
            c = clump[members]
            total = np.bincount(c, weights=w, minlength=count)
            centres = np.stack([np.bincount(c, weights=w * pos[members, a], minlength=count) for a in range(3)], 1)
            centres = centres / total[:, None]
        body = np.empty(len(pos), dtype=np.int64)
        body[free] = np.arange(len(free))
        body[members] = len(free) + clump[members]
        return np.vstack([pos[free], np.asarray(centres)[:count]]), body
