"""Sample files (HDF5, via h5py): a prepared sample, saved once and loaded by any later test.

A sample file holds the whole state of a Simulation: spheres (in slot order), clumps, walls, materials,
contact history (sphere pairs and walls), time step, damping, gravity, skin, the step counter and
free-form metadata (reached stress, porosity, seed, the resolved spec, granulab's version...).
Saving rebuilds the neighbour lists first, so that the stored state is the one a fresh load
rebuilds: a loaded sample then continues bit for bit as the saved simulation does.
A checkpoint (``save_state``/``load_state``) stores the neighbour lists as they are instead,
without a rebuild, so that writing it does not change the run: a run resumed from a checkpoint
continues bit for bit as the run that wrote it.

Layout: /spheres/<array>, /clumps/<array>, /walls/<array>, /materials/<field>, /pairs/<array>, /wall_history/<array>,
attributes of / for the scalars and ``meta/<key>`` for the metadata. Every dataset has the CRC-32
of its bytes as its attribute ``crc32`` (and / the one of its scalar attributes); a load verifies
them and checks the contents (shapes, index ranges, finite values) before the kernels see them,
so that a damaged file is a SpecError naming it, never a crash.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import zlib
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..engine.model import Material, MaterialTable, RollingResistance
from ..engine.neighbors import NeighborList, PairList
from ..engine.membrane import MembraneState
from ..engine.simulation import Simulation
from ..engine.state import ClumpState, SphereState, WallState
from ..errors import SpecError
from .packing import write_packing
from .results import h5_image, write_atomically

FORMAT = "granulab-sample"
FORMAT_VERSION = 5  # 2: clumps; 3: per-sphere travel allowances in the neighbour lists; 4: checksums; 5: the clock
WALL_FIELDS = WallState.FIELDS
PAIR_FIELDS = ("row_start", "neighbor", "shear", "normal", "active", "stiffness", "force", "overlap", "moment", "twist")
ROLLING_ATTRS = tuple(f.name for f in dataclasses.fields(RollingResistance))  # root attributes, one per coefficient


WALL_HISTORY = ("shear", "active", "force", "normal")  # per (sphere, wall), NeighborList.wall_history_dense


MEMBRANE_SCALARS = ("stiffness", "tension_only", "pressure", "follower", "material", "damping", "chamfer", "inward_only",
                    "update_every")
MEMBRANE_ARRAYS = ("region", "edge_rest", "node_slow", "slow_at")  # besides the per-node and per-triangle ones
NEIGHBOR_FIELDS = ("pos_at_build", "radius_at_build", "reach", "wall_start", "wall_list", "wall_owner",
                   "wall_pos_at_build")
# every dataset carries the CRC-32 of its bytes in this attribute, and the root the one of its
# ROOT_ATTRS: a load of a file of format 4 or later verifies them (older files load with the
# content checks of _check_contents only)
CHECKSUM = "crc32"
ROOT_ATTRS = ("format", "format_version", "granulab_version", "dt", "damping", "step", "time", "dt_critical", "skin",
              "reorder", "gravity", "meta", "exact", "clock_time", "clock_step", "contact_law") + ROLLING_ATTRS


def _write(f: h5py.File, sim: Simulation, meta: dict | None, exact: bool) -> None:
    f.attrs["format"] = FORMAT
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["granulab_version"] = __version__
    for key in ("dt", "damping", "step", "time", "dt_critical"):
        f.attrs[key] = getattr(sim, key)
    f.attrs["clock_time"], f.attrs["clock_step"] = sim.clock  # time = clock_time + (step − clock_step)·dt
    f.attrs["skin"] = sim.neighbors.skin
    f.attrs["reorder"] = sim.neighbors.reorder
    f.attrs["gravity"] = sim.gravity
    f.attrs["meta"] = json.dumps(meta or {})
    f.attrs["exact"] = exact
    f.attrs["contact_law"] = sim.materials.contact
    for key, value in dataclasses.asdict(sim.materials.rolling).items():
        f.attrs[key] = value
    g = f.create_group("spheres")
    for name in SphereState.PER_SPHERE:
        _put(g, name, getattr(sim.spheres, name))
    g = f.create_group("clumps")
    for name in ClumpState.PER_CLUMP:
        _put(g, name, getattr(sim.clumps, name))
    g = f.create_group("walls")
    for name in WALL_FIELDS:
        _put(g, name, getattr(sim.walls, name))
    g = f.create_group("materials")
    mats = sim.materials.materials
    for field in ("young", "poisson", "friction_deg", "density"):
        _put(g, field, np.array([getattr(m, field) for m in mats], dtype=np.float64))
    _put(g, "name", np.array([m.name for m in mats], dtype=h5py.string_dtype()))
    g = f.create_group("pairs")
    for name in PAIR_FIELDS + (("col_force", "col_torque") if exact else ()):
        _put(g, name, getattr(sim.neighbors.pairs, name))
    g = f.create_group("wall_history")
    for name, arr in zip(WALL_HISTORY, sim.neighbors.wall_history_dense(sim.spheres.count, sim.walls.count)):
        _put(g, name, arr)
    m = sim.membrane
    if m.node_count:
        g = f.create_group("membrane")
        for name in MembraneState.PER_NODE + MembraneState.PER_TRIANGLE + MEMBRANE_ARRAYS:
            _put(g, name, getattr(m, name))
        for name in MEMBRANE_SCALARS:
            g.attrs[name] = getattr(m, name)
        g.attrs["sheets"] = json.dumps(list(m.sheets))
        k = sim.membrane_contacts  # the contact history, by (sphere id, triangle)
        _put(g, "contact_sphere_id", k.sphere_id)
        _put(g, "contact_tri", k.tri)
        for name in k.HISTORY:
            _put(g, "contact_" + name, getattr(k, name))
    if exact:
        g = f.create_group("neighbors")
        for name in NEIGHBOR_FIELDS:
            _put(g, name, getattr(sim.neighbors, name))
        g.attrs["builds"] = sim.neighbors.builds
    f.attrs[CHECKSUM] = _attrs_checksum(f.attrs)


def _bytes(values: np.ndarray):
    """The bytes a checksum covers: the array's raw bytes, as a contiguous buffer (no copy where it
    is one already; strings: UTF-8, NUL-separated)."""
    values = np.asarray(values)
    if values.dtype.kind in "OSU":
        return b"\0".join(v.encode() if isinstance(v, str) else bytes(v) for v in values.reshape(-1))
    return np.ascontiguousarray(values)


def _put(g: h5py.Group, name: str, values) -> None:
    """Write dataset ``name`` of ``g`` with the checksum of its bytes as an attribute."""
    g[name] = values
    g[name].attrs[CHECKSUM] = zlib.crc32(_bytes(values))


def _attrs_checksum(attrs) -> int:
    """The checksum of the file's scalar attributes (ROOT_ATTRS), as stored."""
    return zlib.crc32(b"\0".join(_bytes(np.asarray(attrs[k])) for k in ROOT_ATTRS if k in attrs))


def save_sample(path: str | Path, sim: Simulation, meta: dict | None = None) -> None:
    """Write ``sim`` to ``path`` (see the module doc); ``meta`` values must be JSON-serialisable."""
    sim.rebuild()
    _write_atomically(Path(path), sim, meta, exact=False)


def save_state(path: str | Path, sim: Simulation, meta: dict | None = None) -> None:
    """Write a checkpoint of ``sim`` (no rebuild: the run is not disturbed), atomically: to a
    temporary file first, then renamed over ``path``."""
    _write_atomically(Path(path), sim, meta, exact=True)


def _write_atomically(path: Path, sim: Simulation, meta: dict | None, exact: bool) -> None:
    """Write to ``path`` atomically (results.write_atomically). The file is made in memory first
    (h5_image): HDF5 itself never writes to the disk, so that a full disk is one OSError of a
    plain write, not a broken HDF5 file handle."""
    image = h5_image(lambda f: _write(f, sim, meta, exact=exact))

    def write_image(tmp: Path) -> None:
        with open(tmp, "wb") as out:
            out.write(image)

    write_atomically(path, write_image)


def sample_digest(sim: Simulation) -> str:
    """SHA-256 (hex) of the spheres' positions and radii in id order, and of the walls' positions:
    the fingerprint of a starting sample."""
    h = hashlib.sha256()
    for values in (sim.spheres.by_id("pos"), sim.spheres.by_id("radius"), sim.walls.pos):
        h.update(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return h.hexdigest()


def export_packing(path: str | Path, sim: Simulation) -> None:
    """Write the spheres of ``sim`` as an "x y z r" packing file with the walls' box (in id order),
    the format Yade's reference script loads. Only for samples of spheres: the format has no clumps."""
    if sim.clumps.count:
        raise SpecError("packing-out", str(path), f"a sample of spheres only: the 'x y z r' format cannot hold the "
                                                  f"{sim.clumps.count} clumps of this sample (use the sample file)")
    w = sim.walls
    lo = np.array([w.pos[w.index(a + "-")] for a in "xyz"])
    hi = np.array([w.pos[w.index(a + "+")] for a in "xyz"])
    pos, radius = sim.spheres.by_id("pos"), sim.spheres.by_id("radius")
    write_atomically(path, lambda tmp: write_packing(tmp, pos, radius, lo, hi))


def load_sample(path: str | Path) -> tuple[Simulation, dict]:
    """Read a sample file or a checkpoint; returns (Simulation ready to run on, metadata dict).

    Every dataset's checksum is verified and the contents checked (shapes, index ranges, finite
    values) before the simulation is built: a damaged file is a SpecError naming it."""
    path = Path(path)
    if not path.is_file():
        raise SpecError("sample", str(path), "an existing sample file (none there: make one with granulab prepare)")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        why = "not an HDF5 file" if "signature" in str(exc) else str(exc)
        raise SpecError("sample", str(path), f"a readable granulab sample file ({why})") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise SpecError("sample", str(path), "a file written by granulab's save_sample")
        try:
            data, attrs = _read_verified(f, path)
        except OSError as exc:  # HDF5 cannot read what it needs: the file is damaged
            raise _damaged(path, f"HDF5 cannot read it ({exc})") from None
    _check_contents(data, attrs, path)
    try:
        return _build(data, attrs, path)
    except SpecError as exc:  # a value the checks above let through (a clump without members...)
        if exc.key == "sample":
            raise
        raise _damaged(path, str(exc)) from None


load_state = load_sample  # a checkpoint is read like a sample; its exact lists are restored


def _damaged(path: Path, what: str) -> SpecError:
    """The error of a damaged file; ``what`` (also its attribute ``what``) says what is wrong."""
    exc = SpecError("sample", str(path), f"an intact granulab sample file (here {what})")
    exc.what = what
    return exc


GROUPS = ("spheres", "clumps", "walls", "materials", "pairs", "wall_history", "membrane", "neighbors")
REQUIRED = ("spheres", "walls", "materials", "pairs", "wall_history")


def _read_verified(f: h5py.File, path: Path) -> tuple[dict, dict]:
    """({group: {dataset: array}}, {"/" and each group: attributes}) of the file, every checksum
    verified."""
    version = np.asarray(f.attrs.get("format_version", 1))
    if version.shape != () or version.dtype.kind not in "iu":
        raise _damaged(path, f"the attribute format_version = {version!r} is not a version number")
    if int(version) > FORMAT_VERSION:
        raise SpecError("sample", str(path), f"a sample file of format version {FORMAT_VERSION} or older (this one "
                                             f"is version {int(version)}, written by a newer granulab: upgrade it)")
    verify = int(version) >= 4
    want = f.attrs.get(CHECKSUM) if verify else None
    if want is not None and _attrs_checksum(f.attrs) != int(want):
        raise _damaged(path, "its attributes (time step, step, metadata...) do not match their checksum: the "
                             "file was changed or damaged after it was written")
    attrs = {"/": dict(f.attrs)}
    data = {}
    for group in GROUPS:
        if group not in f:
            if group in REQUIRED or (group == "neighbors" and bool(f.attrs.get("exact", False))):
                raise _damaged(path, f"the group '{group}' is missing")
            continue
        g = f[group]
        if not isinstance(g, h5py.Group):
            raise _damaged(path, f"'{group}' is not a group")
        attrs[group] = dict(g.attrs)
        data[group] = {}
        for name, ds in g.items():
            if not isinstance(ds, h5py.Dataset):
                continue
            values = ds[()]
            if verify and (CHECKSUM not in ds.attrs or zlib.crc32(_bytes(values)) != int(ds.attrs[CHECKSUM])):
                raise _damaged(path, f"the data of {group}/{name} do not match their checksum: the file was "
                                     f"changed or damaged after it was written")
            data[group][name] = values
    for key in ("dt", "damping", "step", "time", "skin", "reorder", "gravity", "meta"):
        if key not in attrs["/"]:
            raise _damaged(path, f"the attribute '{key}' is missing")
    return data, attrs


# The layout of every dataset: its kind ("f": floats, checked finite; "h": floats that may hold
# anything where the contact is not active; "i": integers; "b": flags) and its shape, in the sizes
# n spheres, c clumps, w walls, m materials, p sphere pairs, q wall candidates, M membrane nodes,
# T membrane triangles. Datasets marked optional may be absent (files of older versions).
LAYOUT = {
    "spheres": dict(pos=("f", "n3"), vel=("f", "n3"), angvel=("f", "n3"), ori=("f", "n4"), radius=("f", "n"),
                    mass=("f", "n"), inertia=("f", "n"), material=("i", "n"), fixed=("b", "n"), ids=("i", "n"),
                    force=("f", "n3?"), torque=("f", "n3?"), clump=("i", "n?"), offset=("f", "n3?"),
                    external=("f", "n3?")),
    "clumps": dict(pos=("f", "c3"), vel=("f", "c3"), angvel=("f", "c3"), angmom=("f", "c3"), ori=("f", "c4"),
                   mass=("f", "c"), inertia=("f", "c3"), volume=("f", "c"), fixed=("b", "c"), force=("f", "c3"),
                   torque=("f", "c3")),
    "walls": dict(axis=("i", "w"), side=("f", "w"), pos=("f", "w"), vel=("f", "w"), material=("i", "w"),
                  force=("f", "w3"), contacts=("i", "w"), kind=("i", "w?"), centre=("f", "w3?"),
                  normal_force=("f", "w?")),
    "materials": dict(young=("f", "m"), poisson=("f", "m"), friction_deg=("f", "m"), density=("f", "m")),
    "pairs": dict(row_start=("i", "N"), neighbor=("i", "p"), shear=("h", "p3"), normal=("h", "p3"),
                  active=("b", "p"), stiffness=("h", "p2"), force=("f", "p3"), overlap=("f", "p"),
                  col_force=("f", "p3?"), col_torque=("f", "p3?"), moment=("h", "p3?"), twist=("h", "p3?")),
    "wall_history": dict(shear=("h", "nw3"), active=("b", "nw"), force=("h", "nw3"), normal=("h", "nw3?")),
    "neighbors": dict(pos_at_build=("f", "n3"), radius_at_build=("f", "n"), reach=("f", "n?"), wall_start=("i", "N"),
                      wall_list=("i", "q"), wall_owner=("i", "q"), wall_pos_at_build=("f", "w")),
    "membrane": dict(node_pos=("f", "M3"), node_vel=("f", "M3"), node_mass=("f", "M"), node_normal=("f", "M3"),
                     node_plane=("f", "M"), node_hold_axis=("i", "M?"), node_hold_at=("f", "M?"), tri=("i", "T3"),
                     tri_dir=("f", "T3"), tri_sheet=("i", "T"), region=("i", "4?")),
}
# (group, dataset, lowest, one past the highest allowed value) of the index arrays
INDEX_RANGES = (("spheres", "material", 0, "m"), ("spheres", "clump", -1, "c"), ("spheres", "ids", 0, "n"),
                ("walls", "axis", 0, 3), ("walls", "material", 0, "m"), ("walls", "kind", 0, 2), ("pairs", "neighbor", 0, "n"),
                ("neighbors", "wall_list", 0, "w"), ("neighbors", "wall_owner", 0, "n"), ("membrane", "tri", 0, "M"),
                ("membrane", "node_hold_axis", -1, 5), ("membrane", "region", -1, "w"),
                ("membrane", "contact_sphere_id", 0, "n"), ("membrane", "contact_tri", 0, "T"))
# (group, offsets, what they index): CSR offsets, n + 1 of them from 0 to that count
OFFSETS = (("pairs", "row_start", "p"), ("neighbors", "wall_start", "q"))
POSITIVE = (("spheres", "radius"), ("spheres", "mass"), ("spheres", "inertia"), ("clumps", "mass"),
            ("clumps", "inertia"), ("materials", "young"))


def _sizes(data: dict) -> dict:
    """The sizes of the LAYOUT's shapes, from the arrays that define them."""
    def length(group, name):
        values = data.get(group, {}).get(name)
        return int(values.shape[0]) if values is not None and values.ndim else 0

    n = length("spheres", "pos")
    return dict(n=n, N=n + 1, c=length("clumps", "pos"), w=length("walls", "axis"), m=length("materials", "young"),
                p=length("pairs", "neighbor"), q=length("neighbors", "wall_list"), M=length("membrane", "node_pos"),
                T=length("membrane", "tri"))


def _shape(code: str, sizes: dict) -> tuple:
    return tuple(sizes[ch] if ch.isalpha() else int(ch) for ch in code)


def _check_contents(data: dict, attrs: dict, path: Path) -> None:
    """SpecError naming the first dataset whose shape, type, range or finiteness is wrong (the
    kernels would read out of bounds or run on garbage)."""
    sizes = _sizes(data)
    if sizes["n"] == 0 or sizes["m"] == 0 or sizes["w"] == 0:
        raise _damaged(path, f"it holds {sizes['n']} spheres, {sizes['w']} walls and {sizes['m']} materials")
    for group, layout in LAYOUT.items():
        if group not in data:
            continue
        for name, (kind, code) in layout.items():
            values = data[group].get(name)
            if values is None:
                if not code.endswith("?"):
                    raise _damaged(path, f"the dataset {group}/{name} is missing")
                continue
            _check_array(f"{group}/{name}", values, kind, _shape(code.rstrip("?"), sizes), path)
    names = data["materials"].get("name")
    if names is None or names.shape != (sizes["m"],):
        raise _damaged(path, f"materials/name holds {getattr(names, 'shape', None)}, not {sizes['m']} names")
    for group, name, lo, hi in INDEX_RANGES:
        values = data.get(group, {}).get(name)
        top = sizes[hi] if isinstance(hi, str) else hi
        if values is None or not values.size:
            continue
        if values.dtype.kind not in "iu":
            raise _damaged(path, f"{group}/{name} holds {values.dtype} values, not integers")
        bad = np.flatnonzero((values < lo) | (values >= top))
        if bad.size:
            raise _damaged(path, f"{group}/{name} holds {values.reshape(-1)[bad[0]]} at {bad[0]}, outside "
                                 f"{lo} .. {top - 1}")
    for group, name, count in OFFSETS:
        values = data.get(group, {}).get(name)
        if values is not None and not (values[0] == 0 and values[-1] == sizes[count] and np.all(np.diff(values) >= 0)):
            raise _damaged(path, f"the offsets {group}/{name} do not rise from 0 to the {sizes[count]} entries they "
                                 f"index")
    for group, name in POSITIVE:
        values = data.get(group, {}).get(name)
        if values is not None and values.size and not np.all(values > 0):
            raise _damaged(path, f"{group}/{name} holds a value <= 0")
    if not np.array_equal(np.sort(data["spheres"]["ids"]), np.arange(sizes["n"])):
        raise _damaged(path, "spheres/ids is not a permutation of the sphere ids")
    if not np.all(np.abs(data["walls"]["side"]) == 1.0):
        raise _damaged(path, "walls/side holds a value other than +1 or -1")
    _check_active_history(data, path)
    _check_scalars(attrs["/"], path)


def _check_array(label: str, values: np.ndarray, kind: str, shape: tuple, path: Path) -> None:
    if values.shape != shape:
        raise _damaged(path, f"{label} has the shape {values.shape}, not {shape}")
    allowed = {"f": "f", "h": "f", "i": "iu", "b": "biu"}[kind]
    if values.dtype.kind not in allowed:
        raise _damaged(path, f"{label} holds {values.dtype} values")
    if kind == "f" and values.size and not np.all(np.isfinite(values)):
        where = int(np.flatnonzero(~np.isfinite(values.reshape(values.shape[0], -1)).all(axis=1))[0])
        raise _damaged(path, f"{label} holds a non-finite value (NaN or infinite) at {where}")


def _check_active_history(data: dict, path: Path) -> None:
    """The contact history must be finite where a contact is active (elsewhere it is not read)."""
    for group, names in (("pairs", ("shear", "normal", "stiffness", "moment", "twist")),
                         ("wall_history", ("shear", "force", "normal"))):
        on = data[group]["active"].astype(bool)
        for name in names:
            if name not in data[group]:  # the moments, in files from before rolling resistance
                continue
            values = data[group][name][on]
            if values.size and not np.all(np.isfinite(values)):
                raise _damaged(path, f"{group}/{name} holds a non-finite value in an active contact")


def _check_scalars(attrs: dict, path: Path) -> None:
    for key in ("dt", "damping", "time", "skin"):
        value = np.asarray(attrs[key])
        if value.shape != () or value.dtype.kind not in "fiu" or not np.isfinite(value):
            raise _damaged(path, f"the attribute {key} = {attrs[key]!r} is not a finite number")
    step = np.asarray(attrs["step"])
    if step.shape != () or step.dtype.kind not in "iu" or step < 0:
        raise _damaged(path, f"the attribute step = {attrs['step']!r} is not a step count")
    if "clock_time" in attrs:
        t0, s0 = np.asarray(attrs["clock_time"]), np.asarray(attrs.get("clock_step", -1))
        if not (t0.shape == () and t0.dtype.kind == "f" and np.isfinite(t0) and s0.shape == () and s0.dtype.kind in "iu"
                and 0 <= s0 <= step):
            raise _damaged(path, f"the clock (clock_time = {attrs['clock_time']!r}, clock_step = "
                                 f"{attrs.get('clock_step')!r}) is not a time and a step at most the file's")
    if np.asarray(attrs["gravity"]).shape != (3,):
        raise _damaged(path, f"the attribute gravity = {attrs['gravity']!r} is not three components")
    try:
        json.loads(attrs["meta"])
    except (TypeError, ValueError):
        raise _damaged(path, "the attribute meta is not JSON") from None


def _build(data: dict, attrs: dict, path: Path) -> tuple[Simulation, dict]:
    """The Simulation of checked file contents (see load_sample)."""
    root = attrs["/"]
    g = data["materials"]
    names = [n.decode() if isinstance(n, bytes) else str(n) for n in g["name"]]
    contact = root.get("contact_law", "linear")  # files from before Hertz–Mindlin are linear
    contact = contact.decode() if isinstance(contact, bytes) else str(contact)
    try:
        # files from before rolling resistance have none: the defaults
        rolling = RollingResistance(**{key: float(root[key]) for key in ROLLING_ATTRS if key in root})
        materials = MaterialTable([Material(float(y), float(p), float(fr), float(d), name)
                                   for y, p, fr, d, name in zip(g["young"], g["poisson"], g["friction_deg"],
                                                                g["density"], names)], contact, rolling)
    except SpecError as exc:
        raise _damaged(path, f"its materials do not hold: {exc}") from None
    spheres = SphereState(**{name: data["spheres"][name] for name in SphereState.PER_SPHERE if name in data["spheres"]})
    clumps = ClumpState(**{name: data["clumps"][name] for name in ClumpState.PER_CLUMP}) if "clumps" in data else None
    walls = WallState(**{name: data["walls"][name] for name in WALL_FIELDS if name in data["walls"]})
    exact = bool(root.get("exact", False))
    neighbors = _restore_neighbors(data, attrs, spheres.count) if exact else None
    membrane = _read_membrane(data["membrane"], attrs["membrane"]) if "membrane" in data else None
    sim = Simulation(spheres, walls, materials, dt=float(root["dt"]), damping=float(root["damping"]),
                     gravity=root["gravity"], skin=float(root["skin"]), reorder=bool(root["reorder"]),
                     clumps=clumps, neighbors=neighbors, membrane=membrane)
    if not exact and int(root.get("format_version", 1)) < 3:
        # written when every sphere's travel allowance was skin/2: its lists are rebuilt that way
        sim.neighbors.adaptive = False
        sim.rebuild()
        sim.neighbors.adaptive = True
    if membrane is not None:
        _restore_membrane_history(data["membrane"], sim)
    pairs = sim.neighbors.pairs
    saved = data["pairs"]
    if not (np.array_equal(saved["row_start"], pairs.row_start) and np.array_equal(saved["neighbor"], pairs.neighbor)):
        raise SpecError("sample", str(path), "a sample whose neighbour list this granulab rebuilds identically "
                                             "(it was written by an incompatible version)")
    for name in PAIR_FIELDS[2:] + (("col_force", "col_torque") if exact else ()):
        getattr(pairs, name)[...] = saved[name] if name in saved else 0.0  # no moments before rolling resistance
    history = data["wall_history"]
    if "normal" not in history:  # files from before cylinder walls: planes, whose normal is side·e_axis
        history = dict(history, normal=_plane_normals(walls, spheres.count))
    sim.neighbors.set_wall_history_dense(*(history[name] for name in WALL_HISTORY))
    sim.step = int(root["step"])
    sim.time = float(root["time"])
    if "clock_time" in root:  # the clock of the run that wrote it: the same time at every later step
        sim.clock = (float(root["clock_time"]), int(root["clock_step"]))
    if "dt_critical" in root:
        sim.dt_critical = float(root["dt_critical"])
    return sim, json.loads(root["meta"])


def _read_membrane(arrays: dict, attrs: dict) -> MembraneState:
    fields = {name: arrays[name] for name in MembraneState.PER_NODE + MembraneState.PER_TRIANGLE + MEMBRANE_ARRAYS
              if name in arrays}  # (files written before an array existed keep its default)
    scalars = {name: attrs[name].item() if hasattr(attrs[name], "item") else attrs[name] for name in MEMBRANE_SCALARS
               if name in attrs}  # (files written before a scalar existed keep its default)
    return MembraneState(**fields, **scalars, sheets=tuple(json.loads(attrs["sheets"])))


def _restore_membrane_history(g, sim: Simulation) -> None:
    """Put the saved contact history back on the (rebuilt) membrane candidates, by (sphere id, triangle)."""
    k = sim.membrane_contacts
    t = max(sim.membrane.triangle_count, 1)
    saved = g["contact_sphere_id"] * t + g["contact_tri"]
    if not saved.size or not k.count:
        return
    order = np.argsort(saved)
    saved = saved[order]
    keys = k.sphere_id * t + k.tri
    idx = np.minimum(np.searchsorted(saved, keys), saved.size - 1)
    hit = saved[idx] == keys
    for name in k.HISTORY:
        getattr(k, name)[hit] = g["contact_" + name][order[idx[hit]]]


def _plane_normals(walls: WallState, n: int) -> np.ndarray:
    """Each plane wall's normal side·e_axis, for every sphere: (n, w, 3)."""
    normal = np.zeros((walls.count, 3))
    normal[np.arange(walls.count), walls.axis] = walls.side
    return np.broadcast_to(normal, (n, walls.count, 3)).copy()


def _restore_neighbors(data: dict, attrs: dict, n: int) -> NeighborList:
    """The NeighborList of a checkpoint, as it was (no rebuild)."""
    g = data["neighbors"]
    nb = NeighborList(float(attrs["/"]["skin"]), reorder=bool(attrs["/"]["reorder"]))
    nb.pairs = PairList(n, data["pairs"]["row_start"], data["pairs"]["neighbor"])
    for name in NEIGHBOR_FIELDS:
        if name == "reach" and name not in g:  # written before travel allowances: skin/2 for every sphere
            nb.reach = np.full(n, 0.5 * nb.skin)
            continue
        setattr(nb, name, g[name])
    nb.clear_wall_history()  # (the file's history is put on the candidates once the Simulation is made)
    nb.builds = int(attrs["neighbors"].get("builds", 0))
    return nb


def sample_from_packing(path: str | Path, material, dt_factor: float = 0.5) -> tuple[Simulation, dict]:
    """A Simulation of the spheres of an "x y z r" packing file between the six walls of its box,
    at rest and without contact history (as Yade loads one); ``material`` is a MaterialSpec.
    Material 0 is the particles', material 1 the walls' (frictionless, massless)."""
    from ..engine.simulation import critical_time_step
    from .packing import read_packing

    packing = read_packing(path)
    materials = MaterialTable([Material(material.young, material.poisson, material.friction_deg, material.density, "grains"),
                               Material(material.young, material.poisson, 0.0, 0.0, "walls")], material.contact,
                              material.rolling_resistance())
    spheres = SphereState.create(packing.positions, packing.radii, materials, material_index=0)
    walls = WallState.box(packing.lo, packing.hi, material_index=1)
    dt = dt_factor * critical_time_step(spheres, materials)
    sim = Simulation(spheres, walls, materials, dt=dt)
    return sim, dict(source=str(path), spheres=spheres.count, bodies=spheres.count)
