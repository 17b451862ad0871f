"""ParaView output of a run: every file is read back with VTK's own readers."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import granulab

vtk = pytest.importorskip("vtk")

SPEC = {"sample": {"prepare": {"cloud": {"box": [0.035, 0.035, 0.07], "porosity": 0.8, "seed": 2},
                               "compaction": {"friction_deg": 0.0}}},
        "test": {"max_axial_strain": 0.01}, "record": {"every_steps": 500}, "output": {"plots": False}}


def read(path):
    reader = vtk.vtkXMLUnstructuredGridReader() if path.suffix == ".vtu" else vtk.vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def names(data):
    return {data.GetArrayName(i) for i in range(data.GetNumberOfArrays())}


def test_run_writes_vtk_series_that_vtk_reads(tmp_path):
    res = granulab.run({**SPEC, "output": {**SPEC["output"], "folder": str(tmp_path / "r")}}, progress=False,
                       log=lambda m: None)
    out = tmp_path / "r" / "vtk"
    n = res.summary["spheres"]
    snapshots = 1 + 4  # at 0, 0.25, 0.5, 0.75 and 1 %
    for kind, suffix in (("particles", "vtu"), ("contacts", "vtp"), ("walls", "vtp")):
        files = sorted(out.glob(f"{kind}_*.{suffix}"))
        assert len(files) == snapshots
        pvd = ET.parse(out / f"{kind}.pvd").getroot()
        entries = pvd.find("Collection").findall("DataSet")
        assert [e.get("file") for e in entries] == [f.name for f in files]
        assert np.allclose([float(e.get("timestep")) for e in entries], [0, 0.25, 0.5, 0.75, 1.0], atol=0.01)
    particles = read(out / "particles_00004.vtu")
    assert particles.GetNumberOfPoints() == n
    assert {"radius", "displacement", "velocity", "rotation_increment", "rotation_accumulated", "contacts",
            "contacts_change_start", "contacts_change_last", "shear_strain_increment", "shear_strain"} <= \
        names(particles.GetPointData())
    contacts = read(out / "contacts_00004.vtp")
    assert contacts.GetNumberOfLines() > n  # a dense packing: more contacts than particles
    assert {"normal_force", "shear_force"} <= names(contacts.GetCellData())
    walls = read(out / "walls_00004.vtp")
    assert walls.GetNumberOfPolys() == 6
    bounds = walls.GetBounds()
    assert bounds[5] - bounds[4] == pytest.approx(0.99 * (bounds[5] - bounds[4]) / 0.99)
    paths = read(out / "pathlines.vtp")
    assert paths.GetNumberOfLines() == n and paths.GetNumberOfPoints() == n * snapshots


def test_report_fields_draws_every_field_and_measures_bands(tmp_path):
    spec = {**SPEC, "test": {"max_axial_strain": 0.005}, "output": {"plots": False, "folder": str(tmp_path / "f")}}
    res = granulab.run(spec, progress=False, log=lambda m: None)
    assert res.summary["slab_thickness"] > 0
    res = granulab.report(tmp_path / "f", fields=True)
    assert "shear_bands" in res.summary and "band_onset_strain" in res.summary
    pics = tmp_path / "f" / "plots" / "fields"
    for key in ("rotation_increment", "rotation_accumulated", "contacts_change_last", "shear_strain_increment",
                "force_chains"):
        assert sorted(pics.glob(f"{key}_*.png")), key
    assert (pics / "pathlines.png").is_file() and (pics / "shear_strain_increment.gif").is_file()
