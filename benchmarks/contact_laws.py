"""Cost per step of each contact law on one packing, back to back (the benchmark protocol).

Run from the repository root::

    python benchmarks/contact_laws.py ../shared/reference/packing_8300.txt --steps 1000 --repeats 5 --threads 1
    python benchmarks/contact_laws.py PACKING --threads 2 --clock wall

Every law runs the benchmark protocol (granulab.bench.protocol_simulation: the packing between six
frictionless walls, the z walls closing in at 0.05 m/s each, damping 0.03) with the same time step,
0.5 × the P-wave step of E = 200 MPa, so that each does the same number of steps on the same
sample. The laws:

- linear: Yade's FrictPhys (E = 200 MPa, ks/kn = 0.3);
- hertz_mindlin: Yade's MindlinPhys (E = 200 MPa, ν = 0.3);
- linear+rolling, hertz_mindlin+rolling: the same with rolling and twisting resistance
  (αr = 2, ηr = 0.1, αt = 2, ηt = 0.05; the moments of most contacts are computed every step).

Each run is set up fresh, run --warmup steps (compilation and the first list builds), then timed
for --steps steps. The runs are interleaved (each repeat runs every law once) so that machine
noise hits them alike. Prints per law the median steps/s, the cost per step relative to the linear
law (median time per step / linear's) and, for the rolling laws, relative to their normal law;
per repeat the lowest and highest ratio, and best/best: the law's fastest run against the
reference's fastest (other jobs on the machine only ever slow a run down). --clock cpu times the process's CPU time (1 thread on a
shared machine: the time the process waited for a core does not count).
"""
import argparse
import json
import statistics
import time

from granulab.bench import protocol_simulation
from granulab.engine.model import RollingResistance
from granulab.engine.threads import use_threads

ROLLING = RollingResistance(rolling_stiffness=2.0, rolling_friction=0.1)
LAWS = {
    "linear": dict(contact="linear"),
    "hertz_mindlin": dict(contact="hertz_mindlin"),
    "linear+rolling": dict(contact="linear", rolling=ROLLING),
    "hertz_mindlin+rolling": dict(contact="hertz_mindlin", rolling=ROLLING),
}
NORMAL_LAW = {"linear+rolling": "linear", "hertz_mindlin+rolling": "hertz_mindlin"}


def one_run(packing: str, law: str, steps: int, warmup: int, clock) -> dict:
    sim = protocol_simulation(packing, **LAWS[law])
    sim.run(warmup)
    builds = sim.neighbors.builds
    t0 = clock()
    sim.run(steps)
    seconds = clock() - t0
    pairs, walls = sim.contact_count()
    return dict(seconds=seconds, steps_per_s=steps / seconds, rebuilds=sim.neighbors.builds - builds,
                contacts=pairs + walls, dt=sim.dt)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("packing")
    parser.add_argument("--laws", nargs="+", default=list(LAWS), choices=list(LAWS))
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", default="1", help="numba threads: a number or 'auto'")
    parser.add_argument("--clock", choices=["wall", "cpu"], default="cpu")
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON line")
    args = parser.parse_args(argv)
    use_threads(args.threads if args.threads == "auto" else int(args.threads))
    clock = time.process_time if args.clock == "cpu" else time.perf_counter

    runs = {law: [] for law in args.laws}
    for _ in range(args.repeats):
        for law in args.laws:
            runs[law].append(one_run(args.packing, law, args.steps, args.warmup, clock))
    seconds = {law: statistics.median(r["seconds"] for r in rs) for law, rs in runs.items()}
    report = {"packing": args.packing, "steps": args.steps, "repeats": args.repeats, "threads": args.threads,
              "clock": args.clock, "dt": runs[args.laws[0]][0]["dt"], "laws": {}}
    for law, rs in runs.items():
        row = {"steps_per_s": round(statistics.median(r["steps_per_s"] for r in rs), 1),
               "contacts": rs[-1]["contacts"], "rebuilds": [r["rebuilds"] for r in rs]}
        for name, other in (("vs_linear", "linear"), ("vs_normal_law", NORMAL_LAW.get(law))):
            if other in runs and other != law:
                per_repeat = [r["seconds"] / o["seconds"] for r, o in zip(rs, runs[other])]
                best = min(r["seconds"] for r in rs) / min(o["seconds"] for o in runs[other])
                row[name] = {"median": round(seconds[law] / seconds[other], 3),
                             "range": [round(min(per_repeat), 3), round(max(per_repeat), 3)],
                             "best_over_best": round(best, 3)}
        report["laws"][law] = row
    if args.json:
        print(json.dumps(report))
        return
    print(f"{args.packing}: {args.steps} steps × {args.repeats} repeats, {args.threads} thread(s), "
          f"{args.clock} clock, dt = {report['dt']:.4g} s")
    print(f"{'law':<24}{'steps/s':>10}{'contacts':>10}  {'cost / linear (range; best/best)':<36}  "
          f"cost / its normal law (range; best/best)")
    for law, row in report["laws"].items():
        def ratio(key):
            r = row.get(key)
            return (f"{r['median']:.3f} ({r['range'][0]:.3f}–{r['range'][1]:.3f}; best {r['best_over_best']:.3f})"
                    if r else "-")
        print(f"{law:<24}{row['steps_per_s']:>10.1f}{row['contacts']:>10}  {ratio('vs_linear'):<36}  "
              f"{ratio('vs_normal_law')}")


if __name__ == "__main__":
    main()
