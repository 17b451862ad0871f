"""Command line: ``granulab run``, ``granulab sweep``, ``granulab calibrate``, ``granulab report``,
``granulab prepare``, ``granulab bench``.

Thin by design: parse, call the library, print. A SpecError becomes one readable line and exit
code 2; a SimulationError exit code 3; a campaign with failed runs exit code 4; an interrupted
run or campaign 130. The command line owns the signals: Ctrl-C and SIGTERM stop a run or a
campaign cleanly (the library leaves a caller's handlers alone unless asked). Output to a pipe
that closes (``| head``) is dropped from then on; the work goes on and writes its results.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import sys
import textwrap
from pathlib import Path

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
    bench.add_argument("--threads", default=None, help="numba threads: a count, or auto (the default: measured and picked while it runs)")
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
    prep.add_argument("--threads", default=None, help="numba threads: a count, or auto (the default: measured and picked while it runs)")

    run = sub.add_parser("run", help="run a compression test and write its results folder",
                         description="Prepare or load the sample, run the triaxial / plane-strain / true "
                                     "triaxial test of the spec file, and write the results folder (resolved "
                                     "spec, history.csv, results.h5, summary.json, plots/). Without a spec "
                                     "file: the built-in demo (a small triaxial test, under a minute).")
    run.add_argument("spec", nargs="?", default=None, help="TOML run spec ([sample], [test], [record], [output])")
    run.add_argument("-o", "--output", default=None, help="results folder (default: the spec's output.folder)")
    run.add_argument("--threads", default=None, help="numba threads: a count, or auto (the default: measured and picked while it runs)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--resume", default=None, metavar="DIR",
                     help="continue the interrupted run of results folder DIR from its checkpoint")

    sweep = sub.add_parser("sweep", help="run a campaign: a base spec with a grid or list of overrides",
                           description="Run every combination of the campaign's overrides of its base spec "
                                       "(samples prepared once each), in parallel, and write the campaign folder "
                                       "(runs/, samples/, table.csv, table.md, plots/). Finished runs are skipped "
                                       "when it is run again.")
    sweep.add_argument("campaign", help="TOML campaign file (base, grid and/or runs, folder, workers)")
    sweep.add_argument("--workers", type=int, default=None, help="runs at the same time (default: the file's)")
    sweep.add_argument("--scheduler", default=None, help="Dask scheduler address (default: local processes)")

    cal = sub.add_parser("calibrate", help="calibrate parameters against measured curves (optuna search of runs)",
                         description="Search the parameters of the calibration file's base run spec that "
                                     "reproduce its measured curves: batches of simulations proposed by optuna and "
                                     "run as campaigns, until the budget is spent or the fit no longer improves; "
                                     "writes trials.csv/md, summary.json, best.toml and plots/. Run it again to go "
                                     "on after an interruption (finished simulations are not redone).")
    cal.add_argument("calibration", help="TOML calibration file (base, [[parameters]], [[curves]], [budget], ...)")
    cal.add_argument("--synthetic", action="store_true",
                     help="write the curves' CSV files from granulab at [synthetic] parameters plus noise, and stop")
    cal.add_argument("--workers", type=int, default=None, help="simulations at the same time (default: the file's)")
    cal.add_argument("--scheduler", default=None, help="Dask scheduler address (default: local processes)")

    keys = sub.add_parser("keys", help="list every spec key with its default and unit",
                          description="Print the reference of the spec files: every key, its default and its "
                                      "meaning with the unit.")
    keys.add_argument("kind", nargs="?", choices=["run", "prepare", "campaign", "calibration"], default="run",
                      help="run spec (default), preparation spec, campaign file, or calibration file")

    rep = sub.add_parser("report", help="re-make the summary and plots of a results folder",
                         description="Recompute summary.json and plots/*.png from a results folder's history.")
    rep.add_argument("folder", help="results folder written by granulab run")
    rep.add_argument("--fields", action="store_true", help="also the particle-field pictures, vtk/ files and shear bands")
    return parser


def _print_summary(res) -> None:
    s = res.summary
    if s.get("stages"):  # a multi-stage test: a line per stage, and the critical state
        _print_stages(res)
        return

    def fmt(key, unit="", scale=1.0, digits=1):
        v = s.get(key)
        return "n/a" if v is None or v != v else f"{v * scale:.{digits}f}{unit}"

    if s.get("peak_reached", True):
        peak = f"peak friction angle {fmt('peak_friction_deg', '°')} at ε1 = {fmt('peak_strain', ' %', 100, 2)}"
    else:  # q still rises at the end: the last value is a lower bound, not a peak
        peak = (f"peak friction angle not reached: q still rises at ε1 = {fmt('peak_strain', ' %', 100, 2)} "
                f"(≥ {fmt('peak_friction_deg', '°')}; run further)")
    print(f"{peak}, E = {fmt('e_modulus', ' MPa', 1e-6)}, dilatancy angle {fmt('dilatancy_deg', '°')}")
    bound = "" if s.get("peak_reached", True) else " (from the lower bound of φp)"
    print(f"shear-band angles{bound}: Mohr–Coulomb {fmt('mohr_coulomb_deg', '°')}, Roscoe {fmt('roscoe_deg', '°')}, "
          f"Arthur {fmt('arthur_deg', '°')}")
    for b in s.get("shear_bands") or []:
        print(f"shear band: {b['inclination_deg']:.1f}° from the horizontal, {b['thickness_diameters']:.1f} grain "
              f"diameters thick (onset at ε1 = {100 * s['band_onset_strain']:.2f} %)")
    band = s.get("planar_band")
    if band:
        onset = s.get("planar_band_onset_strain")
        print(f"planar band in 3-D: dip {band['dip_deg']:.1f}° towards {band['dip_direction_deg']:.0f}°, "
              f"{band['thickness_diameters']:.1f} grain diameters thick"
              + (f" (onset at ε1 = {100 * onset:.2f} %)" if onset is not None else ""))
    if s.get("bulging") is not None:
        mode = f"; localisation: {s['localisation']}" if s.get("localisation") else ""
        print(f"cylinder: bulging {100 * s['bulging']:+.1f} % (mid-height radius over the ends'){mode}")
    print(f"{s.get('steps')} steps in {fmt('seconds', ' s')} ({fmt('steps_per_s', ' steps/s', 1, 0)}); "
          f"results in {res.folder}/")


def _print_stages(res) -> None:
    from .analysis.stages import CRITICAL_WINDOW, stage_line

    s = res.summary
    for stage in s["stages"]:
        print(stage_line(stage))
    cs = s.get("critical_state")
    if cs:
        print(f"end of stage {cs['stage']} ({cs['drainage']}): p' {cs['p'] / 1e3:.4g} kPa, q {cs['q'] / 1e3:.4g} kPa, "
              f"e {cs['void_ratio']:.4f}, M = {cs['stress_ratio']:.3f}, φ = {cs['friction_deg']:.1f}° "
              f"({'a critical state: steady' if cs['reached'] else 'not yet steady'} over its last "
              f"{100 * CRITICAL_WINDOW:g} % of axial strain)")
    print(f"{s.get('steps')} steps in {s.get('seconds', float('nan')):.1f} s; results in {res.folder}/")


def _run(args) -> int:
    from . import api
    from .engine.threads import use_threads

    use_threads(args.threads)
    progress = False if args.no_progress else None
    try:
        if args.resume is not None:
            if args.spec is not None:
                raise SpecError("--resume", args.resume, "a results folder alone (its spec is spec.resolved.toml)")
            res = api.resume(args.resume, progress=progress, handle_signals=True)
        else:
            spec = api.demo_spec() if args.spec is None else args.spec
            if args.spec is None:
                print("granulab demo: a dense sample of 3,000 spheres, then a triaxial test at 200 kPa to 10 % axial strain")
            res = api.run(spec, folder=args.output, progress=progress, handle_signals=True)
    except api.RunInterrupted:
        return 130  # the message (with the resume command where there is a checkpoint) is printed
    _print_summary(res)
    return 0


def _sweep(args) -> int:
    from .config import campaign_spec, load_toml
    from .lab.campaign import run_campaign

    path = Path(args.campaign)
    spec = campaign_spec(load_toml(path), where=str(path))
    updates = {k: v for k, v in (("workers", args.workers), ("scheduler", args.scheduler)) if v is not None}
    if updates:
        spec = campaign_spec({**spec.model_dump(), **updates}, where=str(path))
    runs = run_campaign(spec, path.parent, handle_signals=True)
    status = {r["name"]: str(r.get("summary", {}).get("status", "")) for r in runs}
    interrupted = [n for n, s in status.items() if s.startswith("interrupted")]
    failed = [n for n, s in status.items() if s != "finished" and n not in interrupted]
    print((Path(spec.folder) / "table.md").read_text())
    if failed:
        print(f"{len(failed)} run(s) failed: {', '.join(failed)} (see their error.txt)")
    if interrupted:
        again = ["granulab", "sweep", args.campaign] + [f"--{k}={v}" for k, v in updates.items()]
        print(f"interrupted: {len(interrupted)} run(s) not finished; go on with: {shlex.join(again)}")
        return 130
    return 0 if not failed else 4


def _calibrate(args) -> int:
    from .config import calibration_spec, load_toml
    from .lab.calibration import make_synthetic, run_calibration

    path = Path(args.calibration)
    spec = calibration_spec(load_toml(path), where=str(path))
    updates = {k: v for k, v in (("workers", args.workers), ("scheduler", args.scheduler)) if v is not None}
    if updates:
        spec = calibration_spec({**spec.model_dump(exclude_none=True), **updates}, where=str(path))
    if args.synthetic:
        make_synthetic(spec, path.parent, handle_signals=True)
        return 0
    s = run_calibration(spec, path.parent, handle_signals=True)
    print(f"{s['trials']} trials ({s['simulations']} simulations) in {s['seconds']:.0f} s; {s['stop_reason']}")
    for key, p in s["parameters"].items():
        if "best" not in p:
            continue
        true = f" (true {p['true']:.4g}: {'inside' if p['true_in_credible'] else 'outside'})" if "true" in p else ""
        print(f"  {key} = {p['best']:.4g}, credible range [{p['credible'][0]:.4g}, {p['credible'][1]:.4g}]{true}"
              + (f"; {p['warning']}" if "warning" in p else ""))
    if s["best_misfit"] is not None:
        print(f"best misfit {s['best_misfit']:.4g} (trial {s['best_trial']}; {s['good_trials']} good sets); "
              f"results in {s['folder']}/ (trials.md, best.toml, plots/)")
    else:
        print(f"no simulation finished; see {s['folder']}/trials.md")
    if s["status"] == "interrupted":
        again = ["granulab", "calibrate", args.calibration] + [f"--{k}={v}" for k, v in updates.items()]
        print(f"interrupted; go on with: {shlex.join(again)}")
        return 130
    return 0 if s["best_misfit"] is not None else 4


def _keys(args) -> int:
    from .config import CalibrationSpec, CampaignSpec, PreparationSpec, RunSpec, spec_reference

    model = {"run": RunSpec, "prepare": PreparationSpec, "campaign": CampaignSpec,
             "calibration": CalibrationSpec}[args.kind]
    rows = spec_reference(model)
    # each key with its default on a line, its description wrapped below it (100 columns when piped)
    text_width = max(shutil.get_terminal_size((100, 24)).columns - 4, 40)
    try:
        for key, default, text, _ in rows:
            print(f"[{key}]" if default == "(table)" else f"{key} = {default}")
            for line in textwrap.wrap(text, text_width):
                print("    " + line)
    except BrokenPipeError:  # piped into head: fine
        pass
    return 0


def _report(args) -> int:
    from . import api

    from .progress import showing_progress

    with showing_progress(sys.stderr is not None and sys.stderr.isatty()):
        res = api.report(args.folder, fields=args.fields)
    _print_summary(res)
    return 0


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


def _output_folder(option: str, path: str) -> None:
    """Create the folder of an output file (SpecError on ``option`` where it cannot be)."""
    from pathlib import Path

    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from .errors import SpecError

        raise SpecError(option, path, f"a file in a folder granulab can create ({exc.strerror})") from None


def _prepare(args) -> int:
    from .engine.threads import use_threads
    from .config import load_preparation_spec
    from .io.samples import save_sample
    from .lab.density import SampleDensity
    from .lab.preparation import prepare, time_in_all

    spec = load_preparation_spec(args.spec)
    if args.packing_out and spec.particles.shape != "A":
        from .errors import SpecError

        raise SpecError("--packing-out", args.packing_out, "particles.shape = 'A': the 'x y z r' format holds "
                                                            "spheres only, not clumps (the sample file has them)")
    _output_folder("-o", args.output)  # before the preparation, which may take long
    if args.packing_out:
        _output_folder("--packing-out", args.packing_out)
    use_threads(args.threads)
    tty = sys.stderr is not None and sys.stderr.isatty()

    def show(info):
        stage = "" if info.get("stage", "compaction") == "compaction" else f"[{info['stage']}] "
        line = (stage + f"step {info['step']:>8}  stress {info['stress'] / 1e3:8.1f} kPa  porosity {info['porosity']:.4f}  "
                f"unbalanced {info['unbalanced']:.3f}  {info['steps_per_s']:6.0f} steps/s")
        print(("\r" + line) if tty else line, end="" if tty else "\n", file=sys.stderr, flush=True)

    if spec.cloud.grading is not None:
        print(f"cloud: {spec.cloud.body_count():,} particles to place", file=sys.stderr)
    sim, meta = prepare(spec, progress=show)
    if tty:
        print(file=sys.stderr)
    save_sample(args.output, sim, meta)  # (atomically: a Ctrl-C leaves no half-written file)
    if args.packing_out:
        from .io.samples import export_packing

        export_packing(args.packing_out, sim)
        print(f"packing written to {args.packing_out}")
    bodies = f"{meta['bodies']} particles" + (f" ({meta['clumps']} clumps, {meta['spheres']} spheres)" if meta['clumps'] else "")
    print(f"sample: {bodies}, stress {meta['stress'] / 1e3:.1f} kPa, porosity {meta['porosity']:.4f}, "
          f"unbalanced force {meta['unbalanced_force']:.3f}, {meta['steps']} steps in {meta['seconds']:.1f} s"
          + time_in_all(meta))
    print(SampleDensity.from_meta(meta).summary())
    print(f"written to {args.output}")
    if "grading" in meta:
        _print_grading(meta["grading"], Path(args.output))
    return 0


def _print_grading(report: dict, sample: Path) -> None:
    """The target and achieved d10 … Cc of a prepared sample, and its grading plot."""
    from .io.plots import plot_grading

    print(f"grading by mass    {'d10':>9} {'d30':>9} {'d50':>9} {'d60':>9} {'Cu':>6} {'Cc':>6}")
    for key in ("target", "sample"):
        c = report[key]
        sizes = " ".join(f"{1e3 * c[d]:6.3f} mm" for d in ("d10", "d30", "d50", "d60"))
        print(f"  {key:<16} {sizes} {c['cu']:6.2f} {c['cc']:6.2f}")
    if report["cut_mass_fraction"]:
        print(f"  fines cut: {100 * report['cut_mass_fraction']:.2f} % of the mass")
    if report["growth"] != 1.0:
        print(f"  (the target is the curve × {report['growth']:.4f}: the particles grew that much in the compaction)")
    path = plot_grading(report, sample.with_suffix(".grading.png"))
    print(f"grading plot: {path}")


def _interrupted_note(args) -> str:
    """What is true after a Ctrl-C that reached the command line (the library's own stops
    print their message and end in RunInterrupted instead)."""
    if args.command == "prepare":
        return f"nothing was written (the sample file {args.output} was not written)"
    if args.command == "run":
        return "the run had not started its steps or was writing its results: run it again"
    if args.command == "sweep":
        return f"run the campaign again to go on: granulab sweep {shlex.quote(args.campaign)}"
    if args.command == "calibrate":
        return f"run the calibration again to go on: granulab calibrate {shlex.quote(args.calibration)}"
    return "nothing was written"


class _PipeSafe:
    """A text stream whose reader may go away (``granulab run SPEC | head -1``): from the first
    broken pipe on, what is written goes to the null device instead of raising in the middle of
    the work (and at exit)."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._drop()
            return len(text)

    def flush(self):
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._drop()

    def _drop(self):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, self._stream.fileno())  # the buffered rest is flushed there too
        os.close(null)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _guard_streams() -> tuple:
    """Make stdout and stderr safe for the run (a closed one is the null device, a broken pipe
    drops the output); returns the previous streams."""
    previous = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = (_PipeSafe(s) if s is not None else open(os.devnull, "w") for s in previous)
    return previous


def main(argv: list[str] | None = None) -> int:
    previous = _guard_streams()
    try:
        code = _main(argv)
        sys.stdout.flush()
        return code
    except BrokenPipeError:  # one that got past the guard: leave quietly
        return 141
    finally:
        sys.stdout, sys.stderr = previous


def _main(argv: list[str] | None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return {"bench": _bench, "prepare": _prepare, "run": _run, "report": _report,
                "sweep": _sweep, "keys": _keys, "calibrate": _calibrate}[args.command](args)
    except SpecError as exc:
        print(f"granulab: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"granulab: simulation stopped: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print(f"granulab: interrupted; {_interrupted_note(args)}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
