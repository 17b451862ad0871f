"""Rolling and twisting resistance (Yade's CohFrictPhys moment law) against known answers: the
elastic moment of a small relative rotation, the rolling distance the moment cap allows, and a
moment that never exceeds its cap in a sample under load."""

import math

import numpy as np
import pytest

from tests.helpers import make_sim, yade_reference_packing
from granulab.bench import protocol_simulation
from granulab.engine.model import Material, MaterialTable, RollingResistance, hertz_constants, pair_stiffness
from granulab.io.samples import load_sample, save_sample

GRAINS = Material(young=1e8, poisson=0.3, friction_deg=35.0, density=2600.0, name="grains")


def with_rolling(sim, **coefficients):
    sim.materials = MaterialTable(sim.materials.materials, sim.materials.contact, RollingResistance(**coefficients))
    return sim


def test_elastic_moments_of_a_small_relative_rotation():
    """One step of relative spin: Mr = −kr·(ω2 − ω1)·dt about an in-plane axis and Mt = −kt·ω·dt
    about the normal, kr = αr·ks·r1·r2, kt = αt·ks·r1·r2; body 1 gets −(Mr + Mt), body 2 +(Mr + Mt)."""
    r1, r2, un = 0.01, 0.015, 1e-6
    spin = np.array([3.0, 0.0, 2.0])  # rad/s: a rolling part (x) and a twisting part (z)

    def one_step(**coefficients):
        sim = make_sim([(0.0, 0.0, 0.0), (0.0, 0.0, r1 + r2 - un)], [r1, r2], materials=[GRAINS], dt_factor=0.1,
                       angvel=[(0.0, 0.0, 0.0), tuple(spin)])
        with_rolling(sim, **coefficients)
        sim.run(1)
        return sim

    sim = one_step(rolling_stiffness=1.5, rolling_friction=10.0, twisting_stiffness=0.7, twisting_friction=10.0)
    plain = one_step()
    kn, ks = pair_stiffness(GRAINS.young, r1, GRAINS.poisson, GRAINS.young, r2, GRAINS.poisson)
    k = np.flatnonzero(sim.neighbors.pairs.active)[0]
    first_is_lower = sim.spheres.ids[sim.neighbors.pairs.first[k]] == 0
    sign = 1.0 if first_is_lower else -1.0  # the moments belong to the pair's order
    np.testing.assert_allclose(sign * sim.neighbors.pairs.moment[k], -1.5 * ks * r1 * r2 * np.array([3.0, 0, 0]) * sim.dt,
                               rtol=1e-12)
    np.testing.assert_allclose(sign * sim.neighbors.pairs.twist[k], -0.7 * ks * r1 * r2 * np.array([0, 0, 2.0]) * sim.dt,
                               rtol=1e-12)
    # the torques are those of the contact force (as without rolling resistance) plus ∓ the moments
    moment = -(1.5 * ks * np.array([3.0, 0, 0]) + 0.7 * ks * np.array([0, 0, 2.0])) * r1 * r2 * sim.dt
    extra = sim.spheres.by_id("torque") - plain.spheres.by_id("torque")
    np.testing.assert_allclose(extra[0], -moment, rtol=1e-9, atol=1e-12 * abs(moment).max())
    np.testing.assert_allclose(extra[1], moment, rtol=1e-9, atol=1e-12 * abs(moment).max())
    np.testing.assert_array_equal(sim.spheres.by_id("force"), plain.spheres.by_id("force"))
    assert kn > 0


@pytest.mark.parametrize("contact", ["linear", "hertz_mindlin"])
def test_a_rolling_sphere_stops_where_the_moment_cap_says(contact):
    """A sphere rolling on a plane (a fixed sphere 1,000 times larger) under gravity with its rolling
    moment at the cap M = ηr·r·m·g decelerates at a = 5·ηr·g/7 (I = 2/5·m·r², no slip) and stops
    after d = 7·v0²/(10·ηr·g)."""
    r, big, g, v0, eta = 0.005, 5.0, 9.81, 0.05, 0.1
    material = GRAINS if contact == "linear" else Material(young=5e9, poisson=0.25, friction_deg=35.0,
                                                           density=2600.0, name="grains")
    mass = 4 / 3 * math.pi * r ** 3 * material.density
    if contact == "linear":
        un = mass * g / pair_stiffness(material.young, r, material.poisson, material.young, big, material.poisson)[0]
    else:  # Fn = kno·un^1.5
        un = (mass * g / hertz_constants(material.young, r, material.poisson, material.young, big,
                                         material.poisson)[0]) ** (2 / 3)
    sim = make_sim([(0.0, 0.0, -big), (0.0, 0.0, r - un)], [big, r], materials=[material], dt_factor=0.2,
                   gravity=(0.0, 0.0, -g), vel=[(0, 0, 0), (v0, 0, 0)], angvel=[(0, 0, 0), (0, v0 / r, 0)],
                   box=((-20.0, -20.0, -20.0), (20.0, 20.0, 20.0)), contact=contact)
    big_slot = int(np.flatnonzero(sim.spheres.ids == 0)[0])
    sim.spheres.fixed[big_slot] = True
    with_rolling(sim, rolling_stiffness=2.0, rolling_friction=eta)
    x0 = float(sim.spheres.by_id("pos")[1, 0])
    stop = []

    def watch(s):
        if not stop and s.spheres.by_id("vel")[1, 0] <= 0.0:
            stop.append(float(s.spheres.by_id("pos")[1, 0]) - x0)

    sim.add_updater(watch, every=1)
    expected = 7 * v0 ** 2 / (10 * eta * g)
    t_stop = 7 * v0 / (5 * eta * g)
    sim.run(int(1.2 * t_stop / sim.dt))
    assert stop, "the sphere did not stop"
    assert stop[0] == pytest.approx(expected, rel=5e-3)


def test_the_rolling_moment_never_exceeds_its_cap(tmp_path):
    """Every step of a compressed packing, |Mr| ≤ ηr·min(r1, r2)·|Fn| and |Mt| ≤ ηt·min(r1, r2)·|Fn|
    at every contact; many contacts sit at the cap."""
    packing = tmp_path / "packing.txt"
    yade_reference_packing(packing)
    rolling = RollingResistance(rolling_stiffness=2.0, rolling_friction=0.05, twisting_stiffness=1.0,
                                twisting_friction=0.02)
    sim = protocol_simulation(packing, rolling=rolling)
    at_cap = []

    def check(s):
        p = s.neighbors.pairs
        on = p.active.astype(bool)
        first, second = p.first[on], p.neighbor[on]
        r_min = np.minimum(s.spheres.radius[first], s.spheres.radius[second])
        fn = p.stiffness[on, 0] * p.overlap[on]
        for name, eta in (("moment", 0.05), ("twist", 0.02)):
            size = np.linalg.norm(getattr(p, name)[on], axis=1)
            cap = eta * r_min * fn
            assert np.all(size <= cap * (1 + 1e-12))
            at_cap.append(np.mean(size >= cap * (1 - 1e-9)))

    sim.add_updater(check, every=1)
    sim.run(150)
    assert max(at_cap) > 0.5


def test_sample_files_keep_the_law_and_the_moments(tmp_path):
    packing = tmp_path / "packing.txt"
    yade_reference_packing(packing)
    rolling = RollingResistance(rolling_stiffness=1.0, rolling_friction=0.3, twisting_stiffness=0.5,
                                twisting_friction=0.1)
    sim = protocol_simulation(packing, contact="hertz_mindlin", rolling=rolling)
    sim.run(20)
    save_sample(tmp_path / "s.h5", sim)
    back, _ = load_sample(tmp_path / "s.h5")
    assert back.materials.contact == "hertz_mindlin" and back.materials.rolling == rolling
    for name in ("moment", "twist"):
        on = sim.neighbors.pairs.active.astype(bool)
        assert np.abs(getattr(sim.neighbors.pairs, name)[on]).max() > 0
        np.testing.assert_array_equal(getattr(back.neighbors.pairs, name)[back.neighbors.pairs.active.astype(bool)].shape,
                                      getattr(sim.neighbors.pairs, name)[on].shape)
    assert math.isfinite(back.dt)


def test_spec_keys_of_the_rolling_resistance():
    from granulab.config import preparation_spec
    from granulab.errors import SpecError

    spec = preparation_spec({"material": {"rolling_friction": 0.2, "rolling_stiffness": 0.5}})
    assert spec.material.rolling_resistance() == RollingResistance(0.5, 0.2, 2.0, 0.0)
    assert not preparation_spec({}).material.rolling_resistance().active
    with pytest.raises(SpecError) as err:
        preparation_spec({"material": {"rolling_friction": -0.1}})
    assert err.value.key == "material.rolling_friction"
