"""Cost per step of each lateral boundary against rigid walls, on one sample, back to back.

Run from the repository root::

    python benchmarks/boundaries.py SAMPLE.h5 --steps 3000 --repeats 3 --threads 2
    python benchmarks/boundaries.py SAMPLE.h5 --boundaries rigid membrane --membrane-pressure follower

SAMPLE.h5 is a sample written by ``granulab prepare`` (e.g. of examples/prepare_calibration.toml).
For each boundary the calibration triaxial (200 kPa, 50 %/s, frictionless platens) is set up on
a fresh copy of the sample (the membrane seated for --seating steps), run --warmup steps into the
shearing, then timed for --steps steps. The runs are interleaved (each repeat runs every boundary
once) so that machine noise hits them alike. Prints, per boundary: the time step, the median
steps/s, the cost per step relative to rigid walls (median time per step / rigid's), the
sphere-list rebuilds and the membrane candidate rebuilds in the timed steps. Per repeat: the
lowest and highest cost against the rigid run of the same repeat; best/best: the fastest rigid
run against the boundary's fastest (other jobs on the machine only ever slow a run down). --clock cpu times the process's
CPU time instead of the elapsed time (for 1 thread on a shared machine).
"""
import argparse
import statistics
import time

import numba

from granulab.config import TestSpec
from granulab.engine.threads import use_threads
from granulab.io.samples import load_sample
from granulab.lab.compression import setup_test


def one_run(sample: str, boundary: str, steps: int, warmup: int, seating: int, pressure: str | None,
            clock=time.perf_counter) -> dict:
    sim = load_sample(sample)[0]
    membrane = {"seating_steps": seating}
    if pressure:
        membrane["pressure"] = pressure
    setup_test(sim, TestSpec(boundary=boundary, membrane=membrane))
    sim.run(warmup)
    builds, candidate_builds = sim.neighbors.builds, sim.membrane_contacts.builds
    t0 = clock()
    sim.run(steps)
    seconds = clock() - t0
    return dict(dt=sim.dt, steps_per_s=steps / seconds, rebuilds=sim.neighbors.builds - builds,
                candidate_rebuilds=sim.membrane_contacts.builds - candidate_builds)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("sample")
    parser.add_argument("--boundaries", nargs="+", default=["rigid", "membrane", "sleeve", "equivalent_force"])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--warmup", type=int, default=1000)
    parser.add_argument("--seating", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--clock", choices=["wall", "cpu"], default="wall",
                        help="wall: elapsed time; cpu: the process's CPU time (on a shared machine it does not "
                             "count the time the process waited for a core; with 1 thread only)")
    parser.add_argument("--membrane-pressure", choices=["fixed", "follower"], default=None,
                        help="pressure mode of the x-face membrane (default: its default)")
    args = parser.parse_args(argv)
    use_threads(args.threads if args.threads else "auto")  # a fixed count, else the default policy
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    if "rigid" not in args.boundaries:
        args.boundaries.insert(0, "rigid")
    for b in args.boundaries:  # compile (or load the compiled kernels) before timing
        one_run(args.sample, b, 20, 10, 10, args.membrane_pressure if b == "membrane" else None)
    runs = {b: [] for b in args.boundaries}
    for repeat in range(args.repeats):
        for b in args.boundaries:
            pressure = args.membrane_pressure if b == "membrane" else None
            r = one_run(args.sample, b, args.steps, args.warmup, args.seating, pressure, clock)
            runs[b].append(r)
            print(f"repeat {repeat + 1} {b:17s} {r['steps_per_s']:8.1f} steps/s", flush=True)
    rigid = statistics.median(r["steps_per_s"] for r in runs["rigid"])
    rigid_best = max(r["steps_per_s"] for r in runs["rigid"])
    print(f"\n{numba.get_num_threads()} threads, {args.steps} timed steps after {args.warmup} (membrane seated "
          f"{args.seating} steps)")
    print(f"{'boundary':17s} {'dt [s]':>9s} {'steps/s':>9s} {'cost/rigid':>10s} {'per repeat':>18s} {'best/best':>9s} "
          f"{'rebuilds':>9s} {'membrane':>9s}")
    for b, rs in runs.items():
        speed = statistics.median(r["steps_per_s"] for r in rs)
        # the cost against the rigid run of the same repeat (slow drifts of a shared machine cancel)
        each = sorted(r0["steps_per_s"] / r["steps_per_s"] for r, r0 in zip(rs, runs["rigid"]))
        spread = f"{each[0]:.2f}-{each[-1]:.2f}"
        best = rigid_best / max(r["steps_per_s"] for r in rs)
        print(f"{b:17s} {rs[0]['dt']:9.3g} {speed:9.1f} {rigid / speed:10.2f} {spread:>18s} {best:9.2f} "
              f"{rs[0]['rebuilds']:9d} {rs[0]['candidate_rebuilds']:9d}")


if __name__ == "__main__":
    main()
