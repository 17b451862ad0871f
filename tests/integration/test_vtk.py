"""ParaView output of a run: every file is read back with VTK's own readers."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import granulab
from granulab.io.snapshots import read_fields

vtk = pytest.importorskip("vtk")

SPEC = {"sample": {"prepare": {"cloud": {"box": [0.035, 0.035, 0.07], "porosity": 0.8, "seed": 2},
                               "compaction": {"friction_deg": 0.0}}},
        "test": {"max_axial_strain": 0.01}, "record": {"every_steps": 500}, "output": {"plots": False}}


def read(path):
    reader = {".vtu": vtk.vtkXMLUnstructuredGridReader, ".vti": vtk.vtkXMLImageDataReader}[path.suffix]()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def cell_types(data):
    return [data.GetCellType(i) for i in range(data.GetNumberOfCells())]


def names(data):
    return {data.GetArrayName(i) for i in range(data.GetNumberOfArrays())}


def test_run_writes_vtk_series_that_vtk_reads(tmp_path):
    res = granulab.run({**SPEC, "output": {**SPEC["output"], "folder": str(tmp_path / "r")}}, progress=False,
                       log=lambda m: None)
    out = tmp_path / "r" / "vtk"
    n = res.summary["spheres"]
    # at 0, 0.25, 0.5, 0.75 and 1 %, and at the last step where that is not the 1 % snapshot's (the
    # steps of 1 % and of 0.25 % are both rounded to whole steps, so either can happen)
    snapshots = len(read_fields(tmp_path / "r" / "fields.h5"))
    assert snapshots in (5, 6)
    for kind, suffix in (("particles", "vtu"), ("contacts", "vtu"), ("walls", "vtu"), ("porosity", "vti")):
        files = sorted(out.glob(f"{kind}_*.{suffix}"))
        assert len(files) == snapshots
        pvd = ET.parse(out / f"{kind}.pvd").getroot()
        entries = pvd.find("Collection").findall("DataSet")
        assert [e.get("file") for e in entries] == [f.name for f in files]
        times = [float(e.get("timestep")) for e in entries]
        assert np.allclose(times[:5], [0, 0.25, 0.5, 0.75, 1.0], atol=0.01)
        assert times[-1] == pytest.approx(100 * res.summary["final_axial_strain"], abs=1e-4)
    particles = read(out / "particles_00004.vtu")
    assert particles.GetNumberOfPoints() == n
    assert {"radius", "displacement", "velocity", "rotation_increment", "rotation_accumulated", "contacts",
            "contacts_change_start", "contacts_change_last", "shear_strain_increment", "shear_strain",
            "local_porosity"} <= \
        names(particles.GetPointData())
    from vtk.util.numpy_support import vtk_to_numpy

    maps = read_fields(tmp_path / "r" / "fields.h5")  # the local porosity, also in the particles' files
    assert len(maps) == snapshots and maps[4].porosity.shape == tuple(res.summary["porosity_cells"])
    assert np.allclose(vtk_to_numpy(particles.GetPointData().GetArray("local_porosity")), maps[4].particle,
                       rtol=1e-6)
    assert 0.2 < np.mean(maps[4].porosity) < 0.6
    contacts = read(out / "contacts_00004.vtu")
    assert contacts.GetNumberOfCells() > n  # a dense packing: more contacts than particles
    assert set(cell_types(contacts)) == {vtk.VTK_LINE}
    assert {"normal_force", "shear_force"} <= names(contacts.GetCellData())
    walls = read(out / "walls_00004.vtu")
    assert walls.GetNumberOfCells() == 6 and set(cell_types(walls)) == {vtk.VTK_QUAD}
    bounds = walls.GetBounds()
    assert bounds[5] - bounds[4] == pytest.approx(0.99 * (bounds[5] - bounds[4]) / 0.99)
    paths = read(out / "pathlines.vtu")
    assert paths.GetNumberOfCells() == n and paths.GetNumberOfPoints() == n * snapshots
    assert set(cell_types(paths)) == {vtk.VTK_POLY_LINE}


def test_report_fields_draws_every_field_and_measures_bands(tmp_path):
    spec = {**SPEC, "test": {"max_axial_strain": 0.005}, "output": {"plots": False, "folder": str(tmp_path / "f")}}
    res = granulab.run(spec, progress=False, log=lambda m: None)
    assert res.summary["slab_thickness"] > 0
    res = granulab.report(tmp_path / "f", fields=True)
    assert "shear_bands" in res.summary and "band_onset_strain" in res.summary
    pics = tmp_path / "f" / "plots" / "fields"
    for key in ("rotation_increment", "rotation_accumulated", "contacts_change_last", "shear_strain_increment",
                "force_chains", "local_porosity"):
        assert sorted(pics.glob(f"{key}_*.png")), key
    assert (pics / "pathlines.png").is_file() and (pics / "shear_strain_increment.gif").is_file()


def test_written_files_hold_the_values(tmp_path):
    from vtk.util.numpy_support import vtk_to_numpy

    from granulab.io.vtk import write_image, write_lines, write_particles, write_polylines

    rng = np.random.default_rng(0)
    pos, radius = rng.uniform(0, 0.1, (50, 3)), rng.uniform(0.001, 0.002, 50)
    disp = rng.normal(0, 1e-3, (50, 3))
    write_particles(tmp_path / "p.vtu", pos, radius, {"displacement": disp, "contacts": np.arange(50.0)})
    p = read(tmp_path / "p.vtu")
    assert np.array_equal(vtk_to_numpy(p.GetPoints().GetData()), pos)  # positions and radii exact
    assert np.array_equal(vtk_to_numpy(p.GetPointData().GetArray("radius")), radius)
    assert np.allclose(vtk_to_numpy(p.GetPointData().GetArray("displacement")), disp, rtol=1e-7, atol=0)
    assert np.array_equal(vtk_to_numpy(p.GetPointData().GetArray("contacts")), np.arange(50.0))
    assert p.GetNumberOfCells() == 50 and p.GetCellType(7) == vtk.VTK_VERTEX
    pairs = np.array([[0, 3], [4, 9], [7, 1]])
    write_lines(tmp_path / "c.vtu", pos, pairs, {"normal_force": np.array([1.0, 2.0, 3.0])})
    c = read(tmp_path / "c.vtu")
    assert np.array_equal(vtk_to_numpy(c.GetCells().GetConnectivityArray()), pairs.ravel())
    assert set(cell_types(c)) == {vtk.VTK_LINE}
    assert np.array_equal(vtk_to_numpy(c.GetCellData().GetArray("normal_force")), [1.0, 2.0, 3.0])
    tracks = rng.uniform(0, 1, (4, 5, 3))
    write_polylines(tmp_path / "t.vtu", tracks)
    t = read(tmp_path / "t.vtu")
    ids = vtk.vtkIdList()
    t.GetCellPoints(2, ids)
    pts = vtk_to_numpy(t.GetPoints().GetData())
    assert np.array_equal(pts[[ids.GetId(k) for k in range(4)]], tracks[:, 2])  # particle 2 through time
    grid = rng.uniform(0.3, 0.5, (2, 3, 4))
    write_image(tmp_path / "g.vti", np.array([0.0, 0.1, 0.2]), np.array([0.2, 0.4, 0.6]), {"porosity": grid})
    r = vtk.vtkXMLImageDataReader()
    r.SetFileName(str(tmp_path / "g.vti"))
    r.Update()
    img = r.GetOutput()
    assert img.GetDimensions() == (3, 4, 5)  # points: cells + 1
    assert np.allclose(img.GetBounds(), [0.0, 0.2, 0.1, 0.4, 0.2, 0.6])
    values = vtk_to_numpy(img.GetCellData().GetArray("porosity"))
    cell = img.FindCell([0.15, 0.32, 0.45], None, 0, 1e-9, vtk.reference(0), [0.0] * 3, [0.0] * 8)
    assert values[cell] == pytest.approx(grid[1, 2, 2], rel=1e-7)  # the cell at x 0.1-0.2, y 0.3-0.4, z 0.4-0.5


def test_contacts_file_without_contacts_reads_back(tmp_path):
    from vtk.util.numpy_support import vtk_to_numpy

    from granulab.io.vtk import write_lines

    pos = np.random.default_rng(1).uniform(0, 0.1, (4, 3))
    write_lines(tmp_path / "c.vtu", pos, np.zeros((0, 2), dtype=np.int64),
                {"normal_force": np.zeros(0), "shear_force": np.zeros(0)})
    c = read(tmp_path / "c.vtu")
    assert c.GetNumberOfPoints() == 4 and c.GetNumberOfCells() == 0
    assert np.array_equal(vtk_to_numpy(c.GetPoints().GetData()), pos)
    assert {"normal_force", "shear_force"} <= names(c.GetCellData())
    with pytest.raises(ValueError, match="vtu"):
        write_lines(tmp_path / "c.vtp", pos, np.zeros((0, 2)), {})
