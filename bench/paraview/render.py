"""ParaView's projected tetrahedra, whole frames: pvbatch render.py MESH.vtu SIZE FRAMES [PNG]

Reads MESH.vtu, shows its first point array as a volume (the "Projected tetra" mapper, default
colour and opacity maps rescaled to the data range), resets the camera, renders one warm-up frame
(reading, ordered-compositing redistribution and the first sort happen there), then FRAMES frames,
the camera turning 360/FRAMES degrees of azimuth before each, as `tessera render --frames` does.
Each frame is timed around Render(), which returns after IceT has composited the image on rank 0.
PNG, if given, receives the last frame. Run it as `mpirun -np P pvbatch render.py ...` for P
ranks, under an X server (xvfb-run) and with PV_DEBUG_SKIP_OPENGL_VERSION_CHECK=1 (ParaView's
start-up probe of OpenGL on every rank otherwise fails now and then under mpirun here).
"""

import time

from paraview.simple import (ColorBy, CreateRenderView, Render, SaveScreenshot, Show,
                             XMLUnstructuredGridReader)

import common

a = common.args(["mesh", "size", "frames"], optional=["png"])
size = int(a["size"])
frames = int(a["frames"])

reader = XMLUnstructuredGridReader(FileName=[a["mesh"]])
reader.UpdatePipelineInformation()
array = reader.PointArrayStatus[0]
view = CreateRenderView()
view.ViewSize = [size, size]
view.OrientationAxesVisibility = 0
if hasattr(view, "UseColorPaletteForBackground"):
    view.UseColorPaletteForBackground = 0
view.Background = [0.0, 0.0, 0.0]
disp = Show(reader, view)
disp.SetRepresentationType("Volume")
disp.SelectMapper = "Projected tetra"
ColorBy(disp, ("POINTS", array))
disp.RescaleTransferFunctionToDataRange(True, False)
view.ResetCamera()

t = time.perf_counter()
Render(view)
warm = time.perf_counter() - t

camera = view.GetActiveCamera()
seconds = []
for _ in range(frames):
    camera.Azimuth(360.0 / frames)
    t = time.perf_counter()
    Render(view)
    seconds.append(time.perf_counter() - t)

if a.get("png"):
    SaveScreenshot(a["png"], view, ImageResolution=[size, size])
info = reader.GetDataInformation()
common.report("render", a["mesh"], seconds, warmup_s=warm, size=[size, size],
              cells=info.GetNumberOfCells(), array=array)
