"""ParaView output: particles, contacts, walls, pathlines and local porosity, as VTK XML files.

For each snapshot of a test, in ``vtk/`` of the results folder:

    particles_NNNNN.vtu   one point per sphere (clump members carry their clump's fields), with
                          radius and every field of analysis.fields.particle_fields, and
                          local_porosity (the porosity of the grid cell that holds the sphere)
    contacts_NNNNN.vtp    one line per particle contact between the two centres, with the
                          normal and shear force magnitudes [N] (force chains)
    walls_NNNNN.vtp       the six faces of the wall box
    porosity_NNNNN.vti    the local porosity grid (an image over the sample's current box, one
                          value per cell: it follows the deformed sample)
and ``particles.pvd``, ``contacts.pvd``, ``walls.pvd``, ``porosity.pvd``: each kind as one time
series (the time is the axial strain in %, so that ParaView's time slider reads in strain), plus
``pathlines.vtp`` (one polyline per sphere through its snapshot positions).

The files are written here with numpy, without the vtk library: XML headers and the arrays as
raw binary appended data (little-endian, UInt64 block sizes), which VTK's readers and ParaView
read. Positions and radii are Float64; the fields Float32 (7 digits, plenty for pictures; the
exact values are in snapshots.h5 and fields.h5), ids Int32 or Int64.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.float32): "Float32", np.dtype(np.int64): "Int64",
          np.dtype(np.int32): "Int32", np.dtype(np.uint8): "UInt8"}
_VERTEX, _LINE, _POLY_LINE, _QUAD = 1, 3, 4, 9


class _Appended:
    """The XML of one file and its appended raw data blocks."""

    def __init__(self):
        self.blocks: list[bytes] = []
        self.offset = 0

    def array(self, values: np.ndarray, name: str | None = None, components: int | None = None) -> str:
        values = np.ascontiguousarray(values)
        if values.dtype.byteorder == ">" or (values.dtype.byteorder == "=" and sys.byteorder == "big"):
            values = values.astype(values.dtype.newbyteorder("<"))
        data = values.tobytes()
        if components is None:
            components = 1 if values.ndim == 1 else int(np.prod(values.shape[1:]))
        label = f' Name="{name}"' if name else ""
        kind = _TYPES[np.dtype(f"{values.dtype.kind}{values.dtype.itemsize}")]
        xml = (f'<DataArray type="{kind}"{label} '
               f'NumberOfComponents="{components}" format="appended" offset="{self.offset}"/>')
        self.blocks.append(np.uint64(len(data)).astype("<u8").tobytes())
        self.blocks.append(data)
        self.offset += 8 + len(data)
        return xml

    def write(self, path: Path, kind: str, body: str) -> Path:
        head = (f'<?xml version="1.0"?>\n<VTKFile type="{kind}" version="1.0" byte_order="LittleEndian" '
                f'header_type="UInt64">\n{body}\n<AppendedData encoding="raw">\n_')
        with open(path, "wb") as f:
            f.write(head.encode())
            for block in self.blocks:
                f.write(block)
            f.write(b"\n</AppendedData>\n</VTKFile>\n")
        return path


def _field(values: np.ndarray) -> np.ndarray:
    return np.asarray(values, dtype=np.float32)


def _data(app: _Appended, tag: str, fields: dict[str, np.ndarray], exact: tuple = ()) -> str:
    if not fields:
        return ""
    arrays = "".join(app.array(np.asarray(v, dtype=np.float64) if k in exact else _field(v), k)
                     for k, v in fields.items())
    return f"<{tag}>{arrays}</{tag}>"


def _points(app: _Appended, xyz: np.ndarray) -> str:
    return f"<Points>{app.array(np.asarray(xyz, dtype=np.float64).reshape(-1, 3), components=3)}</Points>"


def _cells(app: _Appended, connectivity: np.ndarray, offsets: np.ndarray) -> str:
    big = connectivity.size and int(connectivity.max()) >= 2 ** 31 - 1
    kind = np.int64 if big else np.int32
    return (app.array(connectivity.reshape(-1).astype(kind), "connectivity")
            + app.array(offsets.astype(np.int64), "offsets"))


def write_particles(path: Path, positions: np.ndarray, radius: np.ndarray, fields: dict[str, np.ndarray]) -> Path:
    """Spheres as vertices (an unstructured grid) with their radius [m] and per-sphere fields."""
    app = _Appended()
    n = len(radius)
    point_data = _data(app, "PointData", {"radius": radius, **fields}, exact=("radius",))
    pts = _points(app, positions)
    cells = "<Cells>" + _cells(app, np.arange(n), np.arange(1, n + 1)) + \
            app.array(np.full(n, _VERTEX, dtype=np.uint8), "types") + "</Cells>"
    body = (f'<UnstructuredGrid><Piece NumberOfPoints="{n}" NumberOfCells="{n}">{point_data}{pts}{cells}'
            f"</Piece></UnstructuredGrid>")
    return app.write(path, "UnstructuredGrid", body)


def _poly(path: Path, positions: np.ndarray, kind: str, connectivity: np.ndarray, offsets: np.ndarray,
          cell_fields: dict[str, np.ndarray]) -> Path:
    app = _Appended()
    n_points, n_cells = len(positions), len(offsets)
    cell_data = _data(app, "CellData", cell_fields)
    pts = _points(app, positions)
    cells = f"<{kind}>" + _cells(app, connectivity, offsets) + f"</{kind}>"
    counts = {k: (n_cells if k == kind else 0) for k in ("Verts", "Lines", "Strips", "Polys")}
    attrs = " ".join(f'NumberOf{k}="{v}"' for k, v in counts.items())
    body = f'<PolyData><Piece NumberOfPoints="{n_points}" {attrs}>{cell_data}{pts}{cells}</Piece></PolyData>'
    return app.write(path, "PolyData", body)


def write_lines(path: Path, positions: np.ndarray, pairs: np.ndarray, cell_fields: dict[str, np.ndarray]) -> Path:
    """Straight lines between positions[pairs[:, 0]] and positions[pairs[:, 1]]."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return _poly(path, positions, "Lines", pairs, np.arange(2, 2 * len(pairs) + 1, 2), cell_fields)


def write_box(path: Path, lo: np.ndarray, hi: np.ndarray) -> Path:
    """The six faces of the box [lo, hi] as quads."""
    corners = np.array([[lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1], lo[2] if i & 4 == 0 else hi[2]]
                        for i in range(8)])
    faces = np.array([[0, 2, 6, 4], [1, 3, 7, 5], [0, 1, 5, 4], [2, 3, 7, 6], [0, 1, 3, 2], [4, 5, 7, 6]])
    return _poly(path, corners, "Polys", faces, np.arange(4, 25, 4), {})


def write_polylines(path: Path, tracks: np.ndarray) -> Path:
    """One polyline per track: tracks (T, N, 3) → N polylines of T points."""
    t, n = tracks.shape[0], tracks.shape[1]
    points = np.transpose(tracks, (1, 0, 2)).reshape(-1, 3)
    return _poly(path, points, "Lines", np.arange(n * t), np.arange(t, n * t + 1, t),
                 {"particle": np.arange(n, dtype=np.float64)})


def write_image(path: Path, lo: np.ndarray, hi: np.ndarray, cell_fields: dict[str, np.ndarray]) -> Path:
    """A regular grid over the box [lo, hi] with one value per cell: cell_fields of (nx, ny, nz)."""
    app = _Appended()
    shape = next(iter(cell_fields.values())).shape
    spacing = (np.asarray(hi, dtype=np.float64) - np.asarray(lo, dtype=np.float64)) / np.array(shape)
    extent = f"0 {shape[0]} 0 {shape[1]} 0 {shape[2]}"
    # VTK's cell order: x fastest, then y, then z
    data = _data(app, "CellData", {k: np.asarray(v).ravel(order="F") for k, v in cell_fields.items()})
    origin = " ".join(f"{v:.17g}" for v in lo)
    step = " ".join(f"{v:.17g}" for v in spacing)
    body = (f'<ImageData WholeExtent="{extent}" Origin="{origin}" Spacing="{step}">'
            f'<Piece Extent="{extent}">{data}</Piece></ImageData>')
    return app.write(path, "ImageData", body)


def write_pvd(path: Path, entries: list[tuple[float, str]]) -> Path:
    """A ParaView collection: the files of one kind as a time series."""
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1">', "  <Collection>"]
    lines += [f'    <DataSet timestep="{t:.6g}" group="" part="0" file="{name}"/>' for t, name in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    path.write_text("\n".join(lines))
    return path


def write_series(folder: Path, snapshots: list[dict], fields: list[dict[str, np.ndarray]],
                 porosity: list[dict] | None = None) -> list[Path]:
    """The whole vtk/ output of a test from its snapshots, their particle fields and (optional)
    their local porosity maps (analysis.fields.porosity_maps)."""
    folder.mkdir(parents=True, exist_ok=True)
    series = {"particles": [], "contacts": [], "walls": []}
    if porosity is not None:
        series["porosity"] = []
    written = []
    for k, (snap, f) in enumerate(zip(snapshots, fields)):
        t = 100.0 * float(snap["axial_strain"])
        name = f"particles_{k:05d}.vtu"
        point_fields = dict(f, local_porosity=porosity[k]["particle"]) if porosity is not None else f
        written.append(write_particles(folder / name, snap["sphere_pos"], snap["sphere_radius"], point_fields))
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
        if porosity is not None:
            name = f"porosity_{k:05d}.vti"
            p = porosity[k]
            written.append(write_image(folder / name, p["lo"], p["hi"], {"porosity": p["porosity"]}))
            series["porosity"].append((t, name))
    for kind, entries in series.items():
        written.append(write_pvd(folder / f"{kind}.pvd", entries))
    tracks = np.stack([s["sphere_pos"] for s in snapshots])
    written.append(write_polylines(folder / "pathlines.vtp", tracks))
    return written
