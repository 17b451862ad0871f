"""What the lateral boundaries share: the lateral state they report, the walls' stresses they
measure, parking the walls they replace, seating a flexible boundary, the mean grain size."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...config import TestSpec
from ...engine.bodies import body_diameters
from ...engine.simulation import Simulation
from ...progress import phase
from ..compaction import wall_stresses

PARK = 100.0  # a parked wall is this many sample sizes away


@dataclass(frozen=True)
class Lateral:
    """The sample's lateral state at one step."""

    size: np.ndarray   # (w, d, h) [m], w·d·h = volume
    volume: float      # V [m³]
    stress_x: float    # mean normal stress on the x faces [Pa], compression positive
    stress_y: float    # mean normal stress on the y faces [Pa]


def mean_diameter(sim: Simulation) -> float:
    """Mean grain diameter [m]: of the equivalent spheres of the bodies (clumps by their volume)."""
    return float(np.mean(body_diameters(sim.spheres, sim.clumps)))


def park_walls(sim: Simulation, names) -> None:
    """Move the walls ``names`` far away from the sample and stop them (they no longer touch it)."""
    w = sim.walls
    size = float(np.nanmax(w.extent()))
    for name in names:
        k = w.index(name)
        w.pos[k] -= w.side[k] * PARK * size
        w.vel[k] = 0.0


SEATING_PIECE = 1000  # steps between two updates of the seating's progress bar


def seat(sim: Simulation, steps: int) -> None:
    """Let a flexible boundary settle into the sample's surface voids under its pressure, platens
    and walls at rest (the cell pressure applied before the shearing of a laboratory test)."""
    w = sim.walls
    speeds = w.vel.copy()
    w.vel[:] = 0.0
    with phase("seating the boundary", total=steps, unit="step") as bar:
        done = 0
        while done < steps:  # in pieces, for the bar (pieces change nothing: sim.run is resumable)
            piece = min(SEATING_PIECE, steps - done)
            sim.run(piece)
            done += piece
            bar.update(done)
    w.vel[:] = speeds


def mean_wall_stress(sim: Simulation, size: np.ndarray, axis: str) -> float:
    """Mean normal stress of the two walls of ``axis`` ("x" or "y") on the sample of ``size`` [Pa]."""
    s, w = wall_stresses(sim, size), sim.walls
    return 0.5 * (s[w.index(axis + "-")] + s[w.index(axis + "+")])


def lateral_walls(walls) -> tuple[str, ...]:
    """The names of the sample's lateral walls: ("r",), the cylinder, or the box's four x and y walls."""
    return ("r",) if walls.cylinder is not None else ("x-", "x+", "y-", "y+")


def servo_targets(sim: Simulation, spec: TestSpec, faces) -> dict[int, float]:
    """{wall index: target stress [Pa]} of the lateral walls ``faces`` ("x-", …, or "r", the
    cylinder): σ3 on x and on the cylinder, and on y σ3 (triaxial) or σ2 (true triaxial); the y
    walls of a plane-strain test stay where they are."""
    w = sim.walls
    targets = {}
    for name in faces:
        if name[0] in "xr" or spec.type == "triaxial":
            targets[w.index(name)] = spec.confining_stress
        elif spec.type == "true_triaxial":
            targets[w.index(name)] = spec.stress_y
    return targets
