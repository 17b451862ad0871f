"""Preparation of clump samples: the clump cloud, compaction of particle B, sample files."""

import math

import numpy as np
import pytest

from granulab.config import preparation_spec
from granulab.engine.templates import particle_b
from granulab.errors import SpecError
from granulab.io.samples import export_packing, load_sample, save_sample
from granulab.lab.clump_cloud import make_clump_cloud
from granulab.lab.compaction import box_porosity, wall_stresses
from granulab.lab.preparation import initial_simulation, prepare

SMALL_B = {"particles": {"shape": "B"},
           "cloud": {"box": [0.03, 0.03, 0.06], "r_mean": 0.0022, "r_rel_fuzz": 0.4, "porosity": 0.8, "seed": 3},
           "compaction": {"stress": 200e3, "friction_deg": 30.0}}


def test_clump_cloud_members_do_not_overlap_and_stay_inside():
    lo, hi = np.zeros(3), np.array([0.03, 0.03, 0.06])
    spec = preparation_spec({**SMALL_B, "particles": {"shape": "mix", "mix": [
        {"shape": "B", "fraction": 0.75}, {"shape": "A", "fraction": 0.25}]}})
    sim = initial_simulation(spec)
    s, c = sim.spheres, sim.clumps
    assert c.count == round(0.75 * sim.body_count()) and np.count_nonzero(s.clump < 0) == sim.body_count() - c.count
    assert np.all(s.pos - s.radius[:, None] >= lo) and np.all(s.pos + s.radius[:, None] <= hi)
    d = np.linalg.norm(s.pos[:, None] - s.pos[None], axis=2)
    other = (s.clump[:, None] != s.clump[None]) | (s.clump[:, None] < 0)
    np.fill_diagonal(other, False)
    assert np.all(d[other] >= (s.radius[:, None] + s.radius[None])[other])
    # each clump has the volume of the sphere it replaces: the mean equivalent radius is r_mean
    eq_r = (c.volume / (4 / 3 * math.pi)) ** (1 / 3)
    assert eq_r.mean() == pytest.approx(0.0022, rel=0.05)
    assert eq_r.min() >= 0.0022 * 0.6 * (1 - 1e-12) and eq_r.max() <= 0.0022 * 1.4 * (1 + 1e-12)
    # and the porosity counts each clump's overlap once
    assert box_porosity(sim) == pytest.approx(0.8, abs=0.01)


def test_clump_cloud_is_seeded():
    args = ([0, 0, 0], [0.03, 0.03, 0.06], 0.0022, 0.4, [particle_b()], [1.0])
    a = make_clump_cloud(*args, count=100, seed=4)
    b = make_clump_cloud(*args, count=100, seed=4)
    c = make_clump_cloud(*args, count=100, seed=5)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])


@pytest.fixture(scope="module")
def compacted_b():
    return prepare(preparation_spec(SMALL_B))


def test_compaction_of_particle_b_reaches_the_stress_statically(compacted_b):
    sim, meta = compacted_b
    assert sim.clumps.count == sim.body_count() > 100
    assert np.mean(wall_stresses(sim)) == pytest.approx(200e3, rel=0.01)
    assert np.all(np.abs(wall_stresses(sim) / 200e3 - 1) < 0.25)  # a small sample of elongated grains
    assert meta["stress"] == pytest.approx(200e3, rel=0.01)
    assert sim.unbalanced_force() < 0.03
    assert 0.35 < meta["porosity"] < 0.5
    # no same-clump contact ever formed, and members are still rigidly placed
    p, s = sim.neighbors.pairs, sim.spheres
    assert not np.any(s.clump[p.first_of_pair()] == s.clump[p.neighbor.astype(np.int64)])
    c = sim.clumps
    from granulab.engine.state import rotation_matrix
    arm = np.einsum("nij,nj->ni", rotation_matrix(c.ori[s.clump]), s.offset)
    assert np.allclose(s.pos, c.pos[s.clump] + arm, rtol=0, atol=1e-12)


def test_clump_sample_reloads_and_continues_bit_for_bit(compacted_b, tmp_path):
    sim, meta = compacted_b
    sim.walls.vel[sim.walls.index("z+")] = -0.02
    sim.run(100)
    path = tmp_path / "b.h5"
    save_sample(path, sim, meta)
    loaded, _ = load_sample(path)
    assert loaded.clumps.count == sim.clumps.count
    sim.run(300)
    loaded.run(300)
    for name in ("pos", "vel", "angvel", "angmom", "ori"):
        assert np.array_equal(getattr(sim.clumps, name), getattr(loaded.clumps, name)), name
    assert np.array_equal(sim.spheres.by_id("pos"), loaded.spheres.by_id("pos"))
    assert np.array_equal(sim.walls.force, loaded.walls.force)
    with pytest.raises(SpecError, match="clumps"):
        export_packing(tmp_path / "b.txt", sim)


@pytest.mark.parametrize("particles, key", [
    ({"shape": "C"}, "particles.shape"),
    ({"shape": "B", "b_distance": 2.5}, "particles.b_distance"),
    ({"shape": "mix"}, "particles"),
    ({"shape": "mix", "mix": [{"fraction": 0.5}]}, "particles.mix[1]"),
    ({"shape": "mix", "mix": [{"spheres": [[1, 0, 0, 0], [1, 5, 0, 0]]}]}, "particles.mix[1].spheres"),
])
def test_bad_particle_specs_name_the_key(particles, key):
    with pytest.raises(SpecError) as err:
        spec = preparation_spec({**SMALL_B, "particles": particles})
        initial_simulation(spec)
    assert err.value.key == key


def test_snapshot_grain_diameter_uses_the_clump_volume(compacted_b, tmp_path):
    from granulab.io.snapshots import read_snapshots, write_snapshot

    sim, _ = compacted_b
    write_snapshot(tmp_path / "s.h5", sim, 0, 0, 0.0, 0.0)
    snap = read_snapshots(tmp_path / "s.h5")[0]
    equivalent = 2 * (3 * sim.clumps.volume / (4 * math.pi)) ** (1 / 3)
    assert snap.mean_grain_diameter() == pytest.approx(equivalent.mean(), rel=1e-12)
    assert snap.mean_grain_diameter() > 2 * sim.spheres.radius.mean()  # members are smaller than the grain
