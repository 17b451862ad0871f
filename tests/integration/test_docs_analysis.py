"""docs/analysis.md works as written: its Python block runs on a results folder named as the page
names it, and prints what the page says it prints."""

import re
import runpy
from pathlib import Path

import granulab

REPO = Path(__file__).resolve().parents[2]
PAGE = REPO / "docs" / "analysis.md"

# a small test in the demo's folder: a cloud compacted without friction, 1 % of axial strain
SPEC = {"sample": {"prepare": {"cloud": {"box": [0.035, 0.035, 0.07], "porosity": 0.8, "seed": 2},
                               "compaction": {"friction_deg": 0.0}}},
        "test": {"max_axial_strain": 0.01}, "output": {"plots": False, "vtk": False, "folder": "results/demo"}}


def test_the_analysis_page_runs_as_written(tmp_path, capsys, monkeypatch):
    (code,) = re.findall(r"```python\n(.*?)```", PAGE.read_text(), flags=re.S)
    monkeypatch.chdir(tmp_path)
    res = granulab.run(SPEC, progress=False, log=lambda m: None)
    capsys.readouterr()
    script = tmp_path / "analysis_page.py"
    script.write_text(code)
    runpy.run_path(str(script), run_name="__main__")
    lines = capsys.readouterr().out.strip().splitlines()
    count = re.match(r"(\d+) snapshots of (\d+) spheres, grain diameter ([\d.]+) mm, last at axial strain ([\d.]+) %",
                     lines[0])
    assert count and int(count.group(2)) == res.summary["spheres"] and float(count.group(4)) == 1.0
    assert int(count.group(1)) >= 5  # every 0.25 %
    assert lines[1].startswith("median shear strain at the end: ")
    low, high = map(float, re.match(r"porosity from ([\d.]+) to ([\d.]+)", lines[2]).groups())
    assert 0.2 < low < 0.6 and 0.2 < high < 0.6
    assert lines[3].startswith("shear bands at the end: ")
    assert lines[4] in ("localisation in 3-D: band", "localisation in 3-D: diffuse")
    assert lines[-1] == "wrote last_snapshot.png" and (tmp_path / "last_snapshot.png").stat().st_size > 10_000
