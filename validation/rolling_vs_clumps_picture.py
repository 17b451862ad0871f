"""The stress–strain and volume curves of a rolling-resistance sweep next to those of another run
(the clumps of particle B), in one picture.

    python validation/rolling_vs_clumps_picture.py SWEEP_FOLDER RUN_FOLDER [-o picture.png] [--label "particle B"]

SWEEP_FOLDER is a campaign folder of `granulab sweep` over test.rolling_friction (its runs/*/);
RUN_FOLDER a results folder of `granulab run`. Both are read through granulab.io.results.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from granulab.io.results import Results  # noqa: E402


def curves(folder: Path):
    res = Results.load(folder)
    h = res.history
    return 100 * h["axial_strain"], h["q"] / 1e3, 100 * h["volumetric_strain"], res.summary


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("sweep")
    parser.add_argument("run")
    parser.add_argument("-o", "--output", default="rolling_vs_clumps.png")
    parser.add_argument("--label", default="particle B (clumps), ηr = 0")
    args = parser.parse_args(argv)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    runs = sorted(Path(args.sweep, "runs").iterdir())
    for folder in runs:
        eta = folder.name.split("rolling_friction=")[-1]
        e1, q, ev, summary = curves(folder)
        label = f"spheres, ηr = {eta} (φp {summary['peak_friction_deg']:.1f}°)"
        left.plot(e1, q, lw=1.2, label=label)
        right.plot(e1, ev, lw=1.2)
    e1, q, ev, summary = curves(Path(args.run))
    left.plot(e1, q, "k--", lw=2, label=f"{args.label} (φp {summary['peak_friction_deg']:.1f}°)")
    right.plot(e1, ev, "k--", lw=2)
    left.set_xlabel("axial strain ε1 [%]")
    left.set_ylabel("deviator stress q [kPa]")
    right.set_xlabel("axial strain ε1 [%]")
    right.set_ylabel("volumetric strain εv [%] (compression +)")
    left.legend(fontsize=8)
    fig.suptitle("Calibration triaxial (dense, 200 kPa, μ = 30°, rigid walls): rolling resistance against clumps")
    fig.tight_layout()
    fig.savefig(args.output, dpi=110)
    print("wrote", args.output)


if __name__ == "__main__":
    main()
