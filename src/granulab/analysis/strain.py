"""Local strain field from a Delaunay tessellation of particle centres (analysis.delaunay).

Each tetrahedron with reference vertices X0..X3 and current vertices x0..x3 deforms by the
constant gradient F that maps its edges, [x1 − x0, x2 − x0, x3 − x0] = F·[X1 − X0, X2 − X0, X3 − X0].
The strain of the tetrahedron is the small-strain tensor with compression positive (the sign
convention of soil mechanics and of the rest of granulab):

    ε = −(½·(F + Fᵀ) − I)

Incremental strain: the reference is the previous snapshot; cumulative: the start of the test.
The deviatoric (shear) strain is ε_q = sqrt(2/3 · e:e) with e = ε − tr(ε)/3·I, which is
2/3·(ε1 − ε3) in triaxial compression. Values on particles are the volume-weighted means over
the tetrahedra that share the particle. Flat tetrahedra (reference volume below ``min_quality``
of the regular one with the same mean edge length, over its six edges; at the hull mostly) are
left out. The points are the particles' centres; for clumps, the bodies' centres of mass
(analysis.snapshot.Snapshot.bodies), each member then carries its body's strain.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _strain_kernel(X, x, tet, min_quality, per_tet):
    """Per tetrahedron (with ``per_tet``, else arrays of length 1): kept (not flat), F, ε,
    reference volume; per point: Σ V·ε and Σ V."""
    t_count = tet.shape[0]
    n = X.shape[0]
    m = t_count if per_tet else 1
    keep = np.zeros(m, dtype=np.bool_)
    F = np.zeros((m, 3, 3))
    eps = np.zeros((m, 3, 3))
    vol = np.zeros(m)
    f = np.empty((3, 3))
    e3 = np.empty((3, 3))
    acc = np.zeros((n, 3, 3))
    weight = np.zeros(n)
    dX = np.empty((3, 3))
    dx = np.empty((3, 3))
    inv = np.empty((3, 3))
    c_reg = 1.0 / (6.0 * math.sqrt(2.0))
    for t in range(t_count):
        i0 = tet[t, 0]
        for k in range(3):  # edges from vertex 0 as columns
            ik = tet[t, k + 1]
            for a in range(3):
                dX[a, k] = X[ik, a] - X[i0, a]
                dx[a, k] = x[ik, a] - x[i0, a]
        a_, b_, c_ = dX[0, 0], dX[0, 1], dX[0, 2]
        d_, e_, f_ = dX[1, 0], dX[1, 1], dX[1, 2]
        g_, h_, i_ = dX[2, 0], dX[2, 1], dX[2, 2]
        c00, c01, c02 = e_ * i_ - f_ * h_, c_ * h_ - b_ * i_, b_ * f_ - c_ * e_
        c10, c11, c12 = f_ * g_ - d_ * i_, a_ * i_ - c_ * g_, c_ * d_ - a_ * f_
        c20, c21, c22 = d_ * h_ - e_ * g_, b_ * g_ - a_ * h_, a_ * e_ - b_ * d_
        det = a_ * c00 + b_ * c10 + c_ * c20
        v = abs(det) / 6.0
        # mean of the six edge lengths
        edge = 0.0
        for k in range(3):
            edge += math.sqrt(dX[0, k] ** 2 + dX[1, k] ** 2 + dX[2, k] ** 2)
        for k0, k1 in ((0, 1), (0, 2), (1, 2)):
            edge += math.sqrt((dX[0, k1] - dX[0, k0]) ** 2 + (dX[1, k1] - dX[1, k0]) ** 2
                              + (dX[2, k1] - dX[2, k0]) ** 2)
        edge /= 6.0
        if not v > min_quality * c_reg * edge ** 3:
            continue
        inv[0, 0], inv[0, 1], inv[0, 2] = c00 / det, c01 / det, c02 / det
        inv[1, 0], inv[1, 1], inv[1, 2] = c10 / det, c11 / det, c12 / det
        inv[2, 0], inv[2, 1], inv[2, 2] = c20 / det, c21 / det, c22 / det
        for a in range(3):
            for b in range(3):
                s = 0.0
                for k in range(3):
                    s += dx[a, k] * inv[k, b]
                f[a, b] = s
        for a in range(3):
            for b in range(3):
                e = -0.5 * (f[a, b] + f[b, a])
                if a == b:
                    e += 1.0
                e3[a, b] = e
        if per_tet:
            keep[t] = True
            vol[t] = v
            F[t] = f
            eps[t] = e3
        for k in range(4):
            p = tet[t, k]
            weight[p] += v
            for a in range(3):
                for b in range(3):
                    acc[p, a, b] += v * e3[a, b]
    return keep, F, eps, vol, acc, weight


class StrainField:
    """Strain of a tessellation between two configurations of the same points.

    ``compute(reference, current)`` → self; results: ``tetrahedra`` (T, 4), ``gradient`` (T, 3, 3),
    ``strain`` (T, 3, 3), ``volume`` (T,) reference volumes of the kept tetrahedra, and per point
    ``point_strain`` (N, 3, 3), ``point_shear`` (N,), ``point_volumetric`` (N,) (NaN for points in
    no kept tetrahedron).
    """

    def __init__(self, min_quality: float = 0.02):
        self.min_quality = min_quality

    def compute(self, reference: np.ndarray, current: np.ndarray, tetrahedra: np.ndarray | None = None,
                per_tetrahedron: bool = True) -> "StrainField":
        """The strain from ``reference`` to ``current`` (N, 3) on ``tetrahedra`` (default: the
        Delaunay tessellation of the reference); without ``per_tetrahedron`` only the point
        values are kept (faster)."""
        X = np.ascontiguousarray(reference, dtype=np.float64)
        x = np.ascontiguousarray(current, dtype=np.float64)
        if tetrahedra is None:
            from .delaunay import delaunay

            tetrahedra = delaunay(X)
        tet = np.ascontiguousarray(tetrahedra, dtype=np.int64)
        keep, F, strain, volume, acc, weight = _strain_kernel(X, x, tet, float(self.min_quality), per_tetrahedron)
        if per_tetrahedron:
            self.tetrahedra, self.gradient, self.strain, self.volume = tet[keep], F[keep], strain[keep], volume[keep]
        else:
            self.tetrahedra = self.gradient = self.strain = self.volume = None
        with np.errstate(invalid="ignore", divide="ignore"):
            self.point_strain = acc / weight[:, None, None]
        self.point_volumetric = np.trace(self.point_strain, axis1=1, axis2=2)
        self.point_shear = deviatoric_strain(self.point_strain)
        return self


def deviatoric_strain(strain: np.ndarray) -> np.ndarray:
    """ε_q = sqrt(2/3 · e:e) of strain tensors (..., 3, 3), e the deviatoric part."""
    tr = np.trace(strain, axis1=-2, axis2=-1)
    dev = strain - tr[..., None, None] / 3.0 * np.eye(3)
    return np.sqrt(2.0 / 3.0 * np.sum(dev * dev, axis=(-2, -1)))
