"""Wall stress servo, as a Simulation updater.

Each controlled wall moves along its axis (a cylinder: its radius) at

    v = (1 − σ/σ*) · v_control,   v_control,a = L_a / (L_x + L_y + L_z) · 10 · v_ref

towards the sample when its stress σ is below the target σ* and away from it when above (L_a the
sample's size along the wall's axis, or across a cylinder's; v_ref a reference speed: the platen
speed in a compression test). The walls' velocities are updated every ``every`` steps; the engine moves them each step.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..engine.simulation import Simulation
from ..errors import SimulationError, SpecError
from ..engine.state import CYLINDER, WallState
from .compaction import wall_area, wall_stresses


def normal_axis(walls: WallState, w: int) -> int:
    """The axis along which wall w moves the sample's face: a plane's normal axis; for a
    cylinder, the first axis across it (its radius moves both across axes alike)."""
    a = int(walls.axis[w])
    return (a + 1) % 3 if walls.kind[w] == CYLINDER else a


class WallStressServo:
    """Drive walls to target stresses; add with ``sim.add_updater(servo, every)``.

    targets: {wall index: σ* [Pa]} (compression positive); reference_speed: v_ref [m/s]; gain: the
    factor 10 in v_control of the module's law.
    """

    def __init__(self, targets: dict[int, float], reference_speed: float, gain: float = 10.0, extent=None):
        """extent: sim -> the sample's sizes (x, y, z) [m], for a sample not bounded by six walls."""
        for w, s in targets.items():
            if not (math.isfinite(s) and s > 0):
                raise SpecError(f"target stress of wall {w}", s, "a stress > 0 Pa")
        if not (math.isfinite(reference_speed) and reference_speed > 0):
            raise SpecError("reference_speed", reference_speed, "a speed > 0 m/s")
        self.targets = dict(targets)
        self.reference_speed = float(reference_speed)
        self.gain = float(gain)
        self.extent = extent if extent is not None else (lambda sim: sim.walls.extent())

    def __call__(self, sim: Simulation) -> None:
        size = self.extent(sim)
        self.apply(sim, size, wall_stresses(sim, size))

    def apply(self, sim: Simulation, size: np.ndarray, stresses: np.ndarray) -> None:
        """Set the controlled walls' speeds from the sample's sizes [m] and the wall stresses [Pa]."""
        share = size / np.nansum(size)
        for w, target in self.targets.items():
            a = normal_axis(sim.walls, w)
            v_control = share[a] * self.gain * self.reference_speed
            sim.walls.vel[w] = sim.walls.side[w] * (1.0 - stresses[w] / target) * v_control

    def errors(self, sim: Simulation) -> np.ndarray:
        """Relative stress errors σ/σ* − 1 of the controlled walls."""
        stresses = wall_stresses(sim, self.extent(sim))
        return np.array([stresses[w] / t - 1.0 for w, t in self.targets.items()])


class StiffnessServo:
    """A stiffness-based PI wall servo (after Yade's TriaxialStressController, which also sizes the
    wall's move by its contact stiffness). Each update, for each controlled wall,

        gap = (F − σ*·A) / K,   K = Σ kn of the wall's contacts   [m, > 0: the wall must back off]
        v_I ← v_I + k_i · gap / T,   v = v_I + k_p · gap / T       (T = time since the last update)

    (the speed away from the sample, capped at ``max_speed_factor`` × the reference speed). The
    proportional part closes a fraction k_p of the force error per update; the integral part
    learns the speed a steadily dilating or contracting sample needs, so the stress error does
    not grow with the strain rate as it does with WallStressServo's law v = (1 − σ/σ*)·v_control
    (whose error is the needed speed over v_control). A wall without contacts moves by that law.
    """

    def __init__(self, targets: dict[int, float], reference_speed: float, kp: float = 0.3, ki: float = 0.05,
                 max_speed_factor: float = 10.0, extent=None):
        self.spec_law = WallStressServo(targets, reference_speed, extent=extent)
        self.extent = self.spec_law.extent
        self.targets = self.spec_law.targets
        self.kp, self.ki = float(kp), float(ki)
        self.max_speed = float(max_speed_factor * reference_speed)
        self.integral = {w: 0.0 for w in self.targets}
        self.last_time = None

    def __call__(self, sim: Simulation) -> None:
        period = sim.dt if self.last_time is None else max(sim.time - self.last_time, sim.dt)
        self.last_time = sim.time
        size = self.extent(sim)  # (a membrane's extent comes from its enclosed volume: computed once)
        stresses = wall_stresses(sim, size)
        self.spec_law.apply(sim, size, stresses)  # the speeds of walls without contacts
        stiffness = sim.wall_stiffness()
        for w, target in self.targets.items():
            if stiffness[w] <= 0.0:  # no contact
                self.integral[w] = 0.0
                continue
            gap = (stresses[w] - target) * wall_area(sim.walls, w, size) / float(stiffness[w])
            self.integral[w] = float(np.clip(self.integral[w] + self.ki * gap / period, -self.max_speed, self.max_speed))
            speed = float(np.clip(self.integral[w] + self.kp * gap / period, -self.max_speed, self.max_speed))
            sim.walls.vel[w] = -sim.walls.side[w] * speed


def servo_to_stresses(sim: Simulation, stresses, reference_speed: float = 0.1, tolerance: float = 0.01,
                      unbalanced_max: float = 0.03, every: int = 10, max_steps: int = 2_000_000) -> dict:
    """Bring each axis of a compacted sample to its own stress (σx, σy, σz) [Pa] with the servo on
    all six walls, until every wall is within ``tolerance`` and the unbalanced force below
    ``unbalanced_max``; then the walls stop. Returns steps, wall stresses, unbalanced force, time."""
    stresses = tuple(float(s) for s in stresses)
    if len(stresses) != 3:
        raise SpecError("stresses", stresses, "three stresses (x, y, z) in Pa")
    if sim.walls.cylinder is not None and stresses[0] != stresses[1]:
        raise SpecError("stresses", stresses, "σx = σy in a cylinder (its radial stress is both)")
    targets = {w: stresses[normal_axis(sim.walls, w)] for w in range(sim.walls.count)}
    servo = WallStressServo(targets, reference_speed)
    updater = sim.add_updater(servo, every=every, name="wall servo")
    t0, start = time.perf_counter(), sim.step
    try:
        while True:
            sim.run(100 * every)
            if np.all(np.abs(servo.errors(sim)) < tolerance) and sim.unbalanced_force() < unbalanced_max:
                break
            if sim.step - start >= max_steps:
                raise SimulationError(f"the wall servo did not reach {stresses} Pa in {max_steps} steps (wall "
                                      f"stresses {np.round(wall_stresses(sim)).tolist()} Pa)")
    finally:
        sim.updaters.remove(updater)
        sim.walls.vel[:] = 0.0
    return dict(steps=sim.step - start, wall_stresses=wall_stresses(sim).tolist(),
                unbalanced_force=sim.unbalanced_force(), seconds=time.perf_counter() - t0)
