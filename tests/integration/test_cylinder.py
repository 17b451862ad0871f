"""Cylindrical samples end to end: prepared inside a rigid cylinder wall between two platens, then a
triaxial test whose radial servo holds σ3 on the cylinder; the spec's errors; the ParaView cell."""

import math

import numpy as np
import pytest

import granulab
from granulab.config import preparation_spec, run_spec
from granulab.engine.state import wall_distances
from granulab.errors import SpecError
from granulab.io.samples import load_sample
from granulab.lab.cloud import make_cloud
from granulab.lab.compaction import box_porosity, wall_stresses
from granulab.lab.preparation import prepare
from tests.helpers import CYLINDER_SAMPLE


@pytest.fixture(scope="module")
def prepared(cylinder_sample):
    """(simulation, metadata, file) of the small cylindrical sample."""
    sim, meta = load_sample(cylinder_sample)
    return sim, meta, cylinder_sample


def test_cloud_in_a_cylinder_lies_inside_it_and_counts_its_volume():
    lo, hi = np.zeros(3), np.array([0.05, 0.05, 0.1])
    pos, r = make_cloud(lo, hi, 0.002, 0.3, porosity=0.75, seed=5, cylinder=True)
    rho = np.hypot(pos[:, 0] - 0.025, pos[:, 1] - 0.025)
    assert np.all(rho + r <= 0.025 + 1e-15) and np.all(pos[:, 2] - r >= 0) and np.all(pos[:, 2] + r <= 0.1)
    solid = np.sum(4 / 3 * math.pi * r ** 3)
    assert 1 - solid / (math.pi * 0.025 ** 2 * 0.1) == pytest.approx(0.75, abs=0.01)
    again, _ = make_cloud(lo, hi, 0.002, 0.3, porosity=0.75, seed=5, cylinder=True)
    assert np.array_equal(pos, again)  # a seed reproduces it


def test_prepared_cylinder_is_at_the_stress_inside_its_walls(prepared):
    sim, meta, _ = prepared
    w = sim.walls
    assert w.count == 3 and w.cylinder == w.index("r")
    stresses = wall_stresses(sim)
    assert np.all(np.abs(stresses / 100e3 - 1) < 0.1)  # the platens and the cylinder alike
    assert meta["stress"] == pytest.approx(100e3, rel=0.01)  # the mean stress (σz + 2σr)/3
    # the porosity is that of the cylinder's volume πR²h
    radius, height = w.pos[w.cylinder], w.pos[w.index("z+")] - w.pos[w.index("z-")]
    assert w.enclosed_volume() == pytest.approx(math.pi * radius ** 2 * height, rel=1e-12)
    assert meta["porosity"] == pytest.approx(box_porosity(sim), rel=1e-12) and 0.3 < meta["porosity"] < 0.45
    for k in range(w.count):  # no centre outside, every grain within an overlap of the walls
        assert np.all(wall_distances(sim.spheres.pos, w, k) > 0.9 * sim.spheres.radius)


def test_triaxial_test_on_a_cylinder_holds_the_radial_stress(prepared, tmp_path):
    _, _, path = prepared
    res = granulab.run({"sample": {"file": str(path)},
                        "test": {"confining_stress": 100e3, "max_axial_strain": 0.03},
                        "record": {"every_steps": 500, "every_strain": 0.0025},
                        "output": {"folder": str(tmp_path / "tx"), "plots": False}}, progress=False)
    h, s = res.history, res.summary
    assert s["status"] == "finished" and h["axial_strain"][-1] == pytest.approx(0.03, abs=1e-3)
    assert s["specimen"]["shape"] == "cylinder"
    assert s["specimen"]["diameter"] == pytest.approx(0.04, rel=0.1) and s["specimen"]["height"] > 0.06
    late = h["axial_strain"] > 0.005
    assert np.mean(h["sigma3"][late]) == pytest.approx(100e3, rel=0.03)  # the radial servo holds σ3
    assert np.array_equal(h["stress_x"], h["stress_y"]) and np.array_equal(h["strain_x"], h["strain_y"])
    # the volume is the cylinder's: εv = 1 − (R/R0)²·h/h0, with εx the radial strain (R0 − R)/R0
    expected = 1 - (1 - h["strain_x"]) ** 2 * (1 - h["axial_strain"])
    assert np.allclose(h["volumetric_strain"], expected, rtol=0, atol=1e-12)
    assert s["peak_friction_deg"] > 10 and s["dilatancy_deg"] > 0  # a dense sample dilates
    # the walls of the ParaView files: the two platens and 48 quads round the cylinder, at its radius
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import vtk_to_numpy

    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(sorted((res.folder / "vtk").glob("walls_*.vtu"))[-1]))
    reader.Update()
    grid = reader.GetOutput()
    types = [grid.GetCellType(i) for i in range(grid.GetNumberOfCells())]
    assert types == [vtk.VTK_POLYGON] * 2 + [vtk.VTK_QUAD] * 48
    assert list(vtk_to_numpy(grid.GetCellData().GetArray("wall_id"))) == [0, 1] + [2] * 48
    points = vtk_to_numpy(grid.GetPoints().GetData())
    centre = points[:, :2].mean(axis=0)
    radius = np.hypot(*(points[:, :2] - centre).T)
    assert np.allclose(radius, radius[0]) and radius[0] == pytest.approx(0.02, rel=0.1)


def test_consolidated_undrained_stages_on_a_cylinder_keep_its_volume(prepared, tmp_path):
    """An isotropic stage to 150 kPa, then undrained compression: the cylinder's radius keeps
    πR²h at the undrained stage's start, and u = σ3,0 − σ3 with σ3 the radial stress."""
    _, _, path = prepared
    res = granulab.run({"sample": {"file": str(path)},
                        "test": {"strain_rate": 0.5, "stages": [{"type": "isotropic", "mean_stress": 150e3},
                                                                {"type": "undrained", "until_axial_strain": 0.006}]},
                        "record": {"every_steps": 100, "snapshots": False},
                        "output": {"folder": str(tmp_path / "ciu"), "plots": False, "vtk": False}}, progress=False)
    h, s = res.history, res.summary
    assert s["status"] == "finished" and [st["end_reason"] for st in s["stages"]] == ["target stress reached",
                                                                                      "axial strain"]
    assert np.array_equal(h["stress_x"], h["stress_y"])  # the radial stress, both across the axis
    undrained = np.flatnonzero(h["stage"] == 2)
    before = undrained[0] - 1  # the isotropic stage's last row
    assert h["stress_axial"][before] == pytest.approx(150e3, rel=0.02)
    assert h["sigma3"][before] == pytest.approx(150e3, rel=0.02)
    volume = 1 - h["volumetric_strain"]  # V/V0 of the cylinder πR²h
    assert undrained.size > 5 and np.max(np.abs(volume[undrained] / volume[before] - 1)) < 1e-6
    assert np.ptp(h["strain_x"][undrained]) > 1e-4  # the radius moved to keep it
    assert h["pore_pressure"][undrained] == pytest.approx(h["sigma3"][before] - h["sigma3"][undrained], rel=1e-9,
                                                          abs=1e-6)
    assert s["stages"][1]["end_axial_strain"] - s["stages"][1]["start_axial_strain"] == pytest.approx(0.006, abs=1e-9)


@pytest.mark.parametrize("change, key", [
    ({"test": {"type": "plane_strain"}}, "test.type"),
    ({"test": {"type": "true_triaxial", "stress_y": 150e3}}, "test.type"),
])
def test_a_test_a_cylinder_cannot_run_is_one_error(prepared, tmp_path, change, key):
    _, _, path = prepared
    spec = {"sample": {"file": str(path)}, "test": {"confining_stress": 100e3, **change["test"]},
            "output": {"folder": str(tmp_path / "bad"), "plots": False}}
    with pytest.raises(SpecError) as err:
        granulab.run(spec, progress=False)
    assert err.value.key == key


@pytest.mark.parametrize("cloud, compaction, key", [
    ({"box": [0.05, 0.05, 0.1]}, {}, "box"),
    ({"cylinder": [0.003, 0.1]}, {}, "cylinder"),
    ({}, {"anisotropic_stress": [100e3, 120e3, 200e3]}, "compaction.anisotropic_stress"),
])
def test_bad_cylinder_specs_name_their_key(cloud, compaction, key):
    spec = {"cloud": dict(CYLINDER_SAMPLE["cloud"], **cloud),
            "compaction": dict(CYLINDER_SAMPLE["compaction"], **compaction)}
    with pytest.raises(SpecError) as err:
        preparation_spec(spec)
    assert key in str(err.value)


def test_a_run_spec_takes_a_cylinder_to_prepare():
    spec = run_spec({"sample": {"prepare": CYLINDER_SAMPLE}, "test": {"confining_stress": 100e3}})
    assert spec.sample.prepare.cloud.shape == "cylinder"
    assert spec.sample.prepare.cloud.volume() == pytest.approx(math.pi * 0.02 ** 2 * 0.07)


def test_a_membrane_test_on_a_cylinder_reports_its_bulging_and_draws_it(prepared, tmp_path):
    _, _, path = prepared
    res = granulab.run({"sample": {"file": str(path)},
                        "test": {"boundary": "membrane", "confining_stress": 100e3, "max_axial_strain": 0.03,
                                 "platen_friction": "rough",
                                 "membrane": {"young": 1.4e6, "thickness": 3e-4, "seating_steps": 1000}},
                        "record": {"every_steps": 500, "every_strain": 0.005},
                        "output": {"folder": str(tmp_path / "m"), "plots": False, "bands": True,
                                   "field_pictures": True, "animation": "none"}}, progress=False)
    s = res.summary
    assert s["status"] == "finished" and s["specimen"]["shape"] == "cylinder"
    assert s["localisation"] in ("band", "bulging", "diffuse")
    profile = s["radial_profile"]
    assert len(profile["z"]) == len(profile["radius"]) == 12 and profile["bulging"] == s["bulging"]
    assert all(0.015 < r < 0.03 for r in profile["radius"])
    assert (res.folder / "plots" / "fields" / "deformed_specimen.png").is_file()
    assert (res.folder / "vtk" / "membrane.pvd").is_file()
    # the latex's E·t as the springs' k = √3/2·E·t
    import h5py

    with h5py.File(res.folder / "results.h5") as f:
        assert "history" in f


def test_membrane_stiffness_from_the_latex():
    spec = run_spec({"sample": {"prepare": CYLINDER_SAMPLE},
                     "test": {"boundary": "membrane", "membrane": {"young": 1.4e6, "thickness": 3e-4}}})
    assert spec.test.membrane.edge_stiffness() == pytest.approx(math.sqrt(3) / 2 * 1.4e6 * 3e-4)
    with pytest.raises(SpecError, match="thickness"):
        run_spec({"sample": {"prepare": CYLINDER_SAMPLE}, "test": {"membrane": {"young": 1.4e6}}})
    with pytest.raises(SpecError, match="stiffness"):
        run_spec({"sample": {"prepare": CYLINDER_SAMPLE},
                  "test": {"membrane": {"young": 1.4e6, "thickness": 3e-4, "stiffness": 400.0}}})


def test_equivalent_force_on_a_cylinder_loads_its_surface_with_the_cell_pressure(prepared):
    import copy

    from granulab.lab.boundaries import CylinderEquivalentForceBoundary

    sim = copy.deepcopy(prepared[0])
    spec = run_spec({"sample": {"file": "unused.h5"},
                     "test": {"boundary": "equivalent_force", "confining_stress": 100e3,
                              "equivalent_force": {"seating_steps": 500}}}).test
    boundary = CylinderEquivalentForceBoundary()
    size0 = sim.walls.extent()
    boundary.install(sim, spec)
    cell, reach, outward, outer, dz = boundary.cells(sim)
    # the loads push inwards along each grain's radius and sum to σ3 × the rows' area 2π·R_k·h
    radial = np.sum(sim.spheres.external[:, :2] * outward, axis=1)
    assert np.all(radial <= 0) and np.all(sim.spheres.external[:, 2] == 0)
    grid = outer.reshape(boundary.nz, boundary.ntheta)
    rows = [np.median(r[r > 0]) for r in grid]
    assert -radial.sum() == pytest.approx(100e3 * 2 * math.pi * np.sum(rows) * dz, rel=1e-9)
    # only grains within δ of their cell's outermost surface carry load
    assert np.all(reach[radial < 0] >= outer[cell[radial < 0]] - boundary.depth)
    # the sector volume, scaled to start at the cylinder's: after seating, near it
    assert boundary.volume0 == pytest.approx(np.prod(size0), rel=0.02)
    lateral = boundary.lateral(sim)
    assert lateral.stress_x == lateral.stress_y == 100e3


def test_sector_volume_of_a_cylinder_of_touching_rings_is_exact():
    from granulab.lab.boundaries import CylinderEquivalentForceBoundary
    from tests.physics.test_cylinder_membrane import rigid_cylinder

    sim = rigid_cylinder(0.02, 0.06, 0.0005)
    boundary = CylinderEquivalentForceBoundary()
    boundary.axis_xy, boundary.nz, boundary.ntheta, boundary.scale = np.zeros(2), 20, 60, 1.0
    size = boundary.raw_size(sim)
    assert size[0] * size[1] * size[2] == pytest.approx(math.pi * 0.02 ** 2 * 0.06, rel=1e-9)


@pytest.mark.parametrize("extra", [
    {"particles": {"shape": "B"}},
    {"cloud": {"grading": {"distribution": "uniform", "d_min": 0.003, "d_max": 0.006}}},
])
def test_clumps_and_grading_curves_in_a_cylinder(extra):
    cloud = dict(CYLINDER_SAMPLE["cloud"], porosity=0.85, **extra.get("cloud", {}))
    if "grading" in cloud:
        cloud.pop("r_mean"), cloud.pop("r_rel_fuzz")
    others = {k: v for k, v in extra.items() if k != "cloud"}
    spec = preparation_spec({"cloud": cloud, "compaction": CYLINDER_SAMPLE["compaction"], **others})
    sim, meta = prepare(spec)
    w = sim.walls
    assert w.cylinder is not None and meta["stress"] == pytest.approx(100e3, rel=0.01)
    inside = wall_distances(sim.spheres.pos, w, w.cylinder) + 0.1 * sim.spheres.radius > sim.spheres.radius
    assert np.all(inside)  # every grain (a clump's members too) within an overlap of the cylinder
    if "particles" in extra:
        assert sim.clumps.count > 0 and sim.spheres.count == 2 * sim.clumps.count
    else:
        assert meta["grading"]["sample"]["d50"] > 0
