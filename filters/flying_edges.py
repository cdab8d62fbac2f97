"""Flying edges of a uint8 volume by the compiled kernel: VTK's ``vtkFlyingEdges3D`` (one
contour value; no normals, gradients, scalars or attributes), its points in its order and
to its bits and its triangles, in two calls of C built with optimisation (the counts,
then the points and triangles). The occupancy that the surface stage contours is such a
volume; ParaView 5.11's VTK is built without optimisation, where VTK's filter takes
about five times as long (docs/performance.md). The kernel is used only where it gives the running VTK's output on
check volumes (once a process); else, and for other inputs, VTK's filter runs.
"""
from __future__ import annotations

import ctypes
from functools import cache

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonCore import VTK_UNSIGNED_CHAR, vtkPoints
from vtkmodules.vtkCommonDataModel import vtkImageData, vtkPolyData
from vtkmodules.vtkFiltersCore import vtkFlyingEdges3D

from thermocarve.vtkglue.arrays import cell_array

from ..kernels import library, pointer

__all__ = ["flying_edges", "arrays_contourer", "contour_polydata", "volume_image", "vtk_flying_edges"]

# vtkFlyingEdges3D's voxel cases as its filter makes them (the marching-cubes table in
# flying edges' numbering): for each of the 256 cases (bit v set where corner v = x + 2 y
# + 4 z is at or above the value) one byte, its number of triangles, then three bytes a
# triangle, its voxel edges (0-3 along x from corners 0, 2, 4, 6; 4-7 along y from 0, 1,
# 4, 5; 8-11 along z from 0, 1, 2, 3). Read from VTK's filter, one voxel a case; checked
# against the running VTK's filter before use.
_FE_CASES = bytes.fromhex(
    "000100040801000905020504080905080104010a0200010a08000a02050009010a040305010a050a09090a0801050b010200"
    "0408050b0102090b010009010301040801080b0b08090204050b0a040b0300050b000b08080b0a0304000904090a0a090b02"
    "090b080b0a08010208060202000406020402000905080602030209050205060605040208060204010a030a06020a02010102"
    "0003090500080602010a0404020a06090a0209010a09050102050b0108060203040602040200050b0103090b010901000806"
    "020401090b0106090104060602090304050b040b0a06020804050b0a050a0205020006020a04020806090a00090b0a0a0400"
    "03020a0602090a090b0a0109020702090207000408020002070500070308020708070404070502090207010a040300010a00"
    "0a0802070903000207000705010a0404010705010807010a0802070802050b0109020703040800050b0102070903070b0107"
    "01020201000401070b040701040207040802030b0a040b04050902070402070900050808050b080b0a04070002070a00070b"
    "0a0a040003070802070b080b0a08020908060709060309000409040707040603000806000605050607020504070406070306"
    "070906090804010a04090607090106090001010a0604010a04000805050806050607030a05010a0605060705030908060906"
    "070b0105040b0105090007070004070406040801000807010806070b01070301070b010407040607040908070806070b0405"
    "0b0a040507000607090006000a050b000a000b050a000b0a04000b0007080600070006020a070b06070a01060a0302040800"
    "0a0306020009050a0306030809050805040a0306020604010306010306080006000303000103010306010604000905040501"
    "03050308050809080306020b010503060a03050b0104080003060a0301000901090b03060a0403060a01040b0b04080b0809"
    "030b03060b0605050604040b0306050b0605060805080004000604000b0600090b03060b03060b0306080b08090b02030208"
    "0a030803040a0304030000030203080a03080302090500040903020904030905040a03040308040108010202010302000102"
    "02010304050009010204010302020804030502090501020103020303020803080a01050b04050b01040a00000a0300030204"
    "02080a020a0300090101090b050b04090b01040904020a03040204030408040508050308030203050b030b00050b03000302"
    "000502040302080403040b0009040b0409020b020903020b02020709060a03030004080207090a030603070500070002060a"
    "03040a0306080204040207040705030604010601030709020409020700030800010303060804040103040306050007070002"
    "05030801030608010805020708050807030902070b0105060a030403060a050b0100040802070904060a03070b02020b0102"
    "0100050408020402070407010b01070a0306040902070b030505030605060405050b0305030605060008000609020705020b"
    "0002070b000b0403060b040b0604060b0306080b070b02020b080303070903090a0a090804040a0300040300030700070904"
    "00080a000a07000705070a030303040a03070407050404070908070801070103040108030903070900030001030505080705"
    "00080708030401080308010205030701030504050b01090a0709080a0a03070500040a000a03000309070903050b01050a07"
    "080a03070807000b01070007010403040a03070401040b0b040705050304050b03040308070903080309040b00050b030009"
    "000707000302000804070b03010b0307010b07030200040807030b0209050007030b0305040805080907030b02010a040b07"
    "03030a08000a00010b070303000905010a0407030b0407030b05010909010a090a0802050703010503030507030503010408"
    "00030907030903000003010407080907010807030104080103030a0403040707040504000a0800070a00050707030a040403"
    "0a00030400070300090703030907030a090a08090207030b02080603020004020406030b070305000907030b080602040b07"
    "030506090504060602090304010a0602080b07030407030b020106020001010a0604000905020806010a0407030b05090501"
    "09010a090a0206020a07030b0303010503050702080604050701070301040200040602040806020907000007030003010506"
    "09040602090409010703090109030408060204070a04050707030a05070a0507030a050a0006020a000a0205000907000703"
    "0003040a040308060204030907030a0902090606090a020b0902030b020302030b020b09000408030b05000b000303000204"
    "080504080305080203030b05030b09020b02030a040104000108010a08020b0902030b0404010a000305000203030b050503"
    "0502030b05020508010a0508050a030509020502010102030404080005090101090201020302000201020301030801040802"
    "01020301040902030903040904050a04030508050a0800050a05030902050305020304030a040003000203020308020a0803"
    "0306030b060b08080b090400040600060b000b09030b06040b060305060b050806050008030b06030b050605040604010a04"
    "0b08030b090808060305010600010a06000609030b0609060b0505000805080605060b030b06010a04040a05010a06050b05"
    "0303050604050301050803050908080603050109030105090309060004090609040306000806030003010002060104030106"
    "050803090806030903050a0403050304020005090a06030406000806030004000a0a00030106030a020a0b07060a07030a0b"
    "070a07060800040307060a070a0b050009040b07060b060a09050808050403010b0701070404070604080001080107080706"
    "0b07010409050007040b07060404010b050901080905010801060b0701060107030a01050a05060605070400040805060105"
    "0706060a010409070609060109010001060a05060107060a0107010904080109010802050704040706030006080005060507"
    "0603090400090704070604020906080706090307020807080b0b080a0407020007000a070a0b0a000404000905080b02080a"
    "0b0b0702050b020a0b07020a020409050204020504010b070401070407020402080307010b0702010200010504010b040b07"
    "0407080208070009050407010b0702010501090901020401050701070801080a02080705000a0200040a020a0701050a070a"
    "050500070100090701070a0208070a07080209070201040a0308070208040704050702000702050700040807020804070907"
    "00000704010907020302060a020a09090a0b0400040802060909060a090a0b04050a0b05020a050002060a02050402050408"
    "0205020b060a020b020a04010b090109060106040609020509060b0902060b060108000601060005040b0604010b060b0205"
    "000b020b000205010b0802060402060a09020a090a010901050509020609060a090a0501050a000408030a02060a01020100"
    "02040a02060a0102080204040201030205090206050604050402050902060500050808050602020400060402010206080209"
    "080b0b080a03040900040a090a0b0903000b0500080b080a0b02040b050a0b0403010804010b080b09080209010b00010904"
    "010804010b0800080505080b0105010b03050a0105090a09080a04040900040a0905090101090a02000a01080a0001040a01"
    "02050804090805010005090100080400"
)


@cache
def _tables():
    """``(cases (256, 16), uses (256, 12))`` for the kernel, or ``None`` where it is not
    built or does not give the running VTK's output on the check volumes."""
    lib = library()
    if lib is None:
        return None
    cases = np.zeros((256, 16), np.uint8)
    uses = np.zeros((256, 12), np.uint8)
    pos = 0
    for c in range(256):
        n = _FE_CASES[pos]
        edges = np.frombuffer(_FE_CASES, np.uint8, 3 * n, pos + 1)
        cases[c, 0] = n
        cases[c, 1 : 1 + 3 * n] = edges
        uses[c, edges] = 1
        pos += 1 + 3 * n
    tables = (cases, uses)
    rng = np.random.default_rng(5)
    # every voxel case about twenty times, in an image of an origin, a spacing, a rotation
    # and an extent from (3, -2, 1) (VTK's filter moves its points by the image's
    # index-to-physical matrix), and in one whose index space is the world (it leaves them)
    direction = (0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    checks = [volume_image(rng.random((13, 17, 19)) < 0.5, origin=(1.25, -3.5, 0.75), spacing=(0.7, 0.5, 1.1), lo=(3, -2, 1), direction=direction),
              volume_image(rng.random((5, 6, 7)) < 0.5)]
    for image in checks:
        if not _same(_compiled(image, "Occupancy", 0.5, lib, tables), vtk_flying_edges(image, "Occupancy", 0.5)):
            return None
    return tables


def volume_image(occupied, *, origin=(0.0, 0.0, 0.0), spacing=(1.0, 1.0, 1.0), lo=(0, 0, 0), direction=None):
    """A vtkImageData of a (z, y, x) volume (boolean, or uint8) as point array ``Occupancy`` (uint8)."""
    nz, ny, nx = occupied.shape
    image = vtkImageData()
    image.SetExtent(lo[0], lo[0] + nx - 1, lo[1], lo[1] + ny - 1, lo[2], lo[2] + nz - 1)
    image.SetOrigin(*origin)
    image.SetSpacing(*spacing)
    if direction is not None:
        image.SetDirectionMatrix(*direction)
    array = numpy_to_vtk(np.ascontiguousarray(occupied, dtype=np.uint8).ravel(), deep=True)
    array.SetName("Occupancy")
    image.GetPointData().SetScalars(array)
    return image


def _same(a, b):
    """Whether two contours have the same points (to the bit) and triangles."""
    if a.GetNumberOfPoints() != b.GetNumberOfPoints() or a.GetNumberOfCells() != b.GetNumberOfCells():
        return False
    if not a.GetNumberOfPoints():
        return True
    pa, pb = (vtk_to_numpy(m.GetPoints().GetData()) for m in (a, b))
    ca, cb = (vtk_to_numpy(m.GetPolys().GetConnectivityArray()) for m in (a, b))
    oa, ob = (vtk_to_numpy(m.GetPolys().GetOffsetsArray()) for m in (a, b))
    return pa.dtype == pb.dtype and np.array_equal(pa, pb) and np.array_equal(ca, cb) and np.array_equal(oa, ob)


def vtk_flying_edges(image, array, value):
    """VTK's own filter (points only): the kernel's reference."""
    contour = vtkFlyingEdges3D()
    contour.SetValue(0, float(value))
    contour.SetInputData(image)
    contour.ComputeNormalsOff()
    contour.ComputeGradientsOff()
    contour.ComputeScalarsOff()
    contour.SetInputArrayToProcess(0, 0, 0, 0, array)  # (points)
    contour.Update()
    out = vtkPolyData()
    out.ShallowCopy(contour.GetOutput())
    return out


def flying_edges(image, array="Occupancy", value=0.5):
    """The contour of ``image``'s point array ``array`` at ``value`` as
    :func:`vtk_flying_edges` gives it: by the kernel where the array is uint8 of one
    component (and the kernel passed its check), else by VTK's filter."""
    kernel = _kernel()
    if kernel is not None:
        out = _compiled(image, array, value, *kernel)
        if out is not None:
            return out
    return vtk_flying_edges(image, array, value)


def _kernel():
    """``(library, tables)``, or ``None`` where the kernel is not built, is turned off
    (``THERMOCARVE_KERNELS=numpy``, read at each call) or did not pass its check."""
    lib = library()
    tables = _tables() if lib is not None else None
    return None if tables is None else (lib, tables)


def _compiled(image, array, value, lib, tables):
    scalars = image.GetPointData().GetArray(array)
    dims = image.GetDimensions()
    if scalars is None or scalars.GetDataType() != VTK_UNSIGNED_CHAR or scalars.GetNumberOfComponents() != 1 or min(dims) < 2:
        return None
    if scalars.GetNumberOfTuples() != dims[0] * dims[1] * dims[2]:
        return None
    # where VTK's filter places its points (vtkImageTransform): the index-to-physical matrix
    m4 = image.GetIndexToPhysicalMatrix()
    matrix = np.array([m4.GetElement(r, c) for r in range(4) for c in range(4)], dtype=np.float64)
    volume = vtk_to_numpy(scalars).reshape(dims[::-1])
    points, triangles = _contour_arrays(lib, tables, volume, float(value), image.GetExtent()[::2], matrix)
    return contour_polydata(points, triangles)


def contour_polydata(points, triangles):
    """A vtkPolyData of float32 points (N, 3) and triangles (M, 3), as VTK's filter makes
    its output."""
    out = vtkPolyData()
    pts = vtkPoints()
    data = numpy_to_vtk(np.ascontiguousarray(points, dtype=np.float32), deep=True)
    data.SetName(pts.GetData().GetName())
    pts.SetData(data)
    out.SetPoints(pts)
    out.SetPolys(cell_array(triangles))
    return out


def arrays_contourer():
    """The kernel without VTK objects: a function ``(volume, value, lo)`` of a (z, y, x)
    uint8 volume (each side at least 2) whose first point has the index ``lo``, giving
    ``(points (N, 3) float32, triangles (M, 3))`` in index space as VTK's filter gives them
    for an image of origin 0 and spacing 1; ``None`` where the kernel is not built or did
    not pass its check. The band surface contours its bricks so."""
    kernel = _kernel()
    if kernel is None:
        return None
    lib, tables = kernel
    identity = np.eye(4).ravel()

    def contour(volume, value=0.5, lo=(0, 0, 0)):
        volume = np.ascontiguousarray(volume, dtype=np.uint8)
        if volume.ndim != 3 or min(volume.shape) < 2:
            msg = f"flying edges needs a volume of at least 2 x 2 x 2 points, got {volume.shape}"
            raise ValueError(msg)
        return _contour_arrays(lib, tables, volume, float(value), lo, identity)

    return contour



def _contour_arrays(lib, tables, volume, value, lo, matrix):
    """The kernel's two calls on a C-contiguous (z, y, x) uint8 volume."""
    nz, ny, nx = volume.shape
    cases, uses = tables
    u8, i64 = ctypes.c_uint8, ctypes.c_int64
    xc = np.empty((nx - 1) * ny * nz, np.uint8)
    meta = np.empty(ny * nz * 6, np.int64)
    totals = np.zeros(2, np.int64)
    args = (nx, ny, nz, pointer(volume, u8), value, pointer(cases, u8), pointer(uses, u8), pointer(xc, u8), pointer(meta, i64))
    lib.tc_fe_count(*args, pointer(totals, i64))
    points = np.empty((int(totals[0]), 3), np.float32)
    triangles = np.empty((int(totals[1]), 3), np.int64)
    lo = np.asarray(lo, dtype=np.int64)
    lib.tc_fe_generate(*args, pointer(lo, i64), pointer(matrix, ctypes.c_double), pointer(points, ctypes.c_float), pointer(triangles, i64))
    return points, triangles
