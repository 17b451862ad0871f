"""Local strain field from a Delaunay tessellation of particle centres (scipy.spatial.Delaunay).

Each tetrahedron with reference vertices X0..X3 and current vertices x0..x3 deforms by the
constant gradient F that maps its edges, [x1 − x0, x2 − x0, x3 − x0] = F·[X1 − X0, X2 − X0, X3 − X0].
The strain of the tetrahedron is the small-strain tensor with compression positive (the sign
convention of soil mechanics and of the rest of granulab):

    ε = −(½·(F + Fᵀ) − I)

Incremental strain: the reference is the previous snapshot; cumulative: the start of the test.
The deviatoric (shear) strain is ε_q = sqrt(2/3 · e:e) with e = ε − tr(ε)/3·I, which is
2/3·(ε1 − ε3) in triaxial compression. Values on particles are the volume-weighted means over
the tetrahedra that share the particle. Flat tetrahedra (volume below ``min_quality`` of the
regular one of the same mean edge, at the hull mostly) are left out.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay


class StrainField:
    """Strain of a tessellation between two configurations of the same points.

    ``compute(reference, current)`` → self; results: ``tetrahedra`` (T, 4), ``gradient`` (T, 3, 3),
    ``strain`` (T, 3, 3), ``volume`` (T,) reference volumes, and per point ``point_strain`` (N, 3, 3),
    ``point_shear`` (N,), ``point_volumetric`` (N,) (NaN for points in no kept tetrahedron).
    """

    def __init__(self, min_quality: float = 0.02):
        self.min_quality = min_quality

    def compute(self, reference: np.ndarray, current: np.ndarray, tetrahedra: np.ndarray | None = None) -> "StrainField":
        X = np.asarray(reference, dtype=np.float64)
        x = np.asarray(current, dtype=np.float64)
        if tetrahedra is None:
            tetrahedra = Delaunay(X).simplices
        tet = np.asarray(tetrahedra, dtype=np.int64)
        dX = np.stack([X[tet[:, k]] - X[tet[:, 0]] for k in (1, 2, 3)], axis=2)  # (T, 3, 3), edges as columns
        dx = np.stack([x[tet[:, k]] - x[tet[:, 0]] for k in (1, 2, 3)], axis=2)
        volume = np.abs(np.linalg.det(dX)) / 6.0
        edges = np.linalg.norm(dX, axis=1).mean(axis=1)
        regular = edges ** 3 / (6.0 * np.sqrt(2.0))
        keep = volume > self.min_quality * regular
        tet, dX, dx, volume = tet[keep], dX[keep], dx[keep], volume[keep]
        F = dx @ _inverse3(dX)
        eye = np.eye(3)
        strain = -(0.5 * (F + np.transpose(F, (0, 2, 1))) - eye)
        self.tetrahedra, self.gradient, self.strain, self.volume = tet, F, strain, volume
        n = X.shape[0]
        owner = tet.reshape(-1)  # each tetrahedron's value goes to its four vertices
        weight = np.bincount(owner, weights=np.repeat(volume, 4), minlength=n)
        weighted = (volume[:, None] * strain.reshape(-1, 9)).repeat(4, axis=0)
        acc = np.stack([np.bincount(owner, weights=weighted[:, c], minlength=n) for c in range(9)], axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.point_strain = (acc / weight[:, None]).reshape(n, 3, 3)
        self.point_volumetric = np.trace(self.point_strain, axis1=1, axis2=2)
        self.point_shear = deviatoric_strain(self.point_strain)
        return self


def deviatoric_strain(strain: np.ndarray) -> np.ndarray:
    """ε_q = sqrt(2/3 · e:e) of strain tensors (..., 3, 3), e the deviatoric part."""
    tr = np.trace(strain, axis1=-2, axis2=-1)
    dev = strain - tr[..., None, None] / 3.0 * np.eye(3)
    return np.sqrt(2.0 / 3.0 * np.sum(dev * dev, axis=(-2, -1)))


def _inverse3(m: np.ndarray) -> np.ndarray:
    """Inverses of 3 × 3 matrices (..., 3, 3) by cofactors (faster than a general solver here)."""
    a, b, c = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    d, e, f = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    g, h, i = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    co = np.stack([np.stack([e * i - f * h, c * h - b * i, b * f - c * e], -1),
                   np.stack([f * g - d * i, a * i - c * g, c * d - a * f], -1),
                   np.stack([d * h - e * g, b * g - a * h, a * e - b * d], -1)], -2)
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return co / det[..., None, None]
