"""The how-to docs/howto_long_runs.md works as written: its TOML block is the run spec, every
line of its bash blocks runs in a fresh folder with the exit code its comment says (0 where it
says none), and the outputs are what the page says they are."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PAGE = REPO / "docs" / "howto_long_runs.md"
EXIT = re.compile(r"#\s*exit (\d+)\s*$")


def blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text, flags=re.S)


@pytest.mark.slow
def test_the_long_runs_howto_runs_as_written(tmp_path):
    text = PAGE.read_text()
    (toml,) = blocks(text, "toml")
    (tmp_path / "howto_run.toml").write_text(toml)
    shutil.copytree(REPO / "examples", tmp_path / "examples")
    bench = []
    for line in "".join(blocks(text, "bash")).splitlines():
        if not line.strip():
            continue
        match = EXIT.search(line)
        expected = int(match.group(1)) if match else 0
        command = line[:match.start()].strip() if match else line.strip()
        args = command.split()
        assert args[0] == "granulab", command
        proc = subprocess.run([sys.executable, "-m", "granulab.cli", *args[1:]], cwd=tmp_path,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == expected, (command, proc.stderr[-2000:])
        if expected == 2:  # one line naming what is wrong, no traceback
            assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        if args[1] == "bench" and expected == 0:
            bench.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    auto, one = bench
    assert auto["thread_policy"] == "auto" and one["thread_policy"] == "1"
    assert sum(auto["steps_per_thread_count"].values()) == 300 and one["steps_per_thread_count"] == {"1": 300}
    assert auto["threading_layer"] == one["threading_layer"] != "not started"
    # the second run went to a folder of its own; both finished and say what threads ran
    for folder in ("run1", "run1-2"):
        summary = json.loads((tmp_path / folder / "summary.json").read_text())
        assert summary["status"] == "finished" and summary["thread_policy"] == "auto"
        assert not (tmp_path / folder / "checkpoint.h5").exists()
