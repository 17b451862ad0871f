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


def random_rotation(rng):
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def clump_snapshot(centres, free, offsets, rotations):
    """Two-sphere clumps at ``centres`` (members at centre ± R·offset) and free spheres."""
    members = []
    for c, d, rot in zip(centres, offsets, rotations):
        members += [c + rot @ d, c - rot @ d]
    n_free = len(free)
    pos = np.vstack([free, np.array(members)])
    clump = np.concatenate([np.full(n_free, -1), np.repeat(np.arange(len(centres)), 2)])
    n = len(pos)
    from granulab.analysis.snapshot import Snapshot

    return Snapshot(sphere_pos=pos, sphere_radius=np.full(n, 0.002), sphere_clump=clump,
                    sphere_ori=np.tile([1.0, 0, 0, 0], (n, 1)), sphere_vel=np.zeros((n, 3)),
                    sphere_contacts=np.zeros(n), clump_pos=centres, clump_volume=np.full(len(centres), 4e-8),
                    wall_pos=np.array([0, 0.1, 0, 0.1, 0, 0.1]))


def test_clump_strain_is_that_of_the_bodies_and_members_carry_it():
    import dataclasses

    from granulab.analysis.fields import ParticleFields

    rng = np.random.default_rng(3)
    centres, free = rng.uniform(0, 0.1, (500, 3)), rng.uniform(0, 0.1, (100, 3))
    offsets = rng.normal(0, 0.0015, (500, 3))
    A = np.eye(3) + np.array([[0.004, 0.002, 0.0], [-0.001, 0.006, 0.003], [0.002, 0.0, -0.03]])
    before = clump_snapshot(centres, free, offsets, [np.eye(3)] * 500)
    # the bodies move affinely; each clump also turns by its own random rotation (its members do
    # not follow the affine map: a strain of the member centres would be wrong)
    after = clump_snapshot(centres @ A.T, free @ A.T, offsets, [random_rotation(rng) for _ in range(500)])
    points, body = before.bodies()
    assert len(points) == 600 and np.array_equal(body[100:], 100 + np.repeat(np.arange(500), 2))
    f = ParticleFields().compute([before, after]).frames[1]
    expected = -(0.5 * (A + A.T) - np.eye(3))
    inside = np.isfinite(f["shear_strain_increment"])
    assert inside.mean() > 0.95
    assert np.max(np.abs(f["shear_strain_increment"][inside] - deviatoric_strain(expected))) < 1e-10
    assert np.max(np.abs(f["volumetric_strain"][inside] - np.trace(expected))) < 1e-10
    members = f["shear_strain"][100:].reshape(500, 2)
    assert np.array_equal(members[:, 0], members[:, 1], equal_nan=True)  # both members: their clump's value
    # without clump positions: the volume-weighted mean of the members (equal members: the midpoint)
    old = dataclasses.replace(before, clump_pos=None)
    assert np.allclose(old.bodies()[0][100:], centres, atol=1e-15)
