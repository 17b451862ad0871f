"""The numba Delaunay tessellation against scipy's Qhull."""

import numpy as np
import pytest

from granulab.analysis.delaunay import delaunay


def signed_volumes(x, tets):
    a = x[tets[:, 0]]
    return np.einsum("ij,ij->i", x[tets[:, 1]] - a, np.cross(x[tets[:, 2]] - a, x[tets[:, 3]] - a)) / 6.0


def as_set(tets):
    return set(map(tuple, np.sort(tets, axis=1)))


def quality(x, tets):
    """Volume over that of the regular tetrahedron of the same mean edge length."""
    edges = [np.linalg.norm(x[tets[:, i]] - x[tets[:, j]], axis=1) for i in range(4) for j in range(i + 1, 4)]
    mean = np.mean(edges, axis=0)
    return np.abs(signed_volumes(x, tets)) / (mean ** 3 / (6 * np.sqrt(2)))


@pytest.mark.parametrize("seed", [0, 1])
def test_same_tetrahedra_as_qhull_less_the_flattest_hull_ones(seed):
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 0.1, (3000, 3)) * np.array([1.0, 1.0, 2.0])
    ours = delaunay(x)
    ref = Delaunay(x).simplices
    assert np.all(signed_volumes(x, ours) > 0)  # positively oriented
    assert as_set(ours) <= as_set(ref)
    missing = np.array(sorted(as_set(ref) - as_set(ours)), dtype=np.int64).reshape(-1, 4)
    assert len(missing) < 0.002 * len(ref)
    assert np.all(quality(x, missing) < 0.02)  # only slivers the strain field leaves out anyway
    # the tessellation fills the hull but for those slivers
    from scipy.spatial import ConvexHull

    hull = ConvexHull(x).volume
    assert signed_volumes(x, ours).sum() == pytest.approx(hull, rel=1e-3)


def test_degenerate_input_falls_back_to_qhull_and_still_fills_the_box():
    idx = np.stack(np.meshgrid(*[np.arange(6)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    tets = delaunay(idx)  # a lattice: every cube's eight corners on one sphere
    v = signed_volumes(idx, tets)
    assert np.all(v >= 0)
    assert v.sum() == pytest.approx(5.0 ** 3, rel=1e-12)
