"""Rigid clumps: free rotation (Euler's equations), conservation, torque from member forces,
members that never touch each other, and growth."""

import math

import numpy as np
import pytest

from granulab.engine.bodies import build_bodies, random_orientations
from granulab.engine.model import Material, MaterialTable
from granulab.engine.simulation import Simulation, critical_time_step
from granulab.engine.state import WallState, rotation_matrix
from granulab.engine.templates import ClumpTemplate, particle_b

GRAINS = Material(young=1e8, poisson=0.3, friction_deg=30.0, density=2600.0, name="grains")


def clump_sim(centres, scales, templates, kind, box=((-1, -1, -1), (1, 1, 1)), orientations=None,
              damping=0.0, gravity=(0, 0, 0), dt_factor=0.2, seed=0, materials=None):
    materials = MaterialTable(materials or [GRAINS])
    centres = np.asarray(centres, dtype=float)
    if orientations is None:
        orientations = random_orientations(np.random.default_rng(seed), len(centres))
    spheres, clumps = build_bodies(centres, orientations, scales, templates, kind, materials)
    walls = WallState.box(*box)
    dt = dt_factor * critical_time_step(spheres, materials)
    return Simulation(spheres, walls, materials, dt=dt, damping=damping, gravity=gravity, clumps=clumps)


def body_frame(sim, c):
    rot = rotation_matrix(sim.clumps.ori[c])
    return rot.T @ sim.clumps.angvel[c]


def test_symmetric_top_precesses_at_the_euler_rate():
    """Torque-free axisymmetric body (I1 ≠ I2 = I3, axis 1): in the body frame ω1 stays constant and
    (ω2, ω3) turns at Ω = (I1 − I2)/I2 · ω1 (Euler's equations)."""
    sim = clump_sim([[0, 0, 0]], [0.01], [particle_b()], [0], orientations=[[1.0, 0, 0, 0]])
    c = sim.clumps
    w_body = np.array([30.0, 10.0, 0.0])  # not about a principal axis
    c.set_angular_velocity(0, w_body)
    i1, i2 = c.inertia[0, 0], c.inertia[0, 1]
    omega = (i1 - i2) / i2 * w_body[0]
    steps = int(round(0.5 * 2 * math.pi / abs(omega) / sim.dt))  # half a precession period
    sim.run(steps)
    w = body_frame(sim, 0)
    phase = omega * steps * sim.dt
    expected = np.array([30.0, 10.0 * math.cos(phase), 10.0 * math.sin(phase)])
    assert np.allclose(w, expected, atol=1e-4 * 10.0)
    # the members moved rigidly: their distance and their offsets are kept
    pos = sim.spheres.pos[np.argsort(sim.spheres.ids)]
    assert np.linalg.norm(pos[1] - pos[0]) == pytest.approx(np.ptp(sim.spheres.by_id("offset")[:, 0]), rel=1e-12)


def test_free_asymmetric_clump_conserves_angular_momentum_and_energy():
    members = [[1.0, 0, 0, 0], [0.7, 1.2, 0, 0], [0.5, 0, 1.0, 0]]  # three different moments
    t = ClumpTemplate.from_spheres(members)
    assert len(set(np.round(t.inertia, 6))) == 3
    sim = clump_sim([[0.1, -0.2, 0.05]], [0.02], [t], [0], seed=4)
    c = sim.clumps
    c.vel[0] = [0.3, -0.1, 0.2]
    c.set_angular_velocity(0, [20.0, -35.0, 12.0])  # a generic axis: the body tumbles
    # the members must move with the clump from the first step
    c.place_members(sim.spheres)

    def momentum_from_state():
        rot = rotation_matrix(c.ori[0])
        return rot @ (c.inertia[0] * (rot.T @ c.angvel[0]))

    l0 = momentum_from_state()
    e0 = sim.kinetic_energy()
    w0 = c.angvel[0].copy()
    sim.run(4000)
    assert not np.allclose(c.angvel[0], w0, rtol=0.05)  # ω itself wanders (tumbling)
    assert np.allclose(momentum_from_state(), l0, rtol=0, atol=2e-3 * np.linalg.norm(l0))
    assert sim.kinetic_energy() == pytest.approx(e0, rel=2e-3)
    # the centre of mass moves uniformly
    assert np.allclose(c.pos[0], [0.1, -0.2, 0.05] + np.array([0.3, -0.1, 0.2]) * 4000 * sim.dt, atol=1e-12)


def test_energy_error_shrinks_with_the_time_step():
    t = ClumpTemplate.from_spheres([[1.0, 0, 0, 0], [0.7, 1.2, 0, 0], [0.5, 0, 1.0, 0]])
    errors = []
    for factor in (0.2, 0.1):
        sim = clump_sim([[0, 0, 0]], [0.02], [t], [0], seed=4, dt_factor=factor)
        sim.clumps.set_angular_velocity(0, [20.0, -35.0, 12.0])
        e0 = sim.kinetic_energy()
        sim.run(int(round(800 / factor)))
        errors.append(abs(sim.kinetic_energy() / e0 - 1))
    assert errors[1] < 0.5 * errors[0]


def test_wall_force_on_one_member_gives_the_clump_its_torque():
    """A two-sphere clump lying along x, one member pressed into the floor: the clump's force is the
    member's wall force and its torque (x_m − X) × F."""
    t = particle_b()
    r = 0.01 * t.radii[0]
    tilt = math.radians(10)  # rotate about y so that the +x member is lower
    q = [math.cos(tilt / 2), 0.0, math.sin(tilt / 2), 0.0]
    sim = clump_sim([[0, 0, 0]], [0.01], [t], [0], orientations=[q])
    pos = sim.spheres.pos
    low = int(np.argmin(pos[:, 2]))
    floor = sim.walls.index("z-")
    sim.walls.pos[floor] = pos[low, 2] - 0.9 * r  # overlap 0.1 r with the lower member only
    sim.rebuild()
    x_member = sim.spheres.pos[low].copy()
    sim.run(1)
    f_member = -sim.wall_contact_force[low, floor]  # the wall's force on the member
    c = sim.clumps
    assert f_member[2] > 0 and np.allclose(c.force[0], f_member, rtol=1e-14)
    expected = np.cross(x_member - np.array([0, 0, 0]), f_member)
    assert np.allclose(c.torque[0], expected, rtol=1e-12, atol=1e-15 * np.abs(expected).max())
    assert abs(c.torque[0, 1]) > 0


def test_members_of_one_clump_are_never_neighbours():
    rng = np.random.default_rng(2)
    n = 60
    centres = rng.uniform(-0.08, 0.08, (n, 3))
    sim = clump_sim(centres, np.full(n, 0.01), [particle_b()], np.zeros(n, dtype=int),
                    box=((-0.12,) * 3, (0.12,) * 3), seed=2)
    s = sim.spheres
    p = sim.neighbors.pairs
    first, second = p.first_of_pair(), p.neighbor.astype(np.int64)
    assert not np.any(s.clump[first] == s.clump[second])
    # every other overlapping pair is in the list (brute force)
    d = np.linalg.norm(s.pos[:, None] - s.pos[None], axis=2)
    i, j = np.nonzero(np.triu(d < s.radius[:, None] + s.radius[None] + sim.neighbors.skin, 1))
    keep = s.clump[i] != s.clump[j]
    listed = set(zip(first.tolist(), second.tolist()))
    assert set(zip(i[keep].tolist(), j[keep].tolist())) <= listed
    assert np.count_nonzero(~keep) == n  # each clump's own pair was left out


def test_growth_scales_clump_mass_inertia_offsets():
    sim = clump_sim([[0, 0, 0], [0.05, 0, 0]], [0.01, 0.012], [particle_b()], [0, 0], seed=1)
    c = sim.clumps
    before = dict(mass=c.mass.copy(), inertia=c.inertia.copy(), volume=c.volume.copy(),
                  offset=sim.spheres.by_id("offset"), pos=sim.spheres.by_id("pos"))
    sim.scale_radii(1.1)
    assert np.allclose(c.mass, before["mass"] * 1.1 ** 3, rtol=1e-14)
    assert np.allclose(c.volume, before["volume"] * 1.1 ** 3, rtol=1e-14)
    assert np.allclose(c.inertia, before["inertia"] * 1.1 ** 5, rtol=1e-14)
    assert np.allclose(sim.spheres.by_id("offset"), before["offset"] * 1.1, rtol=1e-14)
    # members moved away from the centre of mass with the growth
    grown = np.linalg.norm(sim.spheres.by_id("pos") - np.repeat(c.pos, 2, axis=0), axis=1)
    assert np.allclose(grown, 1.1 * np.linalg.norm(before["pos"] - np.repeat(c.pos, 2, axis=0), axis=1), rtol=1e-12)


def test_a_clump_settles_on_the_floor_under_gravity():
    """Dropped on the floor with damping, a particle-B clump comes to rest lying flat (both
    members on the floor), carrying its weight."""
    t = particle_b()
    scale = 0.01
    q = [math.cos(0.15), 0.0, math.sin(0.15), 0.0]
    box = ((-0.05, -0.05, 0.0), (0.05, 0.05, 0.1))
    sim = clump_sim([[0, 0, 0.03]], [scale], [t], [0], box=box, orientations=[q], damping=0.3,
                    gravity=(0, 0, -9.81))
    sim.run(60000)
    floor = sim.walls.index("z-")
    weight = sim.clumps.mass[0] * 9.81
    assert sim.walls.force[floor, 2] == pytest.approx(-weight, rel=1e-3)
    assert sim.walls.contacts[floor] == 2
    assert sim.kinetic_energy() < 1e-12 * weight * scale
