# Writes paraview-5.11.pvcc: a ParaView render view's camera, saved by ParaView's own writer
# (what "Save Camera" in the Adjust Camera dialog does). Run with pvpython.
from paraview.simple import CreateRenderView
from paraview.modules.vtkRemotingMisc import vtkSMCameraConfigurationWriter

view = CreateRenderView()
view.CameraPosition = [3.5, -2.25, 7.125]
view.CameraFocalPoint = [0.5, 0.25, -0.75]
view.CameraViewUp = [0.0, 0.96, 0.28]
view.CameraViewAngle = 22.5
view.CameraParallelScale = 1.75
view.CameraParallelProjection = 0
writer = vtkSMCameraConfigurationWriter()
writer.SetRenderViewProxy(view.SMProxy)
if not writer.WriteConfiguration("paraview-5.11.pvcc"):
    raise SystemExit("ParaView could not write the camera file")
