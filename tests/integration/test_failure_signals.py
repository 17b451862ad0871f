"""Stopping runs and campaigns: signals, Ctrl-C, closed pipes, interrupted campaigns.

The contracts: a library run leaves the caller's signal handlers alone unless asked; any stop
keeps the history and a checkpoint that resumes the run; the command line ends with one line
that says what happened and what to do, never a traceback; a campaign that was stopped goes on
from its runs' checkpoints when it is run again.
"""

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import granulab
from granulab import api
from granulab.lab.run import RunProgress
from granulab.config import campaign_spec
from granulab.engine.simulation import Simulation
from granulab.lab import campaign as campaign_module
from granulab.lab.campaign import INTERRUPTED
from tests.helpers import prepared_sample_file

PREPARE = {"cloud": {"box": [0.035, 0.035, 0.07], "porosity": 0.8, "seed": 2}, "compaction": {"friction_deg": 0.0}}
TIMEOUT = 300  # s: generous, for a busy machine
ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}  # the subprocesses share the cores with the tests


@pytest.fixture(scope="module")
def sample_file(tmp_path_factory):
    """A small sample (about 330 spheres), prepared once for this module."""
    return prepared_sample_file(PREPARE, tmp_path_factory.mktemp("signals_sample"), "sample.h5")


def run_spec(sample_file, folder, strain=0.006, **output):
    return {"sample": {"file": str(sample_file)}, "test": {"max_axial_strain": strain},
            "record": {"every_steps": 500, "snapshots": False},
            "output": {"folder": str(folder), "plots": False, **output}}


@pytest.fixture
def caller_handler():
    """A SIGINT handler of the caller's own (as a notebook's or a test runner's): it records the
    signal and raises KeyboardInterrupt. Restored afterwards."""
    calls = []

    def handler(signum, frame):
        calls.append(signum)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, handler)
    yield handler, calls
    signal.signal(signal.SIGINT, previous)


def signal_from_report(monkeypatch, n, signum=signal.SIGINT):
    """Send ``signum`` to this process from the n-th progress report of a run, i.e. between two
    pieces of steps (the sleep lets the handler run right there)."""
    original = RunProgress.__call__
    count = []

    def report(self, info):
        original(self, info)
        count.append(1)
        if len(count) == n:
            os.kill(os.getpid(), signum)
            time.sleep(1)

    monkeypatch.setattr(RunProgress, "__call__", report)


def history_rows(folder):
    return (Path(folder) / "history.csv").read_text().splitlines()


def test_a_library_run_leaves_the_callers_sigint_handler_and_keeps_a_checkpoint(tmp_path, sample_file,
                                                                               caller_handler, monkeypatch):
    handler, calls = caller_handler
    sigterm = signal.getsignal(signal.SIGTERM)
    signal_from_report(monkeypatch, 3)
    folder = tmp_path / "cut"
    messages = []
    with pytest.raises(KeyboardInterrupt):
        granulab.run(run_spec(sample_file, folder), progress=False, log=messages.append)
    assert calls == [signal.SIGINT]  # the caller's handler took the signal, not the library's
    assert signal.getsignal(signal.SIGINT) is handler
    assert signal.getsignal(signal.SIGTERM) is sigterm
    summary = json.loads((folder / "summary.json").read_text())
    command = f"granulab run --resume {shlex.quote(str(folder))}"
    assert summary["status"] == f"interrupted by KeyboardInterrupt; resume with: {command}"
    assert (folder / "checkpoint.h5").is_file()
    assert len(history_rows(folder)) > 2  # units, header and rows
    assert command in messages[-1]
    monkeypatch.undo()
    res = granulab.resume(folder, progress=False, log=lambda m: None)
    assert res.summary["status"] == "finished" and res.summary["resumed_at_step"] > 0


def test_an_interrupt_in_the_middle_of_a_step_keeps_the_last_checkpoint(tmp_path, sample_file, monkeypatch):
    spec = run_spec(sample_file, tmp_path / "full", checkpoint_every_steps=1000)
    full = granulab.run(spec, progress=False, log=lambda m: None)
    original = Simulation._advance
    first = {}

    def advance(self, nsteps, limits=None):  # a Ctrl-C that lands as the compiled loop returns
        result = original(self, nsteps, limits)
        if self.step - first.setdefault("step", self.step) >= 1200:
            raise KeyboardInterrupt
        return result

    monkeypatch.setattr(Simulation, "_advance", advance)
    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        granulab.run({**spec, "output": {**spec["output"], "folder": str(cut)}}, progress=False, log=lambda m: None)
    monkeypatch.undo()
    status = json.loads((cut / "summary.json").read_text())["status"]
    assert status.startswith("interrupted by KeyboardInterrupt in the middle of a step; resume from the checkpoint")
    assert (cut / "checkpoint.h5").is_file()
    granulab.resume(cut, progress=False, log=lambda m: None)
    assert history_rows(cut) == history_rows(full.folder)  # that state was not saved: the resume is exact


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_handle_signals_stops_with_a_resume_command_that_can_be_pasted(tmp_path, sample_file, caller_handler,
                                                                      monkeypatch, signum):
    handler, calls = caller_handler
    signal_from_report(monkeypatch, 2, signum)
    folder = tmp_path / "my results"
    with pytest.raises(api.RunInterrupted) as stopped:
        granulab.run(run_spec(sample_file, folder), progress=False, log=lambda m: None, handle_signals=True)
    assert calls == [] and signal.getsignal(signal.SIGINT) is handler  # handled by the run, then given back
    command = stopped.value.resume_command
    assert shlex.split(command) == ["granulab", "run", "--resume", str(folder)]
    assert command in str(stopped.value)
    assert json.loads((folder / "summary.json").read_text())["status"].startswith(
        f"interrupted by {signal.Signals(signum).name}")
    monkeypatch.undo()
    res = granulab.resume(shlex.split(command)[-1], progress=False, log=lambda m: None)
    assert res.summary["status"] == "finished"


def granulab_shell(command, tmp_path):
    return subprocess.run(["bash", "-c", f"set -o pipefail; {command}"], capture_output=True, text=True,
                          timeout=TIMEOUT, cwd=tmp_path, env={**ENV, "PYTHONUNBUFFERED": "1"})


def test_a_run_piped_into_head_or_with_closed_output_finishes_without_a_traceback(tmp_path, sample_file):
    import tomli_w

    cli = f"{shlex.quote(sys.executable)} -m granulab.cli run --no-progress"
    for name, redirect, lines in (("head", "| head -1", 1), ("closed", ">&- 2>&-", 0)):
        spec = tmp_path / f"{name}.toml"
        spec.write_text(tomli_w.dumps(run_spec(sample_file, tmp_path / name)))
        out = granulab_shell(f"{cli} {shlex.quote(str(spec))} {redirect}", tmp_path)
        assert out.returncode in (0, 141), out.stderr
        assert "Traceback" not in out.stderr and "BrokenPipe" not in out.stderr
        assert len(out.stdout.splitlines()) == lines
        assert json.loads((tmp_path / name / "summary.json").read_text())["status"] == "finished"


def test_ctrl_c_in_prepare_says_nothing_was_written(tmp_path):
    import tomli_w

    # a cloud large enough (about 2,600 spheres) that the compaction is still running when the
    # signal comes, however fast the machine: the small one can finish in between
    cloud = {**PREPARE["cloud"], "box": [0.07, 0.07, 0.14]}
    (tmp_path / "prep.toml").write_text(tomli_w.dumps({**PREPARE, "cloud": cloud, "compaction": {"friction_deg": 30.0}}))
    # (preexec_fn: Ctrl-C's default action in the child, as in a terminal, even where the tests run as
    # a background job, whose children inherit an ignored SIGINT and Python then keeps ignoring it)
    proc = subprocess.Popen([sys.executable, "-m", "granulab.cli", "prepare", "prep.toml", "-o", "my sample.h5"],
                            cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    first = proc.stderr.readline()  # the first progress line: the compaction runs
    assert first.startswith("step"), first
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == ("granulab: interrupted; nothing was written (the sample file "
                                            "my sample.h5 was not written)")
    assert "Traceback" not in err and not list(tmp_path.glob("my sample*"))


def write_campaign(tmp_path, sample_file):
    import tomli_w

    base = run_spec(sample_file, "unused", strain=0.05, checkpoint_every_steps=500)
    path = tmp_path / "camp.toml"
    path.write_text(tomli_w.dumps({"base": base, "folder": "camp", "workers": 1, "threads_per_run": 1,
                                   "runs": [{"test.strain_rate": 0.5}, {"test.strain_rate": 0.4}]}))
    return path


def wait_for(pattern_dir, pattern, proc):
    deadline = time.time() + TIMEOUT
    while time.time() < deadline and proc.poll() is None:
        found = list(Path(pattern_dir).glob(pattern))
        if found:
            return found[0]
        time.sleep(0.05)
    raise AssertionError(f"no {pattern} in {pattern_dir}: {proc.communicate()}")


def test_sigint_to_a_sweep_stops_its_runs_and_the_next_sweep_resumes_them(tmp_path, sample_file):
    path = write_campaign(tmp_path, sample_file)
    proc = subprocess.Popen([sys.executable, "-m", "granulab.cli", "sweep", str(path)], cwd=tmp_path, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(tmp_path / "camp" / "runs", "*/checkpoint.h5", proc)
    proc.send_signal(signal.SIGINT)  # to the sweep alone, not to its workers
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    runs = tmp_path / "camp" / "runs"
    assert len(list(runs.glob("*/history.csv"))) < 2  # the queued run did not run
    table = (tmp_path / "camp" / "table.md").read_text()
    assert table.count("| interrupted") == 2 and INTERRUPTED in table
    assert out.strip().splitlines()[-1].endswith(f"go on with: granulab sweep {path}")
    cut = next(runs.glob("*/checkpoint.h5")).parent
    partial = history_rows(cut)
    assert json.loads((cut / "summary.json").read_text())["status"].startswith("interrupted")

    again = subprocess.run([sys.executable, "-m", "granulab.cli", "sweep", str(path)], cwd=tmp_path, env=ENV,
                           capture_output=True, text=True, timeout=TIMEOUT)
    assert again.returncode == 0, again.stderr
    assert "1 resumed from their checkpoints" in again.stdout
    summaries = {f.parent.name: json.loads(f.read_text()) for f in runs.glob("*/summary.json")}
    assert [s["status"] for s in summaries.values()] == ["finished", "finished"]
    assert summaries[cut.name]["resumed_at_step"] > 0
    assert history_rows(cut)[:len(partial)] == partial  # continued, not started over
    assert not (runs / f"{cut.name}.previous").exists()


def test_the_default_campaign_split_fits_the_cores_and_an_oversubscription_is_warned(tmp_path):
    cores = campaign_module.available_cores()
    assert cores == len(os.sched_getaffinity(0))
    messages = []
    workers, threads = campaign_module.split_cores(campaign_spec({"base": {}}), log=messages.append)
    assert workers >= 1 and threads >= 1 and workers * threads <= cores and messages == []
    workers, threads = campaign_module.split_cores(campaign_spec({"base": {}, "workers": 2, "threads_per_run": cores}),
                                                   log=messages.append)
    assert (workers, threads) == (2, cores)
    assert len(messages) == 1 and messages[0].startswith("warning:") and str(cores) in messages[0]
