"""Campaigns (granulab sweep), checkpoints and resume, and the instability guard, end to end."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import granulab
from granulab.config import campaign_spec
from granulab.errors import SimulationError
from granulab.lab.campaign import run_campaign

TINY = {"sample": {"prepare": {"cloud": {"box": [0.035, 0.035, 0.07], "porosity": 0.8, "seed": 2},
                               "compaction": {"friction_deg": 0.0}}},
        "test": {"max_axial_strain": 0.006},
        "record": {"every_steps": 500},
        "output": {"plots": False}}
EXPLODE = {"test.dt": 1e-4, "test.allow_supercritical_dt": True}  # 14 × the critical step


def campaign(tmp_path, **extra):
    return campaign_spec({"base": TINY, "folder": str(tmp_path / "camp"), "workers": 2, **extra})


def test_campaign_runs_reuses_the_sample_records_a_failure_and_skips_finished_runs(tmp_path):
    spec = campaign(tmp_path, grid={"test.particle_friction_deg": [10.0, 30.0]}, runs=[{}, EXPLODE],
                    set={"output.vtk": False})
    runs = run_campaign(spec, tmp_path, log=lambda m: None)
    status = {r["name"]: r["summary"]["status"] for r in runs}
    assert sum(s == "finished" for s in status.values()) == 2
    failed = [s for s in status.values() if s != "finished"]
    assert len(failed) == 2 and all("SimulationError" in s and "critical step" in s for s in failed)
    out = tmp_path / "camp"
    assert len(list((out / "samples").glob("*.h5"))) == 1  # one sample for the four runs
    table = (out / "table.md").read_text()
    assert table.count("| finished |") == 2 and "failed: SimulationError" in table
    lines = (out / "table.csv").read_text().splitlines()
    assert len(lines) == 5 and "peak friction angle [°]" in lines[0]
    assert (out / "plots" / "particle_friction_deg.png").is_file()
    assert not any((out / "runs").glob("*/vtk"))  # the campaign's "set" reached every run
    for name, s in status.items():
        if s != "finished":
            assert "SimulationError" in (out / "runs" / name / "error.txt").read_text()
            assert (out / "runs" / name / "history.csv").is_file()  # the partial history is kept
    # a second campaign run does no work for the finished runs
    finished = [n for n, s in status.items() if s == "finished"]
    stamps = {n: (out / "runs" / n / "history.csv").stat().st_mtime_ns for n in finished}
    spec2 = campaign(tmp_path, grid={"test.particle_friction_deg": [10.0, 30.0]}, set={"output.vtk": False})
    runs2 = run_campaign(spec2, tmp_path, log=lambda m: None)
    assert all(r["summary"]["status"] == "finished" for r in runs2)
    assert {n: (out / "runs" / n / "history.csv").stat().st_mtime_ns for n in finished} == stamps


def test_a_sample_that_cannot_be_prepared_fails_only_its_runs(tmp_path):
    # porosity 0.3 is too dense a cloud to place: that sample's preparation fails in its worker
    spec = campaign(tmp_path, grid={"sample.prepare.cloud.porosity": [0.8, 0.3]}, set={"output.vtk": False})
    runs = run_campaign(spec, tmp_path, log=lambda m: None)
    status = [r["summary"]["status"] for r in runs]
    assert status[0] == "finished"
    assert status[1].startswith("failed: sample preparation: SpecError") and "loose enough" in status[1]


def test_campaign_on_a_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        spec = campaign(tmp_path, grid={"test.particle_friction_deg": [10.0, 30.0]}, scheduler=cluster.scheduler_address)
        runs = run_campaign(spec, tmp_path, log=lambda m: None)
    assert [r["summary"]["status"] for r in runs] == ["finished", "finished"]
    assert runs[1]["summary"]["peak_friction_deg"] > runs[0]["summary"]["peak_friction_deg"]


def test_exploding_run_stops_with_a_clear_error_and_keeps_its_history(tmp_path):
    spec = {**TINY, "test": {**TINY["test"], "dt": 1e-4, "allow_supercritical_dt": True},
            "output": {"folder": str(tmp_path / "boom"), "plots": False}}
    with pytest.raises(SimulationError, match=r"step \d+: .*(non-finite|left the sample|kinetic energy).*critical step"):
        granulab.run(spec, progress=False, log=lambda m: None)
    summary = json.loads((tmp_path / "boom" / "summary.json").read_text())
    assert summary["status"].startswith("stopped: SimulationError")
    assert len((tmp_path / "boom" / "history.csv").read_text().splitlines()) >= 3  # units, header, rows


@pytest.mark.slow
def test_interrupted_run_resumes_to_the_same_history(tmp_path):
    spec = {**TINY, "test": {"max_axial_strain": 0.08}, "record": {"every_steps": 300},
            "output": {"plots": False, "checkpoint_every_steps": 3000}}
    import tomli_w

    for name in ("full", "cut"):
        data = {**spec, "output": {**spec["output"], "folder": str(tmp_path / name)}}
        (tmp_path / f"{name}.toml").write_text(tomli_w.dumps(data))
    cli = [sys.executable, "-m", "granulab.cli", "run", "--threads", "1", "--no-progress"]
    full = subprocess.run(cli + [str(tmp_path / "full.toml")], capture_output=True, text=True, timeout=600)
    assert full.returncode == 0, full.stderr
    proc = subprocess.Popen(cli + [str(tmp_path / "cut.toml")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    history = tmp_path / "cut" / "history.csv"
    deadline = time.time() + 300
    while not history.exists() and time.time() < deadline:  # the first checkpoint is written
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "granulab run --resume" in out
    assert (tmp_path / "cut" / "checkpoint.h5").is_file()
    partial = history.read_text().splitlines()
    assert len(partial) < len((tmp_path / "full" / "history.csv").read_text().splitlines())
    resumed = subprocess.run(cli[:4] + ["--resume", str(tmp_path / "cut"), "--threads", "1", "--no-progress"],
                             capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert history.read_text() == (tmp_path / "full" / "history.csv").read_text()
    from granulab.io.snapshots import read_snapshots

    full, cut = read_snapshots(tmp_path / "full" / "snapshots.h5"), read_snapshots(tmp_path / "cut" / "snapshots.h5")
    assert len(full) == len(cut) > 20
    for a, b in zip(full, cut):
        assert a.step == b.step and np.array_equal(a.sphere_pos, b.sphere_pos)
        assert np.array_equal(a.contact_normal_force, b.contact_normal_force)
    assert not (tmp_path / "cut" / "checkpoint.h5").exists()  # finished: nothing left to resume
