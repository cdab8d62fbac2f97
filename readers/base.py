"""What every ThermoCarve reader algorithm shares: a file name and options that call
Modified() only on change, time steps published to the pipeline, and the error handling
of :class:`~thermocarve.vtkglue.algorithm.ThermoCarveAlgorithm` (an error empties the
output; raised for VTK to report, or kept in ``last_error`` with ``quiet``)."""
from __future__ import annotations

from ..errors import InputError
from ..vtkglue.algorithm import ThermoCarveAlgorithm, publish_time_steps

__all__ = ["ReaderAlgorithm", "publish_time_steps"]


class ReaderAlgorithm(ThermoCarveAlgorithm):
    """Base of the reader algorithms; subclasses implement ``produce(output, info)``
    (``info``: the output port's information, with the time step asked for)."""

    def __init__(self, outputType):
        super().__init__(nInputPorts=0, nOutputPorts=1, outputType=outputType)
        self.filename = None
        self.options = {}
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

    def execute(self, inInfo, output):
        if not self.filename:
            msg = f"{type(self).__name__}: no file name set"
            raise InputError(msg)
        self.produce(output, self.GetOutputInformation(0))
