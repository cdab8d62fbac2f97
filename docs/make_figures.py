"""Regenerate docs/figures/*.png: `python docs/make_figures.py` (needs matplotlib)."""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from thermocarve.camera import Ring, TurntableRig, look_at  # noqa: E402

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


if __name__ == "__main__":
    camera_figure()
