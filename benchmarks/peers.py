"""Throughput of granulab against its peers (Yade, LAMMPS) on one packing, back to back.

Run from the repository root (standard library only; Yade, LAMMPS and granulab are run as
commands)::

    python benchmarks/peers.py --packing PACKING_FILE --steps 3000 --repeats 3 --threads 1 2
    python benchmarks/peers.py --packing PACKING_FILE --engines yade-ref lammps --json-out peers.json

PACKING_FILE is a packing ("# box ..." line, then "x y z r" lines), e.g. packing_8300.txt of the
reference folder (--reference-dir).

Engines (--engines picks a subset; all four by default):

    yade-ref    Yade on the reference deviatoric case: yade -jT -n -x <reference-dir>/yade_triaxial.py
                with PACKING and DEV_STEPS; its "deviatoric" JSON line gives iters_per_s.
    yade-bench  Yade on the benchmark protocol: validation/yade_wall_forces.py with RECORD=0;
                its JSON line gives steps_per_s.
    lammps      LAMMPS on <reference-dir>/lammps_bench.in (run length set to --steps) with the data
                file written by <reference-dir>/packing_to_lammps.py; one process is
                "lmp -in lammps_bench.in -log none", T > 1 processes run it under mpirun -np T
                (OMP_NUM_THREADS=1). "Loop time of t on P procs for S steps" gives S / t.
    granulab    granulab bench --packing P --steps S --threads T --json; its JSON line gives
                steps_per_s. A missing or failing command is recorded as an error.

The runs are interleaved so that machine noise hits all engines alike: for each repeat, for each
thread count, each engine runs once. Every command has a time limit (--timeout). Progress goes to
standard error, one line per run.

Prints a table (engine, threads, steps/s of each run, median), then, from the medians, the ratios
granulab / LAMMPS and granulab / Yade (both Yade variants) at each thread count, and each engine's
speed-up from 1 thread to the others. With --json-out FILE, also writes every run and these
summaries as JSON.
"""
import argparse
import json
import os
import platform
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ENGINES = ("yade-ref", "yade-bench", "lammps", "granulab")
REPO = Path(__file__).resolve().parent.parent
YADE_BENCH_SCRIPT = REPO / "validation" / "yade_wall_forces.py"
LOOP_TIME = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps")


class RunError(Exception):
    """A benchmark run that gave no steps/s; the message says why."""


def run_command(cmd, timeout, env=None, cwd=None):
    """Run cmd, return its standard output; raise RunError on failure or time-out.

    The command runs in its own process group, so that a time-out also ends whatever it started
    (mpirun's ranks, for instance).
    """
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=env, cwd=cwd, start_new_session=True)
    except OSError as exc:
        raise RunError("cannot start %s: %s" % (cmd[0], exc)) from None
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise RunError("timed out after %g s: %s" % (timeout, " ".join(cmd))) from None
    if proc.returncode != 0:
        raise RunError("exit status %d: %s\n%s" % (proc.returncode, " ".join(cmd), tail(err or out)))
    return out


def tail(text, lines=5):
    return "\n".join(text.strip().splitlines()[-lines:])


def json_lines(text):
    """Every JSON object that starts a line of text (anything after it on the line is ignored)."""
    decoder = json.JSONDecoder()
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("{"):
            try:
                yield decoder.raw_decode(line)[0]
            except ValueError:
                pass


def environment(**extra):
    env = dict(os.environ)
    env.update({key: str(value) for key, value in extra.items()})
    return env


class Bench:
    """The settings shared by all runs, and one method per engine returning a result dict."""

    def __init__(self, args):
        self.packing = Path(args.packing).resolve()
        self.steps = args.steps
        self.reference = Path(args.reference_dir).resolve()
        self.timeout = args.timeout
        self.workdir = Path(tempfile.mkdtemp(prefix="granulab-peers-"))
        self.lammps_ready = False

    def close(self):
        shutil.rmtree(self.workdir, ignore_errors=True)

    def yade_ref(self, threads):
        cmd = ["yade", "-j%d" % threads, "-n", "-x", str(self.reference / "yade_triaxial.py")]
        out = run_command(cmd, self.timeout, env=environment(PACKING=self.packing, DEV_STEPS=self.steps),
                          cwd=self.workdir)
        for row in json_lines(out):
            if row.get("phase") == "deviatoric":
                return {"steps_per_s": float(row["iters_per_s"]), "steps": row.get("iters"),
                        "seconds": row.get("seconds"), "reported_threads": row.get("threads")}
        raise RunError("no deviatoric JSON line in the output of yade_triaxial.py:\n" + tail(out))

    def yade_bench(self, threads):
        cmd = ["yade", "-j%d" % threads, "-n", "-x", str(YADE_BENCH_SCRIPT)]
        env = environment(PACKING=self.packing, STEPS=self.steps, RECORD=0)
        out = run_command(cmd, self.timeout, env=env, cwd=self.workdir)
        for row in json_lines(out):
            if row.get("protocol") == "bench":
                return {"steps_per_s": float(row["steps_per_s"]), "steps": row.get("steps"),
                        "seconds": row.get("seconds"), "reported_threads": row.get("threads")}
        raise RunError("no JSON line in the output of yade_wall_forces.py:\n" + tail(out))

    def prepare_lammps(self):
        """Write packing.data and lammps_bench.in (run length = --steps) into the work folder."""
        data = run_command([sys.executable, str(self.reference / "packing_to_lammps.py"), str(self.packing)],
                           timeout=120)
        (self.workdir / "packing.data").write_text(data)
        script = (self.reference / "lammps_bench.in").read_text()
        script, count = re.subn(r"^run\s+\d+\s*$", "run %d" % self.steps, script, flags=re.MULTILINE)
        if count != 1:
            raise RunError("expected one 'run N' line in lammps_bench.in, found %d" % count)
        (self.workdir / "lammps_bench.in").write_text(script)
        self.lammps_ready = True

    def lammps(self, threads):
        if not self.lammps_ready:
            self.prepare_lammps()
        cmd = ["lmp", "-in", "lammps_bench.in", "-log", "none"]
        if threads > 1:
            cmd = ["mpirun", "--allow-run-as-root", "-np", str(threads)] + cmd
        out = run_command(cmd, self.timeout, env=environment(OMP_NUM_THREADS=1), cwd=self.workdir)
        match = LOOP_TIME.search(out)
        if not match:
            raise RunError("no 'Loop time' line in the LAMMPS output:\n" + tail(out))
        seconds, procs, steps = float(match.group(1)), int(match.group(2)), int(match.group(3))
        if procs != threads:
            raise RunError("LAMMPS ran on %d procs, %d asked for" % (procs, threads))
        return {"steps_per_s": steps / seconds, "steps": steps, "seconds": seconds, "reported_threads": procs}

    def granulab(self, threads):
        cmd = ["granulab", "bench", "--packing", str(self.packing), "--steps", str(self.steps),
               "--threads", str(threads), "--json"]
        out = run_command(cmd, self.timeout, env=environment(NUMBA_NUM_THREADS=threads))
        for row in json_lines(out):
            if "steps_per_s" in row:
                return {"steps_per_s": float(row["steps_per_s"]), "steps": row.get("steps"),
                        "seconds": row.get("seconds"), "reported_threads": row.get("threads")}
        raise RunError("no JSON line with steps_per_s in the output of granulab bench:\n" + tail(out))

    def run(self, engine, threads):
        method = {"yade-ref": self.yade_ref, "yade-bench": self.yade_bench,
                  "lammps": self.lammps, "granulab": self.granulab}[engine]
        started = time.time()
        try:
            result = method(threads)
        except RunError as exc:
            result = {"error": str(exc)}
        result["wall_s"] = round(time.time() - started, 3)
        return result


def medians(runs):
    """{(engine, threads): median steps/s of its successful runs}."""
    speeds = {}
    for run in runs:
        if "steps_per_s" in run:
            speeds.setdefault((run["engine"], run["threads"]), []).append(run["steps_per_s"])
    return {key: statistics.median(values) for key, values in speeds.items()}


def ratio(numerator, denominator):
    if numerator is None or denominator is None:
        return None
    return numerator / denominator


def summarise(runs, engines, thread_counts):
    """The ratios of the medians: granulab / each peer per thread count, and speed-ups from 1 thread."""
    med = medians(runs)
    peers = {}
    for threads in thread_counts:
        for peer in ("lammps", "yade-ref", "yade-bench"):
            if "granulab" in engines and peer in engines:
                peers["granulab/%s @%d" % (peer, threads)] = ratio(med.get(("granulab", threads)),
                                                                   med.get((peer, threads)))
    speedups = {}
    if 1 in thread_counts:
        for engine in engines:
            for threads in thread_counts:
                if threads != 1:
                    speedups["%s %d/1" % (engine, threads)] = ratio(med.get((engine, threads)),
                                                                     med.get((engine, 1)))
    return med, peers, speedups


def print_report(runs, engines, thread_counts, repeats):
    med, peers, speedups = summarise(runs, engines, thread_counts)
    header = ["engine", "threads"] + ["run %d" % (i + 1) for i in range(repeats)] + ["median"]
    rows = []
    for engine in engines:
        for threads in thread_counts:
            mine = [r for r in runs if r["engine"] == engine and r["threads"] == threads]
            cells = ["%.1f" % r["steps_per_s"] if "steps_per_s" in r else "error" for r in mine]
            cells += ["-"] * (repeats - len(cells))
            median = med.get((engine, threads))
            rows.append([engine, str(threads)] + cells + ["%.1f" % median if median is not None else "-"])
    widths = [max(len(row[i]) for row in [header] + rows) for i in range(len(header))]
    print("steps/s (higher is faster)")
    for row in [header] + rows:
        print("  ".join(cell.ljust(w) if i == 0 else cell.rjust(w) for i, (cell, w) in enumerate(zip(row, widths))))

    def show(title, values):
        if values:
            print("\n" + title)
            width = max(len(name) for name in values)
            for name, value in values.items():
                print("  %s  %s" % (name.ljust(width), "%.3f" % value if value is not None else "n/a"))

    show("ratios of medians, granulab / peer", peers)
    show("speed-up from 1 thread (ratios of medians)", speedups)

    errors = [r for r in runs if "error" in r]
    if errors:
        print("\nerrors")
        for r in errors:
            first, _, rest = r["error"].partition("\n")
            print("  %s, %d thread(s), repeat %d: %s" % (r["engine"], r["threads"], r["repeat"], first))
            for line in rest.splitlines():
                print("      " + line)
    return med, peers, speedups


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--packing", required=True, help="packing file ('# box ...' line, then 'x y z r' lines)")
    parser.add_argument("--steps", type=int, default=3000, help="time steps per run (default 3000)")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each engine and thread count (default 3)")
    parser.add_argument("--threads", type=int, nargs="+", default=[1], help="thread / process counts (default 1)")
    parser.add_argument("--reference-dir", default="../shared/reference",
                        help="folder of yade_triaxial.py, lammps_bench.in, packing_to_lammps.py "
                             "(default ../shared/reference)")
    parser.add_argument("--engines", nargs="+", choices=ENGINES, default=list(ENGINES),
                        help="engines to run (default: all)")
    parser.add_argument("--timeout", type=float, default=900, help="time limit of each run, seconds (default 900)")
    parser.add_argument("--json-out", help="also write every run and the summaries to this JSON file")
    args = parser.parse_args(argv)

    if not Path(args.packing).is_file():
        parser.error("no packing file %s" % args.packing)
    engines = [e for e in ENGINES if e in args.engines]
    thread_counts = list(dict.fromkeys(args.threads))

    bench = Bench(args)
    runs = []
    try:
        for repeat in range(1, args.repeats + 1):
            for threads in thread_counts:
                for engine in engines:
                    result = bench.run(engine, threads)
                    result.update(engine=engine, threads=threads, repeat=repeat)
                    runs.append(result)
                    status = ("%.1f steps/s" % result["steps_per_s"] if "steps_per_s" in result
                              else "error: " + result["error"].partition("\n")[0])
                    print("repeat %d, %s, %d thread(s): %s (%.1f s)"
                          % (repeat, engine, threads, status, result["wall_s"]), file=sys.stderr, flush=True)
    finally:
        bench.close()

    print()
    med, peers, speedups = print_report(runs, engines, thread_counts, args.repeats)
    if args.json_out:
        summary = {
            "packing": str(bench.packing), "steps": args.steps, "repeats": args.repeats,
            "threads": thread_counts, "engines": engines,
            "host": {"node": platform.node(), "machine": platform.machine(), "cpus": os.cpu_count()},
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "runs": runs,
            "medians": [{"engine": e, "threads": t, "steps_per_s": v} for (e, t), v in sorted(med.items())],
            "ratios": peers, "speedups": speedups,
        }
        Path(args.json_out).write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
