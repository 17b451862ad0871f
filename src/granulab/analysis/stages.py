"""Results of each stage of a multi-stage test, and the critical state at its end.

Each stage's rows are those of its ``stage`` number in the history (compression positive; p the
history's mean stress, e the void ratio, Δ the change from the stage's first row to its last):

* every stage: its start and end (ε1, εv, p, q, e), the secant modulus Δq/Δε1, how it ended;
* isotropic, anisotropic: bulk modulus K = Δp/Δεv, the e–ln p slope λ = −de/d ln p (a
  least-squares line; on unloading it is the swelling slope κ), the end's K = σ3/σ1;
* oedometer: K0 = σ3/σ1 at the end and the incremental K0 = dσ3/dσ1 (least squares), the
  constrained modulus M = Δσ1/Δε1 and λ against ln σ1;
* drained compression (the platens compressing): φp, E, ψ as for a whole test, from the stage's
  start (analysis.macro); a stage of opening platens: its Δq/Δε1 as the unload–reload modulus,
  and where q turns negative (extension) the least q with sin φp = (σ3 − σ1)/(σ3 + σ1);
* undrained: the peak q, the end's pore pressure u and ru = u/p0, the least mean effective
  stress (the phase transformation), and whether the effective path ends above its start
  (dilative) or below it (contractive);
* cyclic: the cycles run (the ε1, q and ru of every turning point are the log's ``turns``), the
  largest ru, the double-amplitude strain of the last cycle, and the cycles to
  liquefaction when the stage ended on ru, on the double-amplitude strain or by liquefying.

The critical state is read at the end of the last drained or undrained compression stage that did
not liquefy, as the means over its last CRITICAL_WINDOW of axial strain (one row's stresses are
noisy): p', q, e, M = q/p' and φcs = asin(3M/(6 + M)); it counts as reached when, over that window, the
least-squares slopes say that q changes by at most 5 % and (drained) |dεv/dε1| ≤ 0.1, or
(undrained) p' changes by at most 5 %. Several tests' critical states give the critical-state line
(fit_critical_state_line): q = M·p' and e = Γ − λ·ln p'.
"""

from __future__ import annotations

import math

import numpy as np

from .macro import macro_results

CRITICAL_WINDOW = 0.05  # the last axial strain over which the end of a test is averaged and must be steady [-]
STEADY = 0.05           # relative change of q (and of p' undrained) over it that counts as steady
STEADY_DILATANCY = 0.1  # and the largest |dεv/dε1| (drained)
SHEARING = ("drained", "undrained")


def _slope(x, y) -> float:
    """Least-squares slope dy/dx (NaN with fewer than two distinct x)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if len(x) < 2 or np.ptp(x) == 0:
        return math.nan
    return float(np.polyfit(x, y, 1)[0])


def _ratio(a: float, b: float) -> float:
    return a / b if b != 0 and math.isfinite(b) else math.nan


def stage_results(history: dict[str, np.ndarray], log: list[dict]) -> list[dict]:
    """One dict per stage of ``log`` (the controller's record of each ended stage: number, type,
    name, end_reason, direction, drained, cycles, turns) with the results of the module doc."""
    out = []
    stage = np.asarray(history.get("stage", []))
    for entry in log:
        rows = np.flatnonzero(stage == entry["number"])
        result = dict(entry)  # (a summary's entry can be passed again: its results are recomputed)
        if rows.size:
            # the row before a stage is where it started (its start state), where there is one
            first = rows[0] - 1 if rows[0] > 0 else rows[0]
            sel = np.arange(first, rows[-1] + 1)
            result.update(_common(history, sel))
            result.update(_by_type(history, sel, entry))
        out.append(result)
    return out


def _col(history, name, sel):
    return np.asarray(history[name], dtype=float)[sel]


def _common(history, sel) -> dict:
    e1, ev, p, q, e = (_col(history, n, sel) for n in ("axial_strain", "volumetric_strain", "p", "q", "void_ratio"))
    return dict(rows=int(sel.size), start_axial_strain=float(e1[0]), end_axial_strain=float(e1[-1]),
                start_volumetric_strain=float(ev[0]), end_volumetric_strain=float(ev[-1]),
                start_p=float(p[0]), end_p=float(p[-1]), start_q=float(q[0]), end_q=float(q[-1]),
                start_void_ratio=float(e[0]), end_void_ratio=float(e[-1]),
                secant_modulus=_ratio(q[-1] - q[0], e1[-1] - e1[0]))


def _by_type(history, sel, entry) -> dict:
    kind = entry["type"]
    e1, ev = _col(history, "axial_strain", sel), _col(history, "volumetric_strain", sel)
    s1, s3 = _col(history, "stress_axial", sel), _col(history, "sigma3", sel)
    p, q, e = _col(history, "p", sel), _col(history, "q", sel), _col(history, "void_ratio", sel)
    if kind in ("isotropic", "anisotropic"):
        positive = p > 0
        return dict(bulk_modulus=_ratio(p[-1] - p[0], ev[-1] - ev[0]),
                    e_log_p_slope=-_slope(np.log(p[positive]), e[positive]),
                    stress_ratio_end=_ratio(s3[-1], s1[-1]))
    if kind == "oedometer":
        positive = s1 > 0
        return dict(k0=_ratio(s3[-1], s1[-1]), k0_incremental=_slope(s1, s3),
                    constrained_modulus=_ratio(s1[-1] - s1[0], e1[-1] - e1[0]),
                    e_log_sigma1_slope=-_slope(np.log(s1[positive]), e[positive]))
    if kind == "drained":
        if entry.get("direction", 1) > 0 and np.ptp(e1) > 0:
            macro = macro_results(e1 - e1[0], ev - ev[0], s1, s3)
            return {k: macro[k] for k in ("peak_q", "peak_friction_deg", "peak_strain", "peak_reached", "e_modulus",
                                          "dilatancy_deg")}
        result = dict(unload_reload_modulus=_ratio(q[-1] - q[0], e1[-1] - e1[0]))
        if np.nanmin(q) < 0:  # extension: its peak is the least q, sin φp = (σ3 − σ1)/(σ3 + σ1)
            k = int(np.nanargmin(q))
            result.update(peak_q=float(q[k]), peak_friction_deg=math.degrees(math.asin(-q[k] / (s1[k] + s3[k]))))
        return result
    u = _col(history, "pore_pressure", sel)
    p0 = p[0] if p[0] > 0 else math.nan
    if kind == "undrained":
        return dict(peak_q=float(np.nanmax(q)) if entry.get("direction", 1) > 0 else float(np.nanmin(q)),
                    pore_pressure_end=float(u[-1]), pore_pressure_ratio_end=float(u[-1] / p0),
                    min_p=float(np.nanmin(p)), axial_strain_at_min_p=float(e1[int(np.nanargmin(p))]),
                    behaviour="dilative" if p[-1] > p[0] else "contractive")
    # cyclic
    turns = entry.get("turns", [])
    liquefied = entry.get("end_reason") in ("pore pressure ratio", "double amplitude strain", "liquefied")
    result = dict(cycles=float(entry.get("cycles", 0.0)),
                  max_pore_pressure_ratio=float(np.nanmax(u / p0)) if not entry.get("drained") else 0.0,
                  double_amplitude_strain=float(np.ptp([t[0] for t in turns[-2:]] + [e1[-1]])) if turns else math.nan)
    result["cycles_to_liquefaction"] = float(entry.get("cycles", 0.0)) if liquefied else None
    return result


def critical_state(history: dict[str, np.ndarray], log: list[dict]) -> dict | None:
    """The end of the last drained or undrained compression stage as a critical state (module
    doc), or None when the test has none."""
    shearing = [s for s in log if s["type"] in SHEARING and s.get("direction", 1) > 0
                and s.get("end_reason") != "liquefied"]  # (a liquefied sample's end, p' ≈ 0, is none)
    if not shearing:
        return None
    entry = shearing[-1]
    rows = np.flatnonzero(np.asarray(history["stage"]) == entry["number"])
    if rows.size < 3:
        return None
    e1, ev = _col(history, "axial_strain", rows), _col(history, "volumetric_strain", rows)
    p, q, e = _col(history, "p", rows), _col(history, "q", rows), _col(history, "void_ratio", rows)
    window = e1 >= e1[-1] - CRITICAL_WINDOW
    long_enough = float(e1[-1] - e1[0]) >= CRITICAL_WINDOW  # (the stage holds a whole window)
    p_end, q_end, e_end = (float(np.mean(v[window])) for v in (p, q, e))  # (one row's stresses are noisy)
    m = float(_ratio(q_end, p_end))
    steady = abs(_slope(e1[window], q[window])) * CRITICAL_WINDOW <= STEADY * abs(q_end)
    if entry["type"] == "drained":
        steady = steady and abs(_slope(e1[window], ev[window])) <= STEADY_DILATANCY
    else:
        steady = steady and abs(_slope(e1[window], p[window])) * CRITICAL_WINDOW <= STEADY * p_end
    return dict(stage=entry["number"], drainage=entry["type"], p=p_end, q=q_end, void_ratio=e_end, stress_ratio=m,
                friction_deg=math.degrees(math.asin(max(-1.0, min(1.0, 3 * m / (6 + m))))) if math.isfinite(m) else math.nan,
                reached=bool(steady and long_enough))


def fit_critical_state_line(points: list[dict]) -> dict | None:
    """The critical-state line through the critical states of several tests (each a dict with p,
    q, void_ratio): M of q = M·p' (least squares through the origin), φcs = asin(3M/(6 + M)), and
    Γ, λ of e = Γ − λ·ln(p'/1 kPa) (least squares), with the count of points; None with fewer than
    two points (λ needs two distinct p')."""
    pts = [(float(c["p"]), float(c["q"]), float(c["void_ratio"])) for c in points
           if c and all(math.isfinite(float(c[k])) for k in ("p", "q", "void_ratio")) and c["p"] > 0]
    if len(pts) < 2:
        return None
    p, q, e = (np.array(v) for v in zip(*pts))
    m = float(np.sum(p * q) / np.sum(p * p))
    fit = dict(points=len(pts), stress_ratio=m,
               friction_deg=math.degrees(math.asin(max(-1.0, min(1.0, 3 * m / (6 + m))))))
    if np.ptp(p) > 0:
        slope, gamma = np.polyfit(np.log(p / 1e3), e, 1)
        fit.update(lambda_=float(-slope), gamma=float(gamma))
    return fit


def _num(value, scale=1.0, digits=3, unit="") -> str:
    return "n/a" if value is None or not math.isfinite(float(value)) else f"{float(value) * scale:.{digits}g}{unit}"


END_WORDS = {"target stress reached": "its stress target", "axial strain": "its axial strain", "q": "its q",
             "stress_axial": "its σ1", "p": "its p", "pore pressure ratio": "its ru", "cycles": "its cycles",
             "liquefied": "liquefaction (p' below 5 % of its start)",
             "double amplitude strain": "its double-amplitude strain"}
TEST_STOP_WORDS = {"axial strain": "the guard test.max_axial_strain", "wall clock": "test.max_seconds",
                   "peak drop": "test.stop_peak_drop", "interrupted": "an interruption (resumable)"}


def stage_line(result: dict) -> str:
    """One line of a stage's results, as `granulab run` prints it."""
    r = result
    named = r.get("name") and r["name"] != f"{r['number']}: {r['type']}"
    reason = r.get("end_reason")
    if reason and reason.startswith("test stopped: "):  # cut short: the whole test stopped in it
        why = reason.removeprefix("test stopped: ")
        ended = f"stopped before its end, by {TEST_STOP_WORDS.get(why, why)}"
    else:
        ended = f"ended at {END_WORDS.get(reason, reason) if reason else 'the end of the test'}"
    head = f"stage {r['number']} ({r['type']}{', ' + r['name'] if named else ''}): {ended}"
    if "end_p" not in r:
        return head
    state = f"p {_num(r['end_p'], 1e-3, 4, ' kPa')}, q {_num(r['end_q'], 1e-3, 4, ' kPa')}, e {_num(r['end_void_ratio'], 1, 4)}"
    kind = r["type"]
    if kind in ("isotropic", "anisotropic"):
        more = f"K = {_num(r.get('bulk_modulus'), 1e-6, 3, ' MPa')}, λ = −de/d ln p = {_num(r.get('e_log_p_slope'), 1, 3)}"
    elif kind == "oedometer":
        more = f"K0 = {_num(r.get('k0'), 1, 3)} (incremental {_num(r.get('k0_incremental'), 1, 3)}), " \
               f"M = {_num(r.get('constrained_modulus'), 1e-6, 3, ' MPa')}"
    elif kind == "drained" and "peak_friction_deg" in r:
        more = f"φp {'=' if r.get('peak_reached') else '≥'} {_num(r['peak_friction_deg'], 1, 3, '°')}, " \
               f"E = {_num(r.get('e_modulus'), 1e-6, 3, ' MPa')}, ψ = {_num(r.get('dilatancy_deg'), 1, 3, '°')}"
    elif kind == "drained":
        more = f"unload–reload modulus {_num(r.get('unload_reload_modulus'), 1e-6, 3, ' MPa')}"
    elif kind == "undrained":
        more = f"peak q {_num(r.get('peak_q'), 1e-3, 4, ' kPa')}, u {_num(r.get('pore_pressure_end'), 1e-3, 4, ' kPa')} " \
               f"(ru {_num(r.get('pore_pressure_ratio_end'), 1, 3)}), {r.get('behaviour')}"
    else:
        liquefied = r.get("cycles_to_liquefaction")
        more = f"{_num(r.get('cycles'), 1, 3)} cycles, max ru {_num(r.get('max_pore_pressure_ratio'), 1, 3)}" + \
            (f", liquefied after {_num(liquefied, 1, 3)} cycles" if liquefied is not None else "")
    return f"{head}; {state}; {more}"
