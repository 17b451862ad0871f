"""Bulging of a cylindrical specimen: its radius along its height, from the particles.

The specimen between the platens is cut into ``layers`` horizontal layers of equal height; the
radius of a layer is R(z) = the PERCENTILE-th percentile over its particles of ρ + r, ρ the
centre's distance from the cylinder's axis and r the radius [m] (the outer surface of the
grains, less the few that stick out of it). The bulging is

    b = R_middle / R_ends − 1   [-],

R_middle the mean radius of the middle third of the layers and R_ends that of the outer sixth at
each end. A specimen sheared between frictionless platens stays a cylinder (b ≈ 0); rough
platens hold its ends while its middle swells (b > 0, barrelling). A test that ends without a
planar band dipping at least MIN_BAND_DIP_DEG and whose bulging is at least BULGING_MIN is
reported as bulging.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PERCENTILE = 90.0
BULGING_MIN = 0.02  # b above which a specimen without a band is said to bulge
# a planar band flatter than this is no shear band of a compression test (Mohr–Coulomb's dip is
# 45° + φ/2): it is the horizontal layer of high strain between the cones a bulging specimen's
# rough platens hold
MIN_BAND_DIP_DEG = 30.0


@dataclass(frozen=True)
class RadialProfile:
    """The specimen's radius along its height: layer mid-heights z [m], radii R(z) [m], bulging b [-]."""

    z: np.ndarray
    radius: np.ndarray
    bulging: float

    def as_dict(self) -> dict:
        return dict(z=[float(v) for v in self.z], radius=[float(v) for v in self.radius], bulging=float(self.bulging))


def radial_profile(snapshot, layers: int = 12) -> RadialProfile | None:
    """The radial profile of a cylindrical specimen's snapshot (analysis.snapshot.Snapshot), or
    None for a box or a specimen too small to cut into ``layers`` layers holding particles each."""
    if snapshot.cylinder is None:
        return None
    cx, cy, _, z0, z1 = snapshot.cylinder
    pos, r = snapshot.sphere_pos, snapshot.sphere_radius
    outer = np.hypot(pos[:, 0] - cx, pos[:, 1] - cy) + r
    edges = np.linspace(z0, z1, layers + 1)
    layer = np.clip(np.searchsorted(edges, pos[:, 2], side="right") - 1, 0, layers - 1)
    radius = np.full(layers, np.nan)
    for k in range(layers):
        here = outer[layer == k]
        if here.size:
            radius[k] = np.percentile(here, PERCENTILE)
    if not np.all(np.isfinite(radius)):
        return None
    end = max(layers // 6, 1)
    middle = slice(layers // 3, layers - layers // 3)
    ends = np.concatenate([radius[:end], radius[-end:]])
    return RadialProfile(0.5 * (edges[:-1] + edges[1:]), radius, float(np.mean(radius[middle]) / np.mean(ends) - 1.0))


def localisation(band, profile: RadialProfile | None) -> str:
    """'band' (``band``, the planar band the test ends with (analysis.planar_band.PlanarBand, or
    None), dips at least MIN_BAND_DIP_DEG), 'bulging' (no such band, and a cylinder bulging by
    at least BULGING_MIN) or 'diffuse'."""
    if band is not None and band.dip_deg >= MIN_BAND_DIP_DEG:
        return "band"
    if profile is not None and profile.bulging >= BULGING_MIN:
        return "bulging"
    return "diffuse"
