"""Runs a documentation page as written: its code blocks in order, in a fresh folder, at a tiny size.

The pages follow three conventions, which the tests hold them to:

- a ```toml or ```python block whose first line is ``# file: NAME`` is a file the reader saves
  as NAME; a ```python block without it is run as a script (in the folder, where the commands
  before it left their files);
- every line of a ```bash block is a command (``granulab ...`` or ``python ...``), run with the
  exit code its ``# exit N`` comment says (0 where it says none); a line starting with ``#`` is a
  comment;
- ```console blocks are shown, not run (commands for another machine, e.g. a cluster).

"Tiny": before anything runs, every TOML file in the folder (the page's and the copied examples)
is cut down so that a page runs in seconds: a cloud of at most TINY_BODIES bodies (its box or
cylinder shrunk with it, so the cloud's porosity stays), tests to at most TINY_STRAIN axial strain, seating of at
most TINY_SEATING steps, a test stage's strains at most TINY_STRAIN (its strain amplitude a
quarter of it) and its cycles at most TINY_CYCLES, a calibration's budget at most TINY_TRIALS
parameter sets; `granulab run` alone (the built-in demo) runs the same spec from the
(shrunk) examples/demo_triaxial.toml. The commands and the keys are the page's; only those
numbers change.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import tomli_w

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "docs"
TINY_BODIES = 300
TINY_STRAIN = 0.01
TINY_SEATING = 1000
TINY_CYCLES = 2
TINY_TRIALS = 8
BLOCK = re.compile(r"^```(\w+)[^\n]*\n(.*?)^```", flags=re.S | re.M)
EXIT = re.compile(r"#\s*exit (\d+)\s*$")
FILE = re.compile(r"^#\s*file:\s*(\S+)\s*$")


def blocks(page: str | Path) -> list[tuple[str, str]]:
    """(language, text) of every fenced code block of a page, in order."""
    text = (DOCS / page).read_text() if not isinstance(page, Path) else page.read_text()
    return [(lang, body) for lang, body in BLOCK.findall(text)]


def _tiny_cloud(cloud: dict) -> None:
    key = "cylinder" if "cylinder" in cloud else "box"
    sizes = cloud.get(key)
    if sizes is None or "grading" in cloud:
        return
    volume = math.pi / 4 * sizes[0] ** 2 * sizes[1] if key == "cylinder" else math.prod(sizes)
    if "count" in cloud:
        count = cloud["count"]
    elif "porosity" in cloud and "r_mean" in cloud:
        fuzz = cloud.get("r_rel_fuzz", 0.0)
        count = (1 - cloud["porosity"]) * volume / (4 / 3 * math.pi * cloud["r_mean"] ** 3 * (1 + 3 * fuzz ** 2))
    else:
        return
    if count <= TINY_BODIES:
        return
    scale = (TINY_BODIES / count) ** (1 / 3)
    cloud[key] = [b * scale for b in sizes]
    if "count" in cloud:
        cloud["count"] = TINY_BODIES


def tiny(spec: dict) -> dict:
    """The spec cut down to a tiny size (see the module doc), in place; returns it."""
    for key, value in list(spec.items()):
        if key == "cloud" and isinstance(value, dict):
            _tiny_cloud(value)
        if isinstance(value, dict):
            tiny(value)
        elif key == "max_axial_strain":  # (a guard over all of a multi-stage test's stages)
            spec[key] = min(value, TINY_STRAIN * (1 + len(spec.get("stages", []))))
        elif key == "seating_steps":
            spec[key] = min(value, TINY_SEATING)
        elif key == "until_axial_strain":  # a stage's end (its sign says compression or extension)
            spec[key] = math.copysign(min(abs(value), TINY_STRAIN), value)
        elif key == "strain_amplitude":
            spec[key] = min(value, TINY_STRAIN / 4)
        elif key == "cycles":
            spec[key] = min(value, TINY_CYCLES)
        elif key == "trials" and isinstance(value, int):  # a calibration's budget
            spec[key] = min(value, TINY_TRIALS)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for item in value:
                tiny(item)
    return spec


def _shrink_files(folder: Path) -> None:
    for path in folder.rglob("*.toml"):
        spec = tomllib.loads(path.read_text())
        path.write_text(tomli_w.dumps(tiny(spec)))


def _command(line: str, cwd: Path, timeout: int) -> subprocess.CompletedProcess:
    match = EXIT.search(line)
    expected = int(match.group(1)) if match else 0
    command = line[:match.start()].strip() if match else line.strip()
    args = command.split()
    if args[:2] == ["granulab", "run"] and len(args) == 2:  # the demo is examples/demo_triaxial.toml
        args = [*args, "examples/demo_triaxial.toml"]
    if args[0] == "granulab":
        argv = [sys.executable, "-m", "granulab.cli", *args[1:]]
    elif args[0] == "python":
        argv = [sys.executable, *args[1:]]
    else:
        raise AssertionError(f"a docs command runs granulab or python, not {command!r}")
    proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == expected, (command, proc.returncode, proc.stdout[-2000:], proc.stderr[-3000:])
    if expected == 2:  # bad input: one line naming what is wrong (after any progress lines), no traceback
        last = proc.stderr.strip().splitlines()[-1]
        assert "Traceback" not in proc.stderr and last.startswith("granulab: error: "), proc.stderr[-3000:]
    return proc


def run_page(page: str, folder: Path, timeout: int = 600) -> dict[str, subprocess.CompletedProcess]:
    """Run every block of ``page`` (a file name in docs/) in ``folder``, at a tiny size; returns
    each command's finished process by its command line (for the caller's checks)."""
    shutil.copytree(REPO / "examples", folder / "examples", dirs_exist_ok=True)
    _shrink_files(folder / "examples")
    done, scripts = {}, 0
    for lang, text in blocks(page):
        first = text.splitlines()[0] if text.strip() else ""
        named = FILE.match(first)
        if lang in ("toml", "python") and named:
            path = folder / named.group(1)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            if lang == "toml":
                path.write_text(tomli_w.dumps(tiny(tomllib.loads(text))))
        elif lang == "python":
            proc = subprocess.run([sys.executable, "-c", text], cwd=folder, capture_output=True, text=True,
                                  timeout=timeout)
            assert proc.returncode == 0, (text, proc.stderr[-3000:])
            done[f"python block {scripts}"] = proc
            scripts += 1
        elif lang == "bash":
            for line in text.splitlines():
                if line.strip() and not line.lstrip().startswith("#"):
                    done[line.split("#")[0].strip()] = _command(line, folder, timeout)
    return done
