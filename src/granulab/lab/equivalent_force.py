"""The equivalent-force flexible boundary (SPEC section 3): no lateral bodies; every k steps the
particles at the surface of each cell of a grid on each free lateral face share the force σ·A_cell
along the face's inward normal.

Grid: the face of the loaded axis a (x or y) is the plane of the other lateral axis b and z,
between the platens and across the sample, cut into cells of ``cell_diameters`` mean grain
diameters at the start of the test (their number stays, they stretch with the sample); a sphere
belongs to the cell of its centre (clamped into the grid along b). Both faces a− and a+ use the
same grid. Across the sample means between the faces of b: the rigid y walls of a plane-strain
test, or else the positions of the free b faces at the last update, each the median of its
cells' outermost surfaces. Not the spheres' outermost surfaces: a grain that stands out of a b
face would make an edge row of cells that holds only grains of that face.

Load: sphere i reaches out to ρ_i = ±x_i + r_i on the face a±, its cell to R_c = max ρ. The face
carries σ·(span × height) in all, an equal share for each occupied cell, shared in the cell by
the weights w_i = max(0, ρ_i − (R_c − δ))·e_i (δ = ``depth_diameters`` mean grain diameters):
the spheres within δ of the outermost surface, more the farther out. e_i tapers from 1 to 0 as
the sphere lies from as deep to δ deeper behind face a than behind the nearer b face
(engine.kernels.equivalent_force.tapered_loads): at a rounded corner the outermost sphere of an
edge cell can be a grain of the b face far inside face a, which a's load would push along the b
face. The weights are continuous in the positions, so the load does not jump when another sphere
becomes the outermost.

Volume (column estimate): each cell of the x-face grid is a column along x of area A_col; its
extent is max(x + r) − min(x − r) over the spheres in it, and V_x = Σ A_col·extent (an empty
column counts nothing). It is exact for a box of spheres whose columns are all occupied and
whose outer spheres touch the box, as a cubic lattice. For a random packing it is the volume
under the outermost surface of each column: each column's extent is that of its farthest
spheres, which stand out of the face's mean surface by a fraction of a grain (surface
roughness), and the grains that stand out of the b faces are counted in the edge columns. That
bias is nearly constant through a test, so the sizes are scaled to start at the walls' box (the
sizes (w0, d0) the test starts from): εv = 1 − V/V0 is the estimate's own relative change.

    triaxial, true triaxial (four free faces): V = (V_x + V_y)/2 from the x- and the y-columns;
        w : d in the ratio of the mean extents of the occupied x- and y-columns, w·d·h = V;
    plane strain (rigid y walls): V = V_x, d = the walls' distance, w = V/(d·h).
"""

from __future__ import annotations

import math

import numpy as np

from ..config import TestSpec
from ..engine.kernels.equivalent_force import cell_reach, column_extents, face_cells, median_reach, tapered_loads
from ..engine.simulation import Simulation
from .boundaries import MembraneBoundary, RigidBoundary, mean_diameter, park_walls
from .compaction import wall_stresses


class EquivalentForceBoundary(RigidBoundary):
    """σ3 shared by the outer particles of each cell of the free lateral faces, every k steps."""

    name = "equivalent_force"

    servo_faces = ()  # the y walls of a plane-strain test stay fixed

    def _configure(self, sim: Simulation, spec: TestSpec) -> None:
        """The axes it loads, their stresses, the cell size, the depth δ and the update interval."""
        ef = spec.equivalent_force
        diameter = mean_diameter(sim)
        self.every = ef.every_steps
        self.cell = ef.cell_diameters * diameter
        self.depth = ef.depth_diameters * diameter
        self.seating_steps = ef.seating_steps
        self.axes = (0,) if spec.type == "plane_strain" else (0, 1)
        self.stress = {0: spec.confining_stress, 1: spec.stress_y if spec.type == "true_triaxial"
                       else spec.confining_stress}

    def install(self, sim: Simulation, spec: TestSpec) -> None:
        self._configure(sim, spec)
        w = sim.walls
        box = w.extent()
        # the free faces start on the walls
        self.faces_at = {a: (float(w.pos[w.index("xy"[a] + "-")]), float(w.pos[w.index("xy"[a] + "+")]))
                         for a in self.axes}
        self.shape = {}
        for axis in self.axes:
            lo, hi, z0, z1 = self.bounds(sim, axis)
            self.shape[axis] = (max(1, int(round((hi - lo) / self.cell))), max(1, int(round((z1 - z0) / self.cell))))
        park_walls(sim, ["xy"[a] + side for a in self.axes for side in "-+"])
        self.scale = np.ones(2)
        self.scale = box[:2] / self.raw_size(sim)[:2]
        self.apply(sim)
        sim.add_updater(self.apply, every=self.every, name="equivalent-force boundary")
        MembraneBoundary.seat(sim, self.seating_steps)
        self.volume0 = float(np.prod(self.extent(sim)))

    def bounds(self, sim: Simulation, axis: int) -> tuple[float, float, float, float]:
        """(lo, hi, z0, z1) [m]: the face grid of ``axis`` spans [lo, hi] along the other lateral
        axis b (the b faces' last positions, or the rigid y walls) and the platens' [z0, z1]."""
        w = sim.walls
        b = 1 - axis
        if b in self.axes:
            lo, hi = self.faces_at[b]
        else:
            lo, hi = float(w.pos[w.index("y-")]), float(w.pos[w.index("y+")])
        return lo, hi, float(w.pos[w.index("z-")]), float(w.pos[w.index("z+")])

    def grid(self, sim: Simulation, axis: int) -> tuple:
        """The face grid of ``axis`` (module doc): (cell of each sphere, cells along b, along z,
        cell area [m²], face area [m²]). Its cells keep their number from the start of the test
        and stretch with the sample, so that no update renumbers them all."""
        lo, hi, z0, z1 = self.bounds(sim, axis)
        nb, nz = self.shape[axis]
        cell = face_cells(sim.spheres.pos, 1 - axis, lo, hi, nb, z0, z1, nz)
        area = (hi - lo) * (z1 - z0)
        return cell, nb, nz, area / (nb * nz), area

    def apply(self, sim: Simulation) -> None:
        """Set every sphere's external force to its share of the faces' loads, then the faces'
        positions for the next update's grids (module doc)."""
        s = sim.spheres
        s.external[:] = 0.0
        faces_at = {}
        for axis in self.axes:
            cell, nb, nz, _, area = self.grid(sim, axis)
            minus, plus = cell_reach(s.pos, s.radius, cell, axis, nb * nz)
            total = self.stress[axis] * area
            lo, hi = self.faces_at[axis]
            b_lo, b_hi = self.faces_at.get(1 - axis, (-math.inf, math.inf))
            tapered_loads(s.pos, s.radius, cell, axis, -1.0, minus, self.depth, total, -lo, b_lo, b_hi, s.external)
            tapered_loads(s.pos, s.radius, cell, axis, 1.0, plus, self.depth, total, hi, b_lo, b_hi, s.external)
            faces_at[axis] = (-median_reach(minus), median_reach(plus))
        self.faces_at = faces_at

    def columns(self, sim: Simulation, axis: int) -> tuple[float, float]:
        """(V_axis [m³], mean extent of the occupied columns [m]) of the columns along ``axis``."""
        s = sim.spheres
        cell, nb, nz, cell_area, _ = self.grid(sim, axis)
        minus, plus = cell_reach(s.pos, s.radius, cell, axis, nb * nz)
        total, occupied = column_extents(minus, plus)
        return cell_area * total, total / max(occupied, 1)

    def raw_size(self, sim: Simulation) -> np.ndarray:
        """(w, d, h) [m] of the column estimate before its scaling to the starting box."""
        w = sim.walls
        h = float(w.pos[w.index("z+")] - w.pos[w.index("z-")])
        vx, wx = self.columns(sim, 0)
        if len(self.axes) == 1:
            d = float(w.pos[w.index("y+")] - w.pos[w.index("y-")])
            return np.array([vx / (d * h), d, h])
        vy, dy = self.columns(sim, 1)
        k = math.sqrt(0.5 * (vx + vy) / (h * wx * dy))
        return np.array([k * wx, k * dy, h])

    def extent(self, sim: Simulation) -> np.ndarray:
        """(w, d, h) [m]: the column estimate scaled to start at the walls' box (module doc)."""
        size = self.raw_size(sim)
        size[:2] *= self.scale
        return size

    def lateral(self, sim: Simulation) -> dict:
        size = self.extent(sim)
        w = sim.walls
        if len(self.axes) == 2:
            stress_y = self.stress[1]
        else:
            s = wall_stresses(sim, size)
            stress_y = 0.5 * (s[w.index("y-")] + s[w.index("y+")])
        return dict(size=size, volume=float(np.prod(size)), stress_x=self.stress[0], stress_y=stress_y)

    def state(self) -> dict:
        # the lengths as well: the mean diameter summed in another sphere order may differ in its last bit
        return dict(volume0=self.volume0, scale=self.scale.tolist(), cell=self.cell, depth=self.depth,
                    faces_at=[list(self.faces_at[a]) for a in self.axes],
                    shape=[list(self.shape[a]) for a in self.axes])

    def restore(self, sim: Simulation, spec: TestSpec, state: dict) -> None:
        self._configure(sim, spec)
        self.volume0 = float(state["volume0"])
        self.cell, self.depth = float(state["cell"]), float(state["depth"])
        self.scale = np.array(state["scale"], dtype=np.float64)
        self.faces_at = {a: tuple(state["faces_at"][a]) for a in self.axes}
        self.shape = {a: tuple(int(n) for n in state["shape"][a]) for a in self.axes}
        sim.add_updater(self.apply, every=self.every, name="equivalent-force boundary")
