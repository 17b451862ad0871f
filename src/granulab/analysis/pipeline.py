"""The particle-field pipeline of a results folder: from its snapshots.h5 to the local porosity
maps (fields.h5), the ParaView files (vtk/), the shear bands and the field pictures.

    from granulab.analysis.pipeline import analyse_fields
    results = analyse_fields("results/demo", vtk=True, pictures=True)   # for summary.json
"""

from __future__ import annotations

import time
from pathlib import Path

from ..progress import phase

BAND_MARGIN = 2.5          # grain diameters along the walls left out of the band search
BAND_MIN_THICKNESS = 2.0   # grain diameters: a thinner peak in a measured field is not a band
POROSITY_CELL = 4.0        # grain diameters: the default side of a local porosity cell
POROSITY_VOXEL = 0.2       # grain diameters: the voxel side of the local porosity (cell error < 0.01)


def analyse_fields(folder: str | Path, vtk: bool = True, pictures: bool = False,
                   slab_thickness: float | None = None, bands: bool = True, animation: str = "gif",
                   porosity_cells=None, timings: dict | None = None) -> dict:
    """Particle fields of a results folder from its snapshots.h5: the local porosity maps
    (fields.h5), the vtk/ files, the shear bands (analysis.shearband on the incremental shear
    strain of the central x–z slab at every snapshot, less BAND_MARGIN along the walls and the
    platens; a band counts when found in two snapshots in a row: shearband.ShearBands), the
    planar band in 3-D of the whole specimen (planar_band.PlanarBands: its normal, dip, dip
    direction, thickness and position, its onset, and whether the specimen ends banded or
    diffuse) and,
    with ``pictures``, plots/fields/ (with an ``animation``: "gif", "mp4" or "none"). Only what is written is computed: with none of
    vtk, pictures and bands, nothing. ``porosity_cells`` (nx, ny, nz) of the porosity grid
    (default: cells of about POROSITY_CELL grain diameters); ``timings`` gets the seconds of each
    part. Returns the results for summary.json. Where progress is shown (granulab run, granulab
    report --fields) a bar counts the parts."""
    with phase("field output", total=4 + int(vtk) + int(pictures), unit="part") as bar:
        return _analyse(Path(folder), vtk, pictures, slab_thickness, bands, animation, porosity_cells,
                        {} if timings is None else timings, bar)


def _analyse(folder, vtk, pictures, slab_thickness, bands, animation, porosity_cells, clock, bar) -> dict:
    """analyse_fields, its parts timed into ``clock`` and counted on ``bar``."""
    from ..io.snapshots import FIELD_KEYS, read_snapshots, write_fields
    from .fields import ParticleFields
    from .porosity import LocalPorosity, default_cells
    from .bulging import localisation, radial_profile
    from .planar_band import PlanarBands, PlanarBandSearch
    from .shearband import BandSearch, ShearBands

    t = time.perf_counter()
    done = 0

    def lap(name, next_part=""):
        nonlocal t, done
        now = time.perf_counter()
        clock[name] = clock.get(name, 0.0) + now - t
        t = now
        done += 1
        bar.update(done, next=next_part) if next_part else bar.update(done)

    snaps = read_snapshots(folder / "snapshots.h5", keys=FIELD_KEYS)
    diameter = snaps[0].mean_grain_diameter()
    lo, hi = snaps[0].box()  # (walls moved away from the sample, as with a membrane, do not count)
    thickness = slab_thickness if slab_thickness is not None else min(hi[1] - lo[1], 6 * diameter)
    out = dict(slab_thickness=thickness, mean_grain_diameter=diameter)
    lap("read", "strain and fields")
    if not (vtk or pictures or bands):
        return out
    fields = ParticleFields().compute(snaps)
    lap("strain and fields", "porosity maps")
    cells = tuple(int(c) for c in porosity_cells) if porosity_cells is not None else \
        default_cells(hi - lo, diameter, POROSITY_CELL)
    porosity = LocalPorosity(cells, POROSITY_VOXEL * diameter).compute(snaps)
    write_fields(folder / "fields.h5", snaps, porosity.maps, porosity.cells, porosity.voxel)
    out.update(porosity_cells=list(cells))
    lap("porosity", "shear bands" if bands else "")
    shear_bands = ShearBands(thickness, margin=BAND_MARGIN, search=BandSearch(min_thickness=BAND_MIN_THICKNESS))
    if bands:
        shear_bands.compute(snaps, fields, diameter)
        planar = PlanarBands(margin=BAND_MARGIN, search=PlanarBandSearch(min_thickness=BAND_MIN_THICKNESS))
        planar.compute(snaps, fields, diameter)
    else:
        shear_bands.found = [[] for _ in snaps]  # (none looked for: the pictures draw none)
        planar = None
    lap("bands", "vtk/" if vtk else "pictures" if pictures else "")
    if vtk:
        from ..io.vtk import write_series

        write_series(folder / "vtk", snaps, fields, porosity)
        lap("vtk", "pictures" if pictures else "")
    if pictures:
        from ..io.field_plots import plot_fields
        from ..io.specimen_plots import plot_specimen

        plot_fields(snaps, fields, shear_bands, folder / "plots" / "fields", thickness, porosity=porosity,
                    animation=animation, planar=planar)
        plot_specimen(snaps, folder / "plots" / "fields" / "deformed_specimen.png")
        lap("pictures")
    profile = radial_profile(snaps[-1])
    if profile is not None:
        out.update(radial_profile=profile.as_dict(), bulging=profile.bulging)
    if bands:
        out.update(shear_bands=[b.as_dict() for b in shear_bands.last], band_onset_strain=shear_bands.onset_strain,
                   planar_band=planar.last.as_dict() if planar.last is not None else None,
                   planar_band_onset_strain=planar.onset_strain,
                   localisation=localisation(planar.found[-1] if planar.found else None, profile))
    return out
