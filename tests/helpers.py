"""Shared test helpers: build small simulations from arrays, dense packings, brute-force references,
the small sample's spec, checkpoint and resume. Fixtures live in conftest.py."""

from __future__ import annotations

import math

import numpy as np

from granulab.engine.model import Material, MaterialTable
from granulab.engine.simulation import Simulation, critical_time_step
from granulab.engine.state import SphereState, WallState

DEFAULT = Material(young=1e8, poisson=0.3, friction_deg=30.0, density=2600.0, name="grains")


def make_sim(positions, radii, materials=None, material_index=0, box=None, wall_material=None,
             dt=None, dt_factor=0.2, damping=0.0, gravity=(0.0, 0.0, 0.0), skin=None, reorder=True,
             vel=None, angvel=None, contact="linear", walls: WallState | None = None) -> Simulation:
    """A Simulation of spheres (input order = ids) in the box (lo, hi) (default: a 10 m box), or
    between ``walls``, under the ``contact`` law.

    dt defaults to dt_factor × the law's critical step; vel/angvel (N, 3) are set by id.
    """
    materials = MaterialTable(list(materials) if materials is not None else [DEFAULT], contact)
    spheres = SphereState.create(positions, radii, materials, material_index)
    if box is None:
        box = ((-5.0, -5.0, -5.0), (5.0, 5.0, 5.0))
    if walls is None:
        walls = WallState.box(box[0], box[1], material_index=0 if wall_material is None else wall_material)
    if dt is None:
        dt = dt_factor * critical_time_step(spheres, materials)
    sim = Simulation(spheres, walls, materials, dt=dt, damping=damping, gravity=gravity, skin=skin,
                     reorder=reorder)
    if vel is not None:
        set_by_id(sim, "vel", vel)
    if angvel is not None:
        set_by_id(sim, "angvel", angvel)
    return sim


def set_by_id(sim: Simulation, name: str, values) -> None:
    """Set a per-sphere (N, 3) array given in id order."""
    values = np.asarray(values, dtype=np.float64)
    getattr(sim.spheres, name)[:] = values[sim.spheres.ids]


def lattice_packing(nx, ny, nz, radius=0.01, spread=0.05, overlap=0.002, seed=0):
    """Spheres on a jittered cubic lattice with random radii r·(1 ± spread); the largest neighbours
    overlap by about 2·``overlap``·r, smaller ones have gaps. Returns (positions, radii, lo, hi)
    with the walls overlapping the outer layer by up to ``overlap``·r."""
    rng = np.random.default_rng(seed)
    a = 2 * radius * (1 + spread - overlap)
    idx = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1).reshape(-1, 3)
    pos = (idx + 0.5) * a + rng.uniform(-0.01, 0.01, idx.shape) * radius
    radii = radius * (1 + rng.uniform(-spread, spread, idx.shape[0]))
    lo = np.full(3, 0.5 * a - radius * (1 + spread - overlap))
    hi = np.array([nx, ny, nz]) * a - lo
    return pos, radii, lo, hi


def yade_reference_packing(path) -> None:
    """Write the packing of the Yade comparison (tests/physics/test_yade_reference.py) to ``path``:
    6 × 6 × 8 spheres of radius 3 mm·(1 ± 0.05) on a jittered lattice, the largest neighbours and
    the walls overlapping by up to 4 % of a radius (about 320 contacts)."""
    from granulab.io.packing import write_packing

    pos, radii, lo, hi = lattice_packing(6, 6, 8, radius=0.003, spread=0.05, overlap=0.04, seed=7)
    write_packing(path, pos, radii, lo, hi)


def brute_force_pairs(pos, radii, cut=0.0, strict=True):
    """Set of (i, j), i < j, with |xi − xj| < ri + rj + cut (or <= when strict is False)."""
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    lim = radii[:, None] + radii[None, :] + cut
    hit = d < lim if strict else d <= lim
    i, j = np.nonzero(np.triu(hit, 1))
    return set(zip(i.tolist(), j.tolist()))


def list_pairs_by_id(sim: Simulation, active_only=False):
    """Pairs of sim.neighbors.pairs as a set of (id_i, id_j), id_i < id_j."""
    p, ids = sim.neighbors.pairs, sim.spheres.ids
    first = p.first_of_pair()
    second = p.neighbor.astype(np.int64)
    if active_only:
        on = p.active.astype(bool)
        first, second = first[on], second[on]
    a, b = ids[first], ids[second]
    return set(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist()))


def shear_by_id_pair(sim: Simulation):
    """{(id_i, id_j) with id_i < id_j: shear force oriented from id_i to id_j} of the active contacts."""
    p, ids = sim.neighbors.pairs, sim.spheres.ids
    first = p.first_of_pair()
    out = {}
    for k in np.flatnonzero(p.active):
        a, b = int(ids[first[k]]), int(ids[p.neighbor[k]])
        out[(min(a, b), max(a, b))] = p.shear[k].copy() * (1.0 if a < b else -1.0)
    return out


def sphere_mass(radius, density):
    return 4.0 / 3.0 * math.pi * radius ** 3 * density


# A small cylindrical sample (about 340 spheres in a cylinder 4 cm across and 7 cm high, 100 kPa),
# for the tests of cylinders.
CYLINDER_SAMPLE = {"cloud": {"cylinder": [0.04, 0.07], "r_mean": 0.0022, "r_rel_fuzz": 0.4, "porosity": 0.8,
                             "seed": 2},
                   "compaction": {"stress": 100e3, "friction_deg": 0.0}}

# A small sample (331 spheres in 3.5 × 3.5 × 7 cm, 200 kPa) for the tests of lateral boundaries.
SMALL_SAMPLE = {"material": {"young": 2e8, "poisson": 0.3, "density": 2800.0, "friction_deg": 30.0},
                "cloud": {"box": [0.035, 0.035, 0.07], "r_mean": 0.0022, "r_rel_fuzz": 0.4, "porosity": 0.8,
                          "seed": 1},
                "compaction": {"stress": 200e3, "friction_deg": 30.0}}



def prepared_sample_file(spec: dict, folder, name: str):
    """Prepare a sample from the preparation spec ``spec`` (a dict, as in a TOML file) and save it
    as folder/name; returns the file's path."""
    from granulab.config import preparation_spec
    from granulab.io.samples import save_sample
    from granulab.lab.preparation import prepare

    sim, meta = prepare(preparation_spec(spec))
    path = folder / name
    save_sample(path, sim, meta)
    return path


def load_sim(path) -> Simulation:
    """The simulation of a sample file."""
    from granulab.io.samples import load_sample

    return load_sample(path)[0]


def run_and_resume(sim, spec, before: int, after: int, checkpoint):
    """Set up the test ``spec`` on ``sim`` (rows every 100 steps), run ``before`` steps, write a
    checkpoint, run ``after`` more; then load the checkpoint, resume the test from the state a
    checkpoint stores and run the same ``after`` steps. Returns ((sim, test), (resumed sim, test))."""
    import json

    from granulab.io.samples import load_state, save_state
    from granulab.lab.compression import attach_recorders, checkpoint_state, resume_test, setup_test

    test = setup_test(sim, spec)
    attach_recorders(test, 100, 0.0025)
    sim.run(before)
    save_state(checkpoint, sim)
    state = json.loads(json.dumps(checkpoint_state(test)))  # as a checkpoint stores it
    sim.run(after)
    again, _ = load_state(checkpoint)
    resumed = resume_test(again, spec, state, 100, 0.0025)
    again.run(after)
    return (sim, test), (again, resumed)
