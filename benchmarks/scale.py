"""How the step scales with the sample: steps/s, particle-steps/s, list-build time and memory per
sphere of the engine benchmark's set-up (granulab bench) on packings of 10⁴ to 10⁶ spheres.

Run from the repository root::

    python benchmarks/scale.py --packing PACKING_FILE --tiles 1 2x2x3 5 --steps 200 --threads 1

Each packing is the dense packing PACKING_FILE (e.g. packing_8300.txt of the reference folder, or
one written by ``granulab prepare --packing-out``) tiled nx × ny × nz times, box against box: a
dense sample of the same material, grading and fabric, 8,300 × 125 = 1,037,500 spheres for
``--tiles 5`` on packing_8300, every second copy mirrored (tiled_packing). The set-up is the
benchmark protocol's: six frictionless walls at the tiled box, the two z walls closing at
0.05 m/s each.

Every size runs the same steps from its start (--warmup, then --steps timed, list builds included
as they fall), so that all are compared in the same state: a sample's contacts form and open at
a different rate in its first hundred steps than after thousands, and the cost of a step follows. Each run is a process of its own (so that its peak
memory is its own); small sizes run --repeats times (medians). It reports: spheres, steps/s and
particle-steps/s of the timed steps, the list builds among them, the contacts per sphere at their
end, the time of one list build (Simulation.rebuild, median of 3), the engine's arrays
per sphere (Simulation.state_nbytes) and the process's peak resident memory per sphere (arrays,
Python, numba and the tiled packing's construction together). ``--json`` prints the figures as
JSON lines.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def parse_tiles(text: str) -> tuple[int, int, int]:
    """'5' → (5, 5, 5); '2x2x3' → (2, 2, 3)."""
    parts = text.lower().split("x")
    try:
        counts = tuple(int(p) for p in parts)
    except ValueError:
        counts = ()
    if len(counts) == 1:
        counts = counts * 3
    if len(counts) != 3 or min(counts) < 1:
        raise argparse.ArgumentTypeError(f"--tiles: {text!r} is not N or NXxNYxNZ with whole numbers >= 1")
    return counts


def tiled_packing(packing_path: str, tiles: tuple[int, int, int], out_path: str) -> int:
    """Write PACKING tiled tiles[0] × tiles[1] × tiles[2] times, box against box, to out_path;
    returns the sphere count. Every second copy along an axis is the mirror image of its
    neighbour, so that each sphere of a face meets its own mirror image across it: the pair
    overlaps by twice what the sphere overlapped the wall, along the wall's normal, and the faces
    hold each other as the walls held the sample (copies side by side without the mirror would
    meet sphere against random sphere, and the sample would shake itself loose)."""
    from granulab.io.packing import read_packing, write_packing

    p = read_packing(packing_path)
    lo, hi = np.asarray(p.lo), np.asarray(p.hi)
    size = hi - lo
    copies = []
    for index in np.ndindex(*tiles):
        x = p.positions.copy()
        for axis, k in enumerate(index):
            if k % 2:
                x[:, axis] = lo[axis] + hi[axis] - x[:, axis]
            x[:, axis] += k * size[axis]
        copies.append(x)
    positions = np.concatenate(copies)
    radii = np.tile(p.radii, len(copies))
    write_packing(out_path, positions, radii, lo, lo + size * np.asarray(tiles))
    return positions.shape[0]


def measure_one(packing_path: str, steps: int, threads: str, warmup: int) -> dict:
    """The figures of one packing, in this process."""
    from granulab.bench import protocol_simulation
    from granulab.engine.threads import use_threads

    use_threads(int(threads) if threads.isdigit() else threads)
    t0 = time.perf_counter()
    sim = protocol_simulation(packing_path)
    setup = time.perf_counter() - t0
    n = sim.spheres.count
    sim.run(warmup)  # loads (or compiles) the step loop; the first list builds
    builds_before = sim.neighbors.builds
    t0 = time.perf_counter()
    sim.run(steps)
    elapsed = time.perf_counter() - t0
    timed_builds = sim.neighbors.builds - builds_before
    touching = sim.contact_count()[0]
    builds = []
    for _ in range(3):
        t1 = time.perf_counter()
        sim.rebuild()
        builds.append(time.perf_counter() - t1)
    return {
        "spheres": n,
        "threads": threads,
        "steps": steps,
        "steps_per_s": round(steps / elapsed, 2),
        "particle_steps_per_s": round(n * steps / elapsed),
        "list_builds": timed_builds,
        "contacts_per_sphere": round(touching / n, 3),
        "candidate_pairs_per_sphere": round(sim.neighbors.pairs.size / n, 2),
        "list_build_s": round(statistics.median(builds), 4),
        "setup_s": round(setup, 2),
        "engine_bytes_per_sphere": round(sim.state_nbytes() / n, 1),
        "peak_rss_bytes_per_sphere": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / n, 1),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--packing", required=True, help="a dense packing file to tile")
    ap.add_argument("--tiles", nargs="+", type=parse_tiles, default=[(1, 1, 1), (2, 2, 3), (5, 5, 5)],
                    help="tile counts per size: N or NXxNYxNZ (default: 1 2x2x3 5)")
    ap.add_argument("--steps", type=int, default=200, help="timed steps per size (default 200)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="runs per size, each in a fresh process, medians (default 3; one where a run "
                         "takes more than 5e7 sphere-steps)")
    ap.add_argument("--warmup", type=int, default=50, help="steps before the timing (default 50)")
    ap.add_argument("--threads", default="1", help="thread count, or auto (default 1)")
    ap.add_argument("--json", action="store_true", help="JSON lines instead of a table")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # internal: measure this packing file here
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(measure_one(args.one, args.steps, args.threads, args.warmup)))
        return 0
    if not Path(args.packing).is_file():
        ap.error(f"--packing: no file {args.packing!r}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for tiles in args.tiles:
            path = os.path.join(tmp, "tiled_{}x{}x{}.txt".format(*tiles))
            n = tiled_packing(args.packing, tiles, path)
            runs = []
            for _ in range(args.repeats if n * (args.steps + args.warmup) <= 5e7 else 1):
                out = subprocess.run([sys.executable, __file__, "--packing", args.packing, "--one", path,
                                      "--steps", str(args.steps), "--threads", args.threads,
                                      "--warmup", str(args.warmup)],
                                     check=True, capture_output=True, text=True).stdout
                runs.append(json.loads(out.strip().splitlines()[-1]))
            row = {key: (statistics.median(r[key] for r in runs) if isinstance(runs[0][key], (int, float))
                         else runs[0][key]) for key in runs[0]}
            row["tiles"] = "{}x{}x{}".format(*tiles)
            row["runs"] = len(runs)
            rows.append(row)
            if args.json:
                print(json.dumps(row), flush=True)
    if not args.json:
        base = rows[0]["particle_steps_per_s"]
        print(f"{'tiles':>7} {'spheres':>9} {'steps/s':>9} {'particle-steps/s':>17} {'vs first':>8} "
              f"{'contacts/sphere':>15} {'builds':>6} {'list build s':>12} {'engine B/sphere':>15} {'peak RSS B/sphere':>17}")
        for r in rows:
            print(f"{r['tiles']:>7} {r['spheres']:>9,} {r['steps_per_s']:>9.1f} {r['particle_steps_per_s']:>17,.0f} "
                  f"{r['particle_steps_per_s'] / base:>8.2f} {r['contacts_per_sphere']:>15.2f} {r['list_builds']:>6g} "
                  f"{r['list_build_s']:>12.3f} {r['engine_bytes_per_sphere']:>15.0f} "
                  f"{r['peak_rss_bytes_per_sphere']:>17.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
