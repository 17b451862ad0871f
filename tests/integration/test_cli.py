"""The command line, run as a subprocess."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from granulab import __version__
from granulab.io.packing import write_packing


def granulab(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "granulab.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_version_and_help():
    out = granulab("--version")
    assert out.returncode == 0 and __version__ in out.stdout
    out = granulab("--help")
    assert out.returncode == 0 and "bench" in out.stdout
    out = granulab("bench", "--help")
    assert out.returncode == 0 and "--packing" in out.stdout


def test_keys_lists_every_key_with_its_whole_description():
    from granulab.config import PreparationSpec, spec_reference

    out = granulab("keys", "prepare")
    assert out.returncode == 0
    lines = out.stdout.splitlines()
    assert max(len(line) for line in lines) <= 100  # wrapped when piped
    heads = [line for line in lines if not line.startswith("    ")]
    assert len(heads) == len(spec_reference(PreparationSpec))
    assert "material.contact = 'linear'" in heads and "[cloud.grading]" in heads
    # a table's description is its docstring's first paragraph, whole, not its first line
    text = " ".join(granulab("keys", "run").stdout.split())
    assert "a sample file, a preparation that is run first, or an \"x y z r\" packing file" in text


@pytest.mark.parametrize("content", ["# box 0 0 0 1 1 1\n0.5 0.5 zz 0.1\n", None])
def test_bench_bad_packing_is_one_error_line(tmp_path, content):
    path = tmp_path / "bad_packing.txt"
    if content is not None:
        path.write_text(content)
    out = granulab("bench", "--packing", str(path), "--steps", "5")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("granulab: error:")
    assert "bad_packing.txt" in lines[0]
    assert "Traceback" not in out.stderr and out.stdout == ""


def test_bench_bad_threads(tmp_path):
    path = tmp_path / "p.txt"
    write_packing(path, [(0.5, 0.5, 0.5)], [0.1], (0, 0, 0), (1, 1, 1))
    out = granulab("bench", "--packing", str(path), "--threads", "0")
    assert out.returncode == 2 and out.stderr.startswith("granulab: error:") and "threads" in out.stderr


@pytest.mark.slow
def test_bench_json_end_to_end(tmp_path):
    rng = np.random.default_rng(13)
    idx = np.stack(np.meshgrid(*[np.arange(6)] * 3, indexing="ij"), -1).reshape(-1, 3)[:200]
    radii = rng.uniform(0.0015, 0.0025, 200)
    pos = (idx + 0.5) * 0.005 + rng.uniform(-2e-4, 2e-4, idx.shape)
    path = tmp_path / "tiny.txt"
    write_packing(path, pos, radii, (0, 0, 0), (0.03, 0.03, 0.03))
    out = granulab("bench", "--packing", str(path), "--steps", "50", "--threads", "1", "--json")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 1
    result = json.loads(lines[0])
    for key in ("steps_per_s", "particle_steps_per_s", "spheres", "contacts", "threads", "dt", "seconds",
                "peak_rss_mb"):
        assert key in result
    assert result["spheres"] == 200 and result["steps"] == 50 and result["threads"] == 1
    assert result["dt"] == pytest.approx(0.5 * radii.min() * math.sqrt(2800.0 / 2e8), rel=1e-12)
    assert result["seconds"] > 0 and result["steps_per_s"] > 0
    assert result["particle_steps_per_s"] == pytest.approx(200 * result["steps_per_s"], rel=1e-2)
    assert result["contacts"] > 0 and result["peak_rss_mb"] > 0
