"""Grading curves: sieve curves reproduced by samples, characteristic sizes by hand, the
mass–number conversion against a sieve analysis of a large sample, named distributions."""

import math

import numpy as np
import pytest

from granulab.errors import SpecError
from granulab.grading import GradingCurve, characteristic_sizes, measured_passing

MM = 1e-3
SIEVES = np.array([0.1, 0.2, 0.3, 0.5, 0.8]) * MM     # a fine uniform sand
PASSING = np.array([0.0, 10.0, 40.0, 85.0, 100.0])    # % passing by mass


@pytest.mark.parametrize("basis", ["mass", "number"])
@pytest.mark.parametrize("interpolation", ["log", "linear"])
def test_a_sieve_curve_is_reproduced_within_two_percent_at_every_sieve(basis, interpolation):
    curve = GradingCurve.sieve(SIEVES, PASSING, basis=basis, interpolation=interpolation)
    sizes = curve.sample(20_000, np.random.default_rng(1))
    assert len(sizes) == 20_000 and sizes.min() >= SIEVES[0] and sizes.max() <= SIEVES[-1]
    assert np.max(np.abs(measured_passing(sizes, SIEVES, basis) - PASSING / 100)) < 0.02
    # by number the stratified sample is within one particle of the curve
    by_number = curve.passing_at(SIEVES, "number")
    assert np.max(np.abs(measured_passing(sizes, SIEVES, "number") - by_number)) <= 1 / 20_000 + 1e-12


def test_characteristic_sizes_by_hand():
    """Log interpolation between sieves: d_p = d_k·(d_k+1/d_k)^((p − P_k)/(P_k+1 − P_k))."""
    curve = GradingCurve.sieve(SIEVES, PASSING)

    def by_hand(p, k):
        d0, d1, p0, p1 = SIEVES[k], SIEVES[k + 1], PASSING[k], PASSING[k + 1]
        return d0 * (d1 / d0) ** ((p - p0) / (p1 - p0))

    d10, d30, d50, d60 = by_hand(10, 1), by_hand(30, 1), by_hand(50, 2), by_hand(60, 2)
    assert d10 == pytest.approx(0.2 * MM, rel=1e-12)
    assert curve.d10 == pytest.approx(d10, rel=1e-12) and curve.d30 == pytest.approx(d30, rel=1e-12)
    assert curve.d50 == pytest.approx(d50, rel=1e-12) and curve.d60 == pytest.approx(d60, rel=1e-12)
    assert curve.cu == pytest.approx(d60 / d10, rel=1e-12)
    assert curve.cc == pytest.approx(d30 ** 2 / (d10 * d60), rel=1e-12)
    assert (curve.cu, curve.cc) == pytest.approx((1.8824, 0.9122), abs=1e-4)  # the numbers, worked out once
    # and the sample's own, from its sieve analysis
    measured = characteristic_sizes(curve.sample(20_000, np.random.default_rng(2)))
    assert measured["d50"] == pytest.approx(d50, rel=0.01) and measured["cu"] == pytest.approx(d60 / d10, rel=0.02)


@pytest.mark.parametrize("interpolation", ["log", "linear"])
def test_mass_and_number_curves_agree_with_a_large_sample(interpolation):
    """A curve by number, its mass-passing curve (computed in closed form) against a sieve
    analysis of 400,000 sizes drawn from it; and passing_at and size_at are each other's inverse."""
    curve = GradingCurve.sieve(SIEVES, PASSING, basis="number", interpolation=interpolation)
    sizes = curve.sample(400_000, np.random.default_rng(3))
    probe = np.geomspace(SIEVES[0] * 1.01, SIEVES[-1] * 0.99, 23)
    assert np.max(np.abs(measured_passing(sizes, probe, "mass") - curve.passing_at(probe, "mass"))) < 0.003
    for basis in ("mass", "number"):
        assert np.allclose(curve.size_at(curve.passing_at(probe, basis), basis), probe, rtol=1e-9)
    # the mean particle volume by number, against the sample's
    assert curve.mean_volume() == pytest.approx(math.pi / 6 * np.mean(sizes ** 3), rel=1e-3)
    mass_curve = GradingCurve.sieve(SIEVES, PASSING, basis="mass", interpolation=interpolation)
    drawn = mass_curve.sample(400_000, np.random.default_rng(4))
    assert mass_curve.mean_volume() == pytest.approx(math.pi / 6 * np.mean(drawn ** 3), rel=1e-3)


def test_uniform_curve_is_the_clouds_sizes():
    d0, d1 = 2 * 0.0022 * 0.6, 2 * 0.0022 * 1.4  # r_mean·(1 ± 0.4), the clouds' default
    curve = GradingCurve.uniform(d0, d1)
    sizes = curve.sample(10_000, np.random.default_rng(5))
    assert np.mean(sizes) == pytest.approx(0.5 * (d0 + d1), rel=1e-4)
    assert curve.mean_volume() == pytest.approx(math.pi / 6 * (d1 ** 4 - d0 ** 4) / (4 * (d1 - d0)), rel=1e-12)
    assert curve.count_for(1000 * curve.mean_volume()) == 1000


def test_named_distributions_have_their_defining_sizes():
    ln = GradingCurve.lognormal(d50=0.3 * MM, sigma=0.4)
    assert ln.d50 == pytest.approx(0.3 * MM, rel=1e-6)
    assert ln.d(84.13) == pytest.approx(0.3 * MM * math.exp(0.4), rel=2e-3)  # one standard deviation up
    rr = GradingCurve.rosin_rammler(d63=0.4 * MM, n=3.0)
    assert rr.passing_at(0.4 * MM, "mass")[0] == pytest.approx(1 - math.exp(-1), abs=1e-3)
    assert rr.d50 == pytest.approx(0.4 * MM * math.log(2) ** (1 / 3), rel=2e-3)


def test_scaling_and_cutting_the_fines():
    curve = GradingCurve.sieve(SIEVES, PASSING)
    big = curve.scaled(10.0)
    assert big.d50 == pytest.approx(10 * curve.d50, rel=1e-12) and big.cu == pytest.approx(curve.cu, rel=1e-12)
    cut, lost = curve.without_fines(0.15 * MM)
    assert lost == pytest.approx(curve.passing_at(0.15 * MM, "mass")[0], rel=1e-12) and 0 < lost < 0.1
    assert cut.passing_at(0.15 * MM)[0] == 0.0 and cut.sizes[0] == 0.15 * MM
    # above the cut the curve keeps its shape: P' = (P − lost)/(1 − lost)
    assert cut.passing_at(0.5 * MM)[0] == pytest.approx((0.85 - lost) / (1 - lost), rel=1e-12)
    finest, lost = curve.without_finest(0.2)  # the finest 20 % of the mass
    assert lost == pytest.approx(0.2, rel=1e-12) and finest.sizes[0] == pytest.approx(curve.d(20), rel=1e-12)


@pytest.mark.parametrize("sizes, passing, key", [
    ([0.2e-3, 0.1e-3], [0, 100], "sieves"),              # not increasing
    ([0.1e-3, 0.2e-3], [0, 90], "percent_passing"),      # not 100 at the top
    ([0.1e-3, 0.2e-3, 0.3e-3], [0, 60, 50], "percent_passing"),  # decreasing
    ([0.0, 0.2e-3], [0, 100], "sieves"),                 # a zero size
])
def test_bad_curves_are_refused_with_their_key(sizes, passing, key):
    with pytest.raises(SpecError) as err:
        GradingCurve.sieve(sizes, passing)
    assert err.value.key == key and str(err.value).startswith(f"{key} = ")


def test_discrete_sizes_with_fractions():
    """Discrete sizes: the curve steps at each size; a sample holds exactly those sizes in the
    number shares the mass shares give, n_k ∝ m_k/d_k³, to within one particle."""
    sizes, percent = [1e-3, 2e-3, 4e-3], [20.0, 30.0, 50.0]
    curve = GradingCurve.discrete(sizes, percent)
    np.testing.assert_allclose(curve.passing_at([0.9e-3, 1e-3, 1.9e-3, 2e-3, 3.9e-3, 4e-3]),
                               [0, 0.2, 0.2, 0.5, 0.5, 1.0], atol=1e-15)
    assert (curve.d10, curve.d30, curve.d50, curve.d60) == (1e-3, 2e-3, 2e-3, 4e-3)
    assert curve.cu == 4.0 and curve.cc == pytest.approx(1.0)
    count = 20_000
    drawn = curve.sample(count, np.random.default_rng(5))
    values, counts = np.unique(drawn, return_counts=True)
    np.testing.assert_array_equal(values, sizes)
    number = np.array(percent) / np.array(sizes) ** 3
    assert np.all(np.abs(counts - count * number / number.sum()) <= 1)
    np.testing.assert_allclose(measured_passing(drawn, sizes), [0.2, 0.5, 1.0], atol=2e-3)
    # mean volume by number: the mass over the count, π/6 / Σ (f_k/d_k³) for mass fractions f_k
    assert curve.mean_volume() == pytest.approx(math.pi / 6 * 100.0 / number.sum(), rel=1e-12)
    by_number = GradingCurve.discrete(sizes, percent, basis="number")
    assert by_number.mean_volume() == pytest.approx(math.pi / 6 * np.dot(percent, np.array(sizes) ** 3) / 100.0,
                                                    rel=1e-12)
    with pytest.raises(SpecError) as err:
        GradingCurve.discrete(sizes, [20.0, 30.0, 40.0])
    assert err.value.key == "percent"
