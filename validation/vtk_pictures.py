"""Pictures of a results folder's vtk/ output as ParaView (5.11 or later) shows them, drawn
offscreen with the vtk package, so that a tutorial can show what the reader will see.

    python validation/vtk_pictures.py FOLDER [-o OUTDIR] [--snapshot last|N] [--prefix PREFIX]
                                      [--pictures particles force_chains membrane shear_strain]

FOLDER is a results folder of `granulab run` (the one with vtk/ inside); the pictures go to
OUTDIR (default FOLDER) as PREFIX + the names below (PREFIX default "paraview_"; --pictures: a
few of them, default all; membrane only where the folder has membrane.pvd). --snapshot picks
the snapshot: "last" (the default) or its index N in the .pvd files (0 = the first). The
script prints the numbers that the steps below take from the data (centre, mean radius, mean
force, colour ranges).

Each picture is what these ParaView steps give. Common to all of them:

    a. Edit → Settings… → Color Palette → Load Palette: "White Background" (white view, black text).
    b. File → Open… the .pvd file in vtk/ → Apply. The time is the axial strain in %: go to the
       last time with the "Last Frame" button of the VCR Controls toolbar before adding filters.
    c. Camera: the "Set view direction to +Y" button of the Camera Controls toolbar (looking
       along +y: x to the right, z up), then "Reset Camera" and zoom in a little (mouse wheel).
    d. Colour legend: the "Toggle Color Legend Visibility" button; "Edit Color Legend
       Properties" sets its Title (the titles below). Colour map: the default "Cool to Warm".
    e. Sources → Annotation → Annotate Time, Format "axial strain = {time:.2f} %".

paraview_particles.png — the spheres coloured by their displacement since the first snapshot,
the half y > centre of the sample (the cut face shows its inside):
    1. Open particles.pvd → Apply (one point per sphere at its centre; hide it with the eye).
    2. Filters → Alphabetical → Clip: Clip Type "Plane", Origin the centre of the data (the
       default), Normal 0 1 0, uncheck Invert (checked, the default, it keeps y < centre),
       uncheck Show Plane → Apply.
    3. With Clip1 selected, Filters → Alphabetical → Glyph: Glyph Type "Sphere" (advanced
       properties, the gear: Theta Resolution 16, Phi Resolution 16), Orientation Array "No
       orientation array", Scale Array "radius", Scale Factor 2 (the sphere glyph has radius
       0.5: scaled by 2·radius it is the grain), Masking: Glyph Mode "All Points" (the default
       draws at most 5000 spheres, spread evenly) → Apply.
    4. Coloring of Glyph1: "displacement_magnitude" (the same as displacement, Magnitude), then
       "Rescale to Data Range" (the range is set at the time of Apply). Legend title
       "displacement magnitude [m]".

paraview_force_chains.png — the contacts that carry more than the mean normal force, each a tube
between the two centres, its radius and colour by the contact's normal force:
    1. Open contacts.pvd → Apply (one line per contact; cell data normal_force, shear_force).
    2. Filters → Alphabetical → Threshold: Scalars "normal_force", Threshold Method "Above Upper
       Threshold", Upper Threshold the mean normal force (the script prints it; Information
       tab: the data range of normal_force, or Filters → Descriptive Statistics) → Apply.
    3. Filters → Alphabetical → Shrink: Shrink Factor 1 → Apply (each line gets points of its
       own, so that the next filter gives them the line's force, not a mean over the
       neighbours).
    4. Filters → Alphabetical → Cell Data to Point Data → Apply.
    5. Filters → Alphabetical → Extract Surface → Apply (the Tube filter takes polygonal data).
    6. Filters → Alphabetical → Tube: Scalars "normal_force", Vary Radius "By Scalar", Number of
       Sides 8, Radius 0.1 × the mean sphere radius (printed; the weakest tube), Radius Factor
       5 (the strongest: half the mean radius) → Apply.
    7. Coloring of Tube1: "normal_force"; "Rescale to Custom Range": the mean force … the 99th
       percentile (printed; a few strongest contacts would leave the rest blue). Legend title
       "normal force [N]".

paraview_membrane.png (only with a flexible boundary: membrane.pvd) — the membrane sheets
coloured by the displacement of their nodes since the first snapshot, and the spheres in grey
where no sheet hides them, seen from above the x+, y− corner:
    1. Open membrane.pvd → Apply. Coloring: "displacement", Magnitude; "Rescale to Data Range".
       Legend title "membrane displacement magnitude [m]".
    2. Select particles.pvd (opened a second time, or without Clip1) and add the Glyph of
       paraview_particles.png step 3 to it; Coloring "Solid Color" (light grey).
    3. Camera: "Set view direction to +Y", then the "Adjust Camera" dialog (the camera button
       at the left of the view's toolbar): Azimuth 50 → Apply, Elevation 15 → Apply; Close;
       "Reset Camera".

paraview_shear_strain.png — the spheres of a central slab across y (centres within two mean
radii of the centre: a slab two mean diameters thick), coloured by their shear strain ε_q
since the first snapshot:
    1. Open particles.pvd → Apply.
    2. Filters → Alphabetical → Clip: Clip Type "Plane", Origin (x_c, y_c − 2·r_mean, z_c),
       Normal 0 1 0, uncheck Invert → Apply; on Clip1 a second Clip: Origin
       (x_c, y_c + 2·r_mean, z_c), Normal 0 1 0, Invert checked (the default) → Apply.
       (x_c, y_c, z_c) is the centre of the data (the middle of the Bounds on the Information
       tab) and r_mean the mean of radius: the script prints both.
    3. The Glyph of paraview_particles.png step 3, on Clip2.
    4. Coloring of Glyph1: "shear_strain"; "Rescale to Custom Range" 0 … the 98th percentile
       (printed: a few grains at the walls with the largest strains would leave the rest blue).
       Legend title "shear strain ε_q [-]" ("shear_strain_increment": the strain since the
       snapshot before).

The arrays and their units: granulab/io/vtk.py (SI units: displacement in m, forces in N).
"""

from __future__ import annotations

import argparse
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import vtk
from vtk.util.numpy_support import vtk_to_numpy

SIZE = (800, 800)  # pixels
AZIMUTH, ELEVATION = 50.0, 15.0  # the membrane picture: from above the x+, y− corner [°]
FONT = 22  # points, the legend's title; its labels 20
try:  # VTK's own font has no ε and draws [ ] as ( ): matplotlib's DejaVu Sans where there is one
    from matplotlib import font_manager
    FONT_FILE = font_manager.findfont("DejaVu Sans", fallback_to_default=False)
except Exception:
    FONT_FILE = None
vtk.vtkLogger.SetStderrVerbosity(vtk.vtkLogger.VERBOSITY_ERROR)  # no warning on the missing X display


def snapshot_file(pvd: Path, snapshot: str) -> tuple[Path, float]:
    """The data file of a .pvd collection at ``snapshot`` ("last" or an index) and its time [%]."""
    sets = sorted(ET.parse(pvd).getroot().iter("DataSet"), key=lambda d: float(d.get("timestep")))
    d = sets[-1] if snapshot == "last" else sets[int(snapshot)]
    return pvd.parent / d.get("file"), float(d.get("timestep"))


def read(path: Path):
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def point_array(data, name: str) -> np.ndarray:
    return vtk_to_numpy(data.GetPointData().GetArray(name))


def cool_to_warm(lo: float, hi: float):
    """ParaView's default colour map "Cool to Warm" over [lo, hi]; vectors by their magnitude."""
    lut = vtk.vtkColorTransferFunction()
    lut.SetColorSpaceToDiverging()
    lut.AddRGBPoint(lo, 0.231, 0.298, 0.753)
    lut.AddRGBPoint(hi if hi > lo else lo + 1.0, 0.706, 0.016, 0.150)
    lut.SetVectorModeToMagnitude()
    lut.SetNanColor(0.75, 0.75, 0.75)
    return lut


def clip(data, origin, normal, keep_normal_side: bool):
    """ParaView's Clip (Clip Type Plane); keep_normal_side: Invert unchecked."""
    plane = vtk.vtkPlane()
    plane.SetOrigin(*origin)
    plane.SetNormal(*normal)
    c = vtk.vtkTableBasedClipDataSet()
    c.SetInputData(data)
    c.SetClipFunction(plane)
    c.SetInsideOut(not keep_normal_side)
    c.Update()
    return c.GetOutput()


def spheres(data, resolution: int = 16):
    """ParaView's Glyph: Glyph Type Sphere, Scale Array radius, Scale Factor 2, All Points."""
    source = vtk.vtkSphereSource()  # radius 0.5
    source.SetThetaResolution(resolution)
    source.SetPhiResolution(resolution)
    g = vtk.vtkGlyph3D()
    g.SetInputData(data)
    g.SetSourceConnection(source.GetOutputPort())
    g.SetInputArrayToProcess(0, 0, 0, vtk.vtkDataObject.FIELD_ASSOCIATION_POINTS, "radius")
    g.SetScaleModeToScaleByScalar()
    g.SetScaleFactor(2.0)
    g.OrientOff()
    g.Update()
    return g.GetOutput()


def actor(polydata, array: str | None = None, lut=None, color=(0.8, 0.8, 0.8)):
    """A surface coloured by the point array ``array`` through ``lut``, or in one colour."""
    mapper = vtk.vtkPolyDataMapper()
    mapper.SetInputData(polydata)
    if array is None:
        mapper.ScalarVisibilityOff()
    else:
        mapper.SetScalarModeToUsePointFieldData()
        mapper.SelectColorArray(array)
        mapper.SetLookupTable(lut)
        mapper.UseLookupTableScalarRangeOn()
    a = vtk.vtkActor()
    a.SetMapper(mapper)
    if array is None:
        a.GetProperty().SetColor(*color)
    return a


def style(text, size: int = FONT):
    """Black, plain text of ``size`` points."""
    text.SetColor(0, 0, 0)
    text.SetFontSize(size)
    text.BoldOff()
    text.ItalicOff()
    text.ShadowOff()
    if FONT_FILE:
        text.SetFontFamily(vtk.VTK_FONT_FILE)
        text.SetFontFile(FONT_FILE)


def legend(lut, title: str):
    bar = vtk.vtkScalarBarActor()
    bar.SetLookupTable(lut)
    bar.SetTitle(title)
    bar.SetNumberOfLabels(5)
    bar.SetLabelFormat("%.3g")
    bar.UnconstrainedFontSizeOn()
    bar.SetVerticalTitleSeparation(12)
    style(bar.GetTitleTextProperty())
    style(bar.GetLabelTextProperty(), FONT - 2)
    bar.SetPosition(0.80, 0.12)
    bar.SetPosition2(0.12, 0.72)
    bar.SetBarRatio(0.3)
    return bar


def render(path: Path, actors, bar, time: float, azimuth: float = 0.0, elevation: float = 0.0,
           zoom: float = 1.05, shift: float = 0.06):
    """The view: white, camera looking along +y (x right, z up), then turned by ``azimuth`` and
    ``elevation`` [°]; the axes triad lower left, the time upper left, the legend right. The
    sample is moved ``shift`` of the view width to the left, clear of the legend."""
    ren = vtk.vtkRenderer()
    ren.SetBackground(1, 1, 1)
    for a in actors:
        ren.AddActor(a)
    ren.AddViewProp(bar)
    ren.RemoveAllLights()
    vtk.vtkLightKit().AddLightsToRenderer(ren)  # ParaView's lighting
    cam = ren.GetActiveCamera()
    cam.SetPosition(0, -1, 0)
    cam.SetFocalPoint(0, 0, 0)
    cam.SetViewUp(0, 0, 1)
    ren.ResetCamera()
    cam.Azimuth(azimuth)
    cam.Elevation(elevation)
    cam.OrthogonalizeViewUp()
    ren.ResetCamera()
    cam.Zoom(zoom)
    ren.ResetCameraClippingRange()
    w, h = cam.GetWindowCenter()
    cam.SetWindowCenter(w + 2 * shift, h)

    text = vtk.vtkTextActor()
    text.SetInput(f"axial strain = {time:.2f} %")
    style(text.GetTextProperty())
    text.SetPosition(14, SIZE[1] - 34)
    ren.AddViewProp(text)

    axes_ren = vtk.vtkRenderer()  # ParaView's orientation axes
    axes_ren.SetViewport(0.0, 0.0, 0.2, 0.2)
    axes_ren.SetLayer(1)
    axes_ren.InteractiveOff()
    axes = vtk.vtkAxesActor()
    axes.SetShaftTypeToCylinder()
    axes.SetTotalLength(1, 1, 1)
    for caption in (axes.GetXAxisCaptionActor2D(), axes.GetYAxisCaptionActor2D(), axes.GetZAxisCaptionActor2D()):
        style(caption.GetCaptionTextProperty())
    axes_ren.AddActor(axes)
    axes_cam = axes_ren.GetActiveCamera()
    direction = np.subtract(cam.GetFocalPoint(), cam.GetPosition())
    axes_cam.SetFocalPoint(0, 0, 0)
    axes_cam.SetPosition(*(-4 * direction / np.linalg.norm(direction)))
    axes_cam.SetViewUp(cam.GetViewUp())
    axes_ren.ResetCamera()

    window = vtk.vtkEGLRenderWindow() if hasattr(vtk, "vtkEGLRenderWindow") else vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(*SIZE)
    window.SetNumberOfLayers(2)
    window.SetMultiSamples(4)
    window.AddRenderer(ren)
    window.AddRenderer(axes_ren)
    window.Render()
    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.ReadFrontBufferOff()
    grab.Update()
    png = vtk.vtkPNGWriter()
    png.SetFileName(str(path))
    png.SetCompressionLevel(9)
    png.SetInputConnection(grab.GetOutputPort())
    png.Write()
    window.Finalize()
    try:  # 256 colours (dithered): a third of the size
        from PIL import Image
        Image.open(path).convert("RGB").quantize(256, Image.Quantize.FASTOCTREE).save(path, optimize=True)
    except ImportError:
        pass
    print(f"{path.name}: written, {path.stat().st_size / 1024:.0f} KB")


def centre(data) -> np.ndarray:
    b = data.GetBounds()
    return np.array([(b[0] + b[1]) / 2, (b[2] + b[3]) / 2, (b[4] + b[5]) / 2])


def particles_picture(vtk_dir: Path, snapshot: str, out: Path):
    path, time = snapshot_file(vtk_dir / "particles.pvd", snapshot)
    data = read(path)
    c = centre(data)
    half = clip(data, c, (0, 1, 0), keep_normal_side=True)
    lo, hi = half.GetPointData().GetArray("displacement_magnitude").GetRange()
    print(f"{out.name}: centre {np.round(c, 5).tolist()} m, displacement magnitude {lo:.3g} … {hi:.3g} m")
    lut = cool_to_warm(lo, hi)
    render(out, [actor(spheres(half), "displacement_magnitude", lut)], legend(lut, "displacement\nmagnitude [m]"), time)


def force_chains_picture(vtk_dir: Path, snapshot: str, out: Path):
    path, time = snapshot_file(vtk_dir / "contacts.pvd", snapshot)
    r_mean = float(point_array(read(snapshot_file(vtk_dir / "particles.pvd", snapshot)[0]), "radius").mean())
    contacts = read(path)
    mean = float(vtk_to_numpy(contacts.GetCellData().GetArray("normal_force")).mean())
    print(f"{out.name}: mean normal force {mean:.4g} N, mean sphere radius {r_mean:.5f} m")
    pipeline = [vtk.vtkThreshold(), vtk.vtkShrinkFilter(), vtk.vtkCellDataToPointData(), vtk.vtkDataSetSurfaceFilter(),
                vtk.vtkTubeFilter()]
    strong = pipeline[0]
    strong.SetInputArrayToProcess(0, 0, 0, vtk.vtkDataObject.FIELD_ASSOCIATION_CELLS, "normal_force")
    strong.SetThresholdFunction(vtk.vtkThreshold.THRESHOLD_UPPER)
    strong.SetUpperThreshold(mean)
    strong.SetInputData(contacts)
    pipeline[1].SetShrinkFactor(1.0)
    tube = pipeline[-1]
    tube.SetInputArrayToProcess(0, 0, 0, vtk.vtkDataObject.FIELD_ASSOCIATION_POINTS, "normal_force")
    tube.SetVaryRadiusToVaryRadiusByScalar()
    tube.SetNumberOfSides(8)
    tube.SetRadius(0.1 * r_mean)
    tube.SetRadiusFactor(5.0)
    for a, b in zip(pipeline, pipeline[1:]):
        b.SetInputConnection(a.GetOutputPort())
    tube.Update()
    top = float(np.percentile(vtk_to_numpy(contacts.GetCellData().GetArray("normal_force")), 99))
    print(f"{out.name}: colour range {mean:.3g} … {top:.3g} N (the mean force … the 99th percentile)")
    lut = cool_to_warm(mean, top)
    render(out, [actor(tube.GetOutput(), "normal_force", lut)], legend(lut, "normal force [N]"), time)


def membrane_picture(vtk_dir: Path, snapshot: str, out: Path):
    path, time = snapshot_file(vtk_dir / "membrane.pvd", snapshot)
    membrane = vtk.vtkDataSetSurfaceFilter()
    membrane.SetInputData(read(path))
    membrane.Update()
    surface = membrane.GetOutput()
    lo, hi = surface.GetPointData().GetArray("displacement").GetRange(-1)
    print(f"{out.name}: membrane displacement magnitude {lo:.3g} … {hi:.3g} m")
    lut = cool_to_warm(lo, hi)
    grains = spheres(read(snapshot_file(vtk_dir / "particles.pvd", snapshot)[0]), resolution=12)
    render(out, [actor(surface, "displacement", lut), actor(grains, color=(0.82, 0.82, 0.82))],
           legend(lut, "membrane\ndisplacement\nmagnitude [m]"), time, azimuth=AZIMUTH, elevation=ELEVATION, zoom=0.95)


def shear_strain_picture(vtk_dir: Path, snapshot: str, out: Path):
    path, time = snapshot_file(vtk_dir / "particles.pvd", snapshot)
    data = read(path)
    if data.GetPointData().GetArray("shear_strain") is None:
        print(f"{out.name}: no shear_strain array in {path.name}, left out")
        return
    c, r_mean = centre(data), float(point_array(data, "radius").mean())
    slab = clip(clip(data, c - [0, 2 * r_mean, 0], (0, 1, 0), True), c + [0, 2 * r_mean, 0], (0, 1, 0), False)
    strain = point_array(slab, "shear_strain")
    top = float(np.nanpercentile(strain, 98))
    print(f"{out.name}: centre {np.round(c, 5).tolist()} m, r_mean {r_mean:.5f} m, "
          f"shear strain range 0 … {top:.3g} (98th percentile)")
    lut = cool_to_warm(0.0, top)
    render(out, [actor(spheres(slab), "shear_strain", lut)], legend(lut, "shear strain ε_q [-]"), time)


PICTURES = {"particles": particles_picture, "force_chains": force_chains_picture, "membrane": membrane_picture,
            "shear_strain": shear_strain_picture}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("folder", type=Path, help="results folder of granulab run (with vtk/)")
    p.add_argument("-o", "--outdir", type=Path, help="where the PNGs go (default: FOLDER)")
    p.add_argument("--snapshot", default="last", help='"last" (default) or the index N of a snapshot')
    p.add_argument("--prefix", default="paraview_", help='start of the file names (default "paraview_")')
    p.add_argument("--pictures", nargs="+", choices=list(PICTURES), default=list(PICTURES), help="which (default all)")
    args = p.parse_args(argv)
    vtk_dir = args.folder / "vtk"
    outdir = args.outdir or args.folder
    outdir.mkdir(parents=True, exist_ok=True)
    for what in args.pictures:
        if what == "membrane" and not (vtk_dir / "membrane.pvd").exists():
            print(f"no membrane.pvd in {vtk_dir}: no membrane picture")
            continue
        PICTURES[what](vtk_dir, args.snapshot, outdir / f"{args.prefix}{what}.png")


if __name__ == "__main__":
    main()
