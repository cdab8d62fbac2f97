"""Regenerate docs/figures/*.png: `python docs/make_figures.py` (needs matplotlib)."""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from thermocarve.camera import Ring, TurntableRig, look_at

HERE = Path(__file__).parent


def camera_figure():
    K = np.array([[400.0, 0, 159.5], [0, 400.0, 119.5], [0, 0, 1]])
    R0, t0 = look_at([0, 30, -340], [0, 30, 0])
    R1, t1 = look_at([0, 270, -240], [0, 30, 0])
    rig = TurntableRig(K=K, rings=[Ring("horizontal", R0, t0, 18, 20.0), Ring("inclined", R1, t1, 12, 30.0)])
    fig = plt.figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for ring_index, i, cam in rig.cameras():
        c, z = cam.center, cam.viewing_direction
        colour = "tab:red" if ring_index == 0 else "tab:blue"
        ax.scatter(*c[[0, 2, 1]], color=colour, s=8)
        ax.quiver(*c[[0, 2, 1]], *(40 * z)[[0, 2, 1]], color=colour, linewidth=0.6)
        if i == 0:
            x, y = cam.R[0], cam.R[1]
            ax.quiver(*c[[0, 2, 1]], *(60 * x)[[0, 2, 1]], color="k")
            ax.quiver(*c[[0, 2, 1]], *(60 * y)[[0, 2, 1]], color="gray")
            ax.text(*(c + 65 * x)[[0, 2, 1]], "x_cam")
            ax.text(*(c + 65 * y)[[0, 2, 1]], "y_cam")
    ax.plot([0, 0], [0, 0], [-20, 200], "k--")
    ax.text(0, 0, 205, "turntable axis (world Y)")
    ax.set_xlabel("X")
    ax.set_ylabel("Z")
    ax.set_zlabel("Y (up)")
    ax.set_title("rings of views: view i has R_i = R Q_i, t_i = t + R(c - Q_i c)")
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.set_xlim(-1, 8)
    ax2.set_ylim(6, -1)
    for u in range(8):
        for v in range(6):
            ax2.add_patch(plt.Rectangle((u - 0.5, v - 0.5), 1, 1, fill=False, color="0.7"))
    ax2.plot(0, 0, "ro")
    ax2.annotate("pixel (0, 0) = centre of the top-left pixel", (0, 0), (1.5, 2.5), arrowprops={"arrowstyle": "->"})
    ax2.annotate("", (3, -0.8), (0, -0.8), arrowprops={"arrowstyle": "->"})
    ax2.text(3.2, -0.7, "u (column)")
    ax2.annotate("", (-0.8, 3), (-0.8, 0), arrowprops={"arrowstyle": "->"})
    ax2.text(-0.95, 3.6, "v (row)", rotation=90)
    ax2.set_aspect("equal")
    ax2.set_title("image coordinates")
    ax2.axis("off")
    fig.tight_layout()
    fig.savefig(HERE / "figures" / "camera.png", dpi=90)


def targets_figure():
    """The heated net, a cooled net, a net partly out of view and a box of nets, rendered
    from known cameras, with the crossings the detector finds."""
    from thermocarve.calibration import detect_target, parse_target, preprocess
    from thermocarve.camera import Camera
    from thermocarve.simulation.target_renderer import render_target

    dist = np.array([-0.18, 0.09, 0.0008, -0.0005, 0.0])
    cam = Camera(K=np.array([[520.0, 0, 161.3], [0, 518.0, 118.2], [0, 0, 1]]), distortion=dist, width=320, height=240)
    box_cam = Camera(K=np.array([[700.0, 0, 318.4], [0, 698.0, 242.1], [0, 0, 1]]), distortion=dist, width=640, height=480)
    net = parse_target("net:9x7:25")
    c = net.object_points().mean(axis=0)
    pose = look_at(c + np.array([120.0, 80.0, -420.0]), c, up=(0, -1, 0))
    close = look_at(c + np.array([-60.0, 40.0, -250.0]), c + np.array([-70.0, 30.0, 0.0]), up=(0, -1, 0))
    panels = [
        ("heated net (net:9x7:25)", render_target(cam, net, board_to_camera=pose, seed=3, gradient=8.0), net),
        ("cooled net", render_target(cam, net, board_to_camera=pose, seed=3, gradient=8.0, hot=26.0, cold=30.0), net),
        ("net partly out of view", render_target(cam, net, board_to_camera=close, seed=4, gradient=8.0), net),
        ("box of nets, one image (netbox:7x5:20)",
         render_target(box_cam, parse_target("netbox:7x5:20"), board_to_camera=look_at([-250.0, -260.0, -270.0], [60.0, 60.0, 60.0], up=(0, 0, 1)), seed=1),
         parse_target("netbox:7x5:20")),
    ]
    fig, axes = plt.subplots(1, 4, figsize=(18, 3.6), gridspec_kw={"width_ratios": [1, 1, 1, 1.33]})
    for ax, (title, image, spec) in zip(axes, panels):
        det = detect_target(image, spec, partial=True)
        ax.imshow(preprocess(image, clahe=False), cmap="inferno")
        if spec.is_box:
            faces = np.argmax(np.abs(det.object_points) < 1e-9, axis=1)  # the coordinate that is 0 names the face's plane
            for f, colour in zip(range(3), ("cyan", "lime", "white")):
                pts = det.image_points[faces == f]
                ax.plot(pts[:, 0], pts[:, 1], "+", color=colour, ms=5, mew=0.8)
        else:
            ax.plot(det.image_points[:, 0], det.image_points[:, 1], "+", color="cyan", ms=6, mew=0.8)
        ax.set_title(f"{title}: {len(det.image_points)} points", fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(HERE / "figures" / "calibration_targets.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    camera_figure()
    targets_figure()
