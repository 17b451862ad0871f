"""granulab against Yade 2023.02a on the benchmark protocol (288 spheres, 100 steps), for each
contact law.

Reference data: tests/data/yade_small_wall_forces*.txt, Yade's wall forces for the packing of
tests.helpers.yade_reference_packing (which the test makes itself) under each law, written by
tests/data/make_yade_reference.py.
"""

from pathlib import Path

import numpy as np
import pytest

from tests.helpers import yade_reference_packing
from granulab.bench import protocol_simulation
from granulab.engine.model import RollingResistance

DATA = Path(__file__).resolve().parent.parent / "data"
YADE = {"linear": DATA / "yade_small_wall_forces.txt",
        "hertz_mindlin": DATA / "yade_small_wall_forces_hertz_mindlin.txt",
        "rolling": DATA / "yade_small_wall_forces_rolling.txt"}
NAMES = ("x-", "x+", "y-", "y+", "z-", "z+")


@pytest.fixture(scope="module", params=sorted(YADE))
def runs(request, tmp_path_factory):
    law = request.param
    with open(YADE[law]) as f:
        header = f.readline().split()
    dt = float(header[header.index("dt") + 1])
    value = dict(zip(header[:-1], header[1:]))
    assert value.get("law", "linear") == law
    if law == "rolling":  # Yade's CohFrictMat moment law, with twisting, on the linear normal law
        rolling = RollingResistance(*(float(value[k]) for k in ("alpha_kr", "eta_roll", "alpha_ktw", "eta_twist")))
        assert rolling.rolling_friction > 0 and rolling.twisting_friction > 0
        arguments = {"contact": "linear", "rolling": rolling}
    else:
        arguments = {"contact": law}
    data = np.loadtxt(YADE[law], comments="#")
    assert data.shape == (100, 20)
    yade, yade_contacts = data[:, 1:19].reshape(-1, 6, 3), data[:, 19].astype(int)
    packing = tmp_path_factory.mktemp("yade_reference") / "packing.txt"
    yade_reference_packing(packing)
    sim = protocol_simulation(packing, dt=dt, **arguments)
    order = [sim.walls.index(n) for n in NAMES]
    ours = np.empty_like(yade)
    contacts = np.empty(len(yade), dtype=int)

    def record(s):
        ours[s.step - 1] = s.walls.force[order]
        contacts[s.step - 1] = sum(s.contact_count())

    sim.add_updater(record, every=1)
    sim.run(len(yade))
    return ours, contacts, yade, yade_contacts


def relative_difference(ours, yade):
    """|F − F_yade| / |F_yade| per step and wall; a wall Yade sees without contacts must get 0 too."""
    diff = np.linalg.norm(ours - yade, axis=2)
    norm = np.linalg.norm(yade, axis=2)
    return np.where(norm > 0, diff / np.where(norm > 0, norm, 1.0), np.where(diff == 0, 0.0, np.inf))


def test_wall_forces_match_yade(runs):
    ours, contacts, yade, _ = runs
    rel = relative_difference(ours, yade)
    assert np.all(np.linalg.norm(yade[0], axis=1) > 0)  # every wall is loaded at the start
    assert rel[:10].max() <= 1e-8
    assert rel[:50].max() <= 1e-5
    assert rel.max() <= 5e-3


def test_contact_counts_match_yade(runs):
    _, contacts, _, yade_contacts = runs
    assert contacts[0] == yade_contacts[0] and contacts[9] == yade_contacts[9]
    assert contacts[0] > 300
