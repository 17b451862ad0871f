"""The stages of a multi-stage test (``[[test.stages]]``): each stage's control and its end.

A staged test runs its stages one after the other on the same sample, with one history (its
``stage`` column numbers them from 1) and one results folder. Every stage controls the platens
(z walls) and the lateral walls (x, y) in one of these ways (compression positive):

* ``isotropic``: every wall servo-controlled to ``mean_stress`` (compression or unloading);
* ``anisotropic``: the platens to ``axial_stress`` and the lateral walls to K·σ1, K = ``stress_ratio``;
* ``oedometer``: lateral walls fixed (εx = εy = 0 exactly), platens strain- or stress-controlled;
* ``drained``: lateral walls servo-controlled along a stress path (constant σ3, constant p, or a
  slope dq/dp), platens strain-controlled (``strain_rate``, negative for extension or unloading)
  or stress-controlled (``axial_stress``);
* ``undrained``: constant volume (the lateral walls follow the platens so that V stays the
  stage's start volume), platens strain-controlled;
* ``cyclic``: platens strain-controlled, reversing at ``q_amplitude`` or ``strain_amplitude`` about
  the stage's start, drained (constant σ3) or undrained (constant volume).

A stress target is reached when every servo-controlled wall is within ``tolerance`` of it and the
unbalanced force is below ``until_unbalanced``; a strain-controlled stage ends at its first
``until_*`` reached (the platens land on ``until_axial_strain``, the stage's own axial strain from
its start, exactly).
"""

from __future__ import annotations

from typing import Literal, Optional

from pydantic import Field, model_validator

from .base import Int, Num, Positive, Steps, Stress, _Spec

STAGE_TYPES = ("isotropic", "anisotropic", "oedometer", "drained", "undrained", "cyclic")
SIGNED_STRESS = Num(-1e11, 1e11, unit="Pa")

# the keys each stage type takes besides type, name, tolerance, until_unbalanced and max_steps
STAGE_KEYS = {
    "isotropic": {"mean_stress", "stress_rate"},
    "anisotropic": {"axial_stress", "stress_ratio", "stress_rate"},
    "oedometer": {"axial_stress", "stress_rate", "strain_rate", "until_axial_strain", "until_stress_axial"},
    "drained": {"axial_stress", "stress_rate", "strain_rate", "confining_stress", "path", "dq_dp", "until_axial_strain",
                "until_q", "until_p", "until_stress_axial"},
    "undrained": {"strain_rate", "until_axial_strain", "until_q", "until_p", "until_stress_axial",
                  "until_pore_pressure_ratio"},
    "cyclic": {"drainage", "strain_rate", "confining_stress", "q_amplitude", "strain_amplitude", "cycles",
               "until_double_amplitude_strain", "until_pore_pressure_ratio"},
}
COMMON_KEYS = {"type", "name", "tolerance", "until_unbalanced", "max_steps"}
STRAIN_ENDS = ("until_axial_strain", "until_q", "until_p", "until_stress_axial", "until_pore_pressure_ratio")
CYCLIC_ENDS = ("cycles", "until_double_amplitude_strain", "until_pore_pressure_ratio")


class StageSpec(_Spec):
    """One stage of a multi-stage test, run on the sample as the stage before left it (its keys
    depend on its type: granulab keys lists them all, the stages how-to shows each type)."""

    type: Literal[STAGE_TYPES] = Field(description="isotropic, anisotropic, oedometer, drained, undrained or cyclic "
                                                   "(what each controls: the stages how-to)")
    name: Optional[str] = Field(None, description="the stage's name in the summary and the plots (default: its type)")
    mean_stress: Optional[Stress] = Field(None, description="isotropic: the stress every wall is brought to [Pa] "
                                                            "(default: test.confining_stress)")
    axial_stress: Optional[Stress] = Field(
        None, description="anisotropic, oedometer, drained: the platens' target stress σ1 [Pa] (a stress-controlled "
                          "stage; without it oedometer and drained stages are strain-controlled)")
    stress_ratio: Optional[Num(0.05, 20)] = Field(None, description="anisotropic: K = σ3/σ1 of the lateral walls [-]")
    stress_rate: Optional[Positive] = Field(
        None, description="rate at which a stress target moves from the stage's start to its value [Pa/s] "
                          "(default: the target is set at once)")
    strain_rate: Optional[Num(-1e3, 1e3)] = Field(
        None, description="axial strain rate of the platens [1/s] (of the test's initial height): positive "
                          "compresses, negative extends or unloads (default: test.strain_rate)")
    confining_stress: Optional[Stress] = Field(
        None, description="drained, cyclic drained: σ3 of the lateral walls [Pa] on the constant-σ3 path (default: "
                          "the σ3 the stage starts at)")
    path: Literal["constant_sigma3", "constant_p", "slope"] = Field(
        "constant_sigma3", description="drained: the stress path of the lateral walls: constant σ3, constant "
                                       "p = (σ1 + 2σ3)/3, or the slope dq/dp = dq_dp from the stage's start")
    dq_dp: Optional[Num(-100, 100)] = Field(None, description="drained, path = 'slope': dq/dp of the path [-] (3: "
                                                             "constant σ3; -1.5: constant σ1)")
    until_axial_strain: Optional[Num(-0.9, 0.9)] = Field(
        None, description="end after this axial strain of the stage, from its start [-]: positive compresses, negative "
                          "extends (the platens land on it exactly)")
    until_q: Optional[SIGNED_STRESS] = Field(None, description="end when q = σ1 − σ3 reaches this [Pa] (negative: "
                                                               "extension)")
    until_p: Optional[Stress] = Field(None, description="end when the mean effective stress p reaches this [Pa]")
    until_stress_axial: Optional[Stress] = Field(None, description="end when σ1 (the platens' stress) reaches this [Pa]")
    drainage: Literal["drained", "undrained"] = Field("undrained", description="cyclic: constant σ3 (drained) or "
                                                                               "constant volume (undrained)")
    q_amplitude: Optional[Positive] = Field(None, description="cyclic: the platens reverse when q is this far above "
                                                              "or below the stage's starting q [Pa]")
    strain_amplitude: Optional[Num(0, 0.5, lo_open=True)] = Field(
        None, description="cyclic: the platens reverse this far above or below the stage's starting axial strain [-]")
    cycles: Optional[Int(1, 1_000_000)] = Field(None, description="cyclic: end after this many cycles (a cycle: one "
                                                                  "compression and one extension reversal)")
    until_double_amplitude_strain: Optional[Num(0, 1, lo_open=True)] = Field(
        None, description="cyclic: end when the axial strain's range within one cycle reaches this [-] (e.g. 0.05)")
    until_pore_pressure_ratio: Optional[Num(0, 1, lo_open=True)] = Field(
        None, description="undrained, cyclic undrained: end when ru = u/p0 reaches this [-] (u the pore pressure, p0 "
                          "the mean stress at the stage's start; 0.95: liquefaction)")
    tolerance: Num(0, 0.5, lo_open=True) = Field(0.005, description="a stress target is reached within this relative "
                                                                    "error [-]")
    until_unbalanced: Num(0, 1, lo_open=True) = Field(
        0.05, description="and with the unbalanced force below this [-] (stress-controlled stages)")
    max_steps: Steps = Field(10_000_000, description="a stage that has not ended after this many steps stops the run "
                                                     "(with what it recorded)")

    @model_validator(mode="after")
    def _keys_of_type(self):
        # (a key at its default counts as not given: a resolved spec, written with every default, reads back)
        given = {k for k, f in type(self).model_fields.items() if getattr(self, k) != f.default} - COMMON_KEYS
        extra = sorted(given - STAGE_KEYS[self.type])
        if extra:
            raise ValueError(f"{', '.join(extra)} not a key of a stage of type {self.type!r} (its keys: "
                             f"{', '.join(sorted(STAGE_KEYS[self.type] | COMMON_KEYS))})")
        need = None
        if self.type == "anisotropic" and (self.axial_stress is None or self.stress_ratio is None):
            need = "an anisotropic stage needs axial_stress and stress_ratio"
        elif self.type in ("oedometer", "drained", "undrained") and self.axial_stress is None and \
                not any(getattr(self, k, None) is not None for k in STRAIN_ENDS):
            need = f"a strain-controlled {self.type} stage needs an end: one of " + \
                   ", ".join(k for k in STRAIN_ENDS if k in STAGE_KEYS[self.type])
        elif self.type in ("oedometer", "drained") and self.axial_stress is not None and self.strain_rate is not None:
            need = f"a {self.type} stage is stress-controlled (axial_stress) or strain-controlled (strain_rate), not both"
        elif self.type == "drained" and (self.path == "slope") != (self.dq_dp is not None):
            need = "give dq_dp exactly for path = 'slope'"
        elif self.dq_dp is not None and (abs(self.dq_dp) < 0.1 or abs(self.dq_dp + 1.5) < 0.1):
            near = "0 (constant q)" if abs(self.dq_dp) < 0.1 else "-1.5 (constant σ1)"
            need = (f"dq_dp = {self.dq_dp:g} is too close to {near}, which strain-controlled platens cannot follow: "
                    f"|dq_dp| and |dq_dp + 1.5| at least 0.1")
        elif self.type == "cyclic":
            if (self.q_amplitude is None) == (self.strain_amplitude is None):
                need = "a cyclic stage needs one of q_amplitude and strain_amplitude"
            elif not any(getattr(self, k) is not None for k in CYCLIC_ENDS):
                need = "a cyclic stage needs an end: one of " + ", ".join(CYCLIC_ENDS)
            elif self.drainage == "drained" and self.until_pore_pressure_ratio is not None:
                need = "until_pore_pressure_ratio needs drainage = 'undrained' (a drained stage has no pore pressure)"
        if self.strain_rate == 0:
            need = "strain_rate must not be 0 (positive compresses, negative extends)"
        if self.until_axial_strain == 0:
            need = "until_axial_strain must not be 0 (positive compresses, negative extends)"
        elif self.until_axial_strain is not None and self.strain_rate is not None and \
                (self.until_axial_strain > 0) != (self.strain_rate > 0):
            need = (f"until_axial_strain = {self.until_axial_strain:g} and strain_rate = {self.strain_rate:g} point "
                    f"different ways: give both the same sign (positive compresses), or leave strain_rate out")
        if need:
            raise ValueError(need)
        return self

    def label(self, number: int) -> str:
        """The stage's name, or its type with its number ("2: drained")."""
        return self.name or f"{number}: {self.type}"
