"""Quality gates of an intrinsic calibration: a camera that is wrong must not pass
silently. Each gate compares one measure with a limit and says, when it fails, why and
what to capture next; ``thermocarve calibrate`` refuses a calibration that fails one
unless ``--accept-poor``, which records the failures in ``camera.json``."""
from __future__ import annotations

import cv2
import numpy as np

from ..threads import ordered_map

__all__ = ["LIMITS", "LM_CRITERIA", "assess_calibration"]

# OpenCV's Levenberg-Marquardt of a calibration: its 30 steps at most, stopped once a step
# moves the parameters by less than 1e-9 of their norm (OpenCV's own default, DBL_EPSILON,
# takes the steps after that too, which move nothing that matters: on the MRT board's 60
# images the same K to the bit, in 1.1 s instead of 2.7 s)
LM_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 1e-9)

LIMITS = {
    "min_images": 5,  # planar target
    "min_corners": 60,
    "min_coverage": 0.35,  # share of a 6 x 6 grid of the frame's cells holding a corner
    "fov_deg": (2.0, 120.0),  # horizontal field of view of a plausible (non-fisheye) lens
    "max_aspect": 0.03,  # |fx / fy - 1|: square pixels
    "max_principal_offset": 0.2,  # |cx - W/2| / W and |cy - H/2| / H
    "max_focal_std": 0.01,  # the focal length's 1-sigma uncertainty / the focal length
    "max_rms_px": 1.0,
    "max_leave_out_change": 0.015,  # the focal length's largest change when a group of images is left out
}


def _coverage(result, cells=6):
    W, H = result.image_size
    hit = np.zeros((cells, cells), bool)
    for _, det in result.detections:
        p = np.asarray(det.image_points, float)
        i = np.clip((p[:, 1] / H * cells).astype(int), 0, cells - 1)
        j = np.clip((p[:, 0] / W * cells).astype(int), 0, cells - 1)
        hit[i, j] = True
    return float(hit.mean()), hit


def _leave_out(result, flags, folds=8):
    """The focal length's largest relative change when each of up to ``folds`` groups of
    images is left out (a recalibration each, from the result's own detections)."""
    dets = [d for _, d in result.detections]
    n = len(dets)
    if n < 4:
        return None
    W, H = result.image_size
    K0 = np.array(result.K, float)
    d0 = np.array(result.distortion, float)
    groups = np.array_split(np.arange(n), min(folds, n))

    def change(g):
        keep = [d for k, d in enumerate(dets) if k not in set(g.tolist())]
        obj = [d.object_points.astype(np.float32) for d in keep]
        img = [d.image_points.astype(np.float32) for d in keep]
        try:
            _, K, _, _, _ = cv2.calibrateCamera(obj, img, (W, H), K0.copy(), d0.copy(), flags=flags | cv2.CALIB_USE_INTRINSIC_GUESS, criteria=LM_CRITERIA)
        except cv2.error:
            return float("inf")
        return max(abs(K[0, 0] / K0[0, 0] - 1.0), abs(K[1, 1] / K0[1, 1] - 1.0))

    # the recalibrations are independent, and OpenCV's runs without Python's lock: side by side
    return float(max(ordered_map(change, groups), default=0.0))


def assess_calibration(result, spec, *, flags=cv2.CALIB_FIX_K3, limits=None):
    """The gates of a :class:`~.intrinsics.CalibrationResult`: ``{"passed", "checks":
    [{"name", "passed", "value", "limit", "message"}], "coverage_cells"}``; a failed
    check's message says what is wrong and what to capture next."""
    L = dict(LIMITS, **(limits or {}))
    W, H = result.image_size
    K = np.array(result.K, float)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    checks = []

    def check(name, ok, value, limit, message):
        checks.append({"name": name, "passed": bool(ok), "value": value, "limit": limit, "message": None if ok else message})

    planar = not spec.is_box
    if planar:
        check("images", result.images_used >= L["min_images"], result.images_used, L["min_images"],
              f"the target was used in only {result.images_used} images: capture at least {L['min_images']}, the board tilted "
              f"differently in each (up to 40-50°) and over the whole frame")
    check("corners", result.corners_used >= L["min_corners"], result.corners_used, L["min_corners"],
          f"only {result.corners_used} corners were used: capture more images of the whole board")
    coverage, hit = _coverage(result)
    if planar:
        check("coverage", coverage >= L["min_coverage"], round(coverage, 3), L["min_coverage"],
              f"the corners cover {100 * coverage:.0f} % of the frame (cells of a 6x6 grid): hold the board near the "
              f"corners and edges of the image too, where the lens distortion shows")
    fov = float(np.degrees(2 * np.arctan(W / (2 * fx)))) if fx > 0 else float("nan")
    lo, hi = L["fov_deg"]
    check("focal_length", lo <= fov <= hi, round(fov, 2), [lo, hi],
          f"the focal length fx = {fx:.1f} px gives a {fov:.1f}° horizontal field of view for a {W} px wide image, "
          f"outside a plausible {lo:g}-{hi:g}°: the detections are probably wrong or too few and too alike")
    aspect = abs(fx / fy - 1.0) if fy > 0 else float("inf")
    check("aspect", aspect <= L["max_aspect"], round(aspect, 4), L["max_aspect"],
          f"fx = {fx:.1f} and fy = {fy:.1f} px differ by {100 * aspect:.1f} %, where a camera's pixels are square: "
          f"the images do not constrain the focal length (tilt the board more)")
    off = max(abs(cx - 0.5 * W) / W, abs(cy - 0.5 * H) / H)
    check("principal_point", off <= L["max_principal_offset"], round(off, 4), L["max_principal_offset"],
          f"the principal point ({cx:.1f}, {cy:.1f}) lies {100 * off:.0f} % of the image from its centre: capture the "
          f"board at the image's edges and tilted about both axes")
    f_std = max(result.K_std[0] / fx, result.K_std[1] / fy) if fx > 0 and fy > 0 else float("inf")
    check("uncertainty", f_std <= L["max_focal_std"], round(f_std, 5), L["max_focal_std"],
          f"the focal length is uncertain by {100 * f_std:.1f} % (1 sigma): capture more images, the board tilted more")
    check("rms", result.rms <= L["max_rms_px"], round(result.rms, 4), L["max_rms_px"],
          f"the reprojection RMS is {result.rms:.2f} px, where a good calibration is a few tenths: some corners are wrong "
          f"(a hand, the board's edge) or the board is not flat")
    if planar:
        change = _leave_out(result, flags)
        if change is not None:
            check("stability", change <= L["max_leave_out_change"], round(change, 5), L["max_leave_out_change"],
                  f"leaving a few images out changes the focal length by {100 * change:.1f} %: the result rests on too few "
                  f"views; capture more, from more directions")
    return {"passed": all(c["passed"] for c in checks), "checks": checks, "coverage_cells": hit.astype(int).tolist()}
