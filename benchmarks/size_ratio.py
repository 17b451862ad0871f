"""Cost per step of a sample whose largest particle is 10 times the smallest, against a uniform
sample of the same count, both prepared and sheared by granulab.

    python benchmarks/size_ratio.py [--count 4000] [--steps 3000] [--repeats 3] [--threads 1]

The two samples: radii r_mean·(1 ± 0.2) (uniform), and a grading curve from d to 10·d, straight by
mass on a log size axis (ratio 10), the same number of particles in a box sized for a loose
cloud of porosity 0.7. Each is compacted without friction to 100 kPa (the preparation's steps/s
is printed, its list rebuilds included), then sheared in a triaxial test at 100 kPa, and
--steps steps of the shearing are timed, --repeats times, interleaved. Prints per sample the
time step, the median steps/s of the shearing, its candidate pairs and list rebuilds per 1,000
steps, and the ratio of the costs per step (ratio-10 / uniform). The smallest particle sets the
time step, so the ratio-10 sample also needs more steps per unit strain: the cost per unit
strain is the cost per step × the ratio of the time steps, printed too.
"""
import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

from granulab.config import preparation_spec
from granulab.engine.threads import use_threads
from granulab.io.samples import save_sample
from granulab.lab.preparation import prepare

sys.path.insert(0, str(Path(__file__).resolve().parent))
from shearing_cost import time_shearing  # noqa: E402  (the benchmarks folder's own module)

D_SMALL = 0.8e-3  # m, the ratio-10 sample's smallest diameter


def sample_spec(kind: str, count: int) -> dict:
    if kind == "uniform":
        r_mean = 0.5 * D_SMALL * 10 ** 0.5  # the ratio-10 curve's median by number is near its small end
        mean_volume = 4 / 3 * math.pi * r_mean ** 3 * (1 + 3 * 0.2 ** 2 / 3)
        cloud = {"r_mean": r_mean, "r_rel_fuzz": 0.2}
    else:
        from granulab.grading import GradingCurve

        curve = GradingCurve.sieve([D_SMALL, 10 * D_SMALL], [0, 100])
        mean_volume = curve.mean_volume()
        cloud = {"grading": {"sieves": [D_SMALL, 10 * D_SMALL], "percent_passing": [0, 100]}}
    side = (count * mean_volume / (1 - 0.7) / 2) ** (1 / 3)
    cloud.update(box=[side, side, 2 * side], count=count, seed=1)
    return {"cloud": cloud, "compaction": {"stress": 100e3, "friction_deg": 0.0}}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, default=4000)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    use_threads(args.threads)
    samples = {}
    for kind in ("uniform", "ratio10"):
        t0 = time.perf_counter()
        sim, meta = prepare(preparation_spec(sample_spec(kind, args.count)))
        seconds = time.perf_counter() - t0
        r = sim.spheres.radius
        samples[kind] = sim
        print(f"{kind:>8}: {sim.spheres.count} spheres, r_max/r_min {r.max() / r.min():.1f}, prepared in "
              f"{meta['steps']} steps, {seconds:.1f} s ({meta['steps'] / seconds:.0f} steps/s)")
    with tempfile.TemporaryDirectory() as tmp:
        cases = []
        for kind, sim in samples.items():
            save_sample(Path(tmp) / f"{kind}.h5", sim)
            cases.append((kind, str(Path(tmp) / f"{kind}.h5"), {"confining_stress": 100e3}))
        runs = time_shearing(cases, args.steps, args.repeats)
    for kind, rs in runs.items():
        sps = statistics.median(args.steps / r["seconds"] for r in rs)
        print(f"{kind:>8}: dt {rs[0]['dt']:.3g} s, {sps:.0f} steps/s, {rs[0]['pairs'] / rs[0]['spheres']:.1f} "
              f"candidate pairs per sphere, {1000 * statistics.median(r['rebuilds'] for r in rs) / args.steps:.1f} "
              f"rebuilds per 1,000 steps")
    cost = statistics.median(r["seconds"] for r in runs["ratio10"]) / statistics.median(r["seconds"] for r in runs["uniform"])
    steps = runs["uniform"][0]["dt"] / runs["ratio10"][0]["dt"]
    print(f"cost per step, ratio 10 / uniform: {cost:.2f}; time steps {steps:.2f} times smaller; cost per unit "
          f"strain {cost * steps:.2f}×")


if __name__ == "__main__":
    main()
