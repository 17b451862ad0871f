"""The equivalent-force flexible boundary (SPEC section 3): no lateral bodies; every k steps the
outermost particle of each cell of a grid on each free lateral face gets the force σ·A_cell along
the face's inward normal."""

from __future__ import annotations

import numpy as np

from ..config import TestSpec
from ..engine.simulation import Simulation
from .boundaries import RigidBoundary, mean_diameter, park_walls
from .compaction import wall_stresses


class EquivalentForceBoundary(RigidBoundary):
    """σ3 on the outermost particles of the free lateral faces, found on a grid every k steps."""

    name = "equivalent_force"

    servo_faces = ()  # the y walls of a plane-strain test stay fixed

    def _configure(self, sim: Simulation, spec: TestSpec) -> None:
        """The faces it loads, their stresses, the cell size and the update interval (from the spec)."""
        self.every = spec.equivalent_force.every_steps
        self.cell = spec.equivalent_force.cell_diameters * mean_diameter(sim)
        self.faces = ["x-", "x+"] + (["y-", "y+"] if spec.type != "plane_strain" else [])
        self.stress = {f: spec.confining_stress for f in self.faces}
        if spec.type == "true_triaxial":
            self.stress.update({"y-": spec.stress_y, "y+": spec.stress_y})

    def install(self, sim: Simulation, spec: TestSpec) -> None:
        self._configure(sim, spec)
        self.size0 = sim.walls.extent()
        w = sim.walls
        # the outermost surface position of each face [m], from the last update
        self.faces_at = {f: float(w.pos[w.index(f)]) for f in self.faces}
        park_walls(sim, self.faces)
        self.volume0 = float(np.prod(self.size0))
        self.apply(sim)
        sim.add_updater(self.apply, every=self.every, name="equivalent-force boundary")

    def apply(self, sim: Simulation) -> None:
        """Load the outermost particle of each face cell with σ·A_cell (the face's total σ·A is
        shared among the cells that hold a particle)."""
        s, w = sim.spheres, sim.walls
        s.external[:] = 0.0
        z0, z1 = w.pos[w.index("z-")], w.pos[w.index("z+")]
        inside = (s.pos[:, 2] >= z0) & (s.pos[:, 2] <= z1)
        for f in self.faces:
            a = "xyz".index(f[0])
            b = 1 - a  # the face's other lateral axis
            if "y-" in self.faces or a == 1:
                span = (np.min(s.pos[:, b] - s.radius), np.max(s.pos[:, b] + s.radius))
            else:  # x faces between rigid y walls
                span = (w.pos[w.index("y-")], w.pos[w.index("y+")])
            nb = max(1, int(round((span[1] - span[0]) / self.cell)))
            nz = max(1, int(round((z1 - z0) / self.cell)))
            ib = np.clip(((s.pos[:, b] - span[0]) / (span[1] - span[0]) * nb).astype(np.int64), 0, nb - 1)
            iz = np.clip(((s.pos[:, 2] - z0) / (z1 - z0) * nz).astype(np.int64), 0, nz - 1)
            sign = 1.0 if f[1] == "+" else -1.0
            reach = sign * s.pos[:, a] + s.radius  # how far out each sphere's surface is
            cell = np.where(inside, ib * nz + iz, -1)
            order = np.lexsort((reach, cell))
            cells_sorted = cell[order]
            last = np.flatnonzero(np.r_[cells_sorted[1:] != cells_sorted[:-1], True])
            chosen = order[last]
            chosen = chosen[cell[chosen] >= 0]
            if chosen.size == 0:
                continue
            area = (span[1] - span[0]) * (z1 - z0)
            s.external[chosen, a] -= sign * self.stress[f] * area / chosen.size
            self.faces_at[f] = sign * float(np.mean(reach[chosen]))

    def extent(self, sim: Simulation) -> np.ndarray:
        w = sim.walls
        size = w.extent()
        size[0] = self.faces_at["x+"] - self.faces_at["x-"]
        if "y-" in self.faces:
            size[1] = self.faces_at["y+"] - self.faces_at["y-"]
        return size

    def lateral(self, sim: Simulation) -> dict:
        size = self.extent(sim)
        s = wall_stresses(sim, size)
        w = sim.walls
        stress_y = self.stress["y+"] if "y+" in self.stress else 0.5 * (s[w.index("y-")] + s[w.index("y+")])
        return dict(size=size, volume=float(np.prod(size)), stress_x=self.stress["x+"], stress_y=stress_y)

    def state(self) -> dict:
        return dict(volume0=self.volume0, faces_at=self.faces_at)

    def restore(self, sim: Simulation, spec: TestSpec, state: dict) -> None:
        self._configure(sim, spec)
        self.volume0 = float(state["volume0"])
        self.faces_at = dict(state["faces_at"])
        sim.add_updater(self.apply, every=self.every, name="equivalent-force boundary")
