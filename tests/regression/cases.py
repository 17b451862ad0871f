"""The recorded runs: each case runs a short test from a stored sample file and returns its
outcome as named float64 arrays (histories, and the final sphere, wall and membrane state in id
order), which tests/regression/reference.json holds as digests and as fingerprints.

The samples (tests/data/regression_*.h5) are stored rather than prepared so that every machine
starts from the same bits: a preparation ends when the unbalanced force crosses a threshold,
which a different CPU's round-off reaches a few steps earlier or later.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent.parent / "data"
SPHERES = DATA / "regression_spheres.h5"  # 331 spheres compacted to 200 kPa (tests.helpers.SMALL_SAMPLE)
CLUMPS = DATA / "regression_clumps.h5"    # 209 clumps of particle B (418 spheres) compacted to 200 kPa
STEPS = 400


def _outcome(sim, history: dict) -> dict[str, np.ndarray]:
    out = {f"history/{k}": np.asarray(v, dtype=np.float64) for k, v in history.items()}
    s = sim.spheres
    for name in ("pos", "vel", "angvel", "force"):
        out[f"spheres/{name}"] = s.by_id(name)
    out["walls/pos"] = sim.walls.pos.copy()
    out["walls/force"] = sim.walls.force.copy()
    if sim.membrane.node_count:
        out["membrane/node_pos"] = sim.membrane.node_pos.copy()
    if sim.clumps.count:
        out["clumps/pos"] = sim.clumps.pos.copy()
    return out


def boundary_case(boundary: str, sample: Path = SPHERES) -> dict[str, np.ndarray]:
    """A triaxial test on ``boundary`` for STEPS steps, a history row every 50 steps."""
    from granulab.config import TestSpec
    from granulab.io.samples import load_sample
    from granulab.lab.compression import attach_recorders, setup_test

    sim = load_sample(sample)[0]
    spec = {"boundary": boundary}
    if boundary in ("membrane", "sleeve"):
        spec["membrane"] = {"seating_steps": 300, "pressure": "fixed" if boundary == "membrane" else "follower"}
    test = setup_test(sim, TestSpec.model_validate(spec))
    attach_recorders(test, 50, 0.0025)
    sim.run(STEPS)
    return _outcome(sim, test.history)


def resume_case(tmp: Path) -> dict[str, np.ndarray]:
    """A membrane test checkpointed at step 205 and resumed for 300 steps: the resumed run's outcome."""
    from granulab.config import TestSpec
    from granulab.io.samples import load_sample
    from tests.helpers import run_and_resume

    spec = TestSpec.model_validate({"boundary": "membrane", "membrane": {"seating_steps": 200, "pressure": "follower"}})
    _, (again, resumed) = run_and_resume(load_sample(SPHERES)[0], spec, 205, 300, tmp / "check.h5")
    return _outcome(again, resumed.history)


def demo_case(tmp: Path) -> dict[str, np.ndarray]:
    """The built-in demo, made small (500 spheres, 0.3 % strain), end to end through granulab.run:
    its history file and the numbers of its summary."""
    from granulab.api import demo_spec, run

    spec = copy.deepcopy(demo_spec())
    spec["sample"]["prepare"]["cloud"]["count"] = 500
    spec["test"]["max_axial_strain"] = 0.003
    spec["record"]["every_steps"] = 100
    spec["output"] = {"folder": str(tmp / "demo"), "plots": False, "vtk": False, "progress": False}
    res = run(spec, log=lambda _msg: None)
    out = {f"history/{k}": np.asarray(v, dtype=np.float64) for k, v in res.history.items()}
    keep = sorted(k for k, v in res.summary.items() if isinstance(v, (int, float)) and not isinstance(v, bool)
                  and np.isfinite(v) and not k.startswith(("wall_time", "steps_per", "thread")) and "seconds" not in k)
    out["summary"] = np.array([float(res.summary[k]) for k in keep])
    return out


def all_cases(tmp: Path) -> dict[str, dict[str, np.ndarray]]:
    cases = {b: boundary_case(b) for b in ("rigid", "membrane", "sleeve", "equivalent_force")}
    cases["clumps"] = boundary_case("rigid", CLUMPS)
    cases["resume"] = resume_case(tmp)
    cases["demo"] = demo_case(tmp)
    return cases
