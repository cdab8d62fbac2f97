"""pvpython: connect to a pvserver on localhost, load the plugin there, run the pipeline on
the server and fetch the numbers."""
import json
import sys

from paraview.simple import *  # noqa: F403

port, plugin, scan_dir, level = int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4])
Connect("localhost", port)  # noqa: F405
LoadPlugin(plugin, remote=True, ns=globals())  # noqa: F405
LoadPlugin(plugin, remote=False, ns=globals())  # noqa: F405
scan = ThermoCarveScan(FileName=scan_dir + "/scan.json")  # noqa: F405
sil = ThermoCarveSilhouettes(Input=scan)  # noqa: F405
carve = ThermoCarveOctreeCarving(Input=sil)  # noqa: F405
carve.MaxLevel = level
surf = ThermoCarveSurface(Input=carve)  # noqa: F405
fus = ThermoCarveFusion(Input=surf, Views=sil)  # noqa: F405
fus.UpdatePipeline()
mesh = servermanager.Fetch(fus)  # noqa: F405
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402
from vtkmodules.vtkFiltersCore import vtkMassProperties  # noqa: E402
import numpy as np  # noqa: E402

mp = vtkMassProperties()
mp.SetInputData(mesh)
mp.Update()
t = vtk_to_numpy(mesh.GetPointData().GetArray("Temperature"))
session = servermanager.ActiveConnection
print("RESULT " + json.dumps({"remote": bool(session.IsRemote()), "volume": mp.GetVolume(), "n_points": mesh.GetNumberOfPoints(),
                              "temperature": {"min": float(np.nanmin(t)), "max": float(np.nanmax(t)), "mean": float(np.nanmean(t))}}), flush=True)
Disconnect()  # noqa: F405
