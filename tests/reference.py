"""Plain reference implementations for the tests, written independently of the code
under test (no import from thermocarve.filters)."""
import numpy as np


def carve_grid_centres(bounds, level):
    """Voxel-centre coordinates of the carving grid (the documented contract: a cube of
    the bounds' largest extent, centred on the bounds' centre, 2**level cells a side)."""
    b = np.asarray(bounds, dtype=float).reshape(3, 2)
    side = (b[:, 1] - b[:, 0]).max()
    origin = b.mean(axis=1) - side / 2
    n = 2**level
    axis = (np.arange(n) + 0.5) * side / n
    return [origin[a] + axis for a in range(3)], side / n


def dense_carve(masks, cameras, bounds, level, *, tolerance=1, keep_outside=None):
    """Dense centre-test visual hull: a voxel stays unless `tolerance` views see its
    centre outside the silhouette. Points outside an image count as outside unless that
    view's keep_outside is True."""
    (xs, ys, zs), h = carve_grid_centres(bounds, level)
    b = np.asarray(bounds, dtype=float).reshape(3, 2)
    n = len(xs)
    keep_outside = keep_outside or [False] * len(masks)
    occ = np.zeros((n, n, n), dtype=bool)
    for i, x in enumerate(xs):  # one x-slab at a time keeps memory small
        if not b[0, 0] <= x <= b[0, 1]:
            continue
        Y, Z = np.meshgrid(ys, zs, indexing="ij")
        X = np.column_stack([np.full(Y.size, x), Y.ravel(), Z.ravel()])
        inside = (X[:, 1] >= b[1, 0]) & (X[:, 1] <= b[1, 1]) & (X[:, 2] >= b[2, 0]) & (X[:, 2] <= b[2, 1])
        outs = np.zeros(len(X), dtype=int)
        for mask, cam, keep in zip(masks, cameras, keep_outside):
            uv = cam.project(X)
            u = np.floor(uv[:, 0] + 0.5)
            v = np.floor(uv[:, 1] + 0.5)
            ok = np.isfinite(u) & (u >= 0) & (u < mask.shape[1]) & (v >= 0) & (v < mask.shape[0])
            out = np.full(len(X), not keep)
            out[ok] = ~mask[v[ok].astype(int), u[ok].astype(int)]
            outs += out
        occ[i] = (inside & (outs < tolerance)).reshape(n, n)
    return occ, h


def monte_carlo_hull_volume(masks, cameras, bounds, n_points, rng):
    """Volume of the pixel-exact visual hull by uniform sampling of the bounds."""
    b = np.asarray(bounds, dtype=float).reshape(3, 2)
    X = rng.uniform(b[:, 0], b[:, 1], size=(n_points, 3))
    keep = np.ones(n_points, dtype=bool)
    for mask, cam in zip(masks, cameras):
        uv = cam.project(X)
        u, v = np.floor(uv[:, 0] + 0.5), np.floor(uv[:, 1] + 0.5)
        ok = np.isfinite(u) & (u >= 0) & (u < mask.shape[1]) & (v >= 0) & (v < mask.shape[0])
        inside = np.zeros(n_points, dtype=bool)
        inside[ok] = mask[v[ok].astype(int), u[ok].astype(int)]
        keep &= inside
    box = np.prod(b[:, 1] - b[:, 0])
    p = keep.mean()
    return box * p, box * np.sqrt(p * (1 - p) / n_points)
