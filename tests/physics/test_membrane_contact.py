"""Sphere–membrane contact in a Simulation: force and point against geometry, no double count,
and a membrane pressed on a rigid block transmits exactly the applied pressure."""

import math

import numpy as np
import pytest

from granulab.engine.model import pair_stiffness
from granulab.engine.membrane import Sheet, assemble, planar_sheet, sleeve, strip_mesh
from granulab.engine.model import Material, MaterialTable
from granulab.engine.simulation import Simulation
from granulab.engine.state import SphereState, WallState

GRAIN = Material(young=1e8, poisson=0.3, friction_deg=30.0, density=2600.0, name="grains")
SMOOTH = Material(young=1e8, poisson=0.3, friction_deg=0.0, density=0.0, name="membrane")
HEAVY = 1e30  # node mass [kg]: a membrane that does not move in the test's few steps


def simulation(positions, radii, membrane, box=((-1, -1, -1), (1, 1, 1)), fixed=False, damping=0.0, dt=None):
    materials = MaterialTable([GRAIN, SMOOTH])
    spheres = SphereState.create(positions, radii, materials, 0)
    spheres.fixed[:] = fixed
    walls = WallState.box(*box, material_index=1)
    if dt is None:
        dt = 0.1 * float(np.min(spheres.radius / np.sqrt(GRAIN.young / GRAIN.density)))
    sim = Simulation(spheres, walls, materials, dt=dt, damping=damping, skin=0.2 * float(np.mean(radii)))
    membrane.material = 1
    membrane.region = np.array([walls.index("y-"), walls.index("y+"), walls.index("z-"), walls.index("z+")])
    sim.attach_membrane(membrane)
    return sim


def kn(r):
    return pair_stiffness(SMOOTH.young, r, SMOOTH.poisson, GRAIN.young, r, GRAIN.poisson)[0]


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def flat_irregular_sheet(rng, edge=0.01):
    """A planar sheet x = 0 with its nodes jittered in the plane (irregular triangles), randomly rotated."""
    s = planar_sheet("x+", 0.0, (-0.05, 0.05), (-0.05, 0.05), edge)
    s.pos[:, 1:] += rng.uniform(-0.2 * edge, 0.2 * edge, size=(len(s.pos), 2))
    rot = random_rotation(rng)
    s.pos = s.pos @ rot.T
    return s, rot @ np.array([1.0, 0, 0])


def step_once(sim):
    sim.run(1)
    return sim.spheres.force[0].copy()


@pytest.mark.parametrize("seed", range(40))
def test_one_contact_with_a_flat_sheet_wherever_the_sphere_touches_it(seed):
    """Face, edge or vertex: the force is kn·un along the sheet's normal, from one contact, and the
    reactions on the nodes sum to its opposite."""
    rng = np.random.default_rng(seed)
    sheet, normal = flat_irregular_sheet(rng)
    m = assemble([sheet], HEAVY)
    r = 0.004
    # over a random point, a node or an edge midpoint of the sheet
    kind = seed % 3
    if kind == 0:
        spots = sheet.pos
    elif kind == 1:
        spots = 0.5 * (sheet.pos[m.edges[:, 0]] + sheet.pos[m.edges[:, 1]])
    else:
        spots = sheet.pos[m.tri].mean(axis=1)
    spots = spots[np.linalg.norm(spots, axis=1) < 0.025]  # well inside the sheet
    spot = spots[rng.integers(len(spots))]
    un = r * rng.uniform(0.001, 0.05)
    centre = spot + (r - un) * normal
    sim = simulation([centre], [r], m)
    force = step_once(sim)
    assert sim.membrane_contacts.contact_count() == 1
    assert force == pytest.approx(kn(r) * un * normal, rel=1e-9, abs=1e-12 * kn(r) * un)
    reaction = sim.membrane_contacts.sphere_forces(sim.membrane).sum(axis=0)
    assert reaction == pytest.approx(-force, rel=1e-9, abs=1e-12 * kn(r) * un)


def test_a_sphere_on_a_ridge_touches_the_edge_once_and_in_a_valley_both_faces():
    """Two sheets' worth of triangles folded along z: on the outside of the fold (ridge) the
    closest point is on the fold line (one contact); inside it (valley) both faces push."""
    uv, tri, _ = strip_mesh([-0.05, 0.0, 0.05], [-0.05, 0.05], 0.01, closed=False)  # a node column at y = 0
    fold = math.radians(30)
    y = uv[:, 0]
    for sign, expect in ((-1.0, 1), (1.0, 2)):
        # ridge (sign −) or valley (sign +) along y = 0
        pos = np.column_stack([sign * np.abs(y) * math.tan(fold), uv[:, 0], uv[:, 1]])
        m = assemble([Sheet("fold", pos, tri, np.tile([1.0, 0, 0], (len(pos), 1)))], HEAVY)
        r, un = 0.004, 2e-5
        if expect == 1:
            centre = np.array([r - un, 0.0, 0.0012])  # above the ridge line x = 0
            force = step_once(simulation([centre], [r], m))
            assert force == pytest.approx([kn(r) * un, 0, 0], rel=1e-9, abs=1e-9)
        else:
            # touching both faces of the valley x = tan(30°)·|y| with overlap un each
            n1 = np.array([1.0, -math.tan(fold), 0.0]) / math.hypot(1, math.tan(fold))
            n2 = np.array([1.0, math.tan(fold), 0.0]) / math.hypot(1, math.tan(fold))
            centre = np.array([(r - un) / n1[0], 0.0, 0.0012])  # on the valley's axis: both faces at r − un
            sim = simulation([centre], [r], m)
            force = step_once(sim)
            assert sim.membrane_contacts.contact_count() == 2
            assert force == pytest.approx(kn(r) * un * (n1 + n2), rel=1e-9, abs=1e-9)


def block_shell(half, r, spacing, faces):
    """Fixed spheres (radius r, centres ``spacing`` apart, spacing << r) whose outer surfaces form
    the faces ("x" or "xy") of the block [−half, half]: flat to a ripple of
    r − sqrt(r² − spacing²/4), and right up to the block's edges, where the walls bound the region."""
    pts = []
    for axis in faces:
        a = "xyz".index(axis)
        others = [k for k in range(3) if k != a]
        # up to just inside the box's edges along a wall (a centre must be inside the walls), and
        # within the box along another membrane face (rounded corners)
        ends = [half[k] - (r if "xyz"[k] in faces else 1e-4) for k in others]
        axes = [np.linspace(-e, e, int(round(2 * e / spacing)) + 1) for e in ends]
        u, v = np.meshgrid(*axes, indexing="ij")
        for side in (-1, 1):
            p = np.zeros((u.size, 3))
            p[:, a] = side * (half[a] - r)
            p[:, others[0]], p[:, others[1]] = u.ravel(), v.ravel()
            pts.append(p)
    return np.unique(np.round(np.concatenate(pts), 12), axis=0)  # the corner columns of two faces coincide


@pytest.mark.parametrize("layout, follower", [("x faces", False), ("x faces", True), ("sleeve", True)])
def test_membrane_on_a_rigid_block_transmits_the_applied_pressure(layout, follower):
    """The membrane presses on a rigid block (a shell of fixed, overlapping spheres whose faces are
    flat to 0.2 mm); in equilibrium each face gets σ times its area."""
    r, sigma, edge = 0.005, 5e4, 0.006
    half = np.array([0.03, 0.02, 0.04])
    if layout == "x faces":
        centres = block_shell(half, r, 0.0025, "x")
        # node columns and rows on the block's edges, where the region ends
        sheets = [planar_sheet(f, s * half[0], (-half[1] - 0.02, -half[1], half[1], half[1] + 0.02),
                               (-half[2] - 0.02, -half[2], half[2], half[2] + 0.02), edge) for f, s in (("x-", -1), ("x+", 1))]
        box = (-half - [0.5, 0.0, 0.0], half + [0.5, 0.0, 0.0])
    else:
        centres = block_shell(half, r, 0.0025, "xy")
        sheets = [sleeve(-half[:2], half[:2], (-half[2] - 0.02, -half[2], half[2], half[2] + 0.02), edge)]
        box = (-half - [0.5, 0.5, 0.0], half + [0.5, 0.5, 0.0])
    # the sleeve shrinks around the block's rounded corners and wrinkles on its ripples: its springs
    # carry a part of the load round the corners as hoop forces, 1.3 % at 400 N/m, 0.15 % at 40 N/m,
    # 0.02 % at 4 N/m; the x-face sheets end on the cover plates and transmit σ·A at any stiffness
    m = assemble(sheets, node_mass=2e-5, stiffness=400.0 if layout == "x faces" else 4.0, pressure=sigma, chamfer=0.5 * edge,
                 follower=follower, inward_only=follower)
    sim = simulation(centres, np.full(len(centres), r), m, box=box, fixed=True, damping=0.5, dt=2e-6)
    if layout == "sleeve":
        sim.membrane.region[:2] = -1  # the sleeve closes the y faces itself
    sim.run(4000)
    f = sim.membrane_contacts.forces_on_spheres()
    pos = sim.spheres.pos
    # the sleeve's corner columns end on the rounded corners of the block, where the cover plates'
    # chamfer along the platens' lines lets the nodes in: 0.3 % there
    tolerance = 1e-3 if layout == "x faces" else 3e-3
    for axis in ((0,) if layout == "x faces" else (0, 1)):
        others = [k for k in range(3) if k != axis]
        area = 4 * half[others[0]] * half[others[1]]
        assert f[pos[:, axis] > 0, axis].sum() == pytest.approx(-sigma * area, rel=tolerance)
        assert f[pos[:, axis] < 0, axis].sum() == pytest.approx(sigma * area, rel=tolerance)
    assert np.abs(f[:, 2].sum()) < 1e-3 * sigma * 4 * half[1] * half[2]


def test_a_rough_sheet_held_flat_acts_as_a_rigid_wall():
    """With friction, a sphere sliding and spinning on a held flat sheet feels what it feels on a
    rigid wall in the sheet's plane (the same FrictPhys law: shear increment, twist, Coulomb cap,
    torque lever), step by step."""
    rough = Material(young=1e8, poisson=0.3, friction_deg=20.0, density=0.0, name="membrane")
    materials = MaterialTable([GRAIN, rough])
    r = 0.004
    start = np.array([r - 2e-5, 0.001, -0.002])

    def sphere():
        s = SphereState.create([start], [r], materials, 0)
        s.vel[0] = (-0.02, 0.3, -0.1)
        s.angvel[0] = (30.0, -20.0, 50.0)
        return s

    dt = 0.1 * r / math.sqrt(GRAIN.young / GRAIN.density)
    walls = WallState.box((0.0, -1, -1), (1, 1, 1), material_index=1)  # the x- wall at x = 0
    on_wall = Simulation(sphere(), walls, materials, dt=dt, skin=0.2 * r)
    box = WallState.box((-1, -1, -1), (1, 1, 1), material_index=1)
    on_sheet = Simulation(sphere(), box, materials, dt=dt, skin=0.2 * r)
    m = assemble([planar_sheet("x+", 0.0, (-0.05, 0.05), (-0.05, 0.05), 0.01)], HEAVY)
    m.material = 1
    m.region = np.array([box.index("y-"), box.index("y+"), box.index("z-"), box.index("z+")])
    on_sheet.attach_membrane(m)
    sliding = 0
    for _ in range(60):
        on_wall.run(1)
        on_sheet.run(1)
        f_wall, f_sheet = on_wall.spheres.force[0], on_sheet.spheres.force[0]
        scale = np.linalg.norm(f_wall) + 1e-30
        assert np.allclose(f_sheet, f_wall, rtol=0, atol=1e-9 * scale)
        assert np.allclose(on_sheet.spheres.torque[0], on_wall.spheres.torque[0], rtol=0, atol=1e-9 * scale * r)
        fn, ft = abs(f_wall[0]), math.hypot(f_wall[1], f_wall[2])
        sliding += fn > 0 and ft == pytest.approx(math.tan(math.radians(20.0)) * fn, rel=1e-9)
    assert on_wall.contact_count()[1] == 0 < sliding  # it slid, then left the wall
    assert on_sheet.spheres.pos[0] == pytest.approx(on_wall.spheres.pos[0], abs=1e-9 * r)
    assert on_sheet.spheres.angvel[0] == pytest.approx(on_wall.spheres.angvel[0], rel=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_candidates_built_before_the_grains_and_nodes_moved_give_the_forces_of_fresh_ones(seed):
    """The contact loop skips the closest point of a candidate when the distance at the candidates'
    build, less how far the sphere and the triangle's nodes have moved since, still exceeds r.
    Move the spheres and the nodes of a wavy sheet by up to their travel allowances after the
    build: the forces on every sphere and node equal those from candidates built at the new
    positions, so no touching pair was skipped."""
    rng = np.random.default_rng(seed)
    s = planar_sheet("x+", 0.0, (-0.05, 0.05), (-0.05, 0.05), 0.006)
    s.pos[:, 0] = 0.002 * np.sin(60 * s.pos[:, 1]) * np.cos(45 * s.pos[:, 2])  # a wavy sheet
    m = assemble([s], HEAVY)
    count, r = 300, 0.003
    spots = np.column_stack([np.zeros(count), rng.uniform(-0.035, 0.035, (count, 2))])
    spots[:, 0] = 0.002 * np.sin(60 * spots[:, 1]) * np.cos(45 * spots[:, 2])
    # centres from just touching to beyond the candidates' reach, on the sheet's inner side (x < 0)
    centres = spots - [r, 0, 0] - np.column_stack([rng.uniform(-0.3 * r, 0.6 * r, count), np.zeros((count, 2))])
    stale = simulation(centres, np.full(count, r), m)
    k = stale.membrane_contacts
    reach = stale.neighbors.reach
    for array, allowance in ((stale.spheres.pos, reach), (stale.membrane.node_pos, k.node_reach)):
        step = rng.normal(size=array.shape)
        step *= (allowance * rng.uniform(0.0, 0.99, len(array)) / np.linalg.norm(step, axis=1))[:, None]
        array += step
    fresh = simulation(stale.spheres.by_id("pos"), np.full(count, r), assemble([s], HEAVY))
    fresh.membrane.node_pos[:] = stale.membrane.node_pos
    fresh.rebuild()
    for sim in (stale, fresh):
        sim._advance(1)
    touching = fresh.membrane_contacts.contact_count()
    assert touching > 30 and stale.membrane_contacts.contact_count() == touching
    force_stale = stale.membrane_contacts.forces_on_spheres()[np.argsort(stale.spheres.ids)]
    force_fresh = fresh.membrane_contacts.forces_on_spheres()[np.argsort(fresh.spheres.ids)]
    assert np.array_equal(force_stale, force_fresh)
    # (summed over the spheres in slot order, which the builds at other positions set differently)
    node_stale = stale.membrane_contacts.sphere_forces(stale.membrane)
    node_fresh = fresh.membrane_contacts.sphere_forces(fresh.membrane)
    assert np.allclose(node_stale, node_fresh, rtol=1e-12, atol=1e-12 * np.abs(node_fresh).max())
    # the skip test was used: many candidates within reach at the build were apart after the move
    assert np.count_nonzero((k.region < 0) & (k.dist < r + reach.max() + k.node_reach.max())) > 20
