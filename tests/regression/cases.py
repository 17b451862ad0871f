"""The recorded runs: each case runs a short test on a sample made here and returns its outcome as
named float64 arrays (histories, and the final sphere, wall and membrane state in id order),
which tests/regression/reference.json holds as digests and as fingerprints.

The samples are built without dynamics (spheres, or clumps of particle B, on a jittered cubic
lattice, slightly overlapping, from a seeded NumPy generator), so that every machine starts the
cases from the same bits: a preparation ends when the unbalanced force crosses a threshold, which
a different CPU's round-off reaches a few steps earlier or later.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

STEPS = 400
R_MEAN = 0.0022  # [m]


def _materials():
    from granulab.engine.model import Material, MaterialTable

    return MaterialTable([Material(2e8, 0.3, 30.0, 2800.0, "grains"), Material(2e8, 0.3, 0.0, 0.0, "walls")])


def sphere_sample():
    """6 × 6 × 12 spheres of radius R_MEAN·(1 ± 0.2) on a jittered lattice between six walls (the
    largest neighbours and the walls overlapping them by about 0.4 % of a radius)."""
    from granulab.engine.simulation import Simulation, critical_time_step
    from granulab.engine.state import SphereState, WallState
    from tests.helpers import lattice_packing

    pos, radii, lo, hi = lattice_packing(6, 6, 12, radius=R_MEAN, spread=0.005, overlap=0.003, seed=1)
    materials = _materials()
    spheres = SphereState.create(pos, radii, materials, material_index=0)
    dt = 0.5 * critical_time_step(spheres, materials)
    return Simulation(spheres, WallState.box(lo, hi, material_index=1), materials, dt=dt, damping=0.03)


def clump_sample():
    """5 × 5 × 10 clumps of particle B, randomly turned, one per lattice cell, each reaching 5 % of
    its cell size into the neighbouring cells (where a neighbour turns towards it, they overlap)."""
    from granulab.engine.bodies import build_bodies, random_orientations
    from granulab.engine.simulation import Simulation, critical_time_step
    from granulab.engine.state import WallState
    from granulab.engine.templates import particle_b

    template = particle_b()
    rng = np.random.default_rng(3)
    counts = np.array([5, 5, 10])
    cell = 2 * R_MEAN * template.bounding_radius
    idx = np.stack(np.meshgrid(*(np.arange(c) for c in counts), indexing="ij"), -1).reshape(-1, 3)
    centres = (idx + 0.5) * cell + rng.uniform(-0.01, 0.01, idx.shape) * cell
    scales = np.full(len(idx), 1.05 * R_MEAN)
    materials = _materials()
    spheres, clumps = build_bodies(centres, random_orientations(rng, len(idx)), scales, [template],
                                   np.zeros(len(idx), dtype=np.int64), materials, 0)
    lo, hi = np.zeros(3), counts * cell
    dt = 0.5 * critical_time_step(spheres, materials)
    return Simulation(spheres, WallState.box(lo, hi, material_index=1), materials, dt=dt, damping=0.03,
                      clumps=clumps)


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


def boundary_case(boundary: str, make=sphere_sample) -> dict[str, np.ndarray]:
    """A triaxial test on ``boundary`` for STEPS steps on the sample ``make()``, a history row
    every 50 steps."""
    from granulab.config import TestSpec
    from granulab.lab.compression import attach_recorders, setup_test

    sim = make()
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
    from tests.helpers import run_and_resume

    spec = TestSpec.model_validate({"boundary": "membrane", "membrane": {"seating_steps": 200, "pressure": "follower"}})
    _, (again, resumed) = run_and_resume(sphere_sample(), spec, 205, 300, tmp / "check.h5")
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
    cases["clumps"] = boundary_case("rigid", clump_sample)
    cases["resume"] = resume_case(tmp)
    cases["demo"] = demo_case(tmp)
    return cases
