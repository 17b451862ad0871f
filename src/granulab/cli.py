"""Command line: ``granulab bench``, ``granulab prepare`` (more arrive with the laboratory layers).

Thin by design: parse, call the library, print. A SpecError becomes one readable line and exit
code 2; a SimulationError exit code 3.
"""

from __future__ import annotations

import argparse
import json
import sys

from . import __version__
from .errors import SimulationError, SpecError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="granulab",
        description="granulab: a virtual soil-mechanics laboratory (DEM triaxial and plane-strain tests).")
    parser.add_argument("--version", action="version", version=f"granulab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    bench = sub.add_parser("bench", help="time the engine on a packing file (the reference benchmark protocol)",
                           description="Load a packing ('# box ...' line, then 'x y z r' lines) between six "
                                       "frictionless walls, compress it along z at 50 %%/s with the lateral "
                                       "walls fixed, and report the throughput.")
    bench.add_argument("--packing", required=True, help="packing file (x y z r per line, '# box' first)")
    bench.add_argument("--steps", type=int, default=3000, help="steps to time (default 3000)")
    bench.add_argument("--threads", type=int, default=None, help="numba threads (default: all cores)")
    bench.add_argument("--skin", type=float, default=None, help="Verlet skin in m (default 0.1 × mean radius)")
    bench.add_argument("--json", action="store_true", help="print one JSON line instead of a table")

    prep = sub.add_parser("prepare", help="prepare a sample (cloud, internal compaction) and save it",
                          description="Grow a random cloud of particles (spheres or clumps) between six walls to the target stress "
                                      "(or down to a target porosity) as the spec file says, and write the "
                                      "sample file that any later test loads.")
    prep.add_argument("spec", help="TOML spec file with [material], [cloud], [compaction] tables")
    prep.add_argument("-o", "--output", default="sample.h5", help="sample file to write (default sample.h5)")
    prep.add_argument("--packing-out", default=None, metavar="FILE",
                      help="also write the spheres as an 'x y z r' packing file (loadable in Yade)")
    prep.add_argument("--threads", type=int, default=None, help="numba threads (default: all cores)")
    return parser


def _bench(args) -> int:
    from .bench import run_benchmark

    result = run_benchmark(args.packing, args.steps, args.threads, skin=args.skin)
    if args.json:
        print(json.dumps(result))
    else:
        width = max(len(k) for k in result)
        for key, value in result.items():
            print(f"{key:<{width}}  {value}")
    return 0


def _prepare(args) -> int:
    from .bench import set_threads
    from .config import load_preparation_spec
    from .io.samples import save_sample
    from .lab.preparation import prepare

    spec = load_preparation_spec(args.spec)
    if args.packing_out and spec.particles.shape != "A":
        from .errors import SpecError

        raise SpecError("--packing-out", args.packing_out, "particles.shape = 'A': the 'x y z r' format holds "
                                                            "spheres only, not clumps (the sample file has them)")
    set_threads(args.threads)
    tty = sys.stderr.isatty()

    def show(info):
        line = (f"step {info['step']:>8}  stress {info['stress'] / 1e3:8.1f} kPa  porosity {info['porosity']:.4f}  "
                f"unbalanced {info['unbalanced']:.3f}  {info['steps_per_s']:6.0f} steps/s")
        print(("\r" + line) if tty else line, end="" if tty else "\n", file=sys.stderr, flush=True)

    sim, meta = prepare(spec, progress=show)
    if tty:
        print(file=sys.stderr)
    save_sample(args.output, sim, meta)
    if args.packing_out:
        from .io.samples import export_packing

        export_packing(args.packing_out, sim)
        print(f"packing written to {args.packing_out}")
    bodies = f"{meta['bodies']} particles" + (f" ({meta['clumps']} clumps, {meta['spheres']} spheres)" if meta['clumps'] else "")
    print(f"sample: {bodies}, stress {meta['stress'] / 1e3:.1f} kPa, porosity {meta['porosity']:.4f}, "
          f"unbalanced force {meta['unbalanced_force']:.3f}, {meta['steps']} steps in {meta['seconds']:.1f} s")
    print(f"written to {args.output}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return {"bench": _bench, "prepare": _prepare}[args.command](args)
    except SpecError as exc:
        print(f"granulab: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"granulab: simulation stopped: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
