"""docs/engine.md works as written: its Python block runs (its own asserts check the order of
updaters and writers) and prints what the page says."""

import re
import runpy
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PAGE = REPO / "docs" / "engine.md"


def blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", PAGE.read_text(), flags=re.S)


def test_the_engine_page_runs_as_written(tmp_path, capsys, monkeypatch):
    code = blocks()[0]
    script = tmp_path / "engine_page.py"
    script.write_text(code)
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(script), run_name="__main__")
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split(":")[0] for line in lines[:3]] == ["step 1000", "step 2000", "step 3000"]
    assert lines[-1] == "written at [500, 1000, 1500, 2000, 2500, 3000]"
    # the updater pressed the top wall down: the spheres push back harder than at the start
    first, last = (float(re.search(r"force (-?[\d.]+) N", line).group(1)) for line in (lines[0], lines[2]))
    assert last > first > 0


def test_the_engine_in_brief_runs_on_a_packing_file(tmp_path, capsys, monkeypatch):
    """The page's short tour: a packing file between walls, one wall moving, a writer."""
    from tests.helpers import yade_reference_packing

    code = blocks()[1]
    yade_reference_packing(tmp_path / "packing.txt")
    script = tmp_path / "engine_brief.py"
    script.write_text(code)
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(script), run_name="__main__")
    lines = capsys.readouterr().out.strip().splitlines()
    assert [int(line.split()[0]) for line in lines] == [500, 1000, 1500, 2000, 2500, 3000]
