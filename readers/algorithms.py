"""The readers as VTK algorithms (for the ParaView plugin and VTK pipelines):
:class:`ThermalFrameReader` (a frame as a view vtkImageData, point array
``Temperature``), :class:`FeaReader` (canonical arrays, time steps) and the scan reader
(:class:`~thermocarve.readers.scan_reader.ScanReader`)."""
from __future__ import annotations

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
from vtkmodules.vtkFiltersCore import vtkAppendFilter

from ..vtkglue.views import set_field
from .base import ReaderAlgorithm, publish_time_steps
from .fea import read_fea_result
from .scan_reader import ScanReader
from .thermal_frames import read_thermal

__all__ = ["ThermalFrameReader", "FeaReader", "ScanReader"]


class ThermalFrameReader(ReaderAlgorithm):
    """A thermal frame (R-JPEG, FFF, radiometric TIFF, CSV, ...) -> vtkImageData W x H x 1
    with point array ``Temperature`` (°C) and the radiometric parameters in field data."""

    def __init__(self):
        super().__init__("vtkImageData")

    def produce(self, output, info):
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


class FeaReader(ReaderAlgorithm):
    """An FEA result -> vtkUnstructuredGrid with the canonical arrays; the file's steps
    are exposed as time steps."""

    def __init__(self):
        super().__init__("vtkUnstructuredGrid")
        self._cache = None  # (step, FeaResult) of the last read

    def file_changed(self):
        self._cache = None

    def _read(self, step=None):
        """The file read once per (file, options, step): time steps and data come from it."""

        if self._cache is None or (step is not None and self._cache[0] != step):
            options = dict(self.options)
            if step is not None:
                options["step"] = step
            result = read_fea_result(self.filename, **options)
            self._cache = (result.metadata.get("step"), result)
        return self._cache[1]

    def GetTimestepValues(self):
        """The file's steps (for ParaView's time controls)."""
        if not self.filename:
            return []
        try:
            return list(self._read().metadata.get("time_steps") or [])
        except Exception:
            return []

    def RequestInformation(self, request, inInfo, outInfo):
        publish_time_steps(outInfo.GetInformationObject(0), self.GetTimestepValues())
        return 1

    def produce(self, output, info):
        times = self.GetTimestepValues()
        step = None
        if times and info.Has(vtkStreamingDemandDrivenPipeline.UPDATE_TIME_STEP()):
            t = info.Get(vtkStreamingDemandDrivenPipeline.UPDATE_TIME_STEP())
            step = int(np.argmin(np.abs(np.asarray(times) - t)))
        result = self._read(step)
        data = result.data
        if not isinstance(data, vtkUnstructuredGrid):
            append = vtkAppendFilter()
            append.AddInputData(data)
            append.Update()
            data = append.GetOutput()
        output.ShallowCopy(data)
        self.metadata = result.metadata
