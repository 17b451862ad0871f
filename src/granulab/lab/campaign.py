"""Campaigns: many runs of one base spec that differ in a few keys (``granulab sweep``).

The runs are the grid's combinations (each combined with every explicit run). Each run's spec is
the base with the campaign's ``set`` keys and its own overrides (dotted keys, any spec key), and
is validated before anything runs.
Every distinct ``[sample.prepare]`` is prepared once into ``samples/`` and the runs load it; the
runs go to ``runs/<name>/`` (the results folder of ``granulab run``), on a local process pool by
default or on a Dask cluster. A finished run (summary status "finished") is skipped when the
campaign is run again; a run that fails is recorded with its error and the others go on (a
failed run is tried again on the next campaign run, its old folder kept as ``<name>.previous``).
The campaign folder gets ``table.csv`` and ``table.md`` (overrides and derived results per run)
and ``plots/`` (the curves of the runs that differ only in one swept key, overlaid).
"""

from __future__ import annotations

import copy
import csv
import hashlib
import itertools
import json
import math
import shutil
import time
import traceback
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from ..config import CampaignSpec, load_toml, run_spec
from ..errors import SpecError

RESULT_COLUMNS = (("peak_friction_deg", "peak friction angle [°]", 1.0), ("e_modulus", "E modulus [MPa]", 1e-6),
                  ("dilatancy_deg", "dilatancy angle [°]", 1.0), ("peak_strain", "peak strain [%]", 100.0),
                  ("seconds", "run time [s]", 1.0))


def set_dotted(data: dict, key: str, value) -> None:
    """data["a"]["b"] = value for key "a.b" (tables are created as needed)."""
    parts = key.split(".")
    node = data
    for p in parts[:-1]:
        if not isinstance(node.setdefault(p, {}), dict):
            raise SpecError(key, value, f"a key below a table ('{p}' is a value in the base spec)")
        node = node[p]
    node[parts[-1]] = value


def _format(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def run_name(index: int, overrides: dict) -> str:
    """A readable, file-safe folder name: index and the overrides' last key parts and values."""
    text = ",".join(f"{k.split('.')[-1]}={_format(v)}" for k, v in overrides.items())
    safe = "".join(c if c.isalnum() or c in "=,._-" else "_" for c in text)
    return f"{index:03d}" + (f"_{safe}" if safe else "")


def expand_runs(spec: CampaignSpec) -> list[dict]:
    """The override dict of every run: grid combinations × explicit runs."""
    keys = list(spec.grid)
    grid = [dict(zip(keys, combo)) for combo in itertools.product(*(spec.grid[k] for k in keys))] if keys else [{}]
    runs = spec.runs or [{}]
    return [{**g, **r} for g in grid for r in runs]


def _absolute_paths(base: dict, folder: Path) -> dict:
    sample = base.get("sample", {})
    for key in ("file", "packing"):
        if isinstance(sample.get(key), str) and not Path(sample[key]).is_absolute():
            sample[key] = str((folder / sample[key]).resolve())
    return base


def load_base(spec: CampaignSpec, campaign_dir: Path) -> dict:
    if isinstance(spec.base, dict):
        return _absolute_paths(copy.deepcopy(spec.base), campaign_dir)
    path = Path(spec.base) if Path(spec.base).is_absolute() else campaign_dir / spec.base
    return _absolute_paths(load_toml(path), path.parent)


def sample_key(prepare: dict) -> str:
    return hashlib.sha1(json.dumps(prepare, sort_keys=True).encode()).hexdigest()[:12]


def _set_threads(threads: int) -> None:
    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def _prepare_one(prepare: dict, path: str, threads: int) -> str:
    """Worker: prepare one sample file (written under a temporary name, then renamed)."""
    from ..config import preparation_spec
    from ..io.samples import save_sample
    from .preparation import prepare as run_preparation

    _set_threads(threads)
    sim, meta = run_preparation(preparation_spec(prepare))
    tmp = Path(path + ".tmp")
    save_sample(tmp, sim, meta)
    tmp.replace(path)
    return path


def _run_one(spec: dict, folder: str, threads: int) -> dict:
    """Worker: one run into ``folder``; returns its summary, or {"status": "failed: ..."} with the
    error (also written to the folder's error.txt)."""
    from .. import api

    _set_threads(threads)
    out = Path(folder)
    try:
        res = api.run(spec, folder=out, progress=False, log=lambda msg: None)
        return res.summary
    except Exception as exc:  # any failure is this run's alone: record it, let the others go on
        out.mkdir(parents=True, exist_ok=True)
        (out / "error.txt").write_text("".join(traceback.format_exception(exc)))
        return {"status": f"failed: {type(exc).__name__}: {exc}"}


class _Executor:
    """submit(fn, *args) -> future, on a local process pool or a Dask cluster."""

    def __init__(self, spec: CampaignSpec):
        self.client = None
        self.pool = None
        if spec.scheduler:
            try:
                from dask.distributed import Client
            except ImportError:
                raise SpecError("scheduler", spec.scheduler, "Dask installed: pip install 'granulab[dask]'") from None
            self.client = Client(spec.scheduler)
        else:
            self.pool = ProcessPoolExecutor(max_workers=spec.workers, mp_context=get_context("spawn"))

    def submit(self, fn, *args):
        if self.client is not None:
            return self.client.submit(fn, *args, pure=False)
        return self.pool.submit(fn, *args)

    def close(self):
        if self.client is not None:
            self.client.close()
        if self.pool is not None:
            self.pool.shutdown()


def run_campaign(spec: CampaignSpec, campaign_dir: Path, log=print) -> list[dict]:
    """Run the campaign (see the module doc); returns one row per run (name, overrides, status,
    results)."""
    base = load_base(spec, campaign_dir)
    out = Path(spec.folder)
    overrides = expand_runs(spec)
    runs = []
    for k, ov in enumerate(overrides):
        data = copy.deepcopy(base)
        for key, value in {**spec.set, **ov}.items():
            set_dotted(data, key, value)
        name = run_name(k, ov)
        try:
            run_spec(data)
        except SpecError as exc:
            raise SpecError(f"run {name}: {exc.key}", exc.value, exc.allowed) from None
        runs.append(dict(name=name, overrides=ov, spec=data))
    (out / "runs").mkdir(parents=True, exist_ok=True)
    (out / "campaign.json").write_text(json.dumps(dict(base=base, runs=[dict(name=r["name"], overrides=r["overrides"])
                                                                       for r in runs]), indent=2, default=str))
    todo = []
    for r in runs:
        folder = out / "runs" / r["name"]
        summary = json.loads((folder / "summary.json").read_text()) if (folder / "summary.json").is_file() else {}
        if summary.get("status") == "finished":
            r["summary"] = summary
            continue
        if folder.exists():  # a failed or interrupted run: keep it aside and run again
            previous = folder.with_name(folder.name + ".previous")
            shutil.rmtree(previous, ignore_errors=True)
            folder.rename(previous)
        todo.append(r)
    log(f"campaign {out}: {len(runs)} runs, {len(runs) - len(todo)} finished before, {len(todo)} to run")
    t0 = time.perf_counter()
    if todo:
        executor = _Executor(spec)
        try:
            samples = {}
            for r in todo:
                prepare = r["spec"]["sample"].get("prepare")
                if prepare is None:
                    continue
                key = r["sample_key"] = sample_key(prepare)
                path = (out / "samples" / f"{key}.h5").resolve()
                samples.setdefault(key, (prepare, path))
                r["spec"]["sample"] = {"file": str(path)}
            (out / "samples").mkdir(exist_ok=True)
            pending = {key: executor.submit(_prepare_one, prep, str(path), spec.threads_per_run)
                       for key, (prep, path) in samples.items() if not path.is_file()}
            if pending:
                log(f"preparing {len(pending)} sample(s) ...")
            failed_samples = {}
            for key, fut in pending.items():
                try:
                    fut.result()
                except Exception as exc:
                    failed_samples[key] = f"failed: sample preparation: {type(exc).__name__}: {exc}"
            futures = {}
            for r in todo:
                if r.get("sample_key") in failed_samples:
                    r["summary"] = {"status": failed_samples[r["sample_key"]]}
                    continue
                futures[r["name"]] = executor.submit(_run_one, r["spec"], str(out / "runs" / r["name"]),
                                                     spec.threads_per_run)
            for r in todo:
                if r["name"] in futures:
                    r["summary"] = futures[r["name"]].result()
                    log(f"  {r['name']}: {r['summary'].get('status')}")
        finally:
            executor.close()
    write_tables(out, runs, list(spec.grid) or sorted({k for r in runs for k in r["overrides"]}))
    plot_sweeps(out, runs)
    log(f"campaign done in {time.perf_counter() - t0:.0f} s: table in {out / 'table.md'}")
    return runs


def write_tables(out: Path, runs: list[dict], keys: list[str]) -> None:
    """table.csv and table.md: run, overrides, status and the derived results."""
    all_keys = keys + [k for r in runs for k in r["overrides"] if k not in keys]
    all_keys = list(dict.fromkeys(all_keys))
    header = ["run"] + all_keys + ["status"] + [label for _, label, _ in RESULT_COLUMNS]
    rows = []
    for r in runs:
        s = r.get("summary", {})
        values = []
        for key, _, scale in RESULT_COLUMNS:
            v = s.get(key)
            values.append("" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v * scale:.4g}")
        rows.append([r["name"]] + [_format(r["overrides"].get(k, "")) for k in all_keys] +
                    [str(s.get("status", "not run"))] + values)
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c.replace("|", "/") for c in row) + " |" for row in rows]
    (out / "table.md").write_text("\n".join(lines) + "\n")


def plot_sweeps(out: Path, runs: list[dict]) -> list[Path]:
    """For each swept key, overlay the curves of the finished runs that differ only in it."""
    from ..io.plots import overlay_curves
    from ..io.results import read_history

    done = [r for r in runs if str(r.get("summary", {}).get("status")) == "finished"]
    keys = sorted({k for r in runs for k in r["overrides"]})
    paths = []
    (out / "plots").mkdir(exist_ok=True)
    for key in keys:
        groups: dict[tuple, list] = {}
        for r in done:
            if key not in r["overrides"]:
                continue
            rest = tuple(sorted((k, _format(v)) for k, v in r["overrides"].items() if k != key))
            groups.setdefault(rest, []).append(r)
        for rest, members in groups.items():
            if len(members) < 2:
                continue
            curves = [(f"{key.split('.')[-1]} = {_format(r['overrides'][key])}", read_history(out / "runs" / r["name"]))
                      for r in members]
            suffix = "_".join(f"{k.split('.')[-1]}={v}" for k, v in rest)
            name = key.split(".")[-1] + (f"__{suffix}" if suffix else "")
            safe = "".join(c if c.isalnum() or c in "=_.-" else "_" for c in name)
            paths.append(overlay_curves(curves, out / "plots" / f"{safe}.png",
                                        title=f"{key}" + (f" ({', '.join(f'{k}={v}' for k, v in rest)})" if rest else "")))
    return paths
