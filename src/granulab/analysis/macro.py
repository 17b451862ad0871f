"""Macroscopic results of a compression test from its history.

Compression is positive. With ε1 the axial strain, εv the volumetric strain, σ1 and σ3 the
major and minor principal stresses and q = σ1 − σ3:

* mobilized friction sin φmob = (σ1 − σ3)/(σ1 + σ3); peak friction angle φp at the maximum of q;
* E modulus: the initial maximum stiffness, the largest slope dq/dε1 before the peak, each slope
  a least-squares line through the points within a strain window (``window``, default 0.5 %);
* dilatancy angle at maximum dilation: sin ψ = −dεv/(2·dε1 − dεv) with the most negative slope
  dεv/dε1 (same windows), i.e. sin ψ = −s/(2 − s) for s = dεv/dε1;
* yield strain: the first axial strain after the point of E where the tangent slope dq/dε1 falls
  below half of E (the end of the near-linear part); peak strain: ε1 at the peak;
* peak reached: whether the maximum of q lies at least one strain window before the end of the
  test. Where it does not, q still rises at the end: the "peak" is only the last value, a lower
  bound of the peak strength (a longer test would find it);
* predicted shear-band angles from the horizontal: Mohr–Coulomb 45° + φp/2, Roscoe 45° + ψ/2,
  Arthur 45° + (φp + ψ)/4.
"""

from __future__ import annotations

import math

import numpy as np

DEFAULT_WINDOW = 0.005


def mobilized_friction(sigma1, sigma3) -> np.ndarray:
    """φmob [degree] from σ1, σ3 (arrays)."""
    s1, s3 = np.asarray(sigma1, dtype=float), np.asarray(sigma3, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.degrees(np.arcsin(np.clip((s1 - s3) / (s1 + s3), -1, 1)))


def windowed_slopes(x, y, window: float) -> np.ndarray:
    """Least-squares slope dy/dx at every point, over the points with |x − x_i| ≤ window/2.

    NaN where the window does not fit inside the data (a one-sided window at the ends would
    weigh its few points too much) or holds fewer than three points."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    out = np.full(x.shape, np.nan)
    if len(x) == 0:
        return out
    tol = 1e-9 * window
    lo, hi = np.nanmin(x), np.nanmax(x)
    for i in range(len(x)):
        if x[i] - 0.5 * window < lo - tol or x[i] + 0.5 * window > hi + tol:
            continue
        sel = np.abs(x - x[i]) <= 0.5 * window
        if np.count_nonzero(sel) >= 3:
            xs, ys = x[sel], y[sel]
            dx = xs - xs.mean()
            den = float(np.sum(dx * dx))
            if den > 0:
                out[i] = float(np.sum(dx * (ys - ys.mean())) / den)
    return out


def band_angles(peak_friction_deg: float, dilatancy_deg: float) -> dict[str, float]:
    """Predicted shear-band inclinations from the horizontal [degree]."""
    return dict(mohr_coulomb_deg=45 + peak_friction_deg / 2, roscoe_deg=45 + dilatancy_deg / 2,
                arthur_deg=45 + (peak_friction_deg + dilatancy_deg) / 4)


def macro_results(axial_strain, volumetric_strain, sigma1, sigma3, window: float = DEFAULT_WINDOW) -> dict:
    """The derived results of the module doc, as a dict of floats (NaN where undefined)."""
    e1 = np.asarray(axial_strain, dtype=float)
    ev = np.asarray(volumetric_strain, dtype=float)
    s1, s3 = np.asarray(sigma1, dtype=float), np.asarray(sigma3, dtype=float)
    q = s1 - s3
    nan = math.nan
    if len(q) < 3 or not np.any(np.isfinite(q)):
        return dict(peak_q=nan, peak_friction_deg=nan, peak_strain=nan, peak_reached=False, e_modulus=nan,
                    yield_strain=nan, dilatancy_deg=nan, max_dilation_strain=nan, **band_angles(nan, nan))
    ip = int(np.nanargmax(q))
    phi_p = float(mobilized_friction(s1[ip], s3[ip]))
    slopes = windowed_slopes(e1, q, window)
    pre = slopes[: ip + 1]
    if np.any(np.isfinite(pre)):
        ie = int(np.nanargmax(pre))
        e_mod = float(pre[ie])
        after = np.flatnonzero(slopes[ie:] < 0.5 * e_mod)
        yield_strain = float(e1[ie + after[0]]) if after.size else nan
    else:
        e_mod, yield_strain = nan, nan
    dv = windowed_slopes(e1, ev, window)
    if np.any(np.isfinite(dv)):
        iv = int(np.nanargmin(dv))
        s = float(dv[iv])
        psi = math.degrees(math.asin(max(-1.0, min(1.0, -s / (2 - s)))))
        dil_strain = float(e1[iv])
    else:
        psi, dil_strain = nan, nan
    peak_reached = bool(e1[ip] <= np.nanmax(e1) - window)
    return dict(peak_q=float(q[ip]), peak_friction_deg=phi_p, peak_strain=float(e1[ip]), peak_reached=peak_reached,
                e_modulus=e_mod,
                yield_strain=yield_strain, dilatancy_deg=psi, max_dilation_strain=dil_strain,
                **band_angles(phi_p, psi))


def summarize(history: dict[str, np.ndarray], facts: dict) -> dict:
    """Derived results of the history, then the run's facts (a fact never overrides a result
    recomputed from the history, so an old summary can be passed as the facts)."""
    derived = macro_results(history["axial_strain"], history["volumetric_strain"], history["stress_axial"],
                            history["sigma3"]) if len(history["step"]) else {}
    if isinstance(facts.get("stages"), list) and "stage" in history:  # a multi-stage test
        from .stages import critical_state, stage_results

        derived["stages"] = stage_results(history, facts["stages"])
        derived["critical_state"] = critical_state(history, facts["stages"])
    return {**derived, **{k: v for k, v in facts.items() if k not in derived}}
