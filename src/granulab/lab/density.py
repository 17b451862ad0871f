"""The density of a sample as a geotechnical engineer states it: porosity, void ratio, relative density.

    e = n / (1 − n)        n = e / (1 + e)        (void ratio e [-], porosity n [-])
    Dr = (e_max − e) / (e_max − e_min)             (relative density [-]: 0 loosest, 1 densest)

e_max and e_min are the loosest and densest states this material reaches by internal compaction
(granulab.lab.compaction) at the compaction stress, both from the same cloud (the same seed):
e_max compacted with the compaction friction ``compaction.friction_deg``, e_min compacted
without friction. They belong to the material *and to this preparation*: they are not the
e_max and e_min a laboratory test on a sand measures (pouring, vibrating), which differ.
Porosities are box porosities: 1 − (particle volume) / (volume between the walls).

``prepare`` stores them in the sample's metadata (``save_sample`` writes it into the sample
file's ``meta`` attribute) under these keys, each present only where it was measured:

    void_ratio          e of the sample as prepared [-]
    e_max               e compacted at ``e_max_friction_deg`` [-], with maximum_porosity [-]
    e_max_friction_deg  the compaction friction of e_max [degree]
    e_min               e compacted without friction [-], with minimum_porosity [-]
    relative_density    Dr of the sample [-], where both e_min and e_max are known (e_max > e_min)

What is measured: every preparation's first compaction is at friction_deg, so e_max is known
whenever friction_deg > 0 (and a frictionless one is e_min's state itself). e_min's own
compaction (a fresh cloud, friction 0) is run for target_relative_density, and for
target_porosity or target_void_ratio only where REFD has friction steps to take (the target is
not within the band of e_max) or a target is out of range (the error gives the range). With
anisotropic_stress, e_max and e_min are those of the isotropic compaction; void_ratio and
relative_density are the sample's after the servo.

:func:`sample_density` reads them back from a metadata dict or a sample file; a file written
before these keys existed gives None for what it does not hold (e_min and e_max unknown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional


def void_ratio(porosity: float) -> float:
    """e = n / (1 − n) [-] of a porosity n [-] in [0, 1)."""
    return porosity / (1.0 - porosity)


def porosity_of(void_ratio: float) -> float:
    """n = e / (1 + e) [-] of a void ratio e >= 0 [-]."""
    return void_ratio / (1.0 + void_ratio)


def relative_density(e: float, e_min: float, e_max: float) -> float:
    """Dr = (e_max − e) / (e_max − e_min) [-]; e_max > e_min."""
    return (e_max - e) / (e_max - e_min)


def void_ratio_at(dr: float, e_min: float, e_max: float) -> float:
    """The void ratio of a relative density Dr [-]: e = e_max − Dr·(e_max − e_min) [-]."""
    return e_max - dr * (e_max - e_min)


@dataclass(frozen=True)
class SampleDensity:
    """The density of a prepared sample (see the module doc); None where it is not known."""

    porosity: Optional[float]            # n of the sample [-]
    void_ratio: Optional[float]          # e = n/(1 − n) [-]
    e_min: Optional[float] = None        # e compacted without friction [-]
    e_max: Optional[float] = None        # e compacted with e_max_friction_deg [-]
    e_max_friction_deg: Optional[float] = None  # [degree]
    relative_density: Optional[float] = None    # Dr = (e_max − e)/(e_max − e_min) [-]
    stress: Optional[float] = None       # the compaction stress e_min and e_max hold at [Pa]

    @classmethod
    def from_meta(cls, meta: dict) -> "SampleDensity":
        """From the metadata of a sample (``load_sample``'s second value, or ``prepare``'s)."""
        def number(key):
            value = meta.get(key)
            return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None

        n = number("porosity")
        e = number("void_ratio")
        if e is None and n is not None and n < 1:
            e = void_ratio(n)  # a file from before the void ratio was stored
        e_min, e_max = number("e_min"), number("e_max")
        dr = number("relative_density")
        if dr is None and None not in (e, e_min, e_max) and e_max > e_min:
            dr = relative_density(e, e_min, e_max)
        stress = (meta.get("spec") or {}).get("compaction", {}).get("stress")
        return cls(n, e, e_min, e_max, number("e_max_friction_deg"), dr,
                   float(stress) if isinstance(stress, (int, float)) else None)

    def summary(self) -> str:
        """One line for a report: 'void ratio e = 0.712, relative density Dr = 0.37 (e_min = 0.613
        without friction, e_max = 0.771 at friction 30°, at 200 kPa)'; what is not known is left out
        or said so."""
        if self.void_ratio is None:
            return "void ratio unknown"
        text = f"void ratio e = {self.void_ratio:.3f}"
        if self.relative_density is not None:
            text += f", relative density Dr = {self.relative_density:.2f}"
        ends = []
        if self.e_min is not None:
            ends.append(f"e_min = {self.e_min:.3f} without friction")
        if self.e_max is not None:
            friction = f" at friction {self.e_max_friction_deg:g}°" if self.e_max_friction_deg is not None else ""
            ends.append(f"e_max = {self.e_max:.3f}{friction}")
        if self.e_min is None and self.e_max is not None:
            ends.append("e_min not measured")
        if ends and self.stress is not None:
            ends.append(f"at {self.stress / 1e3:.4g} kPa")
        return text + (f" ({', '.join(ends)})" if ends else "")


def sample_density(sample: dict | str | Path) -> SampleDensity:
    """The SampleDensity of a sample: its metadata dict, or the path of its sample file."""
    if not isinstance(sample, dict):
        from ..io.samples import load_sample

        sample = load_sample(sample)[1]
    return SampleDensity.from_meta(sample)
