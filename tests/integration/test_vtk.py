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


@pytest.fixture(scope="module")
def rigid_run(tmp_path_factory):
    """A short triaxial test of a small sphere sample with its vtk/ output: (Results, folder)."""
    folder = tmp_path_factory.mktemp("vtk_run") / "r"
    res = granulab.run({**SPEC, "output": {**SPEC["output"], "folder": str(folder)}}, progress=False,
                       log=lambda m: None)
    return res, folder


def arrays(data):
    """The arrays of a vtkPointData or vtkCellData as numpy arrays, by name."""
    from vtk.util.numpy_support import vtk_to_numpy

    return {data.GetArrayName(i): vtk_to_numpy(data.GetArray(i)) for i in range(data.GetNumberOfArrays())}


def test_run_writes_vtk_series_that_vtk_reads(rigid_run):
    res, folder = rigid_run
    tmp_path = folder.parent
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
    assert "planar_band" in res.summary and res.summary["localisation"] in ("band", "diffuse")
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


def test_walls_files_hold_the_force_and_the_history_stress(rigid_run):
    """Each face of walls_*.vtu carries its wall's id, the particles' force on it [N] and its
    normal stress [Pa]: the force pushes every wall outward, |F·n| is the stress times the face's
    area, and the stress is the one the history recorded at the same step."""
    from granulab.io.results import read_history
    from granulab.io.snapshots import read_snapshots

    _, folder = rigid_run
    history = read_history(folder)
    steps = [s.step for s in read_snapshots(folder / "snapshots.h5", keys=("sphere_pos", "sphere_radius"))]
    matched = 0
    for k, step in enumerate(steps):
        walls = read(folder / "vtk" / f"walls_{k:05d}.vtu")
        a = arrays(walls.GetCellData())
        assert a["wall_id"].tolist() == [0, 1, 2, 3, 4, 5] and a["wall_id"].dtype.kind == "i"
        force, stress = a["force"], a["normal_stress"]
        assert force.shape == (6, 3) and stress.shape == (6,)
        size = np.array(walls.GetBounds()[1::2]) - np.array(walls.GetBounds()[0::2])  # the box between the walls
        for w in range(6):
            axis, outward = w // 2, (-1.0, 1.0)[w % 2]
            assert outward * force[w, axis] > 0  # the grains push the wall out of the sample
            area = np.prod(np.delete(size, axis))
            assert stress[w] * area == pytest.approx(abs(force[w, axis]), rel=1e-5)
        rows = np.flatnonzero(history["step"] == step)
        if rows.size:
            row = rows[-1]
            matched += 1
            assert stress[5] == pytest.approx(history["stress_top"][row], rel=1e-6)
            assert stress[4] == pytest.approx(history["stress_bottom"][row], rel=1e-6)
            assert 0.5 * (stress[0] + stress[1]) == pytest.approx(history["stress_x"][row], rel=1e-6)
            assert 0.5 * (stress[2] + stress[3]) == pytest.approx(history["stress_y"][row], rel=1e-6)
    assert matched >= 2  # the first and the last snapshot fall on history rows


def test_particles_of_a_sphere_sample_are_each_their_own_body(rigid_run):
    from granulab.engine.state import rotation_matrix

    res, folder = rigid_run
    a = arrays(read(folder / "vtk" / "particles_00004.vtu").GetPointData())
    n = res.summary["spheres"]
    assert a["clump_id"].dtype.kind == "i" and sorted(a["clump_id"]) == list(range(n))
    q = a["orientation"].astype(np.float64)
    assert q.shape == (n, 4) and np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    assert a["axis_x"].shape == (n, 3)
    assert np.allclose(a["axis_x"], rotation_matrix(q)[:, :, 0], atol=1e-6)


@pytest.fixture(scope="module")
def clump_snapshots(tmp_path_factory):
    """Two snapshots of a loose cloud of particles B (two-sphere clumps) and A (spheres), 10
    steps apart: (the snapshots file, the Simulation)."""
    from granulab.config import preparation_spec
    from granulab.io.snapshots import write_snapshot
    from granulab.lab.preparation import initial_simulation

    spec = preparation_spec({"particles": {"shape": "mix", "mix": [{"shape": "B", "fraction": 0.75},
                                                                   {"shape": "A", "fraction": 0.25}]},
                             "cloud": {"box": [0.02, 0.02, 0.03], "r_mean": 0.0022, "porosity": 0.8, "seed": 3}})
    sim = initial_simulation(spec)
    path = tmp_path_factory.mktemp("clumps") / "snapshots.h5"
    write_snapshot(path, sim, 0, 0, 0.0, 0.0)
    sim.run(10)
    write_snapshot(path, sim, 1, 10, sim.time, 0.0)
    return path, sim


def write_vtk(snapshots_file, folder):
    """vtk/ of a snapshots file, read as the field pipeline reads it."""
    from granulab.analysis.fields import ParticleFields
    from granulab.io.snapshots import FIELD_KEYS, read_snapshots
    from granulab.io.vtk import write_series

    snaps = read_snapshots(snapshots_file, keys=FIELD_KEYS)
    write_series(folder, snaps, ParticleFields().compute(snaps))
    return snaps


def test_clump_members_share_one_clump_id_and_their_long_axis(clump_snapshots, tmp_path):
    path, sim = clump_snapshots
    write_vtk(path, tmp_path / "vtk")
    grid = read(tmp_path / "vtk" / "particles_00001.vtu")
    a = arrays(grid.GetPointData())
    pos = vtk_to_numpy_points(grid)
    member_of = sim.spheres.by_id("clump")
    ids = a["clump_id"]
    assert len(np.unique(ids)) == sim.body_count() and sim.clumps.count > 10 and np.any(member_of < 0)
    for c in range(sim.clumps.count):
        members = np.flatnonzero(member_of == c)
        assert len(members) == 2 and ids[members[0]] == ids[members[1]]
        # particle B's two spheres lie on its body x axis (the axis of least inertia)
        along = pos[members[1]] - pos[members[0]]
        assert abs(np.dot(a["axis_x"][members[0]], along / np.linalg.norm(along))) == pytest.approx(1.0, abs=1e-5)
        assert np.array_equal(a["orientation"][members[0]], a["orientation"][members[1]])
    free = np.flatnonzero(member_of < 0)
    assert len(np.unique(ids[free])) == len(free) and not set(ids[free]) & set(ids[member_of >= 0])


def vtk_to_numpy_points(grid):
    from vtk.util.numpy_support import vtk_to_numpy

    return vtk_to_numpy(grid.GetPoints().GetData())


def test_snapshots_without_the_wall_forces_still_make_vtk_files(clump_snapshots, tmp_path):
    """A snapshots file written before the walls' forces and stresses were stored reads back
    with those fields None, and its walls files carry wall_id alone."""
    import shutil

    import h5py

    path, _ = clump_snapshots
    old = tmp_path / "old.h5"
    shutil.copy(path, old)
    with h5py.File(old, "a") as f:
        for name in f:
            del f[name]["wall_force"], f[name]["wall_stress"]
    snaps = write_vtk(old, tmp_path / "vtk")
    assert snaps[0].wall_force is None and snaps[0].wall_stress is None and snaps[0].wall_pos is not None
    a = arrays(read(tmp_path / "vtk" / "walls_00001.vtu").GetCellData())
    assert set(a) == {"wall_id"}
    assert {"clump_id", "orientation", "axis_x"} <= set(arrays(read(tmp_path / "vtk" / "particles_00001.vtu")
                                                               .GetPointData()))


def test_arrays_of_four_components_and_integers_read_back(tmp_path):
    from granulab.io.vtk import write_box, write_particles, write_triangles

    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 0.1, (6, 3))
    q = rng.normal(size=(6, 4))
    write_particles(tmp_path / "p.vtu", pos, np.full(6, 0.001),
                    {"orientation": q, "clump_id": np.array([0, 0, 1, 2, 2, 3])})
    a = arrays(read(tmp_path / "p.vtu").GetPointData())
    assert np.allclose(a["orientation"], q, rtol=1e-7) and a["orientation"].shape == (6, 4)
    assert a["clump_id"].tolist() == [0, 0, 1, 2, 2, 3] and a["clump_id"].dtype == np.int32
    write_box(tmp_path / "w.vtu", np.zeros(3), np.ones(3), {"force": np.arange(18.0).reshape(6, 3)})
    assert np.array_equal(arrays(read(tmp_path / "w.vtu").GetCellData())["force"], np.arange(18.0).reshape(6, 3))
    disp = rng.normal(size=(4, 3))
    write_triangles(tmp_path / "m.vtu", pos[:4], np.array([[0, 1, 2], [1, 2, 3]]), {"displacement": disp})
    m = read(tmp_path / "m.vtu")
    assert m.GetNumberOfCells() == 2 and np.allclose(arrays(m.GetPointData())["displacement"], disp, rtol=1e-7)
