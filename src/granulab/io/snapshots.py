"""Particle snapshots of a test (HDF5 via h5py): the raw data of the particle fields.

``snapshots.h5`` in the results folder holds one group per snapshot, ``/NNNNN`` with attributes
step, time, axial_strain and the datasets (spheres in id order, clumps in index order):

    sphere_pos (N, 3) [m], sphere_radius (N,) [m], sphere_clump (N,) (−1: free-standing),
    sphere_ori (N, 4) (a member's is its clump's), sphere_vel (N, 3) [m/s], sphere_angvel (N, 3) [rad/s],
    sphere_contacts (N,) (particle and wall contacts),
    clump_pos, clump_ori, clump_vel, clump_angvel, clump_volume [m³],
    contact_pair (C, 2) sphere ids, contact_normal_force (C,) [N], contact_shear_force (C,) [N],
    contact_point (C, 3) [m] (midway between the surfaces), wall_pos (W,) [m] (a plane's
    coordinate, a cylinder's radius), wall_kind (W,) (0: a plane, 1: the inside of a cylinder),
    wall_centre (W, 3) [m] (a point on a cylinder's axis),
    wall_force (W, 3) [N] (the force of the particles on each wall in the last step),
    wall_stress (W,) [Pa] (|F·n| / the wall's area, as the history measures it),
    membrane_pos (M, 3) [m] and membrane_tri (T, 3) (a membrane's nodes and triangles),
    membrane_force (M, 3) [N] (the total force on each node in the last step: edge springs,
    pressure and particle contacts) and membrane_grain_force (M, 3) [N] (the particles' part)

read_snapshots gives them back as analysis.snapshot.Snapshot objects. Files written before
wall_kind (planes only), wall_force, wall_stress, membrane_force and membrane_grain_force were stored read as well: those
fields are then None.

The datasets are stored uncompressed (fast to write during the run and to read). Snapshots are
appended as the test goes; a resumed run first drops the snapshots written after
its checkpoint, so the file ends as the uninterrupted run's.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import h5py
import numpy as np

from ..analysis.porosity import PorosityMap
from ..analysis.snapshot import Snapshot
from ..engine.simulation import Simulation


def contact_table(sim: Simulation):
    """Active sphere–sphere contacts: (ids (C, 2), |Fn| (C,), |Fs| (C,), contact points (C, 3))."""
    p, s = sim.neighbors.pairs, sim.spheres
    on = np.flatnonzero(p.active)
    i = p.first_of_pair()[on]
    j = p.neighbor[on].astype(np.int64)
    force = p.force[on]
    normal = p.normal[on]
    fn = np.abs(np.sum(force * normal, axis=1))
    fs = np.sqrt(np.maximum(np.sum(force * force, axis=1) - fn * fn, 0.0))
    # point midway between the two surfaces along the normal (normal from i to j)
    point = s.pos[i] + normal * (s.radius[i] - 0.5 * p.overlap[on])[:, None]
    ids = np.stack([s.ids[i], s.ids[j]], axis=1)
    return ids, fn, fs, point


def sphere_contact_counts(sim: Simulation) -> np.ndarray:
    """Contacts of each sphere slot in the last step (particles and walls)."""
    p = sim.neighbors.pairs
    on = np.flatnonzero(p.active)
    count = np.bincount(p.first_of_pair()[on], minlength=sim.spheres.count)
    count += np.bincount(p.neighbor[on].astype(np.int64), minlength=sim.spheres.count)
    return count + np.sum(sim.wall_active, axis=1)


SPACE_MARGIN = 1 << 20  # bytes kept free beyond a snapshot's estimate (HDF5's own metadata)


def ensure_space(path: str | Path, nbytes: int) -> None:
    """Raise OSError (ENOSPC) when the disk of ``path`` has less than ``nbytes`` free. HDF5 is
    asked to write only what fits: a write that fails half-way leaves its file handle broken (a
    stack of HDF5 errors, then a crash when the process ends), and the snapshots so far with it."""
    folder = Path(path).parent
    free = shutil.disk_usage(folder).free
    if free < nbytes:
        raise OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} ({free} bytes free, a snapshot needs about "
                                    f"{nbytes})", str(path))


def write_snapshot(path: str | Path, sim: Simulation, index: int, step: int, time: float, axial_strain: float,
                   wall_stress: np.ndarray | None = None) -> None:
    """Append snapshot ``index`` (the group ``/NNNNN``, replaced if there) to ``path``.
    ``wall_stress``: the normal stress on each wall [Pa] as the test measures it (its lateral
    extent); default lab.compaction.wall_stresses of the distances between the walls."""
    if wall_stress is None:
        from ..lab.compaction import wall_stresses

        wall_stress = wall_stresses(sim)
    s, c = sim.spheres, sim.clumps
    ori = s.ori.copy()
    members = s.clump >= 0
    ori[members] = c.ori[s.clump[members]]
    order = np.argsort(s.ids)
    ids, fn, fs, point = contact_table(sim)
    m = sim.membrane
    arrays = (s.pos, s.radius, s.clump, ori, s.vel, s.angvel, c.pos, c.ori, c.vel, c.angvel, ids, fn, fs, point,
              sim.walls.force, m.node_pos, m.tri, m.node_force, m.node_force)
    ensure_space(path, 2 * sum(a.nbytes for a in arrays) + SPACE_MARGIN)
    with h5py.File(path, "a") as f:
        name = f"{index:05d}"
        if name in f:
            del f[name]
        g = f.create_group(name)
        g.attrs.update(step=step, time=time, axial_strain=axial_strain)
        # uncompressed: gzip would save a fifth of the size (float data) for five times the time
        for key, value in (("sphere_pos", s.pos), ("sphere_radius", s.radius), ("sphere_clump", s.clump),
                           ("sphere_ori", ori), ("sphere_vel", s.vel), ("sphere_angvel", s.angvel),
                           ("sphere_contacts", sphere_contact_counts(sim))):
            g[key] = value[order]
        for key in ("pos", "ori", "vel", "angvel", "volume"):
            g[f"clump_{key}"] = getattr(c, key)
        g["contact_pair"] = ids
        g["contact_normal_force"] = fn
        g["contact_shear_force"] = fs
        g["contact_point"] = point
        g["wall_pos"] = sim.walls.pos
        g["wall_kind"] = sim.walls.kind
        g["wall_centre"] = sim.walls.centre
        g["wall_force"] = sim.walls.force
        g["wall_stress"] = np.asarray(wall_stress, dtype=np.float64)
        if sim.membrane.node_count:  # the deformed membrane
            g["membrane_pos"] = sim.membrane.node_pos
            g["membrane_tri"] = sim.membrane.tri
            g["membrane_force"] = sim.membrane.node_force
            g["membrane_grain_force"] = sim.membrane_contacts.sphere_forces(sim.membrane)


def drop_snapshots_after(path: str | Path, step: int) -> int:
    """Delete the snapshots of steps after ``step`` (a resume); returns how many are left."""
    path = Path(path)
    if not path.is_file():
        return 0
    with h5py.File(path, "a") as f:
        for name in list(f):
            if f[name].attrs["step"] > step:
                del f[name]
        return len(f)


# what the field analysis and the vtk/ files read (analysis.pipeline.analyse_fields): not the angular
# velocities, the clumps' orientations and velocities, or the contact points
FIELD_KEYS = ("sphere_pos", "sphere_radius", "sphere_clump", "sphere_ori", "sphere_vel", "sphere_contacts",
              "clump_pos", "clump_volume", "contact_pair", "contact_normal_force", "contact_shear_force", "wall_pos",
              "wall_kind", "wall_centre", "wall_force", "wall_stress", "membrane_pos", "membrane_tri", "membrane_force", "membrane_grain_force")


def read_snapshots(path: str | Path, keys=None) -> list[Snapshot]:
    """All snapshots of ``snapshots.h5``, in order; with ``keys`` only those datasets (the ones a
    snapshot has; the others are None)."""
    names = set(Snapshot.names())
    with h5py.File(path, "r") as f:
        out = []
        for name in sorted(f):
            g = f[name]
            wanted = g if keys is None else (k for k in keys if k in g)
            arrays = {k: g[k][()] for k in wanted if k in names}
            out.append(Snapshot(**arrays, step=int(g.attrs["step"]), time=float(g.attrs["time"]),
                                axial_strain=float(g.attrs["axial_strain"])))
    return out


def write_fields(path: str | Path, snapshots: list[Snapshot], porosity: list[PorosityMap], cells,
                 voxel: float) -> Path:
    """``fields.h5``: the local porosity maps of the snapshots (analysis.porosity.LocalPorosity),
    one group ``/NNNNN`` per snapshot with attributes step and axial_strain and the datasets
    ``porosity`` (nx, ny, nz) [-] (cell [i, j, k] spans lo + (ijk … ijk + 1)·(hi − lo)/cells),
    ``lo`` and ``hi`` (3,) [m], the box the grid spans at that snapshot, and ``particle_porosity``
    (N,) (the porosity of the cell that holds each sphere, spheres in id order); the file's
    attributes: cells and voxel [m]."""
    path = Path(path)
    with h5py.File(path, "w") as f:
        f.attrs.update(cells=np.asarray(cells, dtype=np.int64), voxel=float(voxel))
        for k, (snap, p) in enumerate(zip(snapshots, porosity)):
            g = f.create_group(f"{k:05d}")
            g.attrs.update(step=int(snap.step), axial_strain=float(snap.axial_strain))
            g["porosity"] = p.porosity
            g["lo"] = p.lo
            g["hi"] = p.hi
            g["particle_porosity"] = p.particle
    return path


def read_fields(path: str | Path) -> list[PorosityMap]:
    """The local porosity maps of fields.h5 (write_fields), one per snapshot."""
    with h5py.File(path, "r") as f:
        return [PorosityMap(porosity=f[n]["porosity"][()], lo=f[n]["lo"][()], hi=f[n]["hi"][()],
                            particle=f[n]["particle_porosity"][()], axial_strain=float(f[n].attrs["axial_strain"]))
                for n in sorted(f)]
