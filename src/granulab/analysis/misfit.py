r"""The distance between a measured and a simulated triaxial curve (the calibration's misfit).

A curve is a dict of arrays: ``axial_strain`` ε1 [-], ``q`` [Pa] or ``stress_ratio`` q/p [-], and
optionally ``volumetric_strain`` εv [-] (compression positive); a multi-stage run's curve is its
last stage, its strains counted from the stage's start. The measured curve's strains are
the common grid: the simulated curve is interpolated linearly onto the measured strains that lie
within the strain range of both (the overlap); the distance of a quantity y (q, or q/p, and εv) is
its RMS difference there, relative to the range of the measured y over the whole curve:

.. math::

   d_y = \frac{1}{R_y} \sqrt{\frac{1}{n} \sum_{j=1}^{n} \left(y_{sim}(\varepsilon_j) - y_j\right)^2},
   \qquad R_y = \max_j y_j - \min_j y_j

and the misfit of the curve is the weighted sum of squares

.. math::

   m = w_q d_q^2 + w_v d_v^2 + w_{peak} \left(\frac{y^{max}_{sim} - y^{max}}{y^{max}}\right)^2
       + w_E \left(\frac{E_{50,sim} - E_{50}}{E_{50}}\right)^2
       + w_\psi \left(\frac{D_{sim} - D}{\max(|D|, 0.1)}\right)^2

with y^max the largest q (or q/p) on the overlap, E50 = (q^max/2)/ε50 the secant modulus at the
first strain where q reaches half its largest value [Pa] (of q/p, in [-], when the curve gives the
stress ratio), and D = −dεv/dε1 the dilatancy rate, the least-squares slope of −εv against ε1
over the last half of the overlap. The calibration's misfit is the weighted mean of the curves'.
A misfit of 1e-4 is an RMS difference of 1 % of the measured range.
"""

from __future__ import annotations

import math

import numpy as np

MIN_POINTS = 3  # measured points in the overlap below which a simulation cannot be compared
DILATANCY_FLOOR = 0.1  # the smallest dilatancy rate a difference is relative to


def stress_column(curve: dict) -> str:
    """"q" or "stress_ratio": the stress column a (measured) curve gives."""
    return "q" if "q" in curve else "stress_ratio"


def simulated_curve(history: dict) -> dict:
    """The curve of a run's history (granulab.io.results.read_history): ε1, q, q/p, εv. Of a
    multi-stage run, its last stage (the shearing after a consolidation), with ε1 and εv counted
    from that stage's start, as a laboratory zeroes its gauges after consolidation."""
    rows = slice(None)
    e1 = np.asarray(history["axial_strain"], dtype=float)
    ev = np.asarray(history["volumetric_strain"], dtype=float)
    stage = np.asarray(history.get("stage", np.ones(e1.size)))
    if stage.size and np.any(stage != stage[-1]):
        last = np.flatnonzero(stage == stage[-1])
        start = last[0] - 1  # the row before the stage: its start state
        rows = slice(start, None)
        e1, ev = e1 - e1[start], ev - ev[start]
    p = np.asarray(history["p"], dtype=float)
    q = np.asarray(history["q"], dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(p > 0, q / p, np.nan)
    return {"axial_strain": e1[rows], "q": q[rows], "stress_ratio": ratio[rows], "volumetric_strain": ev[rows]}


def e50(strain: np.ndarray, y: np.ndarray) -> float:
    """Secant modulus at half the peak: (max y / 2) / ε50, ε50 the first strain where y reaches
    half its maximum (interpolated), measured from the first point; nan when undefined."""
    strain, y = np.asarray(strain, float) - strain[0], np.asarray(y, float) - y[0]
    peak = np.max(y)
    if not peak > 0:
        return math.nan
    k = int(np.argmax(y >= peak / 2))
    if k == 0:
        return math.nan
    e = strain[k - 1] + (peak / 2 - y[k - 1]) * (strain[k] - strain[k - 1]) / (y[k] - y[k - 1])
    return peak / 2 / e if e > 0 else math.nan


def dilatancy_rate(strain: np.ndarray, volumetric: np.ndarray) -> float:
    """D = −dεv/dε1: the least-squares slope of −εv against ε1 over the last half of the strains."""
    strain, volumetric = np.asarray(strain, float), np.asarray(volumetric, float)
    keep = strain >= strain[0] + 0.5 * (strain[-1] - strain[0])
    if keep.sum() < 2:
        return math.nan
    return -float(np.polyfit(strain[keep], volumetric[keep], 1)[0])


def curve_misfit(measured: dict, simulated: dict, q_weight=1.0, volumetric_weight=1.0, peak_weight=0.0,
                 stiffness_weight=0.0, dilatancy_weight=0.0) -> dict:
    """The misfit m of one curve (module doc) and its terms: {"misfit", "q", "volumetric", "peak",
    "stiffness", "dilatancy" (each term's unweighted value), "points" (measured points compared),
    "coverage" (the overlap's share of the measured strain range)}. A simulation with fewer than
    MIN_POINTS measured points in its strain range has misfit nan."""
    col = stress_column(measured)
    em = np.asarray(measured["axial_strain"], float)
    es = np.asarray(simulated["axial_strain"], float)
    ys_all = np.asarray(simulated[col], float)
    good = np.isfinite(es) & np.isfinite(ys_all)
    es, ys_all = es[good], ys_all[good]
    order = np.argsort(es, kind="stable")
    es, ys_all = es[order], ys_all[order]
    out = {"misfit": math.nan, "q": math.nan, "volumetric": math.nan, "peak": math.nan, "stiffness": math.nan,
           "dilatancy": math.nan, "points": 0, "coverage": 0.0}
    if es.size < 2:
        return out
    inside = (em >= es[0]) & (em <= es[-1])
    n = int(inside.sum())
    span = em.max() - em.min()
    out["points"] = n
    out["coverage"] = float((em[inside].max() - em[inside].min()) / span) if n and span > 0 else 0.0
    if n < MIN_POINTS:
        return out
    grid = em[inside]
    terms = {}
    y = np.asarray(measured[col], float)
    ysim = np.interp(grid, es, ys_all)
    terms["q"] = _relative_rms(ysim, y[inside], y)
    if "volumetric_strain" in measured:
        v = np.asarray(measured["volumetric_strain"], float)
        vs_all = np.asarray(simulated["volumetric_strain"], float)[good][order]
        vsim = np.interp(grid, es, vs_all)
        terms["volumetric"] = _relative_rms(vsim, v[inside], v)
        d_meas, d_sim = dilatancy_rate(grid, v[inside]), dilatancy_rate(grid, vsim)
        terms["dilatancy"] = (d_sim - d_meas) / max(abs(d_meas), DILATANCY_FLOOR)
    peak_m, peak_s = float(np.max(y[inside])), float(np.max(ysim))
    terms["peak"] = (peak_s - peak_m) / abs(peak_m) if peak_m != 0 else math.nan
    e_m, e_s = e50(grid, y[inside]), e50(grid, ysim)
    terms["stiffness"] = (e_s - e_m) / e_m if math.isfinite(e_m) and e_m > 0 else math.nan
    weights = {"q": q_weight, "volumetric": volumetric_weight, "peak": peak_weight, "stiffness": stiffness_weight,
               "dilatancy": dilatancy_weight}
    total = 0.0
    for name, w in weights.items():
        value = terms.get(name, math.nan)
        out[name] = value
        if w > 0 and name in terms:  # (no εv column: its two terms are left out)
            total += w * value ** 2 if math.isfinite(value) else math.inf
    out["misfit"] = total
    return out


def _relative_rms(sim: np.ndarray, meas: np.ndarray, whole: np.ndarray) -> float:
    scale = float(np.max(whole) - np.min(whole))
    rms = float(np.sqrt(np.mean((sim - meas) ** 2)))
    return rms / scale if scale > 0 else rms


def total_misfit(per_curve: list[float], weights: list[float]) -> float:
    """The weighted mean of the curves' misfits: Σ W_c m_c / Σ W_c (nan when any is nan)."""
    m = np.asarray(per_curve, float)
    w = np.asarray(weights, float)
    return float(np.sum(w * m) / np.sum(w))
