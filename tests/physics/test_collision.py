"""Two-sphere head-on collision without damping: duration π·sqrt(m*/kn) under the linear law,
Hertz's 2.87·(m*²/(R*·E*²·v))^(1/5) under Hertz–Mindlin; restitution 1."""

import math

import numpy as np
import pytest

from tests.helpers import make_sim
from granulab.engine.model import Material, pair_stiffness

SOFT = Material(young=1e8, poisson=0.0, friction_deg=30.0, density=2600.0, name="soft")
STIFF = Material(young=4e8, poisson=0.0, friction_deg=30.0, density=2600.0, name="stiff")


def collide(r1, r2, mat1, mat2, speed=0.05, dt_factor=0.02):
    """Run a head-on collision along x; returns (sim, steps in contact, v_rel before, v_rel after)."""
    gap = 0.02 * min(r1, r2)
    pos = [(0.0, 0.0, 0.0), (r1 + r2 + gap, 0.0, 0.0)]
    vel = [(speed, 0.0, 0.0), (-speed, 0.0, 0.0)]
    sim = make_sim(pos, [r1, r2], materials=[mat1, mat2], material_index=[0, 1], dt_factor=dt_factor, vel=vel)
    v_before = sim.spheres.by_id("vel")
    in_contact = []
    sim.add_updater(lambda s: in_contact.append(s.contact_count()[0]), every=1)
    # approach time gap/(2 v) plus a generous bound on the duration
    m = sim.spheres.mass
    mstar = m[0] * m[1] / (m[0] + m[1])
    kn = pair_stiffness(mat1.young, r1, mat1.poisson, mat2.young, r2, mat2.poisson)[0]
    t_total = gap / (2 * speed) + 2 * math.pi * math.sqrt(mstar / kn)
    sim.run(int(t_total / sim.dt) + 10)
    v_after = sim.spheres.by_id("vel")
    return sim, np.asarray(in_contact), v_before, v_after, mstar, kn


@pytest.mark.parametrize("r1, r2, m1, m2", [
    (0.01, 0.01, SOFT, SOFT),      # kn = E·r
    (0.01, 0.02, SOFT, SOFT),      # harmonic mean of E·r1 and E·r2
    (0.01, 0.01, SOFT, STIFF),     # harmonic mean of E1·r and E2·r
    (0.015, 0.01, STIFF, SOFT),
])
def test_head_on_collision_duration_and_restitution(r1, r2, m1, m2):
    sim, touching, vb, va, mstar, kn = collide(r1, r2, m1, m2)
    # kn by the harmonic rule written out by hand
    k1, k2 = m1.young * r1, m2.young * r2
    assert kn == pytest.approx(2 * k1 * k2 / (k1 + k2), rel=1e-15)
    assert set(np.unique(touching)) == {0, 1}
    # the contact is one closed interval of steps
    on = np.flatnonzero(touching)
    assert np.all(np.diff(on) == 1)
    assert touching[-1] == 0
    expected_steps = math.pi * math.sqrt(mstar / kn) / sim.dt
    assert expected_steps > 150
    assert abs(on.size - expected_steps) <= 2.0
    # elastic: relative normal speed is reversed with its magnitude kept
    rel_before = vb[1, 0] - vb[0, 0]
    rel_after = va[1, 0] - va[0, 0]
    assert rel_before < 0 < rel_after
    assert rel_after / -rel_before == pytest.approx(1.0, abs=1e-3)
    # momentum exchanged and conserved along x; nothing off axis
    m = sim.spheres.by_id("mass")
    assert m @ va[:, 0] == pytest.approx(m @ vb[:, 0], abs=1e-12 * m.sum() * abs(rel_before))
    assert np.all(va[:, 1:] == 0.0)


GRANITE = Material(young=5e9, poisson=0.25, friction_deg=30.0, density=2650.0, name="granite")
RUBBERY = Material(young=5e7, poisson=0.45, friction_deg=30.0, density=1200.0, name="rubbery")


@pytest.mark.parametrize("r1, r2, m1, m2, speed", [
    (0.01, 0.01, GRANITE, GRANITE, 0.5),
    (0.01, 0.025, GRANITE, RUBBERY, 0.2),
    (0.02, 0.01, RUBBERY, GRANITE, 1.0),
])
def test_hertzian_collision_lasts_as_hertz_says(r1, r2, m1, m2, speed):
    """Hertz's duration t = 2.87·(m*²/(R*·E*²·v))^(1/5) for impact speed v, restitution 1."""
    gap = 0.002 * min(r1, r2)
    pos = [(0.0, 0.0, 0.0), (r1 + r2 + gap, 0.0, 0.0)]
    sim = make_sim(pos, [r1, r2], materials=[m1, m2], material_index=[0, 1], dt_factor=0.005,
                   vel=[(speed / 2, 0.0, 0.0), (-speed / 2, 0.0, 0.0)], contact="hertz_mindlin")
    touching = []
    sim.add_updater(lambda s: touching.append(s.contact_count()[0]), every=1)
    mass = sim.spheres.by_id("mass")
    mstar = mass[0] * mass[1] / mass.sum()
    e_star = 1.0 / ((1 - m1.poisson ** 2) / m1.young + (1 - m2.poisson ** 2) / m2.young)
    r_star = r1 * r2 / (r1 + r2)
    duration = 2.87 * (mstar ** 2 / (r_star * e_star ** 2 * speed)) ** 0.2
    sim.run(int((gap / speed + 1.5 * duration) / sim.dt))
    on = np.flatnonzero(touching)
    assert np.all(np.diff(on) == 1) and touching[-1] == 0  # one closed contact
    assert on.size > 200
    assert on.size * sim.dt == pytest.approx(duration, rel=2e-3)  # 2.87 is Hertz's 2.868 rounded
    v = sim.spheres.by_id("vel")
    assert (v[1, 0] - v[0, 0]) / speed == pytest.approx(1.0, abs=1e-3)
