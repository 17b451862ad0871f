"""Step-by-step comparison of the wall forces of granulab and Yade under the benchmark protocol.

    # 1. Yade (its own Python; not a granulab dependency) records the forces on the six walls
    #    (LAW=linear, hertz_mindlin or rolling; see that script):
    PACKING=packing.txt STEPS=300 RECORD=1 OUT=yade_walls.txt yade -j1 -n -x validation/yade_wall_forces.py
    # 2. granulab runs the same protocol with Yade's time step and law (read from the file's
    #    header) and compares, step by step:
    python validation/compare_wall_forces.py --packing packing.txt --yade yade_walls.txt [--plot walls.png]

For each step it takes the relative difference of the summed force vector on each wall,
|F_granulab − F_yade| / |F_yade|, and prints the largest over the six walls at steps 1, 10, 50,
100, 200, 300 (as far as recorded) plus the largest up to each of them. The acceptance limits are
1e-8 at step 10, 1e-5 at step 50 and 5e-3 up to step 300; the exit code is 1 if one is missed.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from granulab.bench import protocol_simulation
from granulab.engine.model import RollingResistance

LIMITS = {10: 1e-8, 50: 1e-5}
LIMIT_UP_TO_300 = 5e-3


def read_yade(path):
    """(law, dt, forces (steps, 6, 3), contacts) of a recording; ``law`` is protocol_simulation's
    keywords for the recording's law (files without one are linear)."""
    with open(path) as f:
        header = f.readline().split()
    value = {key: header[k + 1] for k, key in enumerate(header[:-1])}
    dt = float(value["dt"])
    law = {"contact": value.get("law", "linear")}
    if law["contact"] == "rolling":  # Yade's CohFrictMat moment law on the linear normal law
        law = {"contact": "linear", "rolling": RollingResistance(
            float(value["alpha_kr"]), float(value["eta_roll"]), float(value["alpha_ktw"]), float(value["eta_twist"]))}
    data = np.loadtxt(path, comments="#")
    return law, dt, data[:, 1:19].reshape(-1, 6, 3), data[:, 19].astype(int)


def granulab_wall_forces(packing, dt, steps, law=None):
    sim = protocol_simulation(packing, dt=dt, **(law or {}))
    order = [sim.walls.index(name) for name in ("x-", "x+", "y-", "y+", "z-", "z+")]
    forces = np.empty((steps, 6, 3))
    contacts = np.empty(steps, dtype=int)

    def record(s):
        forces[s.step - 1] = s.walls.force[order]
        pairs, walls = s.contact_count()
        contacts[s.step - 1] = pairs + walls

    sim.add_updater(record, every=1)
    sim.run(steps)
    return forces, contacts


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--packing", required=True)
    parser.add_argument("--yade", required=True, help="output of validation/yade_wall_forces.py with RECORD=1")
    parser.add_argument("--plot", help="write a PNG of the relative difference against the step")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)

    law, dt, yade, yade_contacts = read_yade(args.yade)
    steps = yade.shape[0]
    ours, our_contacts = granulab_wall_forces(args.packing, dt, steps, law)
    rel = np.linalg.norm(ours - yade, axis=2) / np.linalg.norm(yade, axis=2)
    worst = rel.max(axis=1)
    rows = []
    for s in (1, 10, 50, 100, 200, 300):
        if s <= steps:
            rows.append({"step": s, "max_rel_diff": float(worst[s - 1]),
                         "max_rel_diff_up_to_step": float(worst[:s].max()),
                         "contacts_granulab": int(our_contacts[s - 1]), "contacts_yade": int(yade_contacts[s - 1])})
    ok = all(worst[s - 1] <= lim for s, lim in LIMITS.items() if s <= steps)
    ok &= worst[:min(steps, 300)].max() <= LIMIT_UP_TO_300
    if args.json:
        print(json.dumps({"law": {k: str(v) for k, v in law.items()}, "dt": dt, "steps": steps, "rows": rows, "pass": bool(ok)}))
    else:
        print(f"law {law}, dt = {dt!r} s, {steps} steps")
        print(f"{'step':>5} {'max rel diff':>14} {'max up to step':>15} {'contacts (granulab / Yade)':>28}")
        for r in rows:
            print(f"{r['step']:>5} {r['max_rel_diff']:>14.3e} {r['max_rel_diff_up_to_step']:>15.3e} "
                  f"{r['contacts_granulab']:>13} / {r['contacts_yade']}")
        print("PASS" if ok else "FAIL", f"(limits: 1e-8 at step 10, 1e-5 at step 50, {LIMIT_UP_TO_300:g} up to 300)")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for w, name in enumerate(("x-", "x+", "y-", "y+", "z-", "z+")):
            ax.semilogy(np.arange(1, steps + 1), np.maximum(rel[:, w], 1e-17), label=name, lw=1)
        ax.set_xlabel("step")
        ax.set_ylabel("|F granulab − F Yade| / |F Yade|")
        ax.set_title("Wall forces, benchmark protocol")
        ax.legend(ncol=3, fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
