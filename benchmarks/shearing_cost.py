"""Cost of shearing prepared samples in a triaxial test, several cases back to back.

    python benchmarks/shearing_cost.py --case spheres=a.h5:rolling_friction=0.2 --case clumps=b.h5 \\
        [--steps 3000] [--repeats 3] [--threads 1] [--strain 0.10]

A case is NAME=SAMPLE.h5 with optional :key=value test keys (test.rolling_friction,
particle_friction_deg, ...). Each case's sample gets the calibration triaxial (200 kPa, 50 %/s,
frictionless platens, rigid walls; the keys on top), runs 500 steps into the shearing, then
--steps steps are timed; the cases are interleaved in each of --repeats rounds so that machine
noise hits them alike. Prints per case its spheres, time step, median steps/s, and the steps and
seconds that --strain of axial strain takes at that speed; then every case's cost per step and
per unit strain relative to the first case.
"""
import argparse
import statistics
import time

from granulab.config import TestSpec
from granulab.engine.threads import use_threads
from granulab.io.samples import load_sample
from granulab.lab.compression import setup_test


def parse_case(text: str) -> tuple[str, str, dict]:
    name, _, rest = text.partition("=")
    path, *keys = rest.split(":")
    test = {}
    for item in keys:
        key, _, value = item.partition("=")
        test[key] = float(value)
    return name, path, test


def time_shearing(cases: list[tuple[str, str, dict]], steps: int, repeats: int) -> dict:
    """{name: [{seconds, dt, spheres, rate, pairs, rebuilds}]} of ``repeats`` interleaved timings of
    ``steps`` steps (pairs: the candidate pairs at the end; rebuilds: the list builds in the timed steps)."""
    runs = {name: [] for name, _, _ in cases}
    for _ in range(repeats):
        for name, path, test in cases:
            sim = load_sample(path)[0]
            spec = TestSpec(**{"confining_stress": 200e3, "strain_rate": 0.5, **test})
            setup_test(sim, spec)
            sim.run(500)
            builds = sim.neighbors.builds
            t0 = time.perf_counter()
            sim.run(steps)
            runs[name].append(dict(seconds=time.perf_counter() - t0, dt=sim.dt, spheres=sim.spheres.count,
                                   rate=spec.strain_rate, pairs=sim.neighbors.pairs.size,
                                   rebuilds=sim.neighbors.builds - builds))
    return runs


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--case", action="append", required=True, help="NAME=SAMPLE.h5[:key=value...]")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--strain", type=float, default=0.10)
    args = parser.parse_args(argv)
    use_threads(args.threads)
    cases = [parse_case(c) for c in args.case]
    runs = time_shearing(cases, args.steps, args.repeats)
    first = cases[0][0]
    base_step = statistics.median(r["seconds"] for r in runs[first]) / args.steps
    base_strain = None
    print(f"{args.steps} steps × {args.repeats} rounds, {args.threads} thread(s)")
    for name, rs in runs.items():
        per_step = statistics.median(r["seconds"] for r in rs) / args.steps
        steps_needed = args.strain / rs[0]["rate"] / rs[0]["dt"]
        per_strain = per_step * steps_needed
        base_strain = per_strain if base_strain is None else base_strain
        print(f"{name:>12}: {rs[0]['spheres']} spheres, dt {rs[0]['dt']:.3g} s, {1 / per_step:.0f} steps/s; "
              f"{args.strain:.0%} strain: {steps_needed:,.0f} steps, {per_strain:.0f} s; cost / {first}: per step "
              f"{per_step / base_step:.2f}, per unit strain {per_strain / base_strain:.2f}")


if __name__ == "__main__":
    main()
