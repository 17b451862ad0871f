"""The run spec: the sample, the test and its boundary, what is recorded and the output."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal, Optional, Union

from pydantic import Field, StrictBool, model_validator

from .base import (Angle, DT_FACTOR_HELP, Damping, DtFactor, Fraction, Int, MAX_TEST_STEPS, Num, Positive,
                   STRESS_PER_YOUNG, Steps, Stress, _Spec, _fmt, _stress_below_young, _validate, check_test_steps,
                   dt_factor_for, load_toml)
from ..engine.model import critical_step
from ..errors import SpecError
from .preparation import MaterialSpec, PreparationSpec
from .stages import StageSpec


class SampleSpec(_Spec):
    """Where the sample comes from: a sample file, a preparation that is run first, or an
    "x y z r" packing file (e.g. from Yade) of spheres between the walls of its "# box" line."""

    file: Optional[str] = Field(None, description="sample file written by `granulab prepare` (relative to the spec file)")
    prepare: Optional[PreparationSpec] = Field(None, description="prepare this sample first (tables of a preparation spec)")
    packing: Optional[str] = Field(None, description="'x y z r' packing file with a '# box' line (relative to the spec file)")
    material: MaterialSpec = Field(MaterialSpec(), description="the particles' material for a packing file")

    @model_validator(mode="after")
    def _one_source(self):
        given = [k for k in ("file", "packing", "prepare") if getattr(self, k) is not None]
        if not given:
            raise ValueError("one of sample.file, sample.packing or sample.prepare is needed")
        if len(given) > 1:
            raise ValueError(f"only one of sample.file, sample.packing and sample.prepare (got "
                             f"{' and '.join('sample.' + k for k in given)})")
        return self


class MembraneSpec(_Spec):
    """The flexible membrane (test.boundary = "membrane" or "sleeve").

    A triangulated sheet of nodes whose edges are springs, carrying the confining pressure
    (engine/membrane.py)."""

    stiffness: Positive = Field(400.0, description="axial stiffness k of every edge spring [N/m] (the sheet's 2-D "
                                                   "Young modulus is 2k/√3); or give young and thickness")
    young: Optional[Num(1e3, 1e11, unit="Pa")] = Field(
        None, description="the membrane's Young modulus E [Pa] (latex: about 1.4e6), with thickness: the edge springs' "
                          "k = √3/2·E·t, the sheet's 2-D modulus E·t (instead of stiffness)")
    thickness: Optional[Num(0, 0.1, lo_open=True, unit="m")] = Field(
        None, description="the membrane's thickness t [m] (latex: about 3e-4), with young")
    tension_only: StrictBool = Field(False, description="springs that resist only stretching")
    pressure: Optional[Literal["fixed", "follower"]] = Field(
        None, description="fixed: σ3 × the area projected on the face plane along the face normal (the "
                          "study's design, docs/reference_study.md); follower: σ3 × the current area, normal to the "
                          "current triangle; default: fixed for the x-face membranes, follower for the sleeve (the only one it takes)")
    edge_length: Optional[Num(0, 10, lo_open=True, unit="m")] = Field(None, description="mesh edge length [m] (default: the mean grain diameter)")
    margin: Optional[Num(0, 10, lo_open=True, unit="m")] = Field(None, description="how far the sheets extend beyond the sample on every side "
                                                         "[m] (default: 10 % of the sample height)")
    node_mass: Union[Literal["auto"], Positive] = Field(
        "auto", description="mass of a node [kg]; auto: twice the least mass whose contact oscillation with "
                            "three grains keeps the test's time step, m = 2·(3·kn_max + 6·k)·(dt/0.5)² (heavier "
                            "nodes hit the surface grains harder as they fall into the voids between them)")
    friction_deg: Angle = Field(0.0, description="sphere–membrane friction angle [degree] (frictionless by default)")
    seating_steps: Int(0, 1_000_000_000) = Field(
        5000, description="steps with the platens at rest before the test, for the membrane to settle on the "
                          "sample under the pressure (V0 is taken after them) [-]")
    update_every: Steps = Field(
        10, description="refresh the nodes' spring and pressure forces every this many steps [-] (the sphere "
                        "contacts on the nodes are computed every step): the springs are soft and the pressure's "
                        "magnitude is constant, so they change little in a few steps; 1: every step")
    damping: Damping = Field(
        0.95, description="Cundall damping ratio of the membrane nodes [-]: high, because the membrane's inertia is "
                         "not physics; it damps accelerations only, so it does not drag a membrane that follows the "
                         "sample")

    def pressure_mode(self, closed: bool) -> str:
        """The pressure mode of an x-face membrane (closed False) or of the sleeve."""
        return self.pressure or ("follower" if closed else "fixed")

    @model_validator(mode="after")
    def _stiffness_or_latex(self):
        given = [key for key in ("young", "thickness") if getattr(self, key) is not None]
        if len(given) == 1:
            other = "thickness" if given[0] == "young" else "young"
            raise SpecError(given[0], getattr(self, given[0]), f"a value with {other} too (the springs' k = √3/2·E·t)")
        if given and "stiffness" in self.model_fields_set:
            raise SpecError("stiffness", self.stiffness, "no value with young and thickness (give one or the other)")
        return self

    def edge_stiffness(self) -> float:
        """The edge springs' stiffness k [N/m]: stiffness, or √3/2·E·t of the membrane's young and
        thickness (an equilateral lattice of springs k is a sheet of 2-D modulus 2k/√3 = E·t)."""
        if self.young is not None:
            return math.sqrt(3.0) / 2.0 * self.young * self.thickness
        return self.stiffness


class EquivalentForceSpec(_Spec):
    """The equivalent-force flexible boundary (test.boundary = "equivalent_force").

    No lateral bodies: the outermost particles of each free lateral face carry σ × their share of
    its area."""

    every_steps: Steps = Field(10, description="update the loads on the outer particles every this many steps")
    cell_diameters: Positive = Field(1.0, description="face cell size in mean grain diameters [-]")
    depth_diameters: Positive = Field(
        0.5, description="depth δ below the outermost surface of a cell within which its particles share the cell's "
                         "load (weights tapering to zero at δ), in mean grain diameters [-]")
    seating_steps: Int(0, 1_000_000_000) = Field(
        5000, description="steps under the loads with the platens at rest before the test (V0 is taken after them)")


class TestSpec(_Spec):
    """The compression test (triaxial, plane strain, true triaxial); z is the loading axis.

    Compression is positive."""

    __test__ = False  # a spec, not a test class (pytest collects classes named Test*)

    type: Literal["triaxial", "plane_strain", "true_triaxial"] = Field(
        "triaxial", description="triaxial: σx = σy = confining; plane_strain: y walls fixed (ε2 = 0); "
                                "true_triaxial: σx, σy set apart")
    confining_stress: Stress = Field(200e3, description=f"σ3 on the servo-controlled lateral walls [Pa], at most the "
                                                        f"particles' young/{STRESS_PER_YOUNG}")
    stress_y: Optional[Stress] = Field(None, description=f"true triaxial: σ2 on the y walls [Pa] (x walls get the "
                                                         f"confining stress), at most the particles' young/{STRESS_PER_YOUNG}")
    strain_rate: Num(0, 1e3, lo_open=True, unit="1/s") = Field(
        0.5, description=f"axial strain rate of the platens [1/s] (of the initial height); the test may take at most "
                         f"{_fmt(MAX_TEST_STEPS)} steps to max_axial_strain")
    loading: Literal["both", "top"] = Field("both", description="both platens move at half the speed, or only the top one")
    platen_friction: Union[Literal["rough", "frictionless"], Angle] = Field(
        "frictionless", description="rough (= particle friction), frictionless, or an angle [degree]")
    particle_friction_deg: Optional[Angle] = Field(None, description="particle friction of the test [degree] (default: the sample's)")
    rolling_friction: Optional[Num(0, 10)] = Field(
        None, description="rolling resistance ηr of the test [-] (default: the sample's; see material.rolling_friction)")
    young: Optional[Num(1e3, 1e13, unit="Pa")] = Field(
        None, description="the grains' contact modulus E of the test [Pa] (default: the sample's; see material.young): "
                          "one sample prepared once, tested at several moduli, as a calibration does; the sample "
                          "then needs a first stage that brings it back to its stress under the new modulus "
                          "([[test.stages]] type = 'isotropic' or 'anisotropic')")
    poisson: Optional[Num(0, 1)] = Field(
        None, description="the grains' ks/kn ratio (linear) or Poisson's ratio (hertz_mindlin) of the test [-] "
                          "(default: the sample's; see material.poisson); needs a first stage as young does")
    damping: Damping = Field(0.03, description="Cundall damping ratio [-]")
    dt_factor: Optional[DtFactor] = Field(None, description=DT_FACTOR_HELP)
    dt: Optional[Num(0, 1, lo_open=True, unit="s")] = Field(
        None, description="time step [s] (default: dt_factor × the critical step)")
    allow_supercritical_dt: StrictBool = Field(
        False, description="let dt exceed the critical step (to see the instability guard work; the summary's "
                           "warnings say it)")
    density_scaling: Num(1, 1e8) = Field(1.0, description="density multiplier (raises the time step; reported) [-]")
    servo: Literal["stiffness", "spec"] = Field(
        "stiffness", description="lateral wall control: a stiffness-based PI servo (holds σ3 within 0.5 %), or the "
                                 "proportional law v = (1 − σ/σ*)·v_control, the wall speed proportional to the "
                                 "stress error (its error grows with the needed wall speed)")
    servo_gain: Num(0, 1e3, lo_open=True) = Field(10.0, description=(
        "servo = 'spec': v_control = share × gain × platen speed, where share is the sample's size along the "
        "wall's axis over the sum of its three sizes [-]"))
    max_axial_strain: Num(0, 0.9, lo_open=True, hi_open=True) = Field(0.10, description="stop at this axial strain [-]")
    stop_peak_drop: Optional[Fraction] = Field(
        None, description="also stop when q has fallen this fraction below its peak [-]")
    max_seconds: Optional[Num(0, None, lo_open=True, unit="s")] = Field(None, description="also stop after this wall-clock time [s]")
    boundary: Literal["rigid", "membrane", "sleeve", "equivalent_force"] = Field(
        "rigid", description="lateral boundary: rigid servo walls; membrane: membranes on the x faces and rigid "
                             "frictionless y walls (the study's design, docs/reference_study.md); sleeve: one membrane "
                             "around the four lateral faces (follower pressure); equivalent_force: σ3 × area on the grains near the "
                             "outer surface of the x faces (and of the y faces unless they are fixed walls), cell "
                             "by cell ([test.equivalent_force])")
    membrane: MembraneSpec = MembraneSpec()
    equivalent_force: EquivalentForceSpec = EquivalentForceSpec()
    stages: list[StageSpec] = Field(
        default_factory=list, description="a multi-stage test: its stages in order ([[test.stages]] tables; none: one "
                                          "drained compression at strain_rate to max_axial_strain, as without stages); "
                                          "max_axial_strain then only stops a test whose axial strain goes beyond it")

    @model_validator(mode="after")
    def _staged(self):
        if self.stages and self.boundary != "rigid":
            raise SpecError("boundary", self.boundary, "'rigid' in a test with test.stages (a staged test drives "
                                                       "all the walls, a box's six or a cylinder's three; the other "
                                                       "boundaries are for single-stage tests)")
        undrained = [k + 1 for k, st in enumerate(self.stages)
                     if st.type == "undrained" or (st.type == "cyclic" and st.drainage == "undrained")]
        if undrained and self.type == "true_triaxial":
            raise SpecError("type", self.type, f"'triaxial' or 'plane_strain' with the undrained "
                                               f"test.stages[{undrained[0]}] (its lateral walls keep the ratio w/d, "
                                               f"or d in plane strain)")
        elastic = [k for k in ("young", "poisson") if getattr(self, k) is not None]
        if elastic and not (self.stages and self.stages[0].type in ("isotropic", "anisotropic")):
            raise SpecError(elastic[0], getattr(self, elastic[0]),
                            f"only with a first [[test.stages]] of type 'isotropic' (or 'anisotropic'): test."
                            f"{elastic[0]} changes the grains' stiffness, which puts a prepared sample out of its "
                            f"stress, and that stage brings it back before the shearing")
        if self.stages and self.stop_peak_drop is not None:
            raise SpecError("stop_peak_drop", self.stop_peak_drop, "none in a test with test.stages (it is for a "
                                                                   "single-stage test): end a stage with its until_q")
        return self

    @model_validator(mode="after")
    def _stresses(self):
        if (self.type == "true_triaxial") != (self.stress_y is not None):
            allowed = "a stress [Pa]: test.type = 'true_triaxial' needs it" if self.stress_y is None else \
                f"none unless test.type = 'true_triaxial' (here {self.type!r})"
            raise SpecError("stress_y", self.stress_y, allowed)
        if self.boundary == "sleeve" and self.type != "triaxial":
            raise SpecError("type", self.type, "'triaxial' with test.boundary = 'sleeve' (the sleeve confines the "
                                               "y faces at σ3; another type needs rigid y walls: use 'membrane')")
        if self.boundary == "sleeve" and self.membrane.pressure == "fixed":
            raise SpecError("membrane.pressure", "fixed", "'follower' with test.boundary = 'sleeve' (a fixed "
                                                          "direction per face is not defined round its corners, "
                                                          "where the sleeve wraps from one face to the next)")
        return self


class RecordSpec(_Spec):
    """When the history is recorded (a row at either trigger)."""

    every_steps: Steps = Field(1000, description="a row every this many steps")
    every_strain: Num(0, 0.5, lo_open=True, hi_open=True) = Field(0.0025, description="and at every this much axial strain [-]")
    snapshots: StrictBool = Field(True, description="write particle snapshots (positions, rotations, contacts) to snapshots.h5")
    snapshot_every_strain: Num(0, 0.5, lo_open=True, hi_open=True) = Field(
        0.0025, description="a particle snapshot at every this much axial strain [-]")


class OutputSpec(_Spec):
    """Where the results go."""

    folder: str = Field("results/run", description="results folder, relative to the current directory (a new run never "
                        "overwrites one: it goes to FOLDER-2, FOLDER-3, ...); keep results under results/, which "
                        "the repository's .gitignore keeps out of version control")
    checkpoint_every_steps: Optional[Steps] = Field(
        None, description="write a checkpoint every this many steps (none: only by time)")
    checkpoint_every_minutes: Optional[Num(0, None, lo_open=True, unit="min")] = Field(10.0, description="write a checkpoint every this many minutes of wall clock")
    plots: StrictBool = Field(True, description="write the PNG plots")
    vtk: StrictBool = Field(True, description="write ParaView files of the snapshots into vtk/ (needs record.snapshots)")
    bands: StrictBool = Field(False, description="measure shear bands on every snapshot into summary.json (a band must cross "
                                           "the slab and persist over two snapshots; granulab report DIR --fields "
                                           "does it too)")
    field_pictures: StrictBool = Field(False, description="draw the particle fields of every snapshot into plots/fields/ "
                                                    "(or later: granulab report DIR --fields)")
    slab_thickness: Optional[Num(0, None, lo_open=True, unit="m")] = Field(None, description="thickness of the central x–z slab of the field "
                                                                 "pictures and band measurement [m] (default: 6 mean "
                                                                 "grain diameters, at most the depth)")
    animation: Literal["gif", "mp4", "none"] = Field(
        "gif", description="animation of the incremental shear strain with the field pictures: gif, mp4 (needs ffmpeg: "
                           "pip install imageio-ffmpeg) or none")
    porosity_cells: Optional[tuple[Int(1, 10_000), Int(1, 10_000), Int(1, 10_000)]] = Field(
        None, description="cells (nx, ny, nz) of the local porosity grid, which spans the sample's current box at "
                          "every snapshot (fields.h5, vtk/; default: cells of about 4 mean grain diameters)")
    progress: StrictBool = Field(True, description="show a progress bar on the terminal")


class RunSpec(_Spec):
    """A whole run: sample, test, recording, output."""

    sample: SampleSpec
    test: TestSpec = TestSpec()
    record: RecordSpec = RecordSpec()
    output: OutputSpec = OutputSpec()

    @model_validator(mode="after")
    def _stresses_below_young(self):
        # the particles' young is known here for a preparation or a packing; a sample file's is
        # checked when the test is set up (lab.compression.setup_test)
        if self.sample.prepare is not None:
            young, young_key = self.sample.prepare.material.young, "sample.prepare.material.young"
        elif self.sample.packing is not None:
            young, young_key = self.sample.material.young, "sample.material.young"
        else:
            return self
        if self.test.young is not None:
            young, young_key = self.test.young, "test.young"
        _stress_below_young("test.confining_stress", self.test.confining_stress, young, young_key)
        if self.test.stress_y is not None:
            _stress_below_young("test.stress_y", self.test.stress_y, young, young_key)
        return self

    @model_validator(mode="after")
    def _test_ends(self):
        # the exact check needs the sample's time step (lab.compression.check_test_steps); here a
        # test is refused that needs too many steps even at the largest time step it can have
        dt = self.test.dt if self.test.dt is not None else self._largest_time_step()
        if dt is None:
            return self
        at = f"at test.dt = {dt:.4g} s" if self.test.dt is not None else f"at a time step of {dt:.4g} s or less"
        check_test_steps(self.test.max_axial_strain, self.test.strain_rate, dt, at)
        return self

    def _largest_time_step(self) -> float | None:
        """An upper bound of the test's time step for a sample prepared first [s]: dt_factor × the
        critical step of the largest cloud radius grown to the densest packing (a clump's members are
        smaller than its equivalent sphere), engine.model.critical_step of the law (P-wave or Rayleigh)
        at the density × density_scaling; None for other samples."""
        prep = self.sample.prepare
        if prep is None:
            return None
        m, cloud = prep.material, prep.cloud
        growth = (0.7405 / (1 - cloud.cloud_porosity())) ** (1 / 3)
        r = cloud.r_max() * growth
        young = m.young if self.test.young is None else self.test.young
        poisson = m.poisson if self.test.poisson is None else self.test.poisson
        return dt_factor_for(self.test.dt_factor, m.contact) * critical_step(
            m.contact, r, m.density * self.test.density_scaling, young, poisson)


def run_spec(data: dict, where: str | None = None) -> RunSpec:
    """Validate a run spec dict; a bad value is a SpecError naming its key."""
    return _validate(RunSpec, data, where)


def load_run_spec(path: str | Path) -> RunSpec:
    """Read and validate a run spec file; a relative sample file is taken relative to it."""
    path = Path(path)
    data = load_toml(path)
    spec = run_spec(data, where=str(path))
    if spec.sample.prepare is not None:
        spec.sample.prepare._source = str(path)
    for key in ("file", "packing"):
        value = getattr(spec.sample, key)
        if value is not None and not Path(value).is_absolute():
            sample = spec.sample.model_copy(update={key: str(path.parent / value)})
            spec = spec.model_copy(update={"sample": sample})
    return spec
