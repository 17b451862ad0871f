"""Shear-band measurement on synthetic fields with planted bands."""

import math

import numpy as np
import pytest

from granulab.analysis.shearband import BandSearch, onset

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
    bands = BandSearch().find(x, z, band_field(x, z, rng, angle, thickness, offset=0.005), D)
    assert len(bands) == 1
    b = bands[0]
    assert abs(b.inclination_deg - angle) < 1.0
    assert b.thickness == pytest.approx(thickness, rel=0.10)
    assert b.thickness_diameters == pytest.approx(10, rel=0.10)
    assert b.position == pytest.approx(0.005, abs=D)


def test_mirrored_band_has_the_same_inclination():
    x, z, rng = points(seed=3)
    b = BandSearch().find(x, z, band_field(x, z, rng, 180 - 60, 8 * D), D)[0]
    assert abs(b.direction_deg - 120) < 1.0 and abs(b.inclination_deg - 60) < 1.0


def test_two_crossing_bands_are_both_found():
    x, z, rng = points(n=14000, seed=5)
    f = np.maximum(band_field(x, z, rng, 58, 8 * D, noise=0.0), band_field(x, z, rng, 122, 8 * D, noise=0.0))
    f += rng.normal(0, 0.1, len(x))
    bands = BandSearch().find(x, z, f, D)
    assert len(bands) == 2
    assert sorted(round(b.direction_deg) for b in bands) == pytest.approx([58, 122], abs=1)
    assert all(b.thickness == pytest.approx(8 * D, rel=0.15) for b in bands)


def test_homogeneous_field_has_no_band():
    for seed in range(4):
        x, z, rng = points(seed=10 + seed)
        assert BandSearch().find(x, z, 1.0 + rng.normal(0, 0.1, len(x)), D) == []
        assert BandSearch().find(x, z, rng.uniform(0, 1, len(x)), D) == []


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
    found = [BandSearch(max_bands=1).find(*f, D) for f in series]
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
    assert BandSearch().find(x, z, v, D) == []
    v2 = band_field(x, z, rng, 45, 3 * D)  # the same streak across the whole slab is a band
    assert len(BandSearch().find(x, z, v2, D)) == 1


def test_shear_bands_of_a_test_find_a_planted_slip_band_and_its_onset():
    """Snapshots of a sample that stands still for three snapshots, then slides along a plane at
    55° from the horizontal (a smooth step of the displacement 4 grain diameters wide): ShearBands
    finds the band in the central slab from the first sliding increment on, at 55°, and no other."""
    from granulab.analysis.fields import ParticleFields
    from granulab.analysis.shearband import ShearBands
    from granulab.analysis.snapshot import Snapshot

    rng = np.random.default_rng(11)
    n, d = 6000, 0.004
    size = np.array([0.1, 0.04, 0.2])
    start = rng.uniform(0, 1, (n, 3)) * size
    t = math.radians(55)
    normal, along = np.array([-math.sin(t), 0, math.cos(t)]), np.array([math.cos(t), 0, math.sin(t)])
    step = 0.5 * (1 + np.tanh((start - size / 2) @ normal / (2 * d)))
    walls = np.array([0, size[0], 0, size[1], 0, size[2]])
    snaps = []
    for k in range(7):
        slip = max(k - 2, 0) * 0.1 * d
        jiggle = rng.normal(0, 0.002 * d, (n, 3))  # the grains' own small movements: a noisy field
        snaps.append(Snapshot(sphere_pos=start + slip * step[:, None] * along + jiggle, sphere_radius=np.full(n, d / 2),
                              sphere_ori=np.tile([1.0, 0, 0, 0], (n, 1)), sphere_vel=np.zeros((n, 3)),
                              sphere_contacts=np.zeros(n), wall_pos=walls, axial_strain=0.001 * k))
    fields = ParticleFields().compute(snaps)
    bands = ShearBands(thickness=6 * d).compute(snaps, fields, d)
    assert [len(b) for b in bands.found] == [0, 0, 0, 1, 1, 1, 1]
    assert bands.onset_index == 3 and bands.onset_strain == pytest.approx(0.003)
    band = bands.last[0]
    assert band.inclination_deg == pytest.approx(55, abs=2)
    assert abs(band.position) < d and 2 < band.thickness_diameters < 8
