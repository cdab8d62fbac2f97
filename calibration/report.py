"""The calibration report: each image with its detected corners (+) and reprojections
(o), and the scatter of reprojection errors (as the thesis' Fig. 3.7 / 3.8)."""
from __future__ import annotations

import cv2
import numpy as np

from .preprocess import preprocess


def write_calibration_report(result, images, path, *, max_images=12):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt



    K = np.array(result.K)
    dist = np.array(result.distortion)
    dets = result.detections[:max_images]
    by_name = dict(images)
    n = len(dets)
    cols = min(4, max(1, n))
    rows = int(np.ceil(n / cols)) + 1
    width = max(4 * cols, 9)
    fig = plt.figure(figsize=(width, 3.2 * (rows - 1) * width / (4 * cols) + 3.4))
    for k, ((name, det), info) in enumerate(zip(dets, result.per_image)):
        ax = fig.add_subplot(rows, cols, k + 1)
        ax.imshow(preprocess(by_name[name], clahe=False), cmap="gray")
        proj, _ = cv2.projectPoints(det.object_points, np.array(info["rvec"]), np.array(info["tvec"]), K, dist)
        proj = proj.reshape(-1, 2)
        ms = 6 if len(proj) <= 80 else 4
        ax.plot(det.image_points[:, 0], det.image_points[:, 1], "+", color="yellow", ms=ms, label="detected")
        ax.plot(proj[:, 0], proj[:, 1], "o", mfc="none", color="red", ms=ms - 1, mew=0.8, label="reprojected")
        ax.set_title(f"{__import__('os').path.basename(name)}: RMS {info['rms']:.3f} px", fontsize=8)
        ax.axis("off")
        if k == 0:
            ax.legend(fontsize=7, loc="lower right")
    ax = fig.add_subplot(rows, 1, rows)
    err = np.vstack(result.errors)
    ax.scatter(err[:, 0], err[:, 1], s=4, alpha=0.5)
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("dx (px)")
    ax.set_ylabel("dy (px)")
    ax.set_title(f"reprojection errors: RMS {result.rms:.3f} px, mean |dx| {result.mean_abs_dx:.3f}, mean |dy| {result.mean_abs_dy:.3f}\n"
                 f"{result.images_used} images ({len(result.images_rejected)} rejected), {result.corners_used} points", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
