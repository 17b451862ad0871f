"""The cylinder wall (the inside of a circular cylinder, kernels.wall_geometry): known answers.

* a sphere bouncing off it radially: the linear law's contact duration π·sqrt(m/kn), restitution 1;
* a frictionless sphere circling inside it: the wall's normal force is the centripetal m·v²/ρ;
* a sliding sphere inside it ends rolling at 5/7 of its speed, as on a plane (m·v + I·ω/r is
  kept by the friction force), though its contact normal turns all the way round;
* rings of spheres pressed against it: each contact force is the law's kn·un along the radius (a
  brute-force twin in numpy), and the wall's outward normal force their sum;
* a sample file keeps the cylinder and its contacts' turning normals: a reloaded run continues
  bit for bit.
"""

import math

import numpy as np
import pytest

from granulab.engine.model import Material
from granulab.engine.state import WallState
from granulab.io.samples import load_sample, save_sample
from tests.helpers import make_sim

R, H = 0.1, 0.2
SMOOTH = Material(young=1e8, poisson=0.3, friction_deg=0.0, density=2600.0, name="smooth")
ROUGH = Material(young=1e8, poisson=0.3, friction_deg=30.0, density=2600.0, name="rough")


def one_sphere(material, pos, vel, r=0.01, dt_factor=0.05):
    walls = WallState.cylinder_cell(R, H)
    return make_sim([pos], [r], materials=[material], walls=walls, vel=[vel], dt_factor=dt_factor)


def tangential_speed(sim):
    p, v = sim.spheres.pos[0], sim.spheres.vel[0]
    rho = math.hypot(p[0], p[1])
    return (-p[1] * v[0] + p[0] * v[1]) / rho, rho


@pytest.mark.parametrize("angle_deg", [0.0, 37.0, 135.0])
def test_radial_bounce_lasts_as_the_linear_law_says(angle_deg):
    r, speed = 0.01, 0.05
    direction = np.array([math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg)), 0.0])
    sim = one_sphere(SMOOTH, (R - r - 2e-4) * direction + [0, 0, 0.1], speed * direction, r=r, dt_factor=0.02)
    touching = []
    sim.add_updater(lambda s: touching.append(int(s.walls.contacts[2])), every=1)
    m, kn = sim.spheres.mass[0], SMOOTH.young * r  # the wall as a sphere of the same radius: kn = E·r
    sim.run(int((2e-4 / speed + 2 * math.pi * math.sqrt(m / kn)) / sim.dt))
    on = np.flatnonzero(touching)
    assert on.size and np.all(np.diff(on) == 1) and touching[-1] == 0
    assert abs(on.size - math.pi * math.sqrt(m / kn) / sim.dt) <= 2.0
    v = sim.spheres.vel[0]
    assert np.dot(v, direction) == pytest.approx(-speed, rel=1e-3)  # back along the radius, as fast
    assert np.linalg.norm(v - np.dot(v, direction) * direction) < 1e-9 * speed


def test_frictionless_sphere_circling_inside_is_held_by_the_centripetal_force():
    r, v0 = 0.01, 0.5
    m = SMOOTH.density * 4 / 3 * math.pi * r ** 3
    rho = R - r + m * v0 ** 2 / (R - r) / (SMOOTH.young * r)  # at the overlap the centripetal force needs
    sim = one_sphere(SMOOTH, (rho, 0.0, 0.1), (0.0, v0, 0.0), r=r)
    forces, needed = [], []

    def sample(s):
        vt, at = tangential_speed(s)
        forces.append(s.walls.normal_force[2])
        needed.append(s.spheres.mass[0] * vt ** 2 / at)

    sim.add_updater(sample, every=1)
    sim.run(int(2 * math.pi * (R - r) / v0 / sim.dt))  # one turn
    assert sim.neighbors.builds > 20  # the contact crosses rebuilds of its candidates
    vt, at = tangential_speed(sim)
    assert vt == pytest.approx(v0, rel=1e-6)
    assert at == pytest.approx(rho, rel=1e-6)
    assert np.mean(forces) == pytest.approx(np.mean(needed), rel=1e-3)
    assert min(forces) > 0  # never lost the wall
    # the force on the wall points outwards along the radius (of the step's start: within a step's turn)
    outward = sim.spheres.pos[0, :2] / at
    assert np.allclose(sim.walls.force[2, :2], sim.walls.normal_force[2] * outward, rtol=0,
                       atol=1e-4 * sim.walls.normal_force[2])


def test_sliding_sphere_inside_ends_rolling_at_five_sevenths_of_its_speed():
    r, v0 = 0.01, 0.5
    sim = one_sphere(ROUGH, (R - r, 0.0, 0.1), (0.0, v0, 0.0), r=r)
    sim.run(int(0.5 * 2 * math.pi * (R - r) / v0 / sim.dt))  # half a turn: rolling long before
    vt, _ = tangential_speed(sim)
    assert vt == pytest.approx(5.0 / 7.0 * v0, rel=2e-3)
    # rolling: the contact point is at rest, ω = −v/r about the axis (the wall is concave)
    assert sim.spheres.angvel[0, 2] * r == pytest.approx(-vt, rel=2e-3)
    assert abs(sim.spheres.vel[0, 2]) < 1e-12 and np.all(np.abs(sim.spheres.angvel[0, :2]) < 1e-9)


def packed_cylinder(seed=3, speed=0.03):
    """Three layers of spheres in rings inside the cylinder (about 200), the outer ring
    overlapping it by up to 1 % of a radius, moving at random (normal velocity components of
    standard deviation ``speed`` [m/s])."""
    rng = np.random.default_rng(seed)
    r = 0.01
    pos, radii = [], []
    for level in range(3):
        for ring_rho, count in ((R - r, 26), (R - 3.05 * r, 20), (R - 5.1 * r, 13), (R - 7.15 * r, 7), (0.0, 1)):
            phase = rng.uniform(0, 2 * math.pi)
            for k in range(count):
                a = r * rng.uniform(0.97, 1.0)
                rho = ring_rho + (r - a) + (rng.uniform(0, 0.01) * r if ring_rho == R - r else 0.0)
                angle = phase + 2 * math.pi * k / count
                pos.append((rho * math.cos(angle), rho * math.sin(angle), r * (1.2 + 2.1 * level)))
                radii.append(a)
    vel = rng.normal(0.0, speed, (len(pos), 3))
    return make_sim(pos, radii, materials=[ROUGH], walls=WallState.cylinder_cell(R, H), vel=vel, dt_factor=0.3,
                    damping=0.3)


def test_packing_against_the_cylinder_matches_a_brute_force_twin():
    sim = packed_cylinder()
    sim.spheres.vel[:] = 0.0
    sim.run(1)  # from rest: every contact force is the normal spring's
    w = sim.walls.cylinder
    pos, radius = sim.spheres.pos, sim.spheres.radius
    # (the force of step 1 is computed from the positions before the step's move)
    before = pos - sim.spheres.vel * sim.dt
    offset = before[:, :2] - sim.walls.centre[w, :2]
    rho = np.hypot(offset[:, 0], offset[:, 1])
    un = radius - (sim.walls.pos[w] - rho)
    on = un >= 0
    assert on.sum() > 40
    force = sim.wall_contact_force[:, w]  # per sphere slot, on the wall
    expected = np.zeros_like(force)
    kn = ROUGH.young * radius  # the wall as a sphere of the same radius
    expected[on, :2] = (kn[on] * un[on])[:, None] * offset[on] / rho[on, None]
    assert np.allclose(force, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
    assert sim.walls.normal_force[w] == pytest.approx(np.sum(kn[on] * un[on]), rel=1e-12)
    assert sim.walls.contacts[w] == on.sum()


def test_cylinder_sample_reloads_and_continues_bit_for_bit(tmp_path):
    sim = packed_cylinder(speed=0.005)
    sim.walls.vel[sim.walls.index("r")] = -1.0  # closing in fast, the grains jam and slide along it
    sim.walls.vel[sim.walls.index("z+")] = -0.5
    sim.run(600)
    assert sim.walls.contacts[sim.walls.index("r")] > 20 and np.count_nonzero(sim.neighbors.wall_shear) > 20
    save_sample(tmp_path / "cylinder.h5", sim)
    loaded, _ = load_sample(tmp_path / "cylinder.h5")
    assert loaded.walls.cylinder == sim.walls.cylinder and np.array_equal(loaded.walls.kind, sim.walls.kind)
    builds = sim.neighbors.builds
    sim.run(200)
    loaded.run(200)
    assert sim.neighbors.builds > builds
    for name in ("pos", "vel", "angvel", "ori"):
        assert np.array_equal(sim.spheres.by_id(name), loaded.spheres.by_id(name)), name
    assert np.array_equal(sim.walls.normal_force, loaded.walls.normal_force)
    assert np.array_equal(sim.walls.pos, loaded.walls.pos)


def test_cylinder_cell_geometry_and_its_errors():
    from granulab.engine.state import SphereState, check_inside_walls, wall_distances
    from granulab.engine.model import MaterialTable
    from granulab.errors import SpecError

    walls = WallState.cylinder_cell(0.05, 0.1, centre=(0.01, -0.02))
    assert walls.index("r") == walls.cylinder == 2 and walls.index("z+") == 1
    size = walls.extent()
    assert size[2] == 0.1 and size[0] == size[1] == pytest.approx(math.sqrt(math.pi) * 0.05)
    assert walls.enclosed_volume() == pytest.approx(math.pi * 0.05 ** 2 * 0.1, rel=1e-14)
    points = np.array([[0.01, -0.02, 0.05], [0.05, -0.02, 0.03], [0.01, 0.04, 0.09]])
    assert np.allclose(wall_distances(points, walls, 2), [0.05, 0.01, -0.01])
    assert np.allclose(wall_distances(points, walls, 1), [0.05, 0.07, 0.01])
    spheres = SphereState.create(points, [0.001] * 3, MaterialTable([SMOOTH]))
    with pytest.raises(SpecError, match="cylinder wall of radius 0.05 m"):
        check_inside_walls(spheres, walls)
    with pytest.raises(SpecError, match="no cylinder here"):
        WallState.box((0, 0, 0), (1, 1, 1)).index("r")
    with pytest.raises(SpecError, match="radius > 0"):
        WallState.cylinder_cell(-1.0, 0.1)


def test_the_cylinders_contact_stiffness_is_what_its_servo_sizes_a_move_by():
    sim = packed_cylinder()
    sim.spheres.vel[:] = 0.0
    sim.run(1)
    w = sim.walls.cylinder
    touching = sim.wall_active[:, w].astype(bool)
    assert touching.sum() > 40
    assert sim.wall_stiffness()[w] == pytest.approx(np.sum(ROUGH.young * sim.spheres.radius[touching]), rel=1e-12)
