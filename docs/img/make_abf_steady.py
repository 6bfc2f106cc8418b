"""Render docs/img/abf_steady.png from an exported file, headless (VTK offscreen).

Run from the repository root::

    python docs/img/make_abf_steady.py            # exports to /tmp/rodsim_abf_export, renders

The pipeline is the one docs/paraview.md describes for ParaView: read the .vtu,
Extract Surface (vtkGeometryFilter), Triangle Strips with joined segments
(vtkStripper) and Tube (vtkTubeFilter); here the tube radius is a fixed 0.12 um
(about 2.4 r) so that it stays visible at the size of the picture.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import vtk
from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

AMPLIFY = 25.0
TUBE_RADIUS = 0.12e-6
OUT = Path(__file__).with_name("abf_steady.png")


def export(directory: Path) -> None:
    import rodsim
    from rodsim import export as ex
    from rodsim import theory
    from rodsim.params import Numerics
    from rodsim.solve import run

    sw = rodsim.preset("abf")
    res = run(sw, Numerics())
    res.theory = theory.summary(sw)
    print(res.status, res.message)
    ex.export_result(res, directory, amplify=AMPLIFY)


def read(path: Path):
    r = vtk.vtkXMLUnstructuredGridReader()
    r.SetFileName(str(path))
    r.Update()
    return r.GetOutput()


def tube(grid, radius, scalars=None):
    geo = vtk.vtkGeometryFilter()
    geo.SetInputData(grid)
    strip = vtk.vtkStripper()
    strip.SetInputConnection(geo.GetOutputPort())
    strip.JoinContiguousSegmentsOn()
    strip.SetMaximumLength(100000)
    t = vtk.vtkTubeFilter()
    t.SetInputConnection(strip.GetOutputPort())
    t.SetRadius(radius)
    t.SetNumberOfSides(24)
    t.CappingOn()
    t.Update()
    return t


def main(directory: Path) -> None:
    if not (directory / "steady.vtu").exists():
        export(directory)
    steady = read(directory / "steady.vtu")
    ref = read(directory / "reference.vtu")
    fo = read(directory / "theory_first_order.vtu")
    head = read(directory / "head.vtu")
    fd = steady.GetFieldData()
    amp = fd.GetArray("amplify").GetValue(0)
    # colour: magnitude of displacement_sim in nm (physical, not amplified)
    d = vtk_to_numpy(steady.GetPointData().GetArray("displacement_sim"))
    mag = numpy_to_vtk(np.linalg.norm(d, axis=1) * 1e9, deep=True)
    mag.SetName("displacement_sim magnitude (nm)")
    steady.GetPointData().AddArray(mag)
    steady.GetPointData().SetActiveScalars(mag.GetName())

    ren = vtk.vtkRenderer()
    ren.SetBackground(1, 1, 1)

    lut = vtk.vtkLookupTable()
    lut.SetHueRange(0.667, 0.0)
    lut.SetNumberOfTableValues(256)
    lut.Build()
    rng = mag.GetRange()

    ts = tube(steady, TUBE_RADIUS)
    m = vtk.vtkPolyDataMapper()
    m.SetInputConnection(ts.GetOutputPort())
    m.SetScalarModeToUsePointFieldData()
    m.SelectColorArray(mag.GetName())
    m.SetLookupTable(lut)
    m.SetScalarRange(rng)
    a = vtk.vtkActor()
    a.SetMapper(m)
    ren.AddActor(a)

    tr = tube(ref, 0.5 * TUBE_RADIUS)
    mr = vtk.vtkPolyDataMapper()
    mr.SetInputConnection(tr.GetOutputPort())
    mr.ScalarVisibilityOff()
    ar = vtk.vtkActor()
    ar.SetMapper(mr)
    ar.GetProperty().SetColor(0.55, 0.55, 0.55)
    ar.GetProperty().SetOpacity(0.45)
    ren.AddActor(ar)

    tf = tube(fo, 0.35 * TUBE_RADIUS)
    mf = vtk.vtkPolyDataMapper()
    mf.SetInputConnection(tf.GetOutputPort())
    mf.ScalarVisibilityOff()
    af = vtk.vtkActor()
    af.SetMapper(mf)
    af.GetProperty().SetColor(0.0, 0.0, 0.0)
    ren.AddActor(af)

    mh = vtk.vtkDataSetMapper()
    mh.SetInputData(head)
    mh.ScalarVisibilityOff()
    ah = vtk.vtkActor()
    ah.SetMapper(mh)
    ah.GetProperty().SetColor(0.85, 0.75, 0.55)
    ren.AddActor(ah)

    bar = vtk.vtkScalarBarActor()
    bar.SetLookupTable(lut)
    lut.SetRange(rng)
    bar.SetTitle("colour: magnitude of displacement_sim (nm, not amplified)")
    bar.SetNumberOfLabels(5)
    bar.SetLabelFormat("%.0f")
    bar.SetOrientationToHorizontal()
    bar.SetPosition(0.30, 0.04)
    bar.SetWidth(0.40)
    bar.SetHeight(0.13)
    for tp in (bar.GetTitleTextProperty(), bar.GetLabelTextProperty()):
        tp.SetColor(0, 0, 0)
        tp.ShadowOff()
        tp.ItalicOff()
        tp.BoldOff()
    bar.GetTitleTextProperty().SetFontSize(20)
    bar.GetLabelTextProperty().SetFontSize(16)
    bar.SetUnconstrainedFontSize(True)
    ren.AddViewProp(bar)

    U = fd.GetArray("U").GetValue(0)
    U0 = fd.GetArray("U0").GetValue(0)
    nodes = int(fd.GetArray("nodes").GetValue(0))
    title = vtk.vtkTextActor()
    title.SetInput(
        f"abf preset (alpha = 45 deg, L = 40 um, P = {fd.GetArray('P').GetValue(0):.3f}), steady shape, {nodes} nodes;"
        f" displacements x {amp:g}\n"
        f"colour: simulated (steady.vtu)   black: first-order theory (theory_first_order.vtu)"
        f"   grey: reference helix   sphere: head (a = 2 um, centre (0, 0, -a))\n"
        f"U = {U * 1e6:.4f} um/s, rigid U0 = {U0 * 1e6:.4f} um/s; tubes drawn at 0.12 um radius (r = 50 nm)"
    )
    tp = title.GetTextProperty()
    tp.SetFontSize(20)
    tp.SetColor(0, 0, 0)
    title.SetPosition(15, 505)
    ren.AddViewProp(title)

    ax = vtk.vtkTextActor()
    ax.SetInput("z (helix axis) ->")
    ax.GetTextProperty().SetFontSize(18)
    ax.GetTextProperty().SetColor(0.2, 0.2, 0.2)
    ax.SetPosition(1380, 150)
    ren.AddViewProp(ax)

    rw = vtk.vtkRenderWindow()
    rw.SetOffScreenRendering(1)
    rw.SetSize(1600, 600)
    rw.AddRenderer(ren)
    cam = ren.GetActiveCamera()
    b = np.array(steady.GetBounds())
    cz = 0.5 * (b[4] + b[5]) - 1.5e-6
    cam.SetFocalPoint(0.0, 0.0, cz)
    cam.SetPosition(-15e-6, -60e-6, cz)  # looking roughly along +y, z to the right
    cam.SetViewUp(-1.0, 0.0, 0.0)
    ren.ResetCamera()
    cam.Zoom(1.9)
    ren.ResetCameraClippingRange()
    rw.Render()
    w2i = vtk.vtkWindowToImageFilter()
    w2i.SetInput(rw)
    w2i.Update()
    png = vtk.vtkPNGWriter()
    png.SetFileName(str(OUT))
    png.SetInputConnection(w2i.GetOutputPort())
    png.Write()
    print(OUT)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("/tmp/rodsim_abf_export"))
