"""A sphere resting on the z- wall under gravity with damping settles at Fwall = m·g, un = m·g/kn."""


import numpy as np
import pytest

from tests.helpers import make_sim
from granulab.engine.model import Material

G = 9.81


@pytest.mark.parametrize("radius, young_wall", [(0.01, 1e8), (0.005, 3e8)])
def test_resting_sphere_wall_force_and_overlap(radius, young_wall):
    grain = Material(young=1e8, poisson=0.3, friction_deg=30.0, density=2600.0)
    wall = Material(young=young_wall, poisson=0.3, friction_deg=30.0, density=0.0)
    # dropped from just touching, with a little sideways speed
    sim = make_sim([(0.0, 0.0, radius)], [radius], materials=[grain, wall], wall_material=1,
                   box=((-1.0, -1.0, 0.0), (1.0, 1.0, 1.0)), dt_factor=0.3, damping=0.3,
                   gravity=(0.0, 0.0, -G), vel=[(1e-3, 0.0, 0.0)])
    sim.run(20000)
    m = sim.spheres.mass[0]
    kn = 2 * (grain.young * radius) * (young_wall * radius) / (grain.young * radius + young_wall * radius)
    f = sim.walls.force[sim.walls.index("z-")]
    assert f[2] == pytest.approx(-m * G, rel=1e-6)
    assert abs(f[0]) < 1e-6 * m * G and f[1] == 0.0
    overlap = radius - sim.spheres.pos[0, 2]
    assert overlap == pytest.approx(m * G / kn, rel=1e-6)
    assert sim.elastic_energy() == pytest.approx(0.5 * (m * G) ** 2 / kn, rel=1e-5)
    others = [w for w in range(6) if w != sim.walls.index("z-")]
    assert np.all(sim.walls.force[others] == 0.0)
