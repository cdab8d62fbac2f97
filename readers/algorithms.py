"""The readers as VTK algorithms (for the ParaView plugin and VTK pipelines):
:class:`ThermalFrameReader` (a frame as a view vtkImageData, point array
``Temperature``), :class:`FeaReader` (canonical arrays, time steps) and the scan reader
(:class:`~thermocarve.readers.scan_reader.ScanReader`)."""
from __future__ import annotations

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline

from .scan_reader import ScanReader

__all__ = ["ThermalFrameReader", "FeaReader", "ScanReader"]


class _Reader(VTKPythonAlgorithmBase):
    def __init__(self, outputType):
        super().__init__(nInputPorts=0, nOutputPorts=1, outputType=outputType)
        self.filename = None
        self.options = {}
        self.quiet = False
        self.last_error = None
        self.metadata = {}

    def SetFileName(self, name):
        name = None if name is None else str(name)
        if name != self.filename:
            self.filename = name
            self.Modified()

    def GetFileName(self):
        return self.filename

    def SetOption(self, key, value):
        if self.options.get(key) != value:
            self.options[key] = value
            self.Modified()

    def RequestData(self, request, inInfo, outInfo):
        output = self.GetOutputData(outInfo, 0)
        self.last_error = None
        try:
            if not self.filename:
                msg = "no file name set"
                raise ValueError(msg)
            self.produce(output, outInfo)
        except Exception as exc:  # noqa: BLE001 - reported to VTK / the caller, output emptied
            output.Initialize()
            self.last_error = exc
            if self.quiet:
                return 1
            raise
        return 1


class ThermalFrameReader(_Reader):
    """A thermal frame (R-JPEG, FFF, radiometric TIFF, CSV, ...) -> vtkImageData W x H x 1
    with point array ``Temperature`` (°C) and the radiometric parameters in field data."""

    def __init__(self):
        super().__init__("vtkImageData")

    def produce(self, output, outInfo):
        from ..views import set_field
        from .thermal import read_thermal

        frame = read_thermal(self.filename, **self.options)
        t = frame.temperature
        H, W = t.shape
        output.SetDimensions(W, H, 1)
        output.SetSpacing(1, 1, 1)
        output.SetOrigin(0, 0, 0)
        arr = numpy_to_vtk(np.ascontiguousarray(t, dtype=np.float32).ravel(), deep=True)
        arr.SetName("Temperature")
        output.GetPointData().SetScalars(arr)
        self.metadata = {k: v for k, v in frame.metadata.items() if k != "raw"}
        for key, value in (self.metadata.get("radiometric") or {}).items():
            set_field(output.GetFieldData(), key, [value])
        set_field(output.GetFieldData(), "Modality", "thermal")


class FeaReader(_Reader):
    """An FEA result -> vtkUnstructuredGrid with the canonical arrays; the file's steps
    are exposed as time steps."""

    def __init__(self):
        super().__init__("vtkUnstructuredGrid")
        self._times = None

    def SetFileName(self, name):
        self._times = None
        super().SetFileName(name)

    def GetTimestepValues(self):
        """The file's steps (for ParaView's time controls)."""
        if self._times is None and self.filename:
            try:
                from .fea import read_fea_result

                self._times = read_fea_result(self.filename, **self.options).metadata.get("time_steps") or []
            except Exception:  # noqa: BLE001 - reported by RequestData
                self._times = []
        return list(self._times or [])

    def RequestInformation(self, request, inInfo, outInfo):
        info = outInfo.GetInformationObject(0)
        info.Remove(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
        info.Remove(vtkStreamingDemandDrivenPipeline.TIME_RANGE())
        if not self.filename:
            return 1
        if self._times is None:
            try:
                from .fea import read_fea_result

                self._times = read_fea_result(self.filename, **self.options).metadata.get("time_steps") or []
            except Exception:  # noqa: BLE001 - reported by RequestData
                self._times = []
        for t in self._times:
            info.Append(vtkStreamingDemandDrivenPipeline.TIME_STEPS(), t)
        if self._times:
            info.Append(vtkStreamingDemandDrivenPipeline.TIME_RANGE(), self._times[0])
            info.Append(vtkStreamingDemandDrivenPipeline.TIME_RANGE(), self._times[-1])
        return 1

    def produce(self, output, outInfo):
        from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid

        from .fea import read_fea_result

        info = outInfo.GetInformationObject(0)
        options = dict(self.options)
        if self._times and info.Has(vtkStreamingDemandDrivenPipeline.UPDATE_TIME_STEP()):
            t = info.Get(vtkStreamingDemandDrivenPipeline.UPDATE_TIME_STEP())
            options["step"] = int(np.argmin(np.abs(np.asarray(self._times) - t)))
        result = read_fea_result(self.filename, **options)
        data = result.data
        if not isinstance(data, vtkUnstructuredGrid):
            from vtkmodules.vtkFiltersCore import vtkAppendFilter

            append = vtkAppendFilter()
            append.AddInputData(data)
            append.Update()
            data = append.GetOutput()
        output.ShallowCopy(data)
        self.metadata = result.metadata
