"""Bad input is refused before the run with one line that names the key, the value and what is
allowed; legal but doubtful settings end as warnings in summary.json."""

import copy
import json
import math

import pytest

import granulab
from tests.helpers import load_sim
from granulab.cli import main
from granulab.config import TestSpec as TSpec, load_preparation_spec, load_run_spec, load_toml, preparation_spec, run_spec
from granulab.errors import SimulationError, SpecError
from granulab.io.packing import read_packing
from granulab.lab.compression import engine_error, setup_test

# the small preparation of examples/prepare_small.toml
SMALL = {"material": {"young": 2e8, "poisson": 0.3, "density": 2800.0, "friction_deg": 30.0},
         "cloud": {"box": [0.035, 0.035, 0.07], "r_mean": 0.0022, "r_rel_fuzz": 0.4, "porosity": 0.8, "seed": 1},
         "compaction": {"stress": 200e3, "friction_deg": 30.0, "unbalanced_max": 0.03, "damping": 0.03}}
NAN = math.nan

# (table, key, bad value, fragment of the message) of a preparation spec
PREPARATION = [
    ("cloud", "count", 1_000_000_000, "at most 100,000,000 bodies"),
    ("cloud", "count", 1_000_000_000, "TB of memory"),
    ("cloud", "count", 1, "a whole number at least 10"),
    ("cloud", "count", 0, "at least 10"),
    ("cloud", "count", True, "a boolean, not a number"),
    ("cloud", "count", 100.0, "a whole number"),
    ("cloud", "count", 5000, "a cloud loose enough to place at random"),
    ("cloud", "box", [0.004, 0.035, 0.07], "a box wider than the largest sphere"),
    ("cloud", "r_mean", NAN, "must be a finite number"),
    ("material", "young", 1e300, "in [1000, 1e13] Pa"),
    ("material", "young", 10.0, "in [1000, 1e13] Pa"),
    ("material", "density", 1e300, "in [1, 1e5] kg/m³"),
    ("material", "density", True, "a boolean, not a number"),
    ("material", "poisson", 1.5, "in [0, 1]"),
    ("material", "poisson", NAN, "must be a finite number in [0, 1]"),
    ("material", "friction_deg", 90.0, "in [0, 90) degrees"),
    ("material", "friction_deg", NAN, "must be a finite number"),
    ("compaction", "damping", NAN, "must be a finite number in [0, 1)"),
    ("compaction", "friction_deg", NAN, "must be a finite number in [0, 90)"),
    ("compaction", "stress", 1e300, "in [1, 1e11] Pa"),
    ("compaction", "stress", 1e7, "at most material.young/100 = 2e6 Pa"),
    ("compaction", "stress", True, "a boolean, not a number"),
    ("compaction", "stress", "200e3", "a str, not a number"),
    ("compaction", "anisotropic_stress", [1e5, 1e5, 1e7], "at most material.young/100"),
    ("compaction", "max_steps", 10 ** 12, "in [1, 1e9]"),
]

# (table, key, bad value, fragment of the message) of a run spec (sample: the preparation above)
RUN = [
    ("test", "confining_stress", 1e300, "in [1, 1e11] Pa"),
    ("test", "confining_stress", True, "a boolean, not a number"),
    ("test", "confining_stress", 3e6, "at most sample.prepare.material.young/100 = 2e6 Pa"),
    ("test", "confining_stress", 0.0, "in [1, 1e11] Pa"),
    ("test", "stress_y", 3e6, "at most sample.prepare.material.young/100"),
    ("test", "strain_rate", True, "a boolean, not a number"),
    ("test", "strain_rate", 1e6, "in (0, 1000] 1/s"),
    ("test", "strain_rate", 1e-300, "in at most 1,000,000,000 steps"),
    ("test", "density_scaling", 1e300, "in [1, 1e8]"),
    ("test", "damping", NAN, "must be a finite number in [0, 1)"),
    ("test", "particle_friction_deg", NAN, "must be a finite number"),
    ("test", "platen_friction", NAN, "an angle in [0, 90) degrees"),
    ("test", "platen_friction", True, "an angle in [0, 90) degrees"),
    ("test", "dt", 10.0, "in (0, 1] s"),
    ("test", "allow_supercritical_dt", 1, "valid boolean"),
    ("test", "max_axial_strain", NAN, "must be a finite number in (0, 0.9)"),
    ("record", "every_steps", True, "a boolean, not a number"),
    ("record", "snapshots", "yes", "valid boolean"),
    ("output", "plots", 0, "valid boolean"),
]


def _prep(table, key, value):
    data = copy.deepcopy(SMALL)
    data[table][key] = value
    if (table, key) == ("cloud", "count"):
        del data["cloud"]["porosity"]
    return data


def _run(table, key, value):
    data = {"sample": {"prepare": copy.deepcopy(SMALL)}, "test": {}}
    if key == "stress_y":
        data["test"]["type"] = "true_triaxial"
    data.setdefault(table, {})[key] = value
    return data


def _one_line(err: SpecError, key: str, value, fragment: str):
    """The message is one line with the key, the value (or its bad element) and the fragment."""
    msg = str(err)
    assert "\n" not in msg
    assert err.key.startswith(key), msg
    shown = [repr(value)] + ([repr(tuple(value))] + [repr(v) for v in value] if isinstance(value, list) else [])
    assert any(f" = {v} is invalid" in msg for v in shown), msg
    assert fragment in msg, msg


@pytest.mark.parametrize("table, key, value, fragment", PREPARATION)
def test_bad_preparation_value_is_one_line_naming_key_value_and_range(table, key, value, fragment):
    with pytest.raises(SpecError) as info:
        preparation_spec(_prep(table, key, value), where="prep.toml")
    _one_line(info.value, f"{table}.{key}", value, fragment)
    assert str(info.value).startswith("prep.toml: ")


@pytest.mark.parametrize("table, key, value, fragment", RUN)
def test_bad_run_value_is_one_line_naming_key_value_and_range(table, key, value, fragment):
    with pytest.raises(SpecError) as info:
        run_spec(_run(table, key, value))
    _one_line(info.value, f"{table}.{key}", value, fragment)


def test_the_same_limits_hold_for_the_preparation_of_a_run_spec():
    with pytest.raises(SpecError) as info:
        run_spec({"sample": {"prepare": _prep("material", "young", 1e300)}})
    assert info.value.key == "sample.prepare.material.young" and "[1000, 1e13]" in str(info.value)


def test_an_empty_or_missing_sample_table_says_what_it_needs():
    for data in ({"sample": {}}, {"test": {}}):
        with pytest.raises(SpecError, match="one of sample.file, sample.packing or sample.prepare is needed"):
            run_spec(data)
    with pytest.raises(SpecError, match=r"only one of .* \(got sample.file and sample.packing\)"):
        run_spec({"sample": {"file": "a.h5", "packing": "b.txt"}})


def test_a_box_too_small_for_any_body_names_the_keys_and_the_file(tmp_path):
    path = tmp_path / "prep.toml"
    path.write_text("[cloud]\nbox = [0.01, 0.01, 0.01]\nporosity = 0.8\n")
    with pytest.raises(SpecError) as info:
        load_preparation_spec(path)
    msg = str(info.value)
    assert msg.startswith(str(path)) and info.value.key == "cloud.porosity"
    assert all(k in msg for k in ("cloud.box", "cloud.r_mean", "at least 10 bodies"))


def test_files_that_are_not_utf8_are_one_line_errors(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_bytes(b"[test]\n# r\xe9sum\xe9\nconfining_stress = 1e5\n")
    for load in (load_toml, load_run_spec, load_preparation_spec):
        with pytest.raises(SpecError) as info:
            load(spec)
        assert "UTF-8" in str(info.value) and "line 2" in str(info.value) and str(spec) in str(info.value)
    packing = tmp_path / "packing.txt"
    packing.write_bytes(b"# box 0 0 0 1 1 1\n# \xe9\n0.5 0.5 0.5 0.1\n")
    with pytest.raises(SpecError) as info:
        read_packing(packing)
    assert info.value.key == "packing" and "UTF-8" in str(info.value)


def test_a_cloud_larger_than_the_memory_is_refused_before_it_is_allocated(monkeypatch):
    from granulab.lab import preparation

    monkeypatch.setattr(preparation, "available_memory", lambda: 50e6)
    data = _prep("cloud", "count", 20_000)
    data["cloud"]["box"] = [0.3, 0.3, 0.3]
    spec = preparation_spec(data, where="prep.toml")
    with pytest.raises(SpecError) as info:
        preparation.initial_simulation(spec)
    msg = str(info.value)
    assert info.value.key == "cloud.count" and msg.startswith("prep.toml: ")
    assert "GB" in msg and "0.05 GB is available" in msg


@pytest.fixture(scope="module")
def sim_factory(sample):
    return lambda: load_sim(sample)


def test_a_strain_rate_that_needs_too_many_steps_is_refused_with_the_number(sim_factory):
    with pytest.raises(SpecError) as info:
        setup_test(sim_factory(), TSpec(strain_rate=1e-300))
    msg = str(info.value)
    assert info.value.key == "test.strain_rate" and "1,000,000,000 steps" in msg and "e+" in msg


def test_a_confining_stress_above_the_sample_files_young_is_refused(sim_factory):
    with pytest.raises(SpecError) as info:
        setup_test(sim_factory(), TSpec(confining_stress=5e6))
    assert info.value.key == "test.confining_stress" and "young/100 = 2e+06 Pa" in str(info.value)


def test_a_sample_far_from_the_confining_stress_gets_a_warning_and_the_right_advice(sim_factory):
    test = setup_test(sim_factory(), TSpec(confining_stress=20e3))
    assert len(test.warnings) == 1 and "times above test.confining_stress (20 kPa)" in test.warnings[0]
    # an engine error carries the simulation's step: the test's step is reported, with the advice
    err = engine_error(test, SimulationError("sphere 3 has a non-finite position", step=test.step0 + 7))
    assert str(err).startswith("step 7: sphere 3") and "prepare the sample at the test's stress" in str(err)
    assert "test.servo = 'spec'" in str(err)
    assert setup_test(sim_factory(), TSpec(confining_stress=150e3)).warnings == []


def test_a_supercritical_time_step_ends_with_a_warning_in_the_summary(sim_factory, sample, tmp_path):
    critical = setup_test(sim_factory(), TSpec()).sim.dt_critical
    spec = {"sample": {"file": str(sample)},
            "test": {"dt": 1.15 * critical, "allow_supercritical_dt": True, "max_axial_strain": 0.0004},
            "record": {"every_steps": 50, "snapshots": False},
            "output": {"folder": str(tmp_path / "out"), "plots": False, "progress": False}}
    logged = []
    try:
        folder = granulab.run(spec, progress=False, log=logged.append).folder
    except SimulationError:
        folder = tmp_path / "out"
    summary = json.loads((folder / "summary.json").read_text())
    assert len(summary["warnings"]) == 1 and "1.15× the critical time step" in summary["warnings"][0]
    assert any(m.startswith("warning: test.dt") for m in logged)


@pytest.mark.parametrize("text, fragment", [
    ("[sample]\n[test]\nconfining_stress = true\n", "test.confining_stress = True is invalid: a boolean"),
    ("[sample]\n", "one of sample.file, sample.packing or sample.prepare is needed"),
    (b"[sample]\nfile = 'caf\xe9.h5'\n", "UTF-8"),
])
def test_cli_refuses_bad_input_with_exit_code_2_and_one_line(tmp_path, capsys, text, fragment):
    spec = tmp_path / "spec.toml"
    if isinstance(text, bytes):
        spec.write_bytes(text)
    else:
        spec.write_text(text.replace("[sample]\n[test]", "[sample]\nfile = 'x.h5'\n[test]"))
    assert main(["run", "--no-progress", str(spec)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("granulab: error:") and fragment in err[0], err


def test_cli_prepare_refuses_a_huge_count_with_exit_code_2(tmp_path, capsys):
    spec = tmp_path / "prep.toml"
    spec.write_text("[cloud]\ncount = 1000000000\n")
    assert main(["prepare", str(spec), "-o", str(tmp_path / "s.h5")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cloud.count = 1000000000" in err[0] and "memory" in err[0]
