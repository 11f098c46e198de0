"""ParaView's projected tetrahedra, whole frames:
pvbatch render.py MESH.vtu WxH FRAMES [array=NAME] [range=LO,HI] [unit=U] [tets=N] [png=FILE]
                  [camera=FILE.pvcc] [tf=FILE.json]

The scene `tessera render` draws by default: the array NAME (default the first point array; a
vector renders its magnitude) coloured with the "Cool to Warm" preset and the linear opacity
ramp 0..1, both over LO..HI (default the data range), opacity unit distance U (default
ParaView's own, the bounds' diagonal over the cube root of the .vtu's cell count: Tessera
counts the cells before tetrahedralization, so the caller passes its figure), black background,
no orientation axes, ParaView's reset camera, a WxH view. The "Projected tetra" mapper is
asked for and checked (vtkOpenGLProjectedTetrahedraMapper on rank 0), and so is the cell count
(all tetrahedra, N of them where given).

Frame 0 is the warm-up (reading, ordered-compositing redistribution and the first sort happen
there); before each of frames 1..FRAMES-1 the camera turns 360/FRAMES degrees of azimuth, as in
`tessera render --frames FRAMES`, and Render() is timed (it returns after IceT has composited
the image on rank 0). PNG, if given, receives the last frame (the same camera as Tessera's last).
With camera=FILE.pvcc (a ParaView camera file, as `tessera render --save-camera` writes), the
view takes that camera after the reset, through ParaView's own reader, and does not turn: every
frame, and the PNG, shows that view. With tf=FILE.json (a ParaView colour-map preset with its
opacity "Points", in data coordinates, as Tessera's `to_paraview_json` writes it), that colour
map, colour space and opacity function replace Cool to Warm and the ramp.
Run it as `mpirun -np P pvbatch render.py ...` for P ranks, under an X server (xvfb-run) whose
screen holds the view, with PV_DEBUG_SKIP_OPENGL_VERSION_CHECK=1 (ParaView's start-up probe of
OpenGL on every rank otherwise fails now and then under mpirun here).
"""

import time

from paraview.simple import (ColorBy, CreateRenderView, GetColorTransferFunction,
                             GetOpacityTransferFunction, Render, SaveScreenshot, Show,
                             XMLUnstructuredGridReader)

import common

VTK_TETRA = 10

a = common.args(["mesh", "size", "frames"], ["array", "range", "unit", "tets", "png", "camera", "tf"])
try:
    width, height = (int(v) for v in a["size"].lower().split("x"))
    frames = int(a["frames"])
except ValueError:
    common.fail("SIZE must be WxH and FRAMES an integer, got %r %r" % (a["size"], a["frames"]))
if frames < 2:
    common.fail("FRAMES counts the warm-up: at least 2, got %d" % frames)

reader = XMLUnstructuredGridReader(FileName=[a["mesh"]])
reader.UpdatePipelineInformation()
array = a.get("array") or (reader.PointArrayStatus[0] if reader.PointArrayStatus else None)
if array not in reader.PointArrayStatus:
    common.fail("%s: no point array %r (has %r)" % (a["mesh"], array,
                                                   list(reader.PointArrayStatus)))
reader.PointArrayStatus = [array]
reader.CellArrayStatus = []
reader.UpdatePipeline()
info = reader.GetDataInformation()
cells = info.GetNumberOfCells()
if "tets" in a and cells != int(a["tets"]):
    common.fail("%s: %d cells, expected %s tets" % (a["mesh"], cells, a["tets"]))
# Rank 0 reads the whole single-piece file; its cells must all be tetrahedra.
local = reader.GetClientSideObject().GetOutputDataObject(0)
if local.GetNumberOfCells() > 0 and not (local.IsHomogeneous()
                                         and local.GetCellType(0) == VTK_TETRA):
    common.fail("%s: not only tetrahedra" % a["mesh"])
point_info = info.GetPointDataInformation().GetArrayInformation(array)
components = point_info.GetNumberOfComponents()
if "range" in a:
    lo, hi = (float(v) for v in a["range"].split(","))
else:
    lo, hi = point_info.GetComponentRange(-1 if components > 1 else 0)

view = CreateRenderView()
view.ViewSize = [width, height]
view.OrientationAxesVisibility = 0
if hasattr(view, "UseColorPaletteForBackground"):
    view.UseColorPaletteForBackground = 0
view.Background = [0.0, 0.0, 0.0]
disp = Show(reader, view)
disp.SetRepresentationType("Volume")
disp.SelectMapper = "Projected tetra"
ColorBy(disp, ("POINTS", array, "Magnitude") if components > 1 else ("POINTS", array))
lut = GetColorTransferFunction(array)
pwf = GetOpacityTransferFunction(array)
if a.get("tf"):
    import json

    try:
        with open(a["tf"]) as f:
            preset = json.load(f)
        preset = preset[0] if isinstance(preset, list) else preset
        lut.AutomaticRescaleRangeMode = "Never"
        lut.ColorSpace = preset["ColorSpace"]
        lut.RGBPoints = preset["RGBPoints"]
        pwf.Points = preset["Points"]
    except (OSError, ValueError, KeyError, IndexError) as e:
        common.fail("%s: not a colour-map preset with opacity points: %s" % (a["tf"], e))
else:
    lut.ApplyPreset("Cool to Warm", True)
    lut.AutomaticRescaleRangeMode = "Never"
    lut.RescaleTransferFunction(lo, hi)
    pwf.Points = [lo, 0.0, 0.5, 0.0, hi, 1.0, 0.5, 0.0]
    pwf.RescaleTransferFunction(lo, hi)
if "unit" in a:
    disp.ScalarOpacityUnitDistance = float(a["unit"])
view.ResetCamera()
if a.get("camera"):
    from paraview.modules.vtkRemotingMisc import vtkSMCameraConfigurationReader

    camera_reader = vtkSMCameraConfigurationReader()
    camera_reader.SetRenderViewProxy(view.SMProxy)
    if not camera_reader.ReadConfiguration(a["camera"]):
        common.fail("%s: ParaView cannot read this camera file" % a["camera"])

t = time.perf_counter()
Render(view)
warm = time.perf_counter() - t

mapper = disp.GetClientSideObject().GetActiveRepresentation().GetActiveVolumeMapper()
if mapper is None or mapper.GetClassName() != "vtkOpenGLProjectedTetrahedraMapper":
    common.fail("the volume mapper is %s, not projected tetrahedra"
                % (mapper.GetClassName() if mapper else "missing"))

camera = view.GetActiveCamera()
seconds = []
for _ in range(frames - 1):
    if not a.get("camera"):
        camera.Azimuth(360.0 / frames)
    t = time.perf_counter()
    Render(view)
    seconds.append(time.perf_counter() - t)

if a.get("png"):
    SaveScreenshot(a["png"], view, ImageResolution=[width, height])
common.report("render", a["mesh"], seconds, warmup_s=warm, size=[width, height], cells=cells,
              array=array, range=[lo, hi], unit_distance=disp.ScalarOpacityUnitDistance,
              mapper=mapper.GetClassName())
