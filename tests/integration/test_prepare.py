"""granulab prepare, end to end on the small example spec."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from granulab.io.packing import read_packing
from granulab.io.samples import load_sample

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "prepare_small.toml"


@pytest.mark.slow
def test_prepare_writes_a_sample_that_loads(tmp_path):
    out = tmp_path / "samples" / "small.h5"  # (folders that do not exist yet: prepare makes them)
    packing = tmp_path / "packings" / "small.txt"
    proc = subprocess.run([sys.executable, "-m", "granulab.cli", "prepare", str(EXAMPLE), "-o", str(out),
                           "--threads", "1", "--packing-out", str(packing)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "written to" in proc.stdout and "porosity" in proc.stderr
    sim, meta = load_sample(out)
    assert meta["stress"] == pytest.approx(200e3, rel=0.01) and meta["unbalanced_force"] < 0.03
    assert meta["spheres"] == sim.spheres.count > 100
    assert meta["seed"] == 1 and meta["spec"]["cloud"]["porosity"] == 0.8 and meta["granulab_version"]
    assert 0.35 < meta["porosity"] < 0.5
    # the test friction is set after compaction
    assert sim.materials.materials[0].friction_deg == 30.0
    # the exported packing has the spheres bit for bit and the walls' box
    exported = read_packing(packing)
    assert np.array_equal(exported.positions, sim.spheres.by_id("pos"))
    assert np.array_equal(exported.radii, sim.spheres.by_id("radius"))
    assert np.array_equal(exported.hi - exported.lo, sim.walls.extent())


def test_prepare_bad_spec_is_one_error_line(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text("[cloud]\ncount = 100\nr_mean = -1.0\n")
    proc = subprocess.run([sys.executable, "-m", "granulab.cli", "prepare", str(spec)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("granulab: error:") and "cloud.r_mean" in lines[0]


def test_prepare_into_a_folder_it_cannot_make_fails_before_preparing(tmp_path):
    (tmp_path / "a_file").write_text("not a folder")
    proc = subprocess.run([sys.executable, "-m", "granulab.cli", "prepare", str(EXAMPLE), "-o",
                           str(tmp_path / "a_file" / "small.h5")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("granulab: error: -o = ") and "porosity" not in proc.stderr
