"""The results folder of a run (DESIGN's contract):

    spec.resolved.toml   the whole spec with defaults filled in (re-running it reproduces the run)
    history.csv          one row per record, a header of names and a comment line of units
    results.h5           the history, the summary and the run's metadata (HDF5 via h5py)
    summary.json         the derived results (peak friction, E, ψ, band angles...) and the run's facts
    fingerprint.json     the hashes of spec.resolved.toml and of the sample the test starts from
                         (a resume checks that the checkpoint was written by this run)
    plots/*.png          made by granulab.io.plots

Writing is atomic per file (write to a temporary name, then rename), so a folder never holds a
half-written file; the history is rewritten at every save, so an interrupted run keeps its rows.
A write that fails (a full disk, an unwritable folder) removes its temporary file and raises a
:class:`WriteError` that names the file, the folder and the reason.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import uuid
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import tomli_w

from ..errors import SimulationError, SpecError

UNITS_PREFIX = "# units: "
FINGERPRINT = "fingerprint.json"


class WriteError(SimulationError):
    """A file of a results folder could not be written (``name`` in ``folder``, ``reason``)."""

    def __init__(self, name: str, folder: Path, reason: str):
        self.name, self.folder, self.reason = name, Path(folder), reason
        super().__init__(f"{reason} writing {name} in {folder}; free space or make the folder writable")

    def __reduce__(self):
        return type(self), (self.name, self.folder, self.reason)


def describe(exc: OSError) -> str:
    """What an OSError of a write says, in a few words: "no space left on device"."""
    reason = os.strerror(exc.errno) if exc.errno else str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return reason[:1].lower() + reason[1:]


def h5_image(fill) -> bytes:
    """The bytes of an HDF5 file that ``fill(file)`` writes, made in memory: written to the disk
    by a plain write, a full disk or an unwritable folder is then one OSError (HDF5 writing
    to a full disk fails at every buffer it flushes, and its handles are left broken)."""
    with h5py.File(f"granulab-{uuid.uuid4().hex}.h5", "w", driver="core", backing_store=False) as f:
        fill(f)
        f.flush()
        return f.id.get_file_image()


def remove_quietly(path: Path) -> None:
    """Remove ``path`` if it exists; an error doing so is ignored (a read-only file system refuses
    even to remove a missing file, and the error that led here is the one to report)."""
    try:
        path.unlink(missing_ok=True)
    except OSError:
        pass


def write_atomically(path: str | Path, write) -> None:
    """``write(temporary path)``, then rename it over ``path``: on any error or interruption the
    temporary file is removed, ``path`` is left as it was and the error goes on."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        remove_quietly(tmp)
        raise


def _atomic_write(path: Path, write) -> None:
    """write_atomically for the files of a results folder: an OSError becomes a WriteError."""
    try:
        write_atomically(path, write)
    except OSError as exc:
        raise WriteError(path.name, path.parent, describe(exc)) from None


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


def _write_at_start(path: Path, text: str) -> None:
    """Write one of the files a run writes before it starts: failing is a SpecError on output.folder."""
    try:
        _atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))  # (the spec is read back as UTF-8)
    except WriteError as exc:
        raise SpecError("output.folder", str(path.parent), f"a folder this run can write ({exc.reason} writing "
                                                           f"{path.name}); free space or choose another with -o") from None


def write_spec(folder: Path, spec_dict: dict) -> None:
    _write_at_start(folder / "spec.resolved.toml", tomli_w.dumps(spec_dict))


def spec_digest(folder: str | Path) -> str:
    """SHA-256 (hex) of the folder's spec.resolved.toml as written."""
    return hashlib.sha256((Path(folder) / "spec.resolved.toml").read_bytes()).hexdigest()


def write_fingerprint(folder: Path, sim) -> dict:
    """Write fingerprint.json: the hashes of spec.resolved.toml and of the state the test starts
    from (``sim``: io.samples.sample_digest) and the sphere count; returns it. A checkpoint stores
    the same, and a resume compares them."""
    from .samples import sample_digest

    fingerprint = dict(spec_sha256=spec_digest(folder), sample_sha256=sample_digest(sim), spheres=sim.spheres.count)
    _write_at_start(folder / FINGERPRINT, json.dumps(fingerprint, indent=2) + "\n")
    return fingerprint


def read_fingerprint(folder: str | Path) -> dict | None:
    """The folder's fingerprint.json (None without one: a run of an older version)."""
    path = Path(folder) / FINGERPRINT
    if not path.is_file():
        return None
    try:
        fingerprint = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SpecError("results folder", str(folder), f"a readable {FINGERPRINT} ({exc})") from None
    if not isinstance(fingerprint, dict):
        raise SpecError("results folder", str(folder), f"a {FINGERPRINT} that holds an object")
    return fingerprint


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


# summary.json says its own unit convention, so that a reader needs no other document
SUMMARY_UNITS = ("SI units (m, s, Pa, kg, N); strains as fractions, compression positive; angles in degrees, "
                 "only in keys ending in _deg; band thickness in mean grain diameters")


def write_summary(folder: Path, summary: dict) -> None:
    """summary.json: the summary with a ``units`` line first (SUMMARY_UNITS)."""
    content = {"units": SUMMARY_UNITS, **{k: v for k, v in summary.items() if k != "units"}}
    _atomic_write(folder / "summary.json", lambda p: p.write_text(json.dumps(_json_safe(content), indent=2) + "\n"))


def read_summary(folder: str | Path) -> dict:
    return json.loads((Path(folder) / "summary.json").read_text())


def write_results_h5(folder: Path, history: dict[str, np.ndarray], units: dict[str, str], summary: dict,
                     spec_dict: dict) -> None:
    def fill(f):
        g = f.create_group("history")
        for name, values in history.items():
            g[name] = values
            g[name].attrs["unit"] = units.get(name, "")
        f.attrs["summary"] = json.dumps(_json_safe(summary))
        f.attrs["spec"] = json.dumps(_json_safe(spec_dict))

    image = h5_image(fill)
    _atomic_write(folder / "results.h5", lambda p: p.write_bytes(image))


@dataclass
class Results:
    """A finished (or stopped) run: its folder, history (dict of numpy arrays) and summary."""

    folder: Path
    history: dict[str, np.ndarray]
    summary: dict

    @classmethod
    def load(cls, folder: str | Path) -> "Results":
        folder = Path(folder)
        return cls(folder, read_history(folder), read_summary(folder))

    def plot(self, folder: str | Path | None = None) -> list[Path]:
        """Write the standard plots (default: the results folder's plots/); returns their paths."""
        from .plots import plot_history

        target = Path(folder) if folder is not None else self.folder / "plots"
        return plot_history(self.history, self.summary, target, title=self.summary.get("test_type", ""))
