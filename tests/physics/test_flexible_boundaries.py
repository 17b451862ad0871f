"""Membranes in compression tests: no sphere escapes a soft membrane (x faces or sleeve) to 15 %
strain, the membrane applies σ3, the enclosed volume starts at the box's; checkpoints and
ParaView output with a membrane. (The equivalent-force boundary: test_equivalent_force.py.)"""

import numpy as np
import pytest

from tests.helpers import load_sim as load, run_and_resume
from granulab.config import TestSpec
from granulab.lab.boundaries import outside_membrane
from granulab.lab.compression import attach_recorders, run_test, setup_test

@pytest.mark.slow
@pytest.mark.parametrize("boundary, stiffness", [("membrane", 40.0), ("sleeve", 400.0)])
def test_no_sphere_passes_through_a_soft_membrane_up_to_15_percent(sample, boundary, stiffness):
    """x-face sheets at a tenth of the default spring stiffness, the sleeve at the default: a
    sleeve of 40 N/m can grow a fin at a corner past 10 % strain on some machines' round-off (its
    corner nodes' inward cut is along the mean of their two faces' normals, which leaves part of
    an outward load; the run then stops with a SimulationError), an open defect."""
    sim = load(sample)
    spec = TestSpec(boundary=boundary, max_axial_strain=0.15, membrane={"stiffness": stiffness, "seating_steps": 2000})
    test = setup_test(sim, spec)
    counts = []
    sim.add_updater(lambda s: counts.append(outside_membrane(s)), every=2000, name="escape count")
    attach_recorders(test, 1000, 0.0025)
    run_test(test, chunk=4000)  # the stability check also stops the run on one escapee
    assert test.axial_strain() == pytest.approx(0.15, abs=1e-3)
    assert len(counts) > 30 and max(counts) == 0
    # and the sample kept its confinement: the membrane's stress is σ3; a sleeve's y faces are the
    # membrane too, the rigid y walls' servo holds σ3 within 2 % on the median row (single rows of
    # this 331-grain sample stray up to about 8 %)
    assert np.allclose(test.history["stress_x"][1:], 200e3, rtol=1e-4)
    stray = np.abs(np.array(test.history["stress_y"][1:]) / 200e3 - 1)
    assert np.median(stray) < 0.02 and np.max(stray) < 0.12


@pytest.mark.parametrize("boundary", ["membrane", "sleeve"])
def test_membrane_starts_on_the_walls_box_and_applies_sigma3(sample, boundary):
    sim = load(sample)
    box = float(np.prod(sim.walls.extent()))
    test = setup_test(sim, TestSpec(boundary=boundary))  # seated for the default 5000 steps
    # the seated membrane has settled into the surface voids: less than the box, not more (about
    # 1 mm of penetration per face, which is 6 % of this 3.5 cm sample for two faces, 11 % for four)
    assert 0.85 * box < test.boundary.volume0 < box
    # the strains start from the seated sample, as εv does: all zero at the first row, and the
    # seated sizes hold V0 (w·d·h = V0)
    first = test.measure()
    for key in ("strain_x", "strain_y", "volumetric_strain", "axial_strain"):
        assert first[key] == pytest.approx(0.0, abs=1e-12), key
    assert float(np.prod(test.size0)) == pytest.approx(test.boundary.volume0, rel=1e-12)
    attach_recorders(test, 100, 0.0025)
    sim.run(300)
    row = test.measure()
    # the fixed-direction load is σ3 × the projected area of the region, however the sheets fold
    assert row["stress_x"] == pytest.approx(200e3, rel=1e-4)
    assert row["volumetric_strain"] == pytest.approx(0.0, abs=2e-3)


def test_a_membrane_test_continues_bit_for_bit_from_a_checkpoint(sample, tmp_path):
    spec = TestSpec(boundary="membrane", membrane={"seating_steps": 500, "pressure": "follower"})
    # the checkpoint falls between two refreshes of the nodes' slow forces (every 10 steps)
    (sim, test), (again, resumed) = run_and_resume(load(sample), spec, 705, 900, tmp_path / "check.h5")
    for name in ("pos", "vel", "angvel"):
        assert np.array_equal(sim.spheres.by_id(name), again.spheres.by_id(name))
    assert np.array_equal(sim.membrane.node_pos, again.membrane.node_pos)
    assert resumed.history["volumetric_strain"] == test.history["volumetric_strain"]


def test_a_membrane_run_writes_the_deformed_membrane_for_paraview(sample, tmp_path):
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy

    import granulab

    spec = {"sample": {"file": str(sample)},
            "test": {"boundary": "membrane", "max_axial_strain": 0.004, "membrane": {"seating_steps": 300}},
            "record": {"every_steps": 500, "snapshot_every_strain": 0.002},
            "output": {"folder": str(tmp_path / "out"), "plots": False, "vtk": True}}
    res = granulab.run(spec, progress=False)
    vtk_dir = tmp_path / "out" / "vtk"
    files = sorted(vtk_dir.glob("membrane_*.vtu"))
    assert len(files) == 3 and (vtk_dir / "membrane.pvd").is_file()
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(files[-1]))
    reader.Update()
    grid = reader.GetOutput()
    from granulab.io.snapshots import read_snapshots

    last = read_snapshots(tmp_path / "out" / "snapshots.h5")[-1]
    assert grid.GetNumberOfCells() == len(last.membrane_tri)
    assert np.allclose(vtk_to_numpy(grid.GetPoints().GetData()), last.membrane_pos)
    # per node: the displacement since the first snapshot [m], the grains' contact force and the total force [N]
    first = read_snapshots(tmp_path / "out" / "snapshots.h5")[0]
    points = grid.GetPointData()
    nodes = {k: vtk_to_numpy(points.GetArray(k)) for k in ("displacement", "grain_force", "total_force")}
    assert all(v.shape == last.membrane_pos.shape for v in nodes.values())
    assert np.allclose(nodes["displacement"], last.membrane_pos - first.membrane_pos, rtol=1e-6, atol=1e-9)
    assert np.max(np.linalg.norm(nodes["displacement"], axis=1)) > 1e-4
    reader.SetFileName(str(files[0]))
    reader.Update()
    assert not np.any(vtk_to_numpy(reader.GetOutput().GetPointData().GetArray("displacement")))
    # the grains push each x sheet outward with about σ3 times its area d·h (the sheet is in equilibrium)
    x = last.membrane_pos[:, 0]
    plus = x > np.median(x)
    d, h = last.wall_pos[3] - last.wall_pos[2], last.wall_pos[5] - last.wall_pos[4]
    push = nodes["grain_force"][plus, 0].sum(), -nodes["grain_force"][~plus, 0].sum()
    assert np.allclose(push, res.history["stress_x"][-1] * d * h, rtol=0.15)
    assert np.allclose(last.membrane_force, nodes["total_force"], rtol=1e-6, atol=1e-6)
    # the walls' box is drawn round the sample, not round the parked x walls
    reader.SetFileName(str(vtk_dir / "walls_00002.vtu"))
    reader.Update()
    box = vtk_to_numpy(reader.GetOutput().GetPoints().GetData())
    assert np.ptp(box[:, 0]) < 0.05


def test_the_nodes_spring_and_pressure_forces_are_refreshed_every_update_every_steps(sample):
    """The slow force of the nodes is computed at the start of every step whose number is a
    multiple of update_every, from the positions then; between refreshes only the contacts change.
    A membrane refreshed every 10 steps encloses the volume of one refreshed every step to 5e-4."""
    from granulab.engine.kernels.membrane_geometry import region_bounds
    from granulab.engine.kernels.membrane_loads import pressure_loads, slow_forces

    def setup(every):
        sim = load(sample)
        setup_test(sim, TestSpec(boundary="membrane", membrane={"seating_steps": 1000, "update_every": every}))
        return sim

    sim = setup(10)
    sim.run((-sim.step) % 10)
    m, start = sim.membrane, sim.step
    lo, hi, use_y = region_bounds(sim.walls.pos, m.region)
    tri_force, expected = np.zeros_like(m.tri_force), np.zeros_like(m.node_slow)
    pressure_loads(m.node_pos, m.tri, m.tri_dir, m.pressure, m.follower, lo, hi, use_y, tri_force,
                   np.empty_like(m.clip_scratch))
    slow_forces(m.node_pos, m.stiffness, m.tension_only, m.edge_start, m.edge_other, m.edge_rest_of, m.tri_start,
                m.tri_list, tri_force, m.node_normal, m.inward_only, expected)
    sim.run(10)  # the steps numbered start .. start + 9 (their number: the steps done before them)
    assert m.slow_at[0] == start and np.array_equal(m.node_slow, expected)
    sim.run(1)
    assert m.slow_at[0] == start + 10 and not np.array_equal(m.node_slow, expected)
    # the granular motion is chaotic (no two runs stay alike grain by grain), so the comparison is
    # of what the membrane measures: the volume it encloses, over 300 steps after seating
    every_step = setup(1)
    sim.run(300 - 11)
    every_step.run(sim.step - every_step.step)
    v10, v1 = sim.membrane_volume(), every_step.membrane_volume()
    assert v10 != v1 and v10 == pytest.approx(v1, rel=5e-4)  # (−2.0e-4 on this sample)


@pytest.mark.parametrize("boundary", ["membrane", "sleeve"])
def test_a_membrane_turned_inside_out_stops_the_run_with_a_simulation_error(sample, boundary):
    """A membrane that flew apart or turned inside out encloses no positive volume: the history
    row says so as a SimulationError (the run stops and keeps what it recorded), not a division
    by zero."""
    from granulab.errors import SimulationError

    sim = load(sample)
    test = setup_test(sim, TestSpec(boundary=boundary, membrane={"seating_steps": 200}))
    assert test.measure()["porosity"] > 0
    m = sim.membrane
    m.node_pos[:, 0] = 2 * m.node_pos[:, 0].mean() - m.node_pos[:, 0]  # mirrored in x: every triangle turned over
    with pytest.raises(SimulationError, match=f"volume is .*: the {boundary} boundary is unstable"):
        test.measure()
