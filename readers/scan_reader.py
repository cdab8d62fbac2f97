"""Reader of ``scan.json`` for VTK and ParaView: the views as a vtkMultiBlockDataSet
(one vtkImageData per view, see :mod:`thermocarve.views`), the capture times exposed
as time steps."""
from __future__ import annotations

from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline

from ..scan import load_scan
from ..views import scan_multiblock

__all__ = ["ScanReader"]


class ScanReader(VTKPythonAlgorithmBase):
    """``scan.json`` (or its folder) -> vtkMultiBlockDataSet of views."""

    def __init__(self):
        super().__init__(nInputPorts=0, nOutputPorts=1, outputType="vtkMultiBlockDataSet")
        self.filename = None
        self.quiet = False
        self.last_error = None
        self._scan = None

    def SetFileName(self, name):
        name = None if name is None else str(name)
        if name != self.filename:
            self.filename = name
            self._scan = None
            self.Modified()

    def GetFileName(self):
        return self.filename

    def scan(self):
        if self._scan is None:
            if not self.filename:
                msg = "ScanReader: no file name set"
                raise ValueError(msg)
            self._scan = load_scan(self.filename)
        return self._scan

    def GetTimestepValues(self):
        """The views' capture times (for ParaView's time controls)."""
        try:
            return sorted({float(v.time) for v in self.scan().views})
        except Exception:  # noqa: BLE001 - reported by RequestData
            return []

    def RequestInformation(self, request, inInfo, outInfo):
        info = outInfo.GetInformationObject(0)
        try:
            times = sorted({float(v.time) for v in self.scan().views})
        except Exception:  # noqa: BLE001 - reported in RequestData
            return 1
        info.Remove(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
        info.Remove(vtkStreamingDemandDrivenPipeline.TIME_RANGE())
        if times:
            for t in times:
                info.Append(vtkStreamingDemandDrivenPipeline.TIME_STEPS(), t)
            info.Append(vtkStreamingDemandDrivenPipeline.TIME_RANGE(), times[0])
            info.Append(vtkStreamingDemandDrivenPipeline.TIME_RANGE(), times[-1])
        return 1

    def RequestData(self, request, inInfo, outInfo):
        output = self.GetOutputData(outInfo, 0)
        self.last_error = None
        try:
            mb = scan_multiblock(self.scan(), progress=lambda d, n: self.UpdateProgress(d / n))
        except Exception as exc:  # noqa: BLE001 - reported to VTK / the caller
            output.Initialize()
            self.last_error = exc
            if self.quiet:
                return 1
            raise
        output.ShallowCopy(mb)
        return 1
