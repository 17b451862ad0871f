"""The calibration tutorial runs as written, at a tiny size (tests/docs/runner.py): a calibration
against the provided curve, its tables, summary and pictures, and best.toml reproducing the best
simulation."""

import json

import pytest

from tests.docs.runner import run_page

pytestmark = pytest.mark.slow


def test_calibration_tutorial(tmp_path):
    done = run_page("tutorial_calibration.md", tmp_path)
    out = tmp_path / "results" / "calibration_friction_rolling"
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "finished" and s["trials"] <= 32 and s["finished_trials"] == s["trials"]
    for key in ("test.particle_friction_deg", "test.rolling_friction"):
        p = s["parameters"][key]
        assert p["low"] <= p["credible"][0] <= p["best"] <= p["credible"][1] <= p["high"]
    assert (out / "plots" / "overlay_200kPa.png").is_file() and (out / "plots" / "parameters.png").is_file()
    assert "credible range" in done["python block 0"].stdout
    # best.toml reruns the best simulation on its sample file, to the last bit
    best = json.loads((out / "simulations" / "runs" / s["curves"][0]["best_run"] / "summary.json").read_text())
    again = json.loads((tmp_path / "results" / "calibration_friction_rolling_best" / "summary.json").read_text())
    assert again["steps"] == best["steps"] and again["peak_q"] == best["peak_q"]
