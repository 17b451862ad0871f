"""The equivalent-force boundary on a cylindrical sample: no lateral bodies; every k steps the
particles at the surface of each cell of a grid on the cylinder's surface share the force
σ3·A_cell along the inward radius.

Grid: nz rows between the platens, each of nθ cells round the axis (the sample's axis through
the centre of the cylinder it was prepared in), ``cell_diameters`` mean grain diameters high and
wide at the start (their numbers stay; they stretch with the sample). A sphere belongs to the
cell of its centre's height and angle θ = atan2(y − yc, x − xc).

Load: sphere i reaches out to ρ_i = |ρ_i| + r_i from the axis (ρ_i its centre's offset from the
axis across it), its cell to R_c = max ρ. Row k's radius R_k is the median of its occupied cells'
R_c, and it carries σ3 × its area 2π·R_k·h_k, an equal share for each occupied cell (a bulging
row gets more load), shared in the cell by the weights w_i = max(0, ρ_i − (R_c − δ)), the spheres
within δ = ``depth_diameters`` mean grain diameters of the outermost surface, more the farther
out; each pushes along its own inward radius −ρ_i/|ρ_i|. The weights are continuous in the
positions, so the load does not jump when another sphere becomes the outermost.

Volume (Cavalieri, by sectors): V = Σ over the cells of ½·R_c²·Δθ·Δz (an empty cell counts
nothing): exact for a cylinder of spheres whose outer spheres touch it; for a random packing, the
volume under the cells' outermost surfaces. The sizes (the side √(V/h) of the square of the same
cross-section, twice, and h: the convention of a cylindrical sample's sizes) are scaled to start
at the cylinder's: εv = 1 − V/V0 is the estimate's own relative change, and εx = εy the radial
strain.
"""

from __future__ import annotations

import math

import numpy as np

from ...config import TestSpec
from ...engine.simulation import Simulation
from .common import Lateral, park_walls, seat
from .equivalent_force import configure_loads


class CylinderEquivalentForceBoundary:
    """σ3 shared by the outer particles of each cell of a grid on a cylindrical sample's surface."""

    name = "equivalent_force"
    volume0 = math.nan  # V at the start of the test [m³]: set by install and restore

    def _configure(self, sim: Simulation, spec: TestSpec) -> None:
        configure_loads(self, sim, spec)
        self.stress = spec.confining_stress

    def install(self, sim: Simulation, spec: TestSpec) -> None:
        self._configure(sim, spec)
        w = sim.walls
        c = w.cylinder
        self.axis_xy = w.centre[c, :2].copy()
        radius, height = float(w.pos[c]), float(w.pos[w.index("z+")] - w.pos[w.index("z-")])
        self.nz = max(1, int(round(height / self.cell)))
        self.ntheta = max(3, int(round(2 * math.pi * radius / self.cell)))
        size0 = w.extent()
        park_walls(sim, ("r",))
        self.scale = 1.0
        self.scale = float(size0[0] / self.raw_size(sim)[0])
        self.apply(sim)
        sim.add_updater(self.apply, every=self.every, name="equivalent-force boundary")
        seat(sim, self.seating_steps)
        self.volume0 = float(np.prod(self.extent(sim)))

    def cells(self, sim: Simulation) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """(cell of each sphere, its reach ρ_i [m], its outward unit radius (N, 2), the cells' R_c
        [m] (nz·nθ; 0 where empty), the rows' height [m])."""
        s, w = sim.spheres, sim.walls
        z0, z1 = float(w.pos[w.index("z-")]), float(w.pos[w.index("z+")])
        offset = s.pos[:, :2] - self.axis_xy
        rho = np.hypot(offset[:, 0], offset[:, 1])
        outward = offset / np.where(rho > 0, rho, 1.0)[:, None]
        theta = np.arctan2(offset[:, 1], offset[:, 0])
        column = np.minimum(((theta + math.pi) / (2 * math.pi) * self.ntheta).astype(np.int64), self.ntheta - 1)
        row = np.clip(((s.pos[:, 2] - z0) / (z1 - z0) * self.nz).astype(np.int64), 0, self.nz - 1)
        cell = row * self.ntheta + column
        reach = rho + s.radius
        outer = np.zeros(self.nz * self.ntheta)
        np.maximum.at(outer, cell, reach)
        return cell, reach, outward, outer, (z1 - z0) / self.nz

    def apply(self, sim: Simulation) -> None:
        """Set every sphere's external force to its share of the load (module doc)."""
        s = sim.spheres
        cell, reach, outward, outer, dz = self.cells(sim)
        grid = outer.reshape(self.nz, self.ntheta)
        occupied = grid > 0
        counts = occupied.sum(axis=1)
        row_radius = np.array([np.median(r[o]) if o.any() else 0.0 for r, o in zip(grid, occupied)])
        share = np.where(counts > 0, self.stress * 2 * math.pi * row_radius * dz / np.maximum(counts, 1), 0.0)
        weight = np.maximum(reach - (outer[cell] - self.depth), 0.0)
        total = np.bincount(cell, weights=weight, minlength=outer.size)
        load = share[cell // self.ntheta] * weight / np.where(total[cell] > 0, total[cell], 1.0)
        s.external[:] = 0.0
        s.external[:, :2] = -load[:, None] * outward

    def raw_size(self, sim: Simulation) -> np.ndarray:
        """(√(V/h), √(V/h), h) [m] of the sector estimate V (module doc), before its scaling."""
        _, _, _, outer, dz = self.cells(sim)
        h = dz * self.nz
        volume = float(np.sum(0.5 * outer ** 2 * (2 * math.pi / self.ntheta) * dz))
        side = math.sqrt(volume / h)
        return np.array([side, side, h])

    def start_size(self, sim: Simulation, box: np.ndarray) -> np.ndarray:
        return box  # (extent is scaled to start there)

    def extent(self, sim: Simulation) -> np.ndarray:
        size = self.raw_size(sim)
        size[:2] *= self.scale
        return size

    def servo_targets(self, sim: Simulation, spec: TestSpec) -> dict[int, float]:
        return {}

    def lateral(self, sim: Simulation) -> Lateral:
        size = self.extent(sim)
        return Lateral(size=size, volume=float(np.prod(size)), stress_x=self.stress, stress_y=self.stress)

    def escaped(self, sim: Simulation) -> int:
        return 0  # no boundary bodies to leave

    def state(self) -> dict:
        return dict(volume0=self.volume0, scale=self.scale, cell=self.cell, depth=self.depth, nz=self.nz,
                    ntheta=self.ntheta, axis_xy=self.axis_xy.tolist())

    def restore(self, sim: Simulation, spec: TestSpec, state: dict) -> None:
        self._configure(sim, spec)
        self.volume0, self.scale = float(state["volume0"]), float(state["scale"])
        self.cell, self.depth = float(state["cell"]), float(state["depth"])
        self.nz, self.ntheta = int(state["nz"]), int(state["ntheta"])
        self.axis_xy = np.array(state["axis_xy"], dtype=np.float64)
        sim.add_updater(self.apply, every=self.every, name="equivalent-force boundary")
