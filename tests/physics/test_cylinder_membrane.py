"""The membrane of a cylindrical sample (engine.membrane.tube), known answers:

* the volume the tube encloses between the platens, undeformed and barrelled, is the solid of
  revolution's (less the inscribed polygon's chord loss, (n/2π)·sin(2π/n) for n nodes a row);
* over a rigid cylinder (rings of small fixed grains), the seated membrane transmits the cell
  pressure: the radial stress on the cylinder is the cell pressure, and the radial force the
  pressure's resultant, within 1 %;
* its ends, clamped to the platens as O-rings clamp a latex membrane, follow them and keep their radius;
* a membrane ten times softer than the default lets no grain out to 20 % axial strain (slow).
"""

import math

import numpy as np
import pytest

import granulab
from granulab.config import run_spec
from granulab.engine.model import Material, MaterialTable
from granulab.engine.simulation import Simulation, critical_time_step
from granulab.engine.state import SphereState, WallState
from granulab.engine.kernels.membrane_nodes import CLAMP_BOTTOM, CLAMP_TOP
from granulab.engine.membrane import assemble, tube
from granulab.lab.boundaries import MembraneBoundary


@pytest.mark.parametrize("barrel", [0.0, 0.08])
def test_tube_encloses_the_solid_of_revolution(barrel):
    radius, h, edge = 0.02, 0.06, 0.003
    sheet = tube((0.01, -0.02), radius, (-0.01, 0.0, h, h + 0.01), edge)
    m = assemble([sheet], 1e-4)
    rho = np.hypot(m.node_pos[:, 0] - 0.01, m.node_pos[:, 1] + 0.02)
    assert np.allclose(rho, radius, rtol=1e-12)
    z = m.node_pos[:, 2]
    bulge = 1.0 + barrel * np.sin(np.pi * np.clip(z, 0, h) / h)  # r(z) = R·(1 + b·sin(πz/h))
    m.node_pos[:, :2] = [0.01, -0.02] + (m.node_pos[:, :2] - [0.01, -0.02]) * bulge[:, None]
    per_row = np.count_nonzero(np.isclose(z, 0.0))
    chord = per_row / (2 * math.pi) * math.sin(2 * math.pi / per_row)
    # ∫ π·R²·(1 + b·sin(πz/h))² dz over [0, h]
    exact = math.pi * radius ** 2 * h * (1 + 4 * barrel / math.pi + barrel ** 2 / 2)
    volume = m.enclosed_volume((-np.inf, 0.0), (np.inf, h), False)
    assert volume == pytest.approx(chord * exact, rel=2e-3)
    # the triangles face outwards
    area = m.area_vectors()
    centroid = m.node_pos[m.tri].mean(axis=1)
    outward = np.column_stack([centroid[:, 0] - 0.01, centroid[:, 1] + 0.02])
    assert np.all(np.einsum("ij,ij->i", area[:, :2], outward) > 0)


def rigid_cylinder(radius=0.02, height=0.06, r=0.0005):
    """A rigid cylinder: rings of fixed grains of radius r [m] touching round its surface (outer
    radius ``radius``), in a cylindrical cell of that radius between two platens."""
    rings = int(height / (math.sqrt(3) * r))
    per_ring = int(2 * math.pi * (radius - r) / (2 * r))
    angle = 2 * math.pi * (np.arange(per_ring)[None, :] + 0.5 * (np.arange(rings)[:, None] % 2)) / per_ring
    z = np.broadcast_to((r + np.arange(rings) * (height - 2 * r) / (rings - 1))[:, None], angle.shape)
    pos = np.column_stack([(radius - r) * np.cos(angle).ravel(), (radius - r) * np.sin(angle).ravel(), z.ravel()])
    mats = MaterialTable([Material(2e8, 0.3, 0.0, 2800.0, "grains"), Material(2e8, 0.3, 0.0, 0.0, "walls")])
    spheres = SphereState.create(pos, np.full(len(pos), r), mats)
    spheres.fixed[:] = True
    walls = WallState.cylinder_cell(radius, height, material_index=1)
    return Simulation(spheres, walls, mats, dt=0.3 * critical_time_step(spheres, mats))


def test_membrane_over_a_rigid_cylinder_transmits_the_cell_pressure():
    radius, height, pressure = 0.02, 0.06, 100e3
    sim = rigid_cylinder(radius, height)
    spec = run_spec({"sample": {"file": "unused.h5"},
                     "test": {"boundary": "membrane", "confining_stress": pressure,
                              "membrane": {"seating_steps": 4000, "update_every": 1, "edge_length": 0.002}}}).test
    MembraneBoundary(closed=True).install(sim, spec)  # seats it
    m = sim.membrane
    # the radial force the membrane puts on the grains, over the cylinder's lateral area: σr = p
    on_grains = sim.membrane_contacts.forces_on_spheres()
    rel = sim.spheres.pos[:, :2]
    inward = -np.sum(on_grains[:, :2] * rel / np.linalg.norm(rel, axis=1)[:, None])
    assert inward / (2 * math.pi * radius * height) == pytest.approx(pressure, rel=0.01)
    # which is the pressure's own radial resultant (the membrane carries none of it)
    centroid = m.node_pos[m.tri].mean(axis=1)
    outward = centroid[:, :2] / np.linalg.norm(centroid[:, :2], axis=1)[:, None]
    assert inward == pytest.approx(-np.sum(m.tri_force[:, :2] * outward), rel=0.01)
    assert sim.membrane_contacts.contact_count() > 1000


def test_clamped_ends_follow_the_platens(cylinder_sample):
    from granulab.io.samples import load_sample

    sim = load_sample(cylinder_sample)[0]
    spec = run_spec({"sample": {"file": str(cylinder_sample)},
                     "test": {"boundary": "membrane", "confining_stress": 100e3, "membrane": {"seating_steps": 200}}}).test
    MembraneBoundary(closed=True).install(sim, spec)
    m, w = sim.membrane, sim.walls
    bottom, top = m.node_hold_axis == CLAMP_BOTTOM, m.node_hold_axis == CLAMP_TOP
    assert bottom.sum() > 10 and top.sum() > 10
    start = m.node_pos.copy()
    w.vel[w.index("z+")] = -0.05
    sim.run(400)
    moved = w.pos[w.index("z+")] - (start[top, 2] - m.node_hold_at[top])[0]
    assert moved < 0
    # (at the platen's place at the step's start: a step behind it)
    lag = 0.05 * sim.dt
    assert np.allclose(m.node_pos[top, 2], w.pos[w.index("z+")] + lag + m.node_hold_at[top], rtol=0, atol=1e-12)
    assert np.allclose(m.node_pos[top, 2] - start[top, 2], moved + lag, rtol=0, atol=1e-12)
    assert np.array_equal(m.node_pos[top, :2], start[top, :2]) and np.array_equal(m.node_pos[bottom], start[bottom])


@pytest.mark.slow
def test_a_soft_membrane_keeps_every_grain_to_twenty_percent(cylinder_sample, tmp_path):
    res = granulab.run({"sample": {"file": str(cylinder_sample)},
                        "test": {"boundary": "membrane", "confining_stress": 100e3, "max_axial_strain": 0.2,
                                 "membrane": {"stiffness": 40.0}},
                        "record": {"every_steps": 2000, "every_strain": 0.01, "snapshots": False},
                        "output": {"folder": str(tmp_path / "soft"), "plots": False}}, progress=False,
                       log=lambda line: None)
    # (a run stops, with the count, at the first check that finds a grain outside the membrane)
    assert res.summary["status"] == "finished" and res.summary["final_axial_strain"] == pytest.approx(0.2, abs=2e-3)
