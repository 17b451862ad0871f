"""Rigid lateral walls: the four walls of the prepared sample stay, servo-controlled to their stresses
(the y walls of a plane-strain test stay where they are, so that εy = 0); on a cylindrical sample,
the cylinder wall stays, its radius servo-controlled to σ3.

In a cylinder of radius R the sample's sizes across the axis are both √π·R (engine.state.WallState.extent),
so the history's εx = εy = (R0 − R)/R0 is the radial strain and stress_x = stress_y the radial stress."""

from __future__ import annotations

import math

import numpy as np

from ...config import TestSpec
from ...engine.simulation import Simulation
from ..compaction import wall_stresses
from .common import Lateral, lateral_walls, mean_wall_stress, servo_targets


class RigidBoundary:
    """Four servo-controlled rigid lateral walls (y walls fixed in plane strain), or the cylinder."""

    name = "rigid"
    volume0 = math.nan  # V at the start of the test [m³]: set by install and restore

    def install(self, sim: Simulation, spec: TestSpec) -> None:
        self.volume0 = float(np.prod(sim.walls.extent()))

    def servo_targets(self, sim: Simulation, spec: TestSpec) -> dict[int, float]:
        return servo_targets(sim, spec, lateral_walls(sim.walls))

    def extent(self, sim: Simulation) -> np.ndarray:
        return sim.walls.extent()

    def start_size(self, sim: Simulation, box: np.ndarray) -> np.ndarray:
        return box

    def lateral(self, sim: Simulation) -> Lateral:
        size = self.extent(sim)
        if sim.walls.cylinder is not None:  # the radial stress, both across the axis
            radial = float(wall_stresses(sim, size)[sim.walls.cylinder])
            return Lateral(size=size, volume=float(np.prod(size)), stress_x=radial, stress_y=radial)
        return Lateral(size=size, volume=float(np.prod(size)), stress_x=mean_wall_stress(sim, size, "x"),
                       stress_y=mean_wall_stress(sim, size, "y"))

    def escaped(self, sim: Simulation) -> int:
        return 0  # the walls are checked by the stability check

    def state(self) -> dict:
        return dict(volume0=self.volume0)

    def restore(self, sim: Simulation, spec: TestSpec, state: dict) -> None:
        self.volume0 = float(state["volume0"])
