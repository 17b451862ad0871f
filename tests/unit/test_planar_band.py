"""The 3-D band search recovers a planted planar band, and finds none in a homogeneous field or a
cluster."""

import numpy as np
import pytest

from granulab.analysis.planar_band import PlanarBandSearch, angle_between_planes, normal_of

D = 0.002  # grain diameter [m]


def _points(rng, count=20000, box=(0.05, 0.05, 0.10)):
    return rng.uniform(0.0, 1.0, (count, 3)) * np.asarray(box)


def _planted(rng, dip, azimuth, thickness, offset, pos):
    n = normal_of(dip, azimuth)
    s = (pos - pos.mean(axis=0)) @ n
    value = rng.normal(0.0, 0.2, len(pos)) + (np.abs(s - offset) <= 0.5 * thickness)
    return n, value


@pytest.mark.parametrize("dip, azimuth", [(60.0, 30.0), (52.5, 200.0), (35.0, 290.0)])
def test_a_planted_band_is_recovered_in_direction_and_thickness(dip, azimuth):
    rng = np.random.default_rng(int(dip * 10 + azimuth))
    pos = _points(rng)
    thickness, offset = 6 * D, 0.003
    n, value = _planted(rng, dip, azimuth, thickness, offset, pos)
    band = PlanarBandSearch().find(pos, value, D)
    assert band is not None
    assert angle_between_planes(band.normal, n) < 2.0
    assert band.dip_deg == pytest.approx(dip, abs=2.0)
    assert abs((band.dip_direction_deg - azimuth + 180.0) % 360.0 - 180.0) < 2.0 / np.sin(np.radians(dip))
    assert band.thickness == pytest.approx(thickness, rel=0.10)
    assert band.thickness_diameters == pytest.approx(6.0, rel=0.10)
    assert band.position == pytest.approx(offset, abs=D)


def test_a_homogeneous_field_has_no_band():
    rng = np.random.default_rng(7)
    pos = _points(rng)
    assert PlanarBandSearch().find(pos, rng.normal(0.0, 0.2, len(pos)), D) is None


def test_a_cluster_in_a_corner_is_no_band():
    rng = np.random.default_rng(8)
    pos = _points(rng)
    corner = np.linalg.norm(pos - np.array([0.0, 0.0, 0.0]), axis=1) < 0.02
    value = rng.normal(0.0, 0.2, len(pos)) + corner
    assert PlanarBandSearch().find(pos, value, D) is None


def test_normals_point_up_and_planes_compare_without_sign():
    n = normal_of(40.0, 120.0)
    assert n[2] > 0 and np.linalg.norm(n) == pytest.approx(1.0)
    assert angle_between_planes(n, -n) == pytest.approx(0.0, abs=1e-4)
    assert angle_between_planes(normal_of(0.0, 0.0), normal_of(90.0, 10.0)) == pytest.approx(90.0)


def test_planar_bands_of_a_test_find_a_slip_plane_in_3d_and_its_onset(tmp_path):
    """Snapshots of a sample that stands still for three snapshots, then slides along a plane of
    dip 55° towards 30° (a smooth step of the displacement 4 grain diameters wide): PlanarBands
    finds that plane in the whole specimen from the first sliding increment on, and calls the
    end banded; the still snapshots alone are diffuse."""
    import math

    from granulab.analysis.fields import ParticleFields
    from granulab.analysis.planar_band import PlanarBands
    from granulab.analysis.snapshot import Snapshot

    rng = np.random.default_rng(12)
    n, d = 8000, 0.004
    size = np.array([0.1, 0.1, 0.2])
    start = rng.uniform(0, 1, (n, 3)) * size
    normal = normal_of(55.0, 30.0)
    along = np.cross(normal, np.cross([0.0, 0.0, 1.0], normal))  # down the dip, in the plane
    along /= np.linalg.norm(along)
    step = 0.5 * (1 + np.tanh((start - size / 2) @ normal / (2 * d)))
    walls = np.array([0, size[0], 0, size[1], 0, size[2]])
    snaps = []
    for k in range(7):
        slip = max(k - 2, 0) * 0.1 * d
        jiggle = rng.normal(0, 0.002 * d, (n, 3))
        snaps.append(Snapshot(sphere_pos=start + slip * step[:, None] * along + jiggle, sphere_radius=np.full(n, d / 2),
                              sphere_ori=np.tile([1.0, 0, 0, 0], (n, 1)), sphere_vel=np.zeros((n, 3)),
                              sphere_contacts=np.zeros(n), wall_pos=walls, axial_strain=0.001 * k))
    fields = ParticleFields().compute(snaps)
    planar = PlanarBands().compute(snaps, fields, d)
    assert [b is not None for b in planar.found] == [False, False, False, True, True, True, True]
    assert planar.onset_index == 3 and planar.onset_strain == pytest.approx(0.003)
    assert planar.mode == "band"
    band = planar.last
    assert angle_between_planes(band.normal, normal) < 2.0
    assert abs(band.position) < d and 2 < band.thickness_diameters < 8
    still = PlanarBands().compute(snaps[:3], ParticleFields().compute(snaps[:3]), d)
    assert still.mode == "diffuse" and still.last is None and still.onset_strain is None
    assert math.isfinite(band.contrast)
    # the section through the band along its dip shows the band's edges at the dip
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granulab.io.field_plots import plot_planar_section

    fig, ax = plt.subplots()
    values = fields.frames[-1]["shear_strain_increment"]
    sc = plot_planar_section(ax, snaps[-1], values, band, 6 * d, (0.0, float(values.max())))
    assert 0 < len(sc.get_offsets()) < n
    slopes = [np.diff(line.get_ydata())[0] / np.diff(line.get_xdata())[0] for line in ax.get_lines()]
    assert len(slopes) == 2 and np.allclose(slopes, -math.tan(math.radians(band.dip_deg)))
    fig.savefig(tmp_path / "section.png")
    plt.close(fig)


def test_a_thin_specimen_keeps_its_depth_and_shows_its_band():
    """A plane-strain-like specimen five grain diameters deep (y) sliding on a plane through the y
    axis: the wall margin is not taken across the depth (it would leave no sphere), and the plane
    is found, dipping towards +x or −x."""
    from granulab.analysis.fields import ParticleFields
    from granulab.analysis.planar_band import PlanarBands
    from granulab.analysis.snapshot import Snapshot

    rng = np.random.default_rng(13)
    n, d = 6000, 0.002
    size = np.array([0.06, 5 * d, 0.15])
    start = rng.uniform(0, 1, (n, 3)) * size
    normal = normal_of(60.0, 0.0)
    along = np.cross(normal, [0.0, 1.0, 0.0])
    step = 0.5 * (1 + np.tanh((start - size / 2) @ normal / (2 * d)))
    walls = np.array([0, size[0], 0, size[1], 0, size[2]])
    snaps = [Snapshot(sphere_pos=start + max(k - 1, 0) * 0.1 * d * step[:, None] * along
                      + rng.normal(0, 0.002 * d, (n, 3)), sphere_radius=np.full(n, d / 2),
                      sphere_ori=np.tile([1.0, 0, 0, 0], (n, 1)), sphere_vel=np.zeros((n, 3)),
                      sphere_contacts=np.zeros(n), wall_pos=walls, axial_strain=0.001 * k) for k in range(5)]
    planar = PlanarBands().compute(snaps, ParticleFields().compute(snaps), d)
    assert planar.mode == "band"
    assert angle_between_planes(planar.last.normal, normal) < 3.0
