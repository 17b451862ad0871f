"""Sample files: a saved and reloaded sample continues bit for bit."""

import numpy as np
import pytest

from tests.helpers import lattice_packing, make_sim
from granulab.engine.model import Material
from granulab.errors import SpecError
from granulab.io.samples import load_sample, save_sample

GRAIN = Material(young=1e8, poisson=0.3, friction_deg=30.0, density=2600.0, name="grains")


def sheared_sim():
    pos, radii, lo, hi = lattice_packing(5, 5, 5, radius=0.01, spread=0.01, overlap=0.02, seed=4)
    sim = make_sim(pos, radii, materials=[GRAIN], box=(lo, hi), damping=0.05, skin=2e-5,
                   vel=np.random.default_rng(2).normal(0.0, 0.05, pos.shape))
    sim.walls.vel[sim.walls.index("z+")] = -0.05
    return sim


def test_reloaded_sample_continues_bit_for_bit(tmp_path):
    sim = sheared_sim()
    sim.run(150)
    path = tmp_path / "sample.h5"
    save_sample(path, sim, meta={"seed": 4, "reached_stress": 1.5e5})
    assert sum(sim.contact_count()) > 50 and np.count_nonzero(sim.neighbors.pairs.shear) > 0
    loaded, meta = load_sample(path)
    assert meta == {"seed": 4, "reached_stress": 1.5e5}
    assert loaded.step == sim.step and loaded.dt == sim.dt
    builds = sim.neighbors.builds
    sim.run(200)
    loaded.run(200)
    assert sim.neighbors.builds > builds + 2  # the continuation crosses rebuilds
    for name in ("pos", "vel", "angvel", "ori"):
        assert np.array_equal(sim.spheres.by_id(name), loaded.spheres.by_id(name)), name
    assert np.array_equal(sim.walls.force, loaded.walls.force)
    assert np.array_equal(sim.walls.pos, loaded.walls.pos)


def test_a_sample_written_before_travel_allowances_loads_with_its_history(tmp_path):
    """Files of format 2 hold lists built with skin/2 for every sphere: they are read that way."""
    import h5py

    sim = sheared_sim()
    sim.run(150)
    sim.neighbors.adaptive = False  # build the lists as format-2 versions did
    path = tmp_path / "old.h5"
    save_sample(path, sim)
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = 2
    sim.neighbors.adaptive = True
    assert np.any(sim.neighbors.reaches(sim.spheres, 1.0) > 0.5 * sim.neighbors.skin)  # (the lists would differ)
    loaded, _ = load_sample(path)
    assert loaded.neighbors.adaptive
    assert np.array_equal(loaded.neighbors.pairs.neighbor, sim.neighbors.pairs.neighbor)
    assert np.array_equal(loaded.neighbors.pairs.shear, sim.neighbors.pairs.shear)
    assert np.count_nonzero(loaded.neighbors.pairs.shear) > 0


def test_not_a_sample_file(tmp_path):
    bad = tmp_path / "x.h5"
    bad.write_text("not hdf5")
    with pytest.raises(SpecError, match="sample"):
        load_sample(bad)
    with pytest.raises(SpecError, match="sample"):
        load_sample(tmp_path / "missing.h5")


def test_checkpoint_does_not_disturb_the_run_and_resumes_bit_for_bit(tmp_path):
    from granulab.io.samples import load_state, save_state

    reference = sheared_sim()
    reference.run(420)
    sim = sheared_sim()
    sim.run(150)
    builds = sim.neighbors.builds
    save_state(tmp_path / "ckpt.h5", sim, meta={"k": 1})
    assert sim.neighbors.builds == builds  # no rebuild: the running simulation is untouched
    sim.run(270)
    resumed, meta = load_state(tmp_path / "ckpt.h5")
    assert meta == {"k": 1} and resumed.step == 150 and resumed.neighbors.builds == builds
    resumed.run(270)
    assert sim.neighbors.builds > builds + 2
    for other in (sim, resumed):
        for name in ("pos", "vel", "angvel", "ori"):
            assert np.array_equal(reference.spheres.by_id(name), other.spheres.by_id(name)), name
        assert np.array_equal(reference.walls.force, other.walls.force)


def test_a_file_of_a_newer_format_says_so_rather_than_damaged(tmp_path):
    import h5py

    from granulab.io.samples import FORMAT_VERSION

    path = tmp_path / "newer.h5"
    save_sample(path, sheared_sim())
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = FORMAT_VERSION + 1
    with pytest.raises(SpecError, match="newer granulab"):
        load_sample(path)


def test_time_after_a_checkpoint_is_the_uninterrupted_runs_bit_for_bit(tmp_path):
    """The clock (time = t0 + (step − s0)·dt) is kept in the file: however the run is cut into
    pieces, and across a checkpoint, the time of a step is the same number."""
    from granulab.io.samples import load_state, save_state

    sim = sheared_sim()
    for n in (7, 13, 1, 29):  # pieces of odd sizes
        sim.run(n)
    save_state(tmp_path / "c.h5", sim)
    again, _ = load_state(tmp_path / "c.h5")
    sim.run(31)
    again.run(31)
    assert again.time == sim.time == sim.clock[0] + (sim.step - sim.clock[1]) * sim.dt
    one = sheared_sim()
    one.run(50 + 31)
    assert one.time == sim.time
