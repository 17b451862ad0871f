"""Membrane boundaries: sheets of nodes joined by springs (engine.membrane) under the cell pressure.

* membrane: two planar sheets on the x faces, rigid frictionless y walls servo-controlled as rigid
  walls are (plane strain: fixed);
* sleeve: one closed sleeve around the four lateral faces;
* on a cylindrical sample, either name is the closed tube round the cylinder (engine.membrane.tube),
  which replaces the rigid cylinder wall.

The sheets extend a margin beyond the platens, their rims held on the platens' lines; before the
test they are seated under the pressure (common.seat). V is the volume they enclose with the
platens (and the y walls).
"""

from __future__ import annotations

import math

import numpy as np

from ...config import TestSpec
from ...engine.membrane import assemble, planar_sheet, sleeve, tube
from ...engine.model import Material
from ...engine.simulation import Simulation
from ...errors import SpecError
from .common import Lateral, mean_diameter, mean_wall_stress, park_walls, seat, servo_targets

# The automatic node mass in units of the least mass m0 = (3·kn_max + 6·k)·(dt/0.5)² whose
# oscillation against three grain contacts and six springs keeps the time step (at m0 the step is
# a quarter of that oscillation's critical step). Heavier nodes fall into the surface voids more
# slowly, but hit the grains there harder: at 10·m0 a node weighs ten grains, and the surface
# grains it kicks double the neighbour-list rebuilds.
NODE_MASS_FACTOR = 2.0

class MembraneBoundary:
    """Membrane sheets on the x faces with rigid y walls, or a closed sleeve (``closed``)."""

    volume0 = math.nan  # V at the start of the test [m³]: set by install and restore

    def __init__(self, closed: bool):
        self.closed = closed
        self.name = "sleeve" if closed else "membrane"

    def install(self, sim: Simulation, spec: TestSpec) -> None:
        ms = spec.membrane
        w = sim.walls
        cylinder = w.cylinder
        if cylinder is not None:  # the box the cylinder is inscribed in; the membrane is a closed tube
            self.closed = True
            centre, radius = w.centre[cylinder, :2].copy(), float(w.pos[cylinder])
            extent = w.extent()  # (√π·R across it, WallState.extent: before the cylinder is parked)
            lo = np.array([centre[0] - radius, centre[1] - radius, w.pos[w.index("z-")]])
            hi = np.array([centre[0] + radius, centre[1] + radius, w.pos[w.index("z+")]])
        else:
            lo = np.array([w.pos[w.index(a + "-")] for a in "xyz"])
            hi = np.array([w.pos[w.index(a + "+")] for a in "xyz"])
        size = hi - lo
        edge = ms.edge_length or mean_diameter(sim)
        if edge > min(size):
            raise SpecError("test.membrane.edge_length", edge, f"at most the sample's smallest size ({min(size):.4g} m)")
        margin = ms.margin if ms.margin is not None else 0.1 * size[2]
        height = (lo[2] - margin, lo[2], hi[2], hi[2] + margin)  # rows on the platens' lines
        if cylinder is not None:
            sheets = [tube(centre, radius, height, edge)]
            park_walls(sim, ("r",))
        elif self.closed:
            sheets = [sleeve(lo[:2], hi[:2], height, edge)]
            park_walls(sim, ("x-", "x+", "y-", "y+"))
        else:
            span = (lo[1] - margin, lo[1], hi[1], hi[1] + margin)  # columns on the y walls' lines
            sheets = [planar_sheet("x-", lo[0], span, height, edge), planar_sheet("x+", hi[0], span, height, edge)]
            park_walls(sim, ("x-", "x+"))
        material = self._material(sim, ms.friction_deg)
        m_table = sim.materials
        r_max = float(sim.spheres.radius.max())
        # the stiffest sphere contact: Hertz–Mindlin's at an overlap of 5 % of the radius, far more
        # than any test reaches (the linear law's kn does not depend on it)
        kn_max = float(m_table.normal_stiffness(material, r_max, 0, r_max, 0.05 * r_max))
        self.node_mass = (NODE_MASS_FACTOR * (3 * kn_max + 6 * ms.edge_stiffness()) * (sim.dt / 0.5) ** 2
                          if ms.node_mass == "auto" else ms.node_mass)
        follower = ms.pressure_mode(self.closed) == "follower"
        region = [-1, -1] if self.closed else [w.index("y-"), w.index("y+")]
        region += [w.index("z-"), w.index("z+")]
        membrane = assemble(sheets, self.node_mass, stiffness=ms.edge_stiffness(), tension_only=ms.tension_only,
                            pressure=spec.confining_stress, follower=follower, material=material,
                            damping=ms.damping, chamfer=0.5 * edge,
                            inward_only=follower, update_every=ms.update_every,
                            region=np.array(region, dtype=np.int64))
        if cylinder is not None:  # its ends clamped to the platens, as O-rings clamp a latex membrane
            membrane.clamp_rims(lo[2], hi[2])
        else:
            membrane.hold_rims((2,) if self.closed else (1, 2))
        sim.attach_membrane(membrane)
        self.size0 = extent if cylinder is not None else size
        seat(sim, ms.seating_steps)
        self.volume0 = self.volume(sim)

    @staticmethod
    def _material(sim: Simulation, friction_deg: float) -> int:
        """Index of the membrane's contact material: the lateral walls' stiffness, its own friction."""
        mats = list(sim.materials.materials)
        lateral = mats[1]
        if friction_deg == lateral.friction_deg:
            return 1
        mats.append(Material(lateral.young, lateral.poisson, friction_deg, lateral.density, "membrane"))
        sim.materials = sim.materials.with_materials(mats)
        return len(mats) - 1

    def servo_targets(self, sim: Simulation, spec: TestSpec) -> dict[int, float]:
        return {} if self.closed else servo_targets(sim, spec, ("y-", "y+"))

    def volume(self, sim: Simulation) -> float:
        """Volume enclosed by the membrane, the platens (and the y walls) [m³]."""
        return sim.membrane_volume()

    def start_size(self, sim: Simulation, box: np.ndarray) -> np.ndarray:
        """The seated sample's sizes: seating lets the membrane into the surface voids, which V0
        counts, so the lateral strains start from the same state as εv (0 at the first row)."""
        return self.extent(sim)

    def extent(self, sim: Simulation) -> np.ndarray:
        w = sim.walls
        h = w.pos[w.index("z+")] - w.pos[w.index("z-")]
        v = self.volume(sim)
        if self.closed:  # equal lateral strains
            scale = math.sqrt(max(v, 0.0) / (h * self.size0[0] * self.size0[1]))
            return np.array([self.size0[0] * scale, self.size0[1] * scale, h])
        d = w.pos[w.index("y+")] - w.pos[w.index("y-")]
        return np.array([v / (d * h), d, h])

    def lateral(self, sim: Simulation) -> Lateral:
        size = self.extent(sim)
        m = sim.membrane
        if self.closed:
            # the sleeve's faces are not planes at a known distance: the applied pressure itself
            stress_x = stress_y = float(m.pressure)
        else:
            # the pressure's resultant on each sheet per unit of the region's projected area d·h
            # (σ3 exactly for the fixed-direction load; the follower load's x part)
            load = m.tri_force  # pressure load of each triangle at the last refresh (update_every) [N]
            plus_x = m.tri_sheet == m.sheets.index("x+")
            fx = 0.5 * (-load[plus_x, 0].sum() + load[~plus_x, 0].sum())
            stress_x = fx / (size[1] * size[2])
            stress_y = mean_wall_stress(sim, size, "y")
        return Lateral(size=size, volume=float(np.prod(size)), stress_x=stress_x, stress_y=stress_y)

    def escaped(self, sim: Simulation) -> int:
        return outside_membrane(sim)

    def state(self) -> dict:
        return dict(volume0=self.volume0, size0=self.size0.tolist(), node_mass=self.node_mass)

    def restore(self, sim: Simulation, spec: TestSpec, state: dict) -> None:
        self.volume0 = float(state["volume0"])
        self.size0 = np.array(state["size0"])
        self.node_mass = float(state["node_mass"])


def outside_membrane(sim: Simulation) -> int:
    """How many sphere centres between the platens the membrane does not enclose
    (engine.membrane.MembraneState.encloses; the sheets extend beyond the platens)."""
    s, w = sim.spheres, sim.walls
    between = (s.pos[:, 2] > w.pos[w.index("z-")]) & (s.pos[:, 2] < w.pos[w.index("z+")])
    return int(np.count_nonzero(~sim.membrane.encloses(s.pos[between])))
