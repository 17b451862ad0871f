"""Pictures of the particle fields in a central x–z slab (matplotlib), and their animation.

For every snapshot, the spheres whose centre lies within ``thickness``/2 of the sample's middle y
are drawn at (x, z), coloured by a field, with one colour scale per field for the whole test
(0 to the 99th percentile over all snapshots, or symmetric for signed fields): incremental and
accumulated rotation, contact-number change, incremental shear strain; the force chains are the
contacts with both spheres in the slab, drawn with a width proportional to the normal force. The
measured shear bands (analysis.shearband) are drawn over the incremental fields. The local
porosity (analysis.porosity.LocalPorosity) is drawn as the x–z map of the grid cells that cross the
slab (their mean in y), over the grid's current box. At the end: the pathlines of the slab's
spheres, and an animation of the incremental shear strain over the test (output.animation: a GIF,
an MP4 made by ffmpeg, from the imageio-ffmpeg package or the PATH, or none).

Every colour bar names its quantity and unit; a whole-number field (the contact-number change)
has one colour per value and whole-number ticks; every picture has its axes x [m] and z [m].
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from ..errors import SpecError  # noqa: E402

ANIMATIONS = ("gif", "mp4", "none")

FIELDS = (("rotation_increment", "incremental rotation [rad]", "viridis", False),
          ("rotation_accumulated", "accumulated rotation [rad]", "viridis", False),
          ("contacts_change_last", "contact-number change since the last snapshot [-]", "coolwarm", True),
          ("shear_strain_increment", "incremental shear strain ε_q [-]", "magma", False))
INTEGER_FIELDS = ("contacts", "contacts_change_start", "contacts_change_last")  # whole numbers


def field_label(name: str) -> str:
    """A field's quantity and unit in words: its FIELDS label, else its name with spaces and
    its unit from analysis.fields.FIELDS ("shear_strain" → "shear strain [-]")."""
    from ..analysis.fields import FIELDS as UNITS

    label = next((label for key, label, _, _ in FIELDS if key == name), None)
    if label is not None:
        return label
    unit = next((unit for key, unit, _ in UNITS if key == name), None)
    return name.replace("_", " ") + (f" [{unit}]" if unit else "")


def integer_scale(limits: tuple[float, float], cmap: str):
    """The colour scale of a whole-number field: the limits widened to the whole numbers round
    them ± 0.5 (at least one step apart) and the colour map ``cmap`` cut into one colour per
    whole number between them; returns (limits, colour map)."""
    lo, hi = math.floor(limits[0]), math.ceil(limits[1])
    hi = max(hi, lo + 1)
    return (lo - 0.5, hi + 0.5), matplotlib.colormaps[cmap].resampled(hi - lo + 1)


def colour_bar(fig, mappable, ax, label: str, integer: bool = False):
    """A colour bar beside ``ax`` labelled ``label`` (quantity [unit]); with ``integer`` its ticks
    are whole numbers."""
    bar = fig.colorbar(mappable, ax=ax, shrink=0.7)
    bar.set_label(label, fontsize=9)
    if integer:
        bar.ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    return bar


def label_axes(ax) -> None:
    """The x–z pictures' axis labels, in metres."""
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")


def _save(fig, path: Path) -> Path:
    """Write a field picture and close its figure."""
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def colour_limits(values: list[np.ndarray], signed: bool) -> tuple[float, float]:
    """The colour scale of a field over pictures: 0 to the 99th percentile of ``values``, or ±
    the 99th percentile of |values| for a ``signed`` field."""
    data = np.concatenate([v[np.isfinite(v)] for v in values]) if values else np.zeros(1)
    if data.size == 0:
        return 0.0, 1.0
    top = float(np.percentile(np.abs(data) if signed else data, 99)) or 1.0
    return (-top, top) if signed else (0.0, top)


def view_box(snapshot) -> tuple[float, float, float, float]:
    """(x0, x1, z0, z1) [m] of the x–z pictures: the sample's box (Snapshot.box: the walls that
    bound it, else the spheres' extent; a membrane's x walls are parked away)."""
    lo, hi = snapshot.box()
    return float(lo[0]), float(hi[0]), float(lo[2]), float(hi[2])


def draw_bands(ax, bands, snapshot):
    """The edges of ``bands`` (analysis.shearband.Band) on a picture of the snapshot's x–z slab."""
    x0, x1, z0, z1 = view_box(snapshot)
    x = snapshot.sphere_pos[:, 0]
    z = snapshot.sphere_pos[:, 2]
    cx, cz = float(np.mean(x)), float(np.mean(z))
    for b in bands:
        t = math.radians(b.direction_deg)
        d = np.array([math.cos(t), math.sin(t)])
        n = np.array([-math.sin(t), math.cos(t)])
        c = np.array([cx, cz]) + b.position * n
        length = 2 * max(x1 - x0, z1 - z0)
        for off in (-0.5 * b.thickness, 0.5 * b.thickness):
            p0, p1 = c + off * n - length * d, c + off * n + length * d
            ax.plot([p0[0], p1[0]], [p0[1], p1[1]], color="cyan", lw=1.0, ls="--")
    ax.set_xlim(x0, x1)
    ax.set_ylim(z0, z1)


def draw_slab(ax, snapshot, mask, values, limits, cmap, title):
    """The spheres ``mask`` of the snapshot at their (x, z), to scale, coloured by ``values`` (N,)."""
    pos, r = snapshot.sphere_pos[mask], snapshot.sphere_radius[mask]
    x0, x1, z0, z1 = view_box(snapshot)
    ax.set_xlim(x0, x1)
    ax.set_ylim(z0, z1)
    ax.set_aspect("equal")
    ax.apply_aspect()
    # marker diameter in points from the radius in metres: the axes' width in points over its span
    points_per_metre = ax.get_window_extent().width * 72.0 / ax.figure.dpi / max(x1 - x0, 1e-12)
    sc = ax.scatter(pos[:, 0], pos[:, 2], s=(2 * r * points_per_metre) ** 2, c=values[mask], cmap=cmap,
                    vmin=limits[0], vmax=limits[1], linewidths=0)
    ax.set_title(title, fontsize=9)
    label_axes(ax)
    return sc


def plot_porosity(ax, snapshot, porosity, thickness: float, limits, title: str):
    """The local porosity (an analysis.porosity.PorosityMap) of the grid cells that cross the
    slab, averaged over them in y, as an x–z map over the grid's current box."""
    grid, lo, hi = porosity.porosity, porosity.lo, porosity.hi
    ny = grid.shape[1]
    box_lo, box_hi = snapshot.box()
    middle = 0.5 * (box_lo[1] + box_hi[1])
    edges = np.linspace(lo[1], hi[1], ny + 1)
    cross = (edges[1:] >= middle - 0.5 * thickness) & (edges[:-1] <= middle + 0.5 * thickness)
    if not cross.any():
        cross[:] = True
    layer = grid[:, cross, :].mean(axis=1)
    xe = np.linspace(lo[0], hi[0], grid.shape[0] + 1)
    ze = np.linspace(lo[2], hi[2], grid.shape[2] + 1)
    mesh = ax.pcolormesh(xe, ze, layer.T, cmap="cividis", vmin=limits[0], vmax=limits[1])
    x0, x1, z0, z1 = view_box(snapshot)
    ax.set_xlim(x0, x1)
    ax.set_ylim(z0, z1)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    label_axes(ax)
    return mesh


def plot_planar_section(ax, snapshot, values, band, thickness: float, limits, cmap="magma"):
    """The section through a planar band (analysis.planar_band.PlanarBand) along its dip: the
    spheres within thickness/2 of the vertical plane through the centre of the points that holds
    the dip direction u = (cos α, sin α, 0), at (t, z) with t = u·(x − centre), coloured by
    ``values``; the band's edges are the lines sin δ·t + cos δ·(z − z_centre) = position ± its
    thickness/2. Returns the scatter."""
    pos, r = snapshot.sphere_pos, snapshot.sphere_radius
    centre = pos.mean(axis=0)
    a, dip = math.radians(band.dip_direction_deg), math.radians(band.dip_deg)
    u = np.array([math.cos(a), math.sin(a), 0.0])
    w = np.array([-math.sin(a), math.cos(a), 0.0])  # across the section
    rel = pos - centre
    mask = np.abs(rel @ w) <= 0.5 * thickness
    tt, zz = rel[mask] @ u, pos[mask, 2]
    t0, t1 = float((rel @ u).min()), float((rel @ u).max())
    z0, z1 = float(pos[:, 2].min()), float(pos[:, 2].max())
    ax.set_xlim(t0, t1)
    ax.set_ylim(z0, z1)
    ax.set_aspect("equal")
    ax.apply_aspect()
    points_per_metre = ax.get_window_extent().width * 72.0 / ax.figure.dpi / max(t1 - t0, 1e-12)
    sc = ax.scatter(tt, zz, s=(2 * r[mask] * points_per_metre) ** 2, c=values[mask], cmap=cmap,
                    vmin=limits[0], vmax=limits[1], linewidths=0)
    line = np.array([t0, t1])
    for off in (-0.5 * band.thickness, 0.5 * band.thickness):
        if abs(math.cos(dip)) > 1e-6:
            ax.plot(line, centre[2] + (band.position + off - math.sin(dip) * line) / math.cos(dip), color="cyan",
                    lw=1.0, ls="--")
        else:  # a vertical band
            ax.axvline(band.position + off, color="cyan", lw=1.0, ls="--")
    ax.set_xlim(t0, t1)
    ax.set_ylim(z0, z1)
    ax.set_xlabel(f"along the dip direction {band.dip_direction_deg:.0f}° [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(f"section through the planar band: dip {band.dip_deg:.1f}°,\n"
                 f"{band.thickness_diameters:.1f} grain diameters thick; ε1 = {100 * snapshot.axial_strain:.2f} %",
                 fontsize=9)
    return sc


def plot_fields(snapshots, fields, bands, folder: Path, thickness: float, porosity=None,
                animation: str = "gif", planar=None) -> list[Path]:
    """All field pictures of a test into ``folder`` (plots/fields/); returns their paths.
    ``snapshots``: analysis.snapshot.Snapshot list; ``fields``: their analysis.fields.ParticleFields;
    ``bands``: their analysis.shearband.ShearBands (drawn over the incremental fields);
    ``porosity``: their analysis.porosity.LocalPorosity, drawn for the slab; ``planar``: their
    analysis.planar_band.PlanarBands (the section through the last planar band, when there is one);
    ``animation``: "gif", "mp4" (needs ffmpeg: the imageio-ffmpeg package or one on the PATH)
    or "none"."""
    if animation not in ANIMATIONS:
        raise SpecError("output.animation", animation, "'gif', 'mp4' or 'none'")
    if animation == "mp4" and ffmpeg_path() is None:
        raise _no_ffmpeg()  # before drawing anything
    folder.mkdir(parents=True, exist_ok=True)
    masks = [s.slab(thickness) for s in snapshots]
    frames, found = fields.frames, bands.found
    written = []
    for key, label, cmap, signed in FIELDS:
        limits = colour_limits([f[key][m] for f, m in zip(frames[1:], masks[1:])] or [frames[0][key]], signed)
        integer = key in INTEGER_FIELDS
        if integer:
            limits, cmap = integer_scale(limits, cmap)
        for k, (snap, f, mask) in enumerate(zip(snapshots, frames, masks)):
            if k == 0 and key != "rotation_accumulated":
                continue  # no increment at the first snapshot
            fig, ax = plt.subplots(figsize=(4.2, 7.0))
            quantity = label.split(" [")[0]  # (the unit is on the colour bar)
            sc = draw_slab(ax, snap, mask, f[key], limits, cmap, f"{quantity}\nε1 = {100 * snap.axial_strain:.2f} %")
            colour_bar(fig, sc, ax, label, integer)
            if key in ("shear_strain_increment", "rotation_increment") and found[k]:
                draw_bands(ax, found[k], snap)
            written.append(_save(fig, folder / f"{key}_{k:05d}.png"))
    for k, (snap, mask) in enumerate(zip(snapshots, masks)):
        ids = np.flatnonzero(mask)
        inside = np.zeros(len(mask), dtype=bool)
        inside[ids] = True
        pairs = snap.contact_pair
        keep = inside[pairs[:, 0]] & inside[pairs[:, 1]]
        fn = snap.contact_normal_force[keep]
        p = snap.sphere_pos
        segs = np.stack([p[pairs[keep, 0]][:, [0, 2]], p[pairs[keep, 1]][:, [0, 2]]], axis=1)
        fig, ax = plt.subplots(figsize=(4.2, 7.0))
        top = float(np.percentile(fn, 99)) if fn.size else 1.0
        ax.add_collection(LineCollection(segs, linewidths=3.0 * np.clip(fn / top, 0, 1), colors="k"))
        x0, x1, z0, z1 = view_box(snap)
        ax.set_xlim(x0, x1)
        ax.set_ylim(z0, z1)
        ax.set_aspect("equal")
        ax.set_title(f"force chains: line width ∝ normal force,\nfull width at {top:.3g} N (99th percentile); "
                     f"ε1 = {100 * snap.axial_strain:.2f} %", fontsize=9)
        label_axes(ax)
        written.append(_save(fig, folder / f"force_chains_{k:05d}.png"))
    # pathlines of the slab's spheres over the whole test
    mask = masks[0]
    tracks = np.stack([s.sphere_pos[mask][:, [0, 2]] for s in snapshots], axis=1)
    fig, ax = plt.subplots(figsize=(4.2, 7.0))
    ax.add_collection(LineCollection(tracks, linewidths=0.6, colors="C0"))
    x0, x1, z0, z1 = view_box(snapshots[0])
    ax.set_xlim(x0, x1)
    ax.set_ylim(z0, z1)
    ax.set_aspect("equal")
    ax.set_title(f"pathlines of the slab's spheres\nε1 = {100 * snapshots[0].axial_strain:.2f} to "
                 f"{100 * snapshots[-1].axial_strain:.2f} %", fontsize=9)
    label_axes(ax)
    written.append(_save(fig, folder / "pathlines.png"))
    if porosity is not None:
        limits = porosity.limits()
        for k, snap in enumerate(snapshots):
            fig, ax = plt.subplots(figsize=(4.2, 7.0))
            mesh = porosity.plot(ax, k, snap, thickness, limits)
            colour_bar(fig, mesh, ax, "local porosity [-]")
            written.append(_save(fig, folder / f"local_porosity_{k:05d}.png"))
    last = next((k for k in range(len(snapshots) - 1, -1, -1) if planar is not None and planar.found[k]), None)
    if last is not None:
        key = "shear_strain_increment"
        values = frames[last][key]
        fig, ax = plt.subplots(figsize=(4.2, 7.0))
        sc = plot_planar_section(ax, snapshots[last], values, planar.found[last], thickness,
                                 colour_limits([values], signed=False))
        colour_bar(fig, sc, ax, field_label(key))
        written.append(_save(fig, folder / "planar_band_section.png"))
    if animation != "none":
        written.append(animate(snapshots, frames, masks, found, folder / f"shear_strain_increment.{animation}"))
    return written


def _no_ffmpeg() -> SpecError:
    return SpecError("output.animation", "mp4", "an ffmpeg binary: pip install imageio-ffmpeg (or put ffmpeg on the "
                                                "PATH), or use 'gif'")


def ffmpeg_path() -> str | None:
    """The ffmpeg binary: imageio-ffmpeg's, else one on the PATH, else None."""
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception:  # not installed, or its binary missing
        import shutil

        return shutil.which("ffmpeg")


def animate(snapshots, frames, masks, bands, path: Path, key: str = "shear_strain_increment") -> Path:
    """An animation of one incremental field over the test (one frame per snapshot after the
    first): a GIF, or an MP4 (H.264 by ffmpeg) when ``path`` ends in .mp4. ``frames``: the
    ParticleFields frames; ``masks``: the slab of each snapshot; ``bands``: the bands of each."""
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter

    path = Path(path)
    if path.suffix == ".mp4":
        exe = ffmpeg_path()
        if exe is None:
            raise _no_ffmpeg()
        matplotlib.rcParams["animation.ffmpeg_path"] = exe
        # yuv420p: the pixel format every player takes (it needs even frame sizes: see savefig)
        writer = FFMpegWriter(fps=4, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = PillowWriter(fps=4)

    limits = colour_limits([f[key][m] for f, m in zip(frames[1:], masks[1:])] or [frames[0][key]], False)
    fig, ax = plt.subplots(figsize=(4.2, 7.0))
    shown = list(range(1, len(snapshots))) or [0]
    scale = matplotlib.cm.ScalarMappable(matplotlib.colors.Normalize(*limits), "magma")
    colour_bar(fig, scale, ax, field_label(key))  # one bar for every frame: the scale is the whole test's

    def draw(k):
        ax.clear()
        draw_slab(ax, snapshots[k], masks[k], frames[k][key], limits, "magma",
                  f"{field_label(key).split(' [')[0]}, ε1 = {100 * snapshots[k].axial_strain:.2f} %")
        if bands[k]:
            draw_bands(ax, bands[k], snapshots[k])

    anim = FuncAnimation(fig, draw, frames=shown)
    anim.save(path, writer=writer, dpi=80)
    plt.close(fig)
    return path
