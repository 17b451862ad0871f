"""The deformed cylindrical specimen from the side (matplotlib): plots/fields/deformed_specimen.png.

Left, a 3-D view of the specimen at its last snapshot: its membrane (the tube's triangles, each
coloured by the outward radial displacement of its nodes since the first snapshot, mean of its
three, in mm), or, behind a rigid cylinder, the particles of its outer layer (centre within a
mean grain diameter of the surface), coloured the same way. Right, the specimen's radius along
its height at the first and last snapshots (analysis.bulging.radial_profile), with its bulging.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from ..analysis.bulging import radial_profile  # noqa: E402


def radial_displacement(points: np.ndarray, start: np.ndarray, axis_xy) -> np.ndarray:
    """Outward radial displacement ρ − ρ0 [m] of points (N, 3) from their start (N, 3), ρ the
    distance from the vertical axis through axis_xy (x, y) [m]."""
    rho = np.hypot(points[:, 0] - axis_xy[0], points[:, 1] - axis_xy[1])
    rho0 = np.hypot(start[:, 0] - axis_xy[0], start[:, 1] - axis_xy[1])
    return rho - rho0


def plot_specimen(snapshots, path: Path) -> Path | None:
    """The deformed specimen picture (module doc) of a cylindrical test's snapshots
    (analysis.snapshot.Snapshot, first to last); None (nothing drawn) for a box."""
    first, last = snapshots[0], snapshots[-1]
    if last.cylinder is None:
        return None
    cx, cy, radius, z0, z1 = last.cylinder
    # (a membrane's cylinder wall was parked far away: the specimen's own radius at the start)
    pos0, r0 = np.asarray(first.sphere_pos), np.asarray(first.sphere_radius)
    radius = min(radius, float(np.max(np.hypot(pos0[:, 0] - cx, pos0[:, 1] - cy) + r0)))
    fig = plt.figure(figsize=(9.0, 6.0))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    cmap = plt.get_cmap("coolwarm")
    if last.membrane_pos is not None and first.membrane_pos is not None and \
            np.shape(first.membrane_pos) == np.shape(last.membrane_pos):
        nodes = np.asarray(last.membrane_pos)
        moved = 1e3 * radial_displacement(nodes, np.asarray(first.membrane_pos), (cx, cy))
        tri = np.asarray(last.membrane_tri)
        values = moved[tri].mean(axis=1)
        top = max(float(np.percentile(np.abs(values), 99)), 1e-6)
        faces = Poly3DCollection(nodes[tri], facecolors=cmap(0.5 + 0.5 * np.clip(values / top, -1, 1)),
                                 edgecolors="none")
        ax.add_collection3d(faces)
        what = "membrane"
    else:
        pos, r = np.asarray(last.sphere_pos), np.asarray(last.sphere_radius)
        outer = np.hypot(pos[:, 0] - cx, pos[:, 1] - cy) + r > radius - 2.0 * float(np.mean(r))
        moved = 1e3 * radial_displacement(pos[outer], np.asarray(first.sphere_pos)[outer], (cx, cy))
        top = max(float(np.percentile(np.abs(moved), 99)), 1e-6) if moved.size else 1.0
        ax.scatter(pos[outer, 0], pos[outer, 1], pos[outer, 2], c=moved, cmap=cmap, vmin=-top, vmax=top, s=8)
        what = "outer particles"
    span = 1.3 * radius
    ax.set_xlim(cx - span, cx + span)
    ax.set_ylim(cy - span, cy + span)
    ax.set_zlim(z0, z1)
    ax.set_box_aspect((2 * span, 2 * span, z1 - z0))
    ax.view_init(elev=10, azim=-60)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(3))
    ax.tick_params(labelsize=7)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{what} at ε1 = {100 * last.axial_strain:.2f} %", fontsize=10)
    bar = fig.colorbar(plt.cm.ScalarMappable(norm=plt.Normalize(-top, top), cmap=cmap), ax=ax, shrink=0.6, pad=0.1)
    bar.set_label("radial displacement since the start [mm]")
    side = fig.add_subplot(1, 2, 2)
    for snap, style in ((first, "--"), (last, "-")):
        profile = radial_profile(snap)
        if profile is not None:
            side.plot(1e3 * profile.radius, 1e3 * profile.z, style, marker="o", ms=3,
                      label=f"ε1 = {100 * snap.axial_strain:.1f} %, bulging {100 * profile.bulging:+.1f} %")
    side.set_xlabel("radius R(z) [mm] (90th percentile of ρ + r in each layer)")
    side.set_ylabel("height z [mm]")
    side.legend(fontsize=8)
    side.set_title("the specimen's radius along its height", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
