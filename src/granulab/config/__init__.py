"""Spec files: TOML (or a dict) → validated, frozen spec objects (pydantic).

Every bad value is a :class:`~granulab.errors.SpecError` that names the key (dotted path), the
value and what is allowed. Units are SI: m, kg, s, Pa; angles in degrees. Numbers are strict: a
boolean, a string or a non-finite value is never taken for a number, and every physical value has
a range that is physically meaningful (listed by ``granulab keys``).

A preparation spec has the tables ``[material]``, ``[particles]``, ``[cloud]``, ``[compaction]``.
A test spec has ``[sample]`` (a sample file, or a preparation run first), ``[test]``,
``[record]`` and ``[output]``. A campaign spec has a base run spec and its sweep.

    base.py         strict numbers with ranges, the frozen base model, limits, TOML reading, validation
    preparation.py  MaterialSpec, ParticlesSpec, CloudSpec, CompactionSpec → PreparationSpec
    run.py          SampleSpec, TestSpec (with MembraneSpec, EquivalentForceSpec), RecordSpec, OutputSpec → RunSpec
    campaign.py     CampaignSpec
    calibration.py  CalibrationSpec (with ParameterSpec, CurveSpec, MisfitSpec, SearchSpec, BudgetSpec, ...)
    reference.py    spec_reference: every key with its default, meaning and range
"""

from .base import (BYTES_PER_SPHERE, CLOUD_FIXED_BYTES, MAX_BODIES, MAX_TEST_STEPS, MIN_BODIES, MIN_CLOUD_POROSITY,
                   STRESS_PER_YOUNG, Int, Num, Range, check_test_steps, dt_factor_for, load_toml, read_text,
                   spec_as_toml_dict)
from .calibration import CalibrationSpec, calibration_spec
from .campaign import CampaignSpec, campaign_spec
from .preparation import (CloudSpec, CompactionSpec, MaterialSpec, ParticlesSpec, PreparationSpec, TemplateSpec,
                          cell_capacity, cloud_memory, count_for_porosity, load_preparation_spec, mean_sphere_volume,
                          preparation_spec)
from .reference import spec_reference
from .run import (EquivalentForceSpec, MembraneSpec, OutputSpec, RecordSpec, RunSpec, SampleSpec, TestSpec,
                  load_run_spec, run_spec)

__all__ = ["BYTES_PER_SPHERE", "CLOUD_FIXED_BYTES", "MAX_BODIES", "MAX_TEST_STEPS", "MIN_BODIES", "MIN_CLOUD_POROSITY",
           "STRESS_PER_YOUNG", "Int", "Num", "Range", "check_test_steps", "dt_factor_for", "load_toml", "read_text", "spec_as_toml_dict",
           "CalibrationSpec", "calibration_spec", "CampaignSpec", "campaign_spec", "CloudSpec", "CompactionSpec", "MaterialSpec", "ParticlesSpec",
           "PreparationSpec", "TemplateSpec", "cell_capacity", "cloud_memory", "count_for_porosity",
           "load_preparation_spec", "mean_sphere_volume", "preparation_spec", "spec_reference",
           "EquivalentForceSpec", "MembraneSpec", "OutputSpec", "RecordSpec", "RunSpec", "SampleSpec", "TestSpec",
           "load_run_spec", "run_spec"]
