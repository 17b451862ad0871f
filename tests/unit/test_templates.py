"""Clump templates: mass, centre and inertia of overlapping spheres against the lens formulas."""

import math

import numpy as np
import pytest

from granulab.engine.templates import (ClumpTemplate, UNIT_SPHERE_VOLUME, particle_b, union_moments_analytic,
                                       union_moments_grid)
from granulab.errors import SpecError


def lens_volume(r1, r2, d):
    """Textbook volume of the intersection of two spheres (Weisstein, 'Sphere-Sphere Intersection')."""
    return math.pi * (r1 + r2 - d) ** 2 * (d * d + 2 * d * (r1 + r2) - 3 * (r1 - r2) ** 2) / (12 * d)


def two_sphere_reference(a, d):
    """Volume, and principal moments about the centre of two equal spheres (radius a, centres ±d/2
    on x), density 1, by direct integration of the union's cross-sections in scipy."""
    from scipy.integrate import quad

    def r2(x):  # cross-section radius² of the union at abscissa x
        return max(a * a - (x - d / 2) ** 2, a * a - (x + d / 2) ** 2, 0.0)

    lim = d / 2 + a
    volume = quad(lambda x: math.pi * r2(x), -lim, lim, points=[0.0])[0]
    axial = quad(lambda x: math.pi / 2 * r2(x) ** 2, -lim, lim, points=[0.0])[0]
    transverse = quad(lambda x: math.pi / 4 * r2(x) ** 2 + math.pi * r2(x) * x * x, -lim, lim, points=[0.0])[0]
    return volume, axial, transverse


@pytest.mark.parametrize("d", [0.3, 1.0, 1.7])
def test_two_sphere_clump_volume_centre_inertia_against_lens_formulas(d):
    a = 1.0
    radii, centres = np.array([a, a]), np.array([[-d / 2, 0, 0], [d / 2, 0, 0]])
    volume, first, second = union_moments_analytic(radii, centres)
    assert volume == pytest.approx(2 * UNIT_SPHERE_VOLUME - lens_volume(a, a, d), rel=1e-13)
    ref_v, ref_axial, ref_trans = two_sphere_reference(a, d)
    assert volume == pytest.approx(ref_v, rel=1e-10)
    assert np.allclose(first, 0.0, atol=1e-13)  # centre of mass midway
    inertia = np.trace(second) * np.eye(3) - second
    assert inertia[0, 0] == pytest.approx(ref_axial, rel=1e-10)
    assert inertia[1, 1] == pytest.approx(ref_trans, rel=1e-10)
    assert inertia[2, 2] == pytest.approx(ref_trans, rel=1e-10)
    assert abs(inertia[0, 1]) + abs(inertia[0, 2]) + abs(inertia[1, 2]) < 1e-12


def test_unequal_spheres_centre_of_mass_and_tensor_match_grid_integration():
    radii = np.array([1.0, 0.6])
    centres = np.array([[0.1, 0.2, 0.0], [0.9, -0.3, 0.4]])
    v, f, s = union_moments_analytic(radii, centres)
    assert v == pytest.approx(sum(4 / 3 * math.pi * r ** 3 for r in radii) - lens_volume(1.0, 0.6, np.linalg.norm(centres[1] - centres[0])), rel=1e-13)
    gv, gf, gs = union_moments_grid(radii, centres, points=200)
    assert gv == pytest.approx(v, rel=3e-4)
    assert np.allclose(gf / gv, f / v, atol=3e-4)
    assert np.allclose(gs, s, atol=3e-4 * np.abs(s).max())


def test_particle_b_template():
    t = particle_b()
    assert t.method == "analytic" and t.count == 2
    a = t.radii[0]
    # volume equals the unit sphere: 2·(4/3)πa³ − lens(a, a, a) = (4/3)π
    assert 2 * 4 / 3 * math.pi * a ** 3 - lens_volume(a, a, a) == pytest.approx(UNIT_SPHERE_VOLUME, rel=1e-13)
    assert np.allclose(np.abs(t.offsets[:, 0]), a / 2) and np.allclose(t.offsets[:, 1:], 0)
    # the clump is 1.5 member diameters long
    length = np.ptp(t.offsets[:, 0]) + 2 * a
    assert length == pytest.approx(1.5 * 2 * a)
    # principal moments: the long axis has the smallest
    ref_v, axial, trans = two_sphere_reference(a, a)
    assert t.inertia[0] == pytest.approx(axial, rel=1e-10)
    assert t.inertia[1:] == pytest.approx([trans, trans], rel=1e-10)


def test_template_from_arbitrary_frame_is_moved_to_principal_axes():
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    members = np.array([[1.0, 0, 0, 0], [0.7, 1.2, 0, 0], [0.5, 0, 1.0, 0]])
    rotated = members.copy()
    rotated[:, 1:] = members[:, 1:] @ q.T * 3.0 + [5.0, -2.0, 1.0]
    rotated[:, 0] *= 3.0
    t0, t1 = ClumpTemplate.from_spheres(members), ClumpTemplate.from_spheres(rotated)
    assert t0.method == "analytic"  # no three members overlap pairwise
    assert np.allclose(t0.inertia, t1.inertia, rtol=1e-12)
    assert np.allclose(t0.radii, t1.radii, rtol=1e-12)
    # members relative to the centre of mass, principal frame: first moment 0, tensor diagonal
    v, f, s = union_moments_analytic(t1.radii, t1.offsets)
    assert v == pytest.approx(UNIT_SPHERE_VOLUME, rel=1e-12)
    assert np.allclose(f, 0.0, atol=1e-12)
    tensor = np.trace(s) * np.eye(3) - s
    assert np.allclose(tensor, np.diag(t1.inertia), atol=1e-12)


def test_triple_overlap_uses_the_grid_and_stays_accurate():
    # three mutually overlapping spheres: the analytic formula would subtract the triple region twice
    members = [[1.0, 0, 0, 0], [1.0, 1.0, 0, 0], [1.0, 0.5, 0.8, 0]]
    t = ClumpTemplate.from_spheres(members)
    assert t.method == "grid"
    fine = union_moments_grid(t.radii, t.offsets, points=260)
    assert fine[0] == pytest.approx(UNIT_SPHERE_VOLUME, rel=1e-3)


def test_bad_templates_are_clear_errors():
    with pytest.raises(SpecError, match="connected"):
        ClumpTemplate.from_spheres([[1.0, 0, 0, 0], [1.0, 3.0, 0, 0]])
    with pytest.raises(SpecError, match="radius > 0"):
        ClumpTemplate.from_spheres([[0.0, 0, 0, 0]])
    with pytest.raises(SpecError, match="b_distance"):
        particle_b(2.5)
