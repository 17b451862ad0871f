"""The results folder of a run (DESIGN's contract):

    spec.resolved.toml   the whole spec with defaults filled in (re-running it reproduces the run)
    history.csv          one row per record, a header of names and a comment line of units
    results.h5           the history, the summary and the run's metadata (HDF5 via h5py)
    summary.json         the derived results (peak friction, E, ψ, band angles...) and the run's facts
    plots/*.png          made by granulab.io.plots

Writing is atomic per file (write to a temporary name, then rename), so a folder never holds a
half-written file; the history is rewritten at every save, so an interrupted run keeps its rows.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

import h5py
import numpy as np
import tomli_w

from ..errors import SpecError

UNITS_PREFIX = "# units: "


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def _json_safe(value):
    """NaN and infinities become None (JSON has no NaN); numpy scalars become Python numbers."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def write_spec(folder: Path, spec_dict: dict) -> None:
    _atomic_write(folder / "spec.resolved.toml", lambda p: p.write_text(tomli_w.dumps(spec_dict)))


def write_history(folder: Path, history: dict[str, np.ndarray], units: dict[str, str]) -> None:
    names = list(history)

    def write_csv(p):
        with open(p, "w", newline="") as f:
            f.write(UNITS_PREFIX + ",".join(units.get(n, "") for n in names) + "\n")
            w = csv.writer(f)
            w.writerow(names)
            for row in zip(*(history[n] for n in names)):
                w.writerow([repr(float(v)) for v in row])

    _atomic_write(folder / "history.csv", write_csv)


def read_history(folder: str | Path) -> dict[str, np.ndarray]:
    """The history of a results folder as a dict of numpy arrays."""
    path = Path(folder) / "history.csv"
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise SpecError("results folder", str(folder), f"a folder with a history.csv ({exc.strerror})") from None
    rows = [line for line in lines if not line.startswith("#")]
    names = rows[0].split(",")
    data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]]).reshape(-1, len(names))
    return {n: data[:, k].copy() for k, n in enumerate(names)}


def write_summary(folder: Path, summary: dict) -> None:
    _atomic_write(folder / "summary.json", lambda p: p.write_text(json.dumps(_json_safe(summary), indent=2) + "\n"))


def read_summary(folder: str | Path) -> dict:
    return json.loads((Path(folder) / "summary.json").read_text())


def write_results_h5(folder: Path, history: dict[str, np.ndarray], units: dict[str, str], summary: dict,
                     spec_dict: dict) -> None:
    def write(p):
        with h5py.File(p, "w") as f:
            g = f.create_group("history")
            for name, values in history.items():
                g[name] = values
                g[name].attrs["unit"] = units.get(name, "")
            f.attrs["summary"] = json.dumps(_json_safe(summary))
            f.attrs["spec"] = json.dumps(_json_safe(spec_dict))

    _atomic_write(folder / "results.h5", write)
