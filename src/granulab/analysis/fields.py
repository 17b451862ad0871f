"""The per-particle fields of a test's snapshots, for output and pictures.

* Rotation: the rotation from orientation q0 to q1 is Δq = q1 ⊗ q0⁻¹, its angle
  2·atan2(|Δq⃗|, |Δq_w|) [rad] (the magnitude of the rotation vector, in [0, π]). The
  accumulated rotation is the sum of the increments between snapshots (the reference orientation
  is reset at each snapshot).
* Strain: from the Delaunay tessellation of the bodies' centres (analysis.strain).

    fields = ParticleFields().compute(snapshots)
    fields.frames[-1]["shear_strain"]           # (N,) at the last snapshot
    fields.plot(ax, -1, snapshots[-1], "shear_strain_increment", thickness=0.01)
"""

from __future__ import annotations

import numpy as np

from .snapshot import Snapshot

# name, unit, meaning: the fields of each frame of ParticleFields
FIELDS = (
    ("displacement", "m", "(N, 3) since the first snapshot"),
    ("displacement_magnitude", "m", "its length"),
    ("velocity", "m/s", "(N, 3)"),
    ("rotation_increment", "rad", "rotation angle since the previous snapshot"),
    ("rotation_accumulated", "rad", "sum of the increments"),
    ("contacts", "-", "contacts of the sphere (particles and walls)"),
    ("contacts_change_start", "-", "change of the contact number since the first snapshot"),
    ("contacts_change_last", "-", "change since the previous snapshot"),
    ("shear_strain_increment", "-", "ε_q since the previous snapshot (with strain)"),
    ("shear_strain", "-", "ε_q since the first snapshot (with strain)"),
    ("volumetric_strain", "-", "εv since the first snapshot, compression positive (with strain)"),
)


def rotation_angle(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Angle [rad] of the rotation from unit quaternions q0 to q1 (..., 4), w, x, y, z."""
    w0, v0 = q0[..., 0], q0[..., 1:]
    w1, v1 = q1[..., 0], q1[..., 1:]
    # Δq = q1 ⊗ conj(q0)
    dw = w1 * w0 + np.sum(v1 * v0, axis=-1)
    dv = -w1[..., None] * v0 + w0[..., None] * v1 - np.cross(v1, v0)
    return 2.0 * np.arctan2(np.linalg.norm(dv, axis=-1), np.abs(dw))


class ParticleFields:
    """The per-sphere fields (FIELDS) of every snapshot of a test.

    ``compute(snapshots)`` → self; the result: ``frames``, one dict of field name → array per
    snapshot. With ``strain``, the strains come from the Delaunay tessellation of the bodies'
    centres (analysis.strain, ε_q; Snapshot.bodies: clumps by their centres of mass), and clump
    members carry their clump's rotation (their orientation is the clump's) and strain. One
    tessellation per snapshot before the last: the reference of the next increment (the first
    one is also that of the cumulative strain).
    """

    def __init__(self, strain: bool = True):
        self.strain = strain
        self.frames: list[dict[str, np.ndarray]] = []

    def compute(self, snapshots: list[Snapshot]) -> "ParticleFields":
        from .delaunay import delaunay
        from .strain import StrainField

        out = []
        first = snapshots[0]
        accumulated = np.zeros(first.count)
        strain = self.strain
        if strain and len(snapshots) > 1:
            first_points, body = first.bodies()
            first_tets = delaunay(first_points)
            prev_points, prev_tets = first_points, first_tets
        for k, snap in enumerate(snapshots):
            prev = snapshots[k - 1] if k else snap
            inc = rotation_angle(prev.sphere_ori, snap.sphere_ori) if k else np.zeros_like(accumulated)
            accumulated = accumulated + inc
            disp = snap.sphere_pos - first.sphere_pos
            f = dict(displacement=disp, displacement_magnitude=np.linalg.norm(disp, axis=1), velocity=snap.sphere_vel,
                     rotation_increment=inc, rotation_accumulated=accumulated.copy(),
                     contacts=snap.sphere_contacts.astype(np.float64),
                     contacts_change_start=(snap.sphere_contacts - first.sphere_contacts).astype(np.float64),
                     contacts_change_last=(snap.sphere_contacts - prev.sphere_contacts).astype(np.float64))
            if strain:
                if k:
                    points, _ = snap.bodies()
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
        self.frames = out
        return self

    def series(self, name: str) -> list[np.ndarray]:
        """One field at every snapshot."""
        return [f[name] for f in self.frames]

    def plot(self, ax, index: int, snapshot: Snapshot, name: str, thickness: float, limits=None, cmap="magma"):
        """Field ``name`` of snapshot ``index`` on the spheres of the central x–z slab of
        ``thickness`` [m], drawn to scale; returns the scatter (for a colour bar)."""
        from ..io.field_plots import colour_limits, draw_slab, field_label

        mask = snapshot.slab(thickness)
        values = self.frames[index][name]
        limits = limits or colour_limits([values[mask]], signed=name.startswith("contacts_change"))
        return draw_slab(ax, snapshot, mask, values, limits, cmap,
                         f"{field_label(name)}\nε1 = {100 * snapshot.axial_strain:.2f} %")
