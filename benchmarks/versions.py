"""Throughput of two versions of granulab's source on one packing, interleaved (a refactoring must
not be slower).

Run from the repository root, with another version's source checked out elsewhere, e.g. by
``git worktree add ../old <commit>``::

    python benchmarks/versions.py --packing PACKING_FILE --old ../old/src --new src --threads 1 2 --repeats 5

For each repeat, for each thread count, each version runs ``granulab bench --packing P --steps S
--threads T --json`` once (as ``python -c "from granulab.cli import main; main()"`` with that
version's source first on PYTHONPATH; each keeps its own numba cache next to its source); the
first run of each version and thread count compiles and is not timed. Prints the steps/s of
every run, the medians, and new/old per thread count.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys

CLI = "import sys; from granulab.cli import main; sys.exit(main())"


def bench(src: str, packing: str, steps: int, threads: int) -> float:
    env = dict(os.environ, PYTHONPATH=os.path.abspath(src))
    out = subprocess.run([sys.executable, "-c", CLI, "bench", "--packing", packing, "--steps", str(steps),
                          "--threads", str(threads), "--json"], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["steps_per_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--packing", required=True)
    ap.add_argument("--old", required=True, help="source folder of the old version (holding granulab/)")
    ap.add_argument("--new", default="src", help="source folder of the new version")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    versions = {"old": args.old, "new": args.new}
    for t in args.threads:  # compile (or load the cache) once per version
        for src in versions.values():
            bench(src, args.packing, 10, t)
    runs = {(v, t): [] for v in versions for t in args.threads}
    for r in range(args.repeats):
        for t in args.threads:
            for v, src in versions.items():
                runs[(v, t)].append(bench(src, args.packing, args.steps, t))
                print(f"repeat {r + 1}, {t} thread(s), {v}: {runs[(v, t)][-1]:.0f} steps/s", file=sys.stderr)
    print(f"{'version':8} {'threads':>7}  steps/s of each run{'':20} median")
    for (v, t), values in runs.items():
        print(f"{v:8} {t:7d}  {' '.join(f'{x:7.0f}' for x in values):40} {statistics.median(values):7.0f}")
    for t in args.threads:
        ratio = statistics.median(runs[("new", t)]) / statistics.median(runs[("old", t)])
        print(f"new/old at {t} thread(s): {ratio:.3f}")


if __name__ == "__main__":
    main()
