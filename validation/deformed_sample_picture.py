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


DISPLACEMENT_PERCENTILE = 99.0  # the colour scale's top: this percentile of the drawn spheres' displacements


def displacement_limits(moved: list[np.ndarray], percentile: float = DISPLACEMENT_PERCENTILE) -> tuple[float, float]:
    """The colour range of the displacement [mm]: 0 to the ``percentile`` of the displacements of
    all panels (one scale for the pictures side by side); 0 to 1 when nothing moved."""
    data = np.concatenate([m[np.isfinite(m)] for m in moved]) if moved else np.zeros(0)
    top = float(np.percentile(data, percentile)) if data.size else 0.0
    return 0.0, top if top > 0 else 1.0


def draw_one(ax, folder: Path, title: str | None = None):
    """The central x–z cut of the last snapshot of ``folder``: the circles where the plane
    y = median y cuts the spheres, coloured by each sphere's displacement since the first
    snapshot |x − x0| [mm], and the membrane's nodes near the plane; returns (circles,
    displacements [mm])."""
    snaps = read_snapshots(folder / "snapshots.h5", keys=("sphere_pos", "sphere_radius", "wall_pos", "membrane_pos"))
    first, last = snaps[0], snaps[-1]
    pos, radius = last.sphere_pos, last.sphere_radius
    y0 = np.median(pos[:, 1])
    slab = np.abs(pos[:, 1] - y0) < radius  # spheres the plane y = y0 cuts
    cut = np.sqrt(np.maximum(radius[slab] ** 2 - (pos[slab, 1] - y0) ** 2, 0.0))
    moved = np.linalg.norm(pos - first.sphere_pos, axis=1)[slab] * 1000.0
    circles = PatchCollection([Circle((x, z), r) for (x, _, z), r in zip(pos[slab], cut)], cmap="viridis")
    circles.set_array(moved)
    ax.add_collection(circles)
    x_lo, x_hi = pos[:, 0].min() - radius.max(), pos[:, 0].max() + radius.max()
    if last.membrane_pos is not None:
        nodes = last.membrane_pos
        near = np.abs(nodes[:, 1] - y0) < np.median(radius)
        ax.plot(nodes[near, 0], nodes[near, 2], ".", color="crimson", ms=2, label="membrane nodes")
        ax.legend(loc="upper right", fontsize=7)
        x_lo, x_hi = min(x_lo, nodes[near, 0].min(initial=x_lo)), max(x_hi, nodes[near, 0].max(initial=x_hi))
    w = last.wall_pos
    for z in (w[4], w[5]):
        ax.axhline(z, color="k", lw=1)
    margin = 0.1 * (x_hi - x_lo)
    ax.set_xlim(x_lo - margin, x_hi + margin)
    ax.set_ylim(w[4] - margin, w[5] + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(title or f"{folder.name}: ε1 = {100 * last.axial_strain:.1f} %", fontsize=9)
    return circles, moved


def draw(folders: list[Path], out: Path, titles: list[str] | None = None) -> Path:
    """The folders' pictures side by side with one colour scale (displacement_limits) and bar."""
    fig, axes = plt.subplots(1, len(folders), figsize=(3.6 * len(folders) + 1.2, 7.0), squeeze=False)
    drawn = [draw_one(ax, folder, titles[k] if titles else None)
             for k, (ax, folder) in enumerate(zip(axes[0], folders))]
    limits = displacement_limits([moved for _, moved in drawn])
    for circles, _ in drawn:
        circles.set_clim(*limits)
    fig.subplots_adjust(wspace=0.45)
    fig.colorbar(drawn[-1][0], ax=list(axes[0]), shrink=0.6, extend="max",
                 label=f"displacement since the start [mm] (0 to the {DISPLACEMENT_PERCENTILE:g}th percentile)")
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
