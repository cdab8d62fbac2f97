"""Reader of ``scan.json`` for VTK and ParaView: the views as a vtkMultiBlockDataSet
(one vtkImageData per view, see :mod:`thermocarve.vtkglue.views`), the capture times exposed
as time steps."""
from __future__ import annotations

from ..errors import InputError
from ..scan import load_scan
from ..vtkglue.views import scan_multiblock
from .base import ReaderAlgorithm, publish_time_steps

__all__ = ["ScanReader"]


class ScanReader(ReaderAlgorithm):
    """``scan.json`` (or its folder) -> vtkMultiBlockDataSet of views."""

    def __init__(self):
        super().__init__("vtkMultiBlockDataSet")
        self._scan = None

    def file_changed(self):
        self._scan = None

    def scan(self):
        if self._scan is None:
            if not self.filename:
                msg = "ScanReader: no file name set"
                raise InputError(msg)
            self._scan = load_scan(self.filename)
        return self._scan

    def GetTimestepValues(self):
        """The views' capture times (for ParaView's time controls)."""
        try:
            return sorted({float(v.time) for v in self.scan().views})
        except Exception:
            return []

    def RequestInformation(self, request, inInfo, outInfo):
        publish_time_steps(outInfo.GetInformationObject(0), self.GetTimestepValues())
        return 1

    def produce(self, output, info):
        output.ShallowCopy(scan_multiblock(self.scan(), progress=lambda d, n: self.UpdateProgress(d / n)))
