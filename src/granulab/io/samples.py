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
attributes of / for the scalars and ``meta/<key>`` for the metadata.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..engine.model import Material, MaterialTable
from ..engine.neighbors import NeighborList, PairList
from ..engine.membrane import MembraneState
from ..engine.simulation import Simulation
from ..engine.state import ClumpState, SphereState, WallState
from ..errors import SpecError
from .packing import write_packing

FORMAT = "granulab-sample"
FORMAT_VERSION = 3  # 2: clumps; 3: per-sphere travel allowances in the neighbour lists
WALL_FIELDS = ("axis", "side", "pos", "vel", "material", "force", "contacts")
PAIR_FIELDS = ("row_start", "neighbor", "shear", "normal", "active", "stiffness", "force", "overlap")


MEMBRANE_SCALARS = ("stiffness", "tension_only", "pressure", "follower", "material", "damping", "chamfer", "inward_only",
                    "update_every")
MEMBRANE_ARRAYS = ("region", "edge_rest", "node_slow", "slow_at")  # besides the per-node and per-triangle ones
NEIGHBOR_FIELDS = ("pos_at_build", "radius_at_build", "reach", "wall_start", "wall_list", "wall_owner",
                   "wall_pos_at_build")


def _write(f: h5py.File, sim: Simulation, meta: dict | None, exact: bool) -> None:
    f.attrs["format"] = FORMAT
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["granulab_version"] = __version__
    for key in ("dt", "damping", "step", "time", "dt_critical"):
        f.attrs[key] = getattr(sim, key)
    f.attrs["skin"] = sim.neighbors.skin
    f.attrs["reorder"] = sim.neighbors.reorder
    f.attrs["gravity"] = sim.gravity
    f.attrs["meta"] = json.dumps(meta or {})
    f.attrs["exact"] = exact
    g = f.create_group("spheres")
    for name in SphereState.PER_SPHERE:
        g[name] = getattr(sim.spheres, name)
    g = f.create_group("clumps")
    for name in ClumpState.PER_CLUMP:
        g[name] = getattr(sim.clumps, name)
    g = f.create_group("walls")
    for name in WALL_FIELDS:
        g[name] = getattr(sim.walls, name)
    g = f.create_group("materials")
    mats = sim.materials.materials
    for field in ("young", "poisson", "friction_deg", "density"):
        g[field] = np.array([getattr(m, field) for m in mats], dtype=np.float64)
    g["name"] = np.array([m.name for m in mats], dtype=h5py.string_dtype())
    g = f.create_group("pairs")
    for name in PAIR_FIELDS + (("col_force", "col_torque") if exact else ()):
        g[name] = getattr(sim.neighbors.pairs, name)
    g = f.create_group("wall_history")
    for name, arr in zip(("shear", "active", "force"), sim.wall_history):
        g[name] = arr
    m = sim.membrane
    if m.node_count:
        g = f.create_group("membrane")
        for name in MembraneState.PER_NODE + MembraneState.PER_TRIANGLE + MEMBRANE_ARRAYS:
            g[name] = getattr(m, name)
        for name in MEMBRANE_SCALARS:
            g.attrs[name] = getattr(m, name)
        g.attrs["sheets"] = json.dumps(list(m.sheets))
        k = sim.membrane_contacts  # the contact history, by (sphere id, triangle)
        g["contact_sphere_id"], g["contact_tri"] = k.sphere_id, k.tri
        for name in k.HISTORY:
            g["contact_" + name] = getattr(k, name)
    if exact:
        g = f.create_group("neighbors")
        for name in NEIGHBOR_FIELDS:
            g[name] = getattr(sim.neighbors, name)
        g.attrs["builds"] = sim.neighbors.builds


def save_sample(path: str | Path, sim: Simulation, meta: dict | None = None) -> None:
    """Write ``sim`` to ``path`` (see the module doc); ``meta`` values must be JSON-serialisable."""
    sim.rebuild()
    with h5py.File(path, "w") as f:
        _write(f, sim, meta, exact=False)


def save_state(path: str | Path, sim: Simulation, meta: dict | None = None) -> None:
    """Write a checkpoint of ``sim`` (no rebuild: the run is not disturbed), atomically: to a
    temporary file first, then renamed over ``path``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        _write(f, sim, meta, exact=True)
    tmp.replace(path)


def export_packing(path: str | Path, sim: Simulation) -> None:
    """Write the spheres of ``sim`` as an "x y z r" packing file with the walls' box (in id order),
    the format Yade's reference script loads. Only for samples of spheres: the format has no clumps."""
    if sim.clumps.count:
        raise SpecError("packing-out", str(path), f"a sample of spheres only: the 'x y z r' format cannot hold the "
                                                  f"{sim.clumps.count} clumps of this sample (use the sample file)")
    w = sim.walls
    lo = np.array([w.pos[w.index(a + "-")] for a in "xyz"])
    hi = np.array([w.pos[w.index(a + "+")] for a in "xyz"])
    write_packing(path, sim.spheres.by_id("pos"), sim.spheres.by_id("radius"), lo, hi)


def load_sample(path: str | Path) -> tuple[Simulation, dict]:
    """Read a sample file or a checkpoint; returns (Simulation ready to run on, metadata dict)."""
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise SpecError("sample", str(path), f"a readable granulab sample file ({exc})") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise SpecError("sample", str(path), "a file written by granulab's save_sample")
        g = f["materials"]
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in g["name"][()]]
        materials = MaterialTable([Material(float(y), float(p), float(fr), float(d), name)
                                   for y, p, fr, d, name in zip(g["young"][()], g["poisson"][()],
                                                                g["friction_deg"][()], g["density"][()], names)])
        spheres = SphereState(**{name: f["spheres"][name][()] for name in SphereState.PER_SPHERE
                                 if name in f["spheres"]})
        clumps = ClumpState(**{name: f["clumps"][name][()] for name in ClumpState.PER_CLUMP}) if "clumps" in f else None
        walls = WallState(**{name: f["walls"][name][()] for name in WALL_FIELDS})
        exact = bool(f.attrs.get("exact", False))
        neighbors = _restore_neighbors(f, spheres.count) if exact else None
        membrane = _read_membrane(f["membrane"]) if "membrane" in f else None
        sim = Simulation(spheres, walls, materials, dt=float(f.attrs["dt"]), damping=float(f.attrs["damping"]),
                         gravity=f.attrs["gravity"], skin=float(f.attrs["skin"]), reorder=bool(f.attrs["reorder"]),
                         clumps=clumps, neighbors=neighbors, membrane=membrane)
        if not exact and int(f.attrs.get("format_version", 1)) < 3:
            # written when every sphere's travel allowance was skin/2: its lists are rebuilt that way
            sim.neighbors.adaptive = False
            sim.rebuild()
            sim.neighbors.adaptive = True
        if membrane is not None:
            _restore_membrane_history(f["membrane"], sim)
        pairs = sim.neighbors.pairs
        saved = f["pairs"]
        if not (np.array_equal(saved["row_start"][()], pairs.row_start)
                and np.array_equal(saved["neighbor"][()], pairs.neighbor)):
            raise SpecError("sample", str(path), "a sample whose neighbour list this granulab rebuilds identically "
                                                 "(it was written by an incompatible version)")
        for name in PAIR_FIELDS[2:] + (("col_force", "col_torque") if exact else ()):
            getattr(pairs, name)[...] = saved[name][()]
        for arr, name in zip(sim.wall_history, ("shear", "active", "force")):
            arr[...] = f["wall_history"][name][()]
        sim.step = int(f.attrs["step"])
        sim.time = float(f.attrs["time"])
        if "dt_critical" in f.attrs:
            sim.dt_critical = float(f.attrs["dt_critical"])
        meta = json.loads(f.attrs["meta"])
    return sim, meta


load_state = load_sample  # a checkpoint is read like a sample; its exact lists are restored


def _read_membrane(g) -> MembraneState:
    fields = {name: g[name][()] for name in MembraneState.PER_NODE + MembraneState.PER_TRIANGLE + MEMBRANE_ARRAYS
              if name in g}  # (files written before an array existed keep its default)
    scalars = {name: g.attrs[name].item() if hasattr(g.attrs[name], "item") else g.attrs[name] for name in MEMBRANE_SCALARS
               if name in g.attrs}  # (files written before a scalar existed keep its default)
    return MembraneState(**fields, **scalars, sheets=tuple(json.loads(g.attrs["sheets"])))


def _restore_membrane_history(g, sim: Simulation) -> None:
    """Put the saved contact history back on the (rebuilt) membrane candidates, by (sphere id, triangle)."""
    k = sim.membrane_contacts
    t = max(sim.membrane.triangle_count, 1)
    saved = g["contact_sphere_id"][()] * t + g["contact_tri"][()]
    if not saved.size or not k.count:
        return
    order = np.argsort(saved)
    saved = saved[order]
    keys = k.sphere_id * t + k.tri
    idx = np.minimum(np.searchsorted(saved, keys), saved.size - 1)
    hit = saved[idx] == keys
    for name in k.HISTORY:
        getattr(k, name)[hit] = g["contact_" + name][()][order[idx[hit]]]


def _restore_neighbors(f: h5py.File, n: int) -> NeighborList:
    """The NeighborList of a checkpoint, as it was (no rebuild)."""
    g = f["neighbors"]
    nb = NeighborList(float(f.attrs["skin"]), reorder=bool(f.attrs["reorder"]))
    nb.pairs = PairList(n, f["pairs"]["row_start"][()], f["pairs"]["neighbor"][()])
    for name in NEIGHBOR_FIELDS:
        if name == "reach" and name not in g:  # written before travel allowances: skin/2 for every sphere
            nb.reach = np.full(n, 0.5 * nb.skin)
            continue
        setattr(nb, name, g[name][()])
    nb.builds = int(g.attrs["builds"])
    return nb


def sample_from_packing(path: str | Path, material, dt_factor: float = 0.5) -> tuple[Simulation, dict]:
    """A Simulation of the spheres of an "x y z r" packing file between the six walls of its box,
    at rest and without contact history (as Yade loads one); ``material`` is a MaterialSpec.
    Material 0 is the particles', material 1 the walls' (frictionless, massless)."""
    from ..engine.simulation import critical_time_step
    from .packing import read_packing

    packing = read_packing(path)
    materials = MaterialTable([Material(material.young, material.poisson, material.friction_deg, material.density, "grains"),
                               Material(material.young, material.poisson, 0.0, 0.0, "walls")])
    spheres = SphereState.create(packing.positions, packing.radii, materials, material_index=0)
    walls = WallState.box(packing.lo, packing.hi, material_index=1)
    dt = dt_factor * critical_time_step(spheres, materials)
    sim = Simulation(spheres, walls, materials, dt=dt)
    return sim, dict(source=str(path), spheres=spheres.count, bodies=spheres.count)
