"""The calibration triaxial in granulab and in Yade on the same packing: curves and results.

    yade -j2 -n -x validation/yade_triaxial_curve.py        (PACKING=..., OUT=yade_curve.csv)
    python validation/compare_triaxial.py --packing PACKING --yade yade_curve.csv [--out DIR] [--threads 2]

Runs granulab's triaxial test (frictionless platens, particle friction 30°, 200 kPa, 50 %/s, to
the axial strain Yade reached) on the same packing file, computes the same macro results from
both histories with granulab.analysis.macro, writes one plot with both curves
(DIR/triaxial_granulab_vs_yade.png) and prints a table of peak friction angle, E modulus and
dilatancy angle. Add --seeds-from to place the difference against the scatter of granulab
samples from different seeds (results folders with summary.json).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

import granulab
from granulab.analysis.macro import macro_results
from granulab.engine.threads import use_threads
from granulab.io.plots import overlay_curves


def read_yade_curve(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    col = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    ez, ex, ey = col["axial_strain"], col["strain_x"], col["strain_y"]
    s1 = 0.5 * (col["s_zm"] + col["s_zp"])
    s3 = 0.25 * (col["s_xm"] + col["s_xp"] + col["s_ym"] + col["s_yp"])
    return dict(axial_strain=ez, volumetric_strain=1 - (1 - ex) * (1 - ey) * (1 - ez), stress_axial=s1, sigma3=s3,
                q=s1 - s3, iteration=col["iteration"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--packing", required=True)
    ap.add_argument("--yade", required=True, help="CSV written by validation/yade_triaxial_curve.py")
    ap.add_argument("--out", default="compare_triaxial")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--servo", choices=["spec", "stiffness"], default="stiffness", help="granulab's lateral servo")
    ap.add_argument("--seeds-from", nargs="*", default=[], help="granulab results folders of other samples")
    args = ap.parse_args()
    use_threads(args.threads)
    out = Path(args.out)
    yade = read_yade_curve(Path(args.yade))
    strain = float(yade["axial_strain"][-1])
    spec = {"sample": {"packing": str(Path(args.packing).resolve()),
                       "material": {"young": 2e8, "poisson": 0.3, "density": 2800.0, "friction_deg": 30.0}},
            "test": {"type": "triaxial", "confining_stress": 200e3, "strain_rate": 0.5, "platen_friction": "frictionless",
                     "max_axial_strain": strain, "servo": args.servo},
            # rows at the same steps as the Yade script (every 500 from step 1): windowed slopes
            # depend a little on where the points fall
            "record": {"every_steps": 500, "every_strain": 0.49},
            "output": {"folder": str(out / f"granulab-{args.servo}-servo")}}
    res = granulab.run(spec)
    g = macro_results(res.history["axial_strain"], res.history["volumetric_strain"], res.history["stress_axial"],
                      res.history["sigma3"])
    y = macro_results(yade["axial_strain"], yade["volumetric_strain"], yade["stress_axial"], yade["sigma3"])
    plot = overlay_curves([(f"granulab ({args.servo} servo)", res.history), ("Yade 2023.02a", yade)],
                          out / f"triaxial_granulab_{args.servo}_servo_vs_yade.png",
                          title=f"calibration triaxial, {Path(args.packing).name}, frictionless platens, μ = 30°")
    rows = [("peak friction angle [°]", "peak_friction_deg", 1), ("peak strain [%]", "peak_strain", 100),
            ("E modulus [MPa]", "e_modulus", 1e-6), ("dilatancy angle [°]", "dilatancy_deg", 1)]
    scatter = {}
    if args.seeds_from:
        sums = [json.loads((Path(d) / "summary.json").read_text()) for d in args.seeds_from]
        scatter = {key: float(np.std([s[key] for s in sums], ddof=1)) for _, key, _ in rows}
    print("| result | granulab | Yade | difference | seed scatter (1 s.d.) |\n|---|---|---|---|---|")
    for label, key, scale in rows:
        sd = scatter.get(key)
        print(f"| {label} | {g[key] * scale:.3g} | {y[key] * scale:.3g} | {(g[key] - y[key]) * scale:+.3g} | "
              f"{'' if sd is None else f'{sd * scale:.3g}'} |")
    print(f"granulab: {res.summary['steps']} steps in {res.summary['seconds']:.1f} s; plot {plot}")
    (out / "comparison.json").write_text(json.dumps(dict(granulab=g, yade=y, scatter=scatter,
                                                         granulab_seconds=res.summary["seconds"]), indent=2))


if __name__ == "__main__":
    main()
