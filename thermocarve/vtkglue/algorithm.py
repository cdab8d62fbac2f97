"""The one base class of ThermoCarve's VTK algorithms (filters and readers) and its
pipeline helpers.

Every algorithm has settable options that call ``Modified()`` only on change, reports
progress through ``UpdateProgress``, and handles errors one way: an error empties the
output (never a stale one) and is raised for VTK to report, or, with ``quiet = True``,
kept in ``last_error`` for the caller. Warnings raised while it runs are kept in
``caught_warnings`` and passed on unless quiet.
"""
from __future__ import annotations

import warnings

from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
from vtkmodules.vtkCommonDataModel import vtkDataObject
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline

from ..errors import InputError

__all__ = ["ThermoCarveAlgorithm", "run_guarded", "input_data", "publish_time_steps"]


def run_guarded(algorithm, output, work):
    """A pipeline pass of one of ThermoCarve's algorithms: ``work()``; on an error the output
    is emptied and the error kept in ``algorithm.last_error``, then raised unless the
    algorithm is ``quiet``. Returns 1 (VTK's "request handled")."""
    algorithm.last_error = None
    try:
        work()
    except Exception as exc:
        output.Initialize()
        algorithm.last_error = exc
        if algorithm.quiet:
            return 1
        raise
    return 1


class ThermoCarveAlgorithm(VTKPythonAlgorithmBase):
    """Common behaviour: settable options that call Modified() only on change, error
    handling that empties the output, and progress through UpdateProgress."""

    def __init__(self, nInputPorts=1, nOutputPorts=1, inputType="vtkDataObject", outputType="vtkDataObject"):
        super().__init__(nInputPorts=nInputPorts, nOutputPorts=nOutputPorts, inputType=inputType, outputType=outputType)
        self.quiet = False
        self.last_error = None
        self.caught_warnings = []

    def _set(self, name, value):
        if getattr(self, name, object()) != value:
            setattr(self, name, value)
            self.Modified()

    def progress(self, done, total):
        self.UpdateProgress(min(1.0, done / max(total, 1)))

    def RequestData(self, request, inInfo, outInfo):
        output = self.GetOutputData(outInfo, 0)

        def work():
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                self.execute(inInfo, output)
            self.caught_warnings = [w.message for w in caught]
            for w in caught:
                if not self.quiet:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)

        return run_guarded(self, output, work)


def input_data(inInfo, port=0):
    """The data object on input ``port`` of a request."""
    info = inInfo[port].GetInformationObject(0)
    if info is None:
        msg = f"input port {port} is not connected"
        raise InputError(msg)
    return info.Get(vtkDataObject.DATA_OBJECT())


def publish_time_steps(info, times):
    """Set (or clear) TIME_STEPS and TIME_RANGE on an output information object."""
    info.Remove(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    info.Remove(vtkStreamingDemandDrivenPipeline.TIME_RANGE())
    for t in times:
        info.Append(vtkStreamingDemandDrivenPipeline.TIME_STEPS(), t)
    if times:
        info.Append(vtkStreamingDemandDrivenPipeline.TIME_RANGE(), times[0])
        info.Append(vtkStreamingDemandDrivenPipeline.TIME_RANGE(), times[-1])
