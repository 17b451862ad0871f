"""ParaView output (the ``vtk`` library's XML writers): particles, contacts, walls, pathlines.

For each snapshot of a test, in ``vtk/`` of the results folder:

    particles_NNNNN.vtu   one point per sphere (clump members carry their clump's fields), with
                          radius and every field of analysis.fields.particle_fields
    contacts_NNNNN.vtp    one line per particle contact between the two centres, with the
                          normal and shear force magnitudes [N] (force chains)
    walls_NNNNN.vtp       the six faces of the wall box
and ``particles.pvd``, ``contacts.pvd``, ``walls.pvd``: each kind as one time series (the time is the
axial strain in %, so that ParaView's time slider reads in strain), plus ``pathlines.vtp`` (one
polyline per sphere through its snapshot positions).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _vtk():
    try:
        import vtk
        from vtk.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    except ImportError:  # pragma: no cover - the vtk extra is part of the test install
        from ..errors import SpecError

        raise SpecError("output.vtk", True, "the vtk library: pip install 'granulab[vtk]'") from None
    return vtk, numpy_to_vtk, numpy_to_vtkIdTypeArray


def _array(numpy_to_vtk, name: str, values: np.ndarray):
    arr = numpy_to_vtk(np.ascontiguousarray(values, dtype=np.float64), deep=True)
    arr.SetName(name)
    return arr


def _points(vtk, numpy_to_vtk, xyz: np.ndarray):
    pts = vtk.vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(xyz, dtype=np.float64), deep=True))
    return pts


def _cells(vtk, id_array, connectivity: np.ndarray, per_cell: int):
    """A vtkCellArray of cells with ``per_cell`` point ids each (connectivity (C, per_cell))."""
    cells = vtk.vtkCellArray()
    n = connectivity.shape[0]
    offsets = np.arange(0, (n + 1) * per_cell, per_cell, dtype=np.int64)
    cells.SetData(id_array(offsets, deep=True), id_array(connectivity.reshape(-1).astype(np.int64), deep=True))
    return cells


def _write(vtk, writer_cls, data, path: Path) -> Path:
    w = writer_cls()
    w.SetFileName(str(path))
    w.SetInputData(data)
    w.SetDataModeToBinary()
    w.SetCompressorTypeToZLib()
    if not w.Write():
        raise OSError(f"could not write {path}")
    return path


def write_particles(path: Path, positions: np.ndarray, radius: np.ndarray, fields: dict[str, np.ndarray]) -> Path:
    vtk, numpy_to_vtk, id_array = _vtk()
    grid = vtk.vtkUnstructuredGrid()
    grid.SetPoints(_points(vtk, numpy_to_vtk, positions))
    n = len(radius)
    grid.SetCells(vtk.VTK_VERTEX, _cells(vtk, id_array, np.arange(n)[:, None], 1))
    pd = grid.GetPointData()
    pd.AddArray(_array(numpy_to_vtk, "radius", radius))
    for name, values in fields.items():
        pd.AddArray(_array(numpy_to_vtk, name, values))
    return _write(vtk, vtk.vtkXMLUnstructuredGridWriter, grid, path)


def write_lines(path: Path, positions: np.ndarray, pairs: np.ndarray, cell_fields: dict[str, np.ndarray]) -> Path:
    """Straight lines between positions[pairs[:, 0]] and positions[pairs[:, 1]]."""
    vtk, numpy_to_vtk, id_array = _vtk()
    poly = vtk.vtkPolyData()
    poly.SetPoints(_points(vtk, numpy_to_vtk, positions))
    poly.SetLines(_cells(vtk, id_array, np.asarray(pairs, dtype=np.int64).reshape(-1, 2), 2))
    cd = poly.GetCellData()
    for name, values in cell_fields.items():
        cd.AddArray(_array(numpy_to_vtk, name, values))
    return _write(vtk, vtk.vtkXMLPolyDataWriter, poly, path)


def write_box(path: Path, lo: np.ndarray, hi: np.ndarray) -> Path:
    """The six faces of the box [lo, hi] as quads."""
    vtk, numpy_to_vtk, id_array = _vtk()
    corners = np.array([[lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1], lo[2] if i & 4 == 0 else hi[2]]
                        for i in range(8)])
    faces = np.array([[0, 2, 6, 4], [1, 3, 7, 5], [0, 1, 5, 4], [2, 3, 7, 6], [0, 1, 3, 2], [4, 5, 7, 6]])
    poly = vtk.vtkPolyData()
    poly.SetPoints(_points(vtk, numpy_to_vtk, corners))
    poly.SetPolys(_cells(vtk, id_array, faces, 4))
    return _write(vtk, vtk.vtkXMLPolyDataWriter, poly, path)


def write_polylines(path: Path, tracks: np.ndarray) -> Path:
    """One polyline per track: tracks (T, N, 3) → N polylines of T points."""
    vtk, numpy_to_vtk, id_array = _vtk()
    t, n = tracks.shape[0], tracks.shape[1]
    points = np.ascontiguousarray(np.transpose(tracks, (1, 0, 2)).reshape(-1, 3))
    poly = vtk.vtkPolyData()
    poly.SetPoints(_points(vtk, numpy_to_vtk, points))
    poly.SetLines(_cells(vtk, id_array, np.arange(n * t).reshape(n, t), t))
    poly.GetCellData().AddArray(_array(numpy_to_vtk, "particle", np.arange(n, dtype=np.float64)))
    return _write(vtk, vtk.vtkXMLPolyDataWriter, poly, path)


def write_pvd(path: Path, entries: list[tuple[float, str]]) -> Path:
    """A ParaView collection: the files of one kind as a time series."""
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1">', "  <Collection>"]
    lines += [f'    <DataSet timestep="{t:.6g}" group="" part="0" file="{name}"/>' for t, name in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    path.write_text("\n".join(lines))
    return path


def write_series(folder: Path, snapshots: list[dict], fields: list[dict[str, np.ndarray]]) -> list[Path]:
    """The whole vtk/ output of a test from its snapshots and their particle fields."""
    folder.mkdir(parents=True, exist_ok=True)
    series = {"particles": [], "contacts": [], "walls": []}
    written = []
    for k, (snap, f) in enumerate(zip(snapshots, fields)):
        t = 100.0 * float(snap["axial_strain"])
        name = f"particles_{k:05d}.vtu"
        written.append(write_particles(folder / name, snap["sphere_pos"], snap["sphere_radius"], f))
        series["particles"].append((t, name))
        name = f"contacts_{k:05d}.vtp"
        written.append(write_lines(folder / name, snap["sphere_pos"], snap["contact_pair"],
                                   {"normal_force": snap["contact_normal_force"],
                                    "shear_force": snap["contact_shear_force"]}))
        series["contacts"].append((t, name))
        w = snap["wall_pos"]
        name = f"walls_{k:05d}.vtp"
        written.append(write_box(folder / name, np.array([w[0], w[2], w[4]]), np.array([w[1], w[3], w[5]])))
        series["walls"].append((t, name))
    for kind, entries in series.items():
        written.append(write_pvd(folder / f"{kind}.pvd", entries))
    tracks = np.stack([s["sphere_pos"] for s in snapshots])
    written.append(write_polylines(folder / "pathlines.vtp", tracks))
    return written
