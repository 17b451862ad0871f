"""Verlet half list with skin over a counting-sort cell list, and the contact history it carries.

Rebuild rule: when any sphere has moved farther than its travel allowance h_i since the last
build, or a wall more than skin/2, less the largest growth of a radius since then (growing
spheres close gaps as moving ones do). h_i is skin/2 for most spheres and larger for the few fast
ones (NeighborList.reaches): one rattler flying through a surface void would otherwise end every
list after a few dozen steps.
At each rebuild the spheres are reordered into cell order (``SphereState.permute``), the pair list
is rebuilt, and every active contact's shear force and normal move to the new pair slots. The
(sphere, wall) candidates are rebuilt with them, and their contacts' history is kept per
candidate (a few per cent of the spheres touch a wall), not per sphere and wall.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SimulationError
from .kernels import bundles
from .kernels.cells import (bounds, build_half_list, carry_history, carry_wall_history, cell_sort, transpose_list,
                           wall_candidates)
from .state import SphereState, WallState, first_non_finite

# A grid of more cells than this many per sphere means the spheres are spread out (a sample
# that exploded); the cells are then made larger so that memory stays bounded.
MAX_CELLS_PER_SPHERE = 8
COLUMN_COST = 4.0        # a scanned column costs about as much as this many distance checks
FINER_CELLS_GAIN = 0.5   # finer cells only where they halve the work of a build at least

# Travel allowances (NeighborList.reaches): the list is meant to last as long as the spheres at
# this quantile of speed take to move skin/2; a sphere gets REACH_SAFETY times what its speed
# needs for that, at most MAX_REACH half skins.
REACH_QUANTILE = 0.99
REACH_SAFETY = 2.0
MAX_REACH = 8.0


def travel_allowances(vel: np.ndarray, base: float, cap) -> np.ndarray:
    """clip(REACH_SAFETY · |v| · T, base, cap) for each body of velocity v [m/s], T = base / v_q
    the time the bodies at the REACH_QUANTILE of speed v_q take to move ``base`` [m]; ``base``
    for all when they are at rest (or a speed is NaN: the build reports it)."""
    speed = np.sqrt(np.sum(vel ** 2, axis=1))
    v_q = float(np.quantile(speed, REACH_QUANTILE)) if speed.size else 0.0
    if not (math.isfinite(v_q) and v_q > 0.0):
        return np.full(speed.size, base)
    return np.clip(REACH_SAFETY * speed * (base / v_q), base, cap)


class PairList:
    """Candidate sphere pairs (i < j) in CSR form, with per-pair contact history and force buffer."""

    def __init__(self, n: int, row_start: np.ndarray, neighbor: np.ndarray):
        self.row_start = row_start
        self.neighbor = neighbor
        self.first = np.repeat(np.arange(n, dtype=np.uint32), np.diff(row_start))  # first sphere of each pair
        self.col_start, self.col_slot, self.col_owner = transpose_list(n, row_start, neighbor)
        p = neighbor.shape[0]
        # contact history; shear, normal and stiffness are read only where active (zeros elsewhere
        # until a contact opens there, so that a saved state depends on the run alone)
        self.shear = np.zeros((p, 3))      # shear force [N]
        self.normal = np.zeros((p, 3))     # last contact normal, for the rotation of the shear force
        self.active = np.zeros(p, dtype=np.uint8)
        self.stiffness = np.zeros((p, 2))  # (kn, ks) [N/m], set when the contact forms
        self.force = np.zeros((p, 3))      # force F on the first sphere, last step [N]; 0 out of contact
        # what the second sphere of each pair gets (F, which it subtracts, and its torque), in
        # transposed-list order
        self.col_force = np.zeros((p, 3))
        self.col_torque = np.zeros((p, 3))
        self.overlap = np.zeros(p)         # overlap un, last step [m]; 0 out of contact
        self.moment = np.zeros((p, 3))     # rolling moment [N·m] (0 without rolling resistance)
        self.twist = np.zeros((p, 3))      # twisting moment [N·m] (likewise)
        self.touching = np.empty(p, dtype=np.uint32)  # scratch of the pair kernel

    @property
    def size(self) -> int:
        return self.neighbor.shape[0]

    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.row_start, self.neighbor, self.first, self.col_start, self.col_slot, self.col_owner, self.shear,
                                      self.normal, self.active, self.stiffness, self.force, self.overlap, self.col_force, self.col_torque,
                                      self.moment, self.twist, self.touching))

    def kernel_arrays(self) -> bundles.Pairs:
        """The pairs' arrays for the step loop (the scratch ``touching`` goes into bundles.Scratch)."""
        return bundles.Pairs(self.row_start, self.neighbor, self.first, self.col_start, self.col_slot, self.col_owner,
                             self.stiffness, self.shear, self.normal, self.active, self.force, self.overlap,
                             self.col_force, self.col_torque, self.moment, self.twist)

    def first_of_pair(self) -> np.ndarray:
        """Slot of the first sphere of every pair."""
        return self.first.astype(np.int64)


class NeighborList:
    """Builds and rebuilds the pair list of a SphereState; owns the rebuild rule."""

    def __init__(self, skin: float, reorder: bool = True):
        if not skin > 0:
            raise SimulationError(f"neighbour-list skin must be > 0 m, got {skin!r}")
        self.skin = float(skin)
        self.reorder = reorder
        self.pairs: PairList | None = None
        self.pos_at_build: np.ndarray | None = None
        self.radius_at_build: np.ndarray | None = None
        self.reach: np.ndarray | None = None  # travel allowance h_i of each sphere slot [m]
        self.adaptive = True  # False: h_i = skin/2 for every sphere (as lists were built before)
        self.coarse_cells = True  # the last grid's cells were the largest cut-off's (see _grid)
        self.builds = 0
        self.wall_start: np.ndarray | None = None
        self.wall_list: np.ndarray | None = None
        self.wall_owner: np.ndarray | None = None
        self.wall_pos_at_build: np.ndarray | None = None
        # the history of the (sphere, wall) candidates, one row per candidate: shear force [N],
        # active flag, the force of the sphere on the wall in the last step [N] and the contact's
        # normal then (which turns on a cylinder)
        self.wall_shear = np.zeros((0, 3))
        self.wall_active = np.zeros(0, dtype=np.uint8)
        self.wall_force = np.zeros((0, 3))
        self.wall_normal = np.zeros((0, 3))

    def _grid(self, spheres: SphereState):
        """(lo, cell size, dims) of the cell grid: cells as large as the largest pair's cut-off,
        2·r_max + skin, each sphere scanning the 27 cells around its own; or, where the sizes are
        so unequal that those cells would hold many small spheres, cells 2, 4 or 8 times smaller,
        each sphere scanning as many layers of them as its cut-off with the largest needs
        (_scan_cost picks the cheaper: a ratio of 10 between the largest and smallest radii
        makes the 27-cell scan visit hundreds of spheres)."""
        lo, hi = bounds(spheres.pos)
        coarse = 2.0 * float(spheres.radius.max()) + self.skin
        cell = coarse
        if spheres.count:
            costs = [self._scan_cost(spheres, lo, hi, coarse / 2 ** k) for k in range(4)]
            best = int(np.argmin(costs))
            if costs[best] < FINER_CELLS_GAIN * costs[0]:
                cell = coarse / 2 ** best
        extent = np.maximum(hi - lo, cell)
        while np.prod(np.floor(extent / cell) + 1) > MAX_CELLS_PER_SPHERE * spheres.count + 27:
            cell *= 2.0
        dims = (np.floor(extent / cell).astype(np.int64) + 1)
        self.coarse_cells = cell >= coarse
        return lo, cell, dims

    def _scan_cost(self, spheres: SphereState, lo, hi, cell: float) -> float:
        """Work of a list build on cells of size ``cell`` [m], in distance checks: each sphere
        scans (2L + 1)² columns of 2L + 1 cells, L = ceil((e_i + e_max)/cell) with e = r + skin/2,
        and checks the spheres in them (COLUMN_COST checks per column, the number density
        times the cells' volume)."""
        e = spheres.radius + 0.5 * self.skin
        layers = np.maximum(np.ceil((e + e.max()) / cell), 1.0)
        density = spheres.count / float(np.prod(np.maximum(hi - lo, cell)))
        width = 2 * layers + 1
        return float(np.sum(COLUMN_COST * width ** 2 + density * (width * cell) ** 3))

    def build(self, spheres: SphereState, walls: WallState) -> np.ndarray:
        """(Re)build the lists; reorders ``spheres`` in place, and moves the contact history of the
        sphere pairs and of the (sphere, wall) candidates to the new lists.

        Returns the permutation applied (new slot k held old slot order[k]).
        """
        bad = first_non_finite(spheres, ("pos", "vel"))
        if bad is not None:
            what = {"pos": "position", "vel": "velocity"}[bad[0]]
            raise SimulationError(f"sphere {spheres.ids[bad[1]]} has a non-finite {what}: the run is unstable "
                                  "(reduce the time step, or check the input)")
        lo, cell, dims = self._grid(spheres)
        old = self.pairs
        if self.reorder:
            order, cell_start = cell_sort(spheres.pos, lo, cell, dims)
            spheres.permute(order)
            self.reach = self.reaches(spheres, cell)
            row_start, neighbor = build_half_list(spheres.pos, spheres.radius + self.reach, spheres.clump, lo, cell,
                                                  dims, cell_start)
        else:
            order = np.arange(spheres.count)
            self.reach = self.reaches(spheres, cell)
            row_start, neighbor = self._build_unordered(spheres, lo, cell, dims)
        new = PairList(spheres.count, row_start, neighbor)
        new_slot = np.empty_like(order)
        new_slot[order] = np.arange(order.shape[0])
        if old is not None:
            carry_history(new_slot, old.kernel_arrays(), new.kernel_arrays())
        self.pairs = new
        self.pos_at_build = spheres.pos.copy()
        self.radius_at_build = spheres.radius.copy()
        self._build_wall_candidates(spheres, walls, new_slot)
        self.builds += 1
        return order

    def reaches(self, spheres: SphereState, cell: float) -> np.ndarray:
        """Travel allowance h_i [m] of each sphere until the next build:
        h_i = clip(REACH_SAFETY · |v_i| · T, skin/2, min(MAX_REACH · skin/2, cell/2 − r_i)),
        T = (skin/2) / v_q the time the spheres at the REACH_QUANTILE of speed v_q take to move
        skin/2. Most spheres keep skin/2; a fast one (a rattler, a grain kicked at a free surface)
        gets room for T too, so that it alone does not end the list early. On the coarse cells, the
        bound cell/2 − r_i keeps every pair's cut-off r_i + h_i + r_j + h_j within one cell (the
        27-cell scan); finer cells take more layers instead."""
        half = 0.5 * self.skin
        if not self.adaptive:
            return np.full(spheres.count, half)
        if self.coarse_cells:
            cap = np.maximum(np.minimum(MAX_REACH * half, 0.5 * cell - spheres.radius), half)
        else:  # finer cells: the scan takes as many layers as the cut-offs need
            cap = np.full(spheres.count, MAX_REACH * half)
        return travel_allowances(spheres.vel, half, cap)

    def _build_wall_candidates(self, spheres: SphereState, walls: WallState, new_slot: np.ndarray) -> None:
        """CSR list of the walls each sphere may touch before the next build (surface gap < h_i + skin/2),
        with the history of the old candidates' contacts moved to it (new_slot: old sphere slot → new)."""
        start, wall_list = wall_candidates(spheres.pos, spheres.radius + self.reach, walls.kind, walls.axis,
                                           walls.side, walls.pos, walls.centre, 0.5 * self.skin)
        old = (self.wall_owner, self.wall_list, self.wall_shear, self.wall_active, self.wall_force, self.wall_normal)
        self.wall_start, self.wall_list = start, wall_list
        self.wall_owner = np.repeat(np.arange(spheres.count), np.diff(start))
        self.clear_wall_history()
        if old[1] is not None:
            carry_wall_history(new_slot, *old, start, wall_list, self.wall_shear, self.wall_active, self.wall_force,
                               self.wall_normal)
        self.wall_pos_at_build = walls.pos.copy()

    def per_sphere_and_wall(self, values: np.ndarray, n: int, w: int) -> np.ndarray:
        """A per-candidate array (wall_shear, wall_active, wall_force, wall_normal) laid out per (sphere
        slot, wall): shape (n, w, ...), zero where no candidate is."""
        out = np.zeros((n, w) + values.shape[1:], dtype=values.dtype)
        if self.wall_list is not None:
            out[self.wall_owner, self.wall_list] = values
        return out

    def wall_history_dense(self, n: int, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The wall contacts' history per (sphere slot, wall): shear (n, w, 3), active (n, w),
        force (n, w, 3) and normal (n, w, 3), zero where no candidate is (the layout of sample files)."""
        return tuple(self.per_sphere_and_wall(a, n, w) for a in (self.wall_shear, self.wall_active, self.wall_force,
                                                                 self.wall_normal))

    def clear_wall_history(self) -> None:
        """No (sphere, wall) candidate in contact (history arrays of the candidates' size, zero)."""
        m = self.wall_list.shape[0]
        self.wall_shear, self.wall_active, self.wall_force = np.zeros((m, 3)), np.zeros(m, dtype=np.uint8), \
            np.zeros((m, 3))
        self.wall_normal = np.zeros((m, 3))

    def set_wall_history_dense(self, shear: np.ndarray, active: np.ndarray, force: np.ndarray,
                               normal: np.ndarray) -> None:
        """Put a per-(sphere slot, wall) history (wall_history_dense's layout) on the candidates; what
        lies outside them is not a contact the next steps could see."""
        owner, wall = self.wall_owner, self.wall_list
        self.wall_shear = np.ascontiguousarray(shear[owner, wall], dtype=float)
        self.wall_active = np.ascontiguousarray(active[owner, wall], dtype=np.uint8)
        self.wall_force = np.ascontiguousarray(force[owner, wall], dtype=float)
        self.wall_normal = np.ascontiguousarray(normal[owner, wall], dtype=float)

    def travel_limits(self, spheres: SphereState) -> tuple[np.ndarray, float]:
        """How far [m] each sphere (h_i) and each wall (skin/2) may move from its place at the last
        build before the lists must be rebuilt, less the largest radius growth since then (growing
        spheres close gaps too): (per sphere slot (N,), walls). The walls' limit is the smallest;
        it is ≤ 0 when growth alone has used up the skin."""
        growth = max(float(np.max(spheres.radius - self.radius_at_build)), 0.0)
        return self.reach - growth, 0.5 * self.skin - growth

    def wall_arrays(self, walls: WallState) -> bundles.Walls:
        """The walls, their (sphere, wall) candidates of the last build and the contacts' history
        (shear, active, force and normal per candidate) for the step loop."""
        return bundles.Walls(walls.kind, walls.axis, walls.side, walls.material, walls.centre, self.wall_start,
                             self.wall_list, self.wall_owner, walls.pos, walls.vel, walls.force, walls.normal_force,
                             walls.contacts, self.wall_shear, self.wall_active, self.wall_force, self.wall_normal)

    def travel(self, limits: tuple[np.ndarray, float], node_reach: np.ndarray) -> bundles.Travel:
        """The squared travel allowances (travel_limits; node_reach: the membrane nodes' [m]) for the step loop."""
        sphere_limit, wall_limit = limits
        return bundles.Travel(self.pos_at_build, np.square(np.maximum(sphere_limit, 0.0)), self.wall_pos_at_build,
                              max(wall_limit, 0.0) ** 2, node_reach ** 2)

    def moved_beyond(self, spheres: SphereState, walls: WallState, limits: tuple[np.ndarray, float]) -> bool:
        """True if a sphere or a wall is farther than its limit (travel_limits) from its place at the last build."""
        sphere_limit, wall_limit = limits
        if wall_limit <= 0.0:
            return True
        if np.any((walls.pos - self.wall_pos_at_build) ** 2 > wall_limit * wall_limit):
            return True
        return bool(np.any(np.sum((spheres.pos - self.pos_at_build) ** 2, axis=1) > sphere_limit * sphere_limit))

    def _build_unordered(self, spheres: SphereState, lo, cell, dims):
        """The half list in the current slot order (used when reordering is switched off)."""
        order, cell_start = cell_sort(spheres.pos, lo, cell, dims)
        reach_radius = spheres.radius + self.reach
        rows, nbrs = build_half_list(spheres.pos[order], reach_radius[order], spheres.clump[order], lo, cell, dims,
                                     cell_start)
        # map the list of the sorted copy back to original slots, keeping i < j and sorted rows
        first = order[np.repeat(np.arange(order.shape[0]), np.diff(rows))]
        second = order[nbrs]
        i = np.minimum(first, second)
        j = np.maximum(first, second)
        key = np.lexsort((j, i))
        i, j = i[key], j[key]
        row_start = np.zeros(spheres.count + 1, dtype=np.int64)
        np.add.at(row_start, i + 1, 1)
        return np.cumsum(row_start), j.astype(np.uint32)
