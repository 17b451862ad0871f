"""The per-stage results and the critical-state line on made-up histories with known answers."""

import math

import numpy as np
import pytest

from granulab.analysis.stages import critical_state, fit_critical_state_line, stage_line, stage_results

COLUMNS = ("stage", "axial_strain", "volumetric_strain", "stress_axial", "sigma3", "p", "q", "void_ratio",
           "pore_pressure")


def history(*pieces):
    """Concatenate stage pieces, each a dict of equal-length arrays of some columns."""
    out = {c: [] for c in COLUMNS}
    for number, piece in enumerate(pieces, start=1):
        n = len(next(iter(piece.values())))
        piece = dict(piece, stage=np.full(n, number))
        s1, s3 = piece["stress_axial"], piece["sigma3"]
        piece.setdefault("q", s1 - s3)
        piece.setdefault("p", (s1 + 2 * s3) / 3)
        piece.setdefault("pore_pressure", np.zeros(n))
        for c in COLUMNS:
            out[c].append(np.asarray(piece[c], dtype=float))
    return {c: np.concatenate(v) for c, v in out.items()}


def test_isotropic_and_oedometer_stages_give_their_moduli_and_k0():
    p = np.linspace(100e3, 400e3, 20)
    lam, bulk = 0.02, 30e6
    iso = dict(axial_strain=np.zeros(20), volumetric_strain=(p - p[0]) / bulk, stress_axial=p, sigma3=p,
               void_ratio=0.7 - lam * np.log(p / p[0]))
    s1 = np.linspace(400e3, 800e3, 20)
    k0, modulus = 0.45, 50e6
    oed = dict(axial_strain=(s1 - s1[0]) / modulus, volumetric_strain=iso["volumetric_strain"][-1] + (s1 - s1[0]) / modulus,
               stress_axial=s1, sigma3=400e3 + k0 * (s1 - s1[0]), void_ratio=np.full(20, 0.68))
    h = history(iso, oed)
    log = [dict(number=1, type="isotropic", name="1: isotropic", end_reason="target stress reached"),
           dict(number=2, type="oedometer", name="loading", end_reason="stress_axial")]
    one, two = stage_results(h, log)
    assert one["bulk_modulus"] == pytest.approx(bulk, rel=1e-9)
    assert one["e_log_p_slope"] == pytest.approx(lam, rel=1e-9)
    assert two["k0_incremental"] == pytest.approx(k0, rel=1e-9)
    # the stage starts at the isotropic stage's last row, where σ3/σ1 = 1
    assert two["k0"] == pytest.approx((400e3 + k0 * 400e3) / 800e3, rel=1e-9)
    assert two["constrained_modulus"] == pytest.approx(modulus, rel=1e-9)
    assert "K0 = " in stage_line(two) and "(oedometer, loading)" in stage_line(two)


def test_critical_state_is_steady_only_where_the_end_is():
    e1 = np.linspace(0, 0.3, 301)
    q = 300e3 * (1 - np.exp(-e1 / 0.02))  # levels off long before 30 %
    s3 = np.full_like(e1, 200e3)
    ev = -0.05 * (1 - np.exp(-e1 / 0.03))
    piece = dict(axial_strain=e1, volumetric_strain=ev, stress_axial=s3 + q, sigma3=s3, void_ratio=0.7 - ev)
    log = [dict(number=1, type="drained", name="1: drained", end_reason="axial strain", direction=1.0)]
    cs = critical_state(history(piece), log)
    m = 300e3 / (200e3 + 100e3)
    assert cs["reached"] and cs["stress_ratio"] == pytest.approx(m, rel=1e-6)
    assert cs["friction_deg"] == pytest.approx(math.degrees(math.asin(3 * m / (6 + m))), rel=1e-6)
    cut = {k: v[:60] for k, v in piece.items()}  # stopped at 6 %: q still rises
    assert not critical_state(history(cut), log)["reached"]


def test_critical_state_line_recovers_its_constants():
    m, gamma, lam = 0.9, 0.95, 0.03
    points = [dict(p=p, q=m * p, void_ratio=gamma - lam * math.log(p / 1e3)) for p in (100e3, 200e3, 400e3)]
    fit = fit_critical_state_line(points)
    assert fit["stress_ratio"] == pytest.approx(m) and fit["gamma"] == pytest.approx(gamma)
    assert fit["lambda_"] == pytest.approx(lam) and fit["points"] == 3
    assert fit_critical_state_line(points[:1]) is None
