"""The Verlet list against brute force, and the contact history across rebuilds."""

import numpy as np
import pytest

from tests.helpers import brute_force_pairs, lattice_packing, list_pairs_by_id, make_sim, shear_by_id_pair
from granulab.engine.model import Material

GRAIN = Material(young=1e8, poisson=0.3, friction_deg=30.0, density=2600.0)


def random_packing(n, seed, box=0.1):
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.003, 0.009, n)
    pos = rng.uniform(0.01, box - 0.01, (n, 3))
    return pos, radii


def candidate_pairs_reference(sim):
    """Brute force on the positions of the last build: |xi − xj| < ri + hi + rj + hj, h the
    travel allowances (skin/2, more for fast spheres)."""
    nb = sim.neighbors
    pos = np.empty_like(nb.pos_at_build)
    pos[sim.spheres.ids] = nb.pos_at_build
    reach = np.empty_like(nb.reach)
    reach[sim.spheres.ids] = nb.reach
    return brute_force_pairs(pos, sim.spheres.by_id("radius") + reach)


@pytest.mark.parametrize("seed, n, reorder", [(1, 150, True), (2, 300, True), (3, 200, False)])
def test_candidate_pairs_equal_brute_force(seed, n, reorder):
    pos, radii = random_packing(n, seed)
    sim = make_sim(pos, radii, materials=[GRAIN], box=((0, 0, 0), (0.1, 0.1, 0.1)), reorder=reorder,
                   skin=0.002, vel=np.random.default_rng(seed).normal(0, 0.5, (n, 3)))
    ref = candidate_pairs_reference(sim)
    assert len(ref) > n  # not an empty test
    assert list_pairs_by_id(sim) == ref
    # the CSR rows are sorted with i < j (slots), no duplicates
    p = sim.neighbors.pairs
    first = p.first_of_pair()
    assert np.all(first < p.neighbor)
    assert len(set(zip(first.tolist(), p.neighbor.tolist()))) == p.size
    builds = sim.neighbors.builds
    sim.run(300)
    assert sim.neighbors.builds > builds + 2
    assert list_pairs_by_id(sim) == candidate_pairs_reference(sim)


def test_rows_longer_than_the_build_capacity():
    """A big sphere among small ones has far more candidates than a row's first-scan capacity."""
    pos, radii = random_packing(600, 9)
    radii[:] = 0.002
    pos[0], radii[0] = (0.05, 0.05, 0.05), 0.02
    sim = make_sim(pos, radii, materials=[GRAIN], box=((0, 0, 0), (0.1, 0.1, 0.1)), skin=0.002)
    p = sim.neighbors.pairs
    assert np.diff(p.row_start).max() > 48
    assert list_pairs_by_id(sim) == candidate_pairs_reference(sim)


@pytest.mark.parametrize("reorder", [True, False])
def test_a_size_ratio_of_ten_takes_finer_cells_and_finds_every_pair(reorder):
    """Radii 1 and 10 mm (a size ratio of 10): the grid takes cells smaller than the largest cut-off
    and scans several layers of them, and the list is still every pair brute force finds, before
    and after the spheres move."""
    rng = np.random.default_rng(4)
    n = 2500
    radii = np.where(rng.random(n) < 0.995, 0.001, 0.01)
    pos = rng.uniform(0.01, 0.09, (n, 3))
    sim = make_sim(pos, radii, materials=[GRAIN], box=((0, 0, 0), (0.1, 0.1, 0.1)), reorder=reorder,
                   skin=0.0004, vel=rng.normal(0, 0.5, (n, 3)))
    assert not sim.neighbors.coarse_cells
    ref = candidate_pairs_reference(sim)
    assert len(ref) > 100
    assert list_pairs_by_id(sim) == ref
    builds = sim.neighbors.builds
    sim.run(200)
    assert sim.neighbors.builds > builds
    assert list_pairs_by_id(sim) == candidate_pairs_reference(sim)


def test_near_uniform_sizes_keep_the_27_cell_scan():
    pos, radii = random_packing(300, 2)
    sim = make_sim(pos, radii, materials=[GRAIN], box=((0, 0, 0), (0.1, 0.1, 0.1)), skin=0.002)
    assert sim.neighbors.coarse_cells


def test_active_contacts_equal_brute_force_overlaps():
    pos, radii = random_packing(250, 4)
    sim = make_sim(pos, radii, materials=[GRAIN], box=((0, 0, 0), (0.1, 0.1, 0.1)), skin=0.001,
                   vel=np.random.default_rng(4).normal(0, 0.5, (250, 3)))
    for _ in range(4):
        sim.run(37)
        # forces of the next step are computed from these positions and wall positions
        before = sim.spheres.by_id("pos")
        walls_before = sim.walls.pos.copy()
        sim.run(1)
        ref = brute_force_pairs(before, sim.spheres.by_id("radius"), strict=False)
        assert len(ref) > 20
        assert list_pairs_by_id(sim, active_only=True) == ref
        r = sim.spheres.by_id("radius")
        gaps = sim.walls.side[None, :] * (before[:, sim.walls.axis] - walls_before[None, :]) - r[:, None]
        active = np.empty_like(sim.wall_active)
        active[sim.spheres.ids] = sim.wall_active
        assert np.array_equal(active.astype(bool), gaps <= 0)
        assert np.array_equal(sim.walls.contacts, (gaps <= 0).sum(axis=0))
    assert sim.neighbors.builds > 3


def shearing_sim(skin, reorder, seed=8):
    """A frictional packing compressed by the z walls and squeezed sideways by the x walls."""
    pos, radii, lo, hi = lattice_packing(5, 4, 5, radius=0.01, spread=0.05, overlap=0.004, seed=seed)
    sim = make_sim(pos, radii, materials=[GRAIN], box=(lo, hi), skin=skin, reorder=reorder, damping=0.1,
                   vel=np.random.default_rng(seed).normal(0.0, 0.05, pos.shape))
    sim.walls.vel[sim.walls.index("z-")] = 1.0
    sim.walls.vel[sim.walls.index("z+")] = -1.0
    sim.walls.vel[sim.walls.index("x+")] = -1.0
    return sim


@pytest.fixture(scope="module")
def history_runs():
    runs = {}
    for name, skin, reorder in (("tiny skin", 2e-5, True), ("huge skin", 0.05, True), ("no reorder", 2e-5, False)):
        sim = shearing_sim(skin, reorder)
        sim.run(400)
        runs[name] = sim
    return runs


def test_history_survives_rebuilds_and_reordering(history_runs):
    ref = history_runs["huge skin"]
    assert ref.neighbors.builds == 1
    assert history_runs["tiny skin"].neighbors.builds > 100
    assert history_runs["no reorder"].neighbors.builds > 100
    # shear forces matter here: contacts both sticking and sliding
    p = ref.neighbors.pairs
    on = p.active.astype(bool)
    fs = np.linalg.norm(p.shear[on], axis=1)
    limit = np.tan(np.radians(30.0)) * p.stiffness[on, 0] * p.overlap[on]
    sliding = fs >= limit * (1 - 1e-12)
    sticking = (fs > 0) & (fs < 0.99 * limit)
    assert sliding.sum() >= 5 and sticking.sum() >= 5
    r = ref.spheres.radius.mean()
    for name in ("tiny skin", "no reorder"):
        sim = history_runs[name]
        assert np.abs(sim.spheres.by_id("pos") - ref.spheres.by_id("pos")).max() < 1e-9 * r
        scale = np.abs(ref.walls.force).max()
        assert np.abs(sim.walls.force - ref.walls.force).max() < 1e-9 * scale
        a, b = shear_by_id_pair(sim), shear_by_id_pair(ref)
        assert a.keys() == b.keys()
        fmax = max(np.linalg.norm(v) for v in b.values())
        assert max(np.linalg.norm(a[k] - b[k]) for k in b) < 1e-9 * fmax


def test_losing_history_would_be_detected():
    """Sanity check of the test above: a run whose shear history is wiped at a rebuild differs."""
    ref, wiped = shearing_sim(0.05, True), shearing_sim(0.05, True)
    ref.run(200)
    wiped.run(200)
    wiped.neighbors.pairs.shear[:] = 0.0
    ref.run(200)
    wiped.run(200)
    r = ref.spheres.radius.mean()
    assert np.abs(wiped.spheres.by_id("pos") - ref.spheres.by_id("pos")).max() > 1e-6 * r


def flip_sim():
    """Random, overlapping, spinning spheres: many frictional contacts in random directions."""
    pos, radii = random_packing(300, 4, box=0.08)
    rng = np.random.default_rng(4)
    return make_sim(pos, radii, materials=[GRAIN], box=((0, 0, 0), (0.08, 0.08, 0.08)), skin=0.001,
                    vel=rng.normal(0, 0.5, (300, 3)), angvel=rng.normal(0, 50, (300, 3)))


def test_shear_force_kept_when_pair_order_flips():
    sim, twin = flip_sim(), flip_sim()
    sim.run(200)
    twin.run(200)
    before = shear_by_id_pair(sim)
    slot_of = np.empty_like(sim.spheres.ids)
    slot_of[sim.spheres.ids] = np.arange(sim.spheres.count)
    order_before = {k: slot_of[k[0]] < slot_of[k[1]] for k in before}
    # a different cell size gives a different cell order: force a rebuild with it
    sim.neighbors.skin = 0.007
    sim.rebuild()
    slot_of[sim.spheres.ids] = np.arange(sim.spheres.count)
    flipped = [k for k in before if (slot_of[k[0]] < slot_of[k[1]]) != order_before[k]]
    assert len(flipped) >= 20
    assert all(np.linalg.norm(before[k]) > 0 for k in flipped)
    after = shear_by_id_pair(sim)
    assert after.keys() == before.keys()
    for k in before:
        assert np.array_equal(after[k], before[k])
    # the wall contact history moves with the spheres too
    ws_sim = np.empty_like(sim.wall_shear)
    ws_sim[sim.spheres.ids] = sim.wall_shear
    ws_twin = np.empty_like(twin.wall_shear)
    ws_twin[twin.spheres.ids] = twin.wall_shear
    assert np.array_equal(ws_sim, ws_twin) and np.abs(ws_twin).max() > 0
    # and the run goes on as if nothing had happened
    sim.neighbors.skin = 0.001
    sim.run(100)
    twin.run(100)
    r = sim.spheres.radius.mean()
    assert np.abs(sim.spheres.by_id("pos") - twin.spheres.by_id("pos")).max() < 1e-9 * r


def test_wall_history_cleared_when_wall_leaves_candidates():
    """A sphere that leaves a wall beyond its candidates' reach within one step keeps no wall contact.

    With a skin smaller than a step's displacement the (sphere, wall) pair drops out of the wall
    candidate list at the rebuild while its history still says 'in contact': the contact is then
    counted by contact_count() and, when the sphere comes back, starts from the stale shear force.
    """
    sim = shearing_sim(2e-6, True)
    for _ in range(100):
        sim.run(1)
        nb, s, w = sim.neighbors, sim.spheres, sim.walls
        gap = w.side[None, :] * (s.pos[:, w.axis] - w.pos[None, :]) - s.radius[:, None]
        # beyond the wall candidates' reach (travel allowance h_i + the walls' skin/2)
        stale = sim.wall_active.astype(bool) & (gap > nb.reach[:, None] + 0.5 * nb.skin)
        if stale.any():
            break
    assert not stale.any(), (f"step {sim.step}: {int(stale.sum())} wall contacts still active beyond the candidates' reach, "
                             f"shear {sim.wall_shear[stale][0]}")


def test_history_runs_agree_with_a_skin_below_the_step_displacement():
    ref, tiny = shearing_sim(0.05, True), shearing_sim(2e-6, True)
    ref.run(200)
    tiny.run(200)
    r = ref.spheres.radius.mean()
    assert np.abs(tiny.spheres.by_id("pos") - ref.spheres.by_id("pos")).max() < 1e-9 * r


def test_measures_unchanged_by_a_rebuild():
    """elastic_energy(), unbalanced_force() describe the state; a rebuild does not change the state."""
    sim = shearing_sim(0.05, True)
    sim.run(100)
    assert sim.neighbors.builds == 1
    before = sim.elastic_energy(), sim.unbalanced_force(), sim.contact_count()
    sim.rebuild()
    after = sim.elastic_energy(), sim.unbalanced_force(), sim.contact_count()
    assert after[2] == before[2]
    assert after[0] == pytest.approx(before[0], rel=1e-12)
    assert after[1] == pytest.approx(before[1], rel=1e-12)
