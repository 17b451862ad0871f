"""Results do not depend on the number of numba threads (bit for bit)."""

import numba
import numpy as np
import pytest

from tests.helpers import lattice_packing, make_sim
from granulab.engine.model import Material
from granulab.engine.threads import use_threads


def run_once(threads):
    use_threads(threads)
    pos, radii, lo, hi = lattice_packing(6, 5, 5, radius=0.01, spread=0.05, overlap=0.004, seed=21)
    sim = make_sim(pos, radii, materials=[Material(1e8, 0.3, 30.0, 2600.0)], box=(lo, hi), damping=0.2,
                   gravity=(0.0, 0.0, -9.81), skin=2e-4,
                   vel=np.random.default_rng(21).normal(0.0, 0.1, pos.shape))
    sim.walls.vel[sim.walls.index("z+")] = -0.5
    forces = []
    sim.add_updater(lambda s: forces.append(s.walls.force.copy()), every=7)
    sim.run(300)
    assert sim.neighbors.builds > 3
    return sim, np.array(forces)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_one_and_two_threads_identical(restore_threads):
    one, f1 = run_once(1)
    two, f2 = run_once(2)
    for name in ("pos", "vel", "angvel", "ori", "force", "torque"):
        assert np.array_equal(one.spheres.by_id(name), two.spheres.by_id(name)), name
    assert np.array_equal(f1, f2)
    assert np.abs(f1).max() > 0
    assert one.contact_count() == two.contact_count()


def clump_run(threads):
    from granulab.config import preparation_spec
    from granulab.lab.preparation import initial_simulation

    use_threads(threads)
    spec = preparation_spec({"particles": {"shape": "mix", "mix": [{"shape": "B", "fraction": 0.7},
                                                                   {"shape": "A", "fraction": 0.3}]},
                             "cloud": {"box": [0.03, 0.03, 0.05], "porosity": 0.8, "seed": 4}})
    sim = initial_simulation(spec)
    sim.spheres.vel[:] = np.random.default_rng(3).normal(0.0, 0.5, sim.spheres.vel.shape)
    sim.clumps.vel[:] = np.random.default_rng(4).normal(0.0, 0.5, sim.clumps.vel.shape)
    for c in range(sim.clumps.count):
        sim.clumps.set_angular_velocity(c, np.random.default_rng(c).normal(0.0, 50.0, 3))
    sim.clumps.place_members(sim.spheres)
    sim.gravity[:] = (0.0, 0.0, -2000.0)  # a heap on the floor: many contacts, quickly
    sim.run(3000)
    assert sim.neighbors.builds > 3 and sim.contact_count()[0] > 10
    return sim


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_clumps_one_and_two_threads_identical(restore_threads):
    one, two = clump_run(1), clump_run(2)
    for name in ("pos", "vel", "angvel", "angmom", "ori", "force", "torque"):
        assert np.array_equal(getattr(one.clumps, name), getattr(two.clumps, name)), name
    assert np.array_equal(one.spheres.by_id("pos"), two.spheres.by_id("pos"))
    assert np.array_equal(one.walls.force, two.walls.force)
