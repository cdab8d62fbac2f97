"""Run by ``paraview --script`` under Xvfb: which ThermoCarve proxies did the GUI load from
PV_PLUGIN_PATH, and in which menu category? Writes THERMOCARVE_GUI_OUT and quits."""
import json
import os

from paraview import servermanager

pxm = servermanager.ProxyManager()
found = {}
for group in ("filters", "sources"):
    for name in ("ThermoCarveSilhouettes", "ThermoCarveOctreeCarving", "ThermoCarveSurface", "ThermoCarveFusion", "ThermoCarveThermalFromStrain",
                 "ThermoCarveRegistration", "ThermoCarveDifference", "ThermoCarveDiagnosis", "ThermoCarveReferenceFusion", "ThermoCarveFrameComparison",
                 "ThermoCarveScanReader", "ThermoCarveThermalFrameReader", "ThermoCarveFEAReader", "ThermoCarveLSDynaReader"):
        proto = pxm.GetPrototypeProxy(group, name)
        if proto is None:
            continue
        hints = proto.GetHints()
        category = None
        if hints is not None:
            for i in range(hints.GetNumberOfNestedElements()):
                element = hints.GetNestedElement(i)
                if element.GetName() == "ShowInMenu":
                    category = element.GetAttribute("category")
        found[name] = {"group": group, "menu": category}
with open(os.environ["THERMOCARVE_GUI_OUT"], "w") as fh:
    json.dump(found, fh)
os._exit(0)
