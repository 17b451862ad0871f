"""analysis.bulging: the radius of a cylindrical specimen along its height, and its bulging."""

import numpy as np
import pytest

from granulab.analysis.bulging import BULGING_MIN, MIN_BAND_DIP_DEG, localisation, radial_profile
from granulab.analysis.planar_band import PlanarBand
from granulab.analysis.snapshot import Snapshot


def specimen(barrel: float, seed=0, n=20000, radius=0.02, height=0.08, r=0.001):
    """Points filling a barrel r(z) = R·(1 + b·sin(πz/h)) round the axis through (0.01, 0.02),
    with the walls of a cylindrical cell."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(0, height, n)
    outer = radius * (1 + barrel * np.sin(np.pi * z / height))
    rho = (outer - r) * np.sqrt(rng.uniform(0, 1, n))
    angle = rng.uniform(0, 2 * np.pi, n)
    pos = np.column_stack([0.01 + rho * np.cos(angle), 0.02 + rho * np.sin(angle), z])
    return Snapshot(sphere_pos=pos, sphere_radius=np.full(n, r), wall_pos=np.array([0.0, height, radius]),
                    wall_kind=np.array([0, 0, 1]), wall_centre=np.array([[0, 0, 0], [0, 0, 0], [0.01, 0.02, 0]]))


def band(dip_deg: float) -> PlanarBand:
    """A planar band of that dip (the other fields as any)."""
    n = (np.sin(np.radians(dip_deg)), 0.0, np.cos(np.radians(dip_deg)))
    return PlanarBand(normal=n, dip_deg=dip_deg, dip_direction_deg=0.0, position=0.0, thickness=0.01,
                      thickness_diameters=5.0, contrast=10.0)


def test_a_cylinder_does_not_bulge_and_a_barrel_does():
    straight = radial_profile(specimen(0.0))
    assert abs(straight.bulging) < 0.005 and localisation(None, straight) == "diffuse"
    barrel = radial_profile(specimen(0.1))
    # mean of sin(πz/h) over the middle third, over the outer sixths: the 90th percentile of the
    # outer radius is near the surface, so b ≈ (1 + 0.1·0.955)/(1 + 0.1·0.256) − 1 = 0.068
    assert barrel.bulging == pytest.approx(0.068, abs=0.01)
    assert localisation(None, barrel) == "bulging" and barrel.bulging > BULGING_MIN
    assert localisation(band(55.0), barrel) == "band"  # a shear band wins
    # a flat layer of strain between a bulging specimen's platen cones is no shear band
    assert localisation(band(MIN_BAND_DIP_DEG - 5.0), barrel) == "bulging"
    assert localisation(band(MIN_BAND_DIP_DEG - 5.0), straight) == "diffuse"
    assert np.all(np.diff(barrel.radius[:6]) > 0)  # it grows to mid-height


def test_a_box_has_no_radial_profile():
    snap = Snapshot(sphere_pos=np.zeros((3, 3)), sphere_radius=np.ones(3), wall_pos=np.arange(6.0))
    assert snap.cylinder is None and radial_profile(snap) is None
