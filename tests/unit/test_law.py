"""The contact law, the damping and the stiffness rule against values computed by hand."""

import math

import numpy as np
import pytest

from tests.helpers import make_sim
from granulab.engine.model import Material, pair_stiffness

A = Material(young=1e8, poisson=0.3, friction_deg=25.0, density=2600.0, name="a")
B = Material(young=3e8, poisson=0.5, friction_deg=35.0, density=2000.0, name="b")


def test_pair_stiffness_rules():
    kn, ks = pair_stiffness(2e8, 0.01, 0.3, 2e8, 0.01, 0.3)
    assert kn == pytest.approx(2e8 * 0.01, rel=1e-15) and ks == pytest.approx(0.3 * 2e8 * 0.01, rel=1e-15)
    kn, ks = pair_stiffness(1e8, 0.01, 0.3, 3e8, 0.02, 0.5)
    assert kn == pytest.approx(2 * 1e6 * 6e6 / 7e6, rel=1e-15)
    assert ks == pytest.approx(2 * 3e5 * 3e6 / 3.3e6, rel=1e-15)
    assert pair_stiffness(1e8, 0.01, 0.0, 1e8, 0.01, 0.0)[1] == 0.0
    kn, ks = pair_stiffness(np.array([1e8, 2e8]), np.array([0.01, 0.02]), 0.3, 1e8, np.array([0.01, 0.02]), 0.0)
    assert np.allclose(kn, [1e6, 2 * 4e6 * 2e6 / 6e6], rtol=1e-15) and np.all(ks == 0.0)


def pair_sim(un=2e-5, vel_b=(0.0, 0.0, 0.0), r=(0.01, 0.015), materials=(A, B)):
    d = r[0] + r[1] - un
    n = np.array([1.0, 2.0, -0.5]) / math.sqrt(5.25)
    pos = [(0.0, 0.0, 0.0), tuple(d * n)]
    sim = make_sim(pos, list(r), materials=list(materials), material_index=[0, 1], dt_factor=0.1,
                   vel=[(0.0, 0.0, 0.0), vel_b])
    return sim, n, d


def test_normal_force_of_overlapping_spheres():
    un = 2e-5
    sim, n, d = pair_sim(un)
    sim.run(1)
    kn, ks = pair_stiffness(A.young, 0.01, A.poisson, B.young, 0.015, B.poisson)
    f = sim.spheres.by_id("force")
    np.testing.assert_allclose(f[0], -kn * un * n, rtol=1e-9, atol=1e-12 * kn * un)
    np.testing.assert_allclose(f[1], kn * un * n, rtol=1e-9, atol=1e-12 * kn * un)
    # n × (kn·un·n) vanishes up to round-off
    assert np.abs(sim.spheres.by_id("torque")).max() < 1e-14 * kn * un * 0.01
    k = np.flatnonzero(sim.neighbors.pairs.active)
    assert k.size == 1
    assert sim.neighbors.pairs.stiffness[k[0]] == pytest.approx([kn, ks], rel=1e-15)
    assert sim.elastic_energy() == pytest.approx(0.5 * kn * un ** 2, rel=1e-9)


def tangent_velocity(n, speed):
    t = np.cross(n, [0.0, 0.0, 1.0])
    return speed * t / np.linalg.norm(t), t / np.linalg.norm(t)


def test_shear_increment_of_one_step():
    un = 2e-5
    n = np.array([1.0, 2.0, -0.5]) / math.sqrt(5.25)
    v, t = tangent_velocity(n, 1e-3)
    sim, n, d = pair_sim(un, vel_b=tuple(v))
    sim.run(1)
    kn, ks = pair_stiffness(A.young, 0.01, A.poisson, B.young, 0.015, B.poisson)
    alpha = (0.01 + 0.015) / d  # Yade's ratcheting correction of the relative velocity
    fs = ks * alpha * 1e-3 * sim.dt
    assert fs < math.tan(math.radians(25.0)) * kn * un  # elastic, not capped
    f = sim.spheres.by_id("force")
    # sphere 0 is dragged along with sphere 1 (+t), sphere 1 held back (−t)
    np.testing.assert_allclose(f[0], -kn * un * n + fs * t, rtol=1e-9, atol=1e-9 * fs)
    np.testing.assert_allclose(f[1], kn * un * n - fs * t, rtol=1e-9, atol=1e-9 * fs)
    # both spheres get torque (r − un/2)·n × F0: they turn the same way
    tq = sim.spheres.by_id("torque")
    expected = np.cross(n, fs * t)
    np.testing.assert_allclose(tq[0], (0.01 - un / 2) * expected, rtol=1e-9, atol=1e-9 * fs * 0.01)
    np.testing.assert_allclose(tq[1], (0.015 - un / 2) * expected, rtol=1e-9, atol=1e-9 * fs * 0.01)


def test_coulomb_cap():
    un = 2e-5
    n = np.array([1.0, 2.0, -0.5]) / math.sqrt(5.25)
    v, t = tangent_velocity(n, 50.0)
    sim, n, d = pair_sim(un, vel_b=tuple(v))
    sim.run(1)
    kn, _ = pair_stiffness(A.young, 0.01, A.poisson, B.young, 0.015, B.poisson)
    f0 = sim.spheres.by_id("force")[0]
    fn = -(f0 @ n)
    fs = f0 - (f0 @ n) * n
    assert fn == pytest.approx(kn * un, rel=1e-9)
    # tan φ of the pair = tan(min(25°, 35°))
    assert np.linalg.norm(fs) == pytest.approx(math.tan(math.radians(25.0)) * fn, rel=1e-12)
    np.testing.assert_allclose(fs / np.linalg.norm(fs), t, atol=1e-9)


@pytest.mark.parametrize("v0", [0.0, 0.3, -0.3, -1e-6])
@pytest.mark.parametrize("damping", [0.0, 0.2, 0.7])
def test_cundall_damping_free_sphere(v0, damping):
    g = np.array([0.0, 0.0, -9.81])
    sim = make_sim([(0.0, 0.0, 0.0)], [0.01], materials=[A], damping=damping, gravity=g,
                   vel=[(0.0, 0.0, v0)])
    dt = sim.dt
    gz = g[2]
    p = gz * (v0 + gz * dt / 2)
    expected = v0 + dt * gz * (1 - damping * np.sign(p))
    sim.run(1)
    assert sim.spheres.vel[0, 2] == pytest.approx(expected, rel=1e-15, abs=1e-300)
    assert np.all(sim.spheres.vel[0, :2] == 0.0)
    assert sim.spheres.pos[0, 2] == pytest.approx(expected * dt, rel=1e-15)
    if v0 == -1e-6 and damping > 0:
        # falling and accelerating downwards: the acceleration is reduced
        assert sim.spheres.vel[0, 2] > v0 + dt * gz


@pytest.mark.parametrize("damping", [0.0, 0.3])
@pytest.mark.parametrize("w0", [0.0, 200.0, -200.0])
def test_wall_contact_one_step_with_angular_damping(damping, w0):
    """Sphere pressed into the z- wall and sliding along x: normal, shear, torque, damping by hand."""
    r, un, v0, dt = 0.01, 1e-5, 2e-3, None
    mat = Material(young=1e8, poisson=0.4, friction_deg=30.0, density=2600.0)
    sim = make_sim([(0.0, 0.0, r - un)], [r], materials=[mat], box=((-1, -1, 0.0), (1, 1, 1)),
                   damping=damping, vel=[(v0, 0.0, 0.0)], angvel=[(0.0, w0, 0.0)])
    dt = sim.dt
    m, inertia = sim.spheres.mass[0], sim.spheres.inertia[0]
    kn, ks = mat.young * r, mat.young * r * mat.poisson
    lever = r - un / 2
    slip = v0 - lever * w0  # contact point velocity along x (arm −lever·ez)
    fs_on_sphere = -ks * slip * dt
    cap = math.tan(math.radians(30.0)) * kn * un
    fs_on_sphere = max(-cap, min(cap, fs_on_sphere))
    fx, fz = fs_on_sphere, kn * un
    ty = -lever * fs_on_sphere  # arm (−lever·ez) × (fx·ex) = −lever·fx·ey

    def damped(a, v):
        return a * (1 - damping * np.sign(a * (v + a * dt / 2)))

    sim.run(1)
    iz = sim.walls.index("z-")
    np.testing.assert_allclose(sim.walls.force[iz], [-fx, 0.0, -fz], rtol=1e-12, atol=1e-12 * fz)
    assert sim.spheres.vel[0, 0] == pytest.approx(v0 + dt * damped(fx / m, v0), rel=1e-12)
    assert sim.spheres.vel[0, 2] == pytest.approx(dt * damped(fz / m, 0.0), rel=1e-12)
    assert sim.spheres.torque[0, 1] == pytest.approx(ty, rel=1e-12)
    assert sim.spheres.angvel[0, 1] == pytest.approx(w0 + dt * damped(ty / inertia, w0), rel=1e-12)
    assert sim.spheres.angvel[0, 0] == 0.0 and sim.spheres.angvel[0, 2] == 0.0
