"""ParaView output: particles, contacts, walls, pathlines and local porosity, as VTK XML files.

For each snapshot of a test, in ``vtk/`` of the results folder:

    particles_NNNNN.vtu   one point per sphere (clump members carry their clump's fields), with
                          radius and every field of analysis.fields.ParticleFields, and
                          local_porosity (the porosity of the grid cell that holds the sphere)
    contacts_NNNNN.vtu    one line per particle contact between the two centres, with the
                          normal and shear force magnitudes [N] (force chains)
    walls_NNNNN.vtu       the six faces of the wall box (quads)
    porosity_NNNNN.vti    the local porosity grid (an image over the sample's current box, one
                          value per cell: it follows the deformed sample)
and ``particles.pvd``, ``contacts.pvd``, ``walls.pvd``, ``porosity.pvd``: each kind as one time
series (the time is the axial strain in %, so that ParaView's time slider reads in strain), plus
``pathlines.vtu`` (one polyline per sphere through its snapshot positions).

The files are written by pyevtk (pyevtk.hl: pointsToVTK, unstructuredGridToVTK, imageToVTK;
pyevtk.vtk.VtkGroup for the .pvd collections): VTK XML with raw binary appended data. pyevtk's
high-level writers make unstructured grids (.vtu) of every point and cell set, so contacts,
walls and pathlines are .vtu files (VTK_LINE, VTK_QUAD and VTK_POLY_LINE cells), not PolyData.
Positions and radii are Float64; the fields Float32 (7 digits, plenty for pictures; the exact
values are in snapshots.h5 and fields.h5), connectivity Int32 or Int64.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pyevtk.hl import imageToVTK, pointsToVTK, unstructuredGridToVTK
from pyevtk.vtk import VtkFile, VtkGroup, VtkLine, VtkPolyLine, VtkQuad, VtkTriangle, VtkUnstructuredGrid


def _base(path: Path, ext: str) -> str:
    """pyevtk takes the file name without its extension and adds its own."""
    path = Path(path)
    if path.suffix != ext:
        raise ValueError(f"{path.name}: pyevtk writes this kind of file as {ext}, not {path.suffix or 'no extension'}")
    return str(path.with_suffix(""))


def _array(values, exact: bool = False):
    """A field for pyevtk: one 1-D array (scalars) or a tuple of 3 contiguous 1-D arrays (vectors)."""
    a = np.asarray(values, dtype=np.float64 if exact else np.float32)
    if a.ndim == 1:
        return np.ascontiguousarray(a)
    if a.ndim == 2 and a.shape[1] == 3:
        return tuple(np.ascontiguousarray(a[:, i]) for i in range(3))
    raise ValueError(f"a field must be (N,) or (N, 3), not {a.shape}")


def _arrays(fields: dict[str, np.ndarray], exact: tuple = ()) -> dict | None:
    return {k: _array(v, k in exact) for k, v in fields.items()} or None


def _xyz(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    return tuple(np.ascontiguousarray(p[:, i]) for i in range(3))


def _index(connectivity: np.ndarray) -> np.ndarray:
    c = np.asarray(connectivity).reshape(-1)
    big = c.size and int(c.max()) >= 2 ** 31 - 1
    return c.astype(np.int64 if big else np.int32)


def _grid(path: Path, positions: np.ndarray, connectivity: np.ndarray, offsets: np.ndarray, cell_type: int,
          cell_fields: dict[str, np.ndarray]) -> Path:
    """Cells of one type over the points as an unstructured grid (.vtu)."""
    base = _base(path, VtkUnstructuredGrid.ext)
    x, y, z = _xyz(positions)
    offsets = np.asarray(offsets, dtype=np.int64)
    types = np.full(len(offsets), cell_type, dtype=np.uint8)
    cell_data = _arrays(cell_fields)
    if len(offsets):
        unstructuredGridToVTK(base, x, y, z, _index(connectivity), offsets, types, cellData=cell_data)
        return Path(path)
    # pyevtk 1.7 leaves out NumberOfCells when there are no cells (it tests the count for truth),
    # which VTK's reader refuses; the same file through pyevtk's own VtkFile, the count as text
    w = VtkFile(base, VtkUnstructuredGrid)
    w.openGrid()
    w.openPiece(npoints=x.size, ncells="0")
    w.openElement("Points")
    w.addData("points", (x, y, z))
    w.closeElement("Points")
    w.openElement("Cells")
    empty = np.zeros(0, dtype=np.int32)
    for name, values in (("connectivity", empty), ("offsets", offsets), ("types", types)):
        w.addData(name, values)
    w.closeElement("Cells")
    if cell_data:
        w.openData("Cell")
        for k, v in cell_data.items():
            w.addData(k, v)
        w.closeData("Cell")
    w.closePiece()
    w.closeGrid()
    w.appendData((x, y, z)).appendData(empty).appendData(offsets).appendData(types)
    for v in (cell_data or {}).values():
        w.appendData(v)
    w.save()
    return Path(path)


def write_particles(path: Path, positions: np.ndarray, radius: np.ndarray, fields: dict[str, np.ndarray]) -> Path:
    """Spheres as vertices (an unstructured grid, .vtu) with their radius [m] and per-sphere fields."""
    x, y, z = _xyz(positions)
    pointsToVTK(_base(path, VtkUnstructuredGrid.ext), x, y, z,
                data=_arrays({"radius": radius, **fields}, exact=("radius",)))
    return Path(path)


def write_lines(path: Path, positions: np.ndarray, pairs: np.ndarray, cell_fields: dict[str, np.ndarray]) -> Path:
    """Straight lines between positions[pairs[:, 0]] and positions[pairs[:, 1]] (.vtu)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return _grid(path, positions, pairs, np.arange(2, 2 * len(pairs) + 1, 2), VtkLine.tid, cell_fields)


def write_triangles(path: Path, positions: np.ndarray, triangles: np.ndarray) -> Path:
    """A triangle mesh (the membrane): nodes ``positions``, cells ``triangles`` (T, 3) (.vtu)."""
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    return _grid(path, positions, triangles, np.arange(3, 3 * len(triangles) + 1, 3), VtkTriangle.tid, {})


def write_box(path: Path, lo: np.ndarray, hi: np.ndarray) -> Path:
    """The six faces of the box [lo, hi] as quads (.vtu)."""
    corners = np.array([[lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1], lo[2] if i & 4 == 0 else hi[2]]
                        for i in range(8)])
    faces = np.array([[0, 2, 6, 4], [1, 3, 7, 5], [0, 1, 5, 4], [2, 3, 7, 6], [0, 1, 3, 2], [4, 5, 7, 6]])
    return _grid(path, corners, faces, np.arange(4, 25, 4), VtkQuad.tid, {})


def write_polylines(path: Path, tracks: np.ndarray) -> Path:
    """One polyline per track: tracks (T, N, 3) → N polylines of T points (.vtu)."""
    t, n = tracks.shape[0], tracks.shape[1]
    points = np.transpose(tracks, (1, 0, 2)).reshape(-1, 3)
    return _grid(path, points, np.arange(n * t), np.arange(t, n * t + 1, t), VtkPolyLine.tid,
                 {"particle": np.arange(n, dtype=np.float64)})


def write_image(path: Path, lo: np.ndarray, hi: np.ndarray, cell_fields: dict[str, np.ndarray]) -> Path:
    """A regular grid over the box [lo, hi] with one value per cell: cell_fields of (nx, ny, nz) (.vti)."""
    shape = np.asarray(next(iter(cell_fields.values()))).shape
    lo = np.asarray(lo, dtype=np.float64)
    spacing = (np.asarray(hi, dtype=np.float64) - lo) / np.array(shape)
    # pyevtk writes 3-D arrays in VTK's cell order (x fastest, then y, then z)
    data = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in cell_fields.items()}
    imageToVTK(_base(path, ".vti"), origin=tuple(float(v) for v in lo), spacing=tuple(float(v) for v in spacing),
               cellData=data)
    return Path(path)


def write_pvd(path: Path, entries: list[tuple[float, str]]) -> Path:
    """A ParaView collection (.pvd): the files of one kind (names relative to its folder) as a time series."""
    full = Path(path).absolute()  # VtkGroup makes the names relative to the folder of the .pvd
    group = VtkGroup(_base(full, ".pvd"))
    for t, name in entries:
        group.addFile(str(full.parent / name), sim_time=float(f"{t:.6g}"))
    group.save()
    return Path(path)


def write_series(folder: Path, snapshots, fields, porosity=None) -> list[Path]:
    """The whole vtk/ output of a test from its snapshots (analysis.snapshot.Snapshot), their
    particle fields (analysis.fields.ParticleFields) and, optional, their local porosity
    (analysis.porosity.LocalPorosity)."""
    folder.mkdir(parents=True, exist_ok=True)
    series = {"particles": [], "contacts": [], "walls": []}
    maps = porosity.maps if porosity is not None else None
    if maps is not None:
        series["porosity"] = []
    written = []
    for k, (snap, f) in enumerate(zip(snapshots, fields.frames)):
        t = 100.0 * float(snap.axial_strain)
        name = f"particles_{k:05d}.vtu"
        point_fields = dict(f, local_porosity=maps[k].particle) if maps is not None else f
        written.append(write_particles(folder / name, snap.sphere_pos, snap.sphere_radius, point_fields))
        series["particles"].append((t, name))
        name = f"contacts_{k:05d}.vtu"
        written.append(write_lines(folder / name, snap.sphere_pos, snap.contact_pair,
                                   {"normal_force": snap.contact_normal_force,
                                    "shear_force": snap.contact_shear_force}))
        series["contacts"].append((t, name))
        w = snap.wall_pos
        # walls a flexible boundary replaced are parked far away: draw the box round the particles there
        reach = snap.sphere_pos + snap.sphere_radius[:, None]
        lo = np.maximum([w[0], w[2], w[4]], (snap.sphere_pos - snap.sphere_radius[:, None]).min(axis=0))
        hi = np.minimum([w[1], w[3], w[5]], reach.max(axis=0))
        name = f"walls_{k:05d}.vtu"
        written.append(write_box(folder / name, lo, hi))
        series["walls"].append((t, name))
        if snap.membrane_pos is not None:
            series.setdefault("membrane", [])
            name = f"membrane_{k:05d}.vtu"
            written.append(write_triangles(folder / name, snap.membrane_pos, snap.membrane_tri))
            series["membrane"].append((t, name))
        if maps is not None:
            name = f"porosity_{k:05d}.vti"
            p = maps[k]
            written.append(write_image(folder / name, p.lo, p.hi, {"porosity": p.porosity}))
            series["porosity"].append((t, name))
    for kind, entries in series.items():
        written.append(write_pvd(folder / f"{kind}.pvd", entries))
    tracks = np.stack([s.sphere_pos for s in snapshots])
    written.append(write_polylines(folder / "pathlines.vtu", tracks))
    return written
