"""Macro analysis on synthetic curves with known answers."""

import math

import numpy as np
import pytest

from granulab.analysis.macro import band_angles, macro_results, mobilized_friction, windowed_slopes


def synthetic(e_mod=50e6, eps_yield=0.01, sigma3=200e3, k_dil=0.6, eps_dil=0.02, n=400, noise=0.0, seed=0):
    """q = E·ε up to ε_y, then a plateau; εv = ε/4 (contraction) up to ε_d, then dilation at
    slope −k: dεv/dε1 = −k, so sin ψ = k/(2 + k)."""
    e1 = np.linspace(0, 0.1, n)
    q = np.where(e1 < eps_yield, e_mod * e1, e_mod * eps_yield)
    ev = np.where(e1 < eps_dil, e1 / 4, eps_dil / 4 - k_dil * (e1 - eps_dil))
    if noise:
        q = q + np.random.default_rng(seed).normal(0, noise, n)
    return e1, ev, sigma3 + q, np.full(n, sigma3)


def test_linear_then_plateau():
    e1, ev, s1, s3 = synthetic()
    r = macro_results(e1, ev, s1, s3)
    assert r["e_modulus"] == pytest.approx(50e6, rel=1e-9)
    q_peak = 50e6 * 0.01
    assert r["peak_q"] == pytest.approx(q_peak, rel=1e-12)
    assert r["peak_friction_deg"] == pytest.approx(math.degrees(math.asin(q_peak / (q_peak + 400e3))), rel=1e-12)
    assert r["dilatancy_deg"] == pytest.approx(math.degrees(math.asin(0.6 / 2.6)), rel=1e-9)
    # yield: where the windowed slope has fallen below E/2, within one window of the kink
    assert abs(r["yield_strain"] - 0.01) <= 0.0025 + 1e-12
    assert r["mohr_coulomb_deg"] == pytest.approx(45 + r["peak_friction_deg"] / 2)
    assert r["roscoe_deg"] == pytest.approx(45 + r["dilatancy_deg"] / 2)
    assert r["arthur_deg"] == pytest.approx(45 + (r["peak_friction_deg"] + r["dilatancy_deg"]) / 4)


def test_a_peak_is_reached_only_where_q_falls_or_levels_before_the_end():
    e1 = np.linspace(0, 0.1, 400)
    s3 = np.full_like(e1, 200e3)
    rising = 200e3 + 1e5 * np.tanh(e1 / 0.05)  # still rising at ε1 = 10 %
    r = macro_results(e1, 0 * e1, rising, s3)
    assert r["peak_reached"] is False and r["peak_strain"] == pytest.approx(0.1)
    peaked = 200e3 + 1e5 * (e1 / 0.03) * np.exp(1 - e1 / 0.03)  # a peak at 3 %, softening after it
    r = macro_results(e1, 0 * e1, peaked, s3)
    assert r["peak_reached"] is True and r["peak_strain"] == pytest.approx(0.03, abs=3e-4)
    e1, ev, s1, s3 = synthetic()  # a plateau from 1 %: its start is the peak
    assert macro_results(e1, ev, s1, s3)["peak_reached"] is True


def test_noise_does_not_bias_the_modulus_much():
    e1, ev, s1, s3 = synthetic(noise=2e3, n=1000, eps_yield=0.02)
    r = macro_results(e1, ev, s1, s3)
    assert r["e_modulus"] == pytest.approx(50e6, rel=0.05)


def test_contractant_sample_has_negative_dilatancy_angle():
    e1 = np.linspace(0, 0.1, 200)
    ev = 0.3 * e1  # compression all along: dεv/dε1 = 0.3
    s1 = 200e3 + 1e5 * np.tanh(e1 / 0.02)
    r = macro_results(e1, ev, s1, np.full_like(e1, 200e3))
    assert r["dilatancy_deg"] == pytest.approx(math.degrees(math.asin(-0.3 / 1.7)), rel=1e-9)


def test_helpers():
    assert mobilized_friction(300e3, 100e3) == pytest.approx(30.0)
    x = np.linspace(0, 1, 11)
    slopes = windowed_slopes(x, 3 * x + 1, 0.25)
    assert np.allclose(slopes[2:-2], 3.0) and np.all(np.isnan(slopes[[0, 1, -2, -1]]))  # windows must fit
    assert band_angles(30.0, 10.0) == {"mohr_coulomb_deg": 60.0, "roscoe_deg": 50.0, "arthur_deg": 55.0}
    r = macro_results([0.0], [0.0], [1.0], [1.0])
    assert math.isnan(r["peak_friction_deg"])
