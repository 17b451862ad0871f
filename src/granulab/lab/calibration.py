"""Calibration (``granulab calibrate``): the parameters that make granulab reproduce measured curves.

The search is optuna's (TPE or random sampler). It proposes batches of parameter sets; each set
is one simulation per measured curve (the base run spec with the curve's ``set`` keys and the
set's values), and every batch runs through the campaign machinery (granulab.lab.campaign: a
local process pool or a Dask cluster, one sample file per distinct ``[sample.prepare]``, finished
runs skipped, interrupted ones resumed from their checkpoints) in ``FOLDER/simulations/``. Each
simulation's misfit against its curve (granulab.analysis.misfit) is read from its history; the
set's misfit is the weighted mean over the curves.

Resume: the proposals of every batch are recorded in ``state.json`` before the batch runs, and
each batch's sampler is made afresh from the seed, the batch's index and the finished results
alone, so that a calibration interrupted anywhere and run again proposes exactly what the
uninterrupted one would (the simulations themselves are reproducible: same spec, same sample).
It stops when ``budget.trials`` sets are done, when the best misfit has not improved by
``budget.min_improvement`` (relative) in ``budget.patience`` batches after the startup trials, or
at ``budget.minutes`` of wall clock (summed over the sittings; the only stop that depends on the
machine's speed).

The folder gets ``trials.csv`` and ``trials.md`` (every set, its misfits and status),
``summary.json`` (best set, credible ranges, why it stopped), ``best.toml`` (the run spec of the
best simulation, on the sample file it ran on; ``best_<curve>.toml`` for each curve when there
are several) and ``plots/``
(measured and simulated curves overlaid; the parameters' pairwise scatter coloured by misfit).

Credible range of a parameter: the good sets are those whose misfit is at most
(1 + credible.tolerance) × the best; the range runs from the largest value tried below the good
sets' values by a set that is not good (or the search's low end) to the smallest such value above
them (or the high end): the stretch where the misfit's profile is not known to exceed the
threshold. A profile-like range read off the simulated sets, not a Bayesian posterior: it narrows
as the search tries sets on either side of the best.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import json
import math
import os
import time
import warnings
from pathlib import Path

import numpy as np

from ..analysis.misfit import curve_misfit, simulated_curve, stress_column, total_misfit
from ..config import campaign_spec, run_spec
from ..config.calibration import CalibrationSpec
from ..errors import SpecError
from .campaign import CampaignWorkers, load_base, run_campaign, run_name, sample_key, set_dotted, split_cores

DEFAULT_SET = {"record.snapshots": False, "output.vtk": False, "output.plots": False}
SYNTHETIC_MARK = "# synthetic curve made by granulab calibrate --synthetic"
STRAIN_SCALE = {"fraction": 1.0, "percent": 0.01}
STRESS_SCALE = {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6}
SIGNIFICANT = 4  # the proposals are rounded to this many significant digits (readable specs and tables)


# ----------------------------------------------------------------------------- measured curves

def curve_name(spec: CalibrationSpec, i: int) -> str:
    c = spec.curves[i]
    return c.name or Path(c.file).stem


def curve_path(spec: CalibrationSpec, i: int, cal_dir: Path) -> Path:
    path = Path(spec.curves[i].file)
    return path if path.is_absolute() else cal_dir / path


def read_curve(path: Path, strain_unit: str = "fraction", stress_unit: str = "Pa", key: str = "curves.file") -> dict:
    """A measured curve from a CSV file (CurveSpec.file), in SI units: axial_strain [-], q [Pa] or
    stress_ratio [-], volumetric_strain [-] when given, sorted by strain. Bad files are a SpecError on ``key``."""
    from ..config import read_text

    text = read_text(path, key, "CSV file")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise SpecError(key, str(path), "a CSV file with a header line and rows (it has none)")
    rows = list(csv.reader(lines))
    header = [h.strip() for h in rows[0]]
    if "axial_strain" not in header or not ({"q", "stress_ratio"} & set(header)):
        raise SpecError(key, str(path), f"a CSV file whose header has axial_strain and q or stress_ratio (and "
                                        f"optionally volumetric_strain); its header: {', '.join(header)}")
    wanted = [c for c in ("axial_strain", "q", "stress_ratio", "volumetric_strain") if c in header]
    if "q" in wanted and "stress_ratio" in wanted:
        wanted.remove("stress_ratio")  # q is compared when both are given
    data = {c: [] for c in wanted}
    for n, row in enumerate(rows[1:], start=2):
        for c in wanted:
            try:
                value = float(row[header.index(c)])
            except (ValueError, IndexError):
                raise SpecError(key, str(path), f"numbers in every row (data row {n - 1}, column {c}: "
                                                f"{row[header.index(c)] if header.index(c) < len(row) else 'missing'!r})") from None
            if not math.isfinite(value):
                raise SpecError(key, str(path), f"finite numbers (data row {n - 1}, column {c}: {value})")
            data[c].append(value)
    if len(data["axial_strain"]) < 3:
        raise SpecError(key, str(path), f"at least 3 rows (it has {len(data['axial_strain'])})")
    curve = {c: np.asarray(v) for c, v in data.items()}
    order = np.argsort(curve["axial_strain"], kind="stable")
    curve = {c: v[order] for c, v in curve.items()}
    for c in ("axial_strain", "volumetric_strain"):
        if c in curve:
            curve[c] = curve[c] * STRAIN_SCALE[strain_unit]
    if "q" in curve:
        curve["q"] = curve["q"] * STRESS_SCALE[stress_unit]
    return curve


def write_curve(path: Path, curve: dict, strain_unit: str = "fraction", stress_unit: str = "Pa",
                comments: tuple[str, ...] = ()) -> None:
    """Write a curve as read_curve reads it (in the given units), with comment lines first."""
    cols = [c for c in ("axial_strain", "q", "stress_ratio", "volumetric_strain") if c in curve]
    scale = {c: 1 / STRAIN_SCALE[strain_unit] if c in ("axial_strain", "volumetric_strain")
             else 1 / STRESS_SCALE[stress_unit] if c == "q" else 1.0 for c in cols}
    lines = list(comments) + [",".join(cols)]
    for k in range(len(curve["axial_strain"])):
        lines.append(",".join(f"{curve[c][k] * scale[c]:.6g}" for c in cols))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)


# ----------------------------------------------------------------------------- the runs of a set

def calibration_base(spec: CalibrationSpec, cal_dir: Path) -> dict:
    """The base run spec (plain data) of the calibration; a SpecError on "base" when it cannot be read."""
    try:
        return load_base(spec, cal_dir)
    except SpecError as exc:
        raise SpecError("base", spec.base, f"a readable run spec ({exc})") from None


def run_data(spec: CalibrationSpec, base: dict, i: int, values: dict) -> dict:
    """The run spec (plain data) of curve ``i`` at the parameter values ``values``."""
    data = copy.deepcopy(base)
    for key, value in {**DEFAULT_SET, **spec.set, **spec.curves[i].set, **values}.items():
        set_dotted(data, key, value)
    return data


def check_parameters(spec: CalibrationSpec, base: dict) -> None:
    """Every parameter's key takes its low and high value in every curve's run (a SpecError on
    parameters[k].low or .high otherwise, k from 1), and every curve's run is valid at the ranges' middles."""
    middle = {p.key: _middle(p) for p in spec.parameters}
    for i in range(len(spec.curves)):
        try:
            run_spec(run_data(spec, base, i, middle))
        except SpecError as exc:
            raise SpecError(f"curves[{i + 1}].set", spec.curves[i].set,
                            f"keys that give a valid run spec with the base ({exc})") from None
        for k, p in enumerate(spec.parameters):
            for end in ("low", "high"):
                try:
                    run_spec(run_data(spec, base, i, {**middle, p.key: getattr(p, end)}))
                except SpecError as exc:
                    raise SpecError(f"parameters[{k + 1}].{end}", getattr(p, end),
                                    f"a value of {p.key} that the run spec takes ({exc})") from None


def _middle(p) -> float:
    return _rounded(math.sqrt(p.low * p.high) if p.scale == "log" else (p.low + p.high) / 2, p)


def _rounded(value: float, p) -> float:
    return min(max(float(f"{value:.{SIGNIFICANT}g}"), p.low), p.high)


# ----------------------------------------------------------------------------- the folder and its state

def fingerprint(spec: CalibrationSpec, base: dict, cal_dir: Path) -> str:
    """What fixes the proposals and results: base, set, parameters, curves (and their files'
    contents), misfit, search. Budget, credible range, workers and the scheduler may change
    between sittings."""
    files = []
    for i in range(len(spec.curves)):
        path = curve_path(spec, i, cal_dir)
        files.append(hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None)
    data = spec.model_dump(include={"set", "parameters", "curves", "misfit", "search"})
    return hashlib.sha256(json.dumps(dict(data, base=base, files=files), sort_keys=True, default=str)
                          .encode()).hexdigest()[:16]


def claim_folder(folder: Path, print_: str) -> Path:
    """``folder`` if it is free or holds this calibration (fingerprint ``print_``), else the first
    FOLDER-2, FOLDER-3, ... that is: another calibration's folder is never written into."""
    k = 1
    while True:
        candidate = folder if k == 1 else folder.with_name(f"{folder.name}-{k}")
        marker = candidate / "calibration.json"
        if marker.is_file():
            try:
                if json.loads(marker.read_text()).get("fingerprint") == print_:
                    return candidate
            except (OSError, ValueError):
                pass
        elif not candidate.exists() or not any(candidate.iterdir()):
            try:
                candidate.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise SpecError("folder", str(folder), f"a folder this calibration can create ({exc.strerror})") from None
            return candidate
        k += 1


def _write_json(path: Path, data) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=_json_default))
    os.replace(tmp, path)


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return str(value)


def _pending(status: str) -> bool:
    """Whether a trial's simulations are still to run (not run, or interrupted)."""
    return status == "not run" or status.startswith("interrupted")


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


# ----------------------------------------------------------------------------- the search (optuna)

def _distributions(spec: CalibrationSpec) -> dict:
    from optuna.distributions import FloatDistribution

    return {p.key: FloatDistribution(p.low, p.high, log=p.scale == "log") for p in spec.parameters}


def batch_seed(seed: int, batch: int) -> int:
    """The seed of batch ``batch``'s sampler: a function of the calibration's seed and the index only."""
    return int(np.random.SeedSequence([seed, batch]).generate_state(1)[0])


def good_quarter(n: int) -> int:
    """The TPE's "good" sets among n: the best quarter (at most 25). optuna's default, a tenth,
    leans on two or three sets after a few dozen simulations; on a smooth two-parameter misfit a
    quarter found the minimum within 1 % of each range in 40 sets from every one of 12 seeds
    tried, a tenth from 8."""
    return min(math.ceil(0.25 * n), 25)


def propose(spec: CalibrationSpec, done: list[dict], batch: int, count: int) -> list[dict]:
    """``count`` parameter sets for batch ``batch``: optuna's sampler, made afresh from the seed
    and ``done`` (the finished trials: {"values", "misfit"}; a misfit that is not finite is a
    failed trial), asked ``count`` times. The values are rounded to SIGNIFICANT digits."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    dists = _distributions(spec)
    seed = batch_seed(spec.search.seed, batch)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        warnings.simplefilter("ignore", FutureWarning)  # gamma: deprecated since optuna 4.9, kept until 6
        if spec.search.sampler == "tpe":
            sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=spec.search.startup_trials,
                                                 multivariate=True, constant_liar=True, gamma=good_quarter)
        else:
            sampler = optuna.samplers.RandomSampler(seed=seed)
        study = optuna.create_study(direction="minimize", sampler=sampler)
        for t in done:
            if _finite(t["misfit"]):
                study.add_trial(optuna.trial.create_trial(params=t["values"], distributions=dists, value=t["misfit"]))
            else:
                study.add_trial(optuna.trial.create_trial(params=t["values"], distributions=dists,
                                                          state=optuna.trial.TrialState.FAIL))
        proposals = []
        for _ in range(count):
            trial = study.ask(dists)
            proposals.append({p.key: _rounded(trial.params[p.key], p) for p in spec.parameters})
    return proposals


# ----------------------------------------------------------------------------- the calibration

class Calibration:
    """One calibration: its spec, its folder, the measured curves and the trials so far."""

    def __init__(self, spec: CalibrationSpec, cal_dir: Path, log=print):
        self.spec, self.cal_dir, self.log = spec, Path(cal_dir), log
        self.base = calibration_base(spec, self.cal_dir)
        check_parameters(spec, self.base)
        self.names = [curve_name(spec, i) for i in range(len(spec.curves))]
        self.measured = [read_curve(curve_path(spec, i, self.cal_dir), c.strain_unit, c.stress_unit,
                                    key=f"curves[{i + 1}].file") for i, c in enumerate(spec.curves)]
        self.print = fingerprint(spec, self.base, self.cal_dir)
        self.folder = claim_folder(Path(spec.folder), self.print)
        self.sims = self.folder / "simulations"
        self.state_path = self.folder / "state.json"
        self.state = json.loads(self.state_path.read_text()) if self.state_path.is_file() else {"batches": [],
                                                                                                 "seconds": 0.0}
        _write_json(self.folder / "calibration.json", dict(fingerprint=self.print, spec=spec.model_dump(),
                                                           base=self.base))
        self._misfits: dict[str, dict] = {}
        self.workers: CampaignWorkers | None = None  # one pool for all the batches (started once)

    # the trials and their simulations

    def trials(self) -> list[dict]:
        """Every proposed set: number, batch, values, and the names of its runs (one per curve:
        the campaign's names of the batch's runs, trial by trial and curve by curve)."""
        out, n, nc = [], 0, len(self.spec.curves)
        for b, batch in enumerate(self.state["batches"]):
            for j, values in enumerate(batch):
                runs = [run_name(j * nc + i, {**self.spec.curves[i].set, **values}) for i in range(nc)]
                out.append(dict(number=n, batch=b, values=values, runs=runs))
                n += 1
        return out

    def evaluate(self, trial: dict) -> dict:
        """The trial with its status ("finished", "not run", "interrupted", "failed: ..."),
        per-curve misfit terms and total misfit (nan unless every run finished and compares)."""
        per, status = [], "finished"
        for i, name in enumerate(trial["runs"]):
            folder = self.sims / "runs" / name
            summary_path = folder / "summary.json"
            s = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
            st = str(s.get("status", "not run"))
            if st != "finished":
                status = st if status == "finished" else status
                per.append(None)
                continue
            key = f"{name}:{summary_path.stat().st_mtime_ns}"
            if key not in self._misfits:
                from ..io.results import read_history

                sim = simulated_curve(read_history(folder))
                self._misfits[key] = curve_misfit(self.measured[i], sim, **self.spec.misfit.model_dump())
            per.append(self._misfits[key])
        weights = [c.weight for c in self.spec.curves]
        if status == "finished" and all(p is not None for p in per):
            misfit = total_misfit([p["misfit"] for p in per], weights)
            if not math.isfinite(misfit):
                status = "no overlap with the measured strains" if any(
                    p["points"] < 3 for p in per) else "misfit not finite"
        else:
            misfit = math.nan
        return dict(trial, status=status, misfit=misfit if math.isfinite(misfit) else math.nan, curves=per)

    def _run_batch(self, b: int, handle_signals: bool) -> bool:
        """Run the simulations of batch ``b`` as one campaign in simulations/ (its runs/ and
        samples/ shared by all the batches: a finished run is not run again, an interrupted one
        is resumed, a sample is prepared once); returns whether it was interrupted."""
        runs = [{**c.set, **values} for values in self.state["batches"][b] for c in self.spec.curves]
        cspec = campaign_spec(dict(base=self.base, folder=str(self.sims), set={**DEFAULT_SET, **self.spec.set},
                                   runs=runs, workers=self.spec.workers, threads_per_run=self.spec.threads_per_run,
                                   scheduler=self.spec.scheduler))
        t0 = time.perf_counter()
        if self.workers is None:
            self.workers = CampaignWorkers(cspec, split_cores(cspec, lambda msg: None)[0])
        try:
            rows = run_campaign(cspec, self.cal_dir, log=lambda msg: None, handle_signals=handle_signals,
                                executor=self.workers)
        finally:
            self.state["seconds"] += time.perf_counter() - t0
            _write_json(self.state_path, self.state)
        return any(str(r.get("summary", {}).get("status", "")).startswith("interrupted") for r in rows)

    def stop_reason(self, evaluated: list[dict]) -> str | None:
        """Why no further batch is proposed (None: go on); from the recorded results alone, but
        for budget.minutes."""
        b = self.spec.budget
        if len(evaluated) >= b.trials:
            return f"budget: {len(evaluated)} trials"
        if b.minutes is not None and self.state["seconds"] >= 60 * b.minutes:
            return f"wall-clock limit: {self.state['seconds'] / 60:.1f} min of {b.minutes:g}"
        if b.patience is not None:
            bests, best, done = [], math.inf, 0
            for k in range(len(self.state["batches"])):
                members = [t for t in evaluated if t["batch"] == k]
                done += len(members)
                best = min([best] + [t["misfit"] for t in members if _finite(t["misfit"])])
                bests.append((done, best))
            k = len(bests) - 1 - b.patience
            if k >= 0 and bests[k][0] >= self.spec.search.startup_trials and math.isfinite(bests[k][1]):
                if not bests[-1][1] < bests[k][1] * (1 - b.min_improvement):
                    return (f"no improvement: the best misfit improved by less than {100 * b.min_improvement:g} % "
                            f"in the last {b.patience} batches")
        return None

    def run(self, handle_signals: bool = False, after_batch=None) -> dict:
        """Propose and run batches until a stop (module doc); write the results; returns the summary.
        ``after_batch(calibration, batch_index)`` is called after each batch's results are in."""
        n_before = sum(len(b) for b in self.state["batches"])
        self.log(f"calibration {self.folder}: {len(self.spec.parameters)} parameter(s), {len(self.spec.curves)} "
                 f"curve(s); {n_before} trial(s) proposed before")
        try:
            interrupted = self._batches(handle_signals, after_batch)
        finally:
            if self.workers is not None:
                self.workers.close()
                self.workers = None
        evaluated = [self.evaluate(t) for t in self.trials()]
        reason = "interrupted (run the calibration again to go on)" if interrupted else self.stop_reason(evaluated)
        return self.write_results(evaluated, reason)

    def _batches(self, handle_signals: bool, after_batch) -> bool:
        """The loop of run(): returns whether a batch was interrupted."""
        interrupted = False
        while True:
            evaluated = [self.evaluate(t) for t in self.trials()]
            last = len(self.state["batches"]) - 1
            unfinished = [t for t in evaluated if t["batch"] == last and _pending(t["status"])]
            if unfinished:  # an earlier sitting's batch: its finished runs are kept, the others run
                self.log(f"  batch {last}: {len(unfinished)} trial(s) of an earlier sitting to finish")
                interrupted = self._run_batch(last, handle_signals)
                if interrupted:
                    break
                self._report_batch(last, after_batch)
                continue
            if self.stop_reason(evaluated) is not None:
                break
            b = last + 1
            count = min(self.spec.search.batch, self.spec.budget.trials - len(evaluated))
            done = [dict(values=t["values"], misfit=t["misfit"]) for t in evaluated]
            self.state["batches"].append(propose(self.spec, done, b, count))
            _write_json(self.state_path, self.state)  # the proposals are recorded before they run
            interrupted = self._run_batch(b, handle_signals)
            if interrupted:
                break
            self._report_batch(b, after_batch)
        return interrupted

    def _report_batch(self, b: int, after_batch) -> None:
        evaluated = [self.evaluate(t) for t in self.trials()]
        finite = [t["misfit"] for t in evaluated if _finite(t["misfit"])]
        best = min(finite) if finite else math.nan
        self.log(f"  batch {b}: {sum(t['batch'] == b for t in evaluated)} trial(s) done, {len(evaluated)} in all, "
                 f"best misfit {best:.4g}")
        if after_batch is not None:
            after_batch(self, b)

    # results

    def best_spec(self, i: int, values: dict) -> dict:
        """The run spec of curve i at ``values``: the simulation's, on the very sample file it ran
        on (a preparation run again in the same process gives a test that differs in round-off,
        about 1e-5 of q), with plots on."""
        data = run_data(self.spec, self.base, i, values)
        prepare = data["sample"].get("prepare")
        if prepare is not None:
            data["sample"] = {"file": str((self.sims / "samples" / f"{sample_key(prepare)}.h5").resolve())}
        name = self.folder.name + "_best" + ("" if len(self.spec.curves) == 1 else f"_{self.names[i]}")
        set_dotted(data, "output.folder", f"results/{name}")
        set_dotted(data, "output.plots", True)
        return data

    def write_results(self, evaluated: list[dict], reason: str | None) -> dict:
        from ..io.calibration_plots import plot_overlays, plot_parameters

        import tomli_w

        spec = self.spec
        finite = [t for t in evaluated if _finite(t["misfit"])]
        best = min(finite, key=lambda t: (t["misfit"], t["number"])) if finite else None
        threshold = best["misfit"] * (1 + spec.credible.tolerance) if best else math.nan
        good = [t for t in finite if t["misfit"] <= threshold]
        truth = {}
        if spec.synthetic is not None:
            truth = {p.key: spec.synthetic.parameters[p.key] for p in spec.parameters
                     if p.key in spec.synthetic.parameters}
        params = {}
        for p in spec.parameters:
            entry = dict(low=p.low, high=p.high, scale=p.scale)
            if best:
                entry.update(best=best["values"][p.key], credible=credible_range(p, finite, good))
                width = (math.log(p.high / p.low) if p.scale == "log" else p.high - p.low)
                pos = (math.log(entry["best"] / p.low) if p.scale == "log" else entry["best"] - p.low) / width
                if pos < 0.02 or pos > 0.98:
                    entry["warning"] = "the best value is at the edge of the searched range: widen it"
            if p.key in truth:
                entry["true"] = truth[p.key]
                if best:
                    entry["true_in_credible"] = bool(entry["credible"][0] <= truth[p.key] <= entry["credible"][1])
            params[p.key] = entry
        summary = dict(
            status="interrupted" if reason and reason.startswith("interrupted") else "finished",
            stop_reason=reason, trials=len(evaluated), finished_trials=len(finite),
            simulations=sum(len(t["runs"]) for t in evaluated), batches=len(self.state["batches"]),
            seconds=self.state["seconds"], sampler=spec.search.sampler, seed=spec.search.seed,
            best_trial=best["number"] if best else None, best_misfit=best["misfit"] if best else None,
            good_trials=len(good), credible_definition=f"misfit <= (1 + {spec.credible.tolerance:g}) x best",
            parameters=params, curves=[dict(name=n, file=str(curve_path(spec, i, self.cal_dir)), weight=c.weight,
                                            best_run=best["runs"][i] if best else None,
                                            best_terms=best["curves"][i] if best else None)
                                       for i, (n, c) in enumerate(zip(self.names, spec.curves))])
        self._write_trials(evaluated, good)
        if best:
            for i in range(len(spec.curves)):
                data = self.best_spec(i, best["values"])
                text = (f"# the best simulation of calibration {self.folder.name} (trial {best['number']}, misfit "
                        f"{best['misfit']:.4g}, curve {self.names[i]}), on its sample file; the sample's "
                        f"preparation is the base's [sample.prepare] (in calibration.json) with the set's values\n"
                        + tomli_w.dumps(data))
                (self.folder / "best.toml").write_text(text) if i == 0 else None
                if len(spec.curves) > 1:
                    (self.folder / f"best_{self.names[i]}.toml").write_text(text)
        (self.folder / "plots").mkdir(exist_ok=True)
        if best:
            summary["plots"] = [str(p) for p in plot_overlays(self, best, good)]
            summary["plots"].append(str(plot_parameters(self, evaluated, best, params)))
        _write_json(self.folder / "summary.json", summary)
        return summary

    def _write_trials(self, evaluated: list[dict], good: list[dict]) -> None:
        keys = [p.key for p in self.spec.parameters]
        good_numbers = {t["number"] for t in good}
        header = ["trial", "batch"] + keys + ["misfit"] + [f"misfit {n}" for n in self.names] + ["good", "status"]
        rows = []
        for t in evaluated:
            per = [f"{c['misfit']:.4g}" if c and _finite(c["misfit"]) else "" for c in t["curves"]]
            rows.append([str(t["number"]), str(t["batch"])] + [f"{t['values'][k]:.4g}" for k in keys]
                        + [f"{t['misfit']:.4g}" if _finite(t["misfit"]) else ""] + per
                        + ["yes" if t["number"] in good_numbers else "", t["status"]])
        with open(self.folder / "trials.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(c.replace("|", "/") for c in row) + " |" for row in rows]
        (self.folder / "trials.md").write_text("\n".join(lines) + "\n")


def credible_range(p, finite: list[dict], good: list[dict]) -> list[float]:
    """The credible range of parameter ``p`` (module doc): from the largest value of a set that is
    not good below the good sets' smallest value (else p.low) to the smallest such value above
    their largest (else p.high): where the misfit's profile is not known to exceed the
    threshold."""
    values = [t["values"][p.key] for t in good]
    lo, hi = min(values), max(values)
    numbers = {t["number"] for t in good}
    others = [t["values"][p.key] for t in finite if t["number"] not in numbers]
    return [max([v for v in others if v < lo], default=p.low), min([v for v in others if v > hi], default=p.high)]


def run_calibration(spec: CalibrationSpec, cal_dir: Path, log=print, handle_signals: bool = False,
                    after_batch=None) -> dict:
    """Run (or go on with) the calibration ``spec`` whose file is in ``cal_dir``; returns its
    summary (also in FOLDER/summary.json, with "folder" added here)."""
    cal = Calibration(spec, cal_dir, log)
    summary = cal.run(handle_signals=handle_signals, after_batch=after_batch)
    return dict(summary, folder=str(cal.folder))


# ----------------------------------------------------------------------------- synthetic curves

def make_synthetic(spec: CalibrationSpec, cal_dir: Path, log=print, handle_signals: bool = False) -> list[Path]:
    """Write every curve's file from granulab itself: the curve's run at synthetic.parameters
    (through a campaign in FOLDER-synthetic/), on synthetic.points strains evenly spaced from 0
    to the run's end, plus Gaussian noise of synthetic.noise × each column's range (seeded). A
    file that exists and was not made this way is not overwritten (a SpecError)."""
    from ..io.results import read_history

    syn = spec.synthetic
    if syn is None:
        raise SpecError("synthetic", None, "a [synthetic] table (parameters, noise, seed) for --synthetic")
    cal_dir = Path(cal_dir)
    base = calibration_base(spec, cal_dir)
    paths = [curve_path(spec, i, cal_dir) for i in range(len(spec.curves))]
    for i, path in enumerate(paths):
        if path.is_file() and not path.read_text(errors="replace").startswith(SYNTHETIC_MARK):
            raise SpecError(f"curves[{i + 1}].file", str(path), "a file that is not there yet, or one that --synthetic "
                                                            "made (this one is not: it is not overwritten)")
    runs = [{**c.set, **syn.parameters} for c in spec.curves]
    for i, ov in enumerate(runs):
        try:
            run_spec(run_data(spec, base, i, syn.parameters))
        except SpecError as exc:
            raise SpecError("synthetic.parameters", syn.parameters, f"values the run spec takes ({exc})") from None
    folder = Path(spec.folder)
    folder = folder.with_name(folder.name + "-synthetic")
    cspec = campaign_spec(dict(base=base, folder=str(folder), set={**DEFAULT_SET, **spec.set}, runs=runs,
                               workers=spec.workers, threads_per_run=spec.threads_per_run, scheduler=spec.scheduler))
    log(f"synthetic curves: {len(runs)} simulation(s) at {syn.parameters} in {folder}")
    rows = run_campaign(cspec, cal_dir, log=lambda m: None, handle_signals=handle_signals)
    for i, r in enumerate(rows):
        status = str(r["summary"].get("status"))
        if status != "finished":
            raise SpecError("synthetic.parameters", syn.parameters,
                            f"values whose runs finish (run {r['name']}: {status})")
    written = []
    for i, (r, path) in enumerate(zip(rows, paths)):
        c = spec.curves[i]
        sim = simulated_curve(read_history(folder / "runs" / r["name"]))
        grid = np.linspace(sim["axial_strain"][0], sim["axial_strain"][-1], syn.points)
        rng = np.random.default_rng([syn.seed, i])
        curve = {"axial_strain": grid}
        for col in ("q", "volumetric_strain"):
            y = np.interp(grid, sim["axial_strain"], sim[col])
            curve[col] = y + rng.normal(0.0, syn.noise * (y.max() - y.min()), y.size)
        values = ", ".join(f"{k} = {v!r}" for k, v in syn.parameters.items())
        write_curve(path, curve, c.strain_unit, c.stress_unit,
                    comments=(SYNTHETIC_MARK, f"# at {values}; noise {syn.noise:g} of each column's range, seed "
                                              f"{syn.seed}; strains in {c.strain_unit}, q in {c.stress_unit}"))
        log(f"  {curve_name(spec, i)}: {path}")
        written.append(path)
    return written


__all__ = ["Calibration", "run_calibration", "make_synthetic", "read_curve", "write_curve", "propose",
           "curve_misfit", "stress_column"]
