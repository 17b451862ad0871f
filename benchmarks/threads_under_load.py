"""granulab's thread settings on an idle machine and with cores kept busy by another process.

Run from the repository root (standard library only; granulab and, optionally, LAMMPS are run
as commands)::

    python benchmarks/threads_under_load.py --packing PACKING_FILE --steps 3000 --repeats 5
    python benchmarks/threads_under_load.py --packing PACKING_FILE --settings 1 2 auto --busy 0 1 --lammps

For each repeat, for each load (--busy: how many busy-loop processes run beside the benchmark,
started before it and ended after it), each setting runs ``granulab bench --threads SETTING
--json`` once (interleaved, so that machine noise hits all settings alike); with --lammps, LAMMPS
runs the same packing on 1 and 2 MPI ranks too (benchmarks/peers.py). Prints the median steps/s of
each setting under each load and, under each load, each setting's ratio to one thread: the default
("auto") must never be slower than one thread.
"""
import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peers import Bench, RunError, environment, json_lines, run_command, tail  # noqa: E402

BUSY_LOOP = "while True: pass"


def start_busy(count):
    """``count`` processes that each keep one core busy until they are ended."""
    return [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(count)]


def stop_busy(procs):
    for p in procs:
        p.kill()
    for p in procs:
        p.wait()


def granulab_run(packing, steps, setting, timeout):
    cmd = ["granulab", "bench", "--packing", str(packing), "--steps", str(steps), "--threads", str(setting), "--json"]
    out = run_command(cmd, timeout, env=environment())
    for row in json_lines(out):
        if "steps_per_s" in row:
            return row
    raise RunError("no JSON line with steps_per_s in the output of granulab bench:\n" + tail(out))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--packing", required=True, help="packing file ('# box ...' line, then 'x y z r' lines)")
    parser.add_argument("--steps", type=int, default=3000, help="time steps per run (default 3000)")
    parser.add_argument("--repeats", type=int, default=5, help="runs of each setting and load (default 5)")
    parser.add_argument("--settings", nargs="+", default=["1", "2", "auto"], help="granulab --threads values")
    parser.add_argument("--busy", type=int, nargs="+", default=[0, 1], help="busy processes beside the run")
    parser.add_argument("--lammps", action="store_true", help="also LAMMPS on 1 and 2 MPI ranks")
    parser.add_argument("--reference-dir", default="../shared/reference",
                        help="folder of lammps_bench.in and packing_to_lammps.py (for --lammps)")
    parser.add_argument("--timeout", type=float, default=900, help="time limit of each run, seconds")
    parser.add_argument("--json-out", help="also write every run as JSON to this file")
    args = parser.parse_args(argv)

    lammps = None
    if args.lammps:
        lammps = Bench(argparse.Namespace(packing=args.packing, steps=args.steps, reference_dir=args.reference_dir,
                                          timeout=args.timeout))
    runs = []
    try:
        for repeat in range(1, args.repeats + 1):
            for busy in args.busy:
                cases = [("granulab", s) for s in args.settings] + ([("lammps", 1), ("lammps", 2)] if lammps else [])
                for engine, setting in cases:
                    procs = start_busy(busy)
                    time.sleep(0.5)  # let the busy processes take their cores
                    try:
                        if engine == "granulab":
                            row = granulab_run(args.packing, args.steps, setting, args.timeout)
                        else:
                            row = lammps.lammps(setting)
                        result = dict(steps_per_s=float(row["steps_per_s"]),
                                      detail={k: row[k] for k in ("threads", "steps_per_thread_count") if k in row})
                    except RunError as exc:
                        result = dict(error=str(exc))
                    finally:
                        stop_busy(procs)
                    result.update(engine=engine, setting=str(setting), busy=busy, repeat=repeat)
                    runs.append(result)
                    print(f"repeat {repeat}, {busy} busy, {engine} {setting}: "
                          f"{result.get('steps_per_s', result.get('error', '').partition(chr(10))[0])} "
                          f"{result.get('detail', '')}", file=sys.stderr, flush=True)
    finally:
        if lammps is not None:
            lammps.close()

    med = {}
    for r in runs:
        if "steps_per_s" in r:
            med.setdefault((r["busy"], r["engine"], r["setting"]), []).append(r["steps_per_s"])
    med = {k: statistics.median(v) for k, v in med.items()}
    print("median steps/s, and the ratio to granulab on one thread under the same load")
    for busy in args.busy:
        one = med.get((busy, "granulab", "1"))
        for (b, engine, setting), value in sorted(med.items()):
            if b == busy:
                ratio = f"{value / one:.3f}" if one else "n/a"
                print(f"  {busy} busy  {engine:<9} {setting:<5} {value:9.1f}  {ratio}")
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(dict(runs=runs, medians=[
            dict(busy=b, engine=e, setting=s, steps_per_s=v) for (b, e, s), v in sorted(med.items())]), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
