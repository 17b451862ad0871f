"""Where a step's time goes: each phase of the compiled step loop timed on its own, on the engine
benchmark's set-up (granulab bench: a packing between six walls, the z walls closing at 50 %/s).

Run from the repository root::

    python benchmarks/step_phases.py --packing PACKING_FILE --steps 2000 --threads 1

PACKING_FILE is a packing ("# box ..." line, then "x y z r" lines), e.g. packing_8300.txt of the
reference folder. After --warmup steps (compilation and the first list builds), it runs --steps
steps twice:

* ``loop``: the compiled loop as a run drives it (Simulation.run), the reference;
* ``phases``: the same steps from Python, one phase at a time (kernels.step: pair_forces,
  sphere_motion, wall_totals, wall_motion; the clump and membrane phases where the sample has
  them), each call timed, and the list builds (Simulation.rebuild) when a sphere or a wall moved
  beyond its travel allowance.

It prints each phase's time per step [µs], its share of the phases' sum and, for the two phases
that stream arrays, the bytes of the arrays they go through once per step divided by their time
(the traffic they would have if each byte were read once, as GB/s), next to this machine's copy
bandwidth (numpy copying a 256 MB array, read plus write, one stream): a phase far below it is
bound by its arithmetic and latencies, not by memory. The two totals differ by what one Python call
per phase costs (a few µs each), which the loop does not pay.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np


def copy_bandwidth(megabytes: int = 256, repeats: int = 5) -> float:
    """GB/s of numpy copying a ``megabytes`` array into another (bytes read plus bytes written)."""
    a = np.ones(megabytes * 2 ** 20 // 8)
    b = np.empty_like(a)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t0)
    return 2 * a.nbytes / best / 1e9


def bundle_bytes(*bundles) -> int:
    """Bytes of the arrays the bundles (or lists of arrays) hold, each array counted once."""
    seen, total = set(), 0
    for bundle in bundles:
        for value in bundle:
            if isinstance(value, np.ndarray) and id(value) not in seen:
                seen.add(id(value))
                total += value.nbytes
    return total


def profile_phases(sim, steps: int) -> dict:
    """Run ``steps`` steps phase by phase; seconds per phase and the list builds' seconds and count."""
    from granulab.engine.kernels import step as kernels

    clock = time.perf_counter
    seconds = {name: 0.0 for name in ("pair_forces", "sphere_motion", "clump_motion", "wall_totals",
                                      "wall_motion", "list_builds")}
    builds = 0
    has_clumps = sim.clumps.count > 0
    args = sim.kernel_arrays(1)
    for _ in range(steps):
        control, materials, spheres, clumps, walls, pairs, travel, law, sheet, contacts, scratch = args
        t0 = clock()
        kernels.pair_forces(control.dt, materials, spheres, pairs, scratch.touching)
        t1 = clock()
        far = kernels.sphere_motion(control, materials, spheres, walls, pairs, travel, contacts, False)
        t2 = clock()
        if has_clumps:
            far += kernels.clump_motion(control, spheres, clumps, travel)
        t3 = clock()
        kernels.wall_totals(walls)
        t4 = clock()
        far += kernels.wall_motion(control.dt, walls, travel)
        t5 = clock()
        sim.step += 1
        seconds["pair_forces"] += t1 - t0
        seconds["sphere_motion"] += t2 - t1
        seconds["clump_motion"] += t3 - t2
        seconds["wall_totals"] += t4 - t3
        seconds["wall_motion"] += t5 - t4
        if far:
            t0 = clock()
            sim.rebuild()
            seconds["list_builds"] += clock() - t0
            builds += 1
            args = sim.kernel_arrays(1)  # the lists are new arrays
    return dict(seconds=seconds, builds=builds)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--packing", required=True, help="packing file (x y z r lines after a '# box' line)")
    parser.add_argument("--steps", type=int, default=2000, help="steps of each timed run (default 2000)")
    parser.add_argument("--warmup", type=int, default=300, help="steps before timing (default 300)")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repeats (default 3; medians)")
    parser.add_argument("--threads", default="1", help="numba threads (default 1)")
    parser.add_argument("--json-out", help="also write the figures as JSON")
    args = parser.parse_args(argv)

    from granulab.bench import protocol_simulation
    from granulab.engine.threads import thread_report, use_threads

    use_threads(args.threads)
    sim = protocol_simulation(args.packing)
    sim.run(args.warmup)
    loops, phases = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        sim.run(args.steps)
        loops.append((time.perf_counter() - t0) / args.steps)
        phases.append(profile_phases(sim, args.steps))
    per_step = {name: statistics.median(p["seconds"][name] for p in phases) / args.steps
                for name in phases[0]["seconds"]}
    total = sum(per_step.values())
    loop = statistics.median(loops)
    control, materials, spheres, clumps, walls, pairs, travel, law, sheet, contacts, scratch = sim.kernel_arrays(1)
    # the arrays each phase streams through once per step (the sparse per-(sphere, wall) arrays left out)
    streamed = {"pair_forces": [*pairs, spheres.pos, spheres.vel, spheres.angvel, spheres.radius, spheres.material,
                                spheres.force, spheres.torque, scratch.touching],
                "sphere_motion": [*spheres, pairs.col_start, pairs.col_owner, pairs.col_force, pairs.col_torque,
                                  walls.cand_start, walls.cand_list, walls.cand_owner, travel.sphere_pos_at_build,
                                  travel.sphere_sq]}
    traffic = {name: bundle_bytes(arrays) for name, arrays in streamed.items()}
    bandwidth = copy_bandwidth()
    n, p = sim.spheres.count, sim.neighbors.pairs.size
    touching, wall_contacts = sim.contact_count()
    print(f"{n} spheres, {p} candidate pairs ({touching} touching, {wall_contacts} wall contacts), "
          f"{args.steps} steps x {args.repeats}, threads {thread_report()['threads']}")
    print(f"{'phase':14} {'µs/step':>9} {'share':>7} {'GB/s':>7}  (GB/s: the arrays it streams, once per step)")
    for name, s in per_step.items():
        gbs = f"{traffic[name] / s / 1e9:7.2f}" if name in traffic and s > 0 else f"{'':7}"
        print(f"{name:14} {s * 1e6:9.1f} {s / total:7.1%} {gbs}")
    print(f"{'sum':14} {total * 1e6:9.1f}")
    print(f"{'loop':14} {loop * 1e6:9.1f}   ({1 / loop:.0f} steps/s; the compiled loop, as a run drives it)")
    print(f"copy bandwidth: {bandwidth:.1f} GB/s (numpy, one stream, read + write); "
          f"list builds: {statistics.median(p['builds'] for p in phases)} per {args.steps} steps")
    print(f"bytes per candidate pair: {bundle_bytes(pairs) / p:.0f}; per sphere: {bundle_bytes(spheres) / n:.0f}; "
          f"wall candidates: {walls.cand_list.size}")
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(dict(
            spheres=n, candidate_pairs=p, touching=touching, steps=args.steps, repeats=args.repeats,
            threads=thread_report()["threads"], phase_us_per_step={k: v * 1e6 for k, v in per_step.items()},
            loop_us_per_step=loop * 1e6, copy_bandwidth_gbs=bandwidth, phase_bytes=traffic,
            bytes_per_pair=bundle_bytes(pairs) / p, bytes_per_sphere=bundle_bytes(spheres) / n), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
