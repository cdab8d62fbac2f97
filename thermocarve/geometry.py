"""Small geometric helpers shared by the layers (numpy only)."""
from __future__ import annotations

import numpy as np

__all__ = ["barycentric", "interpolate_in_triangles"]


def barycentric(p, a, b, c):
    """Barycentric weights (wa, wb, wc), each (N,), of points p (N, 3) in triangles (a, b, c)
    (each (N, 3)); degenerate triangles get (1/3, 1/3, 1/3)."""
    v0, v1, v2 = b - a, c - a, p - a
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    den = d00 * d11 - d01 * d01
    ok = den > 0
    safe = np.where(ok, den, 1.0)
    wb = np.where(ok, (d11 * d20 - d01 * d21) / safe, 1.0 / 3.0)
    wc = np.where(ok, (d00 * d21 - d01 * d20) / safe, 1.0 / 3.0)
    return 1.0 - wb - wc, wb, wc


def interpolate_in_triangles(p, points, triangles, values):
    """Values (N,) at points p (N, 3) lying in the given triangles ((N, 3) vertex ids) of a
    mesh with per-point ``values``."""
    points = np.asarray(points)
    values = np.asarray(values, dtype=float)
    tri = np.asarray(triangles)
    wa, wb, wc = barycentric(np.asarray(p, dtype=float), points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]])
    return wa * values[tri[:, 0]] + wb * values[tri[:, 1]] + wc * values[tri[:, 2]]
