"""Silhouette extraction (core, no VTK): the object's outline in each view.

Thermal frames: the freshly formed part is warmer than the room, so the object is
found by Otsu's threshold on temperature, by a fixed margin above ambient, or by
subtracting a background frame. Visual images: distance from a background colour or
a threshold on a channel expression (``"gray > 0.19"``). Or the scan's ready-made
mask. Then morphological clean-up, hole filling and, optionally, only the largest
component.
"""
from __future__ import annotations

import ast
import warnings
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ..errors import InputError
from ..images import box_slices, pixel_box

__all__ = ["SilhouetteStats", "SilhouetteWarning", "extract_silhouette", "silhouette_stats", "morphology", "fill_holes_4", "evaluate_expression", "METHODS"]

METHODS = ("auto", "otsu", "threshold", "background", "color", "expression", "mask")
# what a pipeline stage can use: "background" needs a background frame, which only a
# direct call of extract_silhouette can give
PIPELINE_METHODS = tuple(m for m in METHODS if m != "background")


class SilhouetteWarning(UserWarning):
    """An empty or full silhouette, or one that touches the image border."""


@dataclass
class SilhouetteStats:
    area: int
    fraction: float
    touches_border: bool
    empty: bool
    full: bool
    bbox: tuple  # (u_min, v_min, u_max, v_max) or (-1, -1, -1, -1)

    def to_dict(self):
        return asdict(self)


def _otsu(values):
    """Otsu's threshold of a float array (histogram of 1024 bins)."""
    values = values[np.isfinite(values)]
    lo, hi = float(values.min()), float(values.max())
    if hi - lo < 1e-9:
        return hi
    hist, edges = np.histogram(values, bins=1024, range=(lo, hi))
    centres = 0.5 * (edges[:-1] + edges[1:])
    w0 = np.cumsum(hist)
    w1 = w0[-1] - w0
    m0 = np.cumsum(hist * centres)
    mt = m0[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        mu0 = m0 / w0
        mu1 = (mt - m0) / w1
        between = w0 * w1 * (mu0 - mu1) ** 2
    between[~np.isfinite(between)] = -1
    return float(edges[np.argmax(between) + 1])


_ALLOWED = (
    ast.Expression, ast.BinOp, ast.UnaryOp, ast.Compare, ast.BoolOp, ast.Name, ast.Load, ast.Constant,
    ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.USub, ast.Gt, ast.GtE, ast.Lt, ast.LtE,
    ast.BitAnd, ast.BitOr, ast.Invert, ast.And, ast.Or, ast.Not,
)


def evaluate_expression(expression, rgb):
    """Evaluate a channel expression on an RGB image (H, W, 3) uint8 or float.

    Names: ``r``, ``g``, ``b`` (0..1), ``gray`` (ITU-R 601 luma, 0..1), ``t`` (same as
    gray). Operators: arithmetic, comparisons, ``&``, ``|``, ``~``. Returns bool (H, W).
    """
    try:
        tree = ast.parse(str(expression), mode="eval")
    except SyntaxError as exc:
        msg = f"expression {expression!r} does not parse: {exc.msg}"
        raise InputError(msg) from exc
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED):
            msg = f"expression {expression!r}: {type(node).__name__} is not allowed"
            raise InputError(msg)
        if isinstance(node, ast.Name) and node.id not in ("r", "g", "b", "gray", "t"):
            msg = f"expression {expression!r}: unknown name {node.id!r} (use r, g, b, gray)"
            raise InputError(msg)
    rgb = np.asarray(rgb)
    scale = 255.0 if rgb.dtype == np.uint8 else 1.0
    f = rgb.astype(np.float64) / scale
    gray = 0.299 * f[..., 0] + 0.587 * f[..., 1] + 0.114 * f[..., 2]
    env = {"r": f[..., 0], "g": f[..., 1], "b": f[..., 2], "gray": gray, "t": gray}

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.Name):
            return env[node.id]
        if isinstance(node, ast.UnaryOp):
            v = ev(node.operand)
            return -v if isinstance(node.op, ast.USub) else ~np.asarray(v, dtype=bool)
        if isinstance(node, ast.BinOp):
            a, b = ev(node.left), ev(node.right)
            ops = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.divide, ast.Pow: np.power,
                   ast.BitAnd: np.logical_and, ast.BitOr: np.logical_or}
            return ops[type(node.op)](a, b)
        if isinstance(node, ast.BoolOp):
            vals = [np.asarray(ev(v), dtype=bool) for v in node.values]
            fn = np.logical_and if isinstance(node.op, ast.And) else np.logical_or
            out = vals[0]
            for v in vals[1:]:
                out = fn(out, v)
            return out
        if isinstance(node, ast.Compare):
            left = ev(node.left)
            out = None
            for op, comp in zip(node.ops, node.comparators):
                right = ev(comp)
                fn = {ast.Gt: np.greater, ast.GtE: np.greater_equal, ast.Lt: np.less, ast.LtE: np.less_equal}[type(op)]
                res = fn(left, right)
                out = res if out is None else out & res
                left = right
            return out
        msg = f"expression {expression!r}: unsupported"
        raise InputError(msg)

    with np.errstate(divide="ignore", invalid="ignore"):
        result = np.asarray(ev(tree), dtype=bool)
    if result.shape != gray.shape:
        msg = f"expression {expression!r} must give one value per pixel"
        raise InputError(msg)
    return result


def _largest_component(mask):
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 2:
        return mask
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == best


def silhouette_stats(mask):
    mask = np.asarray(mask, dtype=bool)
    area, box = pixel_box(mask)
    touches = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    bbox = box if box is not None else (-1, -1, -1, -1)
    return SilhouetteStats(area, area / mask.size, touches, area == 0, area == mask.size, bbox)


def fill_holes_4(mask):
    """``scipy.ndimage.binary_fill_holes`` with its default (4-connected) structure: the
    background that cannot reach the image's border through 4-connected background
    pixels joins the mask; by one OpenCV flood fill from a frame of background around
    the mask's bounding box grown by a pixel (every background pixel outside that box
    reaches the border, and every path to it from inside crosses the box's ring)."""
    mask = np.asarray(mask, dtype=bool)
    _, box = pixel_box(mask)
    if box is None:
        return mask.copy()
    rows, cols = box_slices(box, 1, mask.shape)
    crop = mask[rows, cols]
    work = np.zeros((crop.shape[0] + 2, crop.shape[1] + 2), dtype=np.uint8)
    work[1:-1, 1:-1] = crop
    cv2.floodFill(work, None, (0, 0), 2, flags=4)
    out = np.zeros(mask.shape, dtype=bool)
    out[rows, cols] = work[1:-1, 1:-1] != 2
    return out


def morphology(mask, *, opening=0, closing=0, dilate=0, erode=0, crop=True):
    """A boolean mask opened, closed, dilated and eroded (OpenCV, elliptic elements of
    these radii in px, 0 for none; the closing and the erosion replicate the border).
    ``crop``: worked out on the mask's bounding box grown by every radius the chain
    reaches through (and two pixels more) only: outside it the result is background, and
    within it the same pixels as on the whole image."""
    radii = [int(r) if r and r > 0 else 0 for r in (opening, closing, dilate, erode)]
    mask = np.asarray(mask, dtype=bool)
    if not any(radii):
        return mask.copy()
    if crop:
        _, box = pixel_box(mask)
        out = np.zeros(mask.shape, dtype=bool)
        if box is not None:
            rows, cols = box_slices(box, 2 * radii[0] + 2 * radii[1] + radii[2] + radii[3] + 2, mask.shape)
            out[rows, cols] = morphology(mask[rows, cols], opening=opening, closing=closing, dilate=dilate, erode=erode, crop=False)
        return out
    opening, closing, dilate, erode = radii
    m = mask.astype(np.uint8)

    def element(r):
        return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))

    if opening:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, element(opening))
    if closing:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, element(closing), borderType=cv2.BORDER_REPLICATE)
    if dilate:
        m = cv2.dilate(m, element(dilate))
    if erode:
        m = cv2.erode(m, element(erode), borderType=cv2.BORDER_REPLICATE)
    return m.astype(bool)


def extract_silhouette(
    frame,
    *,
    method="auto",
    modality="thermal",
    ambient=None,
    threshold=None,
    margin=1.0,
    background=None,
    background_color=(0, 0, 0),
    expression=None,
    mask=None,
    opening=1,
    closing=2,
    dilate=0,
    erode=0,
    fill_holes=True,
    keep_largest=False,
    view_id="",
):
    """The silhouette of one view.

    Parameters
    ----------
    frame : (H, W) float °C (thermal) or (H, W, 3) RGB (visual).
    method : ``auto`` (the scan's mask when given; else for thermal frames ``threshold``
        above ``ambient`` when it is known, ``otsu`` when not; ``color`` for visual ones), ``otsu``, ``threshold`` (object where
        ``T > threshold``, or ``T > ambient + margin`` when ``threshold`` is None),
        ``background`` (``|T - background| > margin``, or colour distance for RGB),
        ``color`` (RGB distance from ``background_color`` > ``margin``, 0..255 units; the
        default margin then is 40), ``expression`` (``expression`` on r, g, b, gray),
        ``mask`` (use ``mask``).
    opening, closing : radii (px) of the morphological opening (removes specks) and
        closing (bridges gaps), 0 for none.
    dilate, erode : then a dilation and an erosion by these radii (px), e.g. the
        Middlebury recipe "dilate 10, erode 7" for a conservative silhouette.
    fill_holes : fill holes enclosed by the silhouette.
    keep_largest : keep only the largest connected component.

    Returns
    -------
    mask : (H, W) bool; stats : :class:`SilhouetteStats`.
    Warns :class:`SilhouetteWarning` for an empty or a full silhouette.
    """

    if method not in METHODS:
        msg = f"method must be one of {METHODS}, got {method!r}"
        raise InputError(msg)
    frame = np.asarray(frame)
    if method == "auto":
        if mask is not None:
            method = "mask"
        elif modality == "thermal":
            # a part with a wide temperature range defeats Otsu's two-class split;
            # a margin above the known ambient does not
            method = "threshold" if ambient is not None else "otsu"
        else:
            method = "color"
    if method == "mask":
        if mask is None:
            msg = f"view {view_id}: method 'mask' needs a ready-made mask"
            raise InputError(msg)
        out = np.asarray(mask, dtype=bool).copy()
        if out.shape != frame.shape[:2]:
            msg = f"view {view_id}: mask is {out.shape[1]}x{out.shape[0]} but the frame is {frame.shape[1]}x{frame.shape[0]}"
            raise InputError(msg)
    elif method in ("otsu", "threshold") or (method == "background" and frame.ndim == 2):
        if frame.ndim != 2:
            msg = f"view {view_id}: method {method!r} needs a thermal (H, W) frame"
            raise InputError(msg)
        values = frame.astype(np.float64)
        if method == "otsu":
            out = values > _otsu(values)
        elif method == "threshold":
            if threshold is None:
                if ambient is None:
                    msg = "method 'threshold' needs threshold or ambient"
                    raise InputError(msg)
                threshold = ambient + margin
            out = values > threshold
        else:
            if background is None:
                msg = "method 'background' needs a background frame"
                raise InputError(msg)
            background = np.asarray(background, dtype=np.float64)
            if background.shape != values.shape:
                msg = f"view {view_id}: background frame shape {background.shape} differs from the frame's {values.shape}"
                raise InputError(msg)
            out = np.abs(values - background) > margin
    elif method in ("color", "background"):
        if frame.ndim != 3:
            msg = f"view {view_id}: method {method!r} needs an RGB frame"
            raise InputError(msg)
        ref = np.asarray(background if method == "background" else background_color, dtype=np.float64)
        dist = np.linalg.norm(frame.astype(np.float64) - ref, axis=-1)
        out = dist > (margin if margin is not None and margin > 1.0 else 40.0)
    else:  # expression
        if expression is None:
            msg = "method 'expression' needs an expression, e.g. 'gray > 0.19'"
            raise InputError(msg)
        rgb = frame if frame.ndim == 3 else np.repeat(frame[..., None], 3, axis=2)
        out = evaluate_expression(expression, rgb)

    out = morphology(out, opening=opening, closing=closing, dilate=dilate, erode=erode)
    if fill_holes:
        out = fill_holes_4(out)
    if keep_largest:
        out = _largest_component(out)
    stats = silhouette_stats(out)
    label = f"view {view_id}: " if view_id != "" else ""
    if stats.empty:
        warnings.warn(f"{label}the silhouette is empty (no object found)", SilhouetteWarning, stacklevel=2)
    elif stats.full:
        warnings.warn(f"{label}the silhouette fills the whole image (no background found)", SilhouetteWarning, stacklevel=2)
    return out, stats
