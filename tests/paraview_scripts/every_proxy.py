"""pvpython: create every ThermoCarve filter and reader with default properties on a small
input, then feed bad input; print one JSON line with what happened."""
import json
import sys

from paraview.simple import *

scan_dir, fea_file, frame_file, d3plot_file = sys.argv[1:5]
out = {}


def n_points(proxy):
    proxy.UpdatePipeline()
    return proxy.GetDataInformation().GetNumberOfPoints()


scan = ThermoCarveScan(FileName=scan_dir + "/scan.json")
out["ThermoCarveScan"] = n_points(scan)
out["ThermoCarveScan_times"] = len(scan.TimestepValues)
sil = ThermoCarveSilhouettes(Input=scan)
out["ThermoCarveSilhouettes"] = n_points(sil)
carve = ThermoCarveOctreeCarving(Input=sil)
carve.MaxLevel = 5
out["ThermoCarveOctreeCarving"] = n_points(carve)
surf = ThermoCarveSurface(Input=carve)
out["ThermoCarveSurface"] = n_points(surf)
fus = ThermoCarveFusion(Input=surf, Views=sil)
out["ThermoCarveFusion"] = n_points(fus)
octree = ThermoCarveOctreeCarving(Input=sil)
octree.MaxLevel = 5
octree.OutputType = "hypertreegrid"
octree.UpdatePipeline()
out["ThermoCarveOctreeCarving_octree_class"] = octree.GetDataInformation().GetDataClassName()
out["ThermoCarveOctreeCarving_octree_cells"] = octree.GetDataInformation().GetNumberOfCells()
out["ThermoCarveSurface_from_octree"] = n_points(ThermoCarveSurface(Input=octree))
fea = ThermoCarveFEAResult(FileName=fea_file)
out["ThermoCarveFEAResult"] = n_points(fea)
thermal = ThermoCarveThermalFromStrain(Input=fea)
out["ThermoCarveThermalFromStrain"] = n_points(thermal)
reg = ThermoCarveRegistration(Input=fus, Reference=fea)
out["ThermoCarveRegistration"] = n_points(reg)
diff = ThermoCarveDifference(Input=fus, Reference=fea)
out["ThermoCarveDifference"] = n_points(diff)
diag = ThermoCarveDiagnosis(Input=diff)
out["ThermoCarveDiagnosis"] = n_points(diag)
cool = ThermoCarveCoolingFEA(Input=fea)
out["ThermoCarveCoolingFEA"] = n_points(cool)
out["ThermoCarveCoolingFEA_times"] = len(cool.TimestepValues)
cool.UpdatePipeline(200.0)
out["ThermoCarveCoolingFEA_range_at_200"] = list(cool.GetPointDataInformation().GetArray("PredictedTemperature").GetRange())
out["ThermoCarveCoolingFEA_range_at_0"] = list(cool.GetPointDataInformation().GetArray("PredictedTemperatureAtPressOpening").GetRange())
sym = ThermoCarveDiagnosisWithoutFEA(Input=fus)
out["ThermoCarveDiagnosisWithoutFEA"] = n_points(sym)
cover = ThermoCarveCoverage(Input=fea, Views=scan)
out["ThermoCarveCoverage"] = n_points(cover)
out["ThermoCarveCoverage_range_ViewCount"] = list(cover.GetPointDataInformation().GetArray("ViewCount").GetRange())
ref = ThermoCarveFusionOntoReference(Input=diff, Views=sil)
out["ThermoCarveFusionOntoReference"] = n_points(ref)
frame2d = ThermoCarveFrameComparison2D(Input=scan, Reference=fea)
out["ThermoCarveFrameComparison2D"] = n_points(frame2d)
frame = ThermoCarveThermalFrame(FileName=frame_file)
out["ThermoCarveThermalFrame"] = n_points(frame)
d3 = ThermoCarveLSDYNAd3plot(FileName=d3plot_file)
out["ThermoCarveLSDYNAd3plot"] = n_points(d3)
out["ThermoCarveLSDYNAd3plot_times"] = len(d3.TimestepValues)

# bad input: an error is reported and the output is empty, never stale
bad = {}
scan.FileName = scan_dir + "/missing/scan.json"
bad["scan"] = n_points(scan)
bad["silhouettes_after_bad_scan"] = n_points(sil)
carve2 = ThermoCarveOctreeCarving(Input=ThermoCarveSilhouettes(Input=ThermoCarveScan(FileName=scan_dir + "/scan.json")))
carve2.MaxLevel = 5
good = n_points(carve2)
carve2.Tolerance = 99  # more than the number of views: refused
bad["carving_good_then_bad"] = [good, n_points(carve2)]
fea.FileName = fea_file + ".missing.vtu"
bad["fea"] = n_points(fea)
frame.FileName = frame_file + ".nothere.fff"
bad["frame"] = n_points(frame)
domain = sil.GetProperty("Method").SMProperty.GetDomain("list")
methods = [domain.GetString(i) for i in range(domain.GetNumberOfStrings())]
print("RESULT " + json.dumps({"created": out, "bad": bad, "silhouette_methods": methods}), flush=True)
