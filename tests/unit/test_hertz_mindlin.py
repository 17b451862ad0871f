"""The Hertz–Mindlin law (Yade's MindlinPhys) against values computed by hand."""

import math

import numpy as np
import pytest

from tests.helpers import make_sim
from granulab.config import preparation_spec
from granulab.engine.model import Material, MaterialTable, hertz_constants
from granulab.errors import SpecError

# Young's modulus and Poisson's ratio under Hertz–Mindlin
A = Material(young=7e9, poisson=0.25, friction_deg=25.0, density=2650.0, name="a")
B = Material(young=2e10, poisson=0.3, friction_deg=35.0, density=2000.0, name="b")
R1, R2 = 0.01, 0.015


def hand_constants(e1, r1, v1, e2, r2, v2):
    """kno, kso written out: E* from 1/E* = (1 − ν1²)/E1 + (1 − ν2²)/E2, R* from 1/R* = 1/r1 + 1/r2."""
    e_star = 1.0 / ((1 - v1 ** 2) / e1 + (1 - v2 ** 2) / e2)
    r_star = 1.0 / (1 / r1 + 1 / r2)
    g = 0.5 * (e1 / (2 * (1 + v1)) + e2 / (2 * (1 + v2)))
    nu = 0.5 * (v1 + v2)
    return 4.0 / 3.0 * e_star * math.sqrt(r_star), 4.0 * g * math.sqrt(r_star) / (2 - nu)


def test_constants_by_hand():
    kno, kso = hertz_constants(A.young, R1, A.poisson, B.young, R2, B.poisson)
    assert (kno, kso) == pytest.approx(hand_constants(A.young, R1, A.poisson, B.young, R2, B.poisson), rel=1e-14)
    # equal spheres of one material: E* = E/(2(1 − ν²)), R* = r/2
    kno, _ = hertz_constants(A.young, R1, A.poisson, A.young, R1, A.poisson)
    assert kno == pytest.approx(4 / 3 * A.young / (2 * (1 - 0.25 ** 2)) * math.sqrt(R1 / 2), rel=1e-14)


def pair_sim(un, vel_b=(0.0, 0.0, 0.0)):
    d = R1 + R2 - un
    n = np.array([1.0, 2.0, -0.5]) / math.sqrt(5.25)
    sim = make_sim([(0.0, 0.0, 0.0), tuple(d * n)], [R1, R2], materials=[A, B], material_index=[0, 1],
                   dt_factor=0.1, vel=[(0.0, 0.0, 0.0), vel_b], contact="hertz_mindlin")
    return sim, n, d


def test_normal_force_stiffness_and_energy():
    un = 3e-6
    sim, n, _ = pair_sim(un)
    sim.run(1)
    kno, kso = hand_constants(A.young, R1, A.poisson, B.young, R2, B.poisson)
    fn = kno * un ** 1.5
    f = sim.spheres.by_id("force")
    np.testing.assert_allclose(f[0], -fn * n, rtol=1e-9, atol=1e-12 * fn)
    np.testing.assert_allclose(f[1], fn * n, rtol=1e-9, atol=1e-12 * fn)
    k = np.flatnonzero(sim.neighbors.pairs.active)
    assert k.size == 1
    assert sim.neighbors.pairs.stiffness[k[0]] == pytest.approx([kno, kso], rel=1e-13)
    # the work of Fn from 0 to un: ∫ kno·u^(3/2) du = 2/5·kno·un^(5/2)
    assert sim.elastic_energy() == pytest.approx(0.4 * kno * un ** 2.5, rel=1e-9)


def test_shear_stiffness_grows_with_the_overlap():
    """One step of tangential motion: Fs = kso·√un·α·v·dt (α: Yade's ratcheting correction)."""
    t = np.cross([1.0, 2.0, -0.5], [0.0, 0.0, 1.0])
    t /= np.linalg.norm(t)
    _, kso = hand_constants(A.young, R1, A.poisson, B.young, R2, B.poisson)
    for un in (1e-6, 4e-6):
        sim, n, d = pair_sim(un, vel_b=tuple(1e-4 * t))
        sim.run(1)
        fs = kso * math.sqrt(un) * (R1 + R2) / d * 1e-4 * sim.dt
        f0 = sim.spheres.by_id("force")[0]
        np.testing.assert_allclose(f0 - (f0 @ n) * n, fs * t, rtol=1e-8, atol=1e-9 * fs)


def test_coulomb_cap():
    un = 2e-6
    t = np.cross([1.0, 2.0, -0.5], [0.0, 0.0, 1.0])
    t /= np.linalg.norm(t)
    sim, n, _ = pair_sim(un, vel_b=tuple(50.0 * t))
    sim.run(1)
    kno, _ = hand_constants(A.young, R1, A.poisson, B.young, R2, B.poisson)
    f0 = sim.spheres.by_id("force")[0]
    assert -(f0 @ n) == pytest.approx(kno * un ** 1.5, rel=1e-9)
    fs = f0 - (f0 @ n) * n
    assert np.linalg.norm(fs) == pytest.approx(math.tan(math.radians(25.0)) * kno * un ** 1.5, rel=1e-12)


def test_sphere_on_a_wall_is_a_sphere_against_its_own_radius():
    """Against a wall both radii are the sphere's (R* = r/2) and the wall's E, ν enter E*."""
    r, un = 0.01, 2e-6
    sim = make_sim([(0.0, 0.0, -5.0 + r - un)], [r], materials=[A, B], material_index=0, wall_material=1,
                   dt_factor=0.1, contact="hertz_mindlin")
    sim.run(1)
    kno, _ = hand_constants(B.young, r, B.poisson, A.young, r, A.poisson)
    assert sim.walls.force[sim.walls.index("z-")] == pytest.approx([0.0, 0.0, -kno * un ** 1.5], rel=1e-9)
    assert sim.elastic_energy() == pytest.approx(0.4 * kno * un ** 2.5, rel=1e-9)


def test_rayleigh_time_step():
    table = MaterialTable([A], "hertz_mindlin")
    r = np.array([0.002, 0.001])
    mass = 4 / 3 * math.pi * r ** 3 * A.density
    g = A.young / (2 * (1 + A.poisson))
    expected = math.pi * 0.001 * math.sqrt(A.density / g) / (0.1631 * 0.25 + 0.8766)
    assert table.critical_time_step(r, mass, np.zeros(2, dtype=np.int64)) == pytest.approx(expected, rel=1e-14)


def test_spec_keys():
    hm = {"material": {"contact": "hertz_mindlin", "shear_modulus": 2.9e9, "poisson": 0.25}}
    spec = preparation_spec(hm)
    assert spec.material.young == pytest.approx(2 * 2.9e9 * 1.25, rel=1e-15)
    with pytest.raises(SpecError, match=r"material\.poisson.*0\.5"):
        preparation_spec({"material": {"contact": "hertz_mindlin", "poisson": 0.5}})
    with pytest.raises(SpecError, match=r"material\.shear_modulus.*not both"):
        preparation_spec({"material": {"contact": "hertz_mindlin", "young": 7e9, "shear_modulus": 2.9e9}})
    with pytest.raises(SpecError, match=r"material\.shear_modulus.*hertz_mindlin"):
        preparation_spec({"material": {"shear_modulus": 2.9e9}})
    with pytest.raises(SpecError, match=r"material\.contact"):
        preparation_spec({"material": {"contact": "hertz"}})
    with pytest.raises(SpecError, match="poisson"):
        MaterialTable([Material(7e9, 0.6, 30.0, 2650.0)], "hertz_mindlin")
