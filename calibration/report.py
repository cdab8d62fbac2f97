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
    cols = 3 * min(4, max(1, n))  # the bottom row's three panels share the width
    rows = int(np.ceil(n / (cols // 3))) + 1
    per_row = cols // 3
    width = max(4 * per_row, 12)
    fig = plt.figure(figsize=(width, 3.2 * (rows - 1) * width / (4 * per_row) + 3.6))
    grid = fig.add_gridspec(rows, cols)
    for k, ((name, det), info) in enumerate(zip(dets, result.per_image)):
        ax = fig.add_subplot(grid[k // per_row, 3 * (k % per_row): 3 * (k % per_row) + 3])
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
    ax = fig.add_subplot(grid[rows - 1, : cols // 3])
    err = np.vstack(result.errors)
    ax.scatter(err[:, 0], err[:, 1], s=4, alpha=0.5)
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("dx (px)")
    ax.set_ylabel("dy (px)")
    ax.set_title(f"reprojection errors: RMS {result.rms:.3f} px\nmean |dx| {result.mean_abs_dx:.3f}, mean |dy| {result.mean_abs_dy:.3f}; "
                 f"{result.images_used} images ({len(result.images_rejected)} rejected), {result.corners_used} points", fontsize=8)
    # coverage: where in the frame corners were found (the quality gate's 6x6 cells)
    ax = fig.add_subplot(grid[rows - 1, cols // 3 : 2 * cols // 3])
    W, H = result.image_size
    cells = np.array((result.quality or {}).get("coverage_cells") or np.zeros((6, 6)))
    ax.imshow(cells, extent=(0, W, H, 0), cmap="Greens", vmin=0, vmax=2, alpha=0.6)
    for _, det in result.detections:
        ax.plot(det.image_points[:, 0], det.image_points[:, 1], ".", ms=1.5)
    ax.set_xlim(0, W)
    ax.set_ylim(H, 0)
    ax.set_aspect("equal")
    ax.set_title(f"coverage: {100 * cells.mean():.0f} % of the frame's cells", fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    # per-image errors
    ax = fig.add_subplot(grid[rows - 1, 2 * cols // 3 :])
    per = [info["rms"] for info in result.per_image]
    ax.bar(range(len(per)), per, color="tab:blue")
    ax.axhline(result.rms, color="k", lw=0.8, ls="--")
    ax.set_xlabel("image")
    ax.set_ylabel("RMS (px)")
    ax.set_title("per-image reprojection RMS", fontsize=8)
    quality = result.quality or {}
    if quality:
        failed = [c["name"] for c in quality.get("checks", []) if not c["passed"]]
        fig.suptitle("quality gates: all passed" if not failed else "quality gates FAILED: " + ", ".join(failed),
                     color="darkgreen" if not failed else "darkred", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
