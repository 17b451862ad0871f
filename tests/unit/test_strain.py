"""Delaunay strain: exact for affine deformations."""

import numpy as np
import pytest

from granulab.analysis.strain import StrainField, deviatoric_strain


def test_affine_deformation_gives_the_imposed_strain_everywhere():
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 0.1, (600, 3))
    A = np.eye(3) + np.array([[0.01, 0.004, -0.002], [0.001, -0.006, 0.003], [0.002, -0.001, -0.02]])
    x = X @ A.T + np.array([0.3, -0.1, 0.05])
    f = StrainField().compute(X, x)
    expected = -(0.5 * (A + A.T) - np.eye(3))
    assert len(f.tetrahedra) > 1000
    assert np.max(np.abs(f.gradient - A)) < 1e-10
    assert np.max(np.abs(f.strain - expected)) < 1e-10
    inside = np.isfinite(f.point_shear)
    assert inside.mean() > 0.95
    assert np.max(np.abs(f.point_strain[inside] - expected)) < 1e-10
    assert np.allclose(f.point_volumetric[inside], np.trace(expected), atol=1e-10)


def test_triaxial_compression_convention():
    e1, e3 = 0.02, -0.005  # compression positive: axial shortening, lateral bulging
    strain = np.diag([e3, e3, e1])
    assert deviatoric_strain(strain) == pytest.approx(2 / 3 * (e1 - e3), rel=1e-12)
    X = np.random.default_rng(0).uniform(0, 1, (200, 3))
    x = X * np.array([1 - e3, 1 - e3, 1 - e1])
    f = StrainField().compute(X, x)
    assert np.allclose(f.strain, strain, atol=1e-12)
