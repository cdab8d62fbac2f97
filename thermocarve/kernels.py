"""The compiled kernels (``thermocarve/_ckernels.c``), loaded with ctypes.

The C file is built by ``pip install`` (an optional extension: without a C compiler the
install goes on without it). Each kernel has a numpy reference next to its caller that
gives the same bits; :func:`available` says whether the compiled one is used.
``THERMOCARVE_KERNELS=numpy`` turns the compiled kernels off (to compare, or to rule
them out).
"""
from __future__ import annotations

import ctypes
import os
from functools import cache
from pathlib import Path

__all__ = ["available", "library", "pointer"]

_HERE = Path(__file__).resolve().parent
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_INT64_P = ctypes.POINTER(ctypes.c_int64)


@cache
def _load():
    for path in sorted(_HERE.glob("_ckernels*.so")) + sorted(_HERE.glob("_ckernels*.pyd")):
        try:
            lib = ctypes.CDLL(str(path))
        except OSError:
            continue
        lib.tc_rasterise.restype = ctypes.c_int64
        lib.tc_rasterise.argtypes = [_DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _INT64_P, ctypes.c_int64, ctypes.c_int64, ctypes.c_int64,
                                     _DOUBLE_P, ctypes.c_int, ctypes.c_int64, _DOUBLE_P, _DOUBLE_P]
        lib.tc_depth_steps.restype = None
        lib.tc_depth_steps.argtypes = [_DOUBLE_P, ctypes.c_int64, ctypes.c_int64, ctypes.c_double, ctypes.c_double, ctypes.POINTER(ctypes.c_uint8)]
        i64, dbl = ctypes.c_int64, ctypes.c_double
        lib.tc_visible.restype = i64
        lib.tc_visible.argtypes = [i64, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, i64, i64, dbl, dbl, ctypes.c_int, dbl, dbl, dbl,
                                   _DOUBLE_P, ctypes.POINTER(ctypes.c_uint8), ctypes.POINTER(ctypes.c_float), dbl, _INT64_P, _DOUBLE_P]
        lib.tc_bilinear.restype = None
        lib.tc_bilinear.argtypes = [_DOUBLE_P, i64, i64, _DOUBLE_P, _DOUBLE_P, i64, _DOUBLE_P]
        return lib
    return None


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
