"""The controller of a multi-stage test: the walls' speeds in each stage, and its end.

``StageControl`` is one updater of the simulation, run every ``every`` steps for the whole test.
At each call it measures the walls (compression positive, the axial axis z):

    σ1 = (σtop + σbottom)/2,  σ3 = (σx + σy)/2 (triaxial) or σx,  q = σ1 − σ3,  p = (σ1 + 2σ3)/3,
    ε1 = (h0 − h)/h0 (h0 the test's initial height)

and sets the walls' speeds for the next ``every`` steps by the stage's control
(config.stages): platens at a strain rate (v = ε̇·h0, landing exactly on the stage's start strain
plus ``until_axial_strain``: the last interval's speed is the one that reaches it) or servo-controlled to a stress; lateral
walls servo-controlled to a stress, fixed, or moved with the platens at constant volume:

    undrained:  w'·d'·h' = V0  with  w'/d' = w/d  (plane strain: d' = d; a cylinder: π·R'²·h' = V0)

where h' is the height the platens give after the next ``every`` steps, so that the box volume is
V0 again at each call (between calls it departs from V0 by the square of an interval's strain).
The pore pressure of an undrained stage is the change of the total mean stress minus that of the
effective one at a constant total cell pressure, u = Δp_total − Δp' = σ3,0 − σ3 (σ3,0 the σ3 the
stage started at), and ru = u/p0; an undrained stage whose p falls below LIQUEFIED of its start
has liquefied and ends. A cyclic stage reverses its platens at q0 ± the q amplitude (slowing down
over the last Q_APPROACH of it, and to no more than brings q there at the next call) or at
ε0 ± the strain amplitude (landing on it as on ``until_axial_strain``); each reversal is a row.

On a cylindrical sample the cylinder wall stands for both lateral axes: σx = σy = its radial
stress, and its radius is what the servo or the constant volume moves (the box's w and d are
both √π·R, the side of the square of the same cross-section).

When the stage's end is reached the controller stops the run (sim.halt); the test then records
a row and starts the next stage (``next_stage``), between two pieces of steps, so that a
checkpoint holds one stage's state and a resumed run continues it bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from ..config.stages import StageSpec
from ..engine.simulation import Simulation
from ..errors import SimulationError
from .compaction import wall_stresses
from .servo import StiffnessServo

AXIS_WALLS = {"x": ("x-", "x+"), "y": ("y-", "y+"), "z": ("z-", "z+")}
LANDED = 1e-9  # an axial strain this close to its target has reached it [-]
LIQUEFIED = 0.05  # an undrained stage whose mean stress falls below this × its start's has liquefied: it ends (ru ≈ 0.95)
STOPPED_BY_TEST = "test stopped: "  # the end reason of a stage cut short by the whole test's stop
Q_TURN = 0.005  # a cyclic stage turns when q is within this fraction of its amplitude from the turning point
Q_APPROACH = 0.1  # the platens slow down over this last fraction of a cyclic stage's q amplitude
Q_SLOWEST = 0.1  # the least fraction of the platens' speed while q lands on a turning point
STRESS_CONTROL_SPEED = 2.0  # a stress-controlled stage's walls move at most this × the platen speed of test.strain_rate


def axis_walls(walls, axis: str) -> tuple[int, ...]:
    """Indices of the walls that carry the stress along ``axis`` ('x', 'y' or 'z'): the two
    planes across it, or for 'x' and 'y' the cylinder wall of a cylindrical sample."""
    if axis in "xy" and walls.cylinder is not None:
        return (walls.cylinder,)
    return tuple(walls.index(name) for name in AXIS_WALLS[axis])


def _mean_of(stresses: np.ndarray, walls: tuple[int, ...]) -> float:
    return sum(stresses[k] for k in walls) / len(walls)


class StageControl:
    """Drive the walls of a staged test through ``stages`` (see the module doc).

    test: the CompressionTest (its size0, spec.type, spec.loading, platen_speed); every: steps
    between two calls (the interval the speeds are set for)."""

    def __init__(self, test, stages: list[StageSpec], every: int):
        self.test = test
        self.stages = list(stages)
        self.every = int(every)
        self.index = 0          # the current stage (0-based)
        self.start = {}         # what the current stage started from (floats; JSON in checkpoints)
        self.ended = False      # the current stage has reached its end (next_stage starts the next)
        self.finished = False   # the last stage has ended
        self.servo = None       # the current stage's StiffnessServo (None: no stress-controlled wall)
        self.end_reason = ""
        self.log = []           # one entry per ended stage: number, type, name, how it ended, its turning points

    # --- measuring
    @property
    def stage(self) -> StageSpec:
        return self.stages[self.index]

    def measure(self, sim: Simulation) -> dict:
        """The wall stresses and strains the controls use (see the module doc)."""
        w = sim.walls
        size = w.extent()
        s = wall_stresses(sim, size)
        sx, sy, s1 = (_mean_of(s, axis_walls(w, a)) for a in "xyz")
        s3 = 0.5 * (sx + sy) if self.test.spec.type == "triaxial" else sx
        h0 = self.test.size0[2]
        return dict(sx=sx, sy=sy, s1=s1, s3=s3, q=s1 - s3, p=(s1 + 2 * s3) / 3, strain=(h0 - size[2]) / h0,
                    w=size[0], d=size[1], h=size[2], volume=float(np.prod(size)), time=sim.time, step=sim.step)

    def undrained(self) -> bool:
        st = self.stage
        return st.type == "undrained" or (st.type == "cyclic" and st.drainage == "undrained")

    def pore_pressure(self, sigma3: float) -> float:
        """u = σ3,0 − σ3 in an undrained stage [Pa]; 0 in a drained one."""
        return self.start["s3"] - sigma3 if self.undrained() and not self.finished else 0.0

    def key(self, name: str) -> str:
        return f"test.stages[{self.index + 1}].{name}"

    # --- starting a stage
    def begin(self, sim: Simulation, index: int) -> None:
        """Start stage ``index`` from the sample's present state and set the walls' speeds."""
        self.index, self.ended = index, False
        m = self.measure(sim)
        st = self.stage
        start = dict(m, reversals=0, last_reversal_strain=m["strain"], direction=float(self._direction(st, m)),
                     turns=[])
        self.start = start
        self._stop_walls(sim)  # each stage sets the speeds of the walls it moves
        self.servo = self._make_servo(sim)
        self(sim)
        sim.halt_requested = False  # (a stage that ends at once is seen by the test's loop, not by run)

    def _is_strain_controlled(self) -> bool:
        st = self.stage
        return st.type in ("undrained", "cyclic") or (st.type in ("oedometer", "drained") and st.axial_stress is None)

    def _direction(self, st: StageSpec, m: dict) -> int:
        """+1: the platens compress, −1: they extend (strain_rate's sign, else towards the end asked for)."""
        if st.strain_rate is not None:
            return 1 if st.strain_rate > 0 else -1
        if st.until_axial_strain is not None:
            return 1 if st.until_axial_strain > 0 else -1
        for target, now in ((st.until_q, m["q"]), (st.until_stress_axial, m["s1"]), (st.until_p, m["p"])):
            if target is not None:
                return 1 if target >= now else -1
        return 1

    def _servo_axes(self) -> str:
        """The axes whose walls the stage's servo drives: the platens (z) of a stress-controlled
        stage, and the lateral walls that hold a stress (not in an oedometer or undrained stage;
        in plane strain the y walls only while consolidating)."""
        st = self.stage
        if st.type in ("isotropic", "anisotropic"):
            return "xyz"
        lateral = "" if st.type == "oedometer" or self.undrained() else \
            "x" if self.test.spec.type == "plane_strain" else "xy"
        return lateral + ("" if self._is_strain_controlled() else "z")

    def _make_servo(self, sim: Simulation) -> StiffnessServo | None:
        axes = self._servo_axes()
        if not axes:
            return None
        w = sim.walls
        # the targets are set at every call; the start values only make the servo valid. Walls that
        # hold a strain-controlled stage's σ3 may move as fast as a single-stage test's; where the
        # servo drives the platens, no wall moves faster than the test's strain rate allows
        # (STRESS_CONTROL_SPEED), so that the sample is loaded as quasi-statically as by strain
        fast = self._is_strain_controlled()
        return StiffnessServo({k: 1.0 for a in axes for k in axis_walls(w, a)},
                              reference_speed=self.test.platen_speed,
                              max_speed_factor=10.0 if fast else STRESS_CONTROL_SPEED)

    # --- the update
    def __call__(self, sim: Simulation) -> None:
        if self.finished or self.ended:
            return
        m = self.measure(sim)
        st = self.stage
        if sim.step - self.start["step"] > st.max_steps:
            raise SimulationError(f"stage {self.index + 1} ({st.type}) did not reach its end in "
                                  f"{self.key('max_steps')} = {st.max_steps} steps (σ1 {m['s1'] / 1e3:.4g} kPa, "
                                  f"σ3 {m['s3'] / 1e3:.4g} kPa, ε1 {100 * m['strain']:.3g} %)")
        speed = self._axial(sim, st, m)
        if self.ended:
            self._stop_walls(sim)
            sim.halt()
            return
        self._lateral(sim, st, m, speed)

    def _stop_walls(self, sim: Simulation) -> None:
        sim.walls.vel[:] = 0.0

    def _end(self, why: str) -> None:
        self.ended = True
        self.end_reason = why

    def _axial(self, sim: Simulation, st: StageSpec, m: dict) -> float:
        """Set the platens' speed (or their servo target); returns the closing speed v [m/s] of a
        strain-controlled stage (0 for a stress-controlled one). Ends the stage where its end is met."""
        if not self._is_strain_controlled():
            targets = self._stress_targets(st, m)
            if self._targets_reached(sim, st, m, targets):
                self._end("target stress reached")
            return 0.0
        start = self.start
        if st.type == "cyclic":
            self._cyclic_reversal(st, m)
        elif self._crossed(st, m):
            return 0.0
        if self.ended:
            return 0.0
        if st.until_pore_pressure_ratio is not None and self.undrained():
            if self._ru(m) >= st.until_pore_pressure_ratio:
                self._end("pore pressure ratio")
                return 0.0
        if self.undrained() and m["p"] < LIQUEFIED * start["p"]:
            self._end("liquefied")  # (the grains lose their contacts: nothing is left to load)
            return 0.0
        h0, dt = self.test.size0[2], sim.dt
        rate = abs(st.strain_rate) if st.strain_rate is not None else self.test.spec.strain_rate
        v = start["direction"] * rate * h0
        target = self._strain_target(st)
        if target is not None:
            left = target - m["strain"]
            if abs(left) <= LANDED:
                if st.type == "cyclic":
                    self._reverse(m)
                    return self._axial(sim, st, m) if not self.ended else 0.0
                self._end("axial strain")
                return 0.0
            if abs(left) * h0 <= abs(v) * self.every * dt:  # land on it at the next call
                v = left * h0 / (self.every * dt)
        if st.type == "cyclic" and st.q_amplitude is not None:
            v *= self._q_landing(st, m)
        start["q_prev"] = m["q"]
        self._set_platens(sim, v)
        return v

    def _q_landing(self, st: StageSpec, m: dict) -> float:
        """The fraction of the platens' speed with which q approaches its turning point: slowing
        down over the last Q_APPROACH of the amplitude in proportion to what is left, and no
        more than brings q to it at the next call at q's change over the last interval (at least
        Q_SLOWEST, so that a noisy q cannot stall the platens)."""
        start = self.start
        sign = start["direction"]
        change = sign * (m["q"] - start.get("q_prev", m["q"]))
        left = sign * (start["q"] + sign * st.q_amplitude - m["q"])
        factor = min(1.0, left / (Q_APPROACH * st.q_amplitude))
        if change > 0 and left < change:
            factor = min(factor, left / change)
        return max(factor, Q_SLOWEST)

    def _strain_target(self, st: StageSpec) -> float | None:
        if st.type == "cyclic":
            return self.start["strain"] + self.start["direction"] * st.strain_amplitude \
                if st.strain_amplitude is not None else None
        return None if st.until_axial_strain is None else self.start["strain"] + st.until_axial_strain

    def _crossed(self, st: StageSpec, m: dict) -> bool:
        """Whether a stress end of a strain-controlled stage has been reached (ends the stage)."""
        for key, now in (("until_q", m["q"]), ("until_stress_axial", m["s1"]), ("until_p", m["p"])):
            target = getattr(st, key, None)
            if target is None:
                continue
            first = self.start[{"until_q": "q", "until_stress_axial": "s1", "until_p": "p"}[key]]
            side = 1.0 if target >= first else -1.0
            if (now - target) * side >= 0:
                self._end(key.removeprefix("until_"))
                return True
        return False

    def _ru(self, m: dict) -> float:
        """ru = u/p0 (p0 the mean stress the stage started at)."""
        return (self.start["s3"] - m["s3"]) / max(self.start["p"], 1e-300)

    def _cyclic_reversal(self, st: StageSpec, m: dict) -> None:
        start = self.start
        if st.until_double_amplitude_strain is not None and \
                abs(m["strain"] - start["last_reversal_strain"]) >= st.until_double_amplitude_strain:
            self._end("double amplitude strain")
            return
        if st.q_amplitude is not None:
            q_turn = start["q"] + start["direction"] * st.q_amplitude
            if (m["q"] - q_turn) * start["direction"] >= -Q_TURN * st.q_amplitude:
                self._reverse(m)

    def _reverse(self, m: dict) -> None:
        """A reversal of the cyclic platens; the stage ends at its cycles' last one."""
        st, start = self.stage, self.start
        start["reversals"] += 1
        start["last_reversal_strain"] = m["strain"]
        start["turns"].append([m["strain"], m["q"], self._ru(m) if self.undrained() else 0.0])
        self.test.record()  # a row at every turning point, which the loops' amplitudes are read from
        if st.cycles is not None and start["reversals"] >= 2 * st.cycles:
            self._end("cycles")
            return
        start["direction"] = -start["direction"]  # (a strain amplitude's next turn: the centre's other side)

    def _set_platens(self, sim: Simulation, v: float) -> None:
        """Platens closing at v [m/s] (negative: opening): half each, or the top one at v."""
        w = sim.walls
        lo, hi = w.index("z-"), w.index("z+")
        if self.test.spec.loading == "both":
            w.vel[lo], w.vel[hi] = w.side[lo] * 0.5 * v, w.side[hi] * 0.5 * v
        else:
            w.vel[lo], w.vel[hi] = 0.0, w.side[hi] * v

    def _stress_targets(self, st: StageSpec, m: dict) -> dict[str, float]:
        """The servo targets {axis: σ*} of a stress-controlled stage at this time [Pa]."""
        start = self.start
        if st.type == "isotropic":
            mean = st.mean_stress if st.mean_stress is not None else self.test.spec.confining_stress
            final = dict(x=mean, y=mean, z=mean)
        elif st.type == "anisotropic":
            final = dict(x=st.stress_ratio * st.axial_stress, y=st.stress_ratio * st.axial_stress, z=st.axial_stress)
        else:
            final = dict(z=st.axial_stress)
        first = dict(x=start["sx"], y=start["sy"], z=start["s1"])
        change = max(abs(final[a] - first[a]) for a in final)
        f = 1.0 if st.stress_rate is None or change == 0 else min(1.0, st.stress_rate * (m["time"] - start["time"]) / change)
        targets = {a: first[a] + f * (final[a] - first[a]) for a in final}
        targets["ramp"] = f
        return targets

    def _targets_reached(self, sim: Simulation, st: StageSpec, m: dict, targets: dict) -> bool:
        """Set the servo's targets; True when the ramp is done, every servo wall is within the
        tolerance and the unbalanced force below until_unbalanced."""
        lateral = self._lateral_targets(st, m) if st.type in ("drained", "oedometer") else \
            {a: targets[a] for a in ("x", "y") if a in targets}
        axes = {**lateral, "z": targets["z"]}
        self._apply_servo(sim, axes)
        if targets["ramp"] < 1.0:
            return False
        s = wall_stresses(sim)
        for k, target in self.servo.targets.items():
            if abs(s[k] / target - 1.0) > st.tolerance:
                return False
        return sim.unbalanced_force() < st.until_unbalanced

    def _apply_servo(self, sim: Simulation, axes: dict[str, float]) -> None:
        w = sim.walls
        for a, target in axes.items():
            for k in axis_walls(w, a):
                if k in self.servo.targets:
                    self.servo.targets[k] = target
        self.servo(sim)

    def _lateral_targets(self, st: StageSpec, m: dict) -> dict[str, float]:
        """{axis: σ*} of the lateral walls of a drained stage on its path (see config.stages)."""
        start = self.start
        if st.type == "oedometer":
            return {}
        if st.type == "cyclic" or st.path == "constant_sigma3":
            s3 = st.confining_stress if st.confining_stress is not None else start["s3"]
        elif st.path == "constant_p":
            s3 = (3 * start["p"] - m["s1"]) / 2
        else:
            k = 1.0 / st.dq_dp
            s3 = (start["p"] - m["s1"] / 3 + (m["s1"] - start["q"]) * k) / (2.0 / 3.0 + k)
        if not s3 > 0:
            raise SimulationError(f"stage {self.index + 1} ({st.type}, path {st.path}) asks the lateral walls for "
                                  f"σ3 = {s3 / 1e3:.4g} kPa at σ1 = {m['s1'] / 1e3:.4g} kPa: the path leaves "
                                  f"compression (end it earlier with until_q or until_axial_strain)")
        targets = dict(x=s3)
        if self.test.spec.type == "triaxial":
            targets["y"] = s3
        elif self.test.spec.type == "true_triaxial":
            targets["y"] = self.test.spec.stress_y
        return targets

    def _lateral(self, sim: Simulation, st: StageSpec, m: dict, v: float) -> None:
        """Set the lateral walls' speeds (stress-controlled stages set them with the platens; an
        oedometer's stay at rest, stopped when the stage began)."""
        if not self._is_strain_controlled() or st.type == "oedometer":
            return
        if self.undrained():
            self._constant_volume(sim, m, v)
        else:  # drained, cyclic drained: the servo along the path (plane strain: its y walls stay at rest)
            self._apply_servo(sim, self._lateral_targets(st, m))

    def _constant_volume(self, sim: Simulation, m: dict, v: float) -> None:
        """Lateral speeds that bring the box back to the stage's start volume after the next
        interval, the platens closing at v (see the module doc)."""
        w, span = sim.walls, self.every * sim.dt
        h_next = m["h"] - v * span
        area = self.start["volume"] / h_next
        if w.cylinder is not None:
            w.vel[w.cylinder] = (math.sqrt(area / math.pi) - w.pos[w.cylinder]) / span
            return
        if self.test.spec.type == "plane_strain":
            sizes = dict(x=area / m["d"], y=m["d"])
        else:
            scale = math.sqrt(area / (m["w"] * m["d"]))
            sizes = dict(x=m["w"] * scale, y=m["d"] * scale)
        for a, now in (("x", m["w"]), ("y", m["d"])):
            for name in AXIS_WALLS[a]:
                k = w.index(name)
                w.vel[k] = -w.side[k] * 0.5 * (sizes[a] - now) / span

    # --- between pieces
    def next_stage(self, sim: Simulation) -> None:
        """After a stage has ended: start the next one, or finish the test."""
        self.log.append(self._entry(self.end_reason))
        if self.index + 1 < len(self.stages):
            self.begin(sim, self.index + 1)
        else:
            self.finished = True
            self._stop_walls(sim)

    def _entry(self, end_reason: str) -> dict:
        st = self.stage
        return dict(number=self.index + 1, type=st.type, name=st.label(self.index + 1),
                    end_reason=end_reason, direction=self.start["direction"],
                    drained=not self.undrained(), cycles=self.start["reversals"] / 2,
                    turns=list(self.start["turns"]), start_step=self.start["step"])

    def stages_so_far(self, why_stopped: str) -> list[dict]:
        """The log, and the stage that was running when the test stopped (ended by
        ``why_stopped``, e.g. the axial strain guard or an error), so that no stage run is left
        out of the results."""
        if self.finished:
            return list(self.log)
        return [*self.log, self._entry(self.end_reason if self.ended else f"{STOPPED_BY_TEST}{why_stopped}")]

    def state(self) -> dict:
        """The controller's state for a checkpoint (JSON data)."""
        servo = {} if self.servo is None else dict(integral={str(k): v for k, v in self.servo.integral.items()},
                                                   last_time=self.servo.last_time,
                                                   targets={str(k): v for k, v in self.servo.targets.items()})
        return dict(index=self.index, start=self.start, ended=self.ended, finished=self.finished,
                    end_reason=self.end_reason, servo=servo, log=self.log)

    def restore(self, sim: Simulation, state: dict) -> None:
        """Take up ``state()`` of a checkpoint (the walls' speeds come with the simulation)."""
        self.index = int(state["index"])
        self.start = dict(state["start"])
        self.ended, self.finished = bool(state["ended"]), bool(state["finished"])
        self.end_reason = state.get("end_reason", "")
        self.log = list(state.get("log", []))
        self.servo = None if self.finished else self._make_servo(sim)
        if self.servo is not None and state["servo"]:
            self.servo.integral = {int(k): float(v) for k, v in state["servo"]["integral"].items()}
            self.servo.last_time = state["servo"]["last_time"]
            for k, v in state["servo"]["targets"].items():
                self.servo.targets[int(k)] = float(v)
