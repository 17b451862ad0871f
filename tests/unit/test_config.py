"""Spec validation: every bad value is a SpecError naming the key and the value."""

import pytest

from granulab.config import PreparationSpec, load_preparation_spec, preparation_spec
from granulab.errors import SpecError

BAD = [
    ("material.young", 0.0), ("material.young", -1.0), ("material.poisson", -0.1), ("material.density", 0.0),
    ("material.friction_deg", 90.0), ("material.friction_deg", -1.0),
    ("cloud.box", [0.1, 0.0, 0.2]), ("cloud.box", [0.1, 0.1]), ("cloud.r_mean", -0.001), ("cloud.r_rel_fuzz", 1.0),
    ("cloud.count", 0), ("cloud.porosity", 1.5), ("cloud.seed", -3),
    ("compaction.stress", 0.0), ("compaction.friction_deg", 95.0), ("compaction.unbalanced_max", 0.0),
    ("compaction.damping", 1.0), ("compaction.dt_factor", 1.5), ("compaction.target_porosity", 0.0),
    ("compaction.max_steps", 0), ("compaction.unknown_key", 1), ("compaction.anisotropic_stress", [1e5, -1.0, 2e5]),
    ("compaction.servo_speed", 0.0),
]


@pytest.mark.parametrize("key, value", BAD)
def test_bad_value_names_key_and_value(key, value):
    table, field = key.split(".")
    data = {"cloud": {"count": 100}}
    data.setdefault(table, {})[field] = value
    with pytest.raises(SpecError) as info:
        preparation_spec(data)
    assert info.value.key.startswith(key)
    # the offending value itself is in the message (for a list: the bad element, or the list)
    shown = [repr(value)] + ([repr(v) for v in value] if isinstance(value, list) else [])
    assert any(f"= {s}" in str(info.value) for s in shown), str(info.value)


def test_count_or_porosity_exactly_one():
    with pytest.raises(SpecError, match="exactly one of count and porosity"):
        preparation_spec({"cloud": {"count": 10, "porosity": 0.8}})
    with pytest.raises(SpecError, match="exactly one of count and porosity"):
        preparation_spec({"cloud": {"seed": 2}})


def test_defaults_are_the_calibration_set_up():
    spec = PreparationSpec()
    assert spec.cloud.count == 8300 and spec.cloud.box == (0.1, 0.1, 0.2) and spec.cloud.r_mean == 0.0022
    assert spec.compaction.stress == 200e3 and spec.material.young == 2e8 and spec.compaction.damping == 0.03


def test_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[cloud\ncount = 3")
    with pytest.raises(SpecError, match="valid TOML"):
        load_preparation_spec(bad)
    with pytest.raises(SpecError, match="readable"):
        load_preparation_spec(tmp_path / "missing.toml")
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("[cloud]\ncount = -5\n")
    with pytest.raises(SpecError) as info:
        load_preparation_spec(wrong)
    assert str(wrong) in str(info.value) and "cloud.count" in str(info.value)


def test_every_spec_key_is_documented_with_a_description():
    from granulab.config import CampaignSpec, PreparationSpec, RunSpec, spec_reference

    for model in (RunSpec, PreparationSpec, CampaignSpec):
        rows = spec_reference(model)
        assert len(rows) > 5
        undocumented = [row.key for row in rows if not row.description.strip()]
        assert undocumented == []
    keys = {row.key for row in spec_reference(RunSpec)}
    assert {"test.platen_friction", "record.every_strain", "output.checkpoint_every_minutes",
            "sample.prepare.compaction.stress"} <= keys
