"""Internal compaction of a small sample reaches the target stress with a static sample."""

import math

import numpy as np
import pytest

from granulab.engine.model import Material, MaterialTable
from granulab.engine.simulation import Simulation, critical_time_step
from granulab.engine.state import SphereState, WallState
from granulab.lab.cloud import make_cloud
from granulab.errors import SpecError
from granulab.lab.compaction import box_porosity, compact, compact_to_porosity, minimum_porosity, wall_stresses
from granulab.lab.servo import servo_to_stresses

LO, HI = np.zeros(3), np.array([0.035, 0.035, 0.07])


def compacted(friction_deg, target=200e3, seed=1):
    pos, r = make_cloud(LO, HI, 0.0022, 0.4, porosity=0.8, seed=seed)
    mats = MaterialTable([Material(2e8, 0.3, friction_deg, 2800, "grains"), Material(2e8, 0.3, 0.0, 0.0, "walls")])
    spheres = SphereState.create(pos, r, mats, 0)
    sim = Simulation(spheres, WallState.box(LO, HI, 1), mats, dt=0.5 * critical_time_step(spheres, mats),
                     damping=0.03)
    seen = []
    result = compact(sim, target, progress=seen.append, progress_every=500)
    return sim, result, seen


@pytest.fixture(scope="module")
def loose():
    return compacted(30.0)


def test_compaction_reaches_the_target_and_a_static_state(loose):
    sim, result, seen = loose
    stresses = wall_stresses(sim)
    assert stresses.mean() == pytest.approx(200e3, rel=0.01)
    assert result.mean_stress == pytest.approx(stresses.mean())
    assert sim.unbalanced_force() < 0.03
    assert np.all(np.abs(stresses / 200e3 - 1) < 0.15)  # isotropic within the scatter of a small sample
    assert seen and all(set(d) >= {"step", "stress", "unbalanced", "porosity", "steps_per_s"} for d in seen)


def test_growth_follows_the_scaling_rule(loose):
    sim, result, _ = loose
    pos, r0 = make_cloud(LO, HI, 0.0022, 0.4, porosity=0.8, seed=1)
    r = sim.spheres.by_id("radius")
    # every radius grew by the same factor, and mass with its cube
    assert np.allclose(r / r0, result.radius_multiplier, rtol=1e-10)
    assert np.allclose(sim.spheres.by_id("mass"), 2800 * 4 / 3 * math.pi * r ** 3, rtol=1e-10)
    assert result.porosity == pytest.approx(box_porosity(sim))


def test_frictionless_compaction_is_denser(loose):
    _, rough, _ = loose
    _, smooth, _ = compacted(0.0)
    assert smooth.porosity < rough.porosity - 0.02


def build_cloud_sim(friction_deg=30.0, seed=1):
    pos, r = make_cloud(LO, HI, 0.0022, 0.4, porosity=0.8, seed=seed)
    mats = MaterialTable([Material(2e8, 0.3, friction_deg, 2800, "grains"), Material(2e8, 0.3, 0.0, 0.0, "walls")])
    spheres = SphereState.create(pos, r, mats, 0)
    return Simulation(spheres, WallState.box(LO, HI, 1), mats, dt=0.5 * critical_time_step(spheres, mats),
                      damping=0.03)


@pytest.fixture(scope="module")
def porosity_range(loose):
    return minimum_porosity(build_cloud_sim, 200e3), loose[1].porosity


def test_refd_reaches_a_target_porosity(porosity_range):
    densest, loosest = porosity_range
    assert loosest - densest > 0.03
    target = densest + 0.4 * (loosest - densest)
    sim = build_cloud_sim()
    result = compact_to_porosity(sim, 200e3, target, densest)
    assert abs(result.porosity - target) <= 0.005 * target  # within 0.5 %
    assert box_porosity(sim) == pytest.approx(result.porosity)
    assert wall_stresses(sim).mean() == pytest.approx(200e3, rel=0.01)
    assert sim.unbalanced_force() < 0.03
    assert 0 < sim.materials.materials[0].friction_deg < 30.0  # friction was lowered, not to zero


def test_refd_refuses_an_unreachable_target(porosity_range):
    densest, loosest = porosity_range
    for target in (densest - 0.03, loosest + 0.03):
        with pytest.raises(SpecError) as info:
            compact_to_porosity(build_cloud_sim(), 200e3, target, densest)
        assert info.value.key == "target_porosity"
        assert f"{densest:.4f}" in str(info.value) and f"{loosest:.4f}" in str(info.value)


def test_servo_brings_each_axis_to_its_own_stress():
    sim = build_cloud_sim()
    compact(sim, 100e3)
    result = servo_to_stresses(sim, (150e3, 100e3, 200e3), tolerance=0.01)
    stresses = wall_stresses(sim)
    target = np.array([150e3, 150e3, 100e3, 100e3, 200e3, 200e3])  # walls x-, x+, y-, y+, z-, z+
    assert np.all(np.abs(stresses / target - 1) < 0.01)
    assert result["unbalanced_force"] < 0.03 and np.all(sim.walls.vel == 0.0)
    assert not sim.updaters  # the servo is removed when done
    # the walls moved: the more loaded an axis, the more it shortened (z most, y least: it lengthens)
    size = np.array([sim.walls.pos[1] - sim.walls.pos[0], sim.walls.pos[3] - sim.walls.pos[2],
                     sim.walls.pos[5] - sim.walls.pos[4]])
    strain = size / (HI - LO) - 1.0
    assert strain[2] < strain[0] - 0.01 and strain[0] < strain[1] - 0.01 and strain[1] > 0.0
