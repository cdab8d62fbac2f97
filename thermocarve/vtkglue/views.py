"""A view inside VTK (DESIGN.md): a vtkImageData of W x H x 1 points, spacing 1, origin 0,
with point array ``Temperature`` (°C) or ``RGB``, later ``Mask``, and the camera in
field data (``CameraK`` 9, ``CameraR`` 9, ``CameraT`` 3, ``CameraDistortion`` 5,
``CaptureTime``, ``Ring``, ``ViewId``, ``Modality``). A scan is a vtkMultiBlockDataSet
of such views. These helpers convert both ways; every filter reads its cameras here.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkDoubleArray, vtkStringArray
from vtkmodules.vtkCommonDataModel import vtkImageData, vtkMultiBlockDataSet

from ..camera import Camera
from ..errors import InputError
from ..jsonio import dumps
from ..memory import check_frames_fit
from ..threads import ordered_imap

__all__ = ["ViewData", "view_image", "read_view", "scan_multiblock", "multiblock_views", "set_field", "get_field"]


@dataclass
class ViewData:
    """A view as numpy: ``frame`` (H, W) °C or (H, W, 3) RGB, ``mask`` or None."""

    id: str
    camera: Camera
    frame: np.ndarray
    mask: np.ndarray | None
    time: float
    ring: int
    modality: str
    ambient: float | None = None


def set_field(fd, name, values):
    if isinstance(values, str):
        arr = vtkStringArray()
        arr.SetName(name)
        arr.InsertNextValue(values)
    else:
        arr = vtkDoubleArray()
        arr.SetName(name)
        vals = np.ravel(np.asarray(values, dtype=np.float64))
        arr.SetNumberOfValues(vals.size)
        for i, x in enumerate(vals):
            arr.SetValue(i, float(x))
    fd.AddArray(arr)


def get_field(fd, name, default=None):
    arr = fd.GetAbstractArray(name)
    if arr is None:
        return default
    if isinstance(arr, vtkStringArray):
        return arr.GetValue(0) if arr.GetNumberOfValues() else default
    if isinstance(arr, vtkDoubleArray) and arr.GetNumberOfComponents() == 1:
        # (a copy through the array's buffer: vtk_to_numpy's set-up costs more than the few
        # numbers of a camera)
        return np.array(arr, dtype=np.float64)
    return vtk_to_numpy(arr).astype(np.float64)


def set_json(fd, name, data):
    """Store ``data`` (JSON-able) in field data as a one-value string array ``name``: how
    a stage's statistics travel with its output."""
    arr = vtkStringArray()
    arr.SetName(name)
    arr.InsertNextValue(dumps(data))
    fd.RemoveArray(name)
    fd.AddArray(arr)


def get_json(fd, name, default=None):
    """The data :func:`set_json` stored (``default`` when the array is absent)."""
    text = get_field(fd, name)
    return default if text is None else json.loads(text)


def view_image(view: ViewData):
    """A vtkImageData of one view (point (u, v) is pixel (u, v))."""
    frame = np.asarray(view.frame)
    H, W = frame.shape[:2]
    image = vtkImageData()
    image.SetDimensions(W, H, 1)
    image.SetSpacing(1.0, 1.0, 1.0)
    image.SetOrigin(0.0, 0.0, 0.0)
    if frame.ndim == 2:
        arr = numpy_to_vtk(np.ascontiguousarray(frame, dtype=np.float32).ravel(), deep=True)
        arr.SetName("Temperature")
    else:
        arr = numpy_to_vtk(np.ascontiguousarray(frame, dtype=np.uint8).reshape(-1, 3), deep=True)
        arr.SetName("RGB")
    image.GetPointData().AddArray(arr)
    image.GetPointData().SetActiveScalars(arr.GetName())
    if view.mask is not None:
        m = numpy_to_vtk(np.ascontiguousarray(view.mask, dtype=np.uint8).ravel(), deep=True)
        m.SetName("Mask")
        image.GetPointData().AddArray(m)
    fd = image.GetFieldData()
    cam = view.camera
    set_field(fd, "CameraK", cam.K)
    set_field(fd, "CameraR", cam.R)
    set_field(fd, "CameraT", cam.t)
    set_field(fd, "CameraDistortion", cam.distortion)
    set_field(fd, "CaptureTime", [view.time])
    set_field(fd, "Ring", [view.ring])
    set_field(fd, "ViewId", str(view.id))
    set_field(fd, "Modality", view.modality)
    if view.ambient is not None:
        set_field(fd, "Ambient", [view.ambient])
    return image


def read_view(image, index=0):
    """A :class:`ViewData` from a view's vtkImageData; errors name the block."""
    fd = image.GetFieldData()
    K = get_field(fd, "CameraK")
    R = get_field(fd, "CameraR")
    t = get_field(fd, "CameraT")
    if K is None or R is None or t is None:
        msg = f"view block {index} has no camera in its field data (CameraK, CameraR, CameraT)"
        raise InputError(msg)
    W, H, _ = image.GetDimensions()
    cam = Camera(K=K.reshape(3, 3), R=R.reshape(3, 3), t=t, distortion=get_field(fd, "CameraDistortion", np.zeros(5)), width=W, height=H)
    pd = image.GetPointData()
    if pd.GetArray("Temperature") is not None:
        frame = vtk_to_numpy(pd.GetArray("Temperature")).reshape(H, W)
        modality = "thermal"
    elif pd.GetArray("RGB") is not None:
        frame = vtk_to_numpy(pd.GetArray("RGB")).reshape(H, W, 3)
        modality = "visual"
    else:
        msg = f"view block {index} has neither a Temperature nor an RGB point array"
        raise InputError(msg)
    mask = pd.GetArray("Mask")
    mask = None if mask is None else vtk_to_numpy(mask).reshape(H, W).astype(bool)
    time = get_field(fd, "CaptureTime", np.zeros(1))[0]
    ring = int(get_field(fd, "Ring", np.zeros(1))[0])
    ambient = get_field(fd, "Ambient")
    return ViewData(
        id=get_field(fd, "ViewId", f"view-{index}"),
        camera=cam,
        frame=frame,
        mask=mask,
        time=float(time),
        ring=ring,
        modality=get_field(fd, "Modality", modality),
        ambient=None if ambient is None else float(ambient[0]),
    )


def scan_multiblock(scan, *, progress=None):
    """A vtkMultiBlockDataSet of every view of a :class:`~thermocarve.scan.Scan`; the
    multiblock's field data holds ``Bounds`` and ``TableFace`` (when the scan has them) and ``Ambient``.
    Views that would not fit the memory budget (:mod:`thermocarve.memory`) are refused
    before the first frame is read."""
    sizes = []
    for view in scan.views:
        cam = scan.camera(view)
        sizes.append((cam.width or 0, cam.height or 0))
    check_frames_fit(sizes, f"{scan.root}")
    mb = vtkMultiBlockDataSet()
    mb.SetNumberOfBlocks(len(scan.views))
    ambient = float(scan.environment.get("ambient", 22.0))
    def read(view):  # the frames decoded side by side (OpenCV's decoders run without Python's lock)
        return view_image(ViewData(view.id, scan.camera(view), scan.frame(view), scan.mask(view), view.time, view.ring, scan.modality(view), ambient))

    for i, (view, image) in enumerate(zip(scan.views, ordered_imap(read, scan.views))):
        mb.SetBlock(i, image)
        mb.GetMetaData(i).Set(vtkMultiBlockDataSet.NAME(), str(view.id))
        if progress is not None:
            progress(i + 1, len(scan.views))
    if scan.bounds is not None:
        set_field(mb.GetFieldData(), "Bounds", scan.bounds)
    if scan.extra.get("table_face"):
        set_field(mb.GetFieldData(), "TableFace", str(scan.extra["table_face"]))
    set_field(mb.GetFieldData(), "Ambient", [ambient])
    set_field(mb.GetFieldData(), "LengthUnit", str(scan.units.get("length", "mm")))
    placement = (scan.extra.get("part_placement") or {}).get("to_world")
    if placement is not None:
        set_field(mb.GetFieldData(), "PartPlacement", np.asarray(placement, dtype=float).reshape(4, 4))
    return mb


def multiblock_views(mb):
    """The views (list of :class:`ViewData`) of a scan multiblock, in block order."""
    if mb is None:
        msg = "no views: the input is empty"
        raise InputError(msg)
    if isinstance(mb, vtkImageData):
        return [read_view(mb, 0)]
    views = []
    for i in range(mb.GetNumberOfBlocks()):
        block = mb.GetBlock(i)
        if block is None:
            continue
        if isinstance(block, vtkMultiBlockDataSet):
            views.extend(multiblock_views(block))
        elif isinstance(block, vtkImageData):
            views.append(read_view(block, i))
    return views
