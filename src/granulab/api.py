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
from pathlib import Path

from .analysis.macro import summarize
from .analysis.pipeline import analyse_fields
from .config import load_toml
from .errors import RunInterrupted
from .io import results as rio
from .io.results import Results
from .lab.run import UNITS, free_folder, resume_run, start_run

__all__ = ["run", "resume", "report", "demo_spec", "Results", "RunInterrupted", "analyse_fields", "free_folder",
           "UNITS"]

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
    "output": {"folder": "results/demo"},
}


def run(spec, folder: str | Path | None = None, progress: bool | None = None, log=print,
        handle_signals: bool = False, stop_when=None) -> Results:
    """Run the compression test of ``spec`` (a path, a dict or a RunSpec); see the module doc.

    folder overrides ``output.folder``; progress overrides ``output.progress`` (shown only on a
    terminal by default); log(str) receives the one-line messages. The run writes a checkpoint
    at the spec's interval. A run that fails keeps its history and summary (with the error) in
    the folder and re-raises.

    Stopping it (see :func:`granulab.lab.run.drive`): the caller's signal handlers are left as they are unless
    ``handle_signals``; then SIGINT / SIGTERM stop the run at the end of its current piece of
    steps with a checkpoint (a second one stops it at once) and it raises :class:`RunInterrupted`
    (the command line does this). Without it, a KeyboardInterrupt (the caller's Ctrl-C) stops
    the run too: history and summary are written, and a checkpoint where the interrupt came
    between two pieces of steps (in the middle of one, the last checkpoint is kept), then the
    KeyboardInterrupt is raised again. ``stop_when()``, checked after every piece, returning
    True stops the run as a signal does and raises RunInterrupted. The message logged and the
    exception say how to resume (:func:`resume`).
    """
    return start_run(spec, folder, progress, log, handle_signals, stop_when)


def resume(folder: str | Path, progress: bool | None = None, log=print, handle_signals: bool = False,
           stop_when=None) -> Results:
    """Continue the run of a results folder from its checkpoint; the history it ends with is bit
    for bit the one an uninterrupted run gives. Stopping it: as :func:`run`."""
    return resume_run(folder, progress, log, handle_signals, stop_when)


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


def demo_spec() -> dict:
    """A copy of the built-in demo spec."""
    return copy.deepcopy(DEMO)
