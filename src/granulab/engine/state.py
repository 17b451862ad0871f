"""Dynamic state of a simulation as structure-of-arrays, float64, C-contiguous.

Spheres are stored in *slots*. At every neighbour-list rebuild the slots are reordered into cell
order for cache locality; ``ids[slot]`` is the sphere's permanent id (its index in the input), and
:meth:`SphereState.by_id` returns any per-sphere array in id order.

Walls are infinite axis-aligned planes or the insides of circular cylinders (``kind[w]``, see
kernels.wall_geometry). A plane ``w`` lies at coordinate ``pos[w]`` on axis ``axis[w]`` and pushes
towards ``side[w]`` (+1: the wall is the low side of the box and its normal points to +axis; -1:
the high side). A cylinder has its axis along ``axis[w]`` through ``centre[w]``, radius
``pos[w]`` (its velocity is dR/dt) and side -1 (it pushes towards its axis). Per step the engine
sums the contact forces on each wall into ``force[w]`` (the force the spheres exert on the wall,
N), their outward normal part into ``normal_force[w]`` (N, ≥ 0 in compression) and counts its
contacts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SpecError
from .kernels import bundles
from .kernels.wall_geometry import CYLINDER, PLANE
from .model import Material, MaterialTable

AXES = "xyz"


def sphere_mass_inertia(radius: np.ndarray, density: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mass m = (4/3)·π·r³·ρ [kg] and moment of inertia I = (2/5)·V·r²·ρ [kg·m²] of solid spheres.

    Evaluated in the same order as Yade's ``utils.sphere`` so that loaded packings agree bit for bit.
    """
    r = np.asarray(radius, dtype=np.float64)
    volume = (4.0 / 3) * math.pi * r ** 3
    mass = volume * density
    inertia = ((2.0 / 5.0) * volume * r ** 2) * density
    return mass, inertia


@dataclass
class SphereState:
    """Per-sphere arrays (N elements; vectors are (N, 3), quaternions (N, 4) as w, x, y, z).

    Static (set when the sample is built): radius [m], mass [kg], inertia [kg·m²], material,
    fixed, ids, clump, offset [m]. Per step: pos [m], vel [m/s], angvel [rad/s], ori. Scratch of
    a step: force [N], torque [N·m]. Lab input: external [N]. All of them are per slot and are
    reordered together at a rebuild (permute), which is why they live in one object; the step
    loop gets them grouped by role in kernels.bundles.Spheres (kernel_arrays).
    """

    pos: np.ndarray
    vel: np.ndarray
    angvel: np.ndarray
    ori: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    material: np.ndarray
    fixed: np.ndarray
    ids: np.ndarray
    force: np.ndarray = field(default=None)
    torque: np.ndarray = field(default=None)
    # clump membership: index of the sphere's clump (-1: a free-standing sphere), and its centre
    # relative to the clump's centre of mass in the clump's principal frame [m]
    clump: np.ndarray = field(default=None)
    offset: np.ndarray = field(default=None)
    # a constant external force on each sphere [N] (the equivalent-force boundary sets it)
    external: np.ndarray = field(default=None)

    def __post_init__(self):
        if self.force is None:
            self.force = np.zeros_like(self.pos)
        if self.torque is None:
            self.torque = np.zeros_like(self.pos)
        if self.clump is None:
            self.clump = np.full(self.pos.shape[0], -1, dtype=np.int64)
        if self.offset is None:
            self.offset = np.zeros_like(self.pos)
        if self.external is None:
            self.external = np.zeros_like(self.pos)

    @property
    def count(self) -> int:
        return self.pos.shape[0]

    PER_SPHERE = ("pos", "vel", "angvel", "ori", "radius", "mass", "inertia", "material", "fixed", "ids",
                  "force", "torque", "clump", "offset", "external")

    def kernel_arrays(self) -> bundles.Spheres:
        """The spheres' arrays for the step loop (the reciprocals 1/m, 1/I made fresh)."""
        return bundles.Spheres(self.radius, 1.0 / self.mass, 1.0 / self.inertia, self.material, self.fixed, self.clump,
                               self.offset, self.external, self.pos, self.vel, self.angvel, self.ori, self.force,
                               self.torque)

    def permute(self, order: np.ndarray) -> None:
        """Reorder every per-sphere array: new slot k holds old slot order[k]."""
        for name in self.PER_SPHERE:
            setattr(self, name, np.take(getattr(self, name), order, axis=0))

    def by_id(self, name: str) -> np.ndarray:
        """A copy of per-sphere array ``name`` in id order (the order of the input)."""
        out = np.empty_like(getattr(self, name))
        out[self.ids] = getattr(self, name)
        return out

    @classmethod
    def create(cls, positions, radii, materials: MaterialTable, material_index=0,
               density_scaling: float = 1.0) -> "SphereState":
        """Spheres at rest from centres (N, 3) [m] and radii (N,) [m], checked for bad values.

        ``density_scaling`` multiplies every particle density (mass and inertia) by that factor, to
        raise the critical time step; it is an explicit option and must be reported by the caller.
        """
        pos = np.ascontiguousarray(np.asarray(positions, dtype=np.float64).reshape(-1, 3))
        radius = np.ascontiguousarray(np.asarray(radii, dtype=np.float64).reshape(-1))
        n = pos.shape[0]
        if radius.shape[0] != n:
            raise SpecError("radii", f"{radius.shape[0]} values", f"one radius per sphere ({n} spheres)")
        if n == 0:
            raise SpecError("spheres", 0, "at least one sphere")
        bad = np.flatnonzero(~np.isfinite(pos).all(axis=1))
        if bad.size:
            raise SpecError(f"position of sphere {bad[0]}", pos[bad[0]].tolist(), "finite coordinates in metres")
        bad = np.flatnonzero(~(np.isfinite(radius) & (radius > 0)))
        if bad.size:
            raise SpecError(f"radius of sphere {bad[0]}", float(radius[bad[0]]), "a finite radius > 0 m")
        if not (math.isfinite(density_scaling) and density_scaling > 0):
            raise SpecError("density_scaling", density_scaling, "a finite factor > 0")
        mat = np.broadcast_to(np.asarray(material_index, dtype=np.int64), (n,)).copy()
        if mat.min() < 0 or mat.max() >= len(materials):
            raise SpecError("material index", int(mat.max()), f"0 .. {len(materials) - 1}")
        density = np.array([materials.materials[m].density for m in range(len(materials))])[mat] * density_scaling
        bad = np.flatnonzero(density <= 0)
        if bad.size:
            raise SpecError("density", float(density[bad[0]]), "particles need a material density > 0 kg/m³",
                            f"material '{materials.materials[mat[bad[0]]].name}'")
        mass, inertia = sphere_mass_inertia(radius, density)
        ori = np.zeros((n, 4))
        ori[:, 0] = 1.0
        return cls(pos=pos, vel=np.zeros((n, 3)), angvel=np.zeros((n, 3)), ori=ori, radius=radius,
                   mass=mass, inertia=inertia, material=mat, fixed=np.zeros(n, dtype=np.bool_),
                   ids=np.arange(n, dtype=np.int64))


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in w, x, y, z order."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)], axis=-2)


@dataclass
class ClumpState:
    """Rigid clumps (C bodies) whose members are spheres of a SphereState.

    pos: centre of mass [m]; vel [m/s]; angvel: angular velocity ω [rad/s] and angmom: angular
    momentum L = R·diag(I)·Rᵀ·ω [kg·m²/s], both in the global frame; ori: quaternion (w, x, y, z)
    from the principal frame to the global one; mass [kg]; inertia: principal moments (C, 3)
    [kg·m²]; volume: of the union of the members [m³]; force, torque: the members' sum of the last
    step (torque about the centre of mass). Members: sphere slots members[member_start[c] :
    member_start[c + 1]], in slot order, refreshed whenever the spheres are reordered.
    """

    pos: np.ndarray
    vel: np.ndarray
    angvel: np.ndarray
    angmom: np.ndarray
    ori: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    volume: np.ndarray
    fixed: np.ndarray
    force: np.ndarray = field(default=None)
    torque: np.ndarray = field(default=None)
    member_start: np.ndarray = field(default=None)
    members: np.ndarray = field(default=None)

    PER_CLUMP = ("pos", "vel", "angvel", "angmom", "ori", "mass", "inertia", "volume", "fixed", "force", "torque")

    def __post_init__(self):
        if self.force is None:
            self.force = np.zeros_like(self.pos)
        if self.torque is None:
            self.torque = np.zeros_like(self.pos)

    @property
    def count(self) -> int:
        return self.pos.shape[0]

    @classmethod
    def empty(cls) -> "ClumpState":
        z3 = np.zeros((0, 3))
        return cls(pos=z3, vel=z3.copy(), angvel=z3.copy(), angmom=z3.copy(), ori=np.zeros((0, 4)),
                   mass=np.zeros(0), inertia=z3.copy(), volume=np.zeros(0), fixed=np.zeros(0, dtype=np.bool_),
                   member_start=np.zeros(1, dtype=np.int64), members=np.zeros(0, dtype=np.int64))

    def kernel_arrays(self) -> bundles.Clumps:
        """The clumps' arrays for the step loop (1/M made fresh)."""
        return bundles.Clumps(self.member_start, self.members, 1.0 / self.mass, self.inertia, self.fixed, self.pos,
                              self.vel, self.angvel, self.angmom, self.ori, self.force, self.torque)

    def refresh_members(self, spheres: "SphereState") -> None:
        """Rebuild the member CSR from ``spheres.clump`` (after the spheres were reordered)."""
        slots = np.flatnonzero(spheres.clump >= 0)
        owner = spheres.clump[slots]
        order = np.argsort(owner, kind="stable")
        self.members = slots[order].astype(np.int64)
        counts = np.bincount(owner, minlength=self.count)
        self.member_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def set_angular_velocity(self, c, omega) -> None:
        """Set clump c's ω [rad/s] (global frame) and the angular momentum that goes with it."""
        rot = rotation_matrix(self.ori[c])
        self.angvel[c] = omega
        self.angmom[c] = rot @ (self.inertia[c] * (rot.T @ np.asarray(omega, dtype=np.float64)))

    def place_members(self, spheres: "SphereState") -> None:
        """Put every member at x = X + R·offset with v = V + ω × (x − X) and ω of its clump."""
        c = spheres.clump
        on = np.flatnonzero(c >= 0)
        if on.size == 0:
            return
        rot = rotation_matrix(self.ori[c[on]])
        arm = np.einsum("nij,nj->ni", rot, spheres.offset[on])
        spheres.pos[on] = self.pos[c[on]] + arm
        spheres.vel[on] = self.vel[c[on]] + np.cross(self.angvel[c[on]], arm)
        spheres.angvel[on] = self.angvel[c[on]]


@dataclass
class WallState:
    """Walls (W elements): axis-aligned planes and insides of cylinders (see the module doc)."""

    axis: np.ndarray      # int64, 0/1/2: a plane's normal axis, a cylinder's axis
    side: np.ndarray      # float64, +1 (low wall, normal +axis) or -1 (high wall, normal -axis; a cylinder)
    pos: np.ndarray       # float64 [m]: a plane's coordinate, a cylinder's radius
    vel: np.ndarray       # float64 [m/s]: along a plane's axis, a cylinder's dR/dt
    material: np.ndarray  # int64
    force: np.ndarray = field(default=None)   # (W, 3) [N], force of the spheres on the wall, last step
    contacts: np.ndarray = field(default=None)  # (W,) int64, contacts in the last step
    kind: np.ndarray = field(default=None)    # (W,) int64, PLANE or CYLINDER (default: planes)
    centre: np.ndarray = field(default=None)  # (W, 3) [m], a point on a cylinder's axis (0 for a plane)
    normal_force: np.ndarray = field(default=None)  # (W,) [N], Σ −F·n of the last step's contacts

    FIELDS = ("axis", "side", "pos", "vel", "material", "force", "contacts", "kind", "centre", "normal_force")

    def __post_init__(self):
        w = self.axis.shape[0]
        if self.force is None:
            self.force = np.zeros((w, 3))
        if self.contacts is None:
            self.contacts = np.zeros(w, dtype=np.int64)
        if self.kind is None:
            self.kind = np.full(w, PLANE, dtype=np.int64)
        if self.centre is None:
            self.centre = np.zeros((w, 3))
        if self.normal_force is None:
            self.normal_force = np.zeros(w)

    @property
    def count(self) -> int:
        return self.axis.shape[0]

    def is_cylinder(self, w: int) -> bool:
        return bool(self.kind[w] == CYLINDER)

    @property
    def cylinder(self) -> int | None:
        """Index of the cylinder wall, or None where every wall is a plane (at most one cylinder)."""
        hits = np.flatnonzero(self.kind == CYLINDER)
        return int(hits[0]) if hits.size else None

    @classmethod
    def cylinder_cell(cls, radius: float, height: float, centre=(0.0, 0.0), material_index: int = 0) -> "WallState":
        """A cylindrical cell: the platens z- at z = 0 and z+ at z = height, and the inside of the
        cylinder of ``radius`` [m] about the z axis through (x, y) = ``centre`` [m], in that order."""
        radius, height = float(radius), float(height)
        if not (math.isfinite(radius) and radius > 0 and math.isfinite(height) and height > 0):
            raise SpecError("cylinder", (radius, height), "a finite radius > 0 m and height > 0 m")
        cx, cy = (float(c) for c in centre)
        return cls(axis=np.array([2, 2, 2], dtype=np.int64), side=np.array([1.0, -1.0, -1.0]),
                   pos=np.array([0.0, height, radius]), vel=np.zeros(3),
                   material=np.full(3, material_index, dtype=np.int64),
                   kind=np.array([PLANE, PLANE, CYLINDER], dtype=np.int64),
                   centre=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [cx, cy, 0.0]]))

    @classmethod
    def box(cls, lo, hi, material_index: int = 0) -> "WallState":
        """The six walls of the box [lo, hi], in the order x-, x+, y-, y+, z-, z+."""
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo)) or not np.all(np.isfinite(hi)):
            raise SpecError("box", (lo.tolist(), hi.tolist()), "two finite corners (xmin, ymin, zmin), (xmax, ymax, zmax)")
        if np.any(hi <= lo):
            raise SpecError("box", (lo.tolist(), hi.tolist()), "every max coordinate greater than its min")
        axis = np.repeat(np.arange(3, dtype=np.int64), 2)
        side = np.tile(np.array([1.0, -1.0]), 3)
        pos = np.array([lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]])
        return cls(axis=axis, side=side, pos=pos, vel=np.zeros(6),
                   material=np.full(6, material_index, dtype=np.int64))

    def extent(self) -> np.ndarray:
        """Distance between the two planes of each axis [m] (NaN for an axis without a pair). In
        a cylinder of radius R, the two axes across it get √π·R, the side of the square of the
        same cross-section πR², so that the product of the three is the enclosed volume."""
        size = np.full(3, np.nan)
        planes = self.kind == PLANE
        for a in range(3):
            on_axis = np.flatnonzero((self.axis == a) & planes)
            if on_axis.size == 2:
                size[a] = self.pos[on_axis].max() - self.pos[on_axis].min()
        c = self.cylinder
        if c is not None:
            for a in range(3):
                if a != self.axis[c]:
                    size[a] = math.sqrt(math.pi) * self.pos[c]
        return size

    def enclosed_volume(self) -> float:
        """Volume between the walls [m³]: the box's, or the cylinder's πR²·h between its platens."""
        return float(np.prod(self.extent()))

    def index(self, name: str) -> int:
        """Index of wall 'x-', 'x+', 'y-', 'y+', 'z-', 'z+' (planes) or 'r' (the cylinder)."""
        if name == "r":
            if self.cylinder is None:
                raise SpecError("wall", name, "a wall that exists in this simulation (no cylinder here)")
            return self.cylinder
        if len(name) != 2 or name[0] not in AXES or name[1] not in "-+":
            raise SpecError("wall", name, "one of x-, x+, y-, y+, z-, z+ or r (a cylinder)")
        a = AXES.index(name[0])
        s = 1.0 if name[1] == "-" else -1.0
        hits = np.flatnonzero((self.axis == a) & (self.side == s) & (self.kind == PLANE))
        if hits.size == 0:
            raise SpecError("wall", name, "a wall that exists in this simulation")
        return int(hits[0])


def first_non_finite(spheres: SphereState, names=("pos", "vel", "angvel")) -> tuple[str, int] | None:
    """(array name, slot) of the first sphere with a NaN or infinite value in those arrays, or None."""
    for name in names:
        values = getattr(spheres, name)
        finite = np.isfinite(values) if values.ndim == 1 else np.isfinite(values).all(axis=1)
        if not finite.all():
            return name, int(np.flatnonzero(~finite)[0])
    return None


def wall_distances(pos: np.ndarray, walls: WallState, w: int) -> np.ndarray:
    """Distance d [m] of each centre (N, 3) from wall w's surface along its normal, positive on the
    wall's inner side (kernels.wall_geometry.wall_distance, for many points at once)."""
    a = walls.axis[w]
    if walls.kind[w] == PLANE:
        return walls.side[w] * (pos[:, a] - walls.pos[w])
    offset = pos - walls.centre[w]
    offset[:, a] = 0.0
    return walls.pos[w] - np.sqrt(np.sum(offset ** 2, axis=1))


def check_inside_walls(spheres: SphereState, walls: WallState) -> None:
    """Every sphere centre must lie on the inner side of every wall (SpecError otherwise)."""
    for w in range(walls.count):
        bad = np.flatnonzero(wall_distances(spheres.pos, walls, w) <= 0)
        if bad.size:
            i = bad[0]
            if walls.kind[w] == CYLINDER:
                raise SpecError(f"position of sphere {spheres.ids[i]}", spheres.pos[i].tolist(),
                                f"a centre inside the cylinder wall of radius {walls.pos[w]:g} m")
            name = AXES[walls.axis[w]] + ("-" if walls.side[w] > 0 else "+")
            raise SpecError(f"position of sphere {spheres.ids[i]}", spheres.pos[i].tolist(),
                            f"a centre inside wall {name} at {AXES[walls.axis[w]]} = {walls.pos[w]:g} m")


__all__ = ["ClumpState", "Material", "MaterialTable", "SphereState", "rotation_matrix", "WallState", "check_inside_walls", "first_non_finite",
           "sphere_mass_inertia", "wall_distances", "PLANE", "CYLINDER"]
