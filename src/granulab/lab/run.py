"""The run driver: a test spec to a results folder, with checkpoints, clean stops and resume.

``start_run`` prepares or loads the sample, sets the test up, runs it (``drive``: checkpoints at the
spec's interval, a stop request honoured between pieces of steps, every write that fails turned
into one clear error) and writes history, summary, field output and plots into a folder no other
run writes into. ``resume_run`` continues the run of a folder from its checkpoint, after checking
that the checkpoint belongs to that folder. ``granulab.api`` is the front door to both.
"""

from __future__ import annotations

import math
import os
import shlex
import sys
import time
from pathlib import Path

from .. import __version__
from ..analysis.macro import summarize
from ..analysis.pipeline import analyse_fields
from ..config import RunSpec, load_run_spec, load_toml, run_spec, spec_as_toml_dict
from ..engine.threads import POLICY as THREADS, thread_report
from ..errors import RunInterrupted, SimulationError, SpecError
from ..io import results as rio
from ..io.results import Results
from ..progress import PhaseBar, engine_compiled, phase, showing_progress
from .compression import HISTORY_COLUMNS, SNAPSHOT_WRITER, operation_states, run_test, setup_test
from .stopping import StopRequest, between_pieces, interrupted_status, trim_history

UNITS = {name: unit for name, unit, _ in HISTORY_COLUMNS}


def resolve_spec(spec) -> RunSpec:
    if isinstance(spec, RunSpec):
        return spec
    if isinstance(spec, dict):
        return run_spec(spec)
    return load_run_spec(spec)


def free_folder(folder: Path) -> Path:
    """``folder`` if it does not hold results yet, else the first free ``folder-2``, ``folder-3``...
    (a new run never overwrites an earlier one), claimed: the folder exists and holds an empty
    spec.resolved.toml, created exclusively, so that runs started at the same time with the same
    folder get one folder each. A folder that cannot be created or written is a SpecError."""
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        if _claim(folder, existing=True):
            return folder
        k = 2
        while not _claim(folder.with_name(f"{folder.name}-{k}"), existing=False):
            k += 1
        return folder.with_name(f"{folder.name}-{k}")
    except OSError as exc:
        raise SpecError("output.folder", str(folder), f"a results folder this run can create and write "
                                                      f"({rio.describe(exc)}); choose another with -o") from None


def release_folder(folder: Path, created: bool) -> None:
    """Give back a folder claimed by free_folder that the run wrote nothing into but its spec
    (its bad input was found before the test began): the spec goes, and the folder too when
    this run ``created`` it, so the next run takes the same name."""
    try:
        if {p.name for p in folder.iterdir()} <= {"spec.resolved.toml"}:
            (folder / "spec.resolved.toml").unlink(missing_ok=True)
            if created:
                folder.rmdir()
    except OSError:  # (what cannot be removed stays; the error being raised matters more)
        pass


def _claim(folder: Path, existing: bool) -> bool:
    """Whether this call claimed ``folder`` (see free_folder); ``existing``: a folder that exists
    already may be claimed when it holds no results."""
    try:
        folder.mkdir()
    except FileExistsError:
        if not existing or not folder.is_dir() or (folder / "history.csv").exists():
            return False
    try:
        os.close(os.open(folder / "spec.resolved.toml", os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
    except FileExistsError:  # another run has it (or had it)
        return False
    return True


class RunProgress:
    """The test's bar: axial strain out of the test's maximum, with q, φmob and steps/s."""

    def __init__(self, max_strain: float):
        self.bar = PhaseBar("", round(100 * max_strain, 2), "% ε1",  # shown where showing_progress says
                            bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} % strain [{elapsed}<{remaining}{postfix}]")

    def __call__(self, info: dict) -> None:
        rate = info["steps"] / info["seconds"] if info["seconds"] > 0 else math.nan
        if info.get("stage"):  # a multi-stage test: which stage runs
            self.bar.set_description(f"stage {info['stage']}")
        self.bar.update(round(100 * info["axial_strain"], 2),
                        f"q {info['q'] / 1e3:.1f} kPa, φmob {info['friction']:.1f}°, {rate:.0f} steps/s")

    def close(self):
        self.bar.close()


# the preparation's stages as its bar names them (lab.preparation's progress "stage")
PREPARATION_STAGES = {"compaction": "preparing", "e_min": "measuring e_min (frictionless)",
                      "refd": "preparing (lowering the friction)"}


def load_or_prepare(spec: RunSpec, log) -> tuple:
    from ..io.samples import load_sample, sample_from_packing
    from .compaction import box_porosity
    from .density import SampleDensity
    from .preparation import prepare, time_in_all

    if spec.sample.packing is not None:
        sim, meta = sample_from_packing(spec.sample.packing, spec.sample.material)
        meta["porosity"] = box_porosity(sim)
        log(f"packing {spec.sample.packing}: {sim.spheres.count} spheres, porosity {meta['porosity']:.4f}")
    elif spec.sample.file is not None:
        sim, meta = load_sample(spec.sample.file)
        log(f"sample {spec.sample.file}: {meta.get('bodies', sim.spheres.count)} particles, porosity "
            f"{meta.get('porosity', math.nan):.4f}")
    else:
        prep = spec.sample.prepare
        log(f"preparing the sample: {prep.cloud.body_count():,} particles compacted to {prep.compaction.stress / 1e3:g} kPa"
            + ("" if engine_compiled() else " (this machine's first run compiles the engine first: a minute or two)"))
        with phase("preparing", total=round(prep.compaction.stress / 1e3, 1), unit="kPa") as bar:
            def show(info):
                bar.set_description(PREPARATION_STAGES.get(info.get("stage"), "preparing"))
                bar.update(round(info["stress"] / 1e3, 1), porosity=f"{info['porosity']:.4f}",
                           unbalanced=f"{info['unbalanced']:.3f}", steps_per_s=f"{info['steps_per_s']:.0f}")

            sim, meta = prepare(prep, progress=show)
        log(f"sample prepared: {meta['bodies']} particles, porosity {meta['porosity']:.4f}, {meta['steps']} steps "
            f"in {meta['seconds']:.1f} s{time_in_all(meta)}; {SampleDensity.from_meta(meta).summary()}")
    return sim, meta


def start_run(spec, folder: str | Path | None = None, progress: bool | None = None, log=print,
              handle_signals: bool = False, stop_when=None) -> Results:
    """The run of :func:`granulab.api.run`, whose docstring says what each argument does and how
    a run stops: load or prepare the sample, claim the folder, set the test up, then ``drive``."""
    spec = resolve_spec(spec)
    with showing_progress(progress_enabled(spec, progress)):
        return _start_run(spec, folder, log, handle_signals, stop_when)


def specimen_facts(sim, size0) -> dict:
    """The specimen's shape at the start of the test: {"shape": "box", "width", "depth", "height"}
    or {"shape": "cylinder", "diameter", "height"} [m]."""
    if sim.walls.cylinder is not None:  # (size0 across the axis is √π·R: the square of the same area)
        return dict(shape="cylinder", diameter=float(2 * size0[0] / math.sqrt(math.pi)), height=float(size0[2]))
    return dict(shape="box", width=float(size0[0]), depth=float(size0[1]), height=float(size0[2]))


def progress_enabled(spec: RunSpec, progress: bool | None) -> bool:
    """Whether a run shows its bars: ``progress`` where given, else output.progress on a terminal."""
    tty = sys.stderr is not None and sys.stderr.isatty()
    return (spec.output.progress and tty) if progress is None else bool(progress)


def _start_run(spec: RunSpec, folder, log, handle_signals, stop_when) -> Results:
    from .compression import attach_recorders, attach_snapshots

    requested = Path(folder) if folder is not None else Path(spec.output.folder)
    existed = requested.is_dir()
    out = free_folder(requested)  # (created and claimed)
    rio.write_spec(out, spec_as_toml_dict(spec))
    t_start = time.perf_counter()
    try:
        sim, meta = load_or_prepare(spec, log)
        test = setup_test(sim, spec.test)
    except SpecError:  # bad input found before the test: the folder claimed for it is given back
        release_folder(out, created=out != requested or not existed)
        raise
    except KeyboardInterrupt:
        message = f"interrupted before the test started: no results were written to {out} (only its spec)"
        log(message)
        if handle_signals:
            raise RunInterrupted(message) from None
        raise
    fingerprint = rio.write_fingerprint(out, sim)  # what a resume checks the checkpoint against
    facts = dict(granulab_version=__version__, test_type=spec.test.type, status="running",
                 particles=sim.body_count(), spheres=sim.spheres.count, clumps=sim.clumps.count,
                 seed=meta.get("seed"), sample_porosity=meta.get("porosity"), dt=sim.dt, dt_critical=sim.dt_critical,
                 density_scaling=spec.test.density_scaling, platen_speed=test.platen_speed,
                 initial_size=test.size0.tolist(), specimen=specimen_facts(sim, test.size0), warnings=list(test.warnings),
                 preparation_seconds=time.perf_counter() - t_start)
    for warning in test.warnings:
        log(f"warning: {warning}")
    attach_recorders(test, spec.record.every_steps, spec.record.every_strain)
    if spec.record.snapshots:
        attach_snapshots(test, out / "snapshots.h5", spec.record.snapshot_every_strain)
    return drive(spec, out, test, facts, fingerprint, log, handle_signals, stop_when)


def resume_run(folder: str | Path, progress: bool | None = None, log=print, handle_signals: bool = False,
               stop_when=None) -> Results:
    """Continue the run of a results folder from its checkpoint; the history it ends with is bit
    for bit the one an uninterrupted run gives. Stopping it: as :func:`granulab.api.run`."""
    from ..io.samples import load_state
    from .compression import attach_snapshots, resume_test

    folder = Path(folder)
    checkpoint = folder / "checkpoint.h5"
    summary = folder / "summary.json"
    if summary.is_file() and rio.read_summary(folder).get("status") == "finished":
        raise SpecError("--resume", str(folder), "a run that has not finished (this one has: see its summary.json)")
    if not checkpoint.is_file():
        raise SpecError("--resume", str(folder), "a results folder with a checkpoint.h5 (written by granulab run)")
    spec = run_spec(load_toml(folder / "spec.resolved.toml"), where=str(folder / "spec.resolved.toml"))
    try:
        sim, meta = load_state(checkpoint)
    except SpecError as exc:
        raise SpecError("--resume", str(folder), f"a folder with an intact checkpoint.h5 (here "
                                                 f"{getattr(exc, 'what', exc.allowed)}); run the test again: "
                                                 f"granulab run {folder / 'spec.resolved.toml'}") from None
    fingerprint = _check_checkpoint(folder, sim, meta, spec.record.snapshots)
    test = resume_test(sim, spec.test, meta["test"], spec.record.every_steps, spec.record.every_strain)
    if spec.record.snapshots:
        attach_snapshots(test, folder / "snapshots.h5", spec.record.snapshot_every_strain,
                         resume_step=sim.step - test.step0, next_due=operation_states(meta["test"])[SNAPSHOT_WRITER])
    log(f"resuming {folder} at step {sim.step - test.step0} (axial strain {100 * test.axial_strain():.2f} %)")
    facts = dict(meta["facts"], resumed_at_step=sim.step - test.step0)
    with showing_progress(progress_enabled(spec, progress)):
        return drive(spec, folder, test, facts, fingerprint, log, handle_signals, stop_when)


def _check_checkpoint(folder: Path, sim, meta: dict, snapshots: bool) -> dict | None:
    """SpecError on --resume unless the checkpoint of ``folder`` (its ``sim`` and ``meta``) was
    written by the run of this folder: the same fingerprint (hash of spec.resolved.toml and of the
    sample the test started from) in fingerprint.json and in the checkpoint, and snapshots.h5 of
    the same spheres. Returns the folder's fingerprint (None: a folder of an older version)."""
    def refuse(why: str):
        raise SpecError("--resume", str(folder), f"a folder whose checkpoint.h5 was written by its own run, and {why}; "
                                                 f"do not copy checkpoints between folders: resume each run in its "
                                                 f"own folder, or run the test again")

    if not isinstance(meta.get("test"), dict) or not isinstance(meta.get("facts"), dict):
        refuse("this checkpoint.h5 is not a checkpoint of a test (a sample file?)")
    saved, here, spec_sha256 = meta.get("fingerprint"), rio.read_fingerprint(folder), rio.spec_digest(folder)
    if here is not None and here.get("spec_sha256") != spec_sha256:
        refuse(f"its spec.resolved.toml was changed after the run started ({rio.FINGERPRINT} holds another hash)")
    if saved is None and here is not None:
        refuse("this checkpoint has no fingerprint (written for another folder or by an older granulab)")
    if saved is not None:
        if saved.get("spec_sha256") != spec_sha256:
            refuse("this checkpoint was written by a run of another spec (its fingerprint differs from the hash "
                   "of spec.resolved.toml)")
        if here is not None and saved.get("sample_sha256") != here.get("sample_sha256"):
            refuse(f"this checkpoint was written by a run of another sample (its fingerprint differs from "
                   f"{rio.FINGERPRINT})")
    if sim.spheres.count != meta["facts"].get("spheres", sim.spheres.count):
        refuse(f"this checkpoint holds {sim.spheres.count} spheres, its run {meta['facts']['spheres']}")
    counts = _snapshot_sphere_counts(folder / "snapshots.h5") if snapshots else set()
    if counts - {sim.spheres.count}:
        refuse(f"snapshots.h5 holds snapshots of {', '.join(map(str, sorted(counts)))} spheres, the checkpoint "
               f"{sim.spheres.count}")
    return here


def _snapshot_sphere_counts(path: Path) -> set:
    """The sphere counts of the snapshots of ``path`` (empty when there is no such file)."""
    import h5py

    if not path.is_file():
        return set()
    try:
        with h5py.File(path, "r") as f:
            return {int(g["sphere_pos"].shape[0]) for g in f.values() if isinstance(g, h5py.Group) and "sphere_pos" in g}
    except (OSError, KeyError) as exc:
        raise SpecError("--resume", str(path.parent), f"a folder with a readable snapshots.h5 ({exc})") from None


class Checkpoints:
    """The checkpoints of a running test: checkpoint.h5 (the whole state, with the test's own state,
    ``facts`` and the folder's ``fingerprint``) and history.csv written together, every
    output.checkpoint_every_steps steps or checkpoint_every_minutes minutes (either, when set).
    A write that fails (full disk, folder no longer writable) stops the run with a
    SimulationError that says what is kept; what is on disk stays consistent: the last
    checkpoint and the history written with it."""

    def __init__(self, spec: RunSpec, out: Path, test, facts: dict, fingerprint: dict | None, resume_command: str):
        self.out, self.test, self.facts, self.fingerprint = out, test, facts, fingerprint
        self.resume_command = resume_command
        self.every_steps = spec.output.checkpoint_every_steps
        self.every_minutes = spec.output.checkpoint_every_minutes
        self.step, self.time = test.sim.step, time.perf_counter()  # of the last checkpoint (or the start)

    def due(self) -> bool:
        sim = self.test.sim
        return (self.every_steps is not None and sim.step - self.step >= self.every_steps) or \
            (self.every_minutes is not None and time.perf_counter() - self.time >= 60 * self.every_minutes)

    def kept_steps(self) -> int:
        """Steps of the test up to the last checkpoint."""
        return self.step - self.test.step0

    def save(self) -> None:
        from ..io.samples import save_state
        from .compression import checkpoint_state

        test, out, sim = self.test, self.out, self.test.sim
        done = sim.step - test.step0
        try:
            save_state(out / "checkpoint.h5", sim, meta=dict(test=checkpoint_state(test), facts=self.facts,
                                                             fingerprint=self.fingerprint))
        except OSError as exc:  # the checkpoint kept, if any, is the one of self.step
            kept = self.kept_steps() if (out / "checkpoint.h5").is_file() else None
            raise SimulationError(_write_failed(rio.describe(exc), "checkpoint.h5", out, done, kept,
                                                self.resume_command)) from None
        try:
            rio.write_history(out, test.history_arrays(), UNITS)
        except rio.WriteError as exc:
            raise SimulationError(_write_failed(exc.reason, exc.name, out, done, done, self.resume_command)) from None
        self.step, self.time = sim.step, time.perf_counter()


def _run_pieces(test, chunk: int, show, checkpoints: Checkpoints, stop: StopRequest):
    """Run the test in pieces of ``chunk`` steps, a checkpoint between two when one is due or a stop
    is requested; returns (stop reason, error, the KeyboardInterrupt, whether it came mid-step)."""
    from .compression import check_stability

    def between(_test) -> bool:
        stopping = stop.requested()
        if stopping or checkpoints.due():
            checkpoints.save()
        return stopping

    reason, error, interrupt, mid_step = None, None, None, False
    try:
        reason = run_test(test, chunk, progress=show, between=between)
    except SimulationError as exc:
        error = exc
    except KeyboardInterrupt as exc:
        reason, interrupt = "interrupted", exc
        mid_step = not between_pieces(exc.__traceback__, (check_stability, type(show).__call__, between))
        if mid_step:  # that state cannot be saved: the last checkpoint stays
            trim_history(test.history)
        else:
            try:
                checkpoints.save()
            except SimulationError as exc:  # (a failed write): history and summary are still written
                error = exc
    finally:
        show.close()
    return reason, error, interrupt, mid_step


def _write_outputs(spec: RunSpec, out: Path, history: dict, facts: dict, error, log, interrupted: bool):
    """history.csv, the field output (a run that finished and wrote its history, with snapshots),
    summary.json, results.h5 and the plots, each written even when an earlier one failed; returns
    (Results, the first error)."""
    summary = summarize(history, facts)
    error = _keep_writing(error, log, rio.write_history, out, history, UNITS)
    finished = error is None and not interrupted
    if spec.record.snapshots and finished:
        t_out = time.perf_counter()
        try:
            summary.update(analyse_fields(out, vtk=spec.output.vtk, pictures=spec.output.field_pictures,
                                          slab_thickness=spec.output.slab_thickness, bands=spec.output.bands,
                                          animation=spec.output.animation, porosity_cells=spec.output.porosity_cells))
        except Exception as exc:  # noqa: BLE001 (whatever failed, the summary, results and plots are still written)
            failed = SimulationError(f"the field output failed ({type(exc).__name__}: {exc}); the history, summary "
                                     f"and plots are written, and `granulab report {out} --fields` retries it")
            summary["field_output_error"] = str(failed)
            error = failed if error is None else error
            if error is not failed:
                log(f"also: {failed}")
        summary["field_output_seconds"] = time.perf_counter() - t_out
    error = _keep_writing(error, log, rio.write_summary, out, summary)
    error = _keep_writing(error, log, rio.write_results_h5, out, history, UNITS, summary, spec_as_toml_dict(spec))
    res = Results(out, history, summary)
    if finished:
        (out / "checkpoint.h5").unlink(missing_ok=True)  # nothing to resume
    if spec.output.plots and len(history["step"]) >= 2:
        error = _keep_writing(error, log, res.plot)
    return res, error


def drive(spec: RunSpec, out: Path, test, facts: dict, fingerprint: dict | None, log,
          handle_signals: bool = False, stop_when=None) -> Results:
    """Run ``test`` to its end with checkpoints, then write history, summary and plots (its bar
    shows where the caller's showing_progress says).
    ``fingerprint``: the folder's (io.results.write_fingerprint), stored in every checkpoint.

    A stop (a signal with ``handle_signals``, ``stop_when``, a KeyboardInterrupt) writes the
    history, the summary (status "interrupted ...") and a checkpoint of the state at the end of
    the last piece of steps; a KeyboardInterrupt in the middle of a step keeps the last
    checkpoint instead, since that state is half-way through a step."""
    from .compression import steps_per_strain

    sim = test.sim
    show = RunProgress(spec.test.max_axial_strain)
    THREADS.tuner_for_run().reset_counts()  # the summary counts this run's steps per thread count
    resume_command = f"granulab run --resume {shlex.quote(str(out))}"
    checkpoints = Checkpoints(spec, out, test, facts, fingerprint, resume_command)
    chunk = min(spec.record.every_steps, steps_per_strain(test, spec.record.every_strain))
    if checkpoints.every_steps is not None:
        chunk = min(chunk, checkpoints.every_steps)
    t0 = time.perf_counter()
    step_start = sim.step
    # the results are written under the request too: a signal then lets them be completed
    with StopRequest(handle_signals, stop_when) as stop:
        reason, error, interrupt, mid_step = _run_pieces(test, chunk, show, checkpoints, stop)
        seconds = time.perf_counter() - t0
        history = test.history_arrays()
        steps = int(history["step"][-1]) if len(history["step"]) else 0
        if error is not None:
            status = f"stopped: {type(error).__name__}: {error}"
        elif reason == "interrupted":
            who = stop.signal if interrupt is None else \
                "KeyboardInterrupt" if stop.signal is None else f"a second {stop.signal}"
            resumable = not mid_step or (out / "checkpoint.h5").is_file()
            kept = checkpoints.kept_steps() if mid_step else None
            status, message = interrupted_status(who, out, kept, resume_command if resumable else None)
        else:
            status = "finished"
        if test.control is not None:  # a multi-stage test: how each stage ended (analysis.stages)
            facts["stages"] = test.control.stages_so_far(reason if error is None else status)
        facts = dict(facts, **thread_report(), status=status, stop_reason=reason, steps=steps, seconds=seconds,
                     steps_per_s=(sim.step - step_start) / seconds if seconds > 0 else None,
                     final_axial_strain=float(history["axial_strain"][-1]) if len(history["step"]) else None)
        res, error = _write_outputs(spec, out, history, facts, error, log, interrupted=reason == "interrupted")
        if error is not None:
            log(f"the run stopped; what was recorded is in {out}")
            raise error
        if reason == "interrupted":
            log(message)
            if interrupt is not None and not handle_signals:
                raise interrupt  # the caller's own Ctrl-C: its handling goes on
            raise RunInterrupted(message, resume_command if resumable else None)
        if stop.signal is not None:
            log(f"{stop.signal} came while the results were written: the run had finished, they are complete")
        return res


def _write_failed(reason: str, name: str, out: Path, step: int, kept: int | None, resume_command: str) -> str:
    """The message of a run stopped by a failed write of ``name`` at ``step``; ``kept``: the step
    of the checkpoint left in the folder (None: none)."""
    then = f"the last checkpoint (step {kept}) is kept; free space (or make the folder writable) and resume " \
           f"with: {resume_command}" if kept is not None else \
        "no checkpoint was written yet; free space (or make the folder writable) and run it again"
    return f"{reason} writing {name} in {out} at step {step}; {then}"


def _keep_writing(error, log, write, *args):
    """Call ``write(*args)``, one of the writes of a run's results. A write that fails (a full
    disk, a folder no longer writable) becomes the run's error when it has none, else it is logged
    and the run's own error stays; either way the other results are still written."""
    try:
        write(*args)
    except (rio.WriteError, OSError) as exc:
        failed = exc if isinstance(exc, rio.WriteError) else \
            SimulationError(f"{rio.describe(exc)} writing {exc.filename or 'the plots'}")
        if error is None:
            return failed
        log(f"also: {failed}")
    return error
