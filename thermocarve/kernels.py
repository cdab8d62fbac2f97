"""The compiled kernels (``thermocarve/_ckernels.c``), loaded with ctypes.

The C file is built by ``pip install`` (an optional extension: without a C compiler the
install goes on without it). Each kernel has a reference next to its caller that gives
the same bits (numpy; for the surface's smoothing VTK's own filter; the calibration's
corner fit, whose erf is libm's, the same to rounding); :func:`available` says whether the compiled one is used.
``THERMOCARVE_KERNELS=numpy`` turns the compiled kernels off (to compare, or to rule
them out).
"""
from __future__ import annotations

import ctypes
import os
from functools import cache
from pathlib import Path

import numpy as np

__all__ = ["available", "column_pointers", "library", "pointer"]

_HERE = Path(__file__).resolve().parent


@cache
def _load():
    for path in sorted(_HERE.glob("_ckernels*.so")) + sorted(_HERE.glob("_ckernels*.pyd")):
        try:
            lib = ctypes.CDLL(str(path))
            _declare(lib)
        except (OSError, AttributeError):  # not loadable, or a build older than this module
            continue
        return lib
    return None


def _declare(lib):
    """The kernels' C signatures (an ``AttributeError`` where the build lacks one)."""
    i64, i32, i16, u8, f32, dbl = ctypes.c_int64, ctypes.c_int32, ctypes.c_int16, ctypes.c_uint8, ctypes.c_float, ctypes.c_double
    p = ctypes.POINTER
    signatures = {
        "tc_rasterise": (i64, [p(dbl), p(dbl), p(dbl), i64, p(i64), i64, i64, i64, p(dbl), ctypes.c_int, i64, p(dbl), p(dbl)]),
        "tc_depth_steps": (None, [p(dbl), i64, i64, dbl, dbl, p(u8)]),
        "tc_visible": (i64, [i64, p(dbl), p(dbl), p(dbl), p(dbl), p(dbl), p(dbl), i64, i64, i64, dbl, dbl, ctypes.c_int, dbl, dbl, dbl,
                             p(dbl), p(u8), p(f32), dbl, p(i64), p(dbl)]),
        "tc_bilinear": (None, [p(dbl), i64, i64, p(dbl), p(dbl), i64, p(dbl)]),
        "tc_bilinear_f32": (None, [p(f32), i64, i64, p(dbl), p(dbl), i64, p(dbl)]),
        "tc_accumulate": (None, [i64, p(i64), p(dbl), p(dbl), dbl, p(dbl), p(dbl), p(dbl), p(dbl), p(i32)]),
        "tc_carve_level": (i64, [i64, p(i32), p(u8), p(i16), ctypes.c_int, p(dbl), dbl, p(dbl), p(dbl), i64, p(dbl), p(i64), p(i64), p(p(i32)),
                                 p(i64), p(p(u8)), p(u8), ctypes.c_int, ctypes.c_int, i64, p(i32), p(i32), p(u8), p(i16), p(u8), p(i64)]),
        "tc_project_pinhole": (None, [i64, p(dbl), p(dbl), p(dbl), p(dbl), p(dbl)]),
        "tc_fill_cubes": (None, [i64, p(i32), i64, p(i64), p(i64), p(u8)]),
        "tc_signed_volume": (dbl, [i64, p(dbl), p(i64)]),
        "tc_mesh_area": (dbl, [i64, p(dbl), p(i64)]),
        "tc_tri_grid_cells": (None, [p(dbl), p(i64), i64, p(i64), p(dbl), dbl, ctypes.c_int, p(i64), p(i64), p(i64)]),
        "tc_closest_points": (None, [p(dbl), p(i64), p(i64), p(dbl), dbl, p(i64), p(i64), i64, p(dbl), dbl, p(dbl), p(dbl), p(i64)]),
        "tc_sinc_coefficients": (ctypes.c_int, [ctypes.c_int, dbl, ctypes.c_int, p(dbl)]),
        "tc_sinc_edges": (ctypes.c_int, [i64, i64, p(i64), p(i64), p(i64)]),
        "tc_sinc_classify": (None, [i64, i64, p(dbl), dbl, p(i64), p(i64), p(u8), p(i32), p(u8), p(u8)]),
        "tc_sinc_pass_f32": (None, [i64, i64, p(i64), p(i32), p(u8), p(u8), p(u8), ctypes.c_int, dbl, dbl, p(f32), p(f32), p(f32), p(f32)]),
        "tc_sinc_pass_f64": (None, [i64, i64, p(i64), p(i32), p(u8), p(u8), p(u8), ctypes.c_int, dbl, dbl, p(dbl), p(dbl), p(dbl), p(dbl)]),
        "tc_point_normals_f32": (None, [i64, i64, p(f32), p(i64), ctypes.c_int, p(f32)]),
        "tc_point_normals_f64": (None, [i64, i64, p(dbl), p(i64), ctypes.c_int, p(f32)]),
        "tc_corner_normal": (None, [i64, i64, p(dbl), p(dbl), p(dbl), p(dbl), p(dbl), p(dbl), p(dbl), p(dbl), p(dbl)]),
        "tc_corner_model": (None, [i64, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, dbl, dbl, ctypes.c_void_p, ctypes.c_void_p]),
        "tc_fe_count": (i64, [i64, i64, i64, p(u8), dbl, p(u8), p(u8), p(u8), p(i64), p(i64)]),
        "tc_fe_generate": (i64, [i64, i64, i64, p(u8), dbl, p(u8), p(u8), p(u8), p(i64), p(i64), p(dbl), p(f32), p(i64)]),
        "tc_newton_residuals32": (None, [i64, i64, p(i32), p(i32), p(dbl), p(dbl), p(dbl), p(dbl), p(dbl), p(dbl), p(dbl)]),
    }
    for name, (restype, argtypes) in signatures.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes


def library():
    """The loaded kernels, or ``None`` (not built, or ``THERMOCARVE_KERNELS=numpy``)."""
    if os.environ.get("THERMOCARVE_KERNELS", "").strip().lower() == "numpy":
        return None
    return _load()


def available():
    """Whether the compiled kernels are used."""
    return library() is not None


def pointer(array, ctype):
    """A ctypes pointer to a C-contiguous numpy array (``None`` for ``None``: a NULL)."""
    if array is None:
        return None
    if not array.flags.c_contiguous:
        msg = "kernel arrays must be C-contiguous"
        raise ValueError(msg)
    return array.ctypes.data_as(ctypes.POINTER(ctype))


def column_pointers(*columns):
    """``(pointers, stride, arrays)`` for float64 vectors of one length that a kernel reads
    as ``x[i * stride]``: the columns of one C-contiguous ``(n, k)`` array (or separate
    contiguous vectors) go as they are; vectors that do not share one stride are copied
    (``arrays`` keeps what the pointers point into)."""
    cols = [np.asarray(c, dtype=np.float64).reshape(-1) for c in columns]
    if len({len(c) for c in cols}) > 1:
        msg = "the columns must have one length"
        raise ValueError(msg)
    strides = {c.strides[0] for c in cols}
    if len(strides) > 1 or min(strides) <= 0 or min(strides) % 8:
        cols = [np.ascontiguousarray(c) for c in cols]
        strides = {8}
    return [c.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for c in cols], strides.pop() // 8, cols
