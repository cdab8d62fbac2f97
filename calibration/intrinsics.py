"""Intrinsic calibration: Zhang's method (OpenCV) over the detections of many images, with
iterative rejection of bad images and single bad points; one image of a 3-D box is
enough (its intrinsics start from a direct linear transform)."""
from __future__ import annotations

from dataclasses import dataclass, field, fields

import cv2
import numpy as np

from ..camera import CAMERA_FORMAT, FILE_VERSION, decompose_projection
from ..errors import CalibrationError
from ..threads import ordered_imap
from .detect import detect_target
from .projective import dlt
from .quality import LM_CRITERIA, assess_calibration
from .subpixel import circle_centroid_bias
from .target import Detection

__all__ = ["calibrate", "CalibrationResult"]


@dataclass
class CalibrationResult:
    """What :func:`calibrate` found: the intrinsics with their 1-sigma uncertainties, the
    reprojection errors, which images and points were used or rejected (and why), and the
    detections themselves (for the report). :meth:`to_json` is the ``camera.json``
    content (format ``thermocarve.camera``, version 1)."""

    K: list  # 3x3, px
    distortion: list  # k1 k2 p1 p2 k3
    rms: float  # px, over every point used
    K_std: list  # fx, fy, cx, cy (1 sigma), px
    distortion_std: list
    opencv_rms: float
    mean_abs_dx: float
    mean_abs_dy: float
    image_size: list  # [width, height]
    images_used: int
    images_rejected: list  # {"image", "reason"}
    corners_used: int
    corners_rejected: int
    per_image: list  # {"image", "rms", "n_points", "rvec", "tvec"}
    target: dict
    circle_centre_correction_passes: int = 0
    detections: list = field(default_factory=list, repr=False)  # (image name, Detection)
    errors: list = field(default_factory=list, repr=False)  # per image: (N, 2) reprojection residuals, px
    quality: dict = field(default_factory=dict)  # the gates (:mod:`.quality`): passed, checks

    def to_json(self):
        """The ``camera.json`` content: everything but the detections and residuals."""
        data = {"format": CAMERA_FORMAT, "version": FILE_VERSION}
        data.update({f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("detections", "errors")})
        return data


def _intrinsics_guess(obj, img):
    """K from the direct linear transform of each image of a 3-D target (the median)."""

    Ks = []
    for o, p in zip(obj, img):
        K, _, _ = decompose_projection(dlt(o.reshape(-1, 3), p.reshape(-1, 2)))
        Ks.append(K)
    K = np.median(np.array(Ks), axis=0)
    K[0, 1] = 0.0
    K[1, 0] = K[2, 0] = K[2, 1] = 0.0
    K[2, 2] = 1.0
    return K


def _per_image_errors(obj, img, rvecs, tvecs, K, dist):
    out = []
    for o, p, r, t in zip(obj, img, rvecs, tvecs):
        proj, _ = cv2.projectPoints(o, r, t, K, dist)
        out.append(proj.reshape(-1, 2) - p.reshape(-1, 2))
    return out


def calibrate(images, spec, *, names=None, min_images=None, reject_factor=3.0, reject_min_px=0.5, fix_k3=True, flags=0, progress=None,
              detector=None, reject_corners=True, corner_sigmas=3.0, corner_min_px=0.3):
    """Zhang calibration from target images.

    Parameters
    ----------
    images : sequence of 2-D arrays (all the same size).
    spec : :class:`TargetSpec`.
    min_images : default 3 for a planar target, 1 for a box (its points are not coplanar:
        the intrinsics start from a direct linear transform of each image).
    reject_factor, reject_min_px : an image whose RMS exceeds both ``reject_factor`` x the
        median image RMS and ``reject_min_px`` is dropped, and the calibration repeated.
    fix_k3 : keep k3 at 0 (the sixth-order term is rarely identifiable for an infrared
        lens and trades off against k2).
    detector : ``detector(image) -> Detection or None``; default :func:`detect_target`
        with ``spec`` (e.g. :func:`~thermocarve.calibration.coded.detect_coded`). The images
        are detected side by side on :func:`~thermocarve.threads.worker_count` threads
        (``THERMOCARVE_THREADS=1``: one at a time), so a detector is called from several
        threads at once; the results and ``progress`` come in the images' order.
    reject_corners : drop single corners whose residual exceeds ``corner_sigmas`` robust
        standard deviations (1.4826 x the median residual, at least ``corner_min_px``),
        then calibrate again; the count is reported.

    Returns
    -------
    :class:`CalibrationResult`: ``K``, ``distortion`` (5), ``rms``, ``mean_abs_dx``,
    ``mean_abs_dy``, ``image_size``, ``images_used``, ``images_rejected`` (name and
    reason), ``per_image`` (name, rms, n_points, rvec, tvec) and the detections.

    Raises
    ------
    CalibrationError
        too few images, images of different sizes, no target found anywhere.
    """

    images = list(images)
    names = list(names) if names is not None else [f"image-{i}" for i in range(len(images))]
    if min_images is None:
        min_images = 1 if spec.is_box else 3
    if len(images) < min_images:
        what = "of a planar target" if not spec.is_box else "of the box"
        msg = f"calibration needs at least {min_images} images {what}, got {len(images)}"
        raise CalibrationError(msg)
    sizes = {np.asarray(im).shape[:2] for im in images}
    if len(sizes) != 1:
        msg = f"the images differ in size: {sorted(sizes)}"
        raise CalibrationError(msg)
    H, W = sizes.pop()
    rejected = []
    found = []
    detect = detector if detector is not None else (lambda im: detect_target(im, spec, partial=True))
    # each image is detected on its own (OpenCV's detectors run without Python's lock):
    # side by side, handed on in order
    for i, (name, det) in enumerate(zip(names, ordered_imap(detect, images))):
        if det is None:
            rejected.append({"image": name, "reason": "target not found"})
        else:
            found.append((name, det))
        if progress is not None:
            progress(i + 1, len(images))
    if len(found) < min_images:
        if not found:
            msg = f"the {spec.kind} {spec.cols}x{spec.rows} was not found in any of the {len(images)} images"
        else:
            msg = f"the target was found in only {len(found)} images; at least {min_images} are needed"
        raise CalibrationError(msg)
    corners_dropped = 0
    while True:
        obj = [d.object_points.astype(np.float32) for _, d in found]
        img = [d.image_points.astype(np.float32) for _, d in found]
        use = flags | (cv2.CALIB_FIX_K3 if fix_k3 else 0)
        K0 = None
        if spec.is_box:
            # non-coplanar points: OpenCV needs a first guess of K, the DLT's of each image
            K0 = _intrinsics_guess(obj, img)
            use |= cv2.CALIB_USE_INTRINSIC_GUESS
        rms, K, dist, rvecs, tvecs, std_intr, _, _ = cv2.calibrateCameraExtended(obj, img, (W, H), K0, None, flags=use, criteria=LM_CRITERIA)
        errors = _per_image_errors(obj, img, rvecs, tvecs, K, dist)
        per_rms = np.array([np.sqrt(np.mean(np.sum(e**2, axis=1))) for e in errors])
        worst = int(np.argmax(per_rms))
        median = float(np.median(per_rms))
        if len(found) > min_images and per_rms[worst] > max(reject_factor * median, reject_min_px):
            rejected.append({"image": found[worst][0], "reason": f"reprojection RMS {per_rms[worst]:.3f} px (median {median:.3f})"})
            found.pop(worst)
            continue
        if reject_corners:
            norms = [np.linalg.norm(e, axis=1) for e in errors]
            limit = max(corner_sigmas * 1.4826 * float(np.median(np.concatenate(norms))), corner_min_px)
            bad = sum(int((nrm > limit).sum()) for nrm in norms)
            if bad:
                corners_dropped += bad
                found = [(name, Detection(d.image_points[nrm <= limit], d.object_points[nrm <= limit], d.inverted, d.extra))
                         for (name, d), nrm in zip(found, norms)]
                found = [(name, d) for name, d in found if len(d.image_points) >= 6]
                continue
        break
    bias_passes = 0
    if spec.kind in ("circles", "acircles") and spec.dot_diameter:
        # a circle's image is not centred on the image of its centre (perspective and
        # distortion): the dots' centroids are corrected by the centroid the current
        # calibration predicts for each projected circle, and the calibration repeated
        measured = [d.image_points.astype(np.float64) for _, d in found]
        for _ in range(4):
            img = [(m - circle_centroid_bias(o, rv, tv, K, dist, 0.5 * spec.dot_diameter)).astype(np.float32)
                   for m, o, rv, tv in zip(measured, obj, rvecs, tvecs)]
            rms, K, dist, rvecs, tvecs, std_intr, _, _ = cv2.calibrateCameraExtended(obj, img, (W, H), K, dist, flags=use | cv2.CALIB_USE_INTRINSIC_GUESS,
                                                                                  criteria=LM_CRITERIA)
            bias_passes += 1
        errors = _per_image_errors(obj, img, rvecs, tvecs, K, dist)
        per_rms = np.array([np.sqrt(np.mean(np.sum(e**2, axis=1))) for e in errors])
    all_err = np.vstack(errors)
    result = CalibrationResult(
        K=K.tolist(),
        distortion=np.ravel(dist)[:5].tolist() + [0.0] * max(0, 5 - np.ravel(dist).size),
        rms=float(np.sqrt(np.mean(np.sum(all_err**2, axis=1)))),
        K_std=[float(x) for x in np.ravel(std_intr)[:4]],  # fx, fy, cx, cy (1 sigma)
        distortion_std=[float(x) for x in np.ravel(std_intr)[4:9]],
        opencv_rms=float(rms),
        mean_abs_dx=float(np.mean(np.abs(all_err[:, 0]))),
        mean_abs_dy=float(np.mean(np.abs(all_err[:, 1]))),
        image_size=[int(W), int(H)],
        images_used=len(found),
        images_rejected=rejected,
        corners_used=int(sum(len(d.image_points) for _, d in found)),
        corners_rejected=corners_dropped,
        per_image=[
            {"image": name, "rms": float(r), "n_points": int(len(d.image_points)), "rvec": np.ravel(rv).tolist(), "tvec": np.ravel(tv).tolist()}
            for (name, d), r, rv, tv in zip(found, per_rms, rvecs, tvecs)
        ],
        target={"kind": spec.kind, "cols": spec.cols, "rows": spec.rows, "size_mm": spec.size, "faces": spec.faces if spec.is_box else None,
                "dot_diameter_mm": spec.dot_diameter},
        circle_centre_correction_passes=bias_passes,
        detections=list(found),
        errors=errors,
    )
    result.quality = assess_calibration(result, spec, flags=use)
    return result
