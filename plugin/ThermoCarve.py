"""ThermoCarve's ParaView plugin: every stage as a filter under the "ThermoCarve" menu,
and the readers. Decorated subclasses and XML hints only; the work is done by
:mod:`thermocarve.filters` and :mod:`thermocarve.readers`.

Load it with Tools > Manage Plugins > Load New (this file), with ``PV_PLUGIN_PATH``
pointing at its folder, or ``LoadPlugin(path, ns=globals())`` in pvpython. ThermoCarve
must be importable by ParaView's Python (``docs/paraview.md``).
"""
from paraview.util.vtkAlgorithm import smdomain, smhint, smproperty, smproxy

from thermocarve.filters import comparison_algorithms as _cmp
from thermocarve.filters import reconstruction_algorithms as _rec
from thermocarve.filters.silhouettes import PIPELINE_METHODS
from thermocarve.readers import algorithms as _rd
from thermocarve.readers.formats import plugin_extensions

MENU = '<ShowInMenu category="ThermoCarve"/>'
# the file dialogs' extensions, from the one table of formats
THERMAL_EXTENSIONS = plugin_extensions("thermal")
FEA_EXTENSIONS = plugin_extensions("fea")


def _choice(name, command, default, values, doc):
    items = "".join(f'<String value="{v}"/>' for v in values)
    return smproperty.xml(
        f'<StringVectorProperty name="{name}" command="{command}" number_of_elements="1" default_values="{default}">'
        f'<StringListDomain name="list">{items}</StringListDomain><Documentation>{doc}</Documentation></StringVectorProperty>'
    )


def _array(name, command, default, doc, input_name="Input"):
    return smproperty.xml(
        f'<StringVectorProperty name="{name}" command="{command}" number_of_elements="1" default_values="{default}">'
        f'<ArrayListDomain name="array_list" attribute_type="Scalars" input_domain_name="inputs_array">'
        f'<RequiredProperties><Property name="{input_name}" function="Input"/></RequiredProperties></ArrayListDomain>'
        f"<Documentation>{doc}</Documentation></StringVectorProperty>"
    )


# --- reconstruction ---------------------------------------------------------------------
@smproxy.filter(name="ThermoCarveSilhouettes", label="ThermoCarve Silhouettes")
@smhint.xml(MENU)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkMultiBlockDataSet"], composite_data_supported=True)
class ThermoCarveSilhouettes(_rec.SilhouetteFilter):
    """Adds each view's silhouette (point array Mask)."""

    @_choice("Method", "SetMethod", "auto", PIPELINE_METHODS,
             "auto: the scan's masks, else a threshold above ambient (thermal) or a colour distance (visual).")
    def SetMethod(self, value):
        super().SetMethod(value)

    @smproperty.doublevector(name="Margin", default_values=1.0)
    @smdomain.doublerange(min=0.0, max=50.0)
    @smdomain.xml("<Documentation>°C above ambient (threshold), or the colour distance (color).</Documentation>")
    def SetMargin(self, value):
        super().SetMargin(value)

    @smproperty.stringvector(name="Expression", default_values="gray > 0.19")
    @smdomain.xml("<Documentation>Channel expression for the expression method (r, g, b, gray in 0..1).</Documentation>")
    def SetExpression(self, value):
        super().SetExpression(value)

    @smproperty.intvector(name="Opening", default_values=1)
    @smdomain.intrange(min=0, max=20)
    def SetOpening(self, value):
        super().SetOpening(value)

    @smproperty.intvector(name="Closing", default_values=2)
    @smdomain.intrange(min=0, max=20)
    def SetClosing(self, value):
        super().SetClosing(value)

    @smproperty.xml('<IntVectorProperty name="FillHoles" command="SetFillHoles" number_of_elements="1" default_values="1"><BooleanDomain name="bool"/></IntVectorProperty>')
    def SetFillHoles(self, value):
        super().SetFillHoles(value)

    @smproperty.xml('<IntVectorProperty name="KeepLargest" command="SetKeepLargest" number_of_elements="1" default_values="0"><BooleanDomain name="bool"/></IntVectorProperty>')
    def SetKeepLargest(self, value):
        super().SetKeepLargest(value)


@smproxy.filter(name="ThermoCarveOctreeCarving", label="ThermoCarve Octree Carving")
@smhint.xml(MENU)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkMultiBlockDataSet"], composite_data_supported=True)
class ThermoCarveOctreeCarving(_rec.OctreeCarvingFilter):
    """Octree carving of the visual hull (Szeliski): occupancy image."""

    @smproperty.intvector(name="MaxLevel", default_values=8)
    @smdomain.intrange(min=1, max=12)
    @smdomain.xml("<Documentation>Octree depth: 2^level voxels along the longest side of the bounds.</Documentation>")
    def SetMaxLevel(self, value):
        super().SetMaxLevel(value)

    @smproperty.intvector(name="Tolerance", default_values=1)
    @smdomain.intrange(min=1, max=20)
    @smdomain.xml("<Documentation>A cube is removed only when this many views say outside.</Documentation>")
    def SetTolerance(self, value):
        super().SetTolerance(value)

    @_choice("OutsideImage", "SetOutsideImage", "auto", ("auto", "carve", "keep"),
             "What a view says about space outside its image: auto keeps it for views whose silhouette touches the border.")
    def SetOutsideImage(self, value):
        super().SetOutsideImage(value)

    @_choice("OutputType", "SetOutputType", "auto", ("auto", "image", "hypertreegrid"),
             "The occupancy image, or ParaView's octree (a hyper tree grid, whose memory follows the surface); auto: the octree above level 9.")
    def SetOutputType(self, value):
        super().SetOutputType(value)


@smproxy.filter(name="ThermoCarveSurface", label="ThermoCarve Surface")
@smhint.xml(MENU)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkImageData", "vtkHyperTreeGrid"], composite_data_supported=False)
class ThermoCarveSurface(_rec.SurfaceFilter):
    """Flying edges, windowed-sinc smoothing and outward normals of the occupancy (from the
    octree: of its boundary band only)."""

    @_choice("Mode", "SetMode", "continuous", ("continuous", "discrete"), "Flying edges at 0.5 of the occupancy, or discrete flying edges.")
    def SetMode(self, value):
        super().SetMode(value)

    @smproperty.intvector(name="SmoothingIterations", default_values=20)
    @smdomain.intrange(min=0, max=200)
    def SetSmoothingIterations(self, value):
        super().SetSmoothingIterations(value)

    @smproperty.doublevector(name="PassBand", default_values=0.1)
    @smdomain.doublerange(min=0.001, max=2.0)
    def SetPassBand(self, value):
        super().SetPassBand(value)

    @smproperty.xml('<IntVectorProperty name="Cleanup" command="SetCleanup" number_of_elements="1" default_values="0"><BooleanDomain name="bool"/>'
                    "<Documentation>pymeshlab clean-up: small components, holes.</Documentation></IntVectorProperty>")
    def SetCleanup(self, value):
        super().SetCleanup(value)

    @smproperty.intvector(name="FaceBudget", default_values=0)
    @smdomain.intrange(min=0, max=5000000)
    def SetFaceBudget(self, value):
        super().SetFaceBudget(value)


@smproxy.filter(name="ThermoCarveFusion", label="ThermoCarve Fusion")
@smhint.xml(MENU)
@smproperty.input(name="Views", port_index=1)
@smdomain.datatype(dataTypes=["vtkMultiBlockDataSet"], composite_data_supported=True)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkPolyData"], composite_data_supported=False)
class ThermoCarveFusion(_rec.FusionFilter):
    """Vertex thermal fusion (thesis eq. 13): Temperature, TemperatureStd, ViewCount, WeightSum, MeanTime, Observed."""

    @smproperty.doublevector(name="MinCosine", default_values=0.1)
    @smdomain.doublerange(min=0.0, max=0.99)
    def SetMinCosine(self, value):
        super().SetMinCosine(value)

    @smproperty.doublevector(name="BorderMargin", default_values=2.0)
    @smdomain.doublerange(min=0.0, max=50.0)
    def SetBorderMargin(self, value):
        super().SetBorderMargin(value)

    @smproperty.doublevector(name="SilhouetteMargin", default_values=1.5)
    @smdomain.doublerange(min=0.0, max=20.0)
    def SetSilhouetteMargin(self, value):
        super().SetSilhouetteMargin(value)

    @smproperty.doublevector(name="DepthTolerance", default_values=0.0)
    @smdomain.doublerange(min=0.0, max=100.0)
    @smdomain.xml("<Documentation>0: automatic (edge length and pixel footprint).</Documentation>")
    def SetDepthTolerance(self, value):
        super().SetDepthTolerance(value)

    @smproperty.stringvector(name="Cooling", default_values="auto")
    @smdomain.xml("<Documentation>auto: the views brought to one time with a cooling fitted from their overlaps, when they show it; "
                  "off; or a time constant in s (docs/cooling.md).</Documentation>")
    def SetCooling(self, value):
        super().SetCooling(value)

    @_choice("Reference", "SetReference", "first", ("first", "mid"), "The time the temperatures are brought to: the first shot or mid-scan.")
    def SetReference(self, value):
        super().SetReference(value)


# --- comparison -------------------------------------------------------------------------
@smproxy.filter(name="ThermoCarveThermalFromStrain", label="ThermoCarve Thermal From Strain")
@smhint.xml(MENU)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
class ThermoCarveThermalFromStrain(_cmp.ThermalFromStrainFilter):
    """PredictedTemperature = ambient + eta/(rho c) K eps^(1+n)/(1+n) (thesis eq. 5)."""

    @_choice("Material", "SetMaterial", "DC04", ("DC04", "DP600", "AA5754", "AISI304"), "Material library entry (constants and sources in thermocarve.materials).")
    def SetMaterial(self, value):
        super().SetMaterial(value)

    @smproperty.doublevector(name="Ambient", default_values=22.0)
    @smdomain.doublerange(min=-50.0, max=200.0)
    def SetAmbient(self, value):
        super().SetAmbient(value)

    @_array("StrainArray", "SetStrainArray", "EffectivePlasticStrain", "The effective plastic strain array.")
    def SetStrainArray(self, value):
        super().SetStrainArray(value)


@smproxy.filter(name="ThermoCarveRegistration", label="ThermoCarve Registration")
@smhint.xml(MENU)
@smproperty.input(name="Reference", port_index=1)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
class ThermoCarveRegistration(_cmp.RegistrationFilter):
    """The measured mesh moved into the FEA (Reference) frame: units, principal axes, ICP."""

    @smproperty.xml('<IntVectorProperty name="UsePlacement" command="SetUsePlacement" number_of_elements="1" default_values="1"><BooleanDomain name="bool"/>'
                    "<Documentation>Start from the scan's recorded part placement.</Documentation></IntVectorProperty>")
    def SetUsePlacement(self, value):
        super().SetUsePlacement(value)


@smproxy.filter(name="ThermoCarveDifference", label="ThermoCarve Difference")
@smhint.xml(MENU)
@smproperty.input(name="Reference", port_index=1)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
class ThermoCarveDifference(_cmp.DifferenceFilter):
    """Measured and predicted on the FEA grid: MeasuredTemperature, TemperatureDifference, NormalizedDifference, RegionId."""

    @_choice("Material", "SetMaterial", "DC04", ("DC04", "DP600", "AA5754", "AISI304"), "For an FEA with strain only.")
    def SetMaterial(self, value):
        super().SetMaterial(value)

    @smproperty.doublevector(name="Tolerance", default_values=3.0)
    @smdomain.doublerange(min=0.0, max=100.0)
    def SetTolerance(self, value):
        super().SetTolerance(value)

    @smproperty.doublevector(name="MinRegionArea", default_values=20.0)
    @smdomain.doublerange(min=0.0, max=1e6)
    def SetMinRegionArea(self, value):
        super().SetMinRegionArea(value)


@smproxy.filter(name="ThermoCarveReferenceFusion", label="ThermoCarve Fusion Onto Reference")
@smhint.xml(MENU)
@smproperty.input(name="Views", port_index=1)
@smdomain.datatype(dataTypes=["vtkMultiBlockDataSet"], composite_data_supported=True)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
class ThermoCarveReferenceFusion(_cmp.ReferenceFusionFilter):
    """Fuse the frames directly onto a registered FEA or CAD surface (sees concavities)."""

    @smproperty.doublevector(name="MinCosine", default_values=0.25)
    @smdomain.doublerange(min=0.0, max=0.99)
    def SetMinCosine(self, value):
        super().SetMinCosine(value)


@smproxy.filter(name="ThermoCarveCoverage", label="ThermoCarve Coverage")
@smhint.xml(MENU)
@smproperty.input(name="Views", port_index=1)
@smdomain.datatype(dataTypes=["vtkMultiBlockDataSet"], composite_data_supported=True)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
class ThermoCarveCoverage(_cmp.CoverageFilter):
    """How many of the scan's views see each point of the part (ViewCount), how frontally
    and how finely: where to add views (thermocarve plan suggests the rings)."""

    @smproperty.doublevector(name="MinCosine", default_values=0.25)
    @smdomain.doublerange(min=0.0, max=0.99)
    def SetMinCosine(self, value):
        super().SetMinCosine(value)


@smproxy.filter(name="ThermoCarveDiagnosis", label="ThermoCarve Diagnosis")
@smhint.xml(MENU)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
class ThermoCarveDiagnosis(_cmp.DiagnosisFilter):
    """Abnormal regions (RegionId), hot spots and symmetry deviation."""

    @_array("DifferenceArray", "SetDifferenceArray", "TemperatureDifference", "Measured minus predicted.")
    def SetDifferenceArray(self, value):
        super().SetDifferenceArray(value)

    @smproperty.doublevector(name="Tolerance", default_values=3.0)
    @smdomain.doublerange(min=0.0, max=100.0)
    def SetTolerance(self, value):
        super().SetTolerance(value)

    @smproperty.doublevector(name="MinRegionArea", default_values=20.0)
    @smdomain.doublerange(min=0.0, max=1e6)
    def SetMinRegionArea(self, value):
        super().SetMinRegionArea(value)

    @smproperty.doublevector(name="Axis", default_values=[0.0, 0.0, 1.0])
    def SetAxis(self, x, y, z):
        super().SetAxis(x, y, z)


@smproxy.filter(name="ThermoCarveCoolingFEA", label="ThermoCarve Cooling FEA")
@smhint.xml(MENU)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
class ThermoCarveCoolingFEA(_cmp.CoolingFEAFilter):
    """The FEA run forward after the press opens (the sheet's heat equation): PredictedTemperature at each time step."""

    @_choice("Material", "SetMaterial", "DC04", ("DC04", "DP600", "AA5754", "AISI304"), "Density, specific heat and conductivity (and eq. 5).")
    def SetMaterial(self, value):
        super().SetMaterial(value)

    @smproperty.doublevector(name="Tau", default_values=185.0)
    @smdomain.doublerange(min=1.0, max=100000.0)
    @smdomain.xml("<Documentation>The uniform plate's cooling time constant, s (185: 1 mm steel in still air).</Documentation>")
    def SetTau(self, value):
        super().SetTau(value)

    @smproperty.doublevector(name="Ambient", default_values=22.0)
    def SetAmbient(self, value):
        super().SetAmbient(value)

    @smproperty.doublevector(name="Emissivity", default_values=0.95)
    @smdomain.doublerange(min=0.0, max=1.0)
    def SetEmissivity(self, value):
        super().SetEmissivity(value)

    @smproperty.doublevector(name="EndTime", default_values=400.0)
    @smdomain.doublerange(min=0.0, max=100000.0)
    def SetEndTime(self, value):
        super().SetEndTime(value)

    @smproperty.doublevector(name="TimeStep", default_values=20.0)
    @smdomain.doublerange(min=0.1, max=10000.0)
    def SetTimeStep(self, value):
        super().SetTimeStep(value)

    @smproperty.doublevector(name="Thickness", default_values=1.0)
    @smdomain.xml("<Documentation>Sheet thickness (FEA length unit) where the FEA has no Thickness array.</Documentation>")
    def SetThickness(self, value):
        super().SetThickness(value)

    @smproperty.doublevector(name="LengthUnitMetres", default_values=0.001)
    @smdomain.xml("<Documentation>Metres per FEA length unit (0.001: mm).</Documentation>")
    def SetLengthUnitMetres(self, value):
        super().SetLengthUnitMetres(value)

    @smproperty.doublevector(name="TimestepValues", information_only="1", si_class="vtkSITimeStepsProperty")
    def GetTimestepValues(self):
        return self.times()


@smproxy.filter(name="ThermoCarveSymmetryDiagnosis", label="ThermoCarve Diagnosis Without FEA")
@smhint.xml(MENU)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
class ThermoCarveSymmetryDiagnosis(_cmp.SymmetryDiagnosisFilter):
    """The part against its own symmetry (axis and mirror plane found from the shape): AxialDeviation, MirrorDeviation, RegionId."""

    @_array("TemperatureArray", "SetTemperatureArray", "Temperature", "The fused temperature.")
    def SetTemperatureArray(self, value):
        super().SetTemperatureArray(value)

    @smproperty.doublevector(name="Tolerance", default_values=3.0)
    @smdomain.doublerange(min=0.0, max=100.0)
    def SetTolerance(self, value):
        super().SetTolerance(value)

    @smproperty.doublevector(name="MinRegionArea", default_values=50.0)
    @smdomain.doublerange(min=0.0, max=1e6)
    def SetMinRegionArea(self, value):
        super().SetMinRegionArea(value)


@smproxy.filter(name="ThermoCarveFrameComparison", label="ThermoCarve Frame Comparison (2-D)")
@smhint.xml(MENU)
@smproperty.input(name="Reference", port_index=1)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkMultiBlockDataSet"], composite_data_supported=True)
class ThermoCarveFrameComparison(_cmp.FrameComparisonFilter):
    """One view against the FEA rendered into its camera (shallow parts seen from above)."""

    @smproperty.intvector(name="ViewIndex", default_values=0)
    @smdomain.intrange(min=0, max=1000)
    def SetViewIndex(self, value):
        super().SetViewIndex(value)

    @_choice("Material", "SetMaterial", "DC04", ("DC04", "DP600", "AA5754", "AISI304"), "For an FEA with strain only.")
    def SetMaterial(self, value):
        super().SetMaterial(value)

    @smproperty.doublevector(name="Tolerance", default_values=3.0)
    @smdomain.doublerange(min=0.0, max=100.0)
    def SetTolerance(self, value):
        super().SetTolerance(value)

    @smproperty.intvector(name="MinPixels", default_values=20)
    @smdomain.intrange(min=1, max=100000)
    def SetMinPixels(self, value):
        super().SetMinPixels(value)


# --- readers ----------------------------------------------------------------------------
@smproxy.reader(name="ThermoCarveScanReader", label="ThermoCarve Scan", filename_patterns="scan.json", file_description="ThermoCarve scan")
class ThermoCarveScanReader(_rd.ScanReader):
    """A scan's views as a multiblock; capture times as time steps."""

    @smproperty.stringvector(name="FileName")
    @smdomain.filelist()
    @smhint.filechooser(extensions="json", file_description="ThermoCarve scan")
    def SetFileName(self, name):
        super().SetFileName(name)

    @smproperty.doublevector(name="TimestepValues", information_only="1", si_class="vtkSITimeStepsProperty")
    def GetTimestepValues(self):
        return super().GetTimestepValues()


@smproxy.reader(name="ThermoCarveThermalFrameReader", label="ThermoCarve Thermal Frame", extensions=THERMAL_EXTENSIONS,
                file_description="Radiometric thermal frame (FLIR R-JPEG, FFF, TIFF, CSV, npy, raw)")
class ThermoCarveThermalFrameReader(_rd.ThermalFrameReader):
    """A radiometric frame as an image with Temperature (°C)."""

    @smproperty.stringvector(name="FileName")
    @smdomain.filelist()
    @smhint.filechooser(extensions=THERMAL_EXTENSIONS, file_description="Radiometric thermal frame")
    def SetFileName(self, name):
        super().SetFileName(name)


@smproxy.reader(name="ThermoCarveFEAReader", label="ThermoCarve FEA Result", extensions=FEA_EXTENSIONS,
                file_description="FEA result with canonical arrays (CalculiX, Ansys, Exodus, VTK, meshio formats)")
class ThermoCarveFEAReader(_rd.FeaReader):
    """An FEA result with PredictedTemperature, EffectivePlasticStrain, Thickness; steps as time steps."""

    @smproperty.stringvector(name="FileName")
    @smdomain.filelist()
    @smhint.filechooser(extensions=FEA_EXTENSIONS, file_description="FEA result")
    def SetFileName(self, name):
        super().SetFileName(name)

    @smproperty.doublevector(name="TimestepValues", information_only="1", si_class="vtkSITimeStepsProperty")
    def GetTimestepValues(self):
        return super().GetTimestepValues()


@smproxy.reader(name="ThermoCarveLSDynaReader", label="ThermoCarve LS-DYNA d3plot", filename_patterns="d3plot*",
                file_description="LS-DYNA d3plot family with canonical arrays")
class ThermoCarveLSDynaReader(_rd.FeaReader):
    """An LS-DYNA d3plot family (through lasso-python) with the canonical arrays; states as time steps."""

    @smproperty.stringvector(name="FileName")
    @smdomain.filelist()
    @smhint.filechooser(extensions="", file_description="LS-DYNA d3plot")
    def SetFileName(self, name):
        super().SetFileName(name)

    @smproperty.doublevector(name="TimestepValues", information_only="1", si_class="vtkSITimeStepsProperty")
    def GetTimestepValues(self):
        return super().GetTimestepValues()
