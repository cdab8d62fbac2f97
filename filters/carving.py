"""Octree carving of the visual hull (core, no VTK).

Szeliski (1993), "Rapid octree construction from image sequences", as used in the
thesis (section 3.5, Fig. 3.10): a root cube around the part is projected into every
view and classified as (1) outside the silhouette, (2) inside it, or (3) ambiguous;
ambiguous cubes are split into eight, level by level, down to ``max_level``.

Implementation notes (why it is fast):

* a level is one call of a compiled kernel (``tc_carve_level``: the children made, their
  tests, the next level's cubes compacted; the views tried first from the one that last
  removed a cube, and the eight children's box tests from the 27 projected points of the
  parent's grid); its numpy reference (:class:`_NumpyLevels`, also the path of distorted
  cameras) classifies all cubes of a level together, one view at a time, and takes the
  same decisions;
* a cube's projection lies inside the bounding box of its eight projected corners,
  so a summed-area table of the mask answers "no silhouette pixel in the box"
  (outside) and "only silhouette pixels" (inside) in O(1) per cube;
* a view in which a cube is already inside is not tested again for its children
  (``pending`` views per cube), and a cube that enough views call outside is dropped
  at once;
* at ``max_level`` the remaining views decide by the cube centre's pixel, so the
  result equals dense centre-test carving of the same grid voxel for voxel.

The grid: the root cube has the side of the bounds' largest extent and is centred on
the bounds' centre; level ``L`` has ``2**L`` cells a side. Only voxels whose centre lies
within the bounds are kept (:func:`carve_grid`).
"""
from __future__ import annotations

import ctypes
import math
import warnings
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import CarvingError
from ..kernels import library, pointer
from ..threads import ordered_imap, ordered_map, worker_count

__all__ = ["CarveResult", "CarvingError", "CarvingWarning", "carve_grid", "octree_carve", "bounds_from_cameras", "OUTSIDE_IMAGE"]

OUTSIDE_IMAGE = ("auto", "carve", "keep")
MAX_LEVEL = 12
CHUNK_CUBES = 400_000  # cubes classified at once: bounds the temporaries (about 200 bytes a cube)
VIEWS_ON_THREADS = 20_000_000  # mask pixels from which the views' tables are made on threads
# a cube's children in VTK's hyper tree order (x fastest): child c is (c & 1, c >> 1 & 1, c >> 2)
CHILDREN = np.array([[c & 1, (c >> 1) & 1, c >> 2] for c in range(8)], dtype=np.int32)



class CarvingWarning(UserWarning):
    """The hull touches the bounds, or a view carves nothing."""


@dataclass
class CarveResult:
    """Occupancy of the carved hull.

    ``occupancy[i, j, k]`` is the voxel whose centre is ``origin + (i, j, k) * spacing``
    (x, y, z); it is the crop ``offset .. offset + shape`` of the full
    ``grid_size**3`` grid of level ``level``. A sparse result (``octree_carve(...,
    dense=False)``) has ``occupancy`` ``None`` and only ``cubes``: the kept cubes as
    ``(level, ijk (n, 3))`` pairs, a cube ``ijk`` of level ``l`` covering the voxels
    ``ijk * 2**(level - l)`` .. ``(ijk + 1) * 2**(level - l) - 1`` of the finest grid;
    its memory follows the hull's surface, not its volume.
    """

    occupancy: np.ndarray | None
    origin: np.ndarray
    spacing: float
    level: int
    offset: np.ndarray
    grid_size: int
    stats: list = field(default_factory=list)
    bounds: list | None = None
    touches_bounds: bool = False
    cubes: list | None = None
    tree: dict | None = None

    @property
    def n_voxels(self):
        """Occupied voxels of the finest level (counted from the kept cubes where there are
        any: they never overlap and lie within the crop)."""
        if self.cubes is not None:
            return int(sum(len(c) * 8 ** (self.level - lv) for lv, c in self.cubes))
        return int(self.occupancy.sum())

    @property
    def volume(self):
        return float(self.n_voxels) * self.spacing**3

    @property
    def shape(self):
        """The crop's shape (voxels along x, y, z)."""
        if self.occupancy is not None:
            return tuple(self.occupancy.shape)
        return tuple(int(x) for x in self._crop()[1] - self._crop()[0])

    def _crop(self):
        return _crop_of(self.cubes, self.level, self.grid_size)

    def dense(self):
        """This result with its dense occupancy crop (itself when it has one)."""
        if self.occupancy is not None:
            return self
        off, end = self._crop()
        occ = _dense_occupancy(self.cubes, self.level, off, end)
        return CarveResult(occ, self.cube_origin + (off + 0.5) * self.spacing, self.spacing, self.level, off, self.grid_size,
                           self.stats, self.bounds, self.touches_bounds, self.cubes)

    @property
    def cube_origin(self):
        """The full grid's corner: voxel ``(i, j, k)`` of the finest level has its centre at
        ``cube_origin + ((i, j, k) + 0.5) * spacing``."""
        return np.asarray(self.origin, dtype=float) - (np.asarray(self.offset, dtype=float) + 0.5) * self.spacing

    def full_occupancy(self):
        d = self.dense()
        out = np.zeros((self.grid_size,) * 3, dtype=bool)
        i, j, k = d.offset
        a, b, c = d.occupancy.shape
        out[i : i + a, j : j + b, k : k + c] = d.occupancy
        return out


def _index_range(cubes, max_level):
    """``(lo, hi)`` (3,) each: the finest-level voxel index box ``lo .. hi - 1`` of the kept
    cubes (``lo > hi`` where there are none)."""
    lo_idx = np.full(3, np.iinfo(np.int64).max, dtype=np.int64)
    hi_idx = np.zeros(3, dtype=np.int64)
    for level, c in cubes:
        if len(c):
            scale = 2 ** (max_level - level)
            for a in range(3):  # (one axis at a time: a reduction along the rows of an (n, 3) array is slow)
                lo_idx[a] = min(lo_idx[a], int(c[:, a].min()) * scale)
                hi_idx[a] = max(hi_idx[a], (int(c[:, a].max()) + 1) * scale)
    return lo_idx, hi_idx


def _crop_of(cubes, max_level, n, pad=1):
    """``(off, end)`` (3,) each: the finest-level index box of the kept cubes, ``pad``
    voxels wider on each side within the grid."""
    return _padded(*_index_range(cubes, max_level), n, pad)


def _padded(lo_idx, hi_idx, n, pad=1):
    """The index box ``lo_idx .. hi_idx`` ``pad`` voxels wider on each side within the grid of ``n``."""
    return np.maximum(lo_idx - pad, 0), np.minimum(hi_idx + pad, n)


def _dense_occupancy(cubes, max_level, off, end):
    """The kept cubes expanded into a dense bool crop ``off .. end`` of the finest grid,
    laid out with x varying fastest (Fortran order), as a vtkImageData keeps its points:
    the image is then a copy of its memory, not a transposition."""
    occ = np.zeros(tuple(int(x) for x in end - off), dtype=bool, order="F")
    lib = library()
    if lib is not None:
        # the kernel fills a C-order (z, y, x) array: the same memory
        o = np.ascontiguousarray(off[::-1], dtype=np.int64)
        zyx = occ.transpose(2, 1, 0)
        shape = np.array(zyx.shape, dtype=np.int64)
        for level, c in cubes:
            c = np.ascontiguousarray(np.asarray(c)[:, ::-1], dtype=np.int32)
            lib.tc_fill_cubes(len(c), pointer(c, ctypes.c_int32), 2 ** (max_level - level), pointer(o, ctypes.c_int64), pointer(shape, ctypes.c_int64),
                              pointer(zyx.view(np.uint8), ctypes.c_uint8))
        return occ
    for level, c in cubes:
        if not len(c):
            continue
        scale = 2 ** (max_level - level)
        starts = c.astype(np.int64) * scale - off
        if scale == 1:
            occ[starts[:, 0], starts[:, 1], starts[:, 2]] = True
            continue
        if scale >= 4 and len(c) <= 100_000:  # few large blocks: slices are cheapest
            for s in starts:
                occ[s[0] : s[0] + scale, s[1] : s[1] + scale, s[2] : s[2] + scale] = True
            continue
        # many small blocks: offsets within the block, vectorised over cubes
        r = np.arange(scale)
        block = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
        step = max(1, 2_000_000 // scale**3)
        for chunk in range(0, len(starts), step):
            p = (starts[chunk : chunk + step][:, None, :] + block[None]).reshape(-1, 3)
            occ[p[:, 0], p[:, 1], p[:, 2]] = True
    return occ


def carve_grid(bounds, level):
    """``(cube_origin (3,), cube_side, n)`` of the carving grid of ``bounds`` at ``level``:
    voxel ``(i, j, k)`` has its centre at ``cube_origin + ((i, j, k) + 0.5) * cube_side / n``."""
    b = np.asarray(bounds, dtype=float).reshape(3, 2)
    side = float((b[:, 1] - b[:, 0]).max())
    centre = b.mean(axis=1)
    return centre - side / 2.0, side, 2**level


def _integral(mask):
    """``(sat, box)``: the summed-area table (h+1, w+1) int32 of the bool mask's bounding box
    of silhouette pixels ``box = (u0, v0, w, h)`` (beyond it the mask is empty: the table
    is no larger than the part's image, whose memory costs more than its sums)."""
    rows, cols = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    if not len(rows):
        return np.zeros((2, 2), dtype=np.int32), (0, 0, 1, 1)
    v0, v1, u0, u1 = int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1])
    crop = np.ascontiguousarray(mask[v0 : v1 + 1, u0 : u1 + 1], dtype=np.uint8)
    return cv2.integral(crop, sdepth=cv2.CV_32S), (u0, v0, u1 - u0 + 1, v1 - v0 + 1)


def _box_sums(sat, box, u0, v0, u1, v1):
    """Silhouette pixels in the image boxes ``u0..u1 x v0..v1`` (inclusive, within the image)."""
    bu, bv, bw, bh = box
    x0, x1 = np.maximum(u0 - bu, 0), np.minimum(u1 - bu, bw - 1)
    y0, y1 = np.maximum(v0 - bv, 0), np.minimum(v1 - bv, bh - 1)
    empty = (x0 > x1) | (y0 > y1)
    x0, x1, y0, y1 = (np.where(empty, 0, a) for a in (x0, x1, y0, y1))
    s = sat[y1 + 1, x1 + 1] - sat[y0, x1 + 1] - sat[y1 + 1, x0] + sat[y0, x0]
    return np.where(empty, 0, s)


class _View:
    def __init__(self, mask, camera, keep_outside):
        self.mask = np.ascontiguousarray(mask, dtype=bool)
        self.H, self.W = self.mask.shape
        self.sat, self.box = _integral(self.mask)
        self.P = camera.P
        self.M = np.ascontiguousarray(self.P[:, :3], dtype=np.float64)
        self.p4 = np.ascontiguousarray(self.P[:, 3], dtype=np.float64)
        self.camera = camera
        self.distorted = camera.has_distortion
        self.keep_outside = keep_outside

    def project_h(self, X):
        """Homogeneous image coordinates (n, 3) of world points (n, 3)."""
        return X @ self.M.T + self.p4

    def pixels(self, hom):
        """Continuous pixel coordinates (u, v) and depth z of homogeneous points (..., 3)."""
        z = hom[..., 2]
        safe = np.where(z > 1e-12, z, 1.0)
        if not self.distorted:
            return hom[..., 0] / safe, hom[..., 1] / safe, z
        K = self.camera.K
        Kinv = np.linalg.inv(K)
        xn = (Kinv[0, 0] * hom[..., 0] + Kinv[0, 1] * hom[..., 1] + Kinv[0, 2] * z) / safe
        yn = (Kinv[1, 1] * hom[..., 1] + Kinv[1, 2] * z) / safe
        xd, yd = self.camera.distort_normalized(xn, yn)
        return K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2], z

    def classify_boxes(self, centres, half):
        """Per cube: 0 ambiguous, 1 outside, 2 inside (the compiled carving's reference)."""
        n = len(centres)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        off = half * signs @ self.M.T  # (8, 3)
        hc = self.project_h(centres)  # (n, 3)
        # corners laid out (8, n) so that the reductions run over the first axis
        hom = np.empty((3, 8, n))
        for a in range(3):
            hom[a] = hc[:, a][None, :] + off[:, a][:, None]
        u, v, z = self.pixels(np.moveaxis(hom, 0, -1)) if self.distorted else (None, None, hom[2])
        if not self.distorted:
            safe = np.where(z > 1e-12, z, 1.0)
            u, v = hom[0] / safe, hom[1] / safe
        eps = 1e-6 + (1.0 if self.distorted else 0.0)
        umin = np.clip(u.min(axis=0) - eps, -1e7, 1e7)
        umax = np.clip(u.max(axis=0) + eps, -1e7, 1e7)
        vmin = np.clip(v.min(axis=0) - eps, -1e7, 1e7)
        vmax = np.clip(v.max(axis=0) + eps, -1e7, 1e7)
        front = z.min(axis=0) > 1e-9
        iu0 = np.floor(umin + 0.5).astype(np.int64)
        iu1 = np.floor(umax + 0.5).astype(np.int64)
        iv0 = np.floor(vmin + 0.5).astype(np.int64)
        iv1 = np.floor(vmax + 0.5).astype(np.int64)
        total = (iu1 - iu0 + 1) * (iv1 - iv0 + 1)
        visible = (iu1 >= 0) & (iu0 <= self.W - 1) & (iv1 >= 0) & (iv0 <= self.H - 1)
        cu0, cu1 = np.clip(iu0, 0, self.W - 1), np.clip(iu1, 0, self.W - 1)
        cv0, cv1 = np.clip(iv0, 0, self.H - 1), np.clip(iv1, 0, self.H - 1)
        s = np.where(visible, _box_sums(self.sat, self.box, cu0, cv0, cu1, cv1), 0)
        if self.keep_outside:
            area_in = np.where(visible, (cu1 - cu0 + 1) * (cv1 - cv0 + 1), 0)
            s = s + (total - area_in)
        out = np.zeros(n, dtype=np.int8)
        out[front & (s == 0)] = 1
        out[front & (s == total)] = 2
        return out

    def centre_outside(self, centres):
        """Per point: True where this view says outside (the centre test; the compiled
        carving's reference)."""
        u, v, z = self.pixels(self.project_h(centres))
        iu = np.floor(np.clip(u, -1e7, 1e7) + 0.5).astype(np.int64)
        iv = np.floor(np.clip(v, -1e7, 1e7) + 0.5).astype(np.int64)
        inside_image = (z > 1e-9) & (iu >= 0) & (iu < self.W) & (iv >= 0) & (iv < self.H)
        out = np.full(len(centres), not self.keep_outside)
        idx = np.nonzero(inside_image)[0]
        out[idx] = ~self.mask[iv[idx], iu[idx]]
        return out


def bounds_from_cameras(cameras, masks, *, level=5, margin_cells=2, refinements=3):
    """Bounds derived from the silhouettes' viewing cones: a coarse, conservative carve (a
    cube goes only when it lies wholly outside a silhouette) of a box around the camera
    centres; its occupied region plus ``margin_cells`` is carved again, ``refinements``
    times, each time with smaller cells. Returns ``[xmin, xmax, ymin, ymax, zmin, zmax]``."""
    centres = np.array([c.center for c in cameras])
    lo, hi = centres.min(axis=0), centres.max(axis=0)
    side = (hi - lo).max()
    mid = 0.5 * (lo + hi)
    box = np.column_stack([mid - side / 2, mid + side / 2]).ravel()
    for _ in range(1 + refinements):
        coarse = octree_carve(masks, cameras, box, max_level=level, _check_bounds=False, _conservative_leaves=True)
        idx = np.argwhere(coarse.occupancy)
        i0 = idx.min(axis=0) - margin_cells
        i1 = idx.max(axis=0) + margin_cells
        lo = coarse.origin + (i0 - 0.5) * coarse.spacing
        hi = coarse.origin + (i1 + 0.5) * coarse.spacing
        box = np.column_stack([lo, hi]).ravel()
    return box.tolist()


def octree_carve(
    masks,
    cameras,
    bounds,
    *,
    max_level=8,
    tolerance=1,
    outside_image="auto",
    border_views=None,
    start_level=3,
    progress=None,
    dense=True,
    record_tree=False,
    resting_face=None,
    piece=None,
    gather=None,
    _check_bounds=True,
    _conservative_leaves=False,
):
    """Carve the visual hull of ``masks`` seen by ``cameras`` inside ``bounds``.

    Parameters
    ----------
    masks : sequence of V bool arrays (H_i, W_i), the silhouettes.
    cameras : sequence of V :class:`~thermocarve.camera.Camera` with matching sizes.
    bounds : ``[xmin, xmax, ymin, ymax, zmin, zmax]`` (world units) containing the part.
    max_level : octree depth; the grid has ``2**max_level`` voxels a side (1..12).
    tolerance : a cube is removed only when at least this many views say outside
        (``k``; 1 is the strict visual hull; larger values forgive imperfect masks).
    outside_image : what a view says about parts of a cube that project outside its
        image: ``carve`` (outside), ``keep`` (cannot see it, keeps it) or ``auto``
        (``keep`` for views whose silhouette touches the border, ``carve`` otherwise).
    border_views : optional V bools overriding "touches the border" for ``auto``.
    progress : callable ``progress(level_done, max_level)``.
    dense : also expand the kept cubes into the dense occupancy crop (``False``: only
        the sparse ``cubes``, for fine levels of large parts).
    record_tree : keep the status of every tested cube (``tree``: per level, in
        breadth-first order), from which :func:`~thermocarve.filters.octree_output.hyper_tree_grid`
        builds VTK's octree.
    resting_face : the face of the bounds the part rests on (``"ymin"``...: the table),
        which the hull is expected to reach: no warning there.
    piece, gather : ``(rank, ranks)``: carve only every ``ranks``-th cube of the first
        level, from the ``rank``-th; ``gather(cubes, stats)`` joins the ranks' results
        (:mod:`thermocarve.parallel`), after which every rank has the whole hull.

    Returns
    -------
    :class:`CarveResult`; ``stats`` holds per level the number of cubes ``tested``,
    ``outside``, ``inside`` and ``ambiguous``.

    Raises
    ------
    CarvingError
        no views, masks and cameras that do not match, all silhouettes empty, or
        nothing left after carving.
    """
    masks = [np.asarray(m, dtype=bool) for m in masks]
    cameras = list(cameras)
    if len(masks) == 0:
        msg = "carving needs at least one view; got none"
        raise CarvingError(msg)
    if len(masks) != len(cameras):
        msg = f"got {len(masks)} masks but {len(cameras)} cameras"
        raise CarvingError(msg)
    if not 1 <= int(max_level) <= MAX_LEVEL:
        msg = f"max_level must be within 1..{MAX_LEVEL}, got {max_level}"
        raise CarvingError(msg)
    max_level = int(max_level)
    if int(tolerance) != tolerance or not 1 <= tolerance <= len(masks):
        msg = f"tolerance must be an integer within 1..{len(masks)} (the number of views), got {tolerance}"
        raise CarvingError(msg)
    if outside_image not in OUTSIDE_IMAGE:
        msg = f"outside_image must be one of {OUTSIDE_IMAGE}, got {outside_image!r}"
        raise CarvingError(msg)
    for i, (m, c) in enumerate(zip(masks, cameras)):
        if m.ndim != 2:
            msg = f"mask {i} must be 2-D, got shape {m.shape}"
            raise CarvingError(msg)
        if c.width is not None and (m.shape[1], m.shape[0]) != (c.width, c.height):
            msg = f"mask {i} is {m.shape[1]}x{m.shape[0]} but its camera's image is {c.width}x{c.height}"
            raise CarvingError(msg)
    if all(not m.any() for m in masks):
        msg = "every silhouette is empty: nothing to carve (check the silhouette method and threshold)"
        raise CarvingError(msg)
    b = np.asarray(bounds, dtype=float).reshape(3, 2)
    if not np.all(np.isfinite(b)) or np.any(b[:, 1] <= b[:, 0]):
        msg = f"bounds must be finite [xmin, xmax, ymin, ymax, zmin, zmax] with min < max, got {np.ravel(bounds).tolist()}"
        raise CarvingError(msg)
    touch_border = [bool(m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any()) for m in masks]
    if border_views is None:
        border_views = touch_border
    keep = [outside_image == "keep" or (outside_image == "auto" and bv) for bv in border_views]
    args = list(zip(masks, cameras, keep))
    if sum(m.size for m in masks) > VIEWS_ON_THREADS:  # OpenCV's summed-area tables side by side
        views = ordered_map(lambda a: _View(*a), args)
    else:  # (a thread pool costs more than small tables)
        views = [_View(*a) for a in args]
    carver = _KernelViews.of(views) or _NumpyLevels(views)  # the compiled level kernel, or its numpy reference
    k_out = int(tolerance)

    cube_origin, side, _ = carve_grid(bounds, max_level)
    bmin, bmax = b[:, 0], b[:, 1]
    s0 = min(int(start_level), max_level)
    # the cubes of a level are held as their ambiguous parents and made chunk by chunk, so
    # that memory follows the hull's surface band, never the volume of the finest level
    # the first level's cubes in breadth-first (hyper tree) order: every level's cubes then
    # come out in the order of VTK's hyper tree grid descriptor
    first = np.zeros((1, 3), dtype=np.int32)
    for _ in range(s0):
        first = ((2 * first)[:, None, :] + CHILDREN[None]).reshape(-1, 3)
    if piece is not None:  # this rank's share of the first level's cubes
        first = first[int(piece[0]) :: int(piece[1])]
    parents = carver.parents(first)
    tree = [] if record_tree else None  # per level: status of every tested cube (0 out, 1 in, 2 split)
    expand = False
    full = []  # (level, ijk) of kept cubes
    stats = []
    for level in range(s0, max_level + 1):
        h = side / 2**level
        leaf = level == max_level
        row = {"level": level, "tested": 0, "outside": 0, "inside": 0, "ambiguous": 0}
        next_parts = []
        chunks = _level_chunks(len(parents[0]), max(1, CHUNK_CUBES // 8) if expand else CHUNK_CUBES)

        def one(chunk, parents=parents, expand=expand, leaf=leaf, h=h):
            return carver.level(parents, chunk[0], chunk[1], expand, leaf, cube_origin, h, k_out, bmin, bmax,
                                conservative=_conservative_leaves, want_status=tree is not None)

        for (c0, c1), (kept, ambiguous, status) in zip(chunks, ordered_imap(one, chunks)):
            if len(ambiguous[0]):
                next_parts.append(ambiguous)
            if tree is not None:
                tree.append((level, status))
            if len(kept):
                full.append((level, kept))
            tested = (8 if expand else 1) * (c1 - c0)
            row["tested"] += tested
            row["inside"] += len(kept)
            row["ambiguous"] += len(ambiguous[0])
            row["outside"] += tested - len(kept) - len(ambiguous[0])
        stats.append(row)
        if progress is not None:
            progress(level, max_level)
        if not leaf:
            if not next_parts:
                break
            parents = carver.join(next_parts)
            expand = True

    if gather is not None:  # the ranks' cubes joined: every rank goes on with the whole hull
        full, stats = gather(full, stats)
        tree = None
    if not full:
        msg = (
            "every voxel was carved away: the silhouettes have no common region inside the bounds "
            "(check the cameras' poses, the masks and the bounds)"
        )
        raise CarvingError(msg)

    n = 2**max_level
    spacing = side / n
    lo_idx, hi_idx = _index_range(full, max_level)
    off, end = _padded(lo_idx, hi_idx, n)  # (the index range serves the bounds check below too)
    occ = _dense_occupancy(full, max_level, off, end) if dense else None
    origin = cube_origin + (off + 0.5) * spacing
    result = CarveResult(occ, origin, spacing, max_level, off, n, stats, b.ravel().tolist(), cubes=full)
    if tree is not None:
        result.tree = {"start_level": s0, "levels": [(lv, np.concatenate([st for l2, st in tree if l2 == lv]))
                                                     for lv in sorted({lv for lv, _ in tree})]}
    elif record_tree:
        result.tree = tree_from_cubes(full, s0, max_level)
    if _check_bounds:
        idx_lo = np.ceil((bmin - cube_origin) / spacing - 0.5).astype(int)
        idx_hi = np.floor((bmax - cube_origin) / spacing - 0.5).astype(int)
        touching = _faces_touched(lo_idx, hi_idx, idx_lo, idx_hi)
        inside = [max(0, hi - lo + 1) for lo, hi in zip(idx_lo, idx_hi)]
        fill = float(result.n_voxels) / max(1, int(np.prod(inside)))
        cut = sum(touch_border)
        cause = ""
        if cut > len(masks) / 2:
            cause = (f"; the part touches the image border in {cut} of {len(masks)} views: the frames cut it off and the hull swells "
                     "beyond it (move the camera back, or use a wider lens)")
        if len(touching) == 6 and fill >= 0.9:
            msg = (f"the silhouettes carve nothing: the hull fills {100 * fill:.0f} % of the bounds"
                   + (cause or " (masks that are all part: a threshold below the background, or white masks?)"))
            raise CarvingError(msg)
        warn_at = [f for f in touching if f != resting_face]
        if warn_at:
            result.touches_bounds = True
            warnings.warn(
                f"the carved hull touches the bounds at {', '.join(warn_at)}"
                + (cause or ": the part may extend beyond them (enlarge the scan's bounds)"),
                CarvingWarning,
                stacklevel=2,
            )
    return result


def tree_from_cubes(cubes, start_level, max_level):
    """The breadth-first statuses (0 outside, 1 inside, 2 split) of the octree whose
    inside leaves are ``cubes``: a cube is split where a kept cube lies below it. (The
    carving's own tree may also split cubes that all end outside; this one holds the
    same occupancy.)"""
    by_level = {lv: c.astype(np.int64) for lv, c in cubes}
    first = np.zeros((1, 3), dtype=np.int64)
    for _ in range(start_level):
        first = ((2 * first)[:, None, :] + CHILDREN[None]).reshape(-1, 3)
    nodes, levels = first, []
    for level in range(start_level, max_level + 1):
        n = 2**level

        def key(ijk, n=n):
            return (ijk[:, 0] * n + ijk[:, 1]) * n + ijk[:, 2]

        k = key(nodes)
        inside = np.isin(k, key(by_level[level])) if level in by_level else np.zeros(len(nodes), dtype=bool)
        below = [by_level[lv] >> (lv - level) for lv in by_level if lv > level]
        split = np.isin(k, key(np.concatenate(below))) if below else np.zeros(len(nodes), dtype=bool)
        status = inside.astype(np.uint8)
        status[split] = 2
        levels.append((level, status))
        if not split.any():
            break
        nodes = ((2 * nodes[split])[:, None, :] + CHILDREN[None]).reshape(-1, 3)
    return {"start_level": start_level, "levels": levels}


class _NumpyLevels:
    """The levels of the carving in numpy (the compiled kernel's reference; distorted
    cameras). A level's parents are ``(ijk (n, 3) int32, pending (V, n) bool, outs (n,)
    int16)``."""

    def __init__(self, views):
        self.views = views

    def parents(self, first):
        return first, np.ones((len(self.views), len(first)), dtype=bool), np.zeros(len(first), dtype=np.int16)

    @staticmethod
    def join(parts):
        return tuple(np.concatenate(part, axis=-1 if i == 1 else 0) for i, part in enumerate(zip(*parts)))

    def level(self, parents, c0, c1, expand, leaf, cube_origin, h, k_out, bmin, bmax, *, conservative, want_status):
        """One chunk of a level: the cubes of the parents ``c0:c1`` (their children when
        ``expand``). Returns the kept cubes' ``ijk``, the ambiguous cubes as the next
        level's parents, and the cubes' statuses (0 gone, 1 kept, 2 ambiguous; ``None``
        unless ``want_status``)."""
        p_ijk, p_pending, p_outs = parents
        if expand:
            ijk = ((2 * p_ijk[c0:c1])[:, None, :] + CHILDREN[None]).reshape(-1, 3)
            pending = np.repeat(p_pending[:, c0:c1], 8, axis=1)
            outs = np.repeat(p_outs[c0:c1], 8)
        else:
            ijk, pending, outs = p_ijk[c0:c1], p_pending[:, c0:c1].copy(), p_outs[c0:c1].copy()
        centres = cube_origin + (ijk + 0.5) * h
        if leaf:
            inside = _classify_leaves(self.views, centres, h, pending, outs, k_out, bmin, bmax, conservative)
            ambiguous = np.zeros(len(ijk), dtype=bool)
        else:
            inside, ambiguous = _classify_cubes(self.views, centres, h, pending, outs, k_out, bmin, bmax)
        status = None
        if want_status:
            status = inside.astype(np.uint8)
            status[ambiguous] = 2
        sel = np.nonzero(ambiguous)[0]
        return ijk[inside], (ijk[sel], pending[:, sel], outs[sel]), status


def _classify_cubes(views, centres, h, pending, outs, k_out, bmin, bmax):
    """One chunk of a level above the finest: ``(inside, ambiguous)`` bools per cube;
    ``pending`` (views still to decide) and ``outs`` (views that said outside) are
    updated in place. Cubes with no voxel centre inside the bounds go; cubes only partly
    inside stay ambiguous."""
    tested = len(centres)
    alive = np.ones(tested, dtype=bool)
    partial = np.zeros(tested, dtype=bool)
    for a in range(3):
        lo_a = centres[:, a] - 0.5 * h
        hi_a = centres[:, a] + 0.5 * h
        alive &= (hi_a > bmin[a]) & (lo_a < bmax[a])
        partial |= (lo_a < bmin[a]) | (hi_a > bmax[a])
    for vi, view in enumerate(views):
        idx = np.nonzero(pending[vi] & alive)[0]
        if idx.size == 0:
            continue
        cls = view.classify_boxes(centres[idx], 0.5 * h)
        decided = idx[cls != 0]
        pending[vi, decided] = False
        out_idx = idx[cls == 1]
        outs[out_idx] += 1
        alive[out_idx[outs[out_idx] >= k_out]] = False
    ambiguous = alive & (pending.any(axis=0) | partial)
    return alive & ~ambiguous, ambiguous


def _classify_leaves(views, centres, h, pending, outs, k_out, bmin, bmax, conservative):
    """One chunk of the finest level: the kept voxels (bool per cube), decided by the
    voxel centre's pixel in every view still pending (``conservative``: only a whole
    cube outside a silhouette goes)."""
    alive = np.ones(len(centres), dtype=bool)
    for a in range(3):
        alive &= (centres[:, a] >= bmin[a]) & (centres[:, a] <= bmax[a])
    for vi, view in enumerate(views):
        idx = np.nonzero(pending[vi] & alive)[0]
        if idx.size == 0:
            continue
        o = (view.classify_boxes(centres[idx], 0.5 * h) == 1) if conservative else view.centre_outside(centres[idx])
        out_idx = idx[o]
        outs[out_idx] += 1
        alive[out_idx[outs[out_idx] >= k_out]] = False
    return alive


class _KernelViews:
    """The views as the compiled level kernel (``tc_carve_level``) takes them (their
    cameras, sizes, summed-area tables and masks), made once per carving; :meth:`of`
    gives ``None`` where the kernels are not built or a camera is distorted (the numpy
    path then). A level's parents are ``(ijk (n, 3) int32, pending (n, V) uint8, outs
    (n,) int16)``: a cube's pending views side by side."""

    @classmethod
    def of(cls, views):
        lib = library()
        return None if lib is None or any(v.distorted for v in views) else cls(lib, views)

    def __init__(self, lib, views):
        self.lib = lib
        self.views = views  # (keeps the tables the pointers point into)
        V = len(views)
        self.P = np.ascontiguousarray([v.P for v in views], dtype=np.float64)
        self.widths = np.array([v.W for v in views], dtype=np.int64)
        self.heights = np.array([v.H for v in views], dtype=np.int64)
        self.sats = (ctypes.POINTER(ctypes.c_int32) * V)(*[pointer(v.sat, ctypes.c_int32) for v in views])
        self.boxes = np.ascontiguousarray([v.box for v in views], dtype=np.int64)
        self.masks = (ctypes.POINTER(ctypes.c_uint8) * V)(*[pointer(v.mask.view(np.uint8), ctypes.c_uint8) for v in views])
        self.keep = np.array([v.keep_outside for v in views], dtype=np.uint8)

    def parents(self, first):
        return np.ascontiguousarray(first, dtype=np.int32), np.ones((len(first), len(self.views)), dtype=np.uint8), np.zeros(len(first), dtype=np.int16)

    @staticmethod
    def join(parts):
        return tuple(np.concatenate(part) for part in zip(*parts))

    def level(self, parents, c0, c1, expand, leaf, cube_origin, h, k_out, bmin, bmax, *, conservative, want_status):
        """:meth:`_NumpyLevels.level` by the compiled kernel."""
        p_ijk, p_pending, p_outs = (np.ascontiguousarray(x[c0:c1]) for x in parents)
        n, V = len(p_ijk), len(self.views)
        m = 8 * n if expand else n
        kept = np.empty((m, 3), dtype=np.int32)
        size = 0 if leaf else m
        amb_ijk, amb_pending, amb_outs = np.empty((size, 3), dtype=np.int32), np.empty((size, V), dtype=np.uint8), np.empty(size, dtype=np.int16)
        status = np.empty(m, dtype=np.uint8) if want_status else None
        counts = np.zeros(2, dtype=np.int64)
        f64, i32 = ctypes.c_double, ctypes.c_int32
        tested = self.lib.tc_carve_level(
            n, pointer(p_ijk, i32), pointer(p_pending, ctypes.c_uint8), pointer(p_outs, ctypes.c_int16), int(expand),
            pointer(np.ascontiguousarray(cube_origin, dtype=np.float64), f64), h, pointer(np.ascontiguousarray(bmin, dtype=np.float64), f64),
            pointer(np.ascontiguousarray(bmax, dtype=np.float64), f64), V, pointer(self.P, f64), pointer(self.widths, ctypes.c_int64),
            pointer(self.heights, ctypes.c_int64), self.sats, pointer(self.boxes, ctypes.c_int64), self.masks, pointer(self.keep, ctypes.c_uint8),
            int(leaf), int(conservative), int(k_out), pointer(kept, i32), pointer(amb_ijk, i32), pointer(amb_pending, ctypes.c_uint8),
            pointer(amb_outs, ctypes.c_int16), pointer(status, ctypes.c_uint8), pointer(counts, ctypes.c_int64))
        if tested < 0:
            raise MemoryError("the carving kernel could not allocate its view tables")
        n_kept, n_amb = int(counts[0]), int(counts[1])
        return kept[:n_kept].copy(), (amb_ijk[:n_amb].copy(), amb_pending[:n_amb].copy(), amb_outs[:n_amb].copy()), status


LEVEL_CUBES_ON_THREADS = 1024  # parents of a level from which its chunks are classified side by side


def _level_chunks(n, step):
    """A level's ``n`` parents as ranges ``(c0, c1)`` of at most ``step``, and, from
    :data:`LEVEL_CUBES_ON_THREADS` parents, at least one a thread (the chunks are
    independent: the same cubes and decisions however the level is cut)."""
    if n >= LEVEL_CUBES_ON_THREADS:
        step = min(step, -(-n // worker_count(n)))
    return [(c0, min(c0 + step, n)) for c0 in range(0, n, step)]


def _faces_touched(lo, hi, idx_lo, idx_hi):
    """The faces of the bounds (``xmin`` ...) whose first voxel layer inside (voxel index
    ``idx_lo`` or ``idx_hi`` of the finest grid) holds a kept voxel, from the kept voxels'
    index box ``lo .. hi - 1`` (:func:`_index_range`): every kept voxel's centre lies
    within the bounds, so that box reaches the layer."""
    touching = []
    for axis in range(3):
        if lo[axis] <= idx_lo[axis]:
            touching.append(f"{'xyz'[axis]}min")
        if hi[axis] - 1 >= idx_hi[axis]:
            touching.append(f"{'xyz'[axis]}max")
    return touching


def level_for_resolution(bounds, voxel_size):
    """The smallest level whose voxels are at most ``voxel_size``."""
    b = np.asarray(bounds, dtype=float).reshape(3, 2)
    side = (b[:, 1] - b[:, 0]).max()
    return max(1, math.ceil(math.log2(side / voxel_size)))
