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
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .analysis.macro import macro_results
from .config import RunSpec, load_run_spec, run_spec, spec_as_toml_dict
from .errors import SimulationError
from .io import results as rio
from .lab.compression import HISTORY_COLUMNS, run_test, setup_test

UNITS = {name: unit for name, unit, _ in HISTORY_COLUMNS}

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
    """Derived results of the history plus the run's facts."""
    derived = macro_results(history["axial_strain"], history["volumetric_strain"], history["stress_axial"],
                            history["sigma3"]) if len(history["step"]) else {}
    return {**derived, **facts}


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


def run(spec, folder: str | Path | None = None, progress: bool | None = None, log=print) -> Results:
    """Run the compression test of ``spec`` (a path, a dict or a RunSpec); see the module doc.

    folder overrides ``output.folder``; progress overrides ``output.progress`` (shown only on a
    terminal by default); log(str) receives the one-line messages. A run that fails keeps its
    history and summary (with the error) in the folder and re-raises.
    """
    from .io.samples import load_sample, sample_from_packing
    from .lab.preparation import prepare

    spec = _resolve(spec)
    out = free_folder(Path(folder) if folder is not None else Path(spec.output.folder))
    out.mkdir(parents=True, exist_ok=True)
    spec_dict = spec_as_toml_dict(spec)
    rio.write_spec(out, spec_dict)
    t_start = time.perf_counter()
    if spec.sample.packing is not None:
        sim, meta = sample_from_packing(spec.sample.packing, spec.sample.material)
        from .lab.compaction import box_porosity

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
    test = setup_test(sim, spec.test)
    facts = dict(granulab_version=__version__, test_type=spec.test.type, status="running",
                 particles=sim.body_count(), spheres=sim.spheres.count, clumps=sim.clumps.count,
                 seed=meta.get("seed"), sample_porosity=meta.get("porosity"), dt=sim.dt, dt_critical=sim.dt_critical,
                 density_scaling=spec.test.density_scaling, platen_speed=test.platen_speed,
                 threads=_threads(), initial_size=test.size0.tolist())
    enabled = (spec.output.progress and sys.stderr.isatty()) if progress is None else bool(progress)
    show = _Progress(enabled, spec.test.max_axial_strain)
    t0 = time.perf_counter()
    reason, error = None, None
    try:
        reason = run_test(test, spec.record.every_steps, spec.record.every_strain, progress=show)
    except (SimulationError, KeyboardInterrupt) as exc:
        error = exc
    finally:
        show.close()
    seconds = time.perf_counter() - t0
    history = test.history_arrays()
    steps = int(history["step"][-1]) if len(history["step"]) else 0
    facts.update(status="finished" if error is None else f"stopped: {type(error).__name__}: {error}",
                 stop_reason=reason, steps=steps, seconds=seconds, steps_per_s=steps / seconds if seconds > 0 else None,
                 total_seconds=time.perf_counter() - t_start, final_axial_strain=float(history["axial_strain"][-1]))
    summary = summarize(history, facts)
    rio.write_history(out, history, UNITS)
    rio.write_summary(out, summary)
    rio.write_results_h5(out, history, UNITS, summary, spec_dict)
    res = Results(out, history, summary)
    if spec.output.plots:
        res.plot()
    if error is not None:
        log(f"the run stopped; what was recorded is in {out}")
        raise error
    return res


def report(folder: str | Path) -> Results:
    """Re-make the summary and plots of a results folder from its history."""
    folder = Path(folder)
    res = Results.load(folder)
    facts = {k: v for k, v in res.summary.items() if k not in macro_results([0, 1, 2], [0, 0, 0], [1, 1, 1], [1, 1, 1])}
    res.summary = summarize(res.history, facts)
    rio.write_summary(folder, res.summary)
    res.plot()
    return res


def _threads() -> int:
    try:
        import numba

        return int(numba.get_num_threads())
    except Exception:  # pragma: no cover
        return int(os.environ.get("NUMBA_NUM_THREADS", "1"))


def demo_spec() -> dict:
    """A copy of the built-in demo spec."""
    return copy.deepcopy(DEMO)
