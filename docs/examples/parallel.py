"""pvbatch example: the reconstruction on ParaView's parallel engine. Run it on N ranks
with ThermoCarve's environment (``thermocarve pvbatch`` sets it; as root OpenMPI also
needs ``--allow-run-as-root``):

    mpiexec -n 2 thermocarve pvbatch docs/examples/parallel.py SCAN_DIR OUT.vtp [level]

The octree carving splits its first-level cubes across the ranks, the fusion its views
(thermocarve/parallel.py); the fused mesh is gathered into OUT.vtp, the same mesh as one
rank's. It prints one line of numbers (RESULT {...}) with the ranks and the time taken.
"""
import json
import sys
import time

from paraview.simple import *  # noqa: F403

scan_dir, out_path = sys.argv[1], sys.argv[2]
level = int(sys.argv[3]) if len(sys.argv) > 3 else 8
if "ThermoCarveScan" not in globals():
    import thermocarve.paraview_env as tcenv

    LoadPlugin(str(tcenv.plugin_folder() / "ThermoCarve.py"), ns=globals())  # noqa: F405

t0 = time.perf_counter()
scan = ThermoCarveScan(FileName=scan_dir + "/scan.json")  # noqa: F405
silhouettes = ThermoCarveSilhouettes(Input=scan)  # noqa: F405
carving = ThermoCarveOctreeCarving(Input=silhouettes)  # noqa: F405
carving.MaxLevel = level
surface = ThermoCarveSurface(Input=carving)  # noqa: F405
fused = ThermoCarveFusion(Input=surface, Views=silhouettes)  # noqa: F405
fused.UpdatePipeline()
seconds = time.perf_counter() - t0
mesh = servermanager.Fetch(fused)  # noqa: F405  (the ranks' pieces, appended)

from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter
from vtkmodules.vtkParallelCore import vtkMultiProcessController

writer = vtkXMLPolyDataWriter()
writer.SetFileName(out_path)
writer.SetInputData(mesh)
writer.Write()
controller = vtkMultiProcessController.GetGlobalController()
ranks = controller.GetNumberOfProcesses() if controller is not None else 1
fd = mesh.GetFieldData()
shared = {name: int(fd.GetArray(name).GetValue(0)) for name in ("CarvingRanks", "FusionRanks") if fd.GetArray(name) is not None}
print("RESULT " + json.dumps({"ranks": ranks, "seconds": seconds, "n_points": mesh.GetNumberOfPoints(), "n_cells": mesh.GetNumberOfCells(), **shared}),
      flush=True)
