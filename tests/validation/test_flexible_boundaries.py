"""Membranes in compression tests: no sphere escapes a soft membrane (x faces or sleeve) to 15 %
strain, the membrane applies σ3, the enclosed volume starts at the box's; checkpoints and
ParaView output with a membrane. (The equivalent-force boundary: test_equivalent_force.py.)"""

import numpy as np
import pytest

from conftest import load_sim as load, run_and_resume
from granulab.config import TestSpec
from granulab.lab.boundaries import outside_membrane
from granulab.lab.compression import attach_recorders, run_test, setup_test

@pytest.mark.slow
@pytest.mark.parametrize("boundary", ["membrane", "sleeve"])
def test_no_sphere_passes_through_a_soft_membrane_up_to_15_percent(sample, boundary):
    sim = load(sample)
    spec = TestSpec(boundary=boundary, max_axial_strain=0.15, membrane={"stiffness": 40.0, "seating_steps": 2000})
    test = setup_test(sim, spec)
    counts = []
    sim.add_updater(lambda s: counts.append(outside_membrane(s)), every=2000, name="escape count")
    attach_recorders(test, 1000, 0.0025)
    run_test(test, chunk=4000)  # the stability check also stops the run on one escapee
    assert test.axial_strain() == pytest.approx(0.15, abs=1e-3)
    assert len(counts) > 30 and max(counts) == 0
    # and the sample kept its confinement: the membrane's stress is σ3; a sleeve's y faces are the
    # membrane too, the rigid y walls' servo holds σ3 within 2 % on the median row (single rows of
    # this 966-grain sample stray up to about 8 %)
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
    attach_recorders(test, 100, 0.0025)
    sim.run(300)
    row = test.measure()
    # the fixed-direction load is σ3 × the projected area of the region, however the sheets fold
    assert row["stress_x"] == pytest.approx(200e3, rel=1e-4)
    assert row["volumetric_strain"] == pytest.approx(0.0, abs=2e-3)


def test_a_membrane_test_continues_bit_for_bit_from_a_checkpoint(sample, tmp_path):
    spec = TestSpec(boundary="membrane", membrane={"seating_steps": 500, "pressure": "follower"})
    (sim, test), (again, resumed) = run_and_resume(load(sample), spec, 700, 900, tmp_path / "check.h5")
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
    granulab.run(spec, progress=False)
    vtk_dir = tmp_path / "out" / "vtk"
    files = sorted(vtk_dir.glob("membrane_*.vtu"))
    assert len(files) == 3 and (vtk_dir / "membrane.pvd").is_file()
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(files[-1]))
    reader.Update()
    grid = reader.GetOutput()
    from granulab.io.snapshots import read_snapshots

    last = read_snapshots(tmp_path / "out" / "snapshots.h5")[-1]
    assert grid.GetNumberOfCells() == len(last["membrane_tri"])
    assert np.allclose(vtk_to_numpy(grid.GetPoints().GetData()), last["membrane_pos"])
    # the walls' box is drawn round the sample, not round the parked x walls
    reader.SetFileName(str(vtk_dir / "walls_00002.vtu"))
    reader.Update()
    box = vtk_to_numpy(reader.GetOutput().GetPoints().GetData())
    assert np.ptp(box[:, 0]) < 0.05
