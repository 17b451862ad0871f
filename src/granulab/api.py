"""The Python API: run a compression test from a spec and get its results.

    import granulab
    res = granulab.run("examples/demo_triaxial.toml")     # or a dict, or a RunSpec
    res.summary["peak_friction_deg"], res.history["q"]    # dict of numpy arrays
    res.plot()                                            # re-make the PNG plots

``run`` does what ``granulab run`` does: prepare or load the sample, run the test, write the
results folder (granulab.io.results) and return a :class:`Results`.
"""

from __future__ import annotations

import copy
import math
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .analysis.macro import macro_results
from .config import RunSpec, load_run_spec, load_toml, run_spec, spec_as_toml_dict
from .errors import SimulationError, SpecError
from .io import results as rio
from .lab.compression import HISTORY_COLUMNS, run_test, setup_test

UNITS = {name: unit for name, unit, _ in HISTORY_COLUMNS}
BAND_MARGIN = 2.5          # grain diameters along the walls left out of the band search
BAND_MIN_THICKNESS = 2.0   # grain diameters: a thinner peak in a measured field is not a band
POROSITY_CELL = 4.0        # grain diameters: the default side of a local porosity cell
POROSITY_VOXEL = 0.2       # grain diameters: the voxel side of the local porosity (cell error < 0.01)

# The built-in demo: 3,000 spheres compacted to 200 kPa without friction (dense), then a triaxial
# test with frictionless platens to 10 % axial strain. Under a minute on 2 cores.
DEMO = {
    "sample": {"prepare": {
        "material": {"young": 2e8, "poisson": 0.3, "density": 2800.0, "friction_deg": 30.0},
        "particles": {"shape": "A"},
        "cloud": {"box": [0.07, 0.07, 0.14], "r_mean": 0.0022, "r_rel_fuzz": 0.4, "count": 3000, "seed": 1},
        "compaction": {"stress": 200e3, "friction_deg": 0.0, "unbalanced_max": 0.03, "damping": 0.03},
    }},
    "test": {"type": "triaxial", "confining_stress": 200e3, "strain_rate": 0.5, "platen_friction": "frictionless",
             "max_axial_strain": 0.10},
    "record": {"every_steps": 1000, "every_strain": 0.0025},
    "output": {"folder": "granulab-demo"},
}


@dataclass
class Results:
    """A finished (or stopped) run: its folder, history (dict of numpy arrays) and summary."""

    folder: Path
    history: dict[str, np.ndarray]
    summary: dict

    @classmethod
    def load(cls, folder: str | Path) -> "Results":
        folder = Path(folder)
        return cls(folder, rio.read_history(folder), rio.read_summary(folder))

    def plot(self, folder: str | Path | None = None) -> list[Path]:
        """Write the standard plots (default: the results folder's plots/); returns their paths."""
        from .io.plots import plot_history

        target = Path(folder) if folder is not None else self.folder / "plots"
        return plot_history(self.history, self.summary, target, title=self.summary.get("test_type", ""))


def _resolve(spec) -> RunSpec:
    if isinstance(spec, RunSpec):
        return spec
    if isinstance(spec, dict):
        return run_spec(spec)
    return load_run_spec(spec)


def free_folder(folder: Path) -> Path:
    """``folder`` if it does not hold results yet, else the first free ``folder-2``, ``folder-3``...
    (a new run never overwrites an earlier one)."""
    if not (folder / "history.csv").exists() and not (folder / "spec.resolved.toml").exists():
        return folder
    k = 2
    while True:
        candidate = folder.with_name(f"{folder.name}-{k}")
        if not candidate.exists():
            return candidate
        k += 1


def summarize(history: dict[str, np.ndarray], facts: dict) -> dict:
    """Derived results of the history, then the run's facts (a fact never overrides a result
    recomputed from the history, so an old summary can be passed as the facts)."""
    derived = macro_results(history["axial_strain"], history["volumetric_strain"], history["stress_axial"],
                            history["sigma3"]) if len(history["step"]) else {}
    return {**derived, **{k: v for k, v in facts.items() if k not in derived}}


class _Progress:
    """A tqdm bar over the axial strain, with q, φmob and steps/s."""

    def __init__(self, enabled: bool, max_strain: float):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=round(100 * max_strain, 2), unit="% ε1", file=sys.stderr, mininterval=0.5,
                            bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} % strain [{elapsed}<{remaining}{postfix}]")

    def __call__(self, info: dict) -> None:
        if self.bar is None:
            return
        self.bar.n = round(min(100 * info["axial_strain"], self.bar.total), 2)
        rate = info["steps"] / info["seconds"] if info["seconds"] > 0 else math.nan
        self.bar.set_postfix_str(f"q {info['q'] / 1e3:.1f} kPa, φmob {info['friction']:.1f}°, {rate:.0f} steps/s",
                                 refresh=False)
        self.bar.refresh()

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _load_or_prepare(spec: RunSpec, log) -> tuple:
    from .io.samples import load_sample, sample_from_packing
    from .lab.compaction import box_porosity
    from .lab.preparation import prepare

    if spec.sample.packing is not None:
        sim, meta = sample_from_packing(spec.sample.packing, spec.sample.material)
        meta["porosity"] = box_porosity(sim)
        log(f"packing {spec.sample.packing}: {sim.spheres.count} spheres, porosity {meta['porosity']:.4f}")
    elif spec.sample.file is not None:
        sim, meta = load_sample(spec.sample.file)
        log(f"sample {spec.sample.file}: {meta.get('bodies', sim.spheres.count)} particles, porosity "
            f"{meta.get('porosity', math.nan):.4f}")
    else:
        log("preparing the sample ...")
        sim, meta = prepare(spec.sample.prepare)
        log(f"sample prepared: {meta['bodies']} particles, porosity {meta['porosity']:.4f}, {meta['steps']} steps "
            f"in {meta['seconds']:.1f} s")
    return sim, meta


def run(spec, folder: str | Path | None = None, progress: bool | None = None, log=print) -> Results:
    """Run the compression test of ``spec`` (a path, a dict or a RunSpec); see the module doc.

    folder overrides ``output.folder``; progress overrides ``output.progress`` (shown only on a
    terminal by default); log(str) receives the one-line messages. The run writes a checkpoint
    at the spec's interval and on Ctrl-C / SIGTERM (then it stops, keeps its history and says how
    to resume: :func:`resume`). A run that fails keeps its history and summary (with the error)
    in the folder and re-raises.
    """
    from .lab.compression import attach_recorders, attach_snapshots

    spec = _resolve(spec)
    out = free_folder(Path(folder) if folder is not None else Path(spec.output.folder))
    out.mkdir(parents=True, exist_ok=True)
    rio.write_spec(out, spec_as_toml_dict(spec))
    t_start = time.perf_counter()
    sim, meta = _load_or_prepare(spec, log)
    test = setup_test(sim, spec.test)
    facts = dict(granulab_version=__version__, test_type=spec.test.type, status="running",
                 particles=sim.body_count(), spheres=sim.spheres.count, clumps=sim.clumps.count,
                 seed=meta.get("seed"), sample_porosity=meta.get("porosity"), dt=sim.dt, dt_critical=sim.dt_critical,
                 density_scaling=spec.test.density_scaling, platen_speed=test.platen_speed,
                 threads=_threads(), initial_size=test.size0.tolist(), warnings=list(test.warnings),
                 preparation_seconds=time.perf_counter() - t_start)
    for warning in test.warnings:
        log(f"warning: {warning}")
    attach_recorders(test, spec.record.every_steps, spec.record.every_strain)
    if spec.record.snapshots:
        attach_snapshots(test, out / "snapshots.h5", spec.record.snapshot_every_strain)
    return _drive(spec, out, test, facts, progress, log)


def resume(folder: str | Path, progress: bool | None = None, log=print) -> Results:
    """Continue the run of a results folder from its checkpoint; the history it ends with is bit
    for bit the one an uninterrupted run gives."""
    from .io.samples import load_state
    from .lab.compression import attach_snapshots, resume_test

    folder = Path(folder)
    checkpoint = folder / "checkpoint.h5"
    summary = folder / "summary.json"
    if summary.is_file() and rio.read_summary(folder).get("status") == "finished":
        raise SpecError("--resume", str(folder), "a run that has not finished (this one has: see its summary.json)")
    if not checkpoint.is_file():
        raise SpecError("--resume", str(folder), "a results folder with a checkpoint.h5 (written by granulab run)")
    spec = run_spec(load_toml(folder / "spec.resolved.toml"), where=str(folder / "spec.resolved.toml"))
    sim, meta = load_state(checkpoint)
    test = resume_test(sim, spec.test, meta["test"], spec.record.every_steps, spec.record.every_strain)
    if spec.record.snapshots:
        attach_snapshots(test, folder / "snapshots.h5", spec.record.snapshot_every_strain,
                         resume_step=sim.step - test.step0, next_due=meta["test"]["updaters"]["snapshots"])
    log(f"resuming {folder} at step {sim.step - test.step0} (axial strain {100 * test.axial_strain():.2f} %)")
    facts = dict(meta["facts"], threads=_threads(), resumed_at_step=sim.step - test.step0)
    return _drive(spec, folder, test, facts, progress, log)


class _StopRequest:
    """SIGINT / SIGTERM set a flag (the run stops at the end of its current piece of steps and
    writes a checkpoint) instead of raising in the middle of a step."""

    def __init__(self):
        self.signal = None
        self.previous = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self.previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread (e.g. a Dask worker): leave the signals alone
                pass
        return self

    def _handle(self, signum, frame):
        if self.signal is not None:  # a second Ctrl-C: stop at once
            raise KeyboardInterrupt
        self.signal = signal.Signals(signum).name

    def __exit__(self, *exc):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        return False


def _drive(spec: RunSpec, out: Path, test, facts: dict, progress, log) -> Results:
    """Run ``test`` to its end with checkpoints, then write history, summary and plots."""
    from .io.samples import save_state
    from .lab.compression import steps_per_strain, test_state

    sim = test.sim
    enabled = (spec.output.progress and sys.stderr.isatty()) if progress is None else bool(progress)
    show = _Progress(enabled, spec.test.max_axial_strain)
    every_steps, every_minutes = spec.output.checkpoint_every_steps, spec.output.checkpoint_every_minutes
    last = dict(step=sim.step, time=time.perf_counter())
    resume_command = f"granulab run --resume {out}"

    def checkpoint():
        save_state(out / "checkpoint.h5", sim, meta=dict(test=test_state(test), facts=facts))
        rio.write_history(out, test.history_arrays(), UNITS)
        last.update(step=sim.step, time=time.perf_counter())

    def between(_test) -> bool:
        due = (every_steps is not None and sim.step - last["step"] >= every_steps) or \
              (every_minutes is not None and time.perf_counter() - last["time"] >= 60 * every_minutes)
        if stop.signal is not None or due:
            checkpoint()
        return stop.signal is not None

    chunk = min(spec.record.every_steps, steps_per_strain(test, spec.record.every_strain))
    if every_steps is not None:
        chunk = min(chunk, every_steps)
    t0 = time.perf_counter()
    step_start = sim.step
    reason, error = None, None
    with _StopRequest() as stop:
        try:
            reason = run_test(test, chunk, progress=show, between=between)
        except (SimulationError, KeyboardInterrupt) as exc:
            error = exc
        finally:
            show.close()
    seconds = time.perf_counter() - t0
    history = test.history_arrays()
    steps = int(history["step"][-1]) if len(history["step"]) else 0
    if error is not None:
        status = f"stopped: {type(error).__name__}: {error}"
    elif reason == "interrupted":
        status = f"interrupted by {stop.signal}; resume with: {resume_command}"
    else:
        status = "finished"
    facts = dict(facts, status=status, stop_reason=reason, steps=steps, seconds=seconds,
                 steps_per_s=(sim.step - step_start) / seconds if seconds > 0 else None,
                 final_axial_strain=float(history["axial_strain"][-1]) if len(history["step"]) else None)
    summary = summarize(history, facts)
    rio.write_history(out, history, UNITS)
    finished = error is None and reason != "interrupted"
    if spec.record.snapshots and finished:
        t_out = time.perf_counter()
        summary.update(analyse_fields(out, vtk=spec.output.vtk, pictures=spec.output.field_pictures,
                                      slab_thickness=spec.output.slab_thickness, bands=spec.output.bands,
                                      animation=spec.output.animation, porosity_cells=spec.output.porosity_cells))
        summary["field_output_seconds"] = time.perf_counter() - t_out
    rio.write_summary(out, summary)
    rio.write_results_h5(out, history, UNITS, summary, spec_as_toml_dict(spec))
    res = Results(out, history, summary)
    if finished:
        (out / "checkpoint.h5").unlink(missing_ok=True)  # nothing to resume
    if spec.output.plots and len(history["step"]) >= 2:
        res.plot()
    if error is not None:
        log(f"the run stopped; what was recorded is in {out}")
        raise error
    if reason == "interrupted":
        log(f"interrupted by {stop.signal}: history and checkpoint are in {out}; resume with: {resume_command}")
        raise RunInterrupted(resume_command)
    return res


class RunInterrupted(Exception):
    """A run stopped by Ctrl-C or SIGTERM after writing its checkpoint; str() is the resume command."""


def analyse_fields(folder: str | Path, vtk: bool = True, pictures: bool = False,
                   slab_thickness: float | None = None, bands: bool = True, animation: str = "gif",
                   porosity_cells=None, timings: dict | None = None) -> dict:
    """Particle fields of a results folder from its snapshots.h5: the local porosity maps
    (fields.h5), the vtk/ files, the shear bands (analysis.shearband on the incremental shear
    strain of the central x–z slab at every snapshot, less BAND_MARGIN along the walls and the
    platens; a band counts when found in two snapshots in a row: shearband.confirmed, and the
    onset is shearband.onset_index) and, with ``pictures``, plots/fields/ (with
    an ``animation``: "gif", "mp4" or "none"). Only what is written is computed: with none of
    vtk, pictures and bands, nothing. ``porosity_cells`` (nx, ny, nz) of the porosity grid
    (default: cells of about POROSITY_CELL grain diameters); ``timings`` gets the seconds of each
    part. Returns the results for summary.json."""
    from .analysis.fields import default_cells, particle_fields, porosity_maps, sample_box, slab_mask
    from .analysis.shearband import confirmed, find_bands, onset_index
    from .io.snapshots import FIELD_KEYS, mean_grain_diameter, read_snapshots, write_fields

    clock = {} if timings is None else timings
    t = time.perf_counter()

    def lap(name):
        nonlocal t
        now = time.perf_counter()
        clock[name] = clock.get(name, 0.0) + now - t
        t = now

    folder = Path(folder)
    snaps = read_snapshots(folder / "snapshots.h5", keys=FIELD_KEYS)
    diameter = mean_grain_diameter(snaps[0])
    lo, hi = sample_box(snaps[0])  # (walls moved away from the sample, as with a membrane, do not count)
    thickness = slab_thickness if slab_thickness is not None else min(hi[1] - lo[1], 6 * diameter)
    out = dict(slab_thickness=thickness, mean_grain_diameter=diameter)
    lap("read")
    if not (vtk or pictures or bands):
        return out
    fields = particle_fields(snaps)
    lap("strain and fields")
    cells = tuple(int(c) for c in porosity_cells) if porosity_cells is not None else \
        default_cells(hi - lo, diameter, POROSITY_CELL)
    voxel = POROSITY_VOXEL * diameter
    porosity = porosity_maps(snaps, cells, voxel)
    write_fields(folder / "fields.h5", snaps, porosity, cells, voxel)
    out.update(porosity_cells=list(cells))
    lap("porosity")
    found = []  # the bands of each snapshot
    for k, (snap, f) in enumerate(zip(snaps, fields)):
        if k == 0 or not bands:
            found.append([])
            continue
        # the slab, less a boundary layer of BAND_MARGIN grain diameters along its sides, where
        # the tessellation's hull tetrahedra give large spurious strains
        pos = snap["sphere_pos"]
        box_lo, box_hi = sample_box(snap)
        margin = BAND_MARGIN * diameter
        m = slab_mask(snap, thickness) & (pos[:, 0] > box_lo[0] + margin) & (pos[:, 0] < box_hi[0] - margin) & \
            (pos[:, 2] > box_lo[2] + margin) & (pos[:, 2] < box_hi[2] - margin)
        found.append(find_bands(pos[m, 0], pos[m, 2], f["shear_strain_increment"][m], diameter,
                                min_thickness=BAND_MIN_THICKNESS))
    # a band counts when it persists over two snapshots in a row (analysis.shearband.confirmed)
    found = confirmed(found)
    k_onset = onset_index(found)
    onset = float(snaps[k_onset]["axial_strain"]) if k_onset is not None else None
    last = next((b for b in reversed(found) if b), [])
    lap("bands")
    if vtk:
        from .io.vtk import write_series

        write_series(folder / "vtk", snaps, fields, porosity)
        lap("vtk")
    if pictures:
        from .io.field_plots import plot_fields

        plot_fields(snaps, fields, found, folder / "plots" / "fields", thickness, porosity=porosity,
                    animation=animation)
        lap("pictures")
    if bands:
        out.update(shear_bands=[b.as_dict() for b in last], band_onset_strain=onset)
    return out


def report(folder: str | Path, fields: bool = False) -> Results:
    """Re-make the summary and plots of a results folder from its history; with ``fields`` also
    the particle-field pictures (plots/fields/), vtk/ files and shear bands from its snapshots."""
    folder = Path(folder)
    res = Results.load(folder)
    res.summary = summarize(res.history, res.summary)
    if fields:
        output = _output_spec(folder)
        res.summary.update(analyse_fields(folder, vtk=True, pictures=True,
                                          slab_thickness=res.summary.get("slab_thickness"),
                                          animation=output.animation, porosity_cells=output.porosity_cells))
    rio.write_summary(folder, res.summary)
    res.plot()
    return res


def _output_spec(folder: Path):
    """The [output] table of a results folder's spec.resolved.toml (the defaults where it has none
    or where it does not validate, e.g. one written by an older version)."""
    from .config import OutputSpec

    try:
        data = load_toml(folder / "spec.resolved.toml").get("output", {})
        return OutputSpec.model_validate(data)
    except Exception:
        return OutputSpec()


def _threads() -> int:
    try:
        import numba

        return int(numba.get_num_threads())
    except Exception:  # pragma: no cover
        return int(os.environ.get("NUMBA_NUM_THREADS", "1"))


def demo_spec() -> dict:
    """A copy of the built-in demo spec."""
    return copy.deepcopy(DEMO)
