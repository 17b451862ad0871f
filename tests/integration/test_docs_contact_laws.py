"""The how-to docs/howto_contact_laws.md works as written: its TOML blocks are the files they
name on their first line (its sample cut to half the spheres), its bash lines run in a fresh
folder, and the results are what the page says: a Hertz–Mindlin sample with rolling resistance
kept in its file, a test on it, and a sweep in which the rolling resistance raises the peak
friction angle."""

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import tomli_w

from granulab.io.samples import load_sample

PAGE = Path(__file__).resolve().parents[2] / "docs" / "howto_contact_laws.md"


def blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text, flags=re.S)


def half_the_cloud(block: str) -> str:
    """The page's TOML with its cloud of half the spheres in a box of half the volume (the same
    porosity and grain sizes): the suite's time, the page's keys."""
    spec = tomllib.loads(block)
    cloud = spec.get("cloud")
    if cloud is None:
        return block
    cloud["box"] = [b * 0.5 ** (1 / 3) for b in cloud["box"]]
    cloud["count"] = cloud["count"] // 2
    return tomli_w.dumps(spec)


@pytest.mark.slow
def test_the_contact_laws_howto_runs_as_written(tmp_path):
    text = PAGE.read_text()
    for block in blocks(text, "toml"):
        name = block.splitlines()[0].lstrip("# ").strip()
        assert name.endswith(".toml"), block[:80]
        (tmp_path / name).write_text(half_the_cloud(block))
    for line in "".join(blocks(text, "bash")).splitlines():
        if line.strip():
            args = line.split()
            assert args[0] == "granulab", line
            proc = subprocess.run([sys.executable, "-m", "granulab.cli", *args[1:]], cwd=tmp_path,
                                  capture_output=True, text=True, timeout=900)
            assert proc.returncode == 0, (line, proc.stderr[-2000:])
    sim, _ = load_sample(tmp_path / "sand_hm.h5")
    assert sim.materials.contact == "hertz_mindlin" and sim.materials.rolling.rolling_friction == 0.1
    summary = json.loads((tmp_path / "triaxial_hm" / "summary.json").read_text())
    assert summary["status"] == "finished"
    peaks = []
    for eta in ("0", "0.1", "0.3"):
        (run,) = (tmp_path / "rolling_sweep" / "runs").glob(f"*_rolling_friction={eta}")
        peaks.append(json.loads((run / "summary.json").read_text())["peak_friction_deg"])
    # the same sample and spec: the sweep's ηr = 0.1 run is the single test again
    assert peaks[1] == pytest.approx(summary["peak_friction_deg"], abs=1e-9)
    # rolling resistance stiffens the sphere sample by far more than a sample's scatter (about 1°)
    assert peaks[0] + 5 < peaks[1] < peaks[2] - 4
