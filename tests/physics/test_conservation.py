"""Conserved quantities without damping: energy (frictionless) and linear momentum (no walls)."""

import numpy as np
import pytest

from tests.helpers import lattice_packing, make_sim
from granulab.engine.model import Material

FRICTIONLESS = Material(young=1e8, poisson=0.3, friction_deg=0.0, density=2600.0)
FRICTIONAL = Material(young=1e8, poisson=0.3, friction_deg=30.0, density=2600.0)


def energy_history(dt_factor, duration_cr=400.0):
    """Total energy of a gas-like dense packing between frictionless walls, every step.

    Velocities live at half steps: after step k the springs hold x(k−1) and the velocities are
    v(k−1/2), so the energy at x(k−1) is E_el(k) + (E_kin(k−1) + E_kin(k))/2, which the leapfrog
    scheme keeps to O(dt²). Returns (relative energy error per step, contacts seen).
    """
    pos, radii, lo, hi = lattice_packing(6, 6, 5, radius=0.01, spread=0.002, overlap=0.001, seed=3)
    rng = np.random.default_rng(7)
    vel = rng.normal(0.0, 0.1, pos.shape)
    # a small skin so that the run crosses neighbour-list rebuilds
    sim = make_sim(pos, radii, materials=[FRICTIONLESS], box=(lo, hi), dt_factor=dt_factor, vel=vel, skin=2e-5)
    kin, el, contacts, builds = [sim.kinetic_energy()], [np.nan], [], [sim.neighbors.builds]

    def record(s):
        kin.append(s.kinetic_energy())
        el.append(s.elastic_energy())
        contacts.append(sum(s.contact_count()))
        builds.append(s.neighbors.builds)

    sim.add_updater(record, every=1)
    sim.run(int(round(duration_cr / dt_factor)))
    kin, el, builds = np.array(kin), np.array(el), np.array(builds)
    total = el[1:] + 0.5 * (kin[:-1] + kin[1:])
    # skip the first value (it mixes in the initial velocity); samples right after a neighbour-list
    # rebuild count like any other (the rebuild carries the contact forces)
    assert builds[-1] > builds[0] + 2, "the run must cross several rebuilds"
    total = total[1:]
    return np.abs(total - total[0]) / total[0], np.array(contacts), sim


@pytest.fixture(scope="module")
def energy_runs():
    return {f: energy_history(f) for f in (0.1, 0.05)}


def test_energy_conserved_frictionless(energy_runs):
    err, contacts, sim = energy_runs[0.05]
    assert err.max() < 1e-3
    err, contacts, sim = energy_runs[0.1]
    assert err.max() < 4e-3
    assert contacts.min() > 150  # it is a dense packing in contact with the walls
    assert sim.contact_count()[1] > 0
    # not a trivially still sample: energy moves between kinetic and elastic
    assert sim.elastic_energy() > 1e-3 * sim.kinetic_energy()


def test_energy_error_is_second_order_in_dt(energy_runs):
    coarse = energy_runs[0.1][0].max()
    fine = energy_runs[0.05][0].max()
    assert coarse > 0 and fine > 0
    assert coarse / fine > 3.0  # 4 for a second-order scheme


def test_linear_momentum_conserved_without_walls():
    # a frictional, spinning cluster far from the walls that collapses onto itself (elastic
    # collisions everywhere), with a drift so that the total momentum is large
    pos, radii, lo, hi = lattice_packing(5, 5, 4, radius=0.01, spread=0.002, overlap=0.001, seed=5)
    rng = np.random.default_rng(11)
    vel = -3.0 * (pos - pos.mean(axis=0)) + rng.normal(0.0, 0.02, pos.shape) + np.array([0.3, -0.2, 0.1])
    angvel = rng.normal(0.0, 5.0, pos.shape)
    sim = make_sim(pos, radii, materials=[FRICTIONAL], box=((-1.0,) * 3, (1.0,) * 3), dt_factor=0.3,
                   vel=vel, angvel=angvel)
    m = sim.spheres.by_id("mass")
    p0 = m @ sim.spheres.by_id("vel")
    seen = []
    sim.add_updater(lambda s: seen.append(s.contact_count()), every=2)
    sim.run(1000)
    p1 = m @ sim.spheres.by_id("vel")
    assert all(w == 0 for _, w in seen)
    assert sum(c for c, _ in seen) > 500  # many contacts along the way
    assert np.linalg.norm(p1 - p0) <= 1e-12 * np.linalg.norm(p0)
    # momentum really was exchanged between spheres
    assert np.abs(sim.spheres.by_id("vel") - vel).max() > 0.02
