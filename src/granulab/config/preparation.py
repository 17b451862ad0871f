"""The preparation spec: material, particles (spheres or clump templates), the loose cloud and its
compaction, with the cloud's size and memory estimates."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal, Optional

from pydantic import Field, PrivateAttr, model_validator

from ..engine.model import RollingResistance
from ..errors import SpecError
from .base import (Angle, BYTES_PER_SPHERE, CLOUD_FIXED_BYTES, DT_FACTOR_HELP, Damping, DtFactor, Fraction, Int,
                   MAX_BODIES,
                   MIN_BODIES, MIN_CLOUD_POROSITY, Num, Positive, STRESS_PER_YOUNG, Steps, Stress, _Spec,
                   _stress_below_young, _validate, load_toml)


class MaterialSpec(_Spec):
    """Particle material: the normal contact law, its elastic constants, density and friction."""

    contact: Literal["linear", "hertz_mindlin"] = Field(
        "linear", description="normal contact law: linear (Yade's FrictPhys: kn = E·r for equal spheres, ks = "
                              "poisson·kn) or hertz_mindlin (Yade's MindlinPhys: Fn = 4/3·E*·√R*·un^(3/2), "
                              "ks = 2·√(4·R*)·G·√un/(2 − ν))")
    young: Num(1e3, 1e13, unit="Pa") = Field(
        2e8, description="linear: contact modulus E [Pa], kn = E·r for equal spheres; hertz_mindlin: the grains' "
                         "Young modulus E [Pa] (or give shear_modulus)")
    poisson: Num(0, 1) = Field(
        0.3, description="linear: stiffness ratio ks/kn [-] (Yade's 'poisson'; at most 1: Mindlin's ratio for "
                         "elastic spheres of Poisson ratio ν >= 0 is 2(1 − ν)/(2 − ν) <= 1); hertz_mindlin: "
                         "Poisson's ratio ν in [0, 0.5) [-]")
    shear_modulus: Optional[Num(1e3, 1e13, unit="Pa")] = Field(
        None, description="hertz_mindlin: the grains' shear modulus G [Pa], instead of young (young = 2·G·(1 + ν))")
    density: Num(1, 1e5, unit="kg/m³") = Field(2800.0, description="particle density [kg/m³]")
    friction_deg: Angle = Field(30.0, description="particle friction angle of the tests [degree]")
    rolling_friction: Num(0, 10) = Field(
        0.0, description="rolling resistance ηr [-]: the rolling moment of a sphere pair is at most "
                         "ηr·min(r1, r2)·|Fn| (0: none); under either contact law")
    rolling_stiffness: Num(0, 1e3) = Field(
        2.0, description="rolling stiffness αr [-]: kr = αr·ks·r1·r2 [N·m/rad] (Yade's alphaKr)")
    twisting_friction: Num(0, 10) = Field(
        0.0, description="twisting resistance ηt [-]: the twisting moment is at most ηt·min(r1, r2)·|Fn| (0: none)")
    twisting_stiffness: Num(0, 1e3) = Field(
        2.0, description="twisting stiffness αt [-]: kt = αt·ks·r1·r2 [N·m/rad] (Yade's alphaKtw)")

    def rolling_resistance(self) -> RollingResistance:
        """The engine's RollingResistance of these keys."""
        return RollingResistance(self.rolling_stiffness, self.rolling_friction, self.twisting_stiffness,
                                 self.twisting_friction)

    @model_validator(mode="before")
    @classmethod
    def _young_from_shear_modulus(cls, data):
        """young = 2·G·(1 + ν) where shear_modulus G is given (as a number; other values fail the
        field's own check)."""
        if not (isinstance(data, dict) and data.get("shear_modulus") is not None):
            return data
        if "young" in data:
            raise SpecError("shear_modulus", data["shear_modulus"], "give young or shear_modulus, not both")
        g, nu = data["shear_modulus"], data.get("poisson", 0.3)
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (g, nu)):
            data = dict(data, young=2.0 * g * (1.0 + nu))
        return data

    @model_validator(mode="after")
    def _constants_fit_the_law(self):
        if self.contact == "hertz_mindlin" and not self.poisson < 0.5:
            raise SpecError("poisson", self.poisson, "Poisson's ratio in [0, 0.5) under contact = 'hertz_mindlin'")
        if self.shear_modulus is not None and self.contact != "hertz_mindlin":
            raise SpecError("shear_modulus", self.shear_modulus, "only with contact = 'hertz_mindlin' (the linear "
                                                                 "law takes young and poisson)")
        return self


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


def count_for_porosity(porosity: float, volume: float, r_mean: float, fuzz: float, grading=None) -> int:
    """Bodies of the mean sphere volume that give a cloud of ``porosity`` in ``volume`` [m³]:
    round((1 − porosity)·volume / E[4/3·π·r³]), the radii uniform in r_mean·(1 ± fuzz) or, with
    ``grading`` (granulab.grading.GradingCurve), the curve's."""
    if grading is not None:
        return grading.count_for((1 - porosity) * volume)
    return int(round((1 - porosity) * volume / mean_sphere_volume(r_mean, fuzz)))


def cell_capacity(cell: float, r_min: float) -> int:
    """Most centres a cubic cell of side ``cell`` [m] of a placement grid can hold: non-overlapping
    spheres of radius ``r_min`` filling the cell grown by r_min on every side at the densest
    packing fraction (0.7405), plus one."""
    return int(math.ceil(0.7405 * (cell + 2 * r_min) ** 3 / (4.0 / 3.0 * math.pi * r_min ** 3))) + 1


def cloud_memory(count: int, spheres_per_body: float, box, r_max: float, r_min: float) -> float:
    """Estimated memory of a prepared sample of ``count`` bodies [bytes]: BYTES_PER_SPHERE per
    sphere, the cloud's placement grid (cells of the largest diameter 2·r_max, room for the centres
    of the smallest spheres, radius r_min [m], at the densest packing) and its random-number pool."""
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


SieveSize = Num(0, 10, lo_open=True, unit="m")
# the keys each distribution of [cloud.grading] takes
GRADING_KEYS = {"sieve": ("sieves", "percent_passing"), "lognormal": ("d50", "sigma"), "rosin_rammler": ("d63", "n"),
                "uniform": ("d_min", "d_max"), "discrete": ("sizes", "percent")}


class GradingSpec(_Spec):
    """The grading curve of the cloud's particles: a sieve curve or a named distribution of the
    diameters (a clump's: its volume-equivalent sphere's), with an optional upscaling and a cut of
    the fines; the sizes are those of the cloud (they grow during compaction, as r_mean does)."""

    distribution: Literal["sieve", "lognormal", "rosin_rammler", "uniform", "discrete"] = Field(
        "sieve", description="'sieve' (sieves and percent_passing), 'lognormal' (d50, sigma), 'rosin_rammler' "
                             "(d63, n), 'uniform' (d_min, d_max, by number) or 'discrete' (sizes, percent)")
    sieves: Optional[list[SieveSize]] = Field(None, description="sieve sizes [m], increasing (distribution 'sieve')")
    percent_passing: Optional[list[Num(0, 100, unit="%")]] = Field(
        None, description="percent passing each sieve, 100 at the largest (distribution 'sieve')")
    basis: Literal["mass", "number"] = Field("mass", description="what the percentages count: 'mass' or 'number'")
    interpolation: Literal["log", "linear"] = Field(
        "log", description="between two sieves, linear in log d ('log') or in d ('linear')")
    d50: Optional[SieveSize] = Field(None, description="median diameter [m] (distribution 'lognormal')")
    sigma: Optional[Num(0, 5, lo_open=True)] = Field(None, description="standard deviation of ln d [-] ('lognormal')")
    d63: Optional[SieveSize] = Field(None, description="diameter that 63.2 % passes [m] ('rosin_rammler')")
    n: Optional[Num(0, 100, lo_open=True)] = Field(None, description="uniformity exponent [-] ('rosin_rammler')")
    d_min: Optional[SieveSize] = Field(None, description="smallest diameter [m] ('uniform')")
    d_max: Optional[SieveSize] = Field(None, description="largest diameter [m] ('uniform')")
    sizes: Optional[list[SieveSize]] = Field(None, description="the diameters [m], increasing (distribution 'discrete')")
    percent: Optional[list[Num(0, 100, lo_open=True, unit="%")]] = Field(
        None, description="percent of the mass (or number, by basis) at each size, 100 in all ('discrete')")
    scale: Num(0, 1e6, lo_open=True) = Field(1.0, description="every size × scale (an upscaled sample) [-]")
    cut_below: Optional[SieveSize] = Field(None, description="leave out the sizes below this [m], after scaling")
    cut_percent: Optional[Num(0, 100, lo_open=True, hi_open=True, unit="%")] = Field(
        None, description="leave out the finest percent of the mass (or give cut_below)")

    @model_validator(mode="after")
    def _complete(self):
        for key in GRADING_KEYS[self.distribution]:
            if getattr(self, key) is None:
                raise SpecError(key, None, f"a value: distribution '{self.distribution}' needs "
                                           f"{' and '.join(GRADING_KEYS[self.distribution])}")
        for other, keys in GRADING_KEYS.items():
            for key in keys:
                if other != self.distribution and key not in GRADING_KEYS[self.distribution] and \
                        getattr(self, key) is not None:
                    raise SpecError(key, getattr(self, key), f"no value with distribution '{self.distribution}' "
                                                             f"(it takes {' and '.join(GRADING_KEYS[self.distribution])})")
        if self.cut_below is not None and self.cut_percent is not None:
            raise SpecError("cut_percent", self.cut_percent, "no value with cut_below (give one of the two)")
        if self.distribution == "uniform" and not self.d_min < self.d_max:
            raise SpecError("d_max", self.d_max, f"more than d_min = {self.d_min:g} m")
        self.curve()  # a curve that cannot be one is refused here, with its key
        return self

    def uncut_curve(self):
        """The curve as given, scaled (granulab.grading.GradingCurve)."""
        from ..grading import GradingCurve

        if self.distribution == "sieve":
            curve = GradingCurve.sieve(self.sieves, self.percent_passing, self.basis, self.interpolation)
        elif self.distribution == "lognormal":
            curve = GradingCurve.lognormal(self.d50, self.sigma, basis=self.basis)
        elif self.distribution == "rosin_rammler":
            curve = GradingCurve.rosin_rammler(self.d63, self.n, basis=self.basis)
        elif self.distribution == "discrete":
            curve = GradingCurve.discrete(self.sizes, self.percent, basis=self.basis)
        else:
            curve = GradingCurve.uniform(self.d_min, self.d_max)
        return curve.scaled(self.scale)

    def curve(self):
        """The cloud's curve: as given, scaled, without the cut fines."""
        return self.cut()[0]

    def cut(self):
        """(the cloud's curve, the fraction of the mass its cut left out [-])."""
        curve = self.uncut_curve()
        if self.cut_below is not None:
            return curve.without_fines(self.cut_below)
        if self.cut_percent is not None:
            return curve.without_finest(self.cut_percent / 100.0)
        return curve, 0.0


class CloudSpec(_Spec):
    """The loose random cloud the sample grows from."""

    box: tuple[Num(0, 1e3, lo_open=True, unit="m"), Num(0, 1e3, lo_open=True, unit="m"),
               Num(0, 1e3, lo_open=True, unit="m")] = Field(
        (0.1, 0.1, 0.2), description="width x, depth y, height z [m]; each side more than the largest diameter")
    cylinder: Optional[tuple[Num(0, 1e3, lo_open=True, unit="m"), Num(0, 1e3, lo_open=True, unit="m")]] = Field(
        None, description="a cylindrical sample instead of the box: [diameter, height] [m] (e.g. [0.05, 0.1]), "
                          "its axis along z, prepared inside a rigid cylinder wall between two platens; each more "
                          "than the largest diameter")
    r_mean: Num(0, 10, lo_open=True, unit="m") = Field(
        0.0022, description="mean cloud radius [m] (particles grow during compaction)")
    r_rel_fuzz: Num(0, 1, hi_open=True) = Field(0.4, description="radii uniform in r_mean·(1 ± fuzz) [-]")
    count: Optional[Int(MIN_BODIES, None)] = Field(
        None, description=f"number of bodies (or give porosity); at most {MAX_BODIES:,} and what the memory holds "
                          f"(about {BYTES_PER_SPHERE / 1e3:g} kB per sphere)")
    porosity: Optional[Fraction] = Field(
        None, description=f"cloud porosity [-], sets the count (or give count): at least {MIN_BODIES} bodies in the box")
    seed: Int(0, None) = Field(1, description="random seed: the same seed gives the same cloud")
    grading: Optional[GradingSpec] = Field(None, description="a grading curve of the diameters, instead of r_mean and "
                                                             "r_rel_fuzz")
    max_count: Optional[Int(MIN_BODIES, None)] = Field(
        None, description="refuse a cloud that needs more bodies than this (known before any is placed)")

    @model_validator(mode="after")
    def _count_or_porosity(self):
        if (self.count is None) == (self.porosity is None):
            raise ValueError("give exactly one of count and porosity")
        if self.grading is not None:
            # (the defaults are let through: a resolved spec, written back, holds them)
            for key in ("r_mean", "r_rel_fuzz"):
                if getattr(self, key) != type(self).model_fields[key].default:
                    raise SpecError(key, getattr(self, key), "no value with [cloud.grading] (the curve sets the sizes)")
        if self.cylinder is not None and self.box != type(self).model_fields["box"].default:
            raise SpecError("box", self.box, "no value with cloud.cylinder (give the box or the cylinder)")
        self._check_box()
        self._check_count()
        return self

    def _check_box(self) -> None:
        """Every side of the box (the cylinder's diameter and height) more than the largest diameter."""
        largest = 2 * self.r_max()
        key, value, what = ("cylinder", self.cylinder, "a cylinder wider and higher than the largest sphere") \
            if self.cylinder else ("box", self.box, "a box wider than the largest sphere on every side")
        if min(self.region_box()) <= largest:
            source = "the grading curve's largest size" if self.grading is not None else \
                "2·cloud.r_mean·(1 + cloud.r_rel_fuzz)"
            raise SpecError(key, value, f"{what}: more than {largest:g} m ({source}), or smaller particles")

    @property
    def shape(self) -> str:
        """'cylinder' or 'box': the sample's shape."""
        return "cylinder" if self.cylinder is not None else "box"

    def region_box(self) -> tuple[float, float, float]:
        """The box the cloud lies in [m]: cloud.box, or the one a cylinder is inscribed in (D, D, H)."""
        if self.cylinder is not None:
            return (self.cylinder[0], self.cylinder[0], self.cylinder[1])
        return tuple(self.box)

    def volume(self) -> float:
        """The sample's volume [m³]: the box's, or the cylinder's π·D²/4·H."""
        if self.cylinder is not None:
            return math.pi * self.cylinder[0] ** 2 / 4 * self.cylinder[1]
        return math.prod(self.box)

    def _where(self) -> str:
        """The region in words for messages: 'cloud.box = [...]' or 'cloud.cylinder = [...]'."""
        return f"cloud.{self.shape} = {list(self.cylinder or self.box)}"

    def _check_count(self) -> None:
        """At most MAX_BODIES bodies (with the memory they take), a cloud loose enough to place,
        at least MIN_BODIES bodies."""
        count = self.body_count()
        if self.max_count is not None and count > self.max_count:
            key, value = ("count", self.count) if self.count is not None else ("porosity", self.porosity)
            raise SpecError(key, value, f"a cloud of at most cloud.max_count = {self.max_count:,} bodies: this one needs "
                                        f"{count:,} (a smaller box, larger particles, a cut of the fines or a larger "
                                        f"max_count)")
        if count > MAX_BODIES:
            key, value = ("count", self.count) if self.count is not None else ("porosity", self.porosity)
            need = cloud_memory(count, 1, self.region_box(), self.r_max(), self.r_min())
            raise SpecError(key, value, f"at most {MAX_BODIES:,} bodies (this cloud has {count:,}: about {_bytes(need)} "
                                        f"of memory at {BYTES_PER_SPHERE / 1e3:g} kB per sphere and more per clump)")
        if self.count is not None and self.cloud_porosity() < MIN_CLOUD_POROSITY:
            raise SpecError("count", self.count,
                            f"a cloud loose enough to place at random: {self.count:,} bodies in {self._where()} "
                            f"with cloud.r_mean = {self.r_mean:g} m give a cloud porosity of "
                            f"{self.cloud_porosity():.3g}, below {MIN_CLOUD_POROSITY} (fewer bodies, a larger box or "
                            f"a smaller r_mean)")
        if count < MIN_BODIES:
            raise SpecError("porosity", self.porosity,
                            f"a cloud of at least {MIN_BODIES} bodies: cloud.porosity = {self.porosity:g} gives {count} "
                            f"in {self._where()} with cloud.r_mean = {self.r_mean:g} m (a larger box, a "
                            f"smaller r_mean or a lower porosity)")

    def size_curve(self):
        """The grading curve of the diameters (granulab.grading.GradingCurve), or None for radii
        uniform in r_mean·(1 ± fuzz)."""
        return self.grading.curve() if self.grading is not None else None

    def r_max(self) -> float:
        """The largest radius of the cloud [m]."""
        curve = self.size_curve()
        return 0.5 * float(curve.sizes[-1]) if curve is not None else self.r_mean * (1 + self.r_rel_fuzz)

    def r_min(self) -> float:
        """The smallest radius of the cloud [m]."""
        curve = self.size_curve()
        return 0.5 * float(curve.sizes[0]) if curve is not None else self.r_mean * (1 - self.r_rel_fuzz)

    def mean_body_volume(self) -> float:
        """E[4/3·π·r³] of the radii by number [m³] (a clump has its sphere's volume): of the grading
        curve, or of radii uniform in r_mean·(1 ± fuzz)."""
        curve = self.size_curve()
        return curve.mean_volume() if curve is not None else mean_sphere_volume(self.r_mean, self.r_rel_fuzz)

    def body_count(self) -> int:
        """The number of bodies: count, or the porosity's (1 − porosity)·box volume / mean body volume."""
        if self.count is not None:
            return self.count
        return count_for_porosity(self.porosity, self.volume(), self.r_mean, self.r_rel_fuzz, self.size_curve())

    def cloud_porosity(self) -> float:
        """The porosity of the cloud (as given, or that of count bodies of the mean volume) [-]."""
        if self.porosity is not None:
            return self.porosity
        return 1 - self.count * self.mean_body_volume() / self.volume()


class CompactionSpec(_Spec):
    """Internal compaction between six fixed, frictionless walls.

    All particles grow until the mean wall stress reaches ``stress`` and the unbalanced force is
    below ``unbalanced_max``."""

    stress: Stress = Field(200e3, description=f"target isotropic stress [Pa], at most material.young/{STRESS_PER_YOUNG}")
    friction_deg: Angle = Field(
        30.0, description="particle friction during compaction [degree] (0 gives the densest sample)")
    unbalanced_max: Fraction = Field(0.03, description="stop when the unbalanced force is below [-]")
    damping: Damping = Field(0.03, description="Cundall damping ratio [-]")
    dt_factor: Optional[DtFactor] = Field(None, description=DT_FACTOR_HELP)
    target_porosity: Optional[Fraction] = Field(
        None, description="reach this porosity by lowering the friction step by step from friction_deg, "
                          "compacting again at the same stress after each step (REFD, Radius Expansion with Friction Decrease), "
                          "to within 0.5 % of it [-]; none: as compacted (give at most one of target_porosity, "
                          "target_void_ratio and target_relative_density)")
    target_void_ratio: Optional[Num(0, 10, lo_open=True)] = Field(
        None, description="reach this void ratio e = n/(1 − n) [-] by REFD as target_porosity does (the porosity "
                          "n = e/(1 + e), to within 0.5 % of n); a void ratio outside what the cloud reaches (e "
                          "compacted at friction_deg, down to e compacted without friction) is an error that "
                          "gives the range; none: as compacted")
    target_relative_density: Optional[Num(0, 1)] = Field(
        None, description="reach this relative density Dr = (e_max − e)/(e_max − e_min) [-] by REFD as "
                          "target_porosity does, 0 the loosest and 1 the densest: e_max is the void ratio "
                          "compacted at friction_deg, e_min the one compacted without friction, both measured on "
                          "this cloud (the same seed) at stress and stored with the sample (0 keeps the sample "
                          "compacted at friction_deg, 1 is the frictionless compaction itself); none: as compacted")
    anisotropic_stress: Optional[tuple[Stress, Stress, Stress]] = Field(
        None, description=f"after the isotropic compaction, bring x, y, z to these stresses [Pa] with the "
                          f"wall servo (each at most material.young/{STRESS_PER_YOUNG}); none: stay isotropic")
    servo_speed: Num(0, 100, lo_open=True, unit="m/s") = Field(
        0.1, description="reference speed v_ref of the wall servo [m/s]")
    max_steps: Steps = Field(2_000_000, description="give up after this many steps")

    @model_validator(mode="after")
    def _one_target(self):
        given = [key for key in TARGET_KEYS if getattr(self, key) is not None]
        if len(given) > 1:
            raise SpecError(given[1], getattr(self, given[1]),
                            f"no value with {given[0]} (give only one of {', '.join(TARGET_KEYS[:-1])} or "
                            f"{TARGET_KEYS[-1]})")
        if self.target_relative_density is not None and self.friction_deg == 0:
            raise SpecError("target_relative_density", self.target_relative_density,
                            "a compaction friction_deg above 0: e_max is the state compacted at friction_deg, which "
                            "at 0° is e_min's (e.g. friction_deg = 30)")
        return self

    def target_key(self) -> Optional[str]:
        """The target key given (one of TARGET_KEYS), or None: compacted as it comes."""
        return next((key for key in TARGET_KEYS if getattr(self, key) is not None), None)


# the keys of [compaction] that ask for a density, at most one of them
TARGET_KEYS = ("target_porosity", "target_void_ratio", "target_relative_density")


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
        aniso = self.compaction.anisotropic_stress
        if self.cloud.cylinder is not None and aniso is not None and aniso[0] != aniso[1]:
            raise SpecError("compaction.anisotropic_stress", list(aniso),
                            "σx = σy in a cylinder (its radial stress is both): [σr, σr, σz]")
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
