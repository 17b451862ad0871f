"""Random clouds: inside the box, no overlaps, radii in range, count or porosity, seeded."""

import math

import numpy as np
import pytest

from tests.helpers import brute_force_pairs
from granulab.errors import SpecError
from granulab.config import mean_sphere_volume
from granulab.lab.cloud import make_cloud

LO, HI = np.zeros(3), np.array([0.03, 0.03, 0.06])


def test_cloud_by_count_is_inside_without_overlaps():
    pos, r = make_cloud(LO, HI, 0.0022, 0.4, count=300, seed=3)
    assert pos.shape == (300, 3) and r.shape == (300,)
    assert r.min() >= 0.0022 * 0.6 and r.max() <= 0.0022 * 1.4
    assert np.all(pos - r[:, None] >= LO) and np.all(pos + r[:, None] <= HI)
    assert brute_force_pairs(pos, r) == set()
    # radii uniform: the mean and the spread match the distribution's
    assert r.mean() == pytest.approx(0.0022, rel=0.05)
    assert r.std() == pytest.approx(0.0022 * 0.8 / math.sqrt(12), rel=0.15)


def test_cloud_by_porosity():
    porosity = 0.8
    pos, r = make_cloud(LO, HI, 0.002, 0.3, porosity=porosity, seed=1)
    expected = (1 - porosity) * np.prod(HI - LO) / mean_sphere_volume(0.002, 0.3)
    assert len(r) == round(expected)
    solid = np.sum(4 / 3 * math.pi * r ** 3) / np.prod(HI - LO)
    assert 1 - solid == pytest.approx(porosity, abs=0.01)


def test_mean_sphere_volume_against_sampling():
    rng = np.random.default_rng(0)
    r = rng.uniform(0.6, 1.4, 1_000_000)
    assert mean_sphere_volume(1.0, 0.4) == pytest.approx(np.mean(4 / 3 * math.pi * r ** 3), rel=2e-3)
    assert mean_sphere_volume(2.0, 0.0) == pytest.approx(4 / 3 * math.pi * 8)


def test_seed_reproduces_and_changes_the_cloud():
    a = make_cloud(LO, HI, 0.0022, 0.4, count=200, seed=5)
    b = make_cloud(LO, HI, 0.0022, 0.4, count=200, seed=5)
    c = make_cloud(LO, HI, 0.0022, 0.4, count=200, seed=6)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_too_dense_a_cloud_is_a_clear_error():
    with pytest.raises(SpecError, match="no free place"):
        make_cloud(LO, HI, 0.0022, 0.0, porosity=0.3, seed=0)


@pytest.mark.parametrize("kwargs, key", [
    (dict(r_mean=-1.0, count=10), "r_mean"), (dict(r_mean=0.002, fuzz=1.0, count=10), "r_rel_fuzz"),
    (dict(r_mean=0.002, count=0), "count"), (dict(r_mean=0.002, porosity=1.2), "porosity"),
    (dict(r_mean=0.002), "count / porosity"), (dict(r_mean=0.002, count=5, porosity=0.5), "count / porosity"),
])
def test_bad_cloud_input(kwargs, key):
    with pytest.raises(SpecError) as info:
        make_cloud(LO, HI, **kwargs)
    assert info.value.key == key
