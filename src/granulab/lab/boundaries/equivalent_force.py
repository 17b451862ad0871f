"""The equivalent-force flexible boundary: no lateral bodies; every k steps the
particles at the surface of each cell of a grid on each free lateral face share the force σ·A_cell
along the face's inward normal.

Grid: the face of the loaded axis a (x or y) is the plane of the other lateral axis b and z. It
has nz rows between the platens, each of nb cells across the sample: between the rigid y walls
of a plane-strain test, or else between the free b faces as they were at the last update, each
at the median of the outermost surfaces of its cells (not at the one grain that stands out
most: an edge cell would hold only grains of the b face). The cells' edges use the whole faces'
medians (row by row, the edges would shift with every row's own median and move grains from
cell to cell far more often); each row's width, which sets its load, is between the b faces'
medians in that row, so that a sample that bulges at some heights gets its load there. Cells are ``cell_diameters`` mean grain diameters at the start; their numbers
stay, they stretch with the sample, so that no update renumbers them all. A sphere belongs to
the cell of its centre (clamped into its row). Both faces a− and a+ use the same grid.

Load: sphere i reaches out to ρ_i = ±x_i + r_i on the face a±, its cell to R_c = max ρ. The face
carries σ × its area (Σ of the rows' width × height) in all, each row σ × its own area, shared
equally by its occupied cells (an empty cell's share goes to the others of its row), shared in
the cell by the weights w_i = max(0, ρ_i − (R_c − δ))·e_i (δ = ``depth_diameters`` mean grain
diameters): the spheres within δ of the outermost surface, more the farther out. e_i tapers from 1 to 0 as the
sphere lies from as deep to δ deeper behind face a than behind the nearer b face
(face_grid.tapered_loads): at a rounded corner the outermost sphere of an
edge cell can be a grain of the b face far inside face a, which a's load would push along the b
face. The weights are continuous in the positions, so the load does not jump when another sphere
becomes the outermost.

Volume (column estimate, Cavalieri): the x columns lie on the (y, z) plane in rows of COLUMN
cells between the platens; each row spans its spheres' outer surfaces along y, in columns of
about COLUMN cells; a column's extent is max(x + r) − min(x − r) over the spheres in it (an
empty column counts nothing), and V_x = Σ column area × extent. It is exact for a box of spheres whose outer spheres touch the box, as
a cubic lattice, and follows a sample that bulges or steps at some heights. For a random packing
it is the volume under the outermost surface of each column: each column's extent is that of its
farthest spheres, which stand out of the face's mean surface by a fraction of a grain (surface
roughness), and an edge column counts its whole area. That bias is nearly constant through a
test, so the sizes are scaled to start at the walls' box (the sizes (w0, d0) the test starts
from): εv = 1 − V/V0 is the estimate's own relative change.

    triaxial, true triaxial (four free faces): V = (V_x + V_y)/2 from the x- and the y-columns;
        w : d in the ratio of the mean extents of the occupied x- and y-columns, w·d·h = V;
    plane strain (rigid y walls): V = V_x, d = the walls' distance, w = V/(d·h).
"""

from __future__ import annotations

import math

import numpy as np

from ...config import TestSpec
from ...engine.simulation import Simulation
from .common import Lateral, mean_diameter, mean_wall_stress, park_walls, seat
from .face_grid import cell_reach, column_volume, face_cells, face_median, row_medians, tapered_loads

# the volume's columns are this many face cells wide and high: with one-grain columns the
# farthest grain of a column stands back from the walls more as the sample dilates (in the
# calibration triaxial with rigid walls they find εv = −4.6 % where the walls have −5.5 % at
# ε1 = 10 %); with two they find −5.5 %
COLUMN = 2


def configure_loads(boundary, sim: Simulation, spec: TestSpec) -> None:
    """Set what every equivalent-force boundary takes from test.equivalent_force on ``boundary``:
    ``every`` (steps between updates), ``cell`` and ``depth`` δ [m] (cell_diameters and
    depth_diameters times the mean grain diameter) and ``seating_steps``."""
    ef = spec.equivalent_force
    diameter = mean_diameter(sim)
    boundary.every = ef.every_steps
    boundary.cell = ef.cell_diameters * diameter
    boundary.depth = ef.depth_diameters * diameter
    boundary.seating_steps = ef.seating_steps


class EquivalentForceBoundary:
    """σ3 shared by the outer particles of each cell of the free lateral faces, every k steps."""

    name = "equivalent_force"
    volume0 = math.nan  # V at the start of the test [m³]: set by install and restore

    def _configure(self, sim: Simulation, spec: TestSpec) -> None:
        """The axes it loads, their stresses, the cell size, the depth δ and the update interval."""
        configure_loads(self, sim, spec)
        self.axes = (0,) if spec.type == "plane_strain" else (0, 1)
        self.stress = {0: spec.confining_stress, 1: spec.stress_y if spec.type == "true_triaxial"
                       else spec.confining_stress}

    def install(self, sim: Simulation, spec: TestSpec) -> None:
        self._configure(sim, spec)
        w = sim.walls
        box = w.extent()
        self.nz = max(1, int(round(box[2] / self.cell)))
        self.nz_columns = max(1, int(round(box[2] / (COLUMN * self.cell))))
        self.nb = {a: max(1, int(round(box[1 - a] / self.cell))) for a in self.axes}
        # the free faces start on the walls: row by row, and the whole face
        self.faces_at = {a: (np.full(self.nz, float(w.pos[w.index("xy"[a] + "-")])),
                             np.full(self.nz, float(w.pos[w.index("xy"[a] + "+")]))) for a in self.axes}
        self.faces_mid = {a: (float(lo[0]), float(hi[0])) for a, (lo, hi) in self.faces_at.items()}
        park_walls(sim, ["xy"[a] + side for a in self.axes for side in "-+"])
        self.scale = np.ones(2)
        self.scale = box[:2] / self.raw_size(sim)[:2]
        self.apply(sim)
        sim.add_updater(self.apply, every=self.every, name="equivalent-force boundary")
        seat(sim, self.seating_steps)
        self.volume0 = float(np.prod(self.extent(sim)))

    def across(self, sim: Simulation, axis: int, rows: bool) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) (nz,) [m]: where each row of the face grid of ``axis`` begins and ends along
        the other lateral axis b: the b faces' last positions, row by row (``rows``) or the whole
        faces', or the rigid y walls."""
        b = 1 - axis
        if b in self.axes:
            if rows:
                return self.faces_at[b]
            lo, hi = self.faces_mid[b]
            return np.full(self.nz, lo), np.full(self.nz, hi)
        w = sim.walls
        return (np.full(self.nz, float(w.pos[w.index("y-")])), np.full(self.nz, float(w.pos[w.index("y+")])))

    def grid(self, sim: Simulation, axis: int) -> tuple[np.ndarray, np.ndarray]:
        """The face grid of ``axis`` (module doc): (cell of each sphere, area of each cell [m²]),
        the cells' edges across the whole b faces, their areas row by row."""
        w = sim.walls
        z0, z1 = float(w.pos[w.index("z-")]), float(w.pos[w.index("z+")])
        nb = self.nb[axis]
        cell = face_cells(sim.spheres.pos, 1 - axis, *self.across(sim, axis, False), nb, z0, z1)
        lo, hi = self.across(sim, axis, True)
        return cell, np.tile((hi - lo) / nb * ((z1 - z0) / self.nz), nb)

    def apply(self, sim: Simulation) -> None:
        """Set every sphere's external force to its share of the faces' loads, then the faces'
        positions for the next update's grids (module doc)."""
        s = sim.spheres
        s.external[:] = 0.0
        faces_at, faces_mid = {}, {}
        walls = (np.full(self.nz, -math.inf), np.full(self.nz, math.inf))
        for axis in self.axes:
            cell, area = self.grid(sim, axis)
            minus, plus = cell_reach(s.pos, s.radius, cell, axis, area.size)
            nominal = self.stress[axis] * area
            lo, hi = (np.full(self.nz, x) for x in self.faces_mid[axis])
            b_lo, b_hi = (np.full(self.nz, x) for x in self.faces_mid[1 - axis]) if 1 - axis in self.axes else walls
            tapered_loads(s.pos, s.radius, cell, axis, -1.0, minus, self.depth, nominal, -lo, b_lo, b_hi, s.external)
            tapered_loads(s.pos, s.radius, cell, axis, 1.0, plus, self.depth, nominal, hi, b_lo, b_hi, s.external)
            # a row with no occupied cell keeps its last position
            old_lo, old_hi = self.faces_at[axis]
            new_lo, new_hi = -row_medians(minus, self.nz), row_medians(plus, self.nz)
            faces_at[axis] = (np.where(np.isnan(new_lo), old_lo, new_lo), np.where(np.isnan(new_hi), old_hi, new_hi))
            faces_mid[axis] = (-face_median(minus), face_median(plus))
        self.faces_at, self.faces_mid = faces_at, faces_mid

    def columns(self, sim: Simulation, axis: int) -> tuple[float, float]:
        """(V_axis [m³], mean extent of the occupied columns [m]) of the columns along ``axis``
        (module doc)."""
        s, w = sim.spheres, sim.walls
        volume, total, occupied = column_volume(s.pos, s.radius, axis, float(w.pos[w.index("z-")]),
                                                float(w.pos[w.index("z+")]), self.nz_columns, COLUMN * self.cell)
        return volume, total / max(occupied, 1)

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

    def start_size(self, sim: Simulation, box: np.ndarray) -> np.ndarray:
        return box  # (extent is scaled to start there)

    def extent(self, sim: Simulation) -> np.ndarray:
        """(w, d, h) [m]: the column estimate scaled to start at the walls' box (module doc)."""
        size = self.raw_size(sim)
        size[:2] *= self.scale
        return size

    def servo_targets(self, sim: Simulation, spec: TestSpec) -> dict[int, float]:
        return {}  # no lateral walls but the fixed y walls of a plane-strain test

    def lateral(self, sim: Simulation) -> Lateral:
        size = self.extent(sim)
        stress_y = self.stress[1] if len(self.axes) == 2 else mean_wall_stress(sim, size, "y")
        return Lateral(size=size, volume=float(np.prod(size)), stress_x=self.stress[0], stress_y=stress_y)

    def escaped(self, sim: Simulation) -> int:
        return 0  # no boundary bodies to leave: a particle that flies off shows in the stability check

    def state(self) -> dict:
        # the lengths as well: the mean diameter summed in another sphere order may differ in its last bit
        return dict(volume0=self.volume0, scale=self.scale.tolist(), cell=self.cell, depth=self.depth,
                    nz=self.nz, nz_columns=self.nz_columns, nb=[self.nb[a] for a in self.axes],
                    faces_at=[[self.faces_at[a][0].tolist(), self.faces_at[a][1].tolist()] for a in self.axes],
                    faces_mid=[list(self.faces_mid[a]) for a in self.axes])

    def restore(self, sim: Simulation, spec: TestSpec, state: dict) -> None:
        self._configure(sim, spec)
        self.volume0 = float(state["volume0"])
        self.cell, self.depth = float(state["cell"]), float(state["depth"])
        self.scale = np.array(state["scale"], dtype=np.float64)
        self.nz, self.nz_columns = int(state["nz"]), int(state["nz_columns"])
        self.nb = {a: int(state["nb"][a]) for a in self.axes}
        self.faces_at = {a: (np.array(state["faces_at"][a][0], dtype=np.float64),
                             np.array(state["faces_at"][a][1], dtype=np.float64)) for a in self.axes}
        self.faces_mid = {a: tuple(float(x) for x in state["faces_mid"][a]) for a in self.axes}
        sim.add_updater(self.apply, every=self.every, name="equivalent-force boundary")
