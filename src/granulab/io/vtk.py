"""ParaView output: particles, contacts, walls, membrane, pathlines and local porosity, as VTK XML files.

For each snapshot of a test, in ``vtk/`` of the results folder:

    particles_NNNNN.vtu   one point per sphere, with radius, every field of
                          analysis.fields.ParticleFields (clump members carry their clump's
                          fields), local_porosity (the porosity of the grid cell that holds the
                          sphere) and the sphere's body: clump_id, orientation, axis_x
    contacts_NNNNN.vtu    one line per particle contact between the two centres, with the
                          normal and shear force magnitudes (force chains)
    walls_NNNNN.vtu       the six faces of the wall box (quads, in the order x−, x+, y−, y+, z−,
                          z+), each with its wall_id, force and normal_stress; of a cylindrical
                          sample, its two platens (polygons) and the cylinder wall (48 quads
                          round it), each cell with its wall's data
    membrane_NNNNN.vtu    a membrane's triangles (flexible boundaries), with each node's
                          displacement, grain_force and total_force
    porosity_NNNNN.vti    the local porosity grid (an image over the sample's current box, one
                          value per cell: it follows the deformed sample)
and ``particles.pvd``, ``contacts.pvd``, ``walls.pvd``, ``membrane.pvd``, ``porosity.pvd``: each
kind as one time series (the time is the axial strain in %, so that ParaView's time slider reads
in strain), plus ``pathlines.vtu`` (one polyline per sphere through its snapshot positions).

Units: every array is in SI units, the array names carry none: lengths [m], velocities [m/s],
forces [N], stresses [Pa], angles [rad]; counts, strains, porosities and ids are [-]. The arrays
(point data P, cell data C; components):

    particles   radius P 1 [m]; displacement P 3 [m] (since the first snapshot);
                displacement_magnitude P 1 [m]; velocity P 3 [m/s]; rotation_increment,
                rotation_accumulated P 1 [rad]; contacts, contacts_change_start,
                contacts_change_last P 1 [-]; shear_strain_increment, shear_strain,
                volumetric_strain P 1 [-] (where the strain is computed); local_porosity P 1 [-];
                clump_id P 1 (Int) [-]: the index of the body the sphere belongs to, the members of
                one clump share it and a free-standing sphere is a body of its own (bodies: the
                free spheres in id order, then the clumps in index order, as Snapshot.bodies);
                orientation P 4 [-]: the body's unit quaternion (w, x, y, z), from the body frame
                (a clump's principal frame) to the lab frame: the Quaternion orientation mode of
                ParaView's 3D Glyphs representation; axis_x P 3 [-]: the body frame's x axis in
                the lab frame, a unit vector (for a clump its axis of least inertia, the long axis
                of an elongated grain): the orientation array of ParaView's Glyph filter
    contacts    normal_force C 1 [N], shear_force C 1 [N] (magnitudes)
    walls       wall_id C 1 (Int) [-]: 0 x−, 1 x+, 2 y−, 3 y+, 4 z−, 5 z+ (WALL_NAMES), in a
                cylindrical sample 0 z−, 1 z+, 2 r (the cylinder, CYLINDER_WALL_NAMES);
                force C 3 [N]: the force of the particles on the wall in the last step before the
                snapshot; normal_stress C 1 [Pa]: |F·n| over the wall's area as the history
                measures it (compression positive). A wall a flexible boundary replaced carries
                no force; its face is drawn round the particles.
    membrane    displacement P 3 [m]: of each node since the first snapshot; grain_force P 3 [N]:
                the contact force of the particles on the node; total_force P 3 [N]: the whole
                force that moved the node in the last step (edge springs, pressure and grains)
    porosity    porosity C 1 [-]
    pathlines   particle C 1 [-]: the sphere's id

Snapshots written before the walls' and the membrane's forces were stored give walls files with
wall_id alone and membrane files with the displacement alone.

The files are written by pyevtk: its VtkFile for the unstructured grids (.vtu: VTK_VERTEX,
VTK_LINE, VTK_QUAD, VTK_POLYGON, VTK_TRIANGLE and VTK_POLY_LINE cells; arrays of any number of components),
pyevtk.hl.imageToVTK for the .vti images and pyevtk.vtk.VtkGroup for the .pvd collections: VTK
XML with raw binary appended data. Positions and radii are Float64; the other fields Float32 (7
digits, plenty for pictures; the exact values are in snapshots.h5 and fields.h5), ids and
connectivity Int32 or Int64.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pyevtk.hl import imageToVTK
from pyevtk.vtk import (VtkFile, VtkGroup, VtkLine, VtkPolygon, VtkPolyLine, VtkQuad, VtkTriangle, VtkUnstructuredGrid,
                        VtkVertex)

from ..engine.state import rotation_matrix


def _base(path: Path, ext: str) -> str:
    """pyevtk takes the file name without its extension and adds its own."""
    path = Path(path)
    if path.suffix != ext:
        raise ValueError(f"{path.name}: pyevtk writes this kind of file as {ext}, not {path.suffix or 'no extension'}")
    return str(path.with_suffix(""))


def _array(values, exact: bool = False) -> np.ndarray:
    """A field as (n,) or (n, k) C-contiguous values: floats as Float32 (Float64 when ``exact``),
    integers as Int32 (Int64 when they do not fit)."""
    a = np.asarray(values)
    if np.issubdtype(a.dtype, np.integer) or a.dtype == np.bool_:
        a = _index(a).reshape(a.shape)
    else:
        a = a.astype(np.float64 if exact else np.float32)
    if a.ndim not in (1, 2):
        raise ValueError(f"a field must be (N,) or (N, components), not {a.shape}")
    return np.ascontiguousarray(a)


def _arrays(fields: dict[str, np.ndarray], exact: tuple = ()) -> dict[str, np.ndarray]:
    return {k: _array(v, k in exact) for k, v in fields.items()}


def _xyz(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    return tuple(np.ascontiguousarray(p[:, i]) for i in range(3))


def _index(connectivity: np.ndarray) -> np.ndarray:
    c = np.asarray(connectivity).reshape(-1)
    big = c.size and (int(c.max()) >= 2 ** 31 - 1 or int(c.min()) < -2 ** 31)
    return c.astype(np.int64 if big else np.int32)


def _data_section(w: VtkFile, kind: str, fields: dict[str, np.ndarray]) -> None:
    """The headers of the point or cell arrays (``kind`` "Point" or "Cell"); the first scalar
    and the first 3-vector are the active ones ParaView shows first."""
    if not fields:
        return
    scalars = next((k for k, v in fields.items() if v.ndim == 1), None)
    vectors = next((k for k, v in fields.items() if v.ndim == 2 and v.shape[1] == 3), None)
    w.openData(kind, scalars=scalars, vectors=vectors)
    for k, v in fields.items():
        w.addHeader(k, v.dtype.name, v.shape[0], 1 if v.ndim == 1 else v.shape[1])
    w.closeData(kind)


def _grid(path: Path, positions: np.ndarray, connectivity: np.ndarray, offsets: np.ndarray, cell_type,
          cell_fields: dict[str, np.ndarray], point_fields: dict[str, np.ndarray] | None = None,
          exact: tuple = ()) -> Path:
    """Cells of one type (or of a type each: ``cell_type`` an array) over the points as an unstructured grid (.vtu), with arrays of any
    number of components per point and per cell (``exact``: the names kept as Float64). Written
    with pyevtk's VtkFile (its high-level writers take scalars and 3-vectors only, and leave out
    NumberOfCells when there are no cells, which VTK's reader refuses: the count goes as text)."""
    base = _base(path, VtkUnstructuredGrid.ext)
    x, y, z = _xyz(positions)
    offsets = np.asarray(offsets, dtype=np.int64)
    types = np.broadcast_to(np.asarray(cell_type, dtype=np.uint8), (len(offsets),)).copy()  # one, or one per cell
    connectivity = _index(connectivity) if len(offsets) else np.zeros(0, dtype=np.int32)
    points, cells = _arrays(point_fields or {}, exact), _arrays(cell_fields, exact)
    w = VtkFile(base, VtkUnstructuredGrid)
    w.openGrid()
    w.openPiece(npoints=x.size, ncells=str(len(offsets)))
    w.openElement("Points")
    w.addData("points", (x, y, z))
    w.closeElement("Points")
    w.openElement("Cells")
    for name, values in (("connectivity", connectivity), ("offsets", offsets), ("types", types)):
        w.addData(name, values)
    w.closeElement("Cells")
    _data_section(w, "Point", points)
    _data_section(w, "Cell", cells)
    w.closePiece()
    w.closeGrid()
    w.appendData((x, y, z)).appendData(connectivity).appendData(offsets).appendData(types)
    for v in (*points.values(), *cells.values()):
        w.appendData(v.reshape(-1))  # (n, k) in C order: the k components of each point or cell in turn
    w.save()
    return Path(path)


def write_particles(path: Path, positions: np.ndarray, radius: np.ndarray, fields: dict[str, np.ndarray]) -> Path:
    """Spheres as vertices (an unstructured grid, .vtu) with their radius [m] and per-sphere
    fields ((N,) or (N, k) arrays)."""
    n = len(np.asarray(radius))
    return _grid(path, positions, np.arange(n), np.arange(1, n + 1), VtkVertex.tid, {},
                 {"radius": radius, **fields}, exact=("radius",))


def write_lines(path: Path, positions: np.ndarray, pairs: np.ndarray, cell_fields: dict[str, np.ndarray]) -> Path:
    """Straight lines between positions[pairs[:, 0]] and positions[pairs[:, 1]] (.vtu)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return _grid(path, positions, pairs, np.arange(2, 2 * len(pairs) + 1, 2), VtkLine.tid, cell_fields)


def write_triangles(path: Path, positions: np.ndarray, triangles: np.ndarray,
                    point_fields: dict[str, np.ndarray] | None = None) -> Path:
    """A triangle mesh (the membrane): nodes ``positions``, cells ``triangles`` (T, 3), with
    per-node fields ((M,) or (M, k) arrays) (.vtu)."""
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    return _grid(path, positions, triangles, np.arange(3, 3 * len(triangles) + 1, 3), VtkTriangle.tid, {},
                 point_fields)


def write_box(path: Path, lo: np.ndarray, hi: np.ndarray, cell_fields: dict[str, np.ndarray] | None = None) -> Path:
    """The six faces of the box [lo, hi] as quads, in the order x−, x+, y−, y+, z−, z+ (the
    walls' order), with per-face fields ((6,) or (6, k) arrays) (.vtu)."""
    corners = np.array([[lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1], lo[2] if i & 4 == 0 else hi[2]]
                        for i in range(8)])
    faces = np.array([[0, 2, 6, 4], [1, 3, 7, 5], [0, 1, 5, 4], [2, 3, 7, 6], [0, 1, 3, 2], [4, 5, 7, 6]])
    return _grid(path, corners, faces, np.arange(4, 25, 4), VtkQuad.tid, cell_fields or {})


CYLINDER_FACETS = 48  # quads round a cylinder wall in the walls files


def write_cylinder(path: Path, centre, radius: float, z0: float, z1: float,
                   cell_fields: dict[str, np.ndarray] | None = None) -> Path:
    """A cylindrical cell: its two platens (z = z0 and z1, polygons of CYLINDER_FACETS sides) and
    its wall (CYLINDER_FACETS quads round the axis through ``centre`` (x, y) [m], radius [m]),
    cells in the walls' order z−, z+, r; per-wall fields ((3,) or (3, k) arrays) are given to
    each of the wall's cells (.vtu)."""
    n = CYLINDER_FACETS
    angle = 2.0 * np.pi * np.arange(n) / n
    ring = np.stack([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle)], axis=1)
    points = np.concatenate([np.column_stack([ring, np.full(n, z0)]), np.column_stack([ring, np.full(n, z1)])])
    k = np.arange(n)
    quads = np.stack([k, (k + 1) % n, n + (k + 1) % n, n + k], axis=1)
    connectivity = np.concatenate([k, n + k, quads.ravel()])
    offsets = np.concatenate([[n, 2 * n], 2 * n + 4 * np.arange(1, n + 1)])
    types = np.concatenate([[VtkPolygon.tid] * 2, [VtkQuad.tid] * n])
    owner = np.concatenate([[0, 1], np.full(n, 2)])  # the cells' walls: z−, z+, r
    fields = {name: np.asarray(values)[owner] for name, values in (cell_fields or {}).items()}
    return _grid(path, points, connectivity, offsets, types, fields)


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


WALL_NAMES = ("x-", "x+", "y-", "y+", "z-", "z+")  # wall_id 0 … 5 of the walls files
CYLINDER_WALL_NAMES = ("z-", "z+", "r")  # wall_id 0 … 2 of a cylindrical sample's


def body_fields(snap) -> dict[str, np.ndarray]:
    """Each sphere's body: clump_id (N,) (the body index of Snapshot.bodies: a free-standing
    sphere is its own body), and with orientations orientation (N, 4), the body's unit
    quaternion (w, x, y, z) from its frame to the lab frame, and axis_x (N, 3) = R(q)·(1, 0, 0),
    the body's x axis in the lab frame [-]."""
    _, body = snap.bodies()
    out = {"clump_id": np.asarray(body, dtype=np.int64)}
    if snap.sphere_ori is not None:
        q = np.asarray(snap.sphere_ori, dtype=np.float64)
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        out["orientation"] = q
        out["axis_x"] = rotation_matrix(q)[:, :, 0]
    return out


def wall_fields(snap) -> dict[str, np.ndarray]:
    """The faces' data of the walls file: wall_id (W,) (WALL_NAMES; a cylinder's CYLINDER_WALL_NAMES),
    and where the snapshot has them force (W, 3) [N] (of the particles on each wall) and
    normal_stress (W,) [Pa]."""
    names = CYLINDER_WALL_NAMES if snap.cylinder is not None else WALL_NAMES
    out = {"wall_id": np.arange(len(names), dtype=np.int64)}
    if snap.wall_force is not None:
        out["force"] = np.asarray(snap.wall_force, dtype=np.float64).reshape(-1, 3)
    if snap.wall_stress is not None:
        out["normal_stress"] = np.asarray(snap.wall_stress, dtype=np.float64)
    return out


def membrane_fields(snap, first) -> dict[str, np.ndarray]:
    """The nodes' data of the membrane file: displacement (M, 3) [m] = x − x(first), the node's
    move since the snapshot ``first`` (when it has the same nodes), and where the snapshot has
    them grain_force (M, 3) [N] (the particles' contact force on the node) and total_force
    (M, 3) [N] (springs, pressure and particles)."""
    out = {}
    pos = np.asarray(snap.membrane_pos)
    if first is not None and first.membrane_pos is not None and np.shape(first.membrane_pos) == pos.shape:
        out["displacement"] = pos - np.asarray(first.membrane_pos)
    if snap.membrane_grain_force is not None:
        out["grain_force"] = snap.membrane_grain_force
    if snap.membrane_force is not None:
        out["total_force"] = snap.membrane_force
    return out


def drawn_box(snap) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) [m] of the walls file: the walls, except where a flexible boundary replaced them
    (parked far away): there the particles' extent."""
    w = snap.wall_pos
    pos, r = snap.sphere_pos, snap.sphere_radius[:, None]
    lo = np.maximum([w[0], w[2], w[4]], (pos - r).min(axis=0))
    hi = np.minimum([w[1], w[3], w[5]], (pos + r).max(axis=0))
    return lo, hi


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
    first_membrane = next((s for s in snapshots if s.membrane_pos is not None), None)
    for k, (snap, f) in enumerate(zip(snapshots, fields.frames)):
        t = 100.0 * float(snap.axial_strain)
        name = f"particles_{k:05d}.vtu"
        point_fields = dict(f, local_porosity=maps[k].particle) if maps is not None else dict(f)
        point_fields.update(body_fields(snap))
        written.append(write_particles(folder / name, snap.sphere_pos, snap.sphere_radius, point_fields))
        series["particles"].append((t, name))
        name = f"contacts_{k:05d}.vtu"
        written.append(write_lines(folder / name, snap.sphere_pos, snap.contact_pair,
                                   {"normal_force": snap.contact_normal_force,
                                    "shear_force": snap.contact_shear_force}))
        series["contacts"].append((t, name))
        name = f"walls_{k:05d}.vtu"
        if snap.cylinder is not None:
            cx, cy, radius, z0, z1 = snap.cylinder
            written.append(write_cylinder(folder / name, (cx, cy), radius, z0, z1, wall_fields(snap)))
        else:
            written.append(write_box(folder / name, *drawn_box(snap), wall_fields(snap)))
        series["walls"].append((t, name))
        if snap.membrane_pos is not None:
            series.setdefault("membrane", [])
            name = f"membrane_{k:05d}.vtu"
            written.append(write_triangles(folder / name, snap.membrane_pos, snap.membrane_tri,
                                           membrane_fields(snap, first_membrane)))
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
