"""Particle fields: rotation angles, voxel porosity against analytic values."""

import math

import numpy as np
import pytest

from granulab.analysis.fields import rotation_angle
from granulab.analysis.porosity import local_porosity, voxel_porosity
from granulab.analysis.snapshot import Snapshot


def quat(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def test_rotation_angle_between_orientations():
    q0 = quat([1, 2, 3], 0.7)
    for angle in (0.0, 1e-4, 0.3, 2.5, math.pi):
        q1 = mul(quat([-1, 0.5, 2], angle), q0)
        assert rotation_angle(q0, q1) == pytest.approx(angle, abs=1e-12)
        assert rotation_angle(q0, -q1) == pytest.approx(angle, abs=1e-12)  # q and −q are one rotation


def test_voxel_porosity_of_a_simple_cubic_lattice():
    r = 0.005
    idx = np.stack(np.meshgrid(*[np.arange(6)] * 3, indexing="ij"), -1).reshape(-1, 3)
    centres = (idx + 0.5) * 2 * r
    lo, hi = np.zeros(3), np.full(3, 12 * r)
    exact = 1 - math.pi / 6
    coarse = voxel_porosity(centres, np.full(len(centres), r), lo, hi, r / 5)
    fine = voxel_porosity(centres, np.full(len(centres), r), lo, hi, r / 20)
    # the voxel error is of order (surface/volume)·h: 3/r · h
    assert abs(coarse - exact) < 3 / r * (r / 5) * 0.1
    assert abs(fine - exact) < abs(coarse - exact) + 1e-3 and abs(fine - exact) < 3e-3


def test_overlapping_spheres_count_once_and_local_maps_follow_the_box():
    r = 0.01
    centres = np.array([[0.03, 0.03, 0.03], [0.035, 0.03, 0.03]])  # a two-sphere clump, d = r/2
    lo, hi = np.zeros(3), np.array([0.06, 0.06, 0.06])
    d = 0.005
    lens = math.pi * (4 * r + d) * (2 * r - d) ** 2 / 12
    union = 2 * 4 / 3 * math.pi * r ** 3 - lens
    assert voxel_porosity(centres, np.full(2, r), lo, hi, r / 25) == pytest.approx(1 - union / 0.06 ** 3, abs=2e-4)
    cells = local_porosity(centres, np.full(2, r), lo, hi, r / 10, cells=(2, 2, 2))
    assert cells.shape == (2, 2, 2)
    assert np.mean(cells) == pytest.approx(voxel_porosity(centres, np.full(2, r), lo, hi, r / 10), abs=1e-12)


def lattice_snapshot(r, n, stretch=(1.0, 1.0, 1.0), walls=True):
    """A simple cubic lattice of n³ spheres of radius r, its spacing 2r × stretch per axis."""
    idx = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    spacing = 2 * r * np.asarray(stretch)
    pos = (idx + 0.5) * spacing
    hi = n * spacing
    wall = np.array([0, hi[0], 0, hi[1], 0, hi[2]]) if walls else np.array([-1, 1, -1, 1, -1, 1.0])
    return Snapshot(sphere_pos=pos, sphere_radius=np.full(len(pos), r), wall_pos=wall)


def test_porosity_maps_of_a_lattice_give_the_analytic_value_and_follow_a_stretched_sample():
    from granulab.analysis.porosity import LocalPorosity

    r = 0.005
    voxel = r / 5  # the voxel error of one cell of 2 × 2 × 2 spheres is below 3/r · h · 0.1 (as above)
    tol = 3 / r * voxel * 0.1
    start = lattice_snapshot(r, 6)
    stretched = lattice_snapshot(r, 6, stretch=(1.0, 1.0, 1.25))   # the walls and the spheres moved apart in z
    free = lattice_snapshot(r, 6, walls=False)                     # far walls: the spheres bound the sample
    maps = LocalPorosity(cells=(3, 3, 3), voxel=voxel).compute([start, stretched, free]).maps
    for m, expected, height in ((maps[0], 1 - math.pi / 6, 12 * r), (maps[1], 1 - math.pi / (6 * 1.25), 15 * r),
                                (maps[2], 1 - math.pi / 6, 12 * r)):
        assert m.porosity.shape == (3, 3, 3)
        assert np.allclose(m.lo, 0, atol=1e-15) and np.allclose(m.hi, [12 * r, 12 * r, height])
        assert np.max(np.abs(m.porosity - expected)) < tol
        assert np.allclose(m.particle, m.porosity.ravel()[0], atol=tol)  # each sphere gets its cell's value
    # the porosity of each cell is its own: a lattice that is stretched in its top half only
    top = lattice_snapshot(r, 6)
    pos = top.sphere_pos.copy()
    high = pos[:, 2] > 6 * r
    pos[high, 2] = 6 * r + (pos[high, 2] - 6 * r) * 1.5
    top = Snapshot(sphere_pos=pos, sphere_radius=top.sphere_radius, wall_pos=np.array([0, 12 * r, 0, 12 * r, 0, 15 * r]))
    m = LocalPorosity(cells=(1, 1, 2), voxel=voxel).compute([top]).maps[0]
    cell_height = 7.5 * r  # the bottom cell: 3 layers (6r) and 1.5 r of the next layer's gap and sphere
    assert m.porosity[0, 0, 0] < m.porosity[0, 0, 1]
    assert np.array_equal(m.particle == m.porosity[0, 0, 1], pos[:, 2] >= cell_height)


def test_slab_and_pictures_follow_the_sample_not_walls_parked_away():
    """With a membrane the x (and a sleeve's y) walls are parked far from the sample: the slab's
    middle, the pictures' view and the band search's box are the spheres' extent there, and the
    walls where they bound the sample."""
    from granulab.io.field_plots import view_box

    rng = np.random.default_rng(3)
    r = np.full(400, 0.002)
    pos = rng.uniform([0.01, 0.004, 0.002], [0.09, 0.016, 0.198], size=(400, 3))
    walls = np.array([-25.0, 25.0, -30.0, 10.0, 0.0, 0.2])  # x and y parked, off-centre in y; platens at z
    snap = Snapshot(sphere_pos=pos, sphere_radius=r, wall_pos=walls)
    x0, x1, z0, z1 = view_box(snap)
    assert (x0, x1) == pytest.approx(((pos[:, 0] - r).min(), (pos[:, 0] + r).max()))
    assert (z0, z1) == (0.0, 0.2)
    middle = 0.5 * ((pos[:, 1] - r).min() + (pos[:, 1] + r).max())
    assert np.array_equal(snap.slab(0.004), np.abs(pos[:, 1] - middle) <= 0.002)
    assert snap.slab(0.004).sum() > 50  # (the parked walls' middle, y = −10, holds no sphere)
