"""Compression tests with rigid walls: triaxial, plane strain, true triaxial.

The sample's z walls are the platens. They move at the constant speed v = ε̇·h0 (ε̇ the axial
strain rate of the initial height h0): each at v/2 towards the other ("both", the default) or the
top one at v ("top"). The lateral walls are frictionless and servo-controlled to their stress
(triaxial: x and y at σ3; plane strain: x at σ3, y fixed so that ε2 = 0; true triaxial: x at σ3,
y at σ2). The platens' friction is the particle friction ("rough"), zero ("frictionless") or an
angle. The test stops at the axial strain limit, a drop of q below its peak, or a wall-clock limit.

Each history row is measured from the walls (compression positive, engineering strains):

    ε1 = (h0 − h)/h0,  εx = (w0 − w)/w0,  εy = (d0 − d)/d0,  εv = 1 − V/V0
    σ on a wall = |F·n| / (current area between the other walls);  σ1 = (σtop + σbottom)/2
    q = σ1 − σ3,  p = (σ1 + σx + σy)/3,  sin φmob = (σ1 − σ3)/(σ1 + σ3)
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..config import STRESS_PER_YOUNG, TestSpec
from ..config import check_test_steps as check_steps
from ..config import dt_factor_for
from ..engine.model import GRAIN_MATERIAL, Material
from ..engine.simulation import Simulation, critical_time_step
from ..engine.state import first_non_finite, wall_distances
from ..errors import SimulationError, SpecError
from ..engine.bodies import solid_volume
from .boundaries import Boundary, RigidBoundary, lateral_walls, make_boundary
from .compaction import wall_stresses
from .servo import StiffnessServo, WallStressServo
from .stages import StageControl

SERVO_EVERY = 10  # steps between two updates of the lateral walls' speeds (and of a staged test's walls)
STAGE_CONTROL = "stage control"  # the name of a staged test's controller, which keys its trigger in checkpoints
FAR_FROM_CONFINING = 2.0  # a sample's lateral stress this many times above or below σ3 is far from it

HISTORY_COLUMNS = (
    ("step", "-", "time step counter since the start of the test"),
    ("time", "s", "time since the start of the test"),
    ("axial_strain", "-", "ε1 = (h0 − h)/h0"),
    ("strain_x", "-", "εx = (w0 − w)/w0 (flexible boundaries: w = V/(d·h))"),
    ("strain_y", "-", "εy = (d0 − d)/d0"),
    ("volumetric_strain", "-", "εv = 1 − V/V0 (compression positive; V enclosed by the walls or the membrane)"),
    ("stress_top", "Pa", "stress on the top platen (z+), on the mean cross-section V/h"),
    ("stress_bottom", "Pa", "stress on the bottom platen (z−)"),
    ("stress_axial", "Pa", "σ1 = mean of top and bottom"),
    ("platen_difference", "Pa", "σtop − σbottom"),
    ("stress_x", "Pa", "mean stress on the x walls"),
    ("stress_y", "Pa", "mean stress on the y walls"),
    ("sigma3", "Pa", "minor principal stress: the x walls' (mean lateral stress in a triaxial test)"),
    ("q", "Pa", "deviatoric stress σ1 − σ3"),
    ("p", "Pa", "mean stress (σ1 + σx + σy)/3"),
    ("friction_mobilized", "degree", "asin((σ1 − σ3)/(σ1 + σ3))"),
    ("porosity", "-", "1 − particle volume / sample volume V"),
    ("void_ratio", "-", "porosity / (1 − porosity)"),
    ("coordination", "-", "contacts per particle, walls included"),
    ("unbalanced_force", "-", "mean |resultant| / mean |contact force|"),
    ("kinetic_energy", "J", "translational + rotational"),
    ("stage", "-", "the stage of a multi-stage test (1, 2, ...; 1 in a single-stage test)"),
    ("pore_pressure", "Pa", "u = σ3,0 − σ3 in an undrained stage (the total mean stress's change minus the effective "
                            "one's at a constant cell pressure; σ3,0 the stage's start); 0 in a drained one"),
)


@dataclass
class CompressionTest:
    """A test set up on a Simulation: its walls, reference sizes, platen speed and servo."""

    sim: Simulation
    spec: TestSpec
    size0: np.ndarray          # (w0, d0, h0) [m]
    platen_speed: float        # v = ε̇·h0 [m/s]
    servo: StiffnessServo | WallStressServo | None
    step0: int
    time0: float
    history: dict = field(default_factory=lambda: {name: [] for name, _, _ in HISTORY_COLUMNS})
    boundary: Boundary = field(default_factory=RigidBoundary)
    at_end: list = field(default_factory=list)  # callables run when the test reaches its end
    start_stress: float = math.nan  # mean stress on the x walls when the test was set up [Pa] (0: no forces)
    warnings: list = field(default_factory=list)  # legal but doubtful settings, for the summary
    control: StageControl | None = None  # the stages of a multi-stage test (None: one compression)

    @property
    def walls(self):
        return self.sim.walls

    def axial_strain(self) -> float:
        w = self.walls
        h = w.pos[w.index("z+")] - w.pos[w.index("z-")]
        return (self.size0[2] - h) / self.size0[2]

    def measure(self) -> dict:
        """One history row (see the module doc)."""
        sim, w = self.sim, self.walls
        lateral = self.boundary.lateral(sim)
        if not lateral.volume > 0:  # a membrane turned inside out, or flown apart
            raise SimulationError(f"the sample's volume is {lateral.volume:.3g} m³: the {self.boundary.name} boundary "
                                  f"is unstable ({advice(self, 'or raise test.membrane.stiffness')})",
                                  step=sim.step - self.step0)
        size = lateral.size
        s = wall_stresses(sim, size)
        top, bottom = s[w.index("z+")], s[w.index("z-")]
        sx, sy = lateral.stress_x, lateral.stress_y
        s1 = 0.5 * (top + bottom)
        s3 = 0.5 * (sx + sy) if self.spec.type == "triaxial" else sx
        strains = (self.size0 - size) / self.size0
        porosity = 1.0 - solid_volume(sim.spheres, sim.clumps) / lateral.volume
        ratio = (s1 - s3) / (s1 + s3) if s1 + s3 > 0 else math.nan
        return dict(step=sim.step - self.step0, time=sim.time - self.time0, axial_strain=strains[2],
                    strain_x=strains[0], strain_y=strains[1],
                    volumetric_strain=1.0 - lateral.volume / self.boundary.volume0,
                    stress_top=top, stress_bottom=bottom, stress_axial=s1, platen_difference=top - bottom,
                    stress_x=sx, stress_y=sy, sigma3=s3, q=s1 - s3, p=(s1 + sx + sy) / 3,
                    friction_mobilized=math.degrees(math.asin(max(-1.0, min(1.0, ratio)))) if math.isfinite(ratio) else math.nan,
                    porosity=porosity, void_ratio=porosity / (1 - porosity) if porosity < 1 else math.inf,
                    coordination=sim.coordination_number(),
                    unbalanced_force=sim.unbalanced_force(), kinetic_energy=sim.kinetic_energy(),
                    stage=1 if self.control is None else self.control.index + 1,
                    pore_pressure=0.0 if self.control is None else self.control.pore_pressure(s3))

    def record(self, sim: Simulation | None = None) -> None:
        """Append a history row (once per step: the final row may fall on a recording step)."""
        if self.history["step"] and self.history["step"][-1] == self.sim.step - self.step0:
            return
        for key, value in self.measure().items():
            self.history[key].append(float(value))

    def history_arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=np.float64) for k, v in self.history.items()}


def platen_material(spec: TestSpec, particle_friction: float, walls: Material) -> Material:
    """The platens' material: the walls' stiffness with the test's platen friction."""
    if spec.platen_friction == "rough":
        friction = particle_friction
    elif spec.platen_friction == "frictionless":
        friction = 0.0
    else:
        friction = float(spec.platen_friction)
    return Material(walls.young, walls.poisson, friction, walls.density, "platens")


def setup_test(sim: Simulation, spec: TestSpec) -> CompressionTest:
    """Turn a prepared sample into a compression test (see the module doc)."""
    w = sim.walls
    cylinder = w.cylinder is not None
    if not (w.count == 6 and not cylinder) and not (w.count == 3 and cylinder):
        raise SpecError("sample", f"{w.count} walls", "a sample between six walls (x-, x+, y-, y+, z-, z+) or in a "
                                                      "cylinder between two platens (r, z-, z+)")
    check_cylinder_test(spec, cylinder)
    set_test_elasticity(sim, spec)
    check_stresses(sim, spec)
    stresses = wall_stresses(sim)
    sides = lateral_walls(w)
    start_stress = float(np.mean([stresses[w.index(name)] for name in sides if name[0] in "xr"]))
    mats = sim.materials.materials
    if spec.particle_friction_deg is not None:
        sim.materials.set_friction(GRAIN_MATERIAL, spec.particle_friction_deg)
    if spec.rolling_friction is not None:
        sim.materials.rolling = dataclasses.replace(sim.materials.rolling, rolling_friction=spec.rolling_friction)
    particle_friction = sim.materials.materials[GRAIN_MATERIAL].friction_deg
    wall_material = mats[int(w.material[w.index(sides[0])])]
    lateral = Material(wall_material.young, wall_material.poisson, 0.0, wall_material.density, "lateral walls")
    platens = platen_material(spec, particle_friction, wall_material)
    table = [mats[GRAIN_MATERIAL], lateral, platens]
    sim.materials = sim.materials.with_materials(table)
    for name in sides:
        w.material[w.index(name)] = 1
    for name in ("z-", "z+"):
        w.material[w.index(name)] = 2
    # density scaling and the time step
    if spec.density_scaling != 1.0:
        for body in (sim.spheres, sim.clumps):
            body.mass *= spec.density_scaling
            body.inertia *= spec.density_scaling
        sim.clumps.angmom *= spec.density_scaling
    sim.dt_critical = critical_time_step(sim.spheres, sim.materials)
    sim.dt = dt_factor_for(spec.dt_factor, sim.materials.contact) * sim.dt_critical if spec.dt is None else spec.dt
    if sim.dt > sim.dt_critical and not spec.allow_supercritical_dt:
        raise SpecError("test.dt", sim.dt, f"at most the critical time step {sim.dt_critical:.4g} s (P-wave estimate "
                                           f"min r·sqrt(ρ/E)); set test.allow_supercritical_dt = true only to test the "
                                           f"instability guard")
    warnings = time_step_warnings(sim, spec)
    sim.damping = spec.damping
    box = w.extent()  # (before install, which parks the walls a flexible boundary replaces)
    boundary = make_boundary(spec, cylinder=sim.walls.cylinder is not None)
    boundary.install(sim, spec)
    size0 = boundary.start_size(sim, box)
    v = spec.strain_rate * size0[2]
    w.vel[:] = 0.0
    if spec.stages:
        test = CompressionTest(sim=sim, spec=spec, size0=size0, platen_speed=v, servo=None, step0=sim.step,
                               time0=sim.time, boundary=boundary, start_stress=start_stress)
        test.control = StageControl(test, spec.stages, SERVO_EVERY)
        sim.add_updater(test.control, every=SERVO_EVERY, name=STAGE_CONTROL)
        test.control.begin(sim, 0)
        test.warnings = warnings
        return test
    if spec.loading == "both":
        w.vel[w.index("z-")] = 0.5 * v
        w.vel[w.index("z+")] = -0.5 * v
    else:
        w.vel[w.index("z+")] = -v
    servo = _servo(sim, spec, v, boundary)
    if servo is not None:
        sim.add_updater(servo, every=SERVO_EVERY, name="lateral servo")
    test = CompressionTest(sim=sim, spec=spec, size0=size0, platen_speed=v, servo=servo, step0=sim.step, time0=sim.time,
                           boundary=boundary, start_stress=start_stress)
    check_test_steps(test)
    test.warnings = warnings + stress_warnings(test)
    return test


def check_cylinder_test(spec: TestSpec, cylinder: bool) -> None:
    """Refuse (SpecError) a test a cylindrical sample cannot run: only a triaxial test (its radial
    stress is σ2 = σ3), single- or multi-stage."""
    if cylinder and spec.type != "triaxial":
        raise SpecError("test.type", spec.type, "'triaxial' on a cylindrical sample (its radial stress is both "
                                                "σ2 and σ3: plane strain and true triaxial tests need a box)")


def set_test_elasticity(sim: Simulation, spec: TestSpec) -> None:
    """Give the grains the test's young and poisson where the spec names them (test.young,
    test.poisson): every contact's stiffness is the new one from the next step on (kn = E·r for
    equal spheres under the linear law, Yade's series 2·E1·r1·E2·r2/(E1·r1 + E2·r2) in general);
    the stored shear forces are kept. The walls keep their material."""
    if spec.young is None and spec.poisson is None:
        return
    m = sim.materials.materials[GRAIN_MATERIAL]
    grains = dataclasses.replace(m, young=m.young if spec.young is None else spec.young,
                                 poisson=m.poisson if spec.poisson is None else spec.poisson)
    table = list(sim.materials.materials)
    table[GRAIN_MATERIAL] = grains
    sim.set_elastic_materials(sim.materials.with_materials(table))


def check_stresses(sim: Simulation, spec: TestSpec) -> None:
    """Refuse (SpecError) a confining stress or σ2 above the particles' young/STRESS_PER_YOUNG
    (a sample file's particles; the spec checks it already where it names the material)."""
    young = sim.materials.materials[GRAIN_MATERIAL].young
    for key, stress in (("test.confining_stress", spec.confining_stress), ("test.stress_y", spec.stress_y)):
        if stress is not None and stress > young / STRESS_PER_YOUNG:
            raise SpecError(key, stress, f"at most the particles' young/{STRESS_PER_YOUNG} = "
                                         f"{young / STRESS_PER_YOUNG:.4g} Pa (E = {young:.4g} Pa): above it the "
                                         f"particles overlap by several per cent of their radius")


def check_test_steps(test: CompressionTest) -> None:
    """Refuse (SpecError on test.strain_rate) a test that needs more than MAX_TEST_STEPS steps to
    reach test.max_axial_strain at its strain rate and time step."""
    spec, dt = test.spec, test.sim.dt
    check_steps(spec.max_axial_strain, spec.strain_rate, dt, f"at the time step {dt:.4g} s",
                " (or a larger test.density_scaling, which raises the time step)")


def time_step_warnings(sim: Simulation, spec: TestSpec) -> list[str]:
    """The warning of a time step above the critical one (allowed by test.allow_supercritical_dt)."""
    if sim.dt <= sim.dt_critical:
        return []
    return [f"test.dt = {sim.dt:.4g} s is {sim.dt / sim.dt_critical:.3g}× the critical time step {sim.dt_critical:.4g} s "
            f"(allowed by test.allow_supercritical_dt = true): the explicit integration is unstable and the results "
            f"are not those of the material"]


def stress_warnings(test: CompressionTest) -> list[str]:
    """The warning of a sample whose lateral stress at the start is far from the confining stress."""
    note = far_from_confining(test)
    return [note] if note else []


def far_from_confining(test: CompressionTest) -> str:
    """What to say when the sample's stress on the x walls at the start of the test is more than
    FAR_FROM_CONFINING times above or below test.confining_stress ('' when it is not, or when
    the sample came without forces)."""
    s0, s3 = test.start_stress, test.spec.confining_stress
    if not (s0 > 0 and math.isfinite(s0)) or 1 / FAR_FROM_CONFINING <= s0 / s3 <= FAR_FROM_CONFINING:
        return ""
    servo = (" (which the stiffness servo may not do stably), or use test.servo = 'spec'"
             if test.spec.servo == "stiffness" else "")
    return (f"the sample's stress at the start of the test ({s0 / 1e3:.4g} kPa) is {max(s0 / s3, s3 / s0):.3g} times "
            f"{'above' if s0 > s3 else 'below'} test.confining_stress ({s3 / 1e3:.4g} kPa): prepare the sample at the "
            f"test's stress (compaction.stress = {s3:g}) rather than have the lateral walls "
            f"{'unload' if s0 > s3 else 'load'} it{servo}")


def _servo(sim: Simulation, spec: TestSpec, platen_speed: float, boundary: Boundary):
    """The servo of the walls the boundary leaves to it (its reference speed is the platen
    speed), or None when no wall is servo-controlled."""
    targets = boundary.servo_targets(sim, spec)
    if not targets:
        return None
    if spec.servo == "spec":
        return WallStressServo(targets, reference_speed=platen_speed, gain=spec.servo_gain, extent=boundary.extent)
    return StiffnessServo(targets, reference_speed=platen_speed, extent=boundary.extent)


def steps_per_strain(test: CompressionTest, strain: float) -> int:
    """Steps for the platens to compress the sample by ``strain`` (at least 1)."""
    return max(1, int(round(strain * test.size0[2] / (test.platen_speed * test.sim.dt))))


def attach_recorders(test: CompressionTest, every_steps: int, every_strain: float) -> None:
    """Record a row now (after one step for a sample loaded without forces) and from then on
    every ``every_steps`` steps and every ``every_strain`` of axial strain."""
    sim = test.sim
    if not np.any(sim.walls.force) or (sim.membrane.node_count and not np.any(sim.membrane.tri_force)):
        sim.run(1)  # a sample loaded without forces (a packing file): measure after the first step
    test.record()
    _add_recorder(test, every_steps, every_strain)


def _add_recorder(test: CompressionTest, every_steps: int, every_strain: float) -> None:
    test.sim.add_writer(test.record, every_steps, steps_per_strain(test, every_strain), name=HISTORY_WRITER)


HISTORY_WRITER = "history"  # the name of the recorder, which keys its trigger in checkpoints


def attach_snapshots(test: CompressionTest, path: Path, every_strain: float, resume_step: int | None = None,
                     next_due: int | None = None) -> None:
    """Write a particle snapshot (io.snapshots) now and at every ``every_strain`` of axial strain
    into ``path``. On a resume (``resume_step``: the checkpoint's test step, ``next_due``: the
    simulation step of the next snapshot, from the checkpoint) the snapshots after it are dropped
    first."""
    from ..io.snapshots import drop_snapshots_after, write_snapshot

    sim = test.sim
    counter = {"index": 0, "step": None}

    def snapshot(_sim=None):
        try:
            stress = wall_stresses(sim, test.boundary.extent(sim))  # as the history measures it
            write_snapshot(path, sim, counter["index"], sim.step - test.step0, sim.time - test.time0,
                           test.axial_strain(), wall_stress=stress)
        except OSError as exc:  # (a full disk, a folder no longer writable): the run stops, its record stays
            raise SimulationError(f"{exc.strerror or exc} writing snapshot {counter['index']} into {path}; the "
                                  f"snapshots before it are kept", step=sim.step) from None  # (engine_error: the test's)
        counter["index"] += 1
        counter["step"] = sim.step

    def final():
        if counter["step"] != sim.step:
            snapshot()

    test.at_end.append(final)

    every = steps_per_strain(test, every_strain)
    if resume_step is None:
        path.unlink(missing_ok=True)
        snapshot()
        sim.add_writer(snapshot, every, name=SNAPSHOT_WRITER)
    else:
        counter["index"] = drop_snapshots_after(path, resume_step)
        sim.add_writer(snapshot, every, name=SNAPSHOT_WRITER).trigger.restore(next_due)


SNAPSHOT_WRITER = "snapshots"


def checkpoint_state(test: CompressionTest) -> dict:
    """What a checkpoint needs besides the Simulation to continue the test exactly (JSON data)."""
    servo = test.servo
    servo_state = {}
    if isinstance(servo, StiffnessServo):
        servo_state = dict(integral={str(w): v for w, v in servo.integral.items()}, last_time=servo.last_time)
    return dict(size0=test.size0.tolist(), platen_speed=test.platen_speed, step0=test.step0, time0=test.time0,
                start_stress=test.start_stress, history=test.history, servo=servo_state, boundary=test.boundary.state(),
                operations={op.name: op.trigger.state() for op in test.sim.operations()},
                stages=None if test.control is None else test.control.state())


def operation_states(state: dict) -> dict:
    """The triggers' states of a checkpoint_state by operation name (those of a checkpoint written
    before the recorder was one writer: its two updaters' steps as the history writer's)."""
    if "operations" in state:
        return state["operations"]
    old = dict(state.get("updaters", {}))
    if "recorder (steps)" in old and "recorder (strain)" in old:
        old[HISTORY_WRITER] = [old.pop("recorder (steps)"), old.pop("recorder (strain)")]
    return old


def resume_test(sim: Simulation, spec: TestSpec, state: dict, every_steps: int, every_strain: float) -> CompressionTest:
    """The test of a checkpoint: ``sim`` restored by load_state, ``state`` from checkpoint_state, the
    recorders at the original run's intervals (``every_steps``, ``every_strain``)."""
    size0 = np.array(state["size0"])
    boundary = make_boundary(spec, cylinder=sim.walls.cylinder is not None)
    boundary.restore(sim, spec, state.get("boundary", dict(volume0=float(np.prod(size0)))))
    servo = _servo(sim, spec, state["platen_speed"], boundary)
    if isinstance(servo, StiffnessServo) and state["servo"]:
        servo.integral = {int(w): float(v) for w, v in state["servo"]["integral"].items()}
        servo.last_time = state["servo"]["last_time"]
    test = CompressionTest(sim=sim, spec=spec, size0=size0, platen_speed=float(state["platen_speed"]), servo=servo,
                           step0=int(state["step0"]), time0=float(state["time0"]),
                           history=_history_of(state["history"]), boundary=boundary,
                           start_stress=float(state.get("start_stress", math.nan)))
    if servo is not None and not spec.stages:
        sim.add_updater(servo, every=SERVO_EVERY, name="lateral servo")
    if spec.stages:
        test.servo = None
        test.control = StageControl(test, spec.stages, SERVO_EVERY)
        test.control.restore(sim, state["stages"])
        sim.add_updater(test.control, every=SERVO_EVERY, name=STAGE_CONTROL)
    _add_recorder(test, every_steps, every_strain)
    saved = operation_states(state)
    for op in sim.operations():  # when each is next due comes from the checkpoint
        if op.name in saved:
            op.trigger.restore(saved[op.name])
    return test


def _history_of(saved: dict) -> dict:
    """A checkpoint's history as lists, with the columns an older version did not record (stage,
    pore_pressure) filled with their single-stage values."""
    history = {k: list(v) for k, v in saved.items()}
    rows = len(history.get("step", []))
    for name, value in (("stage", 1.0), ("pore_pressure", 0.0)):
        history.setdefault(name, [value] * rows)
    return history


def check_stability(test: CompressionTest) -> None:
    """Stop a run that went wrong, with what happened, when (the test's step), and what to change
    (SimulationError): non-finite values, particles that left the sample, or a kinetic energy
    above ten times the energy stored in the contacts (a quasi-static test keeps it a small
    fraction of it)."""
    sim = test.sim
    step = sim.step - test.step0
    bad = first_non_finite(sim.spheres)
    if bad is not None:
        raise SimulationError(f"sphere {sim.spheres.ids[bad[1]]} has a non-finite {bad[0]}: the run is unstable "
                              f"({advice(test)})", step=step)
    w = sim.walls
    s = sim.spheres
    for k in range(w.count):
        out = np.flatnonzero(wall_distances(s.pos, w, k) + s.radius < 0)
        if out.size:
            name = "r (the cylinder)" if w.is_cylinder(k) else f"{'xyz'[w.axis[k]]}{'-' if w.side[k] > 0 else '+'}"
            raise SimulationError(f"sphere {s.ids[out[0]]} left the sample through wall {name} (the run is "
                                  f"unstable: {advice(test, 'or lower test.strain_rate')})", step=step)
    escaped = test.boundary.escaped(sim)
    if escaped:
        raise SimulationError(f"{escaped} sphere(s) passed through the membrane (the run is unstable: "
                              f"{advice(test, 'or raise test.membrane.stiffness, or lower test.membrane.edge_length')})",
                              step=step)
    if len(test.history["step"]) < 2:
        return
    kinetic = sim.kinetic_energy()
    elastic = sim.elastic_energy() if kinetic > 0 else 0.0
    if elastic > 0 and kinetic > 10 * elastic:
        quasi_static = "" if far_from_confining(test) else " or far from quasi-static (lower test.strain_rate)"
        raise SimulationError(f"the kinetic energy ({kinetic:.3g} J) is more than ten times the elastic energy in "
                              f"the contacts ({elastic:.3g} J): the run is unstable ({advice(test)}){quasi_static}",
                              step=step)


def advice(test: CompressionTest, more: str = "") -> str:
    """What to change when the guard stops the test: for a sample far from the confining stress,
    its preparation (a smaller time step or strain rate does not help then: ``more`` is left
    out); a time step above the critical one; else the time step or the density scaling."""
    sim = test.sim
    parts = []
    far = far_from_confining(test)
    if far:
        parts.append(far)
    if sim.dt > sim.dt_critical:
        parts.append(f"the time step {sim.dt:.3g} s is above the critical step {sim.dt_critical:.3g} s: lower test.dt "
                     f"or test.dt_factor")
    if not parts:
        parts.append("lower test.dt_factor (or test.dt), or raise test.density_scaling")
    if more and not far:
        parts.append(more)
    return "; ".join(parts)


def engine_error(test: CompressionTest, exc: SimulationError) -> SimulationError:
    """An error of the engine during the test, with the test's step instead of the simulation's
    (which counts the preparation too) and, for a sample far from σ3, what to change."""
    step = None if exc.step is None else exc.step - test.step0
    far = far_from_confining(test)
    return SimulationError(f"{exc.message} ({far})" if far else exc.message, step=step)


def run_test(test: CompressionTest, chunk: int, progress: Callable[[dict], None] | None = None,
             between: Callable[[CompressionTest], bool] | None = None) -> str:
    """Run ``test`` to its stop criterion in pieces of ``chunk`` steps; after each piece the
    stability check, ``progress(info)``, the stop criteria and ``between(test)``, which returns
    True to stop now (an interruption). Returns why it stopped ("axial strain", "peak drop",
    "wall clock", "interrupted"). On a SimulationError the last state is recorded (if it can be)
    and the error re-raised."""
    sim, spec = test.sim, test.spec
    control = test.control
    end_steps = steps_per_strain(test, spec.max_axial_strain) if control is None else None
    t0 = time.perf_counter()
    done0 = sim.step - test.step0
    done = done0
    reason = "axial strain" if control is None else "stages"
    try:
        while (done < end_steps) if control is None else not control.finished:
            try:
                if control is not None and control.ended:  # (between pieces: a checkpoint holds one stage)
                    test.record()
                    control.next_stage(sim)
                    continue
                sim.run(chunk if control is not None else min(chunk, end_steps - done))
            except SimulationError as exc:
                raise engine_error(test, exc) from None
            done = sim.step - test.step0
            check_stability(test)
            q = test.history["q"]
            if progress is not None:
                progress(dict(axial_strain=test.axial_strain(), q=q[-1] if q else math.nan,
                              friction=test.history["friction_mobilized"][-1] if q else math.nan,
                              steps=done - done0, end_steps=end_steps, seconds=time.perf_counter() - t0,
                              stage=None if control is None else
                              f"{control.index + 1}/{len(control.stages)} ({control.stage.type})"))
            if spec.stop_peak_drop is not None and q and q[-1] < (1 - spec.stop_peak_drop) * max(q) and max(q) > 0:
                reason = "peak drop"
                break
            if control is not None and abs(test.axial_strain()) > spec.max_axial_strain:
                reason = "axial strain"
                break
            if spec.max_seconds is not None and time.perf_counter() - t0 > spec.max_seconds:
                reason = "wall clock"
                break
            if between is not None and between(test):
                return "interrupted"
    except SimulationError:
        try:
            test.record()
        except Exception:  # the state may be unusable; what was recorded stays
            pass
        raise
    test.record()
    for fn in test.at_end:
        fn()
    return reason
