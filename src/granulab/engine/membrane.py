"""Flexible membranes: triangulated sheets of nodes (test.boundary = "membrane" or "sleeve"); the
x-face sheets between rigid y walls are the design described in docs/reference_study.md.

A sheet is made of rows of nodes, every other row offset by half an edge (so that the triangles
are nearly equilateral and the mesh nearly isotropic); the rows are joined into triangles whose
edges are axial springs. A planar sheet covers one face; a sleeve is a closed tube around the four
lateral faces, with a column of nodes on every vertical corner in every row, so that no triangle
cuts a corner of the sample; a tube is the closed membrane of a cylindrical sample, its nodes on
the cylinder. The triangles are oriented with their normal (b − a) × (c − a)
pointing out of the sample.

The loads and the contact law are in kernels/membrane_*.py; this module holds the state, builds the
meshes, and keeps the list of (sphere, triangle) candidates with their contact history.

Edge springs: an equilateral triangular lattice of springs of stiffness k [N/m] is an isotropic
sheet of 2-D Young modulus 2k/√3 [N/m] and Poisson ratio 1/3, whatever the edge length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SpecError
from .kernels import bundles
from .kernels.membrane_candidates import candidate_distances, candidate_pairs, index_candidates
from .neighbors import travel_allowances


def _csr(owner: np.ndarray, count: int, *columns: np.ndarray):
    """CSR rows by ``owner`` (stable: the order within a row is the input order)."""
    order = np.argsort(owner, kind="stable")
    start = np.zeros(count + 1, dtype=np.int64)
    np.add.at(start, owner + 1, 1)
    return (np.cumsum(start),) + tuple(np.ascontiguousarray(c[order]) for c in columns)


@dataclass
class MembraneState:
    """Nodes (M), triangles (T) and edge springs (E) of every membrane sheet of a simulation.

    node_pos, node_vel [m, m/s] (M, 3); node_mass [kg]; node_normal (M, 3) and node_plane [m]: the
    outward normal and position n·x of the face a node started on, where the cover plates hold it
    outside the active region; tri (T, 3) node indices; tri_dir (T, 3): each triangle's initial
    outward unit normal (the direction of the fixed-direction pressure); tri_sheet: its sheet.
    stiffness [N/m] of every edge spring, tension_only, pressure [Pa], follower (load normal to
    the current triangle instead of along tri_dir), material (the contact material's index),
    region: indices of the walls (y-, y+, z-, z+) bounding the active region (-1, -1 for y when
    the membrane itself closes the y faces). damping: the nodes' Cundall damping ratio: high,
    because the membrane's inertia is not physics (its mass only sets its time step): a node that
    falls into a void between grains under the pressure would otherwise hit the grain below with
    the work of the whole fall, while Cundall damping, acting on accelerations only, does not drag
    a membrane that follows the sample at a steady speed.
    """

    node_pos: np.ndarray
    node_vel: np.ndarray
    node_mass: np.ndarray
    node_normal: np.ndarray
    node_plane: np.ndarray
    tri: np.ndarray
    tri_dir: np.ndarray
    tri_sheet: np.ndarray
    stiffness: float = 400.0
    tension_only: bool = False
    pressure: float = 0.0
    follower: bool = False
    material: int = 0
    region: np.ndarray = field(default_factory=lambda: np.array([-1, -1, -1, -1], dtype=np.int64))
    sheets: tuple = ()
    damping: float = 0.95
    chamfer: float = 0.0  # of the cover plates along the region's border [m] (kernels.membrane_nodes.move_nodes)
    inward_only: bool = False  # the pressure never pushes a node outward (kernels.membrane_loads.node_forces)
    # refresh the nodes' spring and pressure forces every this many steps (kernels.step.advance)
    update_every: int = 1

    # rim nodes held along an axis (-1: free) at a coordinate [m]
    node_hold_axis: np.ndarray = None
    node_hold_at: np.ndarray = None
    # rest length of every edge spring [m], in the order of ``edges`` (default: the lengths now)
    edge_rest: np.ndarray = None
    # the nodes' spring and pressure forces at the last refresh [N] (M, 3), and the step of that
    # refresh (slow_at[0]; -1: not computed yet)
    node_slow: np.ndarray = None
    slow_at: np.ndarray = None

    PER_NODE = ("node_pos", "node_vel", "node_mass", "node_normal", "node_plane", "node_hold_axis", "node_hold_at")
    PER_TRIANGLE = ("tri", "tri_dir", "tri_sheet")

    def __post_init__(self):
        self.node_pos = np.ascontiguousarray(self.node_pos, dtype=np.float64).reshape(-1, 3)
        self.node_vel = np.ascontiguousarray(self.node_vel, dtype=np.float64).reshape(-1, 3)
        self.tri = np.ascontiguousarray(self.tri, dtype=np.int64).reshape(-1, 3)
        self.region = np.asarray(self.region, dtype=np.int64)
        m, t = self.node_count, self.tri.shape[0]
        if self.node_hold_axis is None:
            self.node_hold_axis = np.full(m, -1, dtype=np.int64)
            self.node_hold_at = np.zeros(m)
        self.node_force = np.zeros((m, 3))
        self.node_slow = np.zeros((m, 3)) if self.node_slow is None else np.ascontiguousarray(self.node_slow, dtype=np.float64)
        self.slow_at = np.array([-1], dtype=np.int64) if self.slow_at is None else np.asarray(self.slow_at, dtype=np.int64).reshape(1)
        if not (isinstance(self.update_every, (int, np.integer)) and self.update_every >= 1):
            raise SpecError("membrane update_every", self.update_every, "a whole number of steps >= 1")
        self.update_every = int(self.update_every)
        self.tri_force = np.zeros((t, 3))  # pressure load of each triangle at the last refresh [N]
        self.clip_scratch = np.empty((t, 16, 3))  # work space of the clipping kernels
        pairs = np.concatenate([self.tri[:, [0, 1]], self.tri[:, [1, 2]], self.tri[:, [2, 0]]])
        pairs = np.unique(np.sort(pairs, axis=1), axis=0) if t else np.zeros((0, 2), dtype=np.int64)
        self.edges = pairs
        if self.edge_rest is None:
            self.edge_rest = np.linalg.norm(self.node_pos[pairs[:, 1]] - self.node_pos[pairs[:, 0]], axis=1) if t else np.zeros(0)
        rest = self.edge_rest = np.asarray(self.edge_rest, dtype=np.float64)
        if rest.shape != (pairs.shape[0],):
            raise SpecError("membrane edge_rest", rest.shape, f"one rest length per edge ({pairs.shape[0]})")
        # each edge appears in the rows of both its nodes, so that a node sums its own forces
        owner = np.concatenate([pairs[:, 0], pairs[:, 1]])
        other = np.concatenate([pairs[:, 1], pairs[:, 0]])
        self.edge_start, self.edge_other, self.edge_rest_of = _csr(owner, m, other, np.concatenate([rest, rest]))
        self.tri_start, self.tri_list = _csr(self.tri.reshape(-1), m, np.repeat(np.arange(t, dtype=np.int64), 3))
        if m and not (np.all(np.isfinite(self.node_mass)) and np.all(self.node_mass > 0)):
            raise SpecError("membrane node mass", float(np.min(self.node_mass)), "a finite mass > 0 kg")
        self.node_inv_mass = 1.0 / np.asarray(self.node_mass, dtype=np.float64)  # for the step loop

    @property
    def node_count(self) -> int:
        return self.node_pos.shape[0]

    @property
    def triangle_count(self) -> int:
        return self.tri.shape[0]

    @classmethod
    def empty(cls) -> "MembraneState":
        z3 = np.zeros((0, 3))
        return cls(node_pos=z3, node_vel=z3.copy(), node_mass=np.zeros(0), node_normal=z3.copy(),
                   node_plane=np.zeros(0), tri=np.zeros((0, 3), dtype=np.int64), tri_dir=z3.copy(),
                   tri_sheet=np.zeros(0, dtype=np.int64))

    def kernel_arrays(self) -> tuple[bundles.MembraneLaw, bundles.MembraneSheet]:
        """The membrane's scalars and arrays for the step loop (no nodes: no membrane)."""
        law = bundles.MembraneLaw(float(self.stiffness), bool(self.tension_only), float(self.pressure),
                                  bool(self.follower), int(self.material), float(self.damping), float(self.chamfer),
                                  bool(self.inward_only))
        sheet = bundles.MembraneSheet(self.node_inv_mass, self.node_normal, self.node_plane, self.node_hold_axis,
                                      self.node_hold_at, self.tri, self.tri_dir, self.edge_start, self.edge_other,
                                      self.edge_rest_of, self.tri_start, self.tri_list, self.region, self.node_pos,
                                      self.node_vel, self.node_force, self.node_slow, self.slow_at, self.tri_force)
        return law, sheet

    def area_vectors(self) -> np.ndarray:
        """Outward area vector ½·(b − a) × (c − a) of every triangle [m²]."""
        p = self.node_pos[self.tri]
        return 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])

    def hold_rims(self, axes) -> None:
        """Hold the outermost rows of nodes along each of ``axes`` (e.g. (2,) for the ends, (1, 2)
        for ends and sides) where they are (see kernels.membrane_nodes.move_nodes)."""
        for a in axes:
            coord = self.node_pos[:, a]
            rim = (coord == coord.min()) | (coord == coord.max())
            self.node_hold_axis[rim] = a
            self.node_hold_at[rim] = coord[rim]

    def clamp_rims(self, z_bottom: float, z_top: float) -> None:
        """Clamp the lowest and highest rows of nodes to the bottom and top platen (at z_bottom and
        z_top [m] now), as a laboratory membrane's ends are clamped to the pedestal and the cap
        with O-rings: they keep their x, y and move with their platen
        (kernels.membrane_nodes.CLAMP_BOTTOM, CLAMP_TOP)."""
        from .kernels.membrane_nodes import CLAMP_BOTTOM, CLAMP_TOP

        z = self.node_pos[:, 2]
        for rim, axis, platen in ((z == z.min(), CLAMP_BOTTOM, z_bottom), (z == z.max(), CLAMP_TOP, z_top)):
            self.node_hold_axis[rim] = axis
            self.node_hold_at[rim] = z[rim] - platen

    def enclosed_volume(self, lo, hi, use_y: bool) -> float:
        """Volume enclosed with the region's walls [m³] (kernels.membrane_geometry.enclosed_volume)."""
        from .kernels.membrane_geometry import enclosed_volume
        return float(enclosed_volume(self.node_pos, self.tri, np.asarray(lo, dtype=np.float64),
                                     np.asarray(hi, dtype=np.float64), use_y, self.clip_scratch))

    def encloses(self, points: np.ndarray) -> np.ndarray:
        """Which of ``points`` (N, 3) [m] the sheets enclose (bool (N,)), by the parity of the
        crossings of rays along ±x with them (kernels.membrane_geometry.ray_crossings), which holds
        however the membrane folds into the voids between the grains. x-face sheets: the ray along
        +x must cross the x+ sheet, and the ray along −x the x− sheet, an odd number of times; a
        sleeve: the ray along +x must cross it an odd number of times. The sheets must extend
        beyond the points along y and z."""
        from .kernels.membrane_geometry import ray_crossings

        points = np.ascontiguousarray(points, dtype=np.float64)
        counts = np.zeros(len(points), dtype=np.int64)
        inside = np.ones(len(points), dtype=bool)
        for k, name in enumerate(self.sheets):
            direction = -1.0 if name == "x-" else 1.0
            ray_crossings(points, direction, self.node_pos, self.tri, self.tri_sheet == k, counts)
            inside &= counts % 2 == 1
        return inside

    def edge_lengths(self) -> np.ndarray:
        return np.linalg.norm(self.node_pos[self.edges[:, 1]] - self.node_pos[self.edges[:, 0]], axis=1)


# --- meshes ------------------------------------------------------------------------------------

def _row_positions(breaks: np.ndarray, edge: float, odd: bool) -> np.ndarray:
    """Positions along a row [m]: every break (corner) and, on each side between two breaks, nodes
    at the side's spacing a ≈ edge; odd rows are shifted by a/2 (and keep the corners)."""
    out = []
    for s0, s1 in zip(breaks[:-1], breaks[1:]):
        n = max(1, int(round((s1 - s0) / edge)))
        a = (s1 - s0) / n
        side = s0 + a * (np.arange(n) + 0.5) if odd else s0 + a * np.arange(1, n)
        out.append([s0])
        out.append(side)
    out.append([breaks[-1]])
    return np.concatenate(out)


def _zip_rows(lower: np.ndarray, upper: np.ndarray, ul: np.ndarray, uu: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangles joining two rows of one side (node ids lower/upper, positions ul/uu, both
    sorted, same first and last position), counter-clockwise in (u, v): the shorter diagonal first."""
    tris = []
    i = j = 0
    while i < len(lower) - 1 or j < len(upper) - 1:
        if j == len(upper) - 1 or (i < len(lower) - 1 and ul[i + 1] - uu[j] <= uu[j + 1] - ul[i]):
            tris.append((lower[i], lower[i + 1], upper[j]))
            i += 1
        else:
            tris.append((lower[i], upper[j + 1], upper[j]))
            j += 1
    return tris


def strip_mesh(breaks, v_breaks, edge: float, closed: bool):
    """Nodes (u, v) and triangles of a strip u ∈ [breaks[0], breaks[-1]], v ∈ [v_breaks[0], v_breaks[-1]].

    breaks are the corners along u (a planar sheet: its two ends, and any line that must be a
    column of nodes, such as the sample's edges; a closed sleeve: the perimeter positions of its
    corners, the last one being the first again). v_breaks are heights that must be rows (the
    sheet's ends and the platens'); rows are ≈ edge·√3/2 apart in between.
    Returns (uv (M, 2), tri (T, 3), corner (M,) bool: the node sits on a break column).
    """
    breaks = np.asarray(breaks, dtype=np.float64)
    v_breaks = np.asarray(v_breaks, dtype=np.float64)
    if not (edge > 0 and np.all(np.diff(v_breaks) > 0) and np.all(np.diff(breaks) > 0) and v_breaks.size >= 2):
        raise SpecError("membrane mesh", (list(breaks), list(v_breaks), edge), "increasing corners and heights, "
                                                                               "an edge > 0 m")
    h = edge * math.sqrt(3) / 2
    vs = [v_breaks[:1]]
    for a, b in zip(v_breaks[:-1], v_breaks[1:]):
        k = max(1, int(round((b - a) / h)))
        vs.append(np.linspace(a, b, k + 1)[1:])
    vs = np.concatenate(vs)
    rows = vs.size
    uv, corner, row_ids, row_u = [], [], [], []
    count = 0
    for r, v in enumerate(vs):
        u = _row_positions(breaks, edge, odd=bool(r % 2))
        on_corner = np.isin(u, breaks)
        if closed:  # the last corner is the first one
            u, on_corner = u[:-1], on_corner[:-1]
        ids = np.arange(count, count + u.size)
        count += u.size
        uv.append(np.column_stack([u, np.full(u.size, v)]))
        corner.append(on_corner)
        row_ids.append(ids)
        row_u.append(u)
    tris = []
    for r in range(rows - 1):
        lo_ids, up_ids, lo_u, up_u = row_ids[r], row_ids[r + 1], row_u[r], row_u[r + 1]
        if closed:  # close the loop: the first node again at the perimeter's end
            lo_ids, up_ids = np.append(lo_ids, lo_ids[0]), np.append(up_ids, up_ids[0])
            lo_u, up_u = np.append(lo_u, breaks[-1]), np.append(up_u, breaks[-1])
        for s0, s1 in zip(breaks[:-1], breaks[1:]):  # side by side: no triangle spans a corner
            a = (lo_u >= s0) & (lo_u <= s1)
            b = (up_u >= s0) & (up_u <= s1)
            tris += _zip_rows(lo_ids[a], up_ids[b], lo_u[a], up_u[b])
    return np.concatenate(uv), np.array(tris, dtype=np.int64), np.concatenate(corner)


@dataclass
class Sheet:
    """One sheet's nodes (3-D), triangles and per-node face normals, before assembly."""

    name: str
    pos: np.ndarray
    tri: np.ndarray
    normal: np.ndarray


def planar_sheet(face: str, plane: float, span, height, edge: float) -> Sheet:
    """A sheet on face 'x-' or 'x+' at x = plane over y ∈ [span[0], span[-1]] and
    z ∈ [height[0], height[-1]] [m]; the values in between (the sample's edges) are node columns
    and rows."""
    if face not in ("x-", "x+"):
        raise SpecError("membrane face", face, "'x-' or 'x+'")
    uv, tri, _ = strip_mesh(span, height, edge, closed=False)
    pos = np.column_stack([np.full(len(uv), plane), uv[:, 0], uv[:, 1]])
    out = np.array([1.0 if face == "x+" else -1.0, 0.0, 0.0])
    # (u, v) = (y, z) gives normals along +x: flip the x- sheet's triangles
    if face == "x-":
        tri = tri[:, [0, 2, 1]]
    return Sheet(face, pos, tri, np.tile(out, (len(uv), 1)))


def sleeve(lo, hi, height, edge: float) -> Sheet:
    """A closed sleeve around the box [lo, hi] in x–y (lo, hi: (x, y) corners), z from height[0]
    to height[-1] with rows at the heights in between."""
    w, d = hi[0] - lo[0], hi[1] - lo[1]
    breaks = np.array([0.0, w, w + d, 2 * w + d, 2 * (w + d)])
    uv, tri, _ = strip_mesh(breaks, height, edge, closed=True)
    s = uv[:, 0]
    x = np.select([s <= w, s <= w + d, s <= 2 * w + d], [lo[0] + s, hi[0], hi[0] - (s - w - d)], lo[0])
    y = np.select([s <= w, s <= w + d, s <= 2 * w + d], [lo[1], lo[1] + (s - w), hi[1]], hi[1] - (s - 2 * w - d))
    pos = np.column_stack([x, y, uv[:, 1]])
    # outward normal of the face of each node; corner nodes get the mean of their two faces
    normal = np.zeros_like(pos)
    tol = 1e-9 * max(w, d)
    normal[:, 0] += np.where(np.abs(x - hi[0]) < tol, 1.0, 0.0) - np.where(np.abs(x - lo[0]) < tol, 1.0, 0.0)
    normal[:, 1] += np.where(np.abs(y - hi[1]) < tol, 1.0, 0.0) - np.where(np.abs(y - lo[1]) < tol, 1.0, 0.0)
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    return Sheet("sleeve", pos, tri, normal)


def tube(centre, radius: float, height, edge: float) -> Sheet:
    """A closed tube round the z axis through ``centre`` (x, y) [m] of ``radius`` [m] (its nodes on
    the circle, its triangles chords of it), z from height[0] to height[-1] with rows at the
    heights in between: a cylindrical sample's membrane. The mesh is the sleeve's (strip_mesh,
    closed) on the circumference 2πR, mapped onto the circle counter-clockwise (seen from +z), so
    that the triangles' normals point outwards; each node's face normal is its outward radius."""
    circumference = 2.0 * math.pi * radius
    uv, tri, _ = strip_mesh(np.array([0.0, circumference]), height, edge, closed=True)
    angle = uv[:, 0] / radius
    normal = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(len(uv))])
    pos = np.column_stack([centre[0] + radius * normal[:, 0], centre[1] + radius * normal[:, 1], uv[:, 1]])
    return Sheet("tube", pos, tri, normal)


def assemble(sheets: list[Sheet], node_mass: float, **options) -> MembraneState:
    """One MembraneState of several sheets; every node has mass ``node_mass`` [kg]."""
    pos, tri, normal, tri_sheet, offset = [], [], [], [], 0
    for k, s in enumerate(sheets):
        pos.append(s.pos)
        normal.append(s.normal)
        tri.append(s.tri + offset)
        tri_sheet.append(np.full(len(s.tri), k, dtype=np.int64))
        offset += len(s.pos)
    pos, tri, normal = np.concatenate(pos), np.concatenate(tri), np.concatenate(normal)
    p = pos[tri]
    area = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    tri_dir = area / np.linalg.norm(area, axis=1)[:, None]
    return MembraneState(node_pos=pos, node_vel=np.zeros_like(pos), node_mass=np.full(len(pos), float(node_mass)),
                         node_normal=normal, node_plane=np.einsum("ij,ij->i", normal, pos), tri=tri, tri_dir=tri_dir,
                         tri_sheet=np.concatenate(tri_sheet), sheets=tuple(s.name for s in sheets), **options)


# --- contact candidates -------------------------------------------------------------------------

NODE_TRAVEL = 1.0  # skins a node may move before its candidates are rebuilt (the nodes jiggle more than grains)
# A fast node may move farther (MembraneContacts.node_reaches): up to this many skins.
NODE_MAX_TRAVEL = 4.0


def node_reaches(node_vel: np.ndarray, skin: float) -> np.ndarray:
    """Travel allowance g_n [m] of each node until the next candidate build:
    g_n = clip(REACH_SAFETY · |v_n| · T, NODE_TRAVEL · skin, NODE_MAX_TRAVEL · skin),
    T = NODE_TRAVEL · skin / v_q the time the nodes at the REACH_QUANTILE of speed v_q take to
    move NODE_TRAVEL skins (as NeighborList.reaches does for the spheres): the few fast nodes, those
    falling into a surface void, get room for T too."""
    return travel_allowances(node_vel, NODE_TRAVEL * skin, NODE_MAX_TRAVEL * skin)


class MembraneContacts:
    """The (sphere, triangle) pairs that may touch before the next rebuild (closest distance
    below r + the sphere's and the triangle's travel allowances at the build, from the spheres'
    positions at their list build; rebuilt with the neighbour lists, or alone when a node has
    moved beyond its allowance), in sphere-slot order, with
    their contact history, and the transposed list node → (candidate, corner) through which each
    node gathers its reactions."""

    def __init__(self):
        self.count = 0
        self.builds = 0  # how many times the candidates were built (for benchmarks)
        self.sphere_id = np.zeros(0, dtype=np.int64)
        self._empty(1, 0)

    def _empty(self, n: int, m: int):
        self.start = np.zeros(n + 1, dtype=np.int64)
        self._allocate(0)
        self.node_start = np.zeros(m + 1, dtype=np.int64)
        self.node_slot = np.zeros(0, dtype=np.int64)
        self.node_corner = np.zeros(0, dtype=np.int64)
        self.node_pos_at_build = np.zeros((m, 3))
        self.node_reach = np.zeros(m)  # travel allowance g_n of each node until the next build [m]
        self.node_moved = np.zeros(m)  # distance of each node from node_pos_at_build [m], kept by the step loop
        self._owners()

    def _allocate(self, c: int):
        self.tri = np.zeros(c, dtype=np.int64)
        self.dist = np.zeros(c)  # centre-to-triangle distance at the build [m] (sphere_membrane's skip test)
        self.region = np.full(c, -1, dtype=np.int64)
        self.geom = np.zeros((c, 6))
        self.shear = np.zeros((c, 3))
        self.normal = np.zeros((c, 3))
        self.active = np.zeros(c, dtype=np.uint8)
        self.react = np.zeros((c, 3, 3))
        self.count = c

    HISTORY = ("shear", "normal", "active")

    def build(self, spheres, membrane: MembraneState, skin: float, sphere_pos_at_build: np.ndarray,
              sphere_reach: np.ndarray) -> None:
        """Find the candidates around the spheres' positions at their last list build
        (``sphere_pos_at_build``, the neighbour list's), carrying the history of those that stay.

        Sphere i stays within sphere_reach[i] (h_i, NeighborList.reaches) of its position at its
        list build (or the lists are rebuilt, and these candidates with them), node n within
        node_reach[n] (g_n, node_reaches) of its position at this build; every point of a triangle
        moves no more than its farthest node. So a pair that touches before the next build is
        closer than r_i + h_i + max(g_a, g_b, g_c) now.
        """
        n, m = spheres.count, membrane.node_count
        self.builds += 1
        old_id, old_tri = self.sphere_id, self.tri
        old = {name: getattr(self, name) for name in self.HISTORY}
        if m == 0:
            self._empty(n, 0)
            self.sphere_id = np.zeros(0, dtype=np.int64)
            return
        self.node_reach = node_reaches(membrane.node_vel, skin)
        first, second = candidate_pairs(sphere_pos_at_build, spheres.radius + sphere_reach,
                                        self.node_reach[membrane.tri].max(axis=1), membrane.node_pos, membrane.tri)
        self._allocate(first.size)
        self.tri[:] = second
        self.sphere_id = spheres.ids[first].astype(np.int64)
        # the history of the candidates that stay, by (sphere id, triangle); the CSR lists
        self.start, self.node_start, self.node_slot, self.node_corner = index_candidates(
            first, second, self.sphere_id, membrane.tri, n, m, old_id, old_tri, old["shear"], old["normal"],
            old["active"], self.shear, self.normal, self.active)
        self.node_pos_at_build = membrane.node_pos.copy()
        self.node_moved = np.zeros(m)
        self.dist[:] = candidate_distances(sphere_pos_at_build, membrane.node_pos, membrane.tri, first, second)
        self._owners()

    def _owners(self):
        """The spheres with candidates, in slot order, and the force and torque the membrane puts
        on each in a step (set by the step loop)."""
        self.owners = np.flatnonzero(np.diff(self.start))
        self.load = np.zeros((self.owners.size, 6))

    def kernel_arrays(self) -> bundles.MembraneContacts:
        """The candidates and their contact history for the step loop (node_moved: bundles.Scratch)."""
        return bundles.MembraneContacts(self.node_pos_at_build, self.start, self.owners, self.tri, self.dist,
                                        self.region, self.node_start, self.node_slot, self.node_corner, self.geom,
                                        self.shear, self.normal, self.active, self.react, self.load)

    def contact_count(self) -> int:
        return int(np.count_nonzero(self.active))

    def forces_on_spheres(self) -> np.ndarray:
        """Force of the membrane on each sphere slot in the last step [N] (N, 3)."""
        per_candidate = -self.react.sum(axis=1)
        n = self.start.size - 1
        out = np.zeros((n, 3))
        np.add.at(out, np.repeat(np.arange(n), np.diff(self.start)), per_candidate)
        return out

    def sphere_forces(self, membrane: MembraneState) -> np.ndarray:
        """Force of the spheres on each node [N] (M, 3), from the last step's reactions."""
        out = np.zeros((membrane.node_count, 3))
        np.add.at(out, membrane.tri[self.tri].reshape(-1), self.react.reshape(-1, 3))
        return out
