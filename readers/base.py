"""What every ThermoCarve reader algorithm shares: a file name and options that call
Modified() only on change, time steps published to the pipeline, and errors that empty
the output (raised for VTK to report, or kept in ``last_error`` with ``quiet``)."""
from __future__ import annotations

from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline

from ..vtk_utils import run_guarded

__all__ = ["ReaderAlgorithm", "publish_time_steps"]


def publish_time_steps(info, times):
    """Set (or clear) TIME_STEPS and TIME_RANGE on an output information object."""
    info.Remove(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    info.Remove(vtkStreamingDemandDrivenPipeline.TIME_RANGE())
    for t in times:
        info.Append(vtkStreamingDemandDrivenPipeline.TIME_STEPS(), t)
    if times:
        info.Append(vtkStreamingDemandDrivenPipeline.TIME_RANGE(), times[0])
        info.Append(vtkStreamingDemandDrivenPipeline.TIME_RANGE(), times[-1])


class ReaderAlgorithm(VTKPythonAlgorithmBase):
    """Base of the reader algorithms; subclasses implement ``produce(output, outInfo)``."""

    def __init__(self, outputType):
        super().__init__(nInputPorts=0, nOutputPorts=1, outputType=outputType)
        self.filename = None
        self.options = {}
        self.quiet = False
        self.last_error = None
        self.metadata = {}

    def file_changed(self):
        """Hook: drop whatever was cached for the previous file or options."""

    def SetFileName(self, name):
        name = None if name is None else str(name)
        if name != self.filename:
            self.filename = name
            self.file_changed()
            self.Modified()

    def GetFileName(self):
        return self.filename

    def SetOption(self, key, value):
        if self.options.get(key) != value:
            self.options[key] = value
            self.file_changed()
            self.Modified()

    def RequestData(self, request, inInfo, outInfo):
        output = self.GetOutputData(outInfo, 0)

        def work():
            if not self.filename:
                msg = "no file name set"
                raise ValueError(msg)
            self.produce(output, outInfo)

        return run_guarded(self, output, work)
