"""Spec files: TOML (or a dict) → validated, frozen spec objects (pydantic).

Every bad value is a :class:`~granulab.errors.SpecError` that names the key (dotted path), the
value and what is allowed. Units are SI: m, kg, s, Pa; angles in degrees. Numbers are strict: a
boolean, a string or a non-finite value is never taken for a number, and every physical value has
a range that is physically meaningful (listed by ``granulab keys``).

A preparation spec has the tables ``[material]``, ``[particles]``, ``[cloud]``, ``[compaction]``.
A test spec has ``[sample]`` (a sample file, or a preparation run first), ``[test]``,
``[record]`` and ``[output]``.
"""

from __future__ import annotations

import math
import numbers
import tomllib
import typing
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, PrivateAttr, StrictBool, ValidationError,
                      model_validator)

from .errors import SpecError

# A stress above young/STRESS_PER_YOUNG overlaps the particles by several per cent of their radius
# (the overlap of a contact is about 3·σ/E of the radius): the linear contact law stops meaning much.
STRESS_PER_YOUNG = 100
MIN_BODIES = 10            # fewer bodies are not a granular sample
MAX_BODIES = 100_000_000   # hard cap of a cloud, whatever the machine
BYTES_PER_SPHERE = 1600    # memory of a sphere with its contacts and neighbour lists (about 1.1 kB measured)
CLOUD_FIXED_BYTES = 16e6   # the cloud's random-number pool, whatever the count
# random placement jams near a solid fraction of 0.4 (random sequential addition): a denser cloud
# cannot be placed, and a cloud porosity below this is refused before the placement is tried
MIN_CLOUD_POROSITY = 0.5
MAX_TEST_STEPS = 1e9       # a test that needs more steps would run for days


def _fmt(x: float) -> str:
    """A bound as it is written in a spec: 1e11, 0.5, 90."""
    return format(x, ".4g").replace("e+", "e").replace("e0", "e").replace("e-0", "e-")


class Range:
    """What a number may be: a finite int or float (never a bool or a string) in [lo, hi] (each
    bound open or closed, or absent); called by pydantic before it converts the value."""

    def __init__(self, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
                 hi_open: bool = False, unit: str = "", integer: bool = False):
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open
        self.unit, self.integer = unit, integer

    def text(self) -> str:
        """The allowed range in words, e.g. 'in [0, 1)', 'greater than 0', 'at least 1'."""
        unit = f" {self.unit}" if self.unit else ""
        if self.lo is not None and self.hi is not None:
            return (f"in {'(' if self.lo_open else '['}{_fmt(self.lo)}, {_fmt(self.hi)}"
                    f"{')' if self.hi_open else ']'}{unit}")
        if self.lo is not None:
            return f"{'greater than' if self.lo_open else 'at least'} {_fmt(self.lo)}{unit}"
        if self.hi is not None:
            return f"{'less than' if self.hi_open else 'at most'} {_fmt(self.hi)}{unit}"
        return ""

    def allowed(self) -> str:
        kind = "a whole number" if self.integer else "a finite number"
        return f"{kind} {self.text()}".strip()

    def __call__(self, value):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            what = "a boolean" if isinstance(value, bool) else f"a {type(value).__name__}"
            raise ValueError(f"{what}, not a number: must be {self.allowed()}")
        if self.integer and not isinstance(value, numbers.Integral):
            raise ValueError(f"must be {self.allowed()}")
        value = int(value) if self.integer else float(value)
        if not math.isfinite(value):
            raise ValueError(f"must be {self.allowed()}")
        below = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        above = self.hi is not None and (value >= self.hi if self.hi_open else value > self.hi)
        if below or above:
            raise ValueError(f"must be {self.allowed()}")
        return value


def Num(lo=None, hi=None, *, lo_open=False, hi_open=False, unit=""):
    """A float field type checked by Range (see there)."""
    return Annotated[float, BeforeValidator(Range(lo, hi, lo_open=lo_open, hi_open=hi_open, unit=unit))]


def Int(lo=None, hi=None):
    """An int field type checked by Range (see there)."""
    return Annotated[int, BeforeValidator(Range(lo, hi, integer=True))]


Positive = Num(0, None, lo_open=True)
Stress = Num(1, 1e11, unit="Pa")
Fraction = Num(0, 1, lo_open=True, hi_open=True)
Damping = Num(0, 1, hi_open=True)
DtFactor = Num(0, 1, lo_open=True)
Angle = Num(0, 90, hi_open=True, unit="degrees")
Steps = Int(1, 1_000_000_000)


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MaterialSpec(_Spec):
    """Particle material (Yade FrictMat semantics)."""

    young: Num(1e3, 1e13, unit="Pa") = Field(2e8, description="contact modulus E [Pa]; kn = E·r for equal spheres")
    poisson: Num(0, 1) = Field(
        0.3, description="stiffness ratio ks/kn [-] (Yade's 'poisson'; at most 1: Mindlin's ratio for elastic "
                         "spheres of Poisson ratio ν >= 0 is 2(1 − ν)/(2 − ν) <= 1)")
    density: Num(1, 1e5, unit="kg/m³") = Field(2800.0, description="particle density [kg/m³]")
    friction_deg: Angle = Field(30.0, description="particle friction angle of the tests [degree]")


class TemplateSpec(_Spec):
    """One particle shape of a mix: a reference particle or a list of member spheres."""

    shape: Optional[Literal["A", "B"]] = Field(None, description="a reference particle (or give spheres)")
    spheres: Optional[list[tuple[Positive, Num(), Num(), Num()]]] = Field(
        None, description="members [relative radius, x, y, z] in any unit (or give shape)")
    b_distance: Num(0, 2, hi_open=True) = Field(
        1.0, description="particle B: centre distance of its two spheres, in member radii [-]")
    fraction: Num(0, 1, lo_open=True) = Field(1.0, description="share of the bodies [-]")

    @model_validator(mode="after")
    def _shape_or_spheres(self):
        if (self.shape is None) == (self.spheres is None):
            raise ValueError("give exactly one of shape and spheres")
        return self


class ParticlesSpec(_Spec):
    """Particle shape (A: one sphere; B: a two-sphere clump; see docs/reference_study.md).

    Every cloud sphere becomes a randomly oriented body of this shape with the sphere's volume."""

    shape: Literal["A", "B", "mix"] = Field(
        "A", description="A: one sphere; B: two-sphere clump; mix: the templates of [[particles.mix]]")
    b_distance: Num(0, 2, hi_open=True) = Field(
        1.0, description="particle B: centre distance of its two spheres, in member radii [-] "
                         "(1: 1.5 diameters long; 0: a sphere)")
    mix: list[TemplateSpec] = Field(default_factory=list, description="shapes and fractions when shape = 'mix'")

    @model_validator(mode="after")
    def _mix_given(self):
        if (self.shape == "mix") != bool(self.mix):
            raise ValueError("give [[particles.mix]] entries exactly when shape = 'mix'")
        return self


def mean_sphere_volume(r_mean: float, fuzz: float) -> float:
    """E[4/3·π·r³] for r uniform in [r_mean(1 − fuzz), r_mean(1 + fuzz)] [m³]."""
    a, b = r_mean * (1 - fuzz), r_mean * (1 + fuzz)
    mean_r3 = r_mean ** 3 if b == a else (b ** 4 - a ** 4) / (4 * (b - a))
    return 4.0 / 3.0 * math.pi * mean_r3


def count_for_porosity(porosity: float, volume: float, r_mean: float, fuzz: float) -> int:
    """Bodies of the mean sphere volume that give a cloud of ``porosity`` in ``volume`` [m³]:
    round((1 − porosity)·volume / E[4/3·π·r³])."""
    return int(round((1 - porosity) * volume / mean_sphere_volume(r_mean, fuzz)))


def cell_capacity(cell: float, r_min: float) -> int:
    """Most centres a cubic cell of side ``cell`` [m] of a placement grid can hold: non-overlapping
    spheres of radius ``r_min`` filling the cell grown by r_min on every side at the densest
    packing fraction (0.7405), plus one."""
    return int(math.ceil(0.7405 * (cell + 2 * r_min) ** 3 / (4.0 / 3.0 * math.pi * r_min ** 3))) + 1


def cloud_memory(count: int, spheres_per_body: float, box, r_mean: float, fuzz: float) -> float:
    """Estimated memory of a prepared sample of ``count`` bodies [bytes]: BYTES_PER_SPHERE per
    sphere, the cloud's placement grid (cells of the largest diameter, room for the centres of the
    smallest spheres at the densest packing) and its random-number pool."""
    r_max, r_min = r_mean * (1 + fuzz), r_mean * (1 - fuzz)
    cell = 2 * r_max
    cells = math.prod(max(math.floor(b / cell), 1) for b in box)
    capacity = cell_capacity(cell, r_min)
    return count * spheres_per_body * BYTES_PER_SPHERE + cells * capacity * spheres_per_body * 8 + CLOUD_FIXED_BYTES


def _bytes(n: float) -> str:
    """A memory size in words: '1.2 GB'."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"


class CloudSpec(_Spec):
    """The loose random cloud the sample grows from."""

    box: tuple[Num(0, 1e3, lo_open=True, unit="m"), Num(0, 1e3, lo_open=True, unit="m"),
               Num(0, 1e3, lo_open=True, unit="m")] = Field(
        (0.1, 0.1, 0.2), description="width x, depth y, height z [m]; each side more than the largest diameter")
    r_mean: Num(0, 10, lo_open=True, unit="m") = Field(
        0.0022, description="mean cloud radius [m] (particles grow during compaction)")
    r_rel_fuzz: Num(0, 1, hi_open=True) = Field(0.4, description="radii uniform in r_mean·(1 ± fuzz) [-]")
    count: Optional[Int(MIN_BODIES, None)] = Field(
        None, description=f"number of bodies (or give porosity); at most {MAX_BODIES:,} and what the memory holds "
                          f"(about {BYTES_PER_SPHERE / 1e3:g} kB per sphere)")
    porosity: Optional[Fraction] = Field(
        None, description=f"cloud porosity [-], sets the count (or give count): at least {MIN_BODIES} bodies in the box")
    seed: Int(0, None) = Field(1, description="random seed: the same seed gives the same cloud")

    @model_validator(mode="after")
    def _count_or_porosity(self):
        if (self.count is None) == (self.porosity is None):
            raise ValueError("give exactly one of count and porosity")
        self._check_box()
        self._check_count()
        return self

    def _check_box(self) -> None:
        """Every side of the box more than the largest diameter."""
        largest = 2 * self.r_mean * (1 + self.r_rel_fuzz)
        if min(self.box) <= largest:
            raise SpecError("box", self.box, f"a box wider than the largest sphere on every side: more than {largest:g} m "
                                             f"(2·cloud.r_mean·(1 + cloud.r_rel_fuzz)), or a smaller cloud.r_mean")

    def _check_count(self) -> None:
        """At most MAX_BODIES bodies (with the memory they take), a cloud loose enough to place,
        at least MIN_BODIES bodies."""
        count = self.body_count()
        if count > MAX_BODIES:
            key, value = ("count", self.count) if self.count is not None else ("porosity", self.porosity)
            need = cloud_memory(count, 1, self.box, self.r_mean, self.r_rel_fuzz)
            raise SpecError(key, value, f"at most {MAX_BODIES:,} bodies (this cloud has {count:,}: about {_bytes(need)} "
                                        f"of memory at {BYTES_PER_SPHERE / 1e3:g} kB per sphere and more per clump)")
        if self.count is not None and self.cloud_porosity() < MIN_CLOUD_POROSITY:
            raise SpecError("count", self.count,
                            f"a cloud loose enough to place at random: {self.count:,} bodies in cloud.box = "
                            f"{list(self.box)} with cloud.r_mean = {self.r_mean:g} m give a cloud porosity of "
                            f"{self.cloud_porosity():.3g}, below {MIN_CLOUD_POROSITY} (fewer bodies, a larger box or "
                            f"a smaller r_mean)")
        if count < MIN_BODIES:
            raise SpecError("porosity", self.porosity,
                            f"a cloud of at least {MIN_BODIES} bodies: cloud.porosity = {self.porosity:g} gives {count} "
                            f"in cloud.box = {list(self.box)} with cloud.r_mean = {self.r_mean:g} m (a larger box, a "
                            f"smaller r_mean or a lower porosity)")

    def mean_body_volume(self) -> float:
        """E[4/3·π·r³] of the radii uniform in r_mean·(1 ± fuzz) [m³] (a clump has its sphere's volume)."""
        return mean_sphere_volume(self.r_mean, self.r_rel_fuzz)

    def body_count(self) -> int:
        """The number of bodies: count, or the porosity's (1 − porosity)·box volume / mean body volume."""
        if self.count is not None:
            return self.count
        return count_for_porosity(self.porosity, math.prod(self.box), self.r_mean, self.r_rel_fuzz)

    def cloud_porosity(self) -> float:
        """The porosity of the cloud (as given, or that of count bodies of the mean volume) [-]."""
        if self.porosity is not None:
            return self.porosity
        return 1 - self.count * self.mean_body_volume() / math.prod(self.box)


class CompactionSpec(_Spec):
    """Internal compaction between six fixed, frictionless walls.

    All particles grow until the mean wall stress reaches ``stress`` and the unbalanced force is
    below ``unbalanced_max``."""

    stress: Stress = Field(200e3, description=f"target isotropic stress [Pa], at most material.young/{STRESS_PER_YOUNG}")
    friction_deg: Angle = Field(
        30.0, description="particle friction during compaction [degree] (0 gives the densest sample)")
    unbalanced_max: Fraction = Field(0.03, description="stop when the unbalanced force is below [-]")
    damping: Damping = Field(0.03, description="Cundall damping ratio [-]")
    dt_factor: DtFactor = Field(0.5, description="time step / P-wave critical step [-]")
    target_porosity: Optional[Fraction] = Field(
        None, description="reach this porosity by lowering the friction step by step from friction_deg, "
                          "compacting again at the same stress after each step (REFD, docs/reference_study.md) "
                          "[-]; none: as compacted")
    anisotropic_stress: Optional[tuple[Stress, Stress, Stress]] = Field(
        None, description=f"after the isotropic compaction, bring x, y, z to these stresses [Pa] with the "
                          f"wall servo (each at most material.young/{STRESS_PER_YOUNG}); none: stay isotropic")
    servo_speed: Num(0, 100, lo_open=True, unit="m/s") = Field(
        0.1, description="reference speed v_ref of the wall servo [m/s]")
    max_steps: Steps = Field(2_000_000, description="give up after this many steps")


def _stress_below_young(key: str, stress: float, young: float, young_key: str) -> None:
    """A SpecError unless ``stress`` is at most young/STRESS_PER_YOUNG [Pa]."""
    if stress > young / STRESS_PER_YOUNG:
        raise SpecError(key, stress, f"at most {young_key}/{STRESS_PER_YOUNG} = {_fmt(young / STRESS_PER_YOUNG)} Pa "
                                     f"(E = {_fmt(young)} Pa): above it the particles overlap by several per cent of "
                                     f"their radius")


def check_test_steps(max_axial_strain: float, strain_rate: float, dt: float, at: str, hint: str = "") -> None:
    """A SpecError on test.strain_rate unless the test reaches ``max_axial_strain`` in at most
    MAX_TEST_STEPS steps of ``dt`` [s]: steps = ε_max / (ε̇·dt). ``at`` says which time step it is,
    ``hint`` what else would help."""
    steps = max_axial_strain / (strain_rate * dt)
    if steps > MAX_TEST_STEPS:
        raise SpecError("test.strain_rate", strain_rate,
                        f"a rate that reaches test.max_axial_strain = {max_axial_strain:g} in at most "
                        f"{MAX_TEST_STEPS:,.0f} steps: {at} it takes {steps:.3g} steps; at least "
                        f"{max_axial_strain / (MAX_TEST_STEPS * dt):.3g} 1/s{hint}")


class PreparationSpec(_Spec):
    """A sample preparation: material, cloud, compaction."""

    material: MaterialSpec = MaterialSpec()
    particles: ParticlesSpec = ParticlesSpec()
    cloud: CloudSpec = CloudSpec(count=8300)
    compaction: CompactionSpec = CompactionSpec()
    _source: Optional[str] = PrivateAttr(None)  # the spec file, named in errors found while preparing

    @model_validator(mode="after")
    def _stresses_below_young(self):
        young = self.material.young
        _stress_below_young("compaction.stress", self.compaction.stress, young, "material.young")
        for k, stress in enumerate(self.compaction.anisotropic_stress or ()):
            _stress_below_young(f"compaction.anisotropic_stress.{k}", stress, young, "material.young")
        return self

    @property
    def source(self) -> Optional[str]:
        """The spec file it was read from (None for a dict)."""
        return self._source


def preparation_spec(data: dict, where: str | None = None) -> PreparationSpec:
    """Validate a dict (e.g. a parsed TOML file); a bad value is a SpecError naming its key."""
    spec = _validate(PreparationSpec, data, where)
    spec._source = where
    return spec


def load_preparation_spec(path: str | Path) -> PreparationSpec:
    """Read and validate a TOML spec file."""
    return preparation_spec(load_toml(path), where=str(Path(path)))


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
                                                   "Young modulus is 2k/√3)")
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
    damping: Damping = Field(0.03, description="Cundall damping ratio [-]")
    dt_factor: DtFactor = Field(0.5, description="time step / P-wave critical step [-]")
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

    every_steps: Steps = Field(1000, description="a row every this many steps")
    every_strain: Num(0, 0.5, lo_open=True, hi_open=True) = Field(0.0025, description="and at every this much axial strain [-]")
    snapshots: StrictBool = Field(True, description="write particle snapshots (positions, rotations, contacts) to snapshots.h5")
    snapshot_every_strain: Num(0, 0.5, lo_open=True, hi_open=True) = Field(
        0.0025, description="a particle snapshot at every this much axial strain [-]")


class OutputSpec(_Spec):
    """Where the results go."""

    folder: str = Field("results", description="results folder (relative to the current directory)")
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
        critical step r·sqrt(ρ·scaling/E) of the largest cloud radius grown to the densest packing
        (a clump's members are smaller than its equivalent sphere); None for other samples."""
        prep = self.sample.prepare
        if prep is None:
            return None
        m, cloud = prep.material, prep.cloud
        growth = (0.7405 / (1 - cloud.cloud_porosity())) ** (1 / 3)
        r = cloud.r_mean * (1 + cloud.r_rel_fuzz) * growth
        return self.test.dt_factor * r * math.sqrt(m.density * self.test.density_scaling / m.young)


# the message of a union field, which pydantic reports member by member
UNION_MESSAGES = {
    "test.platen_friction": "'rough' (the particle friction), 'frictionless', or an angle in [0, 90) degrees",
    "test.membrane.node_mass": "'auto' or a finite number greater than 0 kg",
}


def _validate(model, data: dict, where: str | None):
    """model.model_validate(data), its first error a SpecError with the dotted key."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = [str(p) for p in err["loc"]]
        cause = (err.get("ctx") or {}).get("error")
        if isinstance(cause, SpecError):  # a check across keys: its key is relative to the table it ran on
            key = ".".join(loc + [cause.key])
            raise SpecError(key, cause.value, cause.allowed, where) from None
        msg = err["msg"].replace("Value error, ", "")
        # a union field reports the member it tried: keep the field's own key and say all it takes
        while loc and ("[" in loc[-1] or loc[-1] in ("float", "int", "str")):
            loc.pop()
        key = ".".join(loc) or "spec"
        msg = UNION_MESSAGES.get(key.removeprefix("sample.prepare."), msg)
        value = err.get("input")
        if err["type"] == "missing" and key == "sample":
            value, msg = None, "a [sample] table: one of sample.file, sample.packing or sample.prepare is needed"
        raise SpecError(key, value, msg, where) from None


def run_spec(data: dict, where: str | None = None) -> RunSpec:
    """Validate a run spec dict; a bad value is a SpecError naming its key."""
    return _validate(RunSpec, data, where)


def read_text(path: str | Path, key: str, what: str) -> str:
    """The text of a UTF-8 file; an unreadable or undecodable file is a SpecError naming ``key``
    and the file, and saying what the file should be (``what``)."""
    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise SpecError(key, str(path), f"a readable {what} ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        line = exc.object[:exc.start].count(b"\n") + 1
        raise SpecError(key, str(path), f"a {what} in UTF-8 text (byte 0x{exc.object[exc.start]:02x} on line {line} "
                                        f"is not UTF-8: save the file as UTF-8)") from None


def load_toml(path: str | Path) -> dict:
    """Parse a TOML file; an unreadable or invalid file is a SpecError."""
    path = Path(path)
    try:
        return tomllib.loads(read_text(path, "spec", "TOML file"))
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("spec", str(path), f"valid TOML ({exc})") from None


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


class CampaignSpec(_Spec):
    """A campaign: one base run spec and the overrides of each run (a parameter sweep)."""

    base: Union[str, dict] = Field(description="the base run spec: a file (relative to the campaign file) or a table")
    folder: str = Field("campaign", description="campaign folder (relative to the current directory)")
    set: dict = Field(default_factory=dict, description="dotted spec key → value applied to every run (not in the names)")
    grid: dict[str, list] = Field(default_factory=dict, description="dotted spec key → values: every combination is a run")
    runs: list[dict] = Field(default_factory=list, description="explicit runs, each a table of dotted key → value "
                                                               "(combined with every grid point)")
    workers: Optional[Annotated[int, Field(ge=1)]] = Field(None, description="runs at the same time (local processes "
                                                                            "or Dask tasks; default 2, at most the cores)")
    threads_per_run: Optional[Annotated[int, Field(ge=1)]] = Field(None, description="numba threads of each run (default: "
                                                                                     "the cores shared by the workers)")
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
        ranges = _ranges(field.annotation, field.metadata)
        text = field.description or ""
        rows.append((key, default, f"{text}; allowed: {', '.join(ranges)}" if ranges and text else text))
    return rows


def _ranges(annotation, metadata=()) -> list[str]:
    """The Range texts of a field's type (its own, or its members' for an optional, a tuple, a union)."""
    found = [m.func.text() for m in metadata if isinstance(m, BeforeValidator) and isinstance(m.func, Range)
             and m.func.text()]
    args = typing.get_args(annotation)
    if typing.get_origin(annotation) is Annotated:
        return found + _ranges(args[0], args[1:])
    for arg in args:
        found += [r for r in _ranges(arg) if r not in found]
    return found
