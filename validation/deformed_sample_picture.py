"""Pictures of deformed samples at the end of their tests, side by side: the particles of the
central x–z slab, coloured by their displacement since the start, and the membrane's nodes in
that slab.

    python validation/deformed_sample_picture.py FOLDER [FOLDER ...] [-o picture.png] [--titles A B ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from granulab.io.snapshots import read_snapshots  # noqa: E402


def draw_one(ax, folder: Path, title: str | None = None):
    snaps = read_snapshots(folder / "snapshots.h5", keys=("sphere_pos", "sphere_radius", "wall_pos", "membrane_pos"))
    first, last = snaps[0], snaps[-1]
    pos, radius = last.sphere_pos, last.sphere_radius
    y0 = np.median(pos[:, 1])
    slab = np.abs(pos[:, 1] - y0) < radius  # spheres the plane y = y0 cuts
    cut = np.sqrt(np.maximum(radius[slab] ** 2 - (pos[slab, 1] - y0) ** 2, 0.0))
    moved = np.linalg.norm(pos - first.sphere_pos, axis=1)[slab] * 1000.0
    circles = PatchCollection([Circle((x, z), r) for (x, _, z), r in zip(pos[slab], cut)], cmap="viridis")
    circles.set_array(moved)
    circles.set_clim(0, 12)
    ax.add_collection(circles)
    if last.membrane_pos is not None:
        nodes = last.membrane_pos
        near = np.abs(nodes[:, 1] - y0) < np.median(radius)
        ax.plot(nodes[near, 0], nodes[near, 2], ".", color="crimson", ms=2, label="membrane nodes")
        ax.legend(loc="upper right", fontsize=7)
    w = last.wall_pos
    for z in (w[4], w[5]):
        ax.axhline(z, color="k", lw=1)
    ax.set_xlim(pos[:, 0].min() - 0.012, pos[:, 0].max() + 0.012)
    ax.set_ylim(w[4] - 0.01, w[5] + 0.01)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(title or f"{folder.name}: ε1 = {100 * last.axial_strain:.1f} %", fontsize=9)
    return circles


def draw(folders: list[Path], out: Path, titles: list[str] | None = None) -> Path:
    fig, axes = plt.subplots(1, len(folders), figsize=(3.6 * len(folders) + 1.2, 7.0), squeeze=False)
    for k, (ax, folder) in enumerate(zip(axes[0], folders)):
        circles = draw_one(ax, folder, titles[k] if titles else None)
    fig.subplots_adjust(wspace=0.45)
    fig.colorbar(circles, ax=list(axes[0]), label="displacement since the start [mm]", shrink=0.6)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", type=Path, nargs="+")
    parser.add_argument("-o", "--out", type=Path)
    parser.add_argument("--titles", nargs="+")
    args = parser.parse_args()
    out = args.out or args.folders[0] / "plots" / "deformed_sample.png"
    print(draw(args.folders, out, args.titles))


if __name__ == "__main__":
    main()
