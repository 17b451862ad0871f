"""Grading curves: the particle size distribution of a sample, its characteristic sizes, and
particle sizes drawn from it.

A grading curve is the fraction passing P(d) [-] of particles of size (diameter) at most d [m],
by mass or by number. It is given at sieve sizes d_0 < … < d_K with P(d_0) ≥ 0 and P(d_K) = 1 and
interpolated between two sieves linearly in log d (``"log"``, the usual semi-log plot) or in d
(``"linear"``), or not at all (``"step"``: discrete sizes, the fraction ΔP_k sits at d_k+1); nothing
passes below d_0 (the fraction P(d_0) sits at d_0). For particles of one
density the mass of a particle is ∝ d³, so the fraction of one basis carried by the sizes
[d_k, d] of the other basis is, with s = 3 (number → mass), −3 (mass → number) or 0 (the same
basis) and ΔP_k = P(d_k+1) − P(d_k):

    log:     W_k(d) = ΔP_k / ln(d_k+1/d_k) · (d^s − d_k^s) / s        (ln(d/d_k) for s = 0)
    linear:  W_k(d) = ΔP_k / (d_k+1 − d_k) · (d^(s+1) − d_k^(s+1)) / (s + 1)
    step:    W_k(d) = ΔP_k · d_k+1^s where d ≥ d_k+1, else 0

and P_other(d) = (Σ of W over the sieves below d) / (Σ of all W). The inverse, the size d_p at
a fraction passing p, solves the same equations for d. Geotechnical sizes are by mass: d10, d30,
d50, d60 (d_p at p = 10 %, …), the coefficient of uniformity Cu = d60/d10 and of curvature
Cc = d30²/(d10·d60).

Particle sizes are drawn by number with stratified sampling: the n sizes are d at the number
fractions (i + u_i)/n, u_i uniform in [0, 1), shuffled; a finite sample then follows the curve
to within one particle at every sieve, by number and, the few largest particles included, by
mass.

    curve = GradingCurve.sieve([0.1e-3, 0.2e-3, 0.5e-3, 1e-3], [0, 30, 80, 100])   # % passing by mass
    curve.d50, curve.cu, curve.cc
    sizes = curve.sample(20_000, np.random.default_rng(1))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import SpecError

BASES = ("mass", "number")
INTERPOLATIONS = ("log", "linear", "step")
SPHERE_VOLUME = math.pi / 6.0  # volume of a sphere of diameter d is SPHERE_VOLUME·d³


def _exponent(source: str, target: str) -> int:
    """s of the module doc: the power of d that turns a ``source`` fraction into a ``target`` one."""
    return 0 if source == target else (3 if source == "number" else -3)


@dataclass(frozen=True, eq=False)
class GradingCurve:
    """A grading curve given at sieve sizes (see the module doc)."""

    sizes: np.ndarray            # (K + 1,) sieve sizes d_k, increasing [m]
    passing: np.ndarray          # (K + 1,) fraction passing P(d_k) by ``basis``, non-decreasing, last 1 [-]
    basis: str = "mass"          # "mass" or "number"
    interpolation: str = "log"   # "log" or "linear"

    # --- making one -------------------------------------------------------------------------------

    @classmethod
    def sieve(cls, sieves, percent_passing, basis: str = "mass", interpolation: str = "log") -> "GradingCurve":
        """A sieve curve: sieve sizes [m] and the percent passing each (0–100, the last 100)."""
        sizes = np.asarray(sieves, dtype=np.float64)
        passing = np.asarray(percent_passing, dtype=np.float64) / 100.0
        if basis not in BASES:
            raise SpecError("basis", basis, "'mass' or 'number'")
        if interpolation not in INTERPOLATIONS:
            raise SpecError("interpolation", interpolation, "'log', 'linear' or 'step'")
        if sizes.ndim != 1 or sizes.shape != passing.shape or len(sizes) < 2:
            raise SpecError("sieves", sizes.tolist(), "at least two sieve sizes, one percent passing for each")
        if not (np.all(np.isfinite(sizes)) and sizes[0] > 0 and np.all(np.diff(sizes) > 0)):
            raise SpecError("sieves", sizes.tolist(), "finite sizes greater than 0 m, increasing")
        if not (np.all(np.isfinite(passing)) and passing[0] >= 0 and np.all(np.diff(passing) >= 0)):
            raise SpecError("percent_passing", (100 * passing).tolist(), "from 0 to 100 %, never decreasing")
        if not math.isclose(passing[-1], 1.0, abs_tol=1e-12):
            raise SpecError("percent_passing", (100 * passing).tolist(), "100 % passing the largest sieve")
        passing = passing.copy()
        passing[-1] = 1.0
        return cls(sizes, passing, basis, interpolation)

    @classmethod
    def discrete(cls, sizes, percent, basis: str = "mass") -> "GradingCurve":
        """Discrete sizes [m] (at least two, increasing) with the percent of the mass or number at
        each (> 0, summing to 100)."""
        sizes = np.asarray(sizes, dtype=np.float64)
        share = np.asarray(percent, dtype=np.float64)
        if sizes.ndim != 1 or sizes.shape != share.shape or len(sizes) < 2:
            raise SpecError("sizes", sizes.tolist(), "at least two sizes, one percent for each")
        if not (np.all(np.isfinite(share)) and np.all(share > 0) and math.isclose(share.sum(), 100.0, abs_tol=1e-9)):
            raise SpecError("percent", share.tolist(), "a share greater than 0 % at each size, 100 % in all")
        return cls.sieve(sizes, np.cumsum(share), basis=basis, interpolation="step")

    @classmethod
    def uniform(cls, d_min: float, d_max: float) -> "GradingCurve":
        """Sizes uniform by number in [d_min, d_max] [m] (granulab's cloud of r_mean·(1 ± fuzz))."""
        return cls.sieve([d_min, d_max], [0.0, 100.0], basis="number", interpolation="linear")

    @classmethod
    def lognormal(cls, d50: float, sigma: float, basis: str = "mass", tail: float = 1e-4,
                  points: int = 200) -> "GradingCurve":
        """ln d normal with median ``d50`` [m] and standard deviation ``sigma`` [-] by ``basis``,
        cut at the fractions ``tail`` and 1 − tail, tabulated at ``points`` log-spaced sizes."""
        from scipy.stats import norm

        if not sigma > 0:
            raise SpecError("sigma", sigma, "a standard deviation of ln d greater than 0")
        z = norm.ppf([tail, 1.0 - tail])
        sizes = d50 * np.exp(sigma * np.linspace(z[0], z[1], points))
        passing = (norm.cdf(np.log(sizes / d50) / sigma) - tail) / (1.0 - 2.0 * tail)
        return cls.sieve(sizes, 100.0 * passing, basis=basis, interpolation="log")

    @classmethod
    def rosin_rammler(cls, d63: float, n: float, basis: str = "mass", tail: float = 1e-4,
                      points: int = 200) -> "GradingCurve":
        """Rosin–Rammler (Weibull) P(d) = 1 − exp(−(d/d63)ⁿ) by ``basis`` (size d63 [m], where
        63.2 % passes, and uniformity n [-]), cut at ``tail`` and 1 − tail, tabulated at ``points``
        log-spaced sizes."""
        if not n > 0:
            raise SpecError("n", n, "a uniformity exponent greater than 0")
        lo, hi = d63 * (-math.log1p(-tail)) ** (1.0 / n), d63 * (-math.log(tail)) ** (1.0 / n)
        sizes = np.geomspace(lo, hi, points)
        passing = (-np.expm1(-(sizes / d63) ** n) - tail) / (1.0 - 2.0 * tail)
        return cls.sieve(sizes, 100.0 * np.clip(passing, 0.0, 1.0), basis=basis, interpolation="log")

    # --- the curve --------------------------------------------------------------------------------

    def _partial(self, k, x, s: int) -> np.ndarray:
        """W_k(x) of the module doc: the unnormalised fraction, of the basis s turns the curve's
        into, of the sizes [d_k, x] of interval(s) k (x within it)."""
        d0, d1, dp = self.sizes[k], self.sizes[k + 1], np.diff(self.passing)[k]
        if self.interpolation == "step":
            return np.where(x >= d1, dp * d1 ** s, 0.0)
        if self.interpolation == "log":
            return dp / np.log(d1 / d0) * (np.log(x / d0) if s == 0 else (x ** s - d0 ** s) / s)
        return dp / (d1 - d0) * (x ** (s + 1) - d0 ** (s + 1)) / (s + 1)

    def _cumulative(self, target: str) -> tuple[np.ndarray, int]:
        """The unnormalised ``target`` fraction passing each sieve (what passes d_0 sits at d_0),
        and the exponent s."""
        s = _exponent(self.basis, target)
        w = self._partial(np.arange(len(self.sizes) - 1), self.sizes[1:], s)
        start = float(self.passing[0]) * float(self.sizes[0]) ** s
        return start + np.concatenate([[0.0], np.cumsum(w)]), s

    def passing_at(self, d, basis: str | None = None) -> np.ndarray:
        """Fraction passing size(s) ``d`` [m] by ``basis`` (default the curve's own)."""
        d = np.atleast_1d(np.asarray(d, dtype=np.float64))
        cum, s = self._cumulative(basis or self.basis)
        k = np.clip(np.searchsorted(self.sizes, d, side="right") - 1, 0, len(self.sizes) - 2)
        x = np.clip(d, self.sizes[k], self.sizes[k + 1])
        out = (cum[k] + self._partial(k, x, s)) / cum[-1]
        return np.where(d < self.sizes[0], 0.0, np.where(d >= self.sizes[-1], 1.0, out))

    def size_at(self, p, basis: str | None = None) -> np.ndarray:
        """Size(s) [m] at the fraction(s) passing ``p`` (0–1) by ``basis`` (default the curve's
        own): the inverse of passing_at; the sizes where the curve is flat give the smallest."""
        p = np.atleast_1d(np.asarray(p, dtype=np.float64))
        cum, s = self._cumulative(basis or self.basis)
        start = cum[0]
        goal = np.clip(p, 0.0, 1.0) * cum[-1]
        k = np.clip(np.searchsorted(cum, goal, side="left") - 1, 0, len(self.sizes) - 2)
        rest = np.maximum(goal - cum[k], 0.0)
        d0, d1, dp = self.sizes[k], self.sizes[k + 1], np.diff(self.passing)[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.interpolation == "step":  # the discrete size the fraction is reached at
                d = d1
            elif self.interpolation == "log":
                scale = np.log(d1 / d0) / dp
                d = d0 * np.exp(rest * scale) if s == 0 else (d0 ** s + s * rest * scale) ** (1.0 / s)
            else:
                scale = (d1 - d0) / dp
                d = (d0 ** (s + 1) + (s + 1) * rest * scale) ** (1.0 / (s + 1))
        d = np.where(dp > 0, np.clip(d, d0, d1), d0)
        return np.where(goal <= start, self.sizes[0], d)

    def d(self, percent: float) -> float:
        """d_percent [m]: the size that ``percent`` % of the mass passes (d10, d50, …)."""
        return float(self.size_at(percent / 100.0, "mass")[0])

    @property
    def d10(self) -> float:
        return self.d(10)

    @property
    def d30(self) -> float:
        return self.d(30)

    @property
    def d50(self) -> float:
        return self.d(50)

    @property
    def d60(self) -> float:
        return self.d(60)

    @property
    def cu(self) -> float:
        """Coefficient of uniformity Cu = d60/d10 [-]."""
        return self.d60 / self.d10

    @property
    def cc(self) -> float:
        """Coefficient of curvature Cc = d30²/(d10·d60) [-]."""
        return self.d30 ** 2 / (self.d10 * self.d60)

    def mean_volume(self) -> float:
        """Mean particle volume by number, SPHERE_VOLUME·E_n[d³] [m³] (spheres of the sizes)."""
        if self.basis == "number":
            return SPHERE_VOLUME * float(self._cumulative("mass")[0][-1])
        return SPHERE_VOLUME / float(self._cumulative("number")[0][-1])  # E_n[d³] = 1 / E_m[d⁻³]

    def count_for(self, solid_volume: float) -> int:
        """Particles (spheres of the curve's sizes) that fill ``solid_volume`` [m³]: round(V / mean volume)."""
        return int(round(solid_volume / self.mean_volume()))

    # --- changing it ------------------------------------------------------------------------------

    def scaled(self, factor: float) -> "GradingCurve":
        """Every size × ``factor`` (an upscaled curve of the same shape)."""
        if not factor > 0:
            raise SpecError("scale", factor, "a factor greater than 0")
        return GradingCurve(self.sizes * factor, self.passing, self.basis, self.interpolation)

    def without_fines(self, below: float) -> tuple["GradingCurve", float]:
        """The curve without the sizes below ``below`` [m], renormalised, and the fraction of the
        mass that was cut [-]."""
        if not self.sizes[0] < below < self.sizes[-1]:
            raise SpecError("cut_below", below, f"a size between {self.sizes[0]:g} and {self.sizes[-1]:g} m")
        cut_mass = float(self.passing_at(below, "mass")[0])
        cut_own = float(self.passing_at(below)[0])
        keep = self.sizes > below
        sizes = np.concatenate([[below], self.sizes[keep]])
        passing = (np.concatenate([[cut_own], self.passing[keep]]) - cut_own) / (1.0 - cut_own)
        return GradingCurve(sizes, passing, self.basis, self.interpolation), cut_mass

    def without_finest(self, mass_fraction: float) -> tuple["GradingCurve", float]:
        """The curve without its finest ``mass_fraction`` of the mass (0–1), renormalised, and
        that fraction."""
        if not 0 < mass_fraction < 1:
            raise SpecError("cut_percent", 100 * mass_fraction, "a percentage of the mass between 0 and 100")
        return self.without_fines(float(self.size_at(mass_fraction, "mass")[0]))

    # --- particles --------------------------------------------------------------------------------

    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` particle sizes [m] drawn by number, stratified (see the module doc), shuffled."""
        u = (np.arange(count) + rng.random(count)) / count
        sizes = self.size_at(u, "number")
        return sizes[rng.permutation(count)]


def measured_passing(sizes, sieves, basis: str = "mass") -> np.ndarray:
    """The fraction of a set of particle sizes [m] passing each sieve [m], by mass (∝ d³) or by
    number: what a sieve analysis of the sample gives."""
    sizes = np.asarray(sizes, dtype=np.float64)
    weight = sizes ** 3 if basis == "mass" else np.ones_like(sizes)
    order = np.argsort(sizes)
    cum = np.concatenate([[0.0], np.cumsum(weight[order])])
    below = np.searchsorted(sizes[order], np.asarray(sieves, dtype=np.float64), side="right")
    return cum[below] / cum[-1]


def characteristic_sizes(sizes) -> dict:
    """d10, d30, d50, d60 [m] by mass, Cu and Cc of a set of particle sizes [m] (sizes where the
    measured mass-passing curve, linear between particles, reaches each fraction)."""
    sizes = np.sort(np.asarray(sizes, dtype=np.float64))
    mass = sizes ** 3
    passing = np.cumsum(mass) / np.sum(mass)
    d = {f"d{p}": float(np.interp(p / 100.0, passing, sizes)) for p in (10, 30, 50, 60)}
    d.update(cu=d["d60"] / d["d10"], cc=d["d30"] ** 2 / (d["d10"] * d["d60"]))
    return d
