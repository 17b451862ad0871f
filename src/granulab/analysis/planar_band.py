"""A planar shear band found in the whole specimen, in 3-D.

The input is a scalar per particle (the incremental shear strain) at the particles' centres
x = (x, y, z). A trial band plane has the unit normal

    n(δ, α) = (sin δ·cos α, sin δ·sin α, cos δ),   0 ≤ δ ≤ 90°, 0 ≤ α < 360°,

δ the plane's **dip** (its angle from the horizontal, the angle of n from the vertical) and α
its **dip direction** (the azimuth, from +x counter-clockwise, of the line of steepest descent's
horizontal projection; n and −n are the same plane, so n_z ≥ 0). The points are projected on n,
s = n·x, and the field is averaged in bins of s (width ``bin_diameters`` grain diameters): the
profile P_n(s). As in the slab method (analysis.shearband), a planar band is a plateau of P when n
is its normal and smeared at any other n, so the count-weighted variance of P is largest at the
band's normal: it is maximised over a grid of directions (``step_deg``), then over a finer grid
(``fine_step_deg``) around the best.

Detection, thickness and position are the slab method's (shearband.profile_peak): the peak of
the profile must stand more than ``threshold`` noise levels above its median; the thickness is
the full width at half maximum, the position the signed distance of the band's mid-plane from
the centre of the points along n. A band must also cross the specimen: the points inside it
number at least ``min_share`` of those in a layer of the same thickness through the centre of
the points at that normal, and the field inside it is above the half level in at least
``min_quarters`` of the four quarters of the band (split at the medians of the two in-plane
coordinates). Otherwise the localisation is diffuse (barrelling, bulging), not a band.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .shearband import binned_profile, persistent_bands, profile_peak, profile_variance


@dataclass
class PlanarBand:
    normal: tuple[float, float, float]  # unit normal of the band's plane, n_z >= 0
    dip_deg: float                      # the plane's angle from the horizontal, in [0, 90]
    dip_direction_deg: float            # azimuth of the normal's horizontal part, from +x, in [0, 360)
    position: float                     # signed distance of the mid-plane from the centre of the points [m]
    thickness: float                    # [m]
    thickness_diameters: float
    contrast: float                     # (peak − median)/σ of the profile

    def as_dict(self) -> dict:
        d = asdict(self)
        d["normal"] = list(self.normal)
        return d


def normal_of(dip_deg: float, dip_direction_deg: float) -> np.ndarray:
    """n(δ, α) = (sin δ cos α, sin δ sin α, cos δ) of a plane of dip δ and dip direction α [degrees]."""
    d, a = math.radians(dip_deg), math.radians(dip_direction_deg)
    return np.array([math.sin(d) * math.cos(a), math.sin(d) * math.sin(a), math.cos(d)])


def angle_between_planes(n1, n2) -> float:
    """The angle between two planes of unit normals n1 and n2 [degrees], in [0, 90]."""
    c = abs(float(np.dot(n1, n2)))
    return math.degrees(math.acos(min(c, 1.0)))


def _directions(dip_lo, dip_hi, step, around=None):
    """(dip, dip direction) pairs [degrees] on the hemisphere: dips from dip_lo to dip_hi by
    ``step``; at each dip δ the azimuths by step/sin δ (so that neighbouring normals stand about
    ``step`` apart), all of them (around None) or those within ``step`` × 6 of around's."""
    out = []
    for dip in np.arange(max(dip_lo, 0.0), min(dip_hi, 90.0) + 1e-9, step):
        if dip < 1e-9:
            out.append((0.0, 0.0))
            continue
        da = step / max(math.sin(math.radians(dip)), 1e-3)
        if around is None:
            count = max(int(math.ceil(360.0 / da)), 1)
            out.extend((float(dip), float(a)) for a in np.arange(count) * (360.0 / count))
        else:
            span = min(6 * da, 180.0)
            out.extend((float(dip), float(a % 360.0)) for a in np.arange(around - span, around + span + 1e-9, da))
    return out


@dataclass(frozen=True)
class PlanarBandSearch:
    """The criteria of the search (see the module doc): ``threshold`` on the peak's contrast,
    profile bins of ``bin_diameters`` grain diameters, directions every ``step_deg`` degrees,
    then every ``fine_step_deg`` around the best, bands at least ``min_thickness`` grain
    diameters thick, holding at least ``min_share`` of a central layer's points, above half
    level in ``min_quarters`` of their four quarters."""

    threshold: float = 8.0
    bin_diameters: float = 0.5
    step_deg: float = 3.0
    fine_step_deg: float = 0.25
    min_thickness: float = 1.0
    min_share: float = 0.5
    min_quarters: int = 3

    def best_normal(self, pos, v, h) -> tuple[float, float]:
        """(dip, dip direction) [degrees] whose profile varies most."""
        def best(candidates):
            scores = [profile_variance(pos @ normal_of(d, a), v, h) for d, a in candidates]
            return candidates[int(np.argmax(scores))]

        dip, azimuth = best(_directions(0.0, 90.0, self.step_deg))
        step = self.step_deg
        while step > self.fine_step_deg * 1.01:  # halve the grid around the best, down to the fine step
            step = max(step / 2, self.fine_step_deg)
            dip, azimuth = best(_directions(dip - 3 * step, dip + 3 * step, step, around=azimuth))
        return dip, azimuth

    def find(self, pos, value, diameter: float) -> PlanarBand | None:
        """The planar band of the field ``value`` at the points ``pos`` (N, 3) [m], grain
        diameter ``diameter`` [m]; None when the field holds none."""
        pos, v = np.asarray(pos, dtype=np.float64), np.asarray(value, dtype=np.float64)
        ok = np.all(np.isfinite(pos), axis=1) & np.isfinite(v)
        if np.count_nonzero(ok) < 100:
            return None
        pos, v = pos[ok], v[ok] - np.median(v[ok])
        h = self.bin_diameters * diameter
        dip, azimuth = self.best_normal(pos, v, h)
        n = normal_of(dip, azimuth)
        s = pos @ n
        found = profile_peak(*binned_profile(s, v, h), v, h, self.threshold)
        if found is None:
            return None
        contrast, left, right, half = found
        thickness = right - left
        if thickness < self.min_thickness * diameter:
            return None  # a spike of one bin is noise, not a band
        inside = (s >= left) & (s <= right)
        centre = float(np.mean(s))
        central = np.abs(s - centre) <= 0.5 * thickness
        if np.count_nonzero(inside) < self.min_share * np.count_nonzero(central):
            return None  # the plane only grazes the specimen: a corner, not a band across it
        if not _in_most_quarters(pos[inside], v[inside], n, half, self.min_quarters):
            return None  # a cluster, not a band across the specimen
        return PlanarBand(tuple(float(c) for c in n), float(dip), float(azimuth % 360.0),
                          float(0.5 * (left + right) - centre), float(thickness), float(thickness / diameter),
                          float(contrast))


def _in_most_quarters(pos, v, n, half, min_quarters) -> bool:
    """Whether the field inside a band is above ``half`` in at least ``min_quarters`` of its four
    quarters: the band's points split at the medians of two in-plane coordinates."""
    if v.size < 12:
        return False
    e1 = np.cross(n, [0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.cross(n, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    u, w = pos @ e1, pos @ e2
    quarter = (u > np.median(u)).astype(int) * 2 + (w > np.median(w)).astype(int)
    counts = np.bincount(quarter, minlength=4)
    means = np.bincount(quarter, weights=v, minlength=4) / np.maximum(counts, 1)
    return int(np.count_nonzero((counts >= 3) & (means > half))) >= min_quarters


def same_planar_band(a: PlanarBand, b: PlanarBand, max_turn_deg: float = 10.0) -> bool:
    """Whether two bands (of consecutive snapshots) are the same: planes within ``max_turn_deg``
    and mid-planes within the thicker one's thickness of each other."""
    return (angle_between_planes(a.normal, b.normal) <= max_turn_deg
            and abs(a.position - b.position) <= max(a.thickness, b.thickness))


class PlanarBands:
    """The planar band of a test in 3-D: PlanarBandSearch in the incremental shear strain of the
    whole specimen at every snapshot after the first, less a layer of ``margin`` grain diameters
    along the walls and the platens (along the sides longer than 4 margins: not across the depth
    of a plane-strain sample); a band counts when it is found, the same band
    (same_planar_band), in ``persist`` snapshots in a row (shearband.confirmed), and the onset is
    the first snapshot whose band holds so (shearband.onset_index).

    ``compute(snapshots, fields, diameter)`` → self; the result: ``found`` (the confirmed band of
    each snapshot, or None), ``onset_index`` and ``onset_strain`` (None without an onset), ``last``
    (the band of the last snapshot that has one, or None) and ``mode``: "band" when the specimen
    ends with a confirmed planar band, "diffuse" when it does not (barrelling, bulging).
    """

    def __init__(self, margin: float = 2.5, search: PlanarBandSearch = PlanarBandSearch(min_thickness=2.0),
                 persist: int = 2, max_turn_deg: float = 10.0):
        self.margin, self.search, self.persist, self.max_turn_deg = float(margin), search, persist, max_turn_deg
        self.found: list[PlanarBand | None] = []
        self.onset_index: int | None = None
        self.onset_strain: float | None = None

    def compute(self, snapshots, fields, diameter: float) -> "PlanarBands":
        """``snapshots``: analysis.snapshot.Snapshot list; ``fields``: their ParticleFields;
        ``diameter``: the mean grain diameter [m]."""
        margin = self.margin * diameter

        def find(snap, strain):
            pos = snap.sphere_pos
            lo, hi = snap.box()
            # no margin across a thin side (the depth of a plane-strain sample): it would leave nothing
            cut = np.where(hi - lo > 4 * margin, margin, 0.0)
            m = np.all((pos > lo + cut) & (pos < hi - cut), axis=1)
            band = self.search.find(pos[m], strain[m], diameter)
            return [band] if band is not None else []

        kept, self.onset_index, self.onset_strain = persistent_bands(snapshots, fields, find, self.persist,
                                                                     self.max_turn_deg, same=same_planar_band)
        self.found = [bands[0] if bands else None for bands in kept]
        return self

    @property
    def last(self) -> PlanarBand | None:
        return next((b for b in reversed(self.found) if b is not None), None)

    @property
    def mode(self) -> str:
        return "band" if self.found and self.found[-1] is not None else "diffuse"
