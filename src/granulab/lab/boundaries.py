"""Lateral boundaries of a compression test, behind one interface.

* rigid: the four lateral walls, servo-controlled (lab.servo);
* membrane: membrane sheets on the two x faces, rigid frictionless y walls (the design of docs/reference_study.md);
* sleeve: one closed membrane around the four lateral faces;
* equivalent_force: no boundary bodies; σ3 on the outermost particles of the free lateral faces
  (lab.equivalent_force).

A boundary installs itself on the prepared sample (walls it replaces are parked out of reach),
says which walls the servo drives, and measures the sample's lateral state for the recorders:

    V (enclosed volume: walls' box, membrane's enclosed volume, or the equivalent-force boundary's
    column estimate), the sizes (w, d, h) with w·d·h = V, and the lateral stresses (walls: force / area;
    membrane: the applied pressure's resultant per unit projected area; equivalent force: σ3).

The platens' stress uses the current mean cross-section V/h (for rigid walls w·d; for a flexible
boundary the usual triaxial area correction A = A0·(1 − εv)/(1 − ε1)).
"""

from __future__ import annotations

import math

import numpy as np

from ..config import TestSpec
from ..engine.kernels.laws import pair_stiffness
from ..engine.membrane import assemble, planar_sheet, sleeve
from ..engine.model import Material, MaterialTable
from ..engine.simulation import Simulation
from ..errors import SpecError
from .compaction import wall_stresses

PARK = 100.0  # a parked wall is this many sample sizes away


def mean_diameter(sim: Simulation) -> float:
    """Mean grain diameter [m]: of the equivalent spheres of the bodies (clumps by their volume)."""
    s, c = sim.spheres, sim.clumps
    free = s.radius[s.clump < 0]
    radii = np.concatenate([free, np.cbrt(3 * c.volume / (4 * math.pi))]) if c.count else free
    return 2.0 * float(np.mean(radii))


def park_walls(sim: Simulation, names) -> None:
    """Move the walls ``names`` far away from the sample and stop them (they no longer touch it)."""
    w = sim.walls
    size = float(np.nanmax(w.extent()))
    for name in names:
        k = w.index(name)
        w.pos[k] -= w.side[k] * PARK * size
        w.vel[k] = 0.0


# The automatic node mass in units of the least mass m0 = (3·kn_max + 6·k)·(dt/0.5)² whose
# oscillation against three grain contacts and six springs keeps the time step (at m0 the step is
# a quarter of that oscillation's critical step). Heavier nodes fall into the surface voids more
# slowly, but hit the grains there harder: at 10·m0 a node weighs ten grains, and the surface
# grains it kicks double the neighbour-list rebuilds.
NODE_MASS_FACTOR = 2.0

class RigidBoundary:
    """Four servo-controlled rigid lateral walls (y walls fixed in plane strain)."""

    name = "rigid"
    servo_faces = ("x-", "x+", "y-", "y+")

    def install(self, sim: Simulation, spec: TestSpec) -> None:
        self.volume0 = float(np.prod(sim.walls.extent()))

    def servo_targets(self, sim: Simulation, spec: TestSpec) -> dict[int, float]:
        w = sim.walls
        targets = {}
        for name in self.servo_faces:
            if name[0] == "x":
                targets[w.index(name)] = spec.confining_stress
            elif spec.type == "triaxial":
                targets[w.index(name)] = spec.confining_stress
            elif spec.type == "true_triaxial":
                targets[w.index(name)] = spec.stress_y
        return targets

    def extent(self, sim: Simulation) -> np.ndarray:
        return sim.walls.extent()

    def lateral(self, sim: Simulation) -> dict:
        size = self.extent(sim)
        s = wall_stresses(sim, size)
        w = sim.walls
        return dict(size=size, volume=float(np.prod(size)),
                    stress_x=0.5 * (s[w.index("x-")] + s[w.index("x+")]),
                    stress_y=0.5 * (s[w.index("y-")] + s[w.index("y+")]))

    def escaped(self, sim: Simulation) -> int:
        return 0  # the walls are checked by the stability check

    def state(self) -> dict:
        return dict(volume0=self.volume0)

    def restore(self, sim: Simulation, spec: TestSpec, state: dict) -> None:
        self.volume0 = float(state["volume0"])


class MembraneBoundary(RigidBoundary):
    """Membrane sheets on the x faces with rigid y walls, or a closed sleeve (``closed``)."""

    def __init__(self, closed: bool):
        self.closed = closed
        self.name = "sleeve" if closed else "membrane"
        self.servo_faces = () if closed else ("y-", "y+")

    def install(self, sim: Simulation, spec: TestSpec) -> None:
        ms = spec.membrane
        w = sim.walls
        lo = np.array([w.pos[w.index(a + "-")] for a in "xyz"])
        hi = np.array([w.pos[w.index(a + "+")] for a in "xyz"])
        size = hi - lo
        edge = ms.edge_length or mean_diameter(sim)
        if edge > min(size):
            raise SpecError("test.membrane.edge_length", edge, f"at most the sample's smallest size ({min(size):.4g} m)")
        margin = ms.margin if ms.margin is not None else 0.1 * size[2]
        height = (lo[2] - margin, lo[2], hi[2], hi[2] + margin)  # rows on the platens' lines
        if self.closed:
            sheets = [sleeve(lo[:2], hi[:2], height, edge)]
            park_walls(sim, ("x-", "x+", "y-", "y+"))
        else:
            span = (lo[1] - margin, lo[1], hi[1], hi[1] + margin)  # columns on the y walls' lines
            sheets = [planar_sheet("x-", lo[0], span, height, edge), planar_sheet("x+", hi[0], span, height, edge)]
            park_walls(sim, ("x-", "x+"))
        material = self._material(sim, ms.friction_deg)
        m_table = sim.materials
        r_max = float(sim.spheres.radius.max())
        kn_max = pair_stiffness(m_table.young[material], r_max, m_table.poisson[material],
                                m_table.young[0], r_max, m_table.poisson[0])[0]
        self.node_mass = (NODE_MASS_FACTOR * (3 * kn_max + 6 * ms.stiffness) * (sim.dt / 0.5) ** 2
                          if ms.node_mass == "auto" else ms.node_mass)
        follower = ms.pressure_mode(self.closed) == "follower"
        region = [-1, -1] if self.closed else [w.index("y-"), w.index("y+")]
        region += [w.index("z-"), w.index("z+")]
        membrane = assemble(sheets, self.node_mass, stiffness=ms.stiffness, tension_only=ms.tension_only,
                            pressure=spec.confining_stress, follower=follower, material=material,
                            damping=ms.damping, chamfer=0.5 * edge,
                            inward_only=follower, update_every=ms.update_every,
                            region=np.array(region, dtype=np.int64))
        membrane.hold_rims((2,) if self.closed else (1, 2))
        sim.attach_membrane(membrane)
        self.size0 = size
        self.seat(sim, ms.seating_steps)
        self.volume0 = self.volume(sim)

    @staticmethod
    def seat(sim: Simulation, steps: int) -> None:
        """Let the membrane settle into the sample's surface voids under the pressure, platens and
        walls at rest (the cell pressure applied before the shearing of a laboratory test)."""
        w = sim.walls
        speeds = w.vel.copy()
        w.vel[:] = 0.0
        sim.run(steps)
        w.vel[:] = speeds

    @staticmethod
    def _material(sim: Simulation, friction_deg: float) -> int:
        """Index of the membrane's contact material: the lateral walls' stiffness, its own friction."""
        mats = list(sim.materials.materials)
        lateral = mats[1]
        if friction_deg == lateral.friction_deg:
            return 1
        mats.append(Material(lateral.young, lateral.poisson, friction_deg, lateral.density, "membrane"))
        sim.materials = MaterialTable(mats)
        return len(mats) - 1

    def volume(self, sim: Simulation) -> float:
        """Volume enclosed by the membrane, the platens (and the y walls) [m³]."""
        return sim.membrane_volume()

    def extent(self, sim: Simulation) -> np.ndarray:
        w = sim.walls
        h = w.pos[w.index("z+")] - w.pos[w.index("z-")]
        v = self.volume(sim)
        if self.closed:  # equal lateral strains
            scale = math.sqrt(max(v, 0.0) / (h * self.size0[0] * self.size0[1]))
            return np.array([self.size0[0] * scale, self.size0[1] * scale, h])
        d = w.pos[w.index("y+")] - w.pos[w.index("y-")]
        return np.array([v / (d * h), d, h])

    def lateral(self, sim: Simulation) -> dict:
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
            s = wall_stresses(sim, size)
            stress_y = 0.5 * (s[sim.walls.index("y-")] + s[sim.walls.index("y+")])
        return dict(size=size, volume=float(np.prod(size)), stress_x=stress_x, stress_y=stress_y)

    def escaped(self, sim: Simulation) -> int:
        return outside_membrane(sim)

    def state(self) -> dict:
        return dict(volume0=self.volume0, size0=self.size0.tolist(), node_mass=self.node_mass)

    def restore(self, sim: Simulation, spec: TestSpec, state: dict) -> None:
        self.volume0 = float(state["volume0"])
        self.size0 = np.array(state["size0"])
        self.node_mass = float(state["node_mass"])


def outside_membrane(sim: Simulation) -> int:
    """How many sphere centres are not enclosed by the membrane: by the parity of the crossings of
    rays along ±x with the sheets (kernels.membrane_geometry.ray_crossings), which holds however the
    membrane folds into the voids between the grains. x-face sheets: the ray along +x must cross
    the x+ sheet, and the ray along −x the x− sheet, an odd number of times; a sleeve: the ray
    along +x must cross it an odd number of times."""
    from ..engine.kernels.membrane_geometry import ray_crossings

    m, s = sim.membrane, sim.spheres
    w = sim.walls
    # only the spheres between the platens (the sheets extend beyond them)
    inside = (s.pos[:, 2] > w.pos[w.index("z-")]) & (s.pos[:, 2] < w.pos[w.index("z+")])
    points = np.ascontiguousarray(s.pos[inside])
    counts = np.zeros(len(points), dtype=np.int64)
    outside = np.zeros(len(points), dtype=bool)
    for k, name in enumerate(m.sheets):
        direction = -1.0 if name == "x-" else 1.0
        ray_crossings(points, direction, m.node_pos, m.tri, m.tri_sheet == k, counts)
        outside |= counts % 2 == 0
    return int(np.count_nonzero(outside))


def make_boundary(spec: TestSpec):
    """The boundary object of ``spec.boundary`` (not installed yet)."""
    if spec.boundary == "rigid":
        return RigidBoundary()
    if spec.boundary in ("membrane", "sleeve"):
        return MembraneBoundary(closed=spec.boundary == "sleeve")
    from .equivalent_force import EquivalentForceBoundary

    return EquivalentForceBoundary()
