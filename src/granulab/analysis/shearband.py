"""Shear bands measured in a field on the x–z plane (a slab of the sample).

The input is a scalar per particle in the slab (incremental shear strain or rotation), at the
particles' (x, z). For a trial band direction θ (from the horizontal x axis, counter-clockwise,
0 ≤ θ < 180°) the points are projected on the normal n = (−sin θ, cos θ), s = −x·sin θ + z·cos θ,
and the field is averaged in bins of s (width ``bin_diameters`` × the mean grain diameter d):
the profile P_θ(s). A straight band is a plateau of P when θ is its direction and is smeared
over more bins at any other θ, so the count-weighted variance of P is largest at the band's
direction (sharply: it falls linearly with the smear). The direction is the maximum of that
variance over θ (0.5° steps, refined by a parabola through the best three).

Detection criterion: with m the median of the profile at the best θ and σ the noise of a bin
mean (1.4826·MAD of the points' values over the root of the median count per bin), a band is
found when its peak stands (max P − m) > ``threshold`` · σ above it (default 8; uncorrelated random
fields give about 4). Thickness: the width of the profile above m + (max P − m)/2 (full width at
half maximum, edges interpolated), in metres and in grain diameters; position: the middle of that
width, as the signed distance s of the band's centre line from the centre of the points. A peak
narrower than ``min_thickness`` grain diameters (default 1) is noise, not a band, and so is one
that does not cross the points: its centre line must be at least ``min_length`` (default 0.5) of
the line through the centre of the points at that direction (both inside the points' bounding
box), and the band's mean field must be above the half level in at least ``min_segments`` (3) of
``segments`` (4) equal pieces along it (a cluster of high values near a corner is not a band).
A second band (crossing bands) is searched in the points outside the first band, at directions
more than ``separation`` degrees from it. Inclination from the horizontal is θ for θ ≤ 90° and
180° − θ above.

Over a test (one field per snapshot), a band counts only when it persists: the same band
(``same_band``: directions within 10°, centre lines within the thicker band's thickness) in at
least ``persist`` = 2 snapshots in a row (``confirmed``). The onset of localisation
(``onset_index``, ``onset``) is the first snapshot k whose band is found again in snapshot k + 1
(for persist = 2; in k + 1 … k + persist − 1 in general): the axial strain of snapshot k, when
the criterion first holds, not of the confirming snapshot. A band in a single snapshot (noise in
the incremental field) or only in the last one is no onset.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class Band:
    direction_deg: float      # θ, counter-clockwise from +x, in [0, 180)
    inclination_deg: float    # angle from the horizontal, in [0, 90]
    position: float           # signed distance of the centre line from the centre of the points [m]
    thickness: float          # [m]
    thickness_diameters: float
    contrast: float           # (peak − median)/σ of the profile

    def as_dict(self) -> dict:
        return asdict(self)


def _profile(x, z, v, theta, h):
    return binned_profile(-x * math.sin(theta) + z * math.cos(theta), v, h)


def binned_profile(s, v, h):
    """(bin centres, mean of v per bin (NaN where a bin holds fewer than 3 points), counts) of the
    values v at the coordinates s, in bins of width h from s.min()."""
    lo = s.min()
    idx = ((s - lo) / h).astype(np.int64)
    counts = np.bincount(idx)
    sums = np.bincount(idx, weights=v)
    ok = counts >= 3
    prof = np.full(counts.shape, np.nan)
    prof[ok] = sums[ok] / counts[ok]
    centres = lo + (np.arange(len(counts)) + 0.5) * h
    return centres, prof, counts


def _variance(x, z, v, theta, h):
    return profile_variance(-x * math.sin(theta) + z * math.cos(theta), v, h)


def profile_variance(s, v, h):
    """Count-weighted variance of the bin means of binned_profile(s, v, h): largest where s runs
    across a band."""
    _, prof, counts = binned_profile(s, v, h)
    ok = np.isfinite(prof)
    w = counts[ok]
    mean = np.sum(w * prof[ok]) / np.sum(w)
    return float(np.sum(w * (prof[ok] - mean) ** 2) / np.sum(w))


def _best_direction(x, z, v, h, step_deg, exclude=None, separation=10.0):
    angles = np.arange(0.0, 180.0, step_deg)
    scores = np.array([_variance(x, z, v, math.radians(a), h) for a in angles])
    if exclude is not None:
        gap = np.abs((angles - exclude + 90.0) % 180.0 - 90.0)
        scores[gap < separation] = -np.inf
    k = int(np.argmax(scores))
    a0 = angles[k]
    s_m, s_0, s_p = scores[k - 1], scores[k], scores[(k + 1) % len(scores)]
    den = s_m - 2 * s_0 + s_p
    shift = 0.5 * (s_m - s_p) / den if np.isfinite(den) and den < 0 else 0.0
    return float((a0 + max(-1.0, min(1.0, shift)) * step_deg) % 180.0)


def profile_peak(centres, prof, counts, v, h, threshold):
    """The peak of a profile (binned_profile of the field v) when it stands more than
    ``threshold`` noise levels above the profile's median (see the module doc): (contrast, left,
    right, half) with [left, right] the full width at half maximum [m] and half the half level;
    None when it does not."""
    ok = np.isfinite(prof)
    m = float(np.median(prof[ok]))
    # the noise of a bin mean: the points' robust scatter over the root of a bin's count
    spread = 1.4826 * float(np.median(np.abs(v - np.median(v))))
    sigma = spread / math.sqrt(float(np.median(counts[ok])))
    k = int(np.nanargmax(prof))
    peak = float(prof[k])
    contrast = (peak - m) / sigma if sigma > 0 else math.inf
    if not contrast > threshold:
        return None
    half = m + 0.5 * (peak - m)
    i = k
    while i > 0 and np.isfinite(prof[i - 1]) and prof[i - 1] > half:
        i -= 1
    j = k
    while j < len(prof) - 1 and np.isfinite(prof[j + 1]) and prof[j + 1] > half:
        j += 1

    def edge(a, b):  # where the profile crosses ``half`` between bins a (below) and b (above)
        if a < 0 or a >= len(prof) or not np.isfinite(prof[a]):
            return centres[b] - 0.5 * h * np.sign(b - a if a != b else 1)
        t = (half - prof[a]) / (prof[b] - prof[a])
        return centres[a] + t * (centres[b] - centres[a])

    return float(contrast), float(edge(i - 1, i)), float(edge(j + 1, j)), half


def _measure(x, z, v, theta_deg, h, diameter, search: "BandSearch"):
    centres, prof, counts = _profile(x, z, v, math.radians(theta_deg), h)
    found = profile_peak(centres, prof, counts, v, h, search.threshold)
    if found is None:
        return None
    contrast, left, right, half = found
    s_mid = 0.5 * (left + right)
    thickness = float(right - left)
    if thickness < search.min_thickness * diameter:
        return None  # a spike of one bin is noise, not a band
    if not _continuous(x, z, v, theta_deg, left, right, half, search.min_length, search.segments,
                       search.min_segments):
        return None  # a cluster, not a band across the sample
    # centre line relative to the centre of the points
    cx, cz = float(np.mean(x)), float(np.mean(z))
    theta = math.radians(theta_deg)
    s_mid -= -cx * math.sin(theta) + cz * math.cos(theta)
    inclination = theta_deg if theta_deg <= 90 else 180.0 - theta_deg
    return Band(theta_deg, inclination, float(s_mid), thickness, thickness / diameter, float(contrast))


def _chord(x, z, theta, s0):
    """Length of the line {s = s0} at direction theta inside the bounding box of the points."""
    d = np.array([math.cos(theta), math.sin(theta)])
    n = np.array([-math.sin(theta), math.cos(theta)])
    p = s0 * n  # a point of the line (s measured from the origin, as in _profile)
    lo_t, hi_t = -math.inf, math.inf
    for a, (lo, hi) in enumerate(((x.min(), x.max()), (z.min(), z.max()))):
        if abs(d[a]) < 1e-12:
            if not lo <= p[a] <= hi:
                return 0.0
            continue
        t0, t1 = sorted(((lo - p[a]) / d[a], (hi - p[a]) / d[a]))
        lo_t, hi_t = max(lo_t, t0), min(hi_t, t1)
    return max(hi_t - lo_t, 0.0)


def _continuous(x, z, v, theta_deg, left, right, half, min_length, segments, min_segments):
    """Whether a band between s = left and right crosses the points: its centre line is at least
    ``min_length`` × the length of the line through the centre of the points at that direction
    (inside their bounding box), and the field is above the half level along it, in at least
    ``min_segments`` of ``segments`` equal pieces."""
    theta = math.radians(theta_deg)
    s = -x * math.sin(theta) + z * math.cos(theta)
    centre = -float(np.mean(x)) * math.sin(theta) + float(np.mean(z)) * math.cos(theta)
    length = _chord(x, z, theta, 0.5 * (left + right))
    if length < min_length * _chord(x, z, theta, centre):
        return False
    inside = (s >= left) & (s <= right)
    t = x[inside] * math.cos(theta) + z[inside] * math.sin(theta)
    if t.size < 3 * segments:
        return False
    edges = np.linspace(t.min(), t.max(), segments + 1)
    piece = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, segments - 1)
    counts = np.bincount(piece, minlength=segments)
    means = np.bincount(piece, weights=v[inside], minlength=segments) / np.maximum(counts, 1)
    return int(np.count_nonzero((counts >= 3) & (means > half))) >= min_segments


@dataclass(frozen=True)
class BandSearch:
    """The criteria of the band search in one field (see the module doc): ``threshold`` on the
    peak's contrast, profile bins of ``bin_diameters`` grain diameters, trial directions every
    ``step_deg`` degrees, a second band at least ``separation`` degrees from the first, bands at
    least ``min_thickness`` grain diameters thick, centre lines at least ``min_length`` of the
    line through the points' centre, above half level in ``min_segments`` of ``segments``
    pieces; at most ``max_bands``."""

    max_bands: int = 2
    threshold: float = 8.0
    bin_diameters: float = 0.5
    step_deg: float = 0.5
    separation: float = 10.0
    min_thickness: float = 1.0
    min_length: float = 0.5
    segments: int = 4
    min_segments: int = 3

    def find(self, x, z, value, diameter: float) -> list[Band]:
        """The shear bands of the field ``value`` at the points (x, z) [m], grain diameter
        ``diameter`` [m], strongest first; [] for none."""
        x, z, v = (np.asarray(a, dtype=np.float64) for a in (x, z, value))
        ok = np.isfinite(x) & np.isfinite(z) & np.isfinite(v)
        x, z, v = x[ok], z[ok], v[ok] - np.median(v[ok])
        h = self.bin_diameters * diameter
        bands: list[Band] = []
        keep = np.ones(len(v), dtype=bool)
        exclude = None
        for _ in range(self.max_bands):
            if np.count_nonzero(keep) < 50:
                break
            theta = _best_direction(x[keep], z[keep], v[keep], h, self.step_deg, exclude, self.separation)
            band = _measure(x[keep], z[keep], v[keep], theta, h, diameter, self)
            if band is None:
                break
            bands.append(band)
            t = math.radians(theta)
            s = -(x - x.mean()) * math.sin(t) + (z - z.mean()) * math.cos(t)
            keep &= np.abs(s - band.position) > 1.5 * band.thickness + h  # the next band is looked for well outside this one
            exclude = theta
        return bands


def same_band(a: Band, b: Band, max_turn_deg: float = 10.0) -> bool:
    """Whether two bands (of consecutive snapshots) are the same: directions within
    ``max_turn_deg`` and centre lines within the thicker one's thickness of each other."""
    turn = abs((a.direction_deg - b.direction_deg + 90.0) % 180.0 - 90.0)
    return turn <= max_turn_deg and abs(a.position - b.position) <= max(a.thickness, b.thickness)


def _runs(found: list[list[Band]], max_turn_deg: float, same_band=same_band):
    """For each band of each snapshot: how many snapshots in a row, up to it (back) and from it
    (ahead), hold the same band (``same_band(a, b, max_turn_deg)``)."""
    back = [[1] * len(b) for b in found]
    ahead = [[1] * len(b) for b in found]
    for k in range(1, len(found)):
        for i, b in enumerate(found[k]):
            back[k][i] = 1 + max((back[k - 1][j] for j, a in enumerate(found[k - 1]) if same_band(a, b, max_turn_deg)),
                                 default=0)
    for k in range(len(found) - 2, -1, -1):
        for i, b in enumerate(found[k]):
            ahead[k][i] = 1 + max((ahead[k + 1][j] for j, a in enumerate(found[k + 1]) if same_band(a, b, max_turn_deg)),
                                  default=0)
    return back, ahead


def confirmed(found: list[list[Band]], persist: int = 2, max_turn_deg: float = 10.0,
              same=same_band) -> list[list[Band]]:
    """The bands of each snapshot (BandSearch.find of a series) that are found, as the same band
    (``same``: same_band, or planar_band.same_planar_band for planar bands), in at least
    ``persist`` snapshots in a row, this one among them: a band in a single snapshot is taken for
    noise."""
    back, ahead = _runs(found, max_turn_deg, same)
    return [[b for i, b in enumerate(bands) if back[k][i] + ahead[k][i] - 1 >= persist]
            for k, bands in enumerate(found)]


def onset_index(found: list[list[Band]], persist: int = 2, max_turn_deg: float = 10.0, same=same_band) -> int | None:
    """The onset of localisation in a series of snapshots (the bands BandSearch.find found in each):
    the first snapshot k whose band is found again, the same band (same_band), in the snapshots
    k + 1 … k + persist − 1 (default: in the next one), or None. A band in one snapshot alone,
    or that only the last snapshot has, does not start localisation. ``same``: as for confirmed."""
    _, ahead = _runs(found, max_turn_deg, same)
    return next((k for k in range(len(found)) if any(a >= persist for a in ahead[k])), None)


def onset(strains, fields, diameter: float, persist: int = 2, max_turn_deg: float = 10.0,
          search: BandSearch | None = None) -> float:
    """The onset strain of a snapshot series of fields (x, z, value): the axial strain of the
    snapshot onset_index gives (the first with a band that holds for ``persist`` snapshots in a
    row), or NaN. ``search``: the criteria (default BandSearch(), one band per snapshot)."""
    search = search or BandSearch(max_bands=1)
    found = [search.find(x, z, value, diameter) for x, z, value in fields]
    k = onset_index(found, persist, max_turn_deg)
    return float(strains[k]) if k is not None else math.nan


def persistent_bands(snapshots, fields, find, persist: int, max_turn_deg: float, same=same_band):
    """The bands ``find(snapshot, its incremental shear strain)`` (a list) finds in every snapshot
    after the first, kept where they persist (confirmed), and their onset: (found per snapshot,
    onset_index, the onset's axial strain or None)."""
    found = [[]] + [find(snap, f["shear_strain_increment"]) for snap, f in zip(snapshots[1:], fields.frames[1:])]
    kept = confirmed(found, persist, max_turn_deg, same)
    k = onset_index(kept, persist, max_turn_deg, same)
    return kept, k, (float(snapshots[k].axial_strain) if k is not None else None)


class ShearBands:
    """The shear bands of a test: ``search`` in the incremental shear strain of the central x–z
    slab (``thickness`` [m]) at every snapshot after the first, less a layer of ``margin`` grain
    diameters along the walls and the platens (where the tessellation's hull tetrahedra give
    large spurious strains); a band counts when it is found, the same band, in ``persist``
    snapshots in a row (confirmed), and the onset is onset_index.

    ``compute(snapshots, fields, diameter)`` → self; the result: ``found`` (the confirmed bands of
    each snapshot), ``onset_index`` and ``onset_strain`` (None without an onset) and ``last``
    (the bands of the last snapshot that has any).
    """

    def __init__(self, thickness: float, margin: float = 2.5, search: BandSearch = BandSearch(min_thickness=2.0),
                 persist: int = 2, max_turn_deg: float = 10.0):
        self.thickness, self.margin, self.search = float(thickness), float(margin), search
        self.persist, self.max_turn_deg = persist, max_turn_deg
        self.found: list[list[Band]] = []
        self.onset_index: int | None = None
        self.onset_strain: float | None = None

    def compute(self, snapshots, fields, diameter: float) -> "ShearBands":
        """``snapshots``: analysis.snapshot.Snapshot list; ``fields``: their ParticleFields;
        ``diameter``: the mean grain diameter [m]."""
        margin = self.margin * diameter

        def find(snap, strain):
            pos = snap.sphere_pos
            lo, hi = snap.box()
            m = snap.slab(self.thickness) & (pos[:, 0] > lo[0] + margin) & (pos[:, 0] < hi[0] - margin) & \
                (pos[:, 2] > lo[2] + margin) & (pos[:, 2] < hi[2] - margin)
            return self.search.find(pos[m, 0], pos[m, 2], strain[m], diameter)

        self.found, self.onset_index, self.onset_strain = persistent_bands(snapshots, fields, find, self.persist,
                                                                           self.max_turn_deg)
        return self

    @property
    def last(self) -> list[Band]:
        return next((b for b in reversed(self.found) if b), [])

    def plot(self, ax, index: int, snapshot) -> None:
        """The bands of snapshot ``index`` on ``ax`` (a picture of its x–z slab): their edges."""
        from ..io.field_plots import draw_bands

        draw_bands(ax, self.found[index], snapshot)
