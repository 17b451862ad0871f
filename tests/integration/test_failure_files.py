"""Damaged and foreign files, full disks, unwritable and contended folders: each ends in one error
line (SpecError: exit 2, SimulationError: exit 3), nothing written into the wrong run and what
was recorded kept."""

import builtins
import errno
import json
import os
import shutil
import threading
from pathlib import Path

import h5py
import numpy as np
import pytest

import granulab
from granulab import api, cli
from granulab.errors import SimulationError, SpecError
from granulab.io import results as rio
from granulab.io import samples
from granulab.io.samples import load_sample, load_state

MAX_STRAIN = 0.01
CHECKPOINT_EVERY = 200


def spec_of(sample, sigma3=100e3):
    return {"sample": {"file": str(sample)},
            "test": {"confining_stress": sigma3, "max_axial_strain": MAX_STRAIN},
            "record": {"every_steps": 100},
            "output": {"folder": "unused", "plots": False, "vtk": False, "checkpoint_every_steps": CHECKPOINT_EVERY}}


def interrupted(spec, folder, pieces=3) -> Path:
    """A results folder of ``spec`` stopped after ``pieces`` pieces of steps, with its checkpoint."""
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] > pieces

    with pytest.raises(api.RunInterrupted):
        granulab.run(spec, folder=folder, progress=False, log=lambda m: None, stop_when=stop)
    assert (folder / "checkpoint.h5").is_file()
    return folder


def cli_error(capsys, argv, code):
    """Run the command line in this process; it must exit with ``code`` and one stderr line."""
    capsys.readouterr()
    assert cli.main(argv) == code
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def folder_bytes(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def smaller_sample(tmp_path_factory):
    """A sample of fewer spheres than the session's small one (SMALL_SAMPLE in a smaller box)."""
    from tests.helpers import SMALL_SAMPLE, prepared_sample_file

    spec = json.loads(json.dumps(SMALL_SAMPLE))
    spec["cloud"]["box"] = [0.03, 0.03, 0.06]
    return prepared_sample_file(spec, tmp_path_factory.mktemp("smaller"), "smaller.h5")


@pytest.fixture(scope="module")
def stopped_run(sample, tmp_path_factory):
    """An interrupted run of the small sample (copy it before changing it)."""
    return interrupted(spec_of(sample), tmp_path_factory.mktemp("stopped") / "run")


# --- 1. a checkpoint of another run -------------------------------------------------------------

def test_a_checkpoint_of_a_run_of_another_spec_is_refused(sample, stopped_run, tmp_path, capsys):
    other = interrupted(spec_of(sample, sigma3=200e3), tmp_path / "B")
    for extra in ((), ("fingerprint.json",)):  # the checkpoint alone, and with its fingerprint
        target = tmp_path / f"B-{len(extra)}"
        shutil.copytree(other, target)
        for name in ("checkpoint.h5",) + extra:
            shutil.copy(stopped_run / name, target / name)
        before = folder_bytes(target)
        err = cli_error(capsys, ["run", "--resume", str(target), "--no-progress"], 2)
        assert "--resume" in err and str(target) in err and ("another spec" in err or "was changed" in err)
        assert folder_bytes(target) == before  # nothing written into the run


def test_a_checkpoint_of_a_run_of_another_sample_is_refused(sample, smaller_sample, tmp_path, capsys):
    # the same spec text (the folder is given apart), its sample file replaced between the runs
    path = tmp_path / "s.h5"
    shutil.copy(sample, path)
    a = interrupted(spec_of(path), tmp_path / "A")
    shutil.copy(smaller_sample, path)
    b = interrupted(spec_of(path), tmp_path / "B")
    assert (a / "spec.resolved.toml").read_bytes() == (b / "spec.resolved.toml").read_bytes()
    shutil.copy(a / "checkpoint.h5", b / "checkpoint.h5")
    before = folder_bytes(b)
    with pytest.raises(SpecError, match=r"--resume.*another sample"):
        granulab.resume(b, progress=False, log=lambda m: None)
    assert folder_bytes(b) == before


def test_snapshots_of_other_spheres_are_refused_without_fingerprints(sample, smaller_sample, stopped_run, tmp_path):
    """Folders and checkpoints of older versions have no fingerprint: the sphere counts still
    have to match."""
    b = interrupted(spec_of(smaller_sample), tmp_path / "B")
    (b / "fingerprint.json").unlink()
    shutil.copy(stopped_run / "checkpoint.h5", b / "checkpoint.h5")
    with h5py.File(b / "checkpoint.h5", "r+") as f:
        meta = json.loads(f.attrs["meta"])
        del meta["fingerprint"]
        f.attrs["meta"], f.attrs["format_version"] = json.dumps(meta), 3  # as an older version wrote it
    with pytest.raises(SpecError, match=r"--resume.*snapshots\.h5 holds snapshots of \d+ spheres"):
        granulab.resume(b, progress=False, log=lambda m: None)


# --- 2. damaged files -----------------------------------------------------------------------------

def _set(name, index, value):
    def edit(f):
        values = f[name][()]
        values[index] = value
        f[name][...] = values
    return edit


def _shorter(name):
    def edit(f):
        values, attrs = f[name][()], dict(f[name].attrs)
        del f[name]
        f[name] = values[:-1]
        f[name].attrs.update(attrs)
    return edit


DAMAGE = [  # (what, edit, the words of the error)
    ("neighbour index out of range", _set("pairs/neighbor", 0, 4e9), "pairs/neighbor holds 4000000000"),
    ("NaN position", _set("spheres/pos", (3, 1), np.nan), "spheres/pos holds a non-finite value"),
    ("wrong shape", _shorter("spheres/radius"), "spheres/radius has the shape"),
    ("CSR offsets not rising", _set("pairs/row_start", 5, 10 ** 6), "offsets pairs/row_start"),
    ("material index", _set("spheres/material", 0, 99), "spheres/material holds 99"),
    ("negative radius", _set("spheres/radius", 2, -1.0), "spheres/radius holds a value <= 0"),
    ("wall candidate index", _set("neighbors/wall_list", 0, 99), "neighbors/wall_list holds 99"),
    ("missing group", lambda f: f.__delitem__("materials"), "the group 'materials' is missing"),
]


@pytest.mark.parametrize("what, edit, words", DAMAGE, ids=[d[0] for d in DAMAGE])
@pytest.mark.parametrize("checksums", [True, False], ids=["with checksums", "older file"])
def test_a_damaged_checkpoint_is_refused_in_one_line(stopped_run, tmp_path, capsys, what, edit, words, checksums):
    folder = tmp_path / "run"
    shutil.copytree(stopped_run, folder)
    with h5py.File(folder / "checkpoint.h5", "r+") as f:
        if not checksums:
            f.attrs["format_version"] = 3  # written before checksums: the contents are checked
        edit(f)
    err = cli_error(capsys, ["run", "--resume", str(folder), "--no-progress"], 2)
    assert "--resume" in err and "checkpoint.h5" in err
    assert ("checksum" in err if checksums and what != "missing group" else words in err), err


def _overwrite_bytes(path, dataset, seed=0):
    with h5py.File(path, "r") as f:
        offset, size = f[dataset].id.get_offset(), f[dataset].id.get_storage_size()
    with open(path, "r+b") as fh:
        fh.seek(offset + size // 2)
        fh.write(np.random.default_rng(seed).bytes(16))


@pytest.mark.parametrize("dataset", ["spheres/radius", "pairs/shear", "walls/pos"])
def test_random_bytes_over_a_sample_dataset_are_detected(sample, tmp_path, dataset):
    path = tmp_path / "s.h5"
    shutil.copy(sample, path)
    load_sample(path)  # intact
    _overwrite_bytes(path, dataset)
    with pytest.raises(SpecError, match=f"{dataset} do not match their checksum"):
        load_sample(path)


def test_a_sample_without_checksums_loads_with_its_contents_checked(sample, tmp_path):
    path = tmp_path / "old.h5"
    shutil.copy(sample, path)
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = 3
        f.visititems(lambda name, obj: obj.attrs.pop(samples.CHECKSUM, None) if isinstance(obj, h5py.Dataset) else None)
    sim, _ = load_sample(path)
    assert sim.spheres.count == load_sample(sample)[0].spheres.count


@pytest.mark.parametrize("kind", ["format attribute only", "not HDF5", "empty"])
def test_a_file_that_is_no_sample_is_one_error_line(tmp_path, capsys, kind):
    path = tmp_path / "x.h5"
    if kind == "format attribute only":
        with h5py.File(path, "w") as f:
            f.attrs["format"] = samples.FORMAT
    else:
        path.write_bytes(b"" if kind == "empty" else b"x y z r\n0 0 0 1\n")
    with pytest.raises(SpecError, match="sample") as info:
        load_sample(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    spec = tmp_path / "run.toml"
    spec.write_text(f'[sample]\nfile = "{path}"\n[output]\nfolder = "{tmp_path / "out"}"\nplots = false\n')
    cli_error(capsys, ["run", str(spec), "--no-progress"], 2)


# --- 3. a full disk, an unwritable folder ---------------------------------------------------------

class _FailingFile:
    """A file whose write stops half-way with ``err`` (a disk that fills, a folder made read-only)."""

    def __init__(self, f, err):
        self.f, self.err = f, err

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.f.close()

    def write(self, data):
        self.f.write(data[: len(data) // 2])
        raise OSError(self.err, os.strerror(self.err))


def fail_checkpoints_after(monkeypatch, good: int, err: int, then=None):
    """Make every checkpoint after the first ``good`` fail with ``err`` (then call ``then()``)."""
    calls = {"n": 0}

    def fake_open(path, mode="r", *args, **kwargs):
        f = builtins.open(path, mode, *args, **kwargs)
        if str(path).endswith("checkpoint.h5.tmp"):
            calls["n"] += 1
            if calls["n"] > good:
                if then is not None:
                    then()
                return _FailingFile(f, err)
        return f

    monkeypatch.setattr(samples, "open", fake_open, raising=False)


def test_a_full_disk_at_a_checkpoint_stops_the_run_and_keeps_the_last_one(sample, tmp_path, monkeypatch):
    reference = granulab.run(spec_of(sample), folder=tmp_path / "ref", progress=False, log=lambda m: None)
    folder = tmp_path / "full"
    fail_checkpoints_after(monkeypatch, 1, errno.ENOSPC)
    with pytest.raises(SimulationError, match=r"no space left on device writing checkpoint\.h5 in .* at step 400; the "
                                              r"last checkpoint \(step 200\) is kept; .*granulab run --resume") as info:
        granulab.run(spec_of(sample), folder=folder, progress=False, log=lambda m: None)
    assert "\n" not in str(info.value)
    assert not list(folder.glob("*.tmp"))
    history = rio.read_history(folder)
    assert history["step"][-1] >= 400  # the history so far is kept
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"].startswith("stopped: SimulationError: no space left on device")
    monkeypatch.undo()  # space freed: the run goes on from its checkpoint to the uninterrupted end
    granulab.resume(folder, progress=False, log=lambda m: None)
    assert (folder / "history.csv").read_text() == (reference.folder / "history.csv").read_text()


def test_a_checkpoint_that_fails_after_a_ctrl_c_keeps_the_history_and_summary(sample, tmp_path, monkeypatch):
    """A Ctrl-C between two pieces of steps writes a checkpoint; when that write fails, the run
    still writes what it recorded and stops with the write's error."""
    calls = {"n": 0}

    def ctrl_c_after_the_first_piece():
        calls["n"] += 1
        if calls["n"] == 1:  # (before the first periodic checkpoint, at step 200)
            raise KeyboardInterrupt
        return False

    folder = tmp_path / "run"
    fail_checkpoints_after(monkeypatch, 0, errno.ENOSPC)
    with pytest.raises(SimulationError, match=r"no space left on device writing checkpoint\.h5 .* no checkpoint was "
                                              r"written yet"):
        granulab.run(spec_of(sample), folder=folder, progress=False, log=lambda m: None,
                     stop_when=ctrl_c_after_the_first_piece)
    assert len(rio.read_history(folder)["step"]) >= 2
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"].startswith("stopped: SimulationError: no space left on device")


def test_a_folder_made_read_only_mid_run_is_one_error_line(sample, tmp_path, monkeypatch, capsys):
    read_only = {"on": False}
    atomic_write = rio._atomic_write

    def guarded(path, write):
        if read_only["on"]:
            def write(p):
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(p))
        atomic_write(path, write)

    monkeypatch.setattr(rio, "_atomic_write", guarded)
    fail_checkpoints_after(monkeypatch, 1, errno.EACCES, then=lambda: read_only.update(on=True))
    spec = tmp_path / "run.toml"
    import tomli_w

    spec.write_text(tomli_w.dumps(spec_of(sample)))
    err = cli_error(capsys, ["run", str(spec), "-o", str(tmp_path / "ro"), "--no-progress"], 3)
    assert "permission denied writing checkpoint.h5" in err and "the last checkpoint (step 200) is kept" in err
    folder = tmp_path / "ro"
    assert not list(folder.glob("*.tmp")) and load_state(folder / "checkpoint.h5")[0].spheres.count > 0


def test_an_output_folder_that_cannot_be_written_is_refused_at_the_start(sample, tmp_path, monkeypatch, capsys):
    locked = tmp_path / "locked"
    mkdir = os.mkdir

    def refuse(path, *args, **kwargs):
        if str(path).startswith(str(locked)):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))
        return mkdir(path, *args, **kwargs)

    monkeypatch.setattr(os, "mkdir", refuse)
    with pytest.raises(SpecError, match=r"output\.folder = .*locked.*permission denied.*-o"):
        granulab.run(spec_of(sample), folder=locked / "out", progress=False, log=lambda m: None)
    assert not locked.exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_output_folder_is_refused_at_the_start(sample, tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        spec = tmp_path / "run.toml"
        import tomli_w

        spec.write_text(tomli_w.dumps(spec_of(sample)))
        err = cli_error(capsys, ["run", str(spec), "-o", str(locked / "out"), "--no-progress"], 2)
        assert "output.folder" in err
    finally:
        locked.chmod(0o700)


# --- 4. runs racing for one folder ----------------------------------------------------------------

def test_runs_started_at_once_with_one_folder_get_one_folder_each(tmp_path):
    racers, rounds = 6, 25
    for r in range(rounds):
        base = tmp_path / f"round{r}" / "out"
        barrier = threading.Barrier(racers)
        got = [None] * racers

        def race(k):
            barrier.wait()
            got[k] = api.free_folder(base)

        threads = [threading.Thread(target=race, args=(k,)) for k in range(racers)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert len(set(got)) == racers, got
        assert all(p.is_dir() and (p / "spec.resolved.toml").is_file() for p in got)


def test_a_folder_without_results_is_reused_and_one_with_results_is_not(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert api.free_folder(empty) == empty
    assert api.free_folder(empty) == tmp_path / "empty-2"  # claimed by the first call
    done = tmp_path / "done"
    done.mkdir()
    (done / "history.csv").write_text("")
    assert api.free_folder(done) == tmp_path / "done-2"


def test_a_disk_too_full_for_the_next_snapshot_stops_the_run_with_its_snapshots_kept(tmp_path, monkeypatch):
    """The free space is checked before each snapshot (a write HDF5 cannot finish breaks the
    file): the run stops with one line, the snapshots before it stay readable."""
    import shutil
    from collections import namedtuple

    from granulab.io.snapshots import read_snapshots

    usage = namedtuple("usage", "total used free")
    real = shutil.disk_usage
    calls = {"n": 0}

    def disk_usage(path):
        calls["n"] += 1
        u = real(path)
        return usage(u.total, u.used, u.free if calls["n"] <= 2 else 1000)

    monkeypatch.setattr("granulab.io.snapshots.shutil.disk_usage", disk_usage)
    spec = {"sample": {"prepare": {"cloud": {"box": [0.03, 0.03, 0.05], "porosity": 0.8, "seed": 3},
                                   "compaction": {"friction_deg": 0.0}}},
            "test": {"max_axial_strain": 0.01}, "record": {"every_steps": 200},
            "output": {"plots": False, "folder": str(tmp_path / "r")}}
    with pytest.raises(SimulationError, match="No space left on device.*snapshot 2.*kept"):
        granulab.run(spec, progress=False, log=lambda m: None)
    assert len(read_snapshots(tmp_path / "r" / "snapshots.h5")) == 2
    assert (tmp_path / "r" / "history.csv").is_file() and (tmp_path / "r" / "summary.json").is_file()


@pytest.mark.parametrize("content", [None, b"garbage"])
def test_a_missing_or_foreign_sample_file_leaves_no_results_folder(tmp_path, content):
    """Bad input found before the test gives back the folder claimed for it: no empty results
    folder is left, and the next run takes the same name."""
    if content is not None:
        (tmp_path / "s.h5").write_bytes(content)
    spec = {"sample": {"file": str(tmp_path / "s.h5")}, "output": {"folder": str(tmp_path / "r")}}
    with pytest.raises(SpecError, match="sample"):
        granulab.run(spec, progress=False, log=lambda m: None)
    assert not (tmp_path / "r").exists() and not (tmp_path / "r-2").exists()


def test_a_field_analysis_that_fails_keeps_the_summary_and_the_history(sample, tmp_path, monkeypatch):
    """A bug or a bad state in the field output after the test finished: the history, summary and
    results are written all the same, and the run ends with one error line that says how to retry."""
    from granulab.lab import run as lab_run

    def broken(*args, **kwargs):
        raise AttributeError("'bool' object has no attribute 'dip_deg'")

    monkeypatch.setattr(lab_run, "analyse_fields", broken)
    spec = dict(spec_of(sample), record={"every_steps": 100, "snapshots": True})
    folder = tmp_path / "run"
    with pytest.raises(SimulationError, match=r"the field output failed \(AttributeError: .*granulab report .* "
                                              r"--fields` retries it") as info:
        granulab.run(spec, folder=folder, progress=False, log=lambda m: None)
    assert "\n" not in str(info.value)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"] == "finished" and "AttributeError" in summary["field_output_error"]
    assert "peak_friction_deg" in summary and len(rio.read_history(folder)["step"]) >= 2
    assert (folder / "results.h5").is_file()
