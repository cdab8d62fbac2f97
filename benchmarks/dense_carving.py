"""Dense centre-test carving in numpy: the baseline of the carving benchmark.

Every voxel centre of the grid is projected into every view (views in turn, voxels
already carved are skipped) and kept when its pixel is in the silhouette. Written
plainly, independently of filters/carving.py.
"""
import numpy as np


def dense_centre_carve(masks, cameras, cube_origin, side, n, bounds, *, keep_outside=None, chunk=4_000_000):
    """Bool (n, n, n) occupancy [i, j, k] of voxel centres cube_origin + (ijk + 0.5) * side / n."""
    h = side / n
    c = cube_origin[None, :] + (np.arange(n)[:, None] + 0.5) * h  # per-axis centre coordinates
    b = np.asarray(bounds, dtype=float).reshape(3, 2)
    keep_outside = keep_outside or [False] * len(masks)
    occ = np.ones((n, n, n), dtype=bool)
    for axis in range(3):
        inside = (c[:, axis] >= b[axis, 0]) & (c[:, axis] <= b[axis, 1])
        shape = [1, 1, 1]
        shape[axis] = n
        occ &= inside.reshape(shape)
    flat = occ.ravel()
    for mask, cam, keep in zip(masks, cameras, keep_outside):
        H, W = mask.shape
        P = cam.P
        idx = np.nonzero(flat)[0]
        for s in range(0, idx.size, chunk):
            sel = idx[s : s + chunk]
            i, rem = np.divmod(sel, n * n)
            j, k = np.divmod(rem, n)
            X = np.column_stack([c[i, 0], c[j, 1], c[k, 2]])
            hom = X @ P[:, :3].T + P[:, 3]
            z = hom[:, 2]
            u = np.floor(hom[:, 0] / z + 0.5).astype(np.int64)
            v = np.floor(hom[:, 1] / z + 0.5).astype(np.int64)
            in_img = (z > 0) & (u >= 0) & (u < W) & (v >= 0) & (v < H)
            keep_vox = np.full(sel.size, keep)
            keep_vox[in_img] = mask[v[in_img], u[in_img]]
            flat[sel[~keep_vox]] = False
    return flat.reshape(n, n, n)
