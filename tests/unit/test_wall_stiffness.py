"""A wall's contact stiffness (what the stress servo sizes its move by) against the sum written
out over every sphere: kn = 2·E1·r·E2·r/(E1·r + E2·r) under the linear law, 3/2·kno·√un under
Hertz–Mindlin."""

import numpy as np
import pytest

from granulab.engine.model import Material, hertz_constants, pair_stiffness
from tests.helpers import lattice_packing, make_sim

GRAIN = Material(young=7e8, poisson=0.25, friction_deg=30.0, density=2650.0, name="grain")
WALL = Material(young=2e9, poisson=0.3, friction_deg=0.0, density=2650.0, name="wall")


def by_hand(sim):
    """Σ over spheres touching wall w of dFn/dun, each sphere and overlap written out."""
    s, w, m = sim.spheres, sim.walls, sim.materials
    out = np.zeros(w.count)
    for k in range(w.count):
        for i in range(s.count):
            if not sim.wall_active[i, k]:
                continue
            r, mw, ms = s.radius[i], w.material[k], s.material[i]
            un = r - w.side[k] * (s.pos[i, w.axis[k]] - w.pos[k])
            if m.contact == "linear":
                out[k] += pair_stiffness(m.young[mw], r, m.poisson[mw], m.young[ms], r, m.poisson[ms])[0]
            else:
                out[k] += 1.5 * hertz_constants(m.young[mw], r, m.poisson[mw], m.young[ms], r, m.poisson[ms])[0] \
                    * np.sqrt(un)
    return out


@pytest.mark.parametrize("contact", ["linear", "hertz_mindlin"])
def test_wall_stiffness_is_the_sum_over_its_contacts(contact):
    pos, radii, lo, hi = lattice_packing(4, 4, 5, overlap=0.004, seed=2)
    inset = 0.1 * radii.min()  # the walls pressed into the outer layers
    sim = make_sim(pos, radii, materials=[GRAIN, WALL], material_index=0, box=(lo + inset, hi - inset),
                   wall_material=1, contact=contact)
    sim.run(1)
    assert np.all(np.count_nonzero(sim.wall_active, axis=0) >= 5)  # every wall has contacts
    expected = by_hand(sim)
    assert np.all(expected > 0)
    assert sim.wall_stiffness() == pytest.approx(expected, rel=1e-12)
    sim.neighbors.wall_active[:] = 0  # (sim.wall_active is a copy, per sphere and wall)
    assert np.all(sim.wall_stiffness() == 0.0)
