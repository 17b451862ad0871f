"""Spec files: TOML (or a dict) → validated, frozen spec objects (pydantic).

Every bad value is a :class:`~granulab.errors.SpecError` that names the key (dotted path), the
value and what is allowed. Units are SI: m, kg, s, Pa; angles in degrees.

A preparation spec has the tables ``[material]``, ``[particles]``, ``[cloud]``, ``[compaction]``.
A test spec has ``[sample]`` (a sample file, or a preparation run first), ``[test]``,
``[record]`` and ``[output]``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import SpecError

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MaterialSpec(_Spec):
    """Particle material (Yade FrictMat semantics)."""

    young: Positive = Field(2e8, description="contact modulus E [Pa]; kn = E·r for equal spheres")
    poisson: Annotated[float, Field(ge=0, allow_inf_nan=False)] = Field(
        0.3, description="stiffness ratio ks/kn [-] (Yade's 'poisson')")
    density: Positive = Field(2800.0, description="particle density [kg/m³]")
    friction_deg: Annotated[float, Field(ge=0, lt=90)] = Field(
        30.0, description="particle friction angle of the tests [degree]")


class TemplateSpec(_Spec):
    """One particle shape of a mix: a reference particle or a list of member spheres."""

    shape: Optional[Literal["A", "B"]] = Field(None, description="a reference particle (or give spheres)")
    spheres: Optional[list[tuple[float, float, float, float]]] = Field(
        None, description="members [relative radius, x, y, z] in any unit (or give shape)")
    b_distance: Annotated[float, Field(ge=0, lt=2)] = Field(
        1.0, description="particle B: centre distance of its two spheres, in member radii [-]")
    fraction: Annotated[float, Field(gt=0, le=1)] = Field(1.0, description="share of the bodies [-]")

    @model_validator(mode="after")
    def _shape_or_spheres(self):
        if (self.shape is None) == (self.spheres is None):
            raise ValueError("give exactly one of shape and spheres")
        return self


class ParticlesSpec(_Spec):
    """Particle shape (SPEC section 2): every cloud sphere becomes a randomly oriented body of
    this shape with the sphere's volume."""

    shape: Literal["A", "B", "mix"] = Field(
        "A", description="A: one sphere; B: two-sphere clump; mix: the templates of [[particles.mix]]")
    b_distance: Annotated[float, Field(ge=0, lt=2)] = Field(
        1.0, description="particle B: centre distance of its two spheres, in member radii [-] "
                         "(1: 1.5 diameters long; 0: a sphere)")
    mix: list[TemplateSpec] = Field(default_factory=list, description="shapes and fractions when shape = 'mix'")

    @model_validator(mode="after")
    def _mix_given(self):
        if (self.shape == "mix") != bool(self.mix):
            raise ValueError("give [[particles.mix]] entries exactly when shape = 'mix'")
        return self


class CloudSpec(_Spec):
    """The loose random cloud the sample grows from."""

    box: tuple[Positive, Positive, Positive] = Field((0.1, 0.1, 0.2), description="width x, depth y, height z [m]")
    r_mean: Positive = Field(0.0022, description="mean cloud radius [m] (particles grow during compaction)")
    r_rel_fuzz: Annotated[float, Field(ge=0, lt=1)] = Field(0.4, description="radii uniform in r_mean·(1 ± fuzz) [-]")
    count: Optional[Annotated[int, Field(ge=1)]] = Field(None, description="number of spheres (or give porosity)")
    porosity: Optional[Annotated[float, Field(gt=0, lt=1)]] = Field(
        None, description="cloud porosity [-], sets the count (or give count)")
    seed: Annotated[int, Field(ge=0)] = Field(1, description="random seed: the same seed gives the same cloud")

    @model_validator(mode="after")
    def _count_or_porosity(self):
        if (self.count is None) == (self.porosity is None):
            raise ValueError("give exactly one of count and porosity")
        return self


class CompactionSpec(_Spec):
    """Internal compaction between six fixed, frictionless walls (SPEC section 2)."""

    stress: Positive = Field(200e3, description="target isotropic stress [Pa]")
    friction_deg: Annotated[float, Field(ge=0, lt=90)] = Field(
        30.0, description="particle friction during compaction [degree] (0 gives the densest sample)")
    unbalanced_max: Annotated[float, Field(gt=0, lt=1)] = Field(0.03, description="stop when the unbalanced force is below [-]")
    damping: Annotated[float, Field(ge=0, lt=1)] = Field(0.03, description="Cundall damping ratio [-]")
    dt_factor: Annotated[float, Field(gt=0, le=1)] = Field(0.5, description="time step / P-wave critical step [-]")
    target_porosity: Optional[Annotated[float, Field(gt=0, lt=1)]] = Field(
        None, description="reach this porosity by lowering the friction (REFD) [-]; none: as compacted")
    anisotropic_stress: Optional[tuple[Positive, Positive, Positive]] = Field(
        None, description="after the isotropic compaction, bring x, y, z to these stresses [Pa] with the "
                          "wall servo; none: stay isotropic")
    servo_speed: Positive = Field(0.1, description="reference speed v_ref of the wall servo [m/s]")
    max_steps: Annotated[int, Field(ge=1)] = Field(2_000_000, description="give up after this many steps")


class PreparationSpec(_Spec):
    """A sample preparation: material, cloud, compaction."""

    material: MaterialSpec = MaterialSpec()
    particles: ParticlesSpec = ParticlesSpec()
    cloud: CloudSpec = CloudSpec(count=8300)
    compaction: CompactionSpec = CompactionSpec()


def preparation_spec(data: dict, where: str | None = None) -> PreparationSpec:
    """Validate a dict (e.g. a parsed TOML file); a bad value is a SpecError naming its key."""
    try:
        return PreparationSpec.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(p) for p in err["loc"]) or "spec"
        value = err.get("input")
        raise SpecError(key, value, err["msg"].replace("Value error, ", ""), where) from None


def load_preparation_spec(path: str | Path) -> PreparationSpec:
    """Read and validate a TOML spec file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise SpecError("spec", str(path), f"a readable TOML file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("spec", str(path), f"valid TOML ({exc})") from None
    return preparation_spec(data, where=str(path))


def spec_as_toml_dict(spec: _Spec) -> dict:
    """The resolved spec (defaults filled in) as plain data, without unset optional keys."""
    return spec.model_dump(exclude_none=True)


class SampleSpec(_Spec):
    """Where the sample comes from: a sample file, a preparation that is run first, or an
    "x y z r" packing file (e.g. from Yade) of spheres between the walls of its "# box" line."""

    file: Optional[str] = Field(None, description="sample file written by `granulab prepare` (relative to the spec file)")
    prepare: Optional[PreparationSpec] = Field(None, description="prepare this sample first (tables of a preparation spec)")
    packing: Optional[str] = Field(None, description="'x y z r' packing file with a '# box' line (relative to the spec file)")
    material: MaterialSpec = Field(MaterialSpec(), description="the particles' material for a packing file")

    @model_validator(mode="after")
    def _one_source(self):
        if sum(x is not None for x in (self.file, self.prepare, self.packing)) != 1:
            raise ValueError("give exactly one of sample.file, sample.packing and [sample.prepare]")
        return self


Angle = Annotated[float, Field(ge=0, lt=90, allow_inf_nan=False)]


class MembraneSpec(_Spec):
    """The flexible membrane (test.boundary = "membrane" or "sleeve"), SPEC section 3."""

    stiffness: Positive = Field(400.0, description="axial stiffness k of every edge spring [N/m] (the sheet's 2-D "
                                                   "Young modulus is 2k/√3)")
    tension_only: bool = Field(False, description="springs that resist only stretching")
    pressure: Optional[Literal["fixed", "follower"]] = Field(
        None, description="fixed: σ3 × the area projected on the face plane along the face normal (the reference "
                          "design); follower: σ3 × the current area, normal to the current triangle; default: fixed "
                          "for the x-face membranes, follower for the sleeve (the only one it takes)")
    edge_length: Optional[Positive] = Field(None, description="mesh edge length [m] (default: the mean grain diameter)")
    margin: Optional[Positive] = Field(None, description="how far the sheets extend beyond the sample on every side "
                                                         "[m] (default: 10 % of the sample height)")
    node_mass: Union[Literal["auto"], Positive] = Field(
        "auto", description="mass of a node [kg]; auto: twice the least mass whose contact oscillation with "
                            "three grains keeps the test's time step, m = 2·(3·kn_max + 6·k)·(dt/0.5)² (heavier "
                            "nodes hit the surface grains harder as they fall into the voids between them)")
    friction_deg: Angle = Field(0.0, description="sphere–membrane friction angle [degree] (frictionless by default)")
    seating_steps: Annotated[int, Field(ge=0)] = Field(
        5000, description="steps with the platens at rest before the test, for the membrane to settle on the "
                          "sample under the pressure (V0 is taken after them) [-]")
    update_every: Annotated[int, Field(ge=1)] = Field(
        10, description="refresh the nodes' spring and pressure forces every this many steps [-] (the sphere "
                        "contacts on the nodes are computed every step): the springs are soft and the pressure's "
                        "magnitude is constant, so they change little in a few steps; 1: every step")
    damping: Annotated[float, Field(ge=0, lt=1)] = Field(
        0.95, description="Cundall damping ratio of the membrane nodes [-]: high, because the membrane's inertia is "
                         "not physics; it damps accelerations only, so it does not drag a membrane that follows the "
                         "sample")

    def pressure_mode(self, closed: bool) -> str:
        """The pressure mode of an x-face membrane (closed False) or of the sleeve."""
        return self.pressure or ("follower" if closed else "fixed")


class EquivalentForceSpec(_Spec):
    """The equivalent-force flexible boundary (test.boundary = "equivalent_force"), SPEC section 3."""

    every_steps: Annotated[int, Field(ge=1)] = Field(10, description="update the loads on the outer particles every this many steps")
    cell_diameters: Positive = Field(1.0, description="face cell size in mean grain diameters [-]")
    depth_diameters: Positive = Field(
        0.5, description="depth δ below the outermost surface of a cell within which its particles share the cell's "
                         "load (weights tapering to zero at δ), in mean grain diameters [-]")
    seating_steps: Annotated[int, Field(ge=0)] = Field(
        5000, description="steps under the loads with the platens at rest before the test (V0 is taken after them)")


class TestSpec(_Spec):
    """The compression test (SPEC section 3). Compression is positive; z is the loading axis."""

    type: Literal["triaxial", "plane_strain", "true_triaxial"] = Field(
        "triaxial", description="triaxial: σx = σy = confining; plane_strain: y walls fixed (ε2 = 0); "
                                "true_triaxial: σx, σy set apart")
    confining_stress: Positive = Field(200e3, description="σ3 on the servo-controlled lateral walls [Pa]")
    stress_y: Optional[Positive] = Field(None, description="true triaxial: σ2 on the y walls [Pa] (x walls get the confining stress)")
    strain_rate: Positive = Field(0.5, description="axial strain rate of the platens [1/s] (of the initial height)")
    loading: Literal["both", "top"] = Field("both", description="both platens move at half the speed, or only the top one")
    platen_friction: Union[Literal["rough", "frictionless"], Angle] = Field(
        "frictionless", description="rough (= particle friction), frictionless, or an angle [degree]")
    particle_friction_deg: Optional[Angle] = Field(None, description="particle friction of the test [degree] (default: the sample's)")
    damping: Annotated[float, Field(ge=0, lt=1)] = Field(0.03, description="Cundall damping ratio [-]")
    dt_factor: Annotated[float, Field(gt=0, le=1)] = Field(0.5, description="time step / P-wave critical step [-]")
    dt: Optional[Positive] = Field(None, description="time step [s] (default: dt_factor × the critical step)")
    allow_supercritical_dt: bool = Field(False, description="let dt exceed the critical step (to see the instability guard work)")
    density_scaling: Positive = Field(1.0, description="density multiplier (raises the time step; reported) [-]")
    servo: Literal["stiffness", "spec"] = Field(
        "stiffness", description="lateral wall control: a stiffness-based PI servo (holds σ3 within 0.5 %), or the "
                                 "SPEC law v = (1 − σ/σ*)·v_control (its error grows with the needed wall speed)")
    servo_gain: Positive = Field(10.0, description="SPEC law: v_control = share × gain × platen speed [-]")
    max_axial_strain: Annotated[float, Field(gt=0, lt=0.9)] = Field(0.10, description="stop at this axial strain [-]")
    stop_peak_drop: Optional[Annotated[float, Field(gt=0, lt=1)]] = Field(
        None, description="also stop when q has fallen this fraction below its peak [-]")
    max_seconds: Optional[Positive] = Field(None, description="also stop after this wall-clock time [s]")
    boundary: Literal["rigid", "membrane", "sleeve", "equivalent_force"] = Field(
        "rigid", description="lateral boundary: rigid servo walls; membrane: membranes on the x faces and rigid "
                             "frictionless y walls (the reference design); sleeve: one membrane around the four "
                             "lateral faces (follower pressure); equivalent_force: σ3 × area on the grains near the "
                             "outer surface of the x faces (and of the y faces unless they are fixed walls), cell "
                             "by cell ([test.equivalent_force])")
    membrane: MembraneSpec = MembraneSpec()
    equivalent_force: EquivalentForceSpec = EquivalentForceSpec()

    @model_validator(mode="after")
    def _stresses(self):
        if (self.type == "true_triaxial") != (self.stress_y is not None):
            raise ValueError("give test.stress_y exactly for type = 'true_triaxial'")
        if self.boundary == "sleeve" and self.type != "triaxial":
            raise ValueError(f"test.boundary = 'sleeve' needs test.type = 'triaxial' (the sleeve confines the y faces "
                             f"at σ3; {self.type!r} needs rigid y walls: use 'membrane')")
        if self.boundary == "sleeve" and self.membrane.pressure == "fixed":
            raise ValueError("test.membrane.pressure = 'fixed' is invalid for test.boundary = 'sleeve': the sleeve takes "
                             "the follower pressure (a fixed direction per face is not defined round its corners, "
                             "where the sleeve wraps from one face to the next)")
        return self


class RecordSpec(_Spec):
    """When the history is recorded (a row at either trigger)."""

    every_steps: Annotated[int, Field(ge=1)] = Field(1000, description="a row every this many steps")
    every_strain: Annotated[float, Field(gt=0, lt=0.5)] = Field(0.0025, description="and at every this much axial strain [-]")
    snapshots: bool = Field(True, description="write particle snapshots (positions, rotations, contacts) to snapshots.h5")
    snapshot_every_strain: Annotated[float, Field(gt=0, lt=0.5)] = Field(
        0.0025, description="a particle snapshot at every this much axial strain [-]")


class OutputSpec(_Spec):
    """Where the results go."""

    folder: str = Field("results", description="results folder (relative to the current directory)")
    checkpoint_every_steps: Optional[Annotated[int, Field(ge=1)]] = Field(
        None, description="write a checkpoint every this many steps (none: only by time)")
    checkpoint_every_minutes: Optional[Positive] = Field(10.0, description="write a checkpoint every this many minutes of wall clock")
    plots: bool = Field(True, description="write the PNG plots")
    vtk: bool = Field(True, description="write ParaView files of the snapshots into vtk/ (needs record.snapshots)")
    bands: bool = Field(False, description="measure shear bands on every snapshot into summary.json (a band must cross "
                                           "the slab and persist over two snapshots; granulab report DIR --fields "
                                           "does it too)")
    field_pictures: bool = Field(False, description="draw the particle fields of every snapshot into plots/fields/ "
                                                    "(or later: granulab report DIR --fields)")
    slab_thickness: Optional[Positive] = Field(None, description="thickness of the central x–z slab of the field "
                                                                 "pictures and band measurement [m] (default: 6 mean "
                                                                 "grain diameters, at most the depth)")
    animation: Literal["gif", "mp4", "none"] = Field(
        "gif", description="animation of the incremental shear strain with the field pictures: gif, mp4 (needs ffmpeg: "
                           "pip install imageio-ffmpeg) or none")
    porosity_cells: Optional[tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)],
                                   Annotated[int, Field(ge=1)]]] = Field(
        None, description="cells (nx, ny, nz) of the local porosity grid, which spans the sample's current box at "
                          "every snapshot (fields.h5, vtk/; default: cells of about 4 mean grain diameters)")
    progress: bool = Field(True, description="show a progress bar on the terminal")


class RunSpec(_Spec):
    """A whole run: sample, test, recording, output."""

    sample: SampleSpec
    test: TestSpec = TestSpec()
    record: RecordSpec = RecordSpec()
    output: OutputSpec = OutputSpec()


def _validate(model, data: dict, where: str | None):
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = [str(p) for p in err["loc"]]
        msg = err["msg"].replace("Value error, ", "")
        # a Union field reports the member it tried: keep the field's own key and say all it takes
        if loc and loc[-1] in ("literal['rough','frictionless']", "float"):
            loc.pop()
        if loc[-2:] == ["test", "platen_friction"]:
            msg = "'rough' (the particle friction), 'frictionless', or an angle in [0, 90) degrees"
        raise SpecError(".".join(loc) or "spec", err.get("input"), msg, where) from None


def run_spec(data: dict, where: str | None = None) -> RunSpec:
    """Validate a run spec dict; a bad value is a SpecError naming its key."""
    return _validate(RunSpec, data, where)


def load_toml(path: str | Path) -> dict:
    """Parse a TOML file; an unreadable or invalid file is a SpecError."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except OSError as exc:
        raise SpecError("spec", str(path), f"a readable TOML file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("spec", str(path), f"valid TOML ({exc})") from None


def load_run_spec(path: str | Path) -> RunSpec:
    """Read and validate a run spec file; a relative sample file is taken relative to it."""
    path = Path(path)
    data = load_toml(path)
    spec = run_spec(data, where=str(path))
    for key in ("file", "packing"):
        value = getattr(spec.sample, key)
        if value is not None and not Path(value).is_absolute():
            sample = spec.sample.model_copy(update={key: str(path.parent / value)})
            spec = spec.model_copy(update={"sample": sample})
    return spec


class CampaignSpec(_Spec):
    """A campaign: one base run spec and the overrides of each run (SPEC section 5's sweeps)."""

    base: Union[str, dict] = Field(description="the base run spec: a file (relative to the campaign file) or a table")
    folder: str = Field("campaign", description="campaign folder (relative to the current directory)")
    set: dict = Field(default_factory=dict, description="dotted spec key → value applied to every run (not in the names)")
    grid: dict[str, list] = Field(default_factory=dict, description="dotted spec key → values: every combination is a run")
    runs: list[dict] = Field(default_factory=list, description="explicit runs, each a table of dotted key → value "
                                                               "(combined with every grid point)")
    workers: Annotated[int, Field(ge=1)] = Field(2, description="runs at the same time (local processes or Dask tasks)")
    threads_per_run: Annotated[int, Field(ge=1)] = Field(1, description="numba threads of each run")
    scheduler: Optional[str] = Field(None, description="Dask scheduler address (tcp://host:port); none: a local process pool")

    @model_validator(mode="after")
    def _something_to_run(self):
        for key, values in self.grid.items():
            if not values:
                raise ValueError(f"grid key {key!r} has no values")
        return self


def campaign_spec(data: dict, where: str | None = None) -> CampaignSpec:
    """Validate a campaign dict; a bad value is a SpecError naming its key."""
    return _validate(CampaignSpec, data, where)


def spec_reference(model=None, prefix: str = "") -> list[tuple[str, str, str]]:
    """(dotted key, default, description) of every key of a spec model (default: a run spec)."""
    model = RunSpec if model is None else model
    rows = []
    for name, field in model.model_fields.items():
        key = f"{prefix}{name}"
        annotation = field.annotation
        sub = next((a for a in getattr(annotation, "__args__", (annotation,)) if isinstance(a, type)
                    and issubclass(a, _Spec)), None)
        if sub is not None:
            rows.append((key, "(table)", (field.description or sub.__doc__ or "").strip().splitlines()[0]))
            rows.extend(spec_reference(sub, key + "."))
            continue
        default = "required" if field.is_required() else repr(field.get_default(call_default_factory=True))
        rows.append((key, default, field.description or ""))
    return rows
