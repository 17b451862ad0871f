"""Campaigns: many runs of one base spec that differ in a few keys (``granulab sweep``).

The runs are the grid's combinations (each combined with every explicit run). Each run's spec is
the base with the campaign's ``set`` keys and its own overrides (dotted keys, any spec key), and
is validated before anything runs.
Every distinct ``[sample.prepare]`` is prepared once into ``samples/`` and the runs load it; the
runs go to ``runs/<name>/`` (the results folder of ``granulab run``), on a local process pool by
default or on a Dask cluster. A finished run (summary status "finished") is skipped when the
campaign is run again; a run that fails is recorded with its error and the others go on (a
failed run is tried again on the next campaign run, its old folder kept as ``<name>.previous``;
an interrupted run, a checkpoint.h5 with a summary that says so or none, is resumed from its
checkpoint when its spec is still the campaign's). A stop (Ctrl-C or SIGTERM with
``handle_signals``, else a KeyboardInterrupt) cancels the runs not started and asks the running
ones to stop at the end of their current piece of steps (they checkpoint); the tables list them
as interrupted. With the local pool the runs use the cores the process may run on, split among
the workers.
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
import signal
import time
import traceback
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from ..config import CampaignSpec, load_toml, run_spec, spec_as_toml_dict
from ..engine.threads import available_cores
from ..errors import SpecError
from .stopping import SignalCatcher

RESULT_COLUMNS = (("peak_friction_deg", "peak friction angle [°]", 1.0), ("e_modulus", "E modulus [MPa]", 1e-6),
                  ("dilatancy_deg", "dilatancy angle [°]", 1.0), ("peak_strain", "peak strain [%]", 100.0),
                  ("sample_porosity", "sample porosity [-]", 1.0), ("seconds", "run time [s]", 1.0))
DEFAULT_WORKERS = 2
INTERRUPTED = "interrupted (resume by running the sweep again)"
NOT_STARTED = "interrupted before it started (run the sweep again)"
POLL_SECONDS = 0.2  # how often the campaign looks at its runs and at a stop request
_STOP = None  # in a local worker process: the campaign's stop event (set by _worker_init)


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
    """A worker's thread count: the campaign's share of the cores, at most what this process may use."""
    from ..engine.threads import available_threads, use_threads

    use_threads(min(threads, available_threads()))


def _worker_init(stop) -> None:
    """A local worker process: Ctrl-C is the campaign's to handle (a terminal sends it to the
    whole process group, where it would kill the idle workers with a traceback); the campaign
    asks the runs to stop through the event ``stop``. SIGTERM keeps its default while idle: the
    pool ends its workers with it when one of them died."""
    global _STOP
    _STOP = stop
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stopping() -> bool:
    """Whether the campaign asked this worker's runs to stop."""
    return _STOP is not None and _STOP.is_set()


class _Stopped(Exception):
    """A sample preparation given up because the campaign stops."""


def _stop_check(_info) -> None:
    if _stopping():
        raise _Stopped


def _prepare_one(prepare: dict, path: str, threads: int) -> str | None:
    """Worker: prepare one sample file (save_sample writes it atomically); None when the campaign
    stopped first."""
    from ..config import preparation_spec
    from ..io.samples import save_sample
    from .preparation import prepare as run_preparation

    if _stopping():
        return None
    _set_threads(threads)
    try:
        sim, meta = run_preparation(preparation_spec(prepare), progress=_stop_check)
    except _Stopped:
        return None
    save_sample(path, sim, meta)  # (atomically: a worker stopped while writing leaves no file)
    return path


def _run_one(spec: dict, folder: str, threads: int, resume: bool = False) -> dict:
    """Worker: one run into ``folder`` (with ``resume``, the interrupted one there, from its
    checkpoint); returns its summary, or {"status": "failed: ..."} with the error (also written
    to the folder's error.txt). A campaign stop ends the run at the end of a piece of steps with
    a checkpoint (status INTERRUPTED), as do SIGINT / SIGTERM to the worker while it runs; a
    run not started yet is not started (NOT_STARTED)."""
    from ..errors import RunInterrupted
    from .run import resume_run, start_run

    if _stopping():
        return {"status": NOT_STARTED}
    _set_threads(threads)
    out = Path(folder)
    quiet = lambda msg: None  # noqa: E731
    try:
        if resume:
            return resume_run(out, progress=False, log=quiet, handle_signals=True, stop_when=_stopping).summary
        return start_run(spec, folder=out, progress=False, log=quiet, handle_signals=True, stop_when=_stopping).summary
    except RunInterrupted:
        return dict(_read_summary(out), status=INTERRUPTED)
    except Exception as exc:  # any failure is this run's alone: record it, let the others go on
        out.mkdir(parents=True, exist_ok=True)
        (out / "error.txt").write_text("".join(traceback.format_exception(exc)))
        return {"status": f"failed: {type(exc).__name__}: {exc}"}


def split_cores(spec: CampaignSpec, log=print) -> tuple[int, int]:
    """(workers, threads per run): the spec's, the defaults filling in so that workers × threads
    is at most the cores (DEFAULT_WORKERS workers, or one per core, sharing the cores); an
    explicit over-subscription gets a warning line, since the runs then slow each other down.
    With a Dask scheduler the cluster's workers are not this machine's: one thread by default."""
    if spec.scheduler:
        return spec.workers or DEFAULT_WORKERS, spec.threads_per_run or 1
    cores = available_cores()
    workers = spec.workers or min(DEFAULT_WORKERS, cores)
    threads = spec.threads_per_run or max(1, cores // workers)
    if workers * threads > cores:
        log(f"warning: {workers} workers × {threads} threads per run = {workers * threads} threads on {cores} cores: "
            f"the runs slow each other down (set workers × threads_per_run to at most {cores})")
    return workers, threads


class CampaignWorkers:
    """submit(fn, *args) -> future, on a local process pool or a Dask cluster; ``stop_event``
    (local pool only, else None) asks the workers' runs to stop."""

    def __init__(self, spec: CampaignSpec, workers: int):
        self.client = None
        self.pool = None
        self.stop_event = None
        if spec.scheduler:
            try:
                from dask.distributed import Client
            except ImportError:
                raise SpecError("scheduler", spec.scheduler, "Dask installed: pip install 'granulab[dask]'") from None
            self.client = Client(spec.scheduler)
        else:
            context = get_context("spawn")
            self.stop_event = context.Event()
            self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_worker_init,
                                            initargs=(self.stop_event,))

    def submit(self, fn, *args):
        if self.client is not None:
            return self.client.submit(fn, *args, pure=False)
        return self.pool.submit(fn, *args)

    def close(self):
        if self.client is not None:
            self.client.close()
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)


class _CampaignStop(SignalCatcher):
    """A stop of the whole campaign: with ``install``, SIGINT / SIGTERM request it (the caller's
    handlers are restored at the end); without, the caller's handlers stay and the campaign
    requests it on a KeyboardInterrupt. A request sets ``event`` (the workers' runs check it
    after every piece of steps)."""

    def __init__(self, install: bool):
        super().__init__(install)
        self.reason = None
        self.event = None

    def _handle(self, signum, frame):
        self.request(signal.Signals(signum).name)

    def request(self, reason: str) -> None:
        self.reason = self.reason or reason
        if self.event is not None:
            self.event.set()


def _gather(futures: dict, stop: _CampaignStop):
    """Yield (key, value, error) for each of ``futures`` (key → future) as it is done; once a
    stop is requested the futures not started are cancelled (value and error None)."""
    pending = dict(futures)
    cancelled = False
    while pending:
        try:
            if stop.reason is not None and not cancelled:
                cancelled = True
                for fut in pending.values():
                    fut.cancel()
            for key, fut in list(pending.items()):
                if not fut.done():
                    continue
                del pending[key]
                if fut.cancelled():
                    yield key, None, None
                    continue
                try:
                    yield key, fut.result(), None
                except Exception as exc:
                    yield key, None, exc
            if pending:
                time.sleep(POLL_SECONDS)
        except KeyboardInterrupt:  # the caller's Ctrl-C (its handlers were left alone)
            stop.request("KeyboardInterrupt")


def _spec_runs(spec: CampaignSpec, base: dict, campaign_dir: Path | None = None) -> list[dict]:
    """The runs (name, overrides, spec data), each spec validated; a sample file or packing an
    override names is taken relative to ``campaign_dir`` (the campaign file's folder), as the
    base's is relative to the base file."""
    runs = []
    for k, ov in enumerate(expand_runs(spec)):
        data = copy.deepcopy(base)
        for key, value in {**spec.set, **ov}.items():
            set_dotted(data, key, value)
        if campaign_dir is not None:
            _absolute_paths(data, campaign_dir)
        name = run_name(k, ov)
        try:
            run_spec(data)
        except SpecError as exc:
            raise SpecError(f"run {name}: {exc.key}", exc.value, exc.allowed) from None
        runs.append(dict(name=name, overrides=ov, spec=data))
    return runs


def _use_sample_files(runs: list[dict], out: Path) -> dict:
    """Point every run with a ``[sample.prepare]`` at its sample file in samples/; returns
    sample key → (preparation, path)."""
    samples = {}
    for r in runs:
        prepare = r["spec"]["sample"].get("prepare")
        if prepare is None:
            continue
        key = r["sample_key"] = sample_key(prepare)
        path = (out / "samples" / f"{key}.h5").resolve()
        samples.setdefault(key, (prepare, path))
        r["spec"]["sample"] = {"file": str(path)}
    return samples


def _read_summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text()) if (folder / "summary.json").is_file() else {}


def resumable(folder: Path, data: dict, summary: dict) -> bool:
    """Whether ``folder`` holds an interrupted run of the spec ``data`` to go on from: a
    checkpoint.h5, a ``summary`` (the folder's summary.json) that says interrupted (or none: the
    process was killed) and the same resolved spec (a changed campaign starts its runs over)."""
    if not (folder / "checkpoint.h5").is_file():
        return False
    if not str(summary.get("status", "interrupted")).startswith("interrupted"):
        return False
    try:
        stored = run_spec(load_toml(folder / "spec.resolved.toml"))
    except Exception:  # unreadable or from another version: start over
        return False
    return spec_as_toml_dict(stored) == spec_as_toml_dict(run_spec(data))


def _plan(runs: list[dict], out: Path) -> list[dict]:
    """The runs to do: not the finished ones (their summary is read); an interrupted one is
    resumed (r["resume"]); any other old folder is kept aside as ``<name>.previous``."""
    todo = []
    for r in runs:
        folder = out / "runs" / r["name"]
        summary = _read_summary(folder)
        if summary.get("status") == "finished":
            r["summary"] = summary
            continue
        r["resume"] = resumable(folder, r["spec"], summary)
        if folder.exists() and not r["resume"]:  # a failed run: keep it aside and run again
            previous = folder.with_name(folder.name + ".previous")
            shutil.rmtree(previous, ignore_errors=True)
            folder.rename(previous)
        todo.append(r)
    return todo


def _prepare_samples(executor: CampaignWorkers, samples: dict, todo: list[dict], threads: int, stop: _CampaignStop,
                     log) -> dict:
    """Prepare the samples the new runs need; returns sample key → the status of its runs for
    those that could not be prepared (failed, or not when the campaign stopped)."""
    needed = {r["sample_key"] for r in todo if "sample_key" in r and not r["resume"]}
    pending = {key: executor.submit(_prepare_one, prep, str(path), threads)
               for key, (prep, path) in samples.items() if key in needed and not path.is_file()}
    if pending:
        log(f"preparing {len(pending)} sample(s) ...")
    failed = {}
    for key, value, error in _gather(pending, stop):
        if error is not None:
            failed[key] = f"failed: sample preparation: {type(error).__name__}: {error}"
        elif value is None:
            failed[key] = NOT_STARTED
    return failed


def _do_runs(executor: CampaignWorkers, todo: list[dict], out: Path, threads: int, stop: _CampaignStop, log) -> None:
    """Run (or resume) the runs of ``todo``; each gets its "summary"."""
    futures = {}
    for r in todo:
        if "summary" not in r:
            futures[r["name"]] = executor.submit(_run_one, r["spec"], str(out / "runs" / r["name"]), threads,
                                                 r["resume"])
    by_name = {r["name"]: r for r in todo}
    for name, value, error in _gather(futures, stop):
        if error is not None:  # the worker itself went wrong (e.g. killed)
            value = {"status": f"failed: {type(error).__name__}: {error}"}
        by_name[name]["summary"] = value if value is not None else {"status": NOT_STARTED}
        log(f"  {name}: {by_name[name]['summary'].get('status')}")


def run_campaign(spec: CampaignSpec, campaign_dir: Path, log=print, handle_signals: bool = False,
                 executor: "CampaignWorkers | None" = None) -> list[dict]:
    """Run the campaign (see the module doc); returns one row per run (name, overrides, summary
    with its status). A stop ends it with the tables written: with ``handle_signals`` (SIGINT /
    SIGTERM, as the command line) the rows say "interrupted ..."; without, a KeyboardInterrupt
    is raised again after the tables are written. ``executor``: workers kept by the caller for
    several campaigns (CampaignWorkers; the caller closes them), instead of a pool of its own."""
    base = load_base(spec, campaign_dir)
    out = Path(spec.folder)
    runs = _spec_runs(spec, base, campaign_dir)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    (out / "campaign.json").write_text(json.dumps(dict(base=base, runs=[dict(name=r["name"], overrides=r["overrides"])
                                                                       for r in runs]), indent=2, default=str))
    samples = _use_sample_files(runs, out)
    todo = _plan(runs, out)
    resumed = sum(r["resume"] for r in todo)
    log(f"campaign {out}: {len(runs)} runs, {len(runs) - len(todo)} finished before, {len(todo)} to run"
        + (f" ({resumed} resumed from their checkpoints)" if resumed else ""))
    t0 = time.perf_counter()
    with _CampaignStop(handle_signals) as stop:
        if todo:
            workers, threads = split_cores(spec, log)
            own = executor is None
            if own:
                executor = CampaignWorkers(spec, workers)
            stop.event = executor.stop_event
            try:
                (out / "samples").mkdir(exist_ok=True)
                failed = _prepare_samples(executor, samples, todo, threads, stop, log)
                for r in todo:
                    if stop.reason is not None:
                        r["summary"] = {"status": NOT_STARTED}
                    elif not r["resume"] and r.get("sample_key") in failed:
                        r["summary"] = {"status": failed[r["sample_key"]]}
                _do_runs(executor, todo, out, threads, stop, log)
            finally:
                if own:
                    executor.close()
        write_tables(out, runs, list(spec.grid) or sorted({k for r in runs for k in r["overrides"]}))
        write_critical_states(out, runs)
        plot_sweeps(out, runs)
    if stop.reason is not None:
        log(f"campaign interrupted by {stop.reason} after {time.perf_counter() - t0:.0f} s: table in "
            f"{out / 'table.md'}; run the campaign again to go on")
        if not handle_signals:
            raise KeyboardInterrupt
    else:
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
            text = "" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v * scale:.4g}"
            if text and key in ("peak_friction_deg", "peak_strain") and s.get("peak_reached") is False:
                text = "≥ " + text  # q still rose at the end: a lower bound
            values.append(text)
        rows.append([r["name"]] + [_format(r["overrides"].get(k, "")) for k in all_keys] +
                    [str(s.get("status", "not run"))] + values)
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c.replace("|", "/") for c in row) + " |" for row in rows]
    (out / "table.md").write_text("\n".join(lines) + "\n")


CRITICAL_COLUMNS = (("p", "p' [kPa]", 1e-3), ("q", "q [kPa]", 1e-3), ("void_ratio", "e [-]", 1.0),
                    ("stress_ratio", "M = q/p' [-]", 1.0), ("friction_deg", "φcs [°]", 1.0))


def write_critical_states(out: Path, runs: list[dict]) -> dict | None:
    """critical_states.csv and .md (the critical state at the end of each finished multi-stage run
    that has one, analysis.stages.critical_state), the critical-state line fitted through them
    (critical_state_line.json) and its plot (plots/critical_state_line.png). Nothing where no run
    has a critical state; returns the fit (None: fewer than two states)."""
    from ..analysis.stages import fit_critical_state_line
    from ..io.plots import plot_critical_state_line

    states = [(r["name"], r.get("summary", {}).get("critical_state")) for r in runs
              if str(r.get("summary", {}).get("status")) == "finished"]
    states = [(name, c) for name, c in states if c]
    if not states:
        return None
    header = ["run", "drainage"] + [label for _, label, _ in CRITICAL_COLUMNS] + ["steady at the end"]
    rows = [[name, c["drainage"]] + [f"{c[k] * scale:.4g}" for k, _, scale in CRITICAL_COLUMNS] +
            ["yes" if c["reached"] else "no"] for name, c in states]
    with open(out / "critical_states.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    fit = fit_critical_state_line([c for _, c in states])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    if fit is not None:
        lines += ["", f"Critical-state line through {fit['points']} points: M = {fit['stress_ratio']:.3f} "
                      f"(φcs = {fit['friction_deg']:.1f}°)" +
                  (f", e = {fit['gamma']:.4f} − {fit['lambda_']:.4f}·ln(p'/kPa)" if "gamma" in fit else "")]
        (out / "critical_state_line.json").write_text(json.dumps(fit, indent=2) + "\n")
        (out / "plots").mkdir(exist_ok=True)
        plot_critical_state_line([c for _, c in states], fit, out / "plots" / "critical_state_line.png")
    (out / "critical_states.md").write_text("\n".join(lines) + "\n")
    return fit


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
