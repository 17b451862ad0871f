"""The calibration spec (``granulab calibrate CALIBRATION.toml``): a base run spec, the
parameters to calibrate with their ranges, the measured curves, the misfit, the search and its
budget (granulab.lab.calibration runs it)."""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, model_validator

from .base import Int, Num, _Spec, _validate
from ..errors import SpecError

Weight = Num(0, None)


class ParameterSpec(_Spec):
    """One parameter to calibrate (an array of tables ``[[parameters]]``): any run-spec key by its
    dotted name, its range and the scale it is searched on."""

    key: str = Field(description="dotted run-spec key, e.g. test.particle_friction_deg or "
                                  "sample.prepare.material.young (as granulab keys lists them)")
    low: Num() = Field(description="lowest value tried, in the key's unit")
    high: Num() = Field(description="highest value tried, in the key's unit")
    scale: Literal["linear", "log"] = Field(
        "linear", description="searched uniformly in the value (linear) or in its logarithm (log: for a key that "
                              "spans a factor of several, such as a Young modulus)")

    @model_validator(mode="after")
    def _range(self):
        if not self.high > self.low:
            raise SpecError("high", self.high, f"greater than low = {self.low:g}")
        if self.scale == "log" and not self.low > 0:
            raise SpecError("low", self.low, "greater than 0 with scale = 'log'")
        return self


class CurveSpec(_Spec):
    """One measured curve (an array of tables ``[[curves]]``): a CSV file and the base run it is
    compared with (the base spec with this curve's ``set`` keys, e.g. its confining stress)."""

    file: str = Field(description="CSV file (relative to the calibration file): a header line with the columns "
                                  "axial_strain, q or stress_ratio, and optionally volumetric_strain (compression "
                                  "positive); lines starting with # are comments")
    name: Optional[str] = Field(None, description="name in tables and plots (default: the file's stem)")
    weight: Weight = Field(1.0, description="weight of this curve in the misfit [-]")
    strain_unit: Literal["fraction", "percent"] = Field(
        "fraction", description="unit of the strain columns: fractions (0.01) or per cent (1.0)")
    stress_unit: Literal["Pa", "kPa", "MPa"] = Field("Pa", description="unit of the q column")
    set: dict = Field(default_factory=dict, description="dotted run-spec key → value for this curve's base run, "
                                                        "e.g. \"test.confining_stress\" = 100e3")


class MisfitSpec(_Spec):
    """How a simulated curve is compared with a measured one (granulab.analysis.misfit): the
    normalised RMS distance of q (or q/p) and of εv on the measured strains, with optional emphasis
    on the peak, the stiffness E50 and the dilatancy rate."""

    q_weight: Weight = Field(1.0, description="weight of the deviator stress q (or the stress ratio q/p) term [-]")
    volumetric_weight: Weight = Field(1.0, description="weight of the volumetric strain εv term (0 when the "
                                                       "curve has no volumetric_strain column) [-]")
    peak_weight: Weight = Field(0.0, description="weight of the peak term: relative difference of the peaks of q "
                                                 "(or q/p), squared [-]")
    stiffness_weight: Weight = Field(0.0, description="weight of the stiffness term: relative difference of E50 "
                                                      "(secant modulus at half the peak), squared [-]")
    dilatancy_weight: Weight = Field(0.0, description="weight of the dilatancy term: difference of the dilatancy "
                                                      "rate −dεv/dε1 over the last half of the strain range, "
                                                      "relative to the measured one (at least 0.1), squared [-]")

    @model_validator(mode="after")
    def _something(self):
        if not (self.q_weight + self.volumetric_weight + self.peak_weight + self.stiffness_weight
                + self.dilatancy_weight) > 0:
            raise SpecError("q_weight", self.q_weight, "a misfit with at least one weight greater than 0")
        return self


class SearchSpec(_Spec):
    """The search (optuna): its sampler, seed and batches."""

    sampler: Literal["tpe", "random"] = Field(
        "tpe", description="tpe: optuna's tree-structured Parzen estimator (multivariate, with a constant liar "
                           "within a batch); random: uniform random sets (for comparison)")
    seed: Int(0, 2**32 - 1) = Field(0, description="seed of the sampler: the same seed and results give the same "
                                                   "proposals, so a resumed calibration ends as an uninterrupted one")
    batch: Int(1, 1000) = Field(4, description="parameter sets proposed at once (run in parallel by the campaign)")
    startup_trials: Int(1, 100_000) = Field(8, description="random parameter sets before the sampler models the "
                                                           "misfit")


class BudgetSpec(_Spec):
    """When the calibration stops: the budget, or a fit that no longer improves."""

    trials: Int(1, 100_000) = Field(40, description="parameter sets to try at most (each one simulation per curve)")
    minutes: Optional[Num(0, None, lo_open=True, unit="min")] = Field(
        None, description="wall-clock limit [min], over all the sittings of this calibration: no batch starts after "
                          "it (the running one finishes)")
    patience: Optional[Int(1, 100_000)] = Field(
        4, description="stop when the best misfit has not improved by min_improvement in this many batches after "
                       "the startup trials (none: only the budget stops)")
    min_improvement: Num(0, 1, hi_open=True) = Field(0.01, description="relative improvement of the best misfit that "
                                                                       "counts for patience [-]")


class CredibleSpec(_Spec):
    """The credible range of each parameter: the good sets are those whose misfit is at most
    (1 + tolerance) × the best; the range is bracketed by the nearest values tried on either side
    of theirs by sets that are not good (or the ends of the searched range)."""

    tolerance: Num(0, None, lo_open=True) = Field(
        1.0, description="a set is good when its misfit ≤ (1 + tolerance) × the best (1: the RMS distance at most "
                         "√2 × the best's) [-]")


class SyntheticSpec(_Spec):
    """Synthetic data (``granulab calibrate --synthetic``): the curves' files made by granulab at
    known parameters, plus Gaussian noise."""

    parameters: dict[str, Union[float, int, str, bool]] = Field(
        description="dotted run-spec key → the true value (the keys calibrated, and any other)")
    noise: Num(0, 1) = Field(0.02, description="standard deviation of the noise, relative to each column's range "
                                               "over the curve [-]")
    seed: Int(0, 2**32 - 1) = Field(0, description="seed of the noise")
    points: Int(3, 100_000) = Field(40, description="points of each curve, evenly spaced in axial strain from 0 to "
                                                    "the end of the run")


class CalibrationSpec(_Spec):
    """A calibration: the base run spec, the parameters, the measured curves, the misfit, the
    search and its budget."""

    base: Union[str, dict] = Field(description="the base run spec: a file (relative to the calibration file) or a "
                                               "table; any test type")
    folder: str = Field("results/calibration", description="calibration folder, relative to the current directory; "
                        "one that holds another calibration is not overwritten (FOLDER-2, ...)")
    parameters: Annotated[list[ParameterSpec], Field(min_length=1)] = Field(
        description="the parameters to calibrate ([[parameters]] tables)")
    curves: Annotated[list[CurveSpec], Field(min_length=1)] = Field(
        description="the measured curves ([[curves]] tables); each its own base run")
    misfit: MisfitSpec = MisfitSpec()
    search: SearchSpec = SearchSpec()
    budget: BudgetSpec = BudgetSpec()
    credible: CredibleSpec = CredibleSpec()
    synthetic: Optional[SyntheticSpec] = Field(None, description="true values and noise of synthetic curves")
    workers: Optional[Annotated[int, Field(ge=1)]] = Field(None, description="simulations at the same time (local "
                                                                            "processes or Dask tasks; default 2)")
    threads_per_run: Optional[Annotated[int, Field(ge=1)]] = Field(None, description="numba threads of each "
                                                                                     "simulation")
    scheduler: Optional[str] = Field(None, description="Dask scheduler address (tcp://host:port); none: a local "
                                                       "process pool")
    set: dict = Field(default_factory=dict, description="dotted spec key → value for every simulation (by default "
                                                        "record.snapshots, output.vtk and output.plots are false)")

    @model_validator(mode="after")
    def _distinct(self):
        keys = [p.key for p in self.parameters]
        for i, key in enumerate(keys):
            if key in keys[:i]:
                raise SpecError(f"parameters[{i + 1}].key", key, "a key not calibrated twice")
        names = [c.name for c in self.curves if c.name is not None]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise SpecError("curves.name", name, "a name no other curve has")
        if not math.isfinite(sum(c.weight for c in self.curves)) or not sum(c.weight for c in self.curves) > 0:
            raise SpecError("curves.weight", [c.weight for c in self.curves], "weights whose sum is greater than 0")
        return self


def calibration_spec(data: dict, where: str | None = None) -> CalibrationSpec:
    """Validate a calibration dict; a bad value is a SpecError naming its key (an item of an
    array of tables counted from 1: parameters[2].low)."""
    return _validate(CalibrationSpec, data, where)
