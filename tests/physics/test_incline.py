"""A sphere on a slope (tilted gravity on the z- wall): rolls without slipping iff tanθ ≤ 7/2·μ."""

import math

import numpy as np
import pytest

from tests.helpers import make_sim
from granulab.engine.model import Material

G = 9.81
PHI = 10.0  # friction angle of sphere and wall [degree]
MU = math.tan(math.radians(PHI))
R = 0.01


def roll(theta):
    mat = Material(young=1e8, poisson=0.5, friction_deg=PHI, density=2600.0)
    gravity = (G * math.sin(theta), 0.0, -G * math.cos(theta))
    m = 4.0 / 3.0 * math.pi * R ** 3 * 2600.0
    kn = mat.young * R  # sphere against a wall of the same material
    z0 = R - m * G * math.cos(theta) / kn  # static overlap
    sim = make_sim([(0.0, 0.0, z0)], [R], materials=[mat], box=((-1.0, -1.0, 0.0), (1.0, 1.0, 1.0)),
                   dt_factor=0.3, gravity=gravity)
    rec = []
    sim.add_updater(lambda s: rec.append((s.time, s.spheres.vel[0, 0], s.spheres.angvel[0, 1],
                                          s.spheres.pos[0, 2])), every=50)
    sim.run(int(0.1 / sim.dt))
    t, vx, wy, z = np.array(rec).T
    return sim, t, vx, wy, z


@pytest.mark.parametrize("factor", [0.5, 0.8])
def test_rolls_without_slipping_below_threshold(factor):
    theta = math.atan(factor * 3.5 * MU)
    sim, t, vx, wy, z = roll(theta)
    assert sim.walls.contacts[sim.walls.index("z-")] == 1
    slip = vx - R * wy  # velocity of the contact point along x (ω × (−r·ez))
    late = t > 0.02
    assert np.max(np.abs(slip[late])) < 5e-3 * vx[-1]
    accel = np.polyfit(t[late], vx[late], 1)[0]
    assert accel == pytest.approx(5.0 / 7.0 * G * math.sin(theta), rel=2e-3)
    # ω follows v/r: α = (5/7)·g·sinθ / r
    assert np.polyfit(t[late], wy[late], 1)[0] == pytest.approx(5.0 / 7.0 * G * math.sin(theta) / R, rel=2e-3)


@pytest.mark.parametrize("factor", [1.25, 2.0])
def test_slips_above_threshold(factor):
    theta = math.atan(factor * 3.5 * MU)
    sim, t, vx, wy, z = roll(theta)
    late = t > 0.02
    slip = vx - R * wy
    # the contact slides forward and the slip grows at g·(sinθ − 7/2·μ·cosθ)
    assert np.all(slip[late] > 0)
    slip_rate = np.polyfit(t[late], slip[late], 1)[0]
    assert slip_rate == pytest.approx(G * (math.sin(theta) - 3.5 * MU * math.cos(theta)), rel=5e-3)
    accel = np.polyfit(t[late], vx[late], 1)[0]
    assert accel == pytest.approx(G * (math.sin(theta) - MU * math.cos(theta)), rel=2e-3)
    # Coulomb: the tangential wall force is μ times the normal one
    f = sim.walls.force[sim.walls.index("z-")]
    assert f[2] < 0 < f[0]  # the sphere presses down and drags the wall forward
    assert f[0] / -f[2] == pytest.approx(MU, rel=1e-9)
