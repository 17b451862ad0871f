"""granulab prepare with a grading curve: the cloud's sizes follow the curve, the sample records
its own curve against the target, the command line reports d10 … Cc and draws both curves."""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from granulab.config import preparation_spec, run_spec, spec_as_toml_dict
from granulab.errors import SpecError
from granulab.grading import characteristic_sizes
from granulab.io.samples import load_sample
from granulab.engine.bodies import body_diameters
from granulab.lab.preparation import initial_simulation, prepare

PAGE = Path(__file__).resolve().parents[2] / "docs" / "howto_grading.md"
SIEVES = [1.0e-3, 1.5e-3, 2.0e-3, 3.0e-3]   # m
PASSING = [0, 25, 70, 100]                  # % by mass
SPEC = {"cloud": {"box": [0.016, 0.016, 0.032], "porosity": 0.8, "seed": 3,
                  "grading": {"sieves": SIEVES, "percent_passing": PASSING}},
        "compaction": {"stress": 100e3, "friction_deg": 0.0}}


def test_the_cloud_follows_the_curve_for_spheres_and_clumps():
    spec = preparation_spec(SPEC)
    curve = spec.cloud.size_curve()
    for particles in ({"shape": "A"}, {"shape": "B"}):
        sim = initial_simulation(preparation_spec({**SPEC, "particles": particles}))
        sizes = body_diameters(sim.spheres, sim.clumps)  # a clump by its volume-equivalent diameter
        assert len(sizes) == spec.cloud.body_count()
        assert sizes.min() >= SIEVES[0] and sizes.max() <= SIEVES[-1]
        measured = characteristic_sizes(sizes)
        for key in ("d10", "d30", "d50", "d60"):
            assert measured[key] == pytest.approx(getattr(curve, key), rel=0.03), key
    # the count needed for the porosity: (1 − n)·V / mean volume by number
    volume = np.prod(SPEC["cloud"]["box"])
    assert spec.cloud.body_count() == round(0.2 * volume / curve.mean_volume())


def test_a_cloud_over_max_count_is_refused_before_placing_with_its_count():
    count = preparation_spec(SPEC).cloud.body_count()
    with pytest.raises(SpecError) as err:
        preparation_spec({**SPEC, "cloud": {**SPEC["cloud"], "max_count": count - 1}})
    assert err.value.key == "cloud.porosity" and f"this one needs {count:,}" in str(err.value)


def test_grading_keys_are_checked_with_their_key():
    cases = [({"sieves": [2e-3, 1e-3], "percent_passing": [0, 100]}, "cloud.grading.sieves"),
             ({"sieves": SIEVES, "percent_passing": [0, 25, 70, 90]}, "cloud.grading.percent_passing"),
             ({"distribution": "lognormal", "d50": 1e-3}, "cloud.grading.sigma"),
             ({"sieves": SIEVES, "percent_passing": PASSING, "d63": 1e-3}, "cloud.grading.d63"),
             ({"sieves": SIEVES, "percent_passing": PASSING, "cut_below": 1e-3}, "cloud.grading.cut_below"),
             ({"distribution": "discrete", "sizes": [1e-3, 2e-3], "percent": [40, 50]}, "cloud.grading.percent"),
             ({"distribution": "discrete", "sizes": [1e-3, 2e-3]}, "cloud.grading.percent")]
    for grading, key in cases:
        with pytest.raises(SpecError) as err:
            preparation_spec({"cloud": {**SPEC["cloud"], "grading": grading}})
        assert err.value.key == key, grading
    with pytest.raises(SpecError) as err:
        preparation_spec({"cloud": {**SPEC["cloud"], "r_mean": 0.001}})
    assert err.value.key == "cloud.r_mean" and "[cloud.grading]" in str(err.value)
    # a resolved spec written back (it holds r_mean's and r_rel_fuzz's defaults) reads again
    resolved = spec_as_toml_dict(run_spec({"sample": {"prepare": SPEC}}))
    assert run_spec(resolved).sample.prepare.cloud.size_curve().d50 == preparation_spec(SPEC).cloud.size_curve().d50


def test_the_sample_records_its_curve_against_the_target():
    spec = preparation_spec({**SPEC, "cloud": {**SPEC["cloud"], "grading": {
        "sieves": SIEVES, "percent_passing": PASSING, "cut_percent": 10}}})
    sim, meta = prepare(spec)
    report = meta["grading"]
    assert report["cut_mass_fraction"] == pytest.approx(0.10, rel=1e-9)
    # the particles grew by the radius multiplier: the target is the curve × growth
    assert report["growth"] == pytest.approx(meta["radius_multiplier"]) and report["growth"] > 1
    sizes = body_diameters(sim.spheres, sim.clumps)
    assert sizes.min() >= SIEVES[0] * report["growth"] * (1 - 1e-12)
    for key in ("d10", "d30", "d50", "d60", "cu", "cc"):
        assert report["sample"][key] == pytest.approx(report["target"][key], rel=0.03), key
    assert np.max(np.abs(np.subtract(report["sample_passing"], report["target_passing"]))) < 0.05


@pytest.mark.slow
def test_the_grading_howto_runs_as_written(tmp_path):
    """docs/howto_grading.md: its TOML block is the spec, its command runs, and the output is what
    the page says: the count before placing, the table of d10 … Cc, the plot, the report in the
    sample file."""
    text = PAGE.read_text()
    (toml,) = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    (command,) = [line for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S)
                  for line in block.splitlines() if line.strip()]
    (tmp_path / "sand.toml").write_text(toml)
    args = command.split()
    assert args[:2] == ["granulab", "prepare"]
    proc = subprocess.run([sys.executable, "-m", "granulab.cli", *args[1:]], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    count = preparation_spec(tomllib.loads(toml)).cloud.body_count()
    assert f"cloud: {count:,} particles to place" in proc.stderr and f"cloud: {count:,}" in text
    lines = proc.stdout.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("grading by mass"))
    assert lines[head].split()[3:] == ["d10", "d30", "d50", "d60", "Cu", "Cc"]
    target, sample = lines[head + 1].split(), lines[head + 2].split()
    assert target[0] == "target" and sample[0] == "sample"
    assert float(target[-2]) == pytest.approx(float(sample[-2]), abs=0.03)  # Cu
    assert (tmp_path / "sand.grading.png").stat().st_size > 10_000
    _, meta = load_sample(tmp_path / "sand.h5")
    assert set(meta["grading"]["target"]) == {"d10", "d30", "d50", "d60", "cu", "cc"}
