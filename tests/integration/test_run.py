"""granulab run / report and the Python API, end to end on a small sample."""

import json
import subprocess
import sys

import numpy as np
import pytest

import granulab
from granulab.errors import SpecError
from tests.helpers import prepared_sample_file

SMALL = {"cloud": {"box": [0.035, 0.035, 0.07], "r_mean": 0.0022, "r_rel_fuzz": 0.4, "porosity": 0.8, "seed": 2},
         "compaction": {"stress": 100e3, "friction_deg": 0.0}}


@pytest.fixture(scope="module")
def sample_file(tmp_path_factory):
    return prepared_sample_file(SMALL, tmp_path_factory.mktemp("sample"), "small.h5")


def run_small(sample_file, folder, **test):
    spec = {"sample": {"file": str(sample_file)},
            "test": {"confining_stress": 100e3, "max_axial_strain": 0.04, **test},
            "record": {"every_steps": 500, "every_strain": 0.0025},
            "output": {"folder": str(folder), "plots": False}}
    return granulab.run(spec, progress=False)


def test_triaxial_holds_the_confining_stress_and_peaks(sample_file, tmp_path):
    res = run_small(sample_file, tmp_path / "tx")
    h = res.history
    assert h["axial_strain"][-1] == pytest.approx(0.04, abs=1e-3)
    late = h["axial_strain"] > 0.01
    # the servo holds σ3 (mean of the recorded rows within 3 %, every row within 15 %)
    assert np.mean(h["sigma3"][late]) == pytest.approx(100e3, rel=0.03)
    assert np.all(np.abs(h["sigma3"][late] / 100e3 - 1) < 0.15)
    # a dense sample: q rises well above zero, then it dilates
    assert res.summary["peak_friction_deg"] > 15
    assert res.summary["e_modulus"] > 0 and res.summary["dilatancy_deg"] > 0
    assert np.allclose(h["q"], h["stress_axial"] - h["sigma3"])
    # recorded at every 0.25 % of strain at least
    assert np.max(np.diff(h["axial_strain"])) < 0.0025 + 1e-9
    assert res.summary["status"] == "finished" and res.summary["stop_reason"] == "axial strain"
    # particle snapshots at every 0.25 % of strain, with consistent contact data
    from granulab.io.snapshots import read_snapshots

    snaps = read_snapshots(res.folder / "snapshots.h5")
    strains = np.array([s.axial_strain for s in snaps])
    assert len(snaps) in (17, 18) and strains[0] == 0.0  # every 0.25 %, and at the end
    assert np.allclose(np.diff(strains[:17]), 0.0025, rtol=0.02)
    assert strains[-1] == pytest.approx(h["axial_strain"][-1], abs=1e-12)
    last = snaps[-1]
    assert last.sphere_pos.shape == (last.count, 3)
    walls_touching = last.sphere_contacts.sum() - 2 * len(last.contact_pair)
    assert walls_touching > 0 and np.all(last.contact_normal_force > 0)


def test_plane_strain_keeps_y_fixed_and_top_loading_keeps_the_bottom(sample_file, tmp_path):
    res = run_small(sample_file, tmp_path / "ps", type="plane_strain", loading="top", max_axial_strain=0.02)
    h = res.history
    assert np.all(h["strain_y"] == 0.0)
    assert np.mean(h["stress_x"][h["axial_strain"] > 0.005]) == pytest.approx(100e3, rel=0.05)
    assert h["stress_y"][-1] > h["stress_x"][-1]  # the fixed walls carry more than σ3


def test_true_triaxial_holds_its_two_lateral_stresses(sample_file, tmp_path):
    res = run_small(sample_file, tmp_path / "tt", type="true_triaxial", stress_y=150e3, max_axial_strain=0.015)
    h = res.history
    late = h["axial_strain"] > 0.005
    assert np.mean(h["stress_x"][late]) == pytest.approx(100e3, rel=0.03)
    assert np.mean(h["stress_y"][late]) == pytest.approx(150e3, rel=0.03)


def test_spec_servo_law_is_an_option(sample_file, tmp_path):
    res = run_small(sample_file, tmp_path / "spec-servo", servo="spec", max_axial_strain=0.015)
    late = res.history["axial_strain"] > 0.005
    # the proportional law (servo = "spec") lags: its stress error is the needed wall speed over v_control, a few per cent here
    assert np.mean(res.history["sigma3"][late]) == pytest.approx(100e3, rel=0.15)


def test_friction_raises_the_peak_and_rough_platens_do_not_lower_it(sample_file, tmp_path):
    peaks = []
    for mu in (0.0, 10.0, 20.0, 30.0):
        res = run_small(sample_file, tmp_path / f"mu{mu:g}", particle_friction_deg=mu)
        peaks.append(res.summary["peak_friction_deg"])
    assert all(b > a for a, b in zip(peaks, peaks[1:])), peaks
    rough = run_small(sample_file, tmp_path / "rough", particle_friction_deg=30.0, platen_friction="rough")
    assert rough.summary["peak_friction_deg"] >= peaks[-1] - 0.5  # within the scatter of a small sample


def test_cli_run_writes_the_results_folder_and_report_remakes_it(sample_file, tmp_path):
    spec = tmp_path / "tx.toml"
    spec.write_text(f'[sample]\nfile = "{sample_file}"\n[test]\nconfining_stress = 100e3\nmax_axial_strain = 0.01\n'
                    f'[output]\nfolder = "{tmp_path / "out"}"\n')
    cmd = [sys.executable, "-m", "granulab.cli", "run", str(spec), "--threads", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "out"
    assert "peak friction angle" in proc.stdout and str(out) in proc.stdout
    for name in ("spec.resolved.toml", "history.csv", "results.h5", "summary.json", "plots/q_friction_vs_axial_strain.png",
                 "plots/volumetric_vs_axial_strain.png", "plots/stress_path.png", "plots/platen_stresses.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["granulab_version"] == granulab.__version__ and summary["test_type"] == "triaxial"
    # a second run goes to a new folder: nothing is overwritten
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and (tmp_path / "out-2" / "history.csv").is_file()
    (out / "plots" / "stress_path.png").unlink()
    proc = subprocess.run([sys.executable, "-m", "granulab.cli", "report", str(out)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (out / "plots" / "stress_path.png").is_file()
    assert json.loads((out / "summary.json").read_text())["peak_friction_deg"] == pytest.approx(summary["peak_friction_deg"])
    # the resolved spec reproduces the run's test block
    import tomllib
    resolved = tomllib.loads((out / "spec.resolved.toml").read_text())
    assert resolved["test"]["confining_stress"] == 100e3 and resolved["test"]["platen_friction"] == "frictionless"


def test_bad_run_spec_is_one_error_line(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text('[sample]\nfile = "x.h5"\n[test]\nplaten_friction = "sticky"\n')
    proc = subprocess.run([sys.executable, "-m", "granulab.cli", "run", str(spec)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "test.platen_friction" in lines[0] and "rough" in lines[0]
    with pytest.raises(SpecError, match="sample"):
        granulab.run({"sample": {"file": str(tmp_path / "missing.h5")}, "output": {"folder": str(tmp_path / "o")}})
