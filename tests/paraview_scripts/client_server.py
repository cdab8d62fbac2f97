"""pvpython: connect to a pvserver on localhost, load the plugin there, run the pipeline on
the server and fetch the numbers."""
import json
import sys

from paraview.simple import *

port, plugin, scan_dir, level = int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4])
Connect("localhost", port)
LoadPlugin(plugin, remote=True, ns=globals())
LoadPlugin(plugin, remote=False, ns=globals())
scan = ThermoCarveScan(FileName=scan_dir + "/scan.json")
sil = ThermoCarveSilhouettes(Input=scan)
carve = ThermoCarveOctreeCarving(Input=sil)
carve.MaxLevel = level
surf = ThermoCarveSurface(Input=carve)
fus = ThermoCarveFusion(Input=surf, Views=sil)
fus.UpdatePipeline()
mesh = servermanager.Fetch(fus)
import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkFiltersCore import vtkMassProperties

mp = vtkMassProperties()
mp.SetInputData(mesh)
mp.Update()
t = vtk_to_numpy(mesh.GetPointData().GetArray("Temperature"))
session = servermanager.ActiveConnection
print("RESULT " + json.dumps({"remote": bool(session.IsRemote()), "volume": mp.GetVolume(), "n_points": mesh.GetNumberOfPoints(),
                              "temperature": {"min": float(np.nanmin(t)), "max": float(np.nanmax(t)), "mean": float(np.nanmean(t))}}), flush=True)
Disconnect()
