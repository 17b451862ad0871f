"""Scatter of a test's results over random samples: the same spec with different cloud seeds.

    python validation/seed_scatter.py examples/triaxial_calibration_a_frictionless.toml --seeds 1 2 3 --out DIR

Runs the spec once per seed (sample.prepare.cloud.seed replaced), each into DIR/seed-N, and
prints peak friction angle, E modulus and dilatancy angle per seed with their mean and standard
deviation: the yardstick for "agrees within the scatter of a different random sample".
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

import numpy as np

import granulab
from granulab.engine.threads import use_threads
from granulab.config import load_toml

KEYS = (("peak friction angle [°]", "peak_friction_deg", 1), ("E modulus [MPa]", "e_modulus", 1e-6),
        ("dilatancy angle [°]", "dilatancy_deg", 1), ("peak strain [%]", "peak_strain", 100))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("spec")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--out", default="seed_scatter")
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()
    use_threads(args.threads)
    base = load_toml(args.spec)
    rows = []
    for seed in args.seeds:
        spec = copy.deepcopy(base)
        spec["sample"]["prepare"]["cloud"]["seed"] = seed
        spec.setdefault("output", {})["folder"] = str(Path(args.out) / f"seed-{seed}")
        res = granulab.run(spec, progress=False)
        rows.append(res.summary)
    print("| seed | " + " | ".join(label for label, _, _ in KEYS) + " | porosity | seconds |")
    print("|---" * (len(KEYS) + 3) + "|")
    for seed, s in zip(args.seeds, rows):
        print(f"| {seed} | " + " | ".join(f"{s[k] * f:.3g}" for _, k, f in KEYS) +
              f" | {s['sample_porosity']:.4f} | {s['preparation_seconds'] + s['seconds']:.0f} |")
    for name, fn in (("mean", np.mean), ("s.d.", lambda v: np.std(v, ddof=1))):
        print(f"| {name} | " + " | ".join(f"{fn([s[k] * f for s in rows]):.3g}" for _, k, f in KEYS) + " | | |")


if __name__ == "__main__":
    main()
