"""Spec files: TOML (or a dict) → validated, frozen spec objects (pydantic).

Every bad value is a :class:`~granulab.errors.SpecError` that names the key (dotted path), the
value and what is allowed. Units are SI: m, kg, s, Pa; angles in degrees.

This module holds the sample-preparation part of a spec (tables ``[material]``, ``[particles]``,
``[cloud]``, ``[compaction]``); the test part comes with the compression tests.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Literal, Optional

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
