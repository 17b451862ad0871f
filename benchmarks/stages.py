"""What the stage controller costs: a cyclic multi-stage test against a single-stage test of as many
steps on the same sample, interleaved.

Run from the repository root::

    python benchmarks/stages.py --cycles 20 --repeats 3 --threads 2

Without --sample it prepares (once, into results/benchmarks/stages_sample.h5) a dense sample of
3,000 spheres of the demo's material (particle A, 200 kPa). Each repeat runs

* ``cyclic``: isotropic consolidation to 200 kPa, then a drained cyclic stage of ±--amplitude axial
  strain for --cycles cycles (the controller sets all six walls every 10 steps, lands the platens
  on every turning point and switches stage once);
* ``single``: the single-stage drained triaxial test on the same sample for the same number of
  steps, to +--amplitude at a strain rate slowed to fit (so that it stays in the cyclic test's
  range of strains, with as many contacts; its servo drives four walls every 10 steps);

and prints each one's test steps, seconds and steps/s, and the ratio of the cyclic test's steps/s to the single-stage test's (medians over the repeats). A
ratio near 1 says that a multi-stage test takes the time its steps take.
"""
import argparse
import json
import statistics
import sys
from pathlib import Path

SAMPLE = {"material": {"young": 2e8, "poisson": 0.3, "density": 2800.0, "friction_deg": 30.0},
          "cloud": {"box": [0.07, 0.07, 0.14], "r_mean": 0.0022, "r_rel_fuzz": 0.4, "count": 3000, "seed": 1},
          "compaction": {"stress": 200e3, "friction_deg": 0.0}}


def sample_file(path: Path) -> Path:
    """The benchmark's sample: ``path`` if it exists, else prepared into it."""
    from granulab.config import PreparationSpec
    from granulab.io.samples import save_sample
    from granulab.lab.preparation import prepare

    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        sim, meta = prepare(PreparationSpec.model_validate(SAMPLE))
        save_sample(path, sim, meta)
    return path


def run(spec: dict) -> dict:
    """Run ``spec``; its test's steps, wall-clock seconds (the test's, without loading the sample)
    and steps/s."""
    import granulab

    res = granulab.run(spec, progress=False, log=lambda m: None)
    return dict(steps=int(res.summary["steps"]), seconds=res.summary["seconds"], steps_per_s=res.summary["steps_per_s"],
                dt=res.summary["dt"])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sample", default="results/benchmarks/stages_sample.h5", help="sample file")
    parser.add_argument("--cycles", type=int, default=20, help="cycles of the cyclic stage (default 20)")
    parser.add_argument("--amplitude", type=float, default=0.001, help="axial strain amplitude (default 0.001)")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each test (default 3)")
    parser.add_argument("--threads", default="2", help="numba threads (default 2)")
    parser.add_argument("--folder", default="results/benchmarks/stages", help="results folders go under it")
    args = parser.parse_args(argv)

    from granulab.engine.threads import use_threads

    use_threads(args.threads)
    sample = str(sample_file(Path(args.sample)).resolve())
    out = Path(args.folder)
    rows = {"cyclic": [], "single": []}
    for k in range(args.repeats):
        cyclic = run({"sample": {"file": sample},
                      "test": {"strain_rate": 0.5, "confining_stress": 200e3, "stages": [
                          {"type": "isotropic"},
                          {"type": "cyclic", "drainage": "drained", "strain_amplitude": args.amplitude,
                           "cycles": args.cycles}]},
                      "record": {"every_steps": 1000, "snapshots": False},
                      "output": {"folder": str(out / f"cyclic_{k}"), "plots": False, "vtk": False}})
        # the single-stage test stays within the cyclic test's strains (as many contacts, the same
        # state): it reaches +amplitude in as many steps, at a strain rate slowed to fit
        rate = args.amplitude / (cyclic["steps"] * cyclic["dt"])
        single = run({"sample": {"file": sample},
                      "test": {"strain_rate": rate, "confining_stress": 200e3, "max_axial_strain": args.amplitude},
                      "record": {"every_steps": 1000, "snapshots": False},
                      "output": {"folder": str(out / f"single_{k}"), "plots": False, "vtk": False}})
        rows["cyclic"].append(cyclic)
        rows["single"].append(single)
        print(json.dumps(dict(repeat=k, cyclic=cyclic, single=single)), flush=True)
    medians = {name: {key: statistics.median(r[key] for r in runs) for key in ("steps", "seconds", "steps_per_s")}
               for name, runs in rows.items()}
    print(f"{'test':8} {'steps':>8} {'seconds':>8} {'steps/s':>8}")
    for name, m in medians.items():
        print(f"{name:8} {m['steps']:8.0f} {m['seconds']:8.1f} {m['steps_per_s']:8.0f}")
    print(f"cyclic / single steps/s: {medians['cyclic']['steps_per_s'] / medians['single']['steps_per_s']:.3f} "
          f"({args.cycles} cycles of ±{args.amplitude:g}, {args.threads} threads)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
