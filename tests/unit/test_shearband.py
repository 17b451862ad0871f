"""Shear-band measurement on synthetic fields with planted bands."""

import math

import numpy as np
import pytest

from granulab.analysis.shearband import find_bands, onset

D = 0.003            # mean grain diameter [m]
W, H = 0.10, 0.25    # slab width and height [m]


def points(n=9000, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0, W, n), rng.uniform(0, H, n), rng


def band_field(x, z, rng, angle_deg, thickness, offset=0.0, noise=0.1):
    t = math.radians(angle_deg)
    s = -(x - W / 2) * math.sin(t) + (z - H / 2) * math.cos(t)
    return (np.abs(s - offset) < thickness / 2).astype(float) + rng.normal(0, noise, len(x))


@pytest.mark.parametrize("angle", range(30, 85, 5))
def test_planted_band_is_recovered(angle):
    x, z, rng = points(seed=angle)
    thickness = 10 * D
    bands = find_bands(x, z, band_field(x, z, rng, angle, thickness, offset=0.005), D)
    assert len(bands) == 1
    b = bands[0]
    assert abs(b.inclination_deg - angle) < 1.0
    assert b.thickness == pytest.approx(thickness, rel=0.10)
    assert b.thickness_diameters == pytest.approx(10, rel=0.10)
    assert b.position == pytest.approx(0.005, abs=D)


def test_mirrored_band_has_the_same_inclination():
    x, z, rng = points(seed=3)
    b = find_bands(x, z, band_field(x, z, rng, 180 - 60, 8 * D), D)[0]
    assert abs(b.direction_deg - 120) < 1.0 and abs(b.inclination_deg - 60) < 1.0


def test_two_crossing_bands_are_both_found():
    x, z, rng = points(n=14000, seed=5)
    f = np.maximum(band_field(x, z, rng, 58, 8 * D, noise=0.0), band_field(x, z, rng, 122, 8 * D, noise=0.0))
    f += rng.normal(0, 0.1, len(x))
    bands = find_bands(x, z, f, D)
    assert len(bands) == 2
    assert sorted(round(b.direction_deg) for b in bands) == pytest.approx([58, 122], abs=1)
    assert all(b.thickness == pytest.approx(8 * D, rel=0.15) for b in bands)


def test_homogeneous_field_has_no_band():
    for seed in range(4):
        x, z, rng = points(seed=10 + seed)
        assert find_bands(x, z, 1.0 + rng.normal(0, 0.1, len(x)), D) == []
        assert find_bands(x, z, rng.uniform(0, 1, len(x)), D) == []


def test_onset_is_the_first_snapshot_with_a_band():
    x, z, rng = points(seed=7)
    fields = [(x, z, rng.normal(0, 0.1, len(x))), (x, z, rng.normal(0, 0.1, len(x))),
              (x, z, band_field(x, z, rng, 60, 10 * D)), (x, z, band_field(x, z, rng, 60, 10 * D))]
    assert onset([0.01, 0.02, 0.03, 0.04], fields, D) == 0.03


def test_onset_needs_the_band_in_the_next_snapshot_too():
    from granulab.analysis.shearband import confirmed, onset_index

    x, z, rng = points(seed=8)
    noise = lambda: (x, z, rng.normal(0, 0.1, len(x)))  # noqa: E731
    band = lambda angle: (x, z, band_field(x, z, rng, angle, 10 * D))  # noqa: E731
    strains = [0.0025 * k for k in range(9)]
    # a one-snapshot band at 1 (noise), a band in another direction at 3, the real band from 5 on
    series = [noise(), band(60), noise(), band(45), band(65), band(65), band(65), band(65), noise()]
    assert onset(strains, series, D) == strains[4]
    found = [find_bands(*f, D, max_bands=1) for f in series]
    assert [len(b) for b in found] == [0, 1, 0, 1, 1, 1, 1, 1, 0]
    assert onset_index(found) == 4
    assert [len(b) for b in confirmed(found)] == [0, 0, 0, 0, 1, 1, 1, 1, 0]
    assert onset_index(found, persist=4) == 4 and onset_index(found, persist=5) is None
    # a band only in the last snapshot does not start localisation
    assert math.isnan(onset(strains[:3], [noise(), noise(), band(60)], D))


def test_a_cluster_near_a_corner_is_not_a_band():
    x, z, rng = points(seed=9)
    v = rng.normal(0, 0.1, len(x))
    corner = (x < 6 * D) & (z < 6 * D) & (np.abs(z - x) < 2 * D)  # a short streak at 45°, 8 d long
    v[corner] += 3.0
    assert find_bands(x, z, v, D) == []
    v2 = band_field(x, z, rng, 45, 3 * D)  # the same streak across the whole slab is a band
    assert len(find_bands(x, z, v2, D)) == 1
