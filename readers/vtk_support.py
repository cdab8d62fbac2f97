"""What the FEA readers share: a VTK reader updated with its errors turned into a
:class:`~thermocarve.readers.ReadError`, composite outputs merged into one grid, the
file's time steps and the step asked for."""
from __future__ import annotations

from vtkmodules.vtkCommonCore import vtkCommand, vtkOutputWindow, vtkStringOutputWindow
from vtkmodules.vtkCommonDataModel import vtkDataSet
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as S
from vtkmodules.vtkFiltersCore import vtkAppendFilter

from .errors import ReadError

__all__ = ["quiet_update", "merge_blocks", "time_steps", "step_index"]


def quiet_update(reader, path):
    """Update a VTK reader, turning its error messages into a ReadError."""

    errors, notes = [], []

    def on_error(obj, event):
        errors.append(event)

    def on_warning(obj, event):  # observed, so VTK does not print it; harmless notes such as unknown information keys
        notes.append(event)

    tags = [reader.AddObserver(vtkCommand.ErrorEvent, on_error), reader.AddObserver(vtkCommand.WarningEvent, on_warning)]
    executive = reader.GetExecutive()
    tags_exec = executive.AddObserver(vtkCommand.ErrorEvent, on_error)
    # the readers' own parsers (vtkXMLDataParser) report straight to the output window:
    # their messages are collected here and become the ReadError
    previous = vtkOutputWindow.GetInstance()
    window = vtkStringOutputWindow()
    vtkOutputWindow.SetInstance(window)
    try:
        reader.Update()
    finally:
        vtkOutputWindow.SetInstance(previous)
        for t in tags:
            reader.RemoveObserver(t)
        executive.RemoveObserver(tags_exec)
    if "ERROR" in window.GetOutput():
        errors.append(window.GetOutput())
    if errors:
        msg = f"{path}: the VTK reader could not read this file (truncated or corrupted?)"
        raise ReadError(msg)
    return reader.GetOutputDataObject(0)


def merge_blocks(mb):
    """The leaves of a composite dataset as one vtkUnstructuredGrid (coincident points merged)."""

    if isinstance(mb, vtkDataSet):
        leaves = [mb]
    else:
        leaves = []
        it = mb.NewIterator()
        it.InitTraversal()
        while not it.IsDoneWithTraversal():
            obj = it.GetCurrentDataObject()
            if isinstance(obj, vtkDataSet) and obj.GetNumberOfPoints():
                leaves.append(obj)
            it.GoToNextItem()
    append = vtkAppendFilter()
    append.MergePointsOn()
    for leaf in leaves:
        append.AddInputData(leaf)
    if not leaves:
        return None
    append.Update()
    out = append.GetOutput()
    result = out.NewInstance()
    result.ShallowCopy(out)
    return result


def time_steps(reader):
    info = reader.GetExecutive().GetOutputInformation(0)
    steps = info.Get(S.TIME_STEPS())
    return [float(t) for t in steps] if steps else []


def step_index(step, times, path):
    if not times:
        return 0
    if step is None:
        return len(times) - 1
    step = int(step)
    if not -len(times) <= step < len(times):
        msg = f"{path}: step {step} does not exist; the file has {len(times)} steps"
        raise ReadError(msg)
    return step % len(times)
