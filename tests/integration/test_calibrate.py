"""granulab calibrate: the misfit on analytic curves, the spec's errors, and tiny calibrations
against synthetic curves (recovery, two confining stresses, an interrupted calibration resumed)."""

import copy
import csv
import json
import math
import shutil

import numpy as np
import pytest

from granulab.analysis.misfit import curve_misfit, dilatancy_rate, e50, simulated_curve
from granulab.cli import main
from granulab.config import calibration_spec
from granulab.errors import SpecError
from granulab.lab import calibration as cal_module
from granulab.lab.calibration import Calibration, make_synthetic, read_curve, run_calibration, write_curve

# a dense particle-A sample of 150 spheres, sheared at 100 kPa to 1.2 %: a second a run
TINY_BASE = {
    "sample": {"prepare": {
        "material": {"young": 1.5e8, "poisson": 0.3, "density": 2800.0, "friction_deg": 30.0},
        "particles": {"shape": "A"},
        "cloud": {"box": [0.028, 0.028, 0.056], "r_mean": 0.0022, "r_rel_fuzz": 0.4, "count": 150, "seed": 1},
        "compaction": {"stress": 100e3, "friction_deg": 0.0}}},
    "test": {"confining_stress": 100e3, "max_axial_strain": 0.012},
    "record": {"every_strain": 0.0005},
}
FRICTION = {"key": "test.particle_friction_deg", "low": 10.0, "high": 40.0}
TRUE = 22.0


def spec_data(folder, curves=None, **extra):
    data = {"base": TINY_BASE, "folder": str(folder), "workers": 2, "threads_per_run": 1,
            "parameters": [FRICTION], "curves": curves or [{"file": "measured.csv"}],
            "search": {"seed": 5, "batch": 2, "startup_trials": 4},
            "budget": {"trials": 10, "patience": None},
            "synthetic": {"parameters": {"test.particle_friction_deg": TRUE}, "noise": 0.02, "seed": 3, "points": 25}}
    data.update(extra)
    return copy.deepcopy(data)


# ----------------------------------------------------------------------------- the misfit


def test_misfit_of_analytic_curves():
    e = np.linspace(0.0, 0.04, 41)
    q = 2e5 * np.tanh(e / 0.01)                    # range 2e5 Pa
    v = 0.002 - 0.5 * (e - 0.01) ** 2 / 0.01       # some contraction, then dilation
    measured = {"axial_strain": e, "q": q, "volumetric_strain": v}
    assert curve_misfit(measured, measured)["misfit"] == 0.0
    # a simulation 4 kPa above everywhere, on a finer grid: d_q = 4e3 / range(q), εv exact
    fine = np.linspace(0.0, 0.04, 401)
    shifted = {"axial_strain": fine, "q": 2e5 * np.tanh(fine / 0.01) + 4e3,
               "volumetric_strain": 0.002 - 0.5 * (fine - 0.01) ** 2 / 0.01}
    m = curve_misfit(measured, shifted)
    assert m["q"] == pytest.approx(4e3 / (q.max() - q.min()), rel=1e-3)
    assert m["volumetric"] == pytest.approx(0.0, abs=1e-3)  # (linear interpolation of a parabola)
    assert m["misfit"] == pytest.approx(m["q"] ** 2 + m["volumetric"] ** 2)
    assert m["points"] == 41 and m["coverage"] == 1.0
    # weights: q alone, and a peak emphasis (a peak 10 % higher)
    assert curve_misfit(measured, shifted, volumetric_weight=0.0)["misfit"] == pytest.approx(m["q"] ** 2)
    higher = dict(measured, q=1.1 * q)
    p = curve_misfit(measured, higher, q_weight=0.0, volumetric_weight=0.0, peak_weight=1.0)
    assert p["peak"] == pytest.approx(0.1) and p["misfit"] == pytest.approx(0.01)
    # a simulation that stopped at 2 %: compared on the overlap only
    half = {c: a[:21] for c, a in measured.items()}
    h = curve_misfit(measured, half)
    assert h["misfit"] == 0.0 and h["points"] == 21 and h["coverage"] == pytest.approx(0.5)
    assert math.isnan(curve_misfit(measured, {c: a[:2] for c, a in measured.items()})["misfit"])


def test_a_multi_stage_runs_curve_is_its_last_stage_from_its_start():
    # a consolidation (stage 1) to ε1 = 0.2 %, εv = 0.5 %, then shearing (stage 2)
    history = {"stage": np.array([1, 1, 1, 2, 2, 2]), "axial_strain": np.array([0.0, 0.001, 0.002, 0.003, 0.004, 0.005]),
               "volumetric_strain": np.array([0.0, 0.003, 0.005, 0.0055, 0.0058, 0.006]),
               "p": np.array([1e5, 1.5e5, 2e5, 2.1e5, 2.2e5, 2.3e5]), "q": np.array([0.0, 0.0, 0.0, 3e4, 6e4, 9e4])}
    c = simulated_curve(history)
    assert c["axial_strain"] == pytest.approx([0.0, 0.001, 0.002, 0.003])
    assert c["volumetric_strain"] == pytest.approx([0.0, 0.0005, 0.0008, 0.001])
    assert c["q"] == pytest.approx([0.0, 3e4, 6e4, 9e4]) and c["stress_ratio"][-1] == pytest.approx(9e4 / 2.3e5)
    one = simulated_curve({k: v[3:] for k, v in history.items()})  # a single stage: as it is
    assert one["axial_strain"] == pytest.approx(history["axial_strain"][3:])


def test_stiffness_and_dilatancy_terms():
    e = np.linspace(0.0, 0.05, 51)
    q = np.minimum(3e7 * e, 3e7 * 0.01)            # linear to 1 %, then flat: E50 = 30 MPa
    assert e50(e, q) == pytest.approx(3e7)
    v = np.where(e < 0.02, 0.1 * e, 0.002 - 0.4 * (e - 0.02))  # dilating at 0.4 over the last half
    assert dilatancy_rate(e, v) == pytest.approx(0.4)
    measured = {"axial_strain": e, "q": q, "volumetric_strain": v}
    stiffer = dict(measured, q=np.minimum(3.3e7 * e, 3e7 * 0.01))
    s = curve_misfit(measured, stiffer, q_weight=0, volumetric_weight=0, stiffness_weight=2.0)
    assert s["stiffness"] == pytest.approx(0.1, rel=0.02) and s["misfit"] == pytest.approx(2 * s["stiffness"] ** 2)
    flatter = dict(measured, volumetric_strain=np.where(e < 0.02, 0.1 * e, 0.002 - 0.2 * (e - 0.02)))
    d = curve_misfit(measured, flatter, q_weight=0, volumetric_weight=0, dilatancy_weight=1.0)
    assert d["dilatancy"] == pytest.approx(-0.5) and d["misfit"] == pytest.approx(0.25)


def test_curve_files_in_units_and_their_errors(tmp_path):
    curve = {"axial_strain": np.array([0.0, 0.01, 0.02]), "q": np.array([0.0, 1e5, 1.2e5]),
             "volumetric_strain": np.array([0.0, 0.001, -0.002])}
    path = tmp_path / "c.csv"
    write_curve(path, curve, "percent", "kPa", comments=("# lab test 7",))
    assert path.read_text().splitlines()[1:3] == ["axial_strain,q,volumetric_strain", "0,0,0"]
    back = read_curve(path, "percent", "kPa")
    for c in curve:
        np.testing.assert_allclose(back[c], curve[c])
    path.write_text("strain,q\n0,1\n")
    with pytest.raises(SpecError, match="axial_strain and q or stress_ratio"):
        read_curve(path)
    path.write_text("axial_strain,stress_ratio\n0,0.1\n0.01,abc\n0.02,1\n")
    with pytest.raises(SpecError, match="data row 2, column stress_ratio: 'abc'"):
        read_curve(path)


# ----------------------------------------------------------------------------- the spec


@pytest.mark.parametrize("change, key, words", [
    (lambda d: d["parameters"][0].update(high=5.0), "parameters[1].high", "greater than low = 10"),
    (lambda d: d["parameters"].append(dict(FRICTION)), "parameters[2].key", "not calibrated twice"),
    (lambda d: d["parameters"][0].update(scale="exp"), "parameters[1].scale", "'linear' or 'log'"),
    (lambda d: d["budget"].update(trials=0), "budget.trials", "a whole number in [1, 1e5]"),
    (lambda d: d["curves"][0].update(wieght=2.0), "curves[1].wieght", "did you mean weight"),
    (lambda d: d.update(parameters=[]), "parameters", "at least 1 item"),
])
def test_spec_errors_name_the_key(tmp_path, change, key, words):
    data = spec_data(tmp_path / "out")
    change(data)
    with pytest.raises(SpecError) as err:
        calibration_spec(data)
    assert err.value.key == key and words in str(err.value)


def test_a_key_the_run_spec_refuses_and_the_command_line(tmp_path, capsys):
    (tmp_path / "measured.csv").write_text("axial_strain,q\n0,0\n0.01,1e5\n0.02,1.1e5\n")
    data = spec_data(tmp_path / "out", parameters=[{"key": "test.particle_friction_deg", "low": 10.0, "high": 95.0}])
    with pytest.raises(SpecError) as err:
        Calibration(calibration_spec(data), tmp_path)
    assert err.value.key == "parameters[1].high" and "test.particle_friction_deg" in str(err.value)
    (tmp_path / "cal.toml").write_text(f'base = "missing.toml"\nfolder = "{tmp_path / "out"}"\n'
                                       '[[parameters]]\nkey = "test.particle_friction_deg"\nlow = 10.0\nhigh = 40.0\n'
                                       '[[curves]]\nfile = "measured.csv"\nstress_unit = "psi"\n')
    assert main(["calibrate", str(tmp_path / "cal.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "curves[1].stress_unit = 'psi'" in err[0] and "'kPa'" in err[0]
    assert not (tmp_path / "out").exists()
    assert main(["keys", "calibration"]) == 0
    keys = capsys.readouterr().out
    assert "parameters[].key = required" in keys and "budget.patience = 4" in keys and "curves[].weight = 1.0" in keys


# ----------------------------------------------------------------------------- tiny calibrations


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """A synthetic curve at 22° (2 % noise), then an uninterrupted calibration of the friction."""
    folder = tmp_path_factory.mktemp("calibrated")
    spec = calibration_spec(spec_data(folder / "out"))
    make_synthetic(spec, folder, log=lambda m: None)
    summary = run_calibration(spec, folder, log=lambda m: None)
    return folder, summary


@pytest.mark.slow
def test_recovery_of_the_friction(calibrated):
    folder, s = calibrated
    out = folder / "out"
    assert s["status"] == "finished" and s["trials"] == 10 and s["stop_reason"] == "budget: 10 trials"
    p = s["parameters"]["test.particle_friction_deg"]
    # 10 sets, on 150 spheres to 1.2 % (the peak not reached): within 3° (the 1° is for 40
    # sets at the calibration size); on a smooth misfit of this shape these settings came within
    # 2.93° from every one of 40 seeds tried
    assert abs(p["best"] - TRUE) <= 3.0, p
    assert p["credible"][0] <= TRUE <= p["credible"][1] and p["true_in_credible"]
    assert p["credible"][1] - p["credible"][0] < 20.0  # narrower than the search
    with open(out / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 10 and all(r["status"] == "finished" for r in rows)
    assert min(float(r["misfit"]) for r in rows) == pytest.approx(s["best_misfit"], rel=1e-3)
    assert len(list((out / "simulations" / "samples").glob("*.h5"))) == 1  # one sample for every friction
    assert (out / "plots" / "overlay_measured.png").is_file() and (out / "plots" / "parameters.png").is_file()
    best = (out / "best.toml").read_text()
    assert f"particle_friction_deg = {p['best']}" in best and str(out / "simulations" / "samples") in best


@pytest.mark.slow
def test_an_interrupted_calibration_resumed_ends_as_the_uninterrupted_one(calibrated, tmp_path, monkeypatch):
    folder, s = calibrated
    shutil.copy(folder / "measured.csv", tmp_path / "measured.csv")
    spec = calibration_spec(spec_data(tmp_path / "out"))

    def stop_after_first(cal, batch):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # a stop between two batches
        run_calibration(spec, tmp_path, log=lambda m: None, after_batch=stop_after_first)
    real = cal_module.run_campaign
    sims = tmp_path / "out" / "simulations" / "runs"

    def killed_in_the_middle(cspec, *args, **kwargs):  # the second batch: one run finishes, one is killed
        rows = real(cspec, *args, **kwargs)
        (sims / rows[1]["name"] / "summary.json").unlink()
        raise KeyboardInterrupt

    monkeypatch.setattr(cal_module, "run_campaign", killed_in_the_middle)
    with pytest.raises(KeyboardInterrupt):
        run_calibration(spec, tmp_path, log=lambda m: None)
    monkeypatch.setattr(cal_module, "run_campaign", real)
    state = json.loads((tmp_path / "out" / "state.json").read_text())
    assert len(state["batches"]) == 2
    kept = {p.name: (p / "history.csv").stat().st_mtime_ns for p in sims.iterdir() if (p / "summary.json").is_file()}
    resumed = run_calibration(spec, tmp_path, log=lambda m: None)
    assert all((sims / n / "history.csv").stat().st_mtime_ns == t for n, t in kept.items())  # not redone
    assert resumed["parameters"] == s["parameters"] and resumed["best_misfit"] == s["best_misfit"]
    assert (tmp_path / "out" / "trials.csv").read_text() == (folder / "out" / "trials.csv").read_text()
    # the same calibration again does nothing; a changed one gets its own folder
    again = run_calibration(spec, tmp_path, log=lambda m: None)
    assert again["folder"] == str(tmp_path / "out") and again["trials"] == 10
    other = calibration_spec(spec_data(tmp_path / "out", search={"seed": 6, "batch": 2, "startup_trials": 4},
                                       budget={"trials": 1}))
    assert Calibration(other, tmp_path, log=lambda m: None).folder == tmp_path / "out-2"


@pytest.mark.slow
def test_a_calibration_on_a_dask_cluster_tries_what_the_local_one_tries(calibrated, tmp_path):
    """The proposals depend on the seed and the finished results alone: the first two batches on
    a Dask cluster are the local calibration's, set for set and misfit for misfit."""
    distributed = pytest.importorskip("dask.distributed")
    folder, _ = calibrated
    shutil.copy(folder / "measured.csv", tmp_path / "measured.csv")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        spec = calibration_spec(spec_data(tmp_path / "out", scheduler=cluster.scheduler_address,
                                          budget={"trials": 4, "patience": None}))
        s = run_calibration(spec, tmp_path, log=lambda m: None)
    assert s["status"] == "finished" and s["trials"] == 4
    with open(tmp_path / "out" / "trials.csv") as f, open(folder / "out" / "trials.csv") as g:
        dask_rows = sorted(csv.DictReader(f), key=lambda r: int(r["trial"]))
        local_rows = sorted(csv.DictReader(g), key=lambda r: int(r["trial"]))[:4]
    for a, b in zip(dask_rows, local_rows, strict=True):
        assert (a["test.particle_friction_deg"], a["misfit"], a["status"]) == \
            (b["test.particle_friction_deg"], b["misfit"], b["status"])


@pytest.mark.slow
def test_two_curves_at_two_confining_stresses(tmp_path):
    curves = [{"file": "at_100kPa.csv", "set": {"test.confining_stress": 100e3}},
              {"file": "at_200kPa.csv", "set": {"test.confining_stress": 200e3}, "weight": 2.0}]
    spec = calibration_spec(spec_data(tmp_path / "out", curves=curves, budget={"trials": 6, "patience": None},
                                      search={"seed": 2, "batch": 3, "startup_trials": 3}))
    assert main(["calibrate", "--synthetic", str(_toml(tmp_path, spec))]) == 0
    assert (tmp_path / "at_200kPa.csv").read_text().startswith(cal_module.SYNTHETIC_MARK)
    s = run_calibration(spec, tmp_path, log=lambda m: None)
    p = s["parameters"]["test.particle_friction_deg"]
    assert s["simulations"] == 12 and abs(p["best"] - TRUE) <= 3.0 and p["true_in_credible"], p
    peaks = [json.loads((tmp_path / "out" / "simulations" / "runs" / c["best_run"] / "summary.json").read_text())
             ["peak_q"] for c in s["curves"]]
    assert peaks[1] > peaks[0]  # the 200 kPa run is the stronger: each curve has its own base run
    assert (tmp_path / "out" / "best_at_100kPa.toml").is_file() and (tmp_path / "out" / "best.toml").is_file()
    assert (tmp_path / "out" / "plots" / "overlay_at_200kPa.png").is_file()


def _toml(folder, spec):
    import tomli_w

    path = folder / "cal.toml"
    path.write_text(tomli_w.dumps(spec.model_dump(exclude_none=True)))
    return path


def test_the_stops(tmp_path):
    """Budget, patience after the startup sets, and the wall clock, from the recorded results."""
    cal = object.__new__(Calibration)
    cal.spec = calibration_spec(spec_data(tmp_path, budget={"trials": 20, "patience": 2, "min_improvement": 0.05,
                                                            "minutes": 10.0}))
    misfits = [[0.5, 0.4], [0.3, 0.2], [0.1, 0.2], [0.099, 0.3], [0.098, 0.5]]  # startup: the first 4 sets
    evaluated = [dict(batch=b, misfit=m) for b, ms in enumerate(misfits) for m in ms]
    cal.state = {"batches": [[{}, {}] for _ in misfits[:4]], "seconds": 0.0}
    assert cal.stop_reason(evaluated[:8]) is None  # 0.099 vs 0.2 two batches before: better
    cal.state["batches"].append([{}, {}])
    assert cal.stop_reason(evaluated).startswith("no improvement")  # 0.098 vs 0.1: not by 5 %
    cal.state = {"batches": [[{}, {}] for _ in misfits[:4]], "seconds": 601.0}
    assert cal.stop_reason(evaluated[:8]).startswith("wall-clock limit")
    assert cal.stop_reason(evaluated[:8] + [dict(batch=3, misfit=1.0)] * 12) == "budget: 20 trials"
