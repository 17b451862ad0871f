"""Radius changes: the growth rule of internal compaction and the rebuild on radius change."""

import numpy as np
import pytest

from tests.helpers import brute_force_pairs, lattice_packing, list_pairs_by_id, make_sim
from granulab.errors import SpecError


def settled_sim(spread=0.01, overlap=0.02):
    """A small lattice packing after 50 damped steps (dense: every lattice neighbour in contact)."""
    pos, radii, lo, hi = lattice_packing(4, 4, 4, radius=0.01, spread=spread, overlap=overlap, seed=2)
    sim = make_sim(pos, radii, box=(lo, hi), damping=0.3)
    sim.run(50)
    return sim


def test_scale_radii_scales_mass_inertia_and_existing_stiffness():
    sim = settled_sim()
    m = 1.02
    before = {name: sim.spheres.by_id(name) for name in ("radius", "mass", "inertia")}
    p = sim.neighbors.pairs
    old_ids = sim.spheres.ids
    stiff = {}
    for k in np.flatnonzero(p.active):
        i = int(np.searchsorted(p.row_start, k, side="right") - 1)
        a, b = int(old_ids[i]), int(old_ids[p.neighbor[k]])
        stiff[(min(a, b), max(a, b))] = p.stiffness[k].copy()
    assert len(stiff) > 20
    sim.scale_radii(m)
    assert np.allclose(sim.spheres.by_id("radius"), before["radius"] * m, rtol=1e-15)
    assert np.allclose(sim.spheres.by_id("mass"), before["mass"] * m ** 3, rtol=1e-14)
    assert np.allclose(sim.spheres.by_id("inertia"), before["inertia"] * m ** 5, rtol=1e-14)
    p, ids = sim.neighbors.pairs, sim.spheres.ids
    seen = 0
    for k in np.flatnonzero(p.active):
        i = int(np.searchsorted(p.row_start, k, side="right") - 1)
        a, b = int(ids[i]), int(ids[p.neighbor[k]])
        key = (min(a, b), max(a, b))
        if key in stiff:
            assert p.stiffness[k] == pytest.approx(stiff[key] * m, rel=1e-14)
            seen += 1
    assert seen == len(stiff)  # growth keeps every contact


def test_growth_finds_the_new_contacts():
    sim = settled_sim(spread=0.05, overlap=0.002)  # loose: growth closes gaps
    sim.scale_radii(1.05)
    sim.run(1)  # the step's contacts are those of the positions it started from
    pos, r = sim.spheres.by_id("pos"), sim.spheres.by_id("radius")
    overlapping = brute_force_pairs(pos, r)
    assert len(overlapping) > len(brute_force_pairs(pos, r / 1.05))  # growth made new contacts
    assert list_pairs_by_id(sim) >= overlapping


def test_radius_change_by_assignment_triggers_a_rebuild():
    sim = settled_sim()
    builds = sim.neighbors.builds
    sim.spheres.radius *= 1.05
    sim.run(1)
    assert sim.neighbors.builds == builds + 1
    pos, r = sim.spheres.by_id("pos"), sim.spheres.by_id("radius")
    assert list_pairs_by_id(sim) >= brute_force_pairs(pos, r)


def test_shrinking_below_the_time_step_is_refused():
    sim = settled_sim()
    factor = 0.5 * sim.dt / sim.dt_critical
    with pytest.raises(SpecError, match="factor"):
        sim.scale_radii(factor)
    with pytest.raises(SpecError, match="factor"):
        sim.scale_radii(-1.0)


def test_small_growth_steps_keep_the_lists_until_the_skin_is_used():
    """Growth closes gaps like motion does: the list survives small growth steps, is rebuilt when
    growth and displacement use up half the skin, and never misses a contact."""
    sim = settled_sim(spread=0.05, overlap=0.002)
    sim.spheres.vel[:] = 0.0  # still spheres: only growth uses up the skin
    sim.spheres.angvel[:] = 0.0
    sim.rebuild()
    builds = sim.neighbors.builds
    skin = sim.neighbors.skin
    quiet_steps = 0
    for _ in range(80):
        sim.scale_radii(1.0 + 0.02 * skin / sim.spheres.radius.max())  # ~1 % of the skin per step
        before = sim.spheres.by_id("pos")
        r = sim.spheres.by_id("radius")
        b = sim.neighbors.builds
        sim.run(1)
        quiet_steps += sim.neighbors.builds == b
        assert list_pairs_by_id(sim, active_only=True) == brute_force_pairs(before, r, strict=False)
    assert quiet_steps >= 60  # small growth steps do not rebuild at once
    assert sim.neighbors.builds > builds  # but growth does use up the skin
