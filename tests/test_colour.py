"""Colour fusion (thesis chapter 5): visual frames fuse their RGB onto the hull with the
thermal fusion's visibility and weights. A sphere painted with a known colour field,
rendered exactly (each pixel's ray meets the sphere), must come back at the vertices."""
import json

import cv2
import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy

from thermocarve.filters.pipeline import reconstruct
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan


def paint(direction):
    """The known colour of the sphere's point in this (unit) direction from its centre."""
    return 127.5 + 120.0 * direction


def render_painted_sphere(cam, centre, radius, supersample=3):
    """RGB (H, W, 3) uint8 and its mask: each sample ray meets the sphere analytically."""
    W, H = cam.width, cam.height
    offs = (np.arange(supersample) + 0.5) / supersample - 0.5
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    acc = np.zeros((H, W, 3))
    hit = np.zeros((H, W))
    Kinv = np.linalg.inv(cam.K)
    for dy in offs:
        for dx in offs:
            pix = np.stack([u + dx, v + dy, np.ones_like(u)], axis=-1).reshape(-1, 3)
            d = (pix @ Kinv.T) @ cam.R  # R^T d_cam, row by row
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            o = cam.center
            oc = o - centre
            b = d @ oc
            disc = b * b - (oc @ oc - radius * radius)
            ok = disc > 0
            s = -b - np.sqrt(np.where(ok, disc, 0.0))
            X = o + s[:, None] * d
            n = (X - centre) / radius
            col = np.where(ok[:, None], paint(n), 0.0)
            acc += col.reshape(H, W, 3)
            hit += ok.reshape(H, W)
    n = supersample * supersample
    return np.clip(np.round(acc / n), 0, 255).astype(np.uint8), (hit / n > 0.5)


@pytest.fixture(scope="module")
def painted(tmp_path_factory):
    root = tmp_path_factory.mktemp("colour") / "scan"
    simulate_scan(root, kind="sphere", settings=SimulationSettings(size=(320, 240), rings=[RingSpec(0.0, 340.0, 12), RingSpec(45.0, 340.0, 8),
                                                                                           RingSpec(-30.0, 340.0, 6)], noise=0.0))
    truth = json.loads((root / "truth.json").read_text())
    M = np.array(truth["part_to_world"])
    centre = (M @ np.append(truth["object"]["center"], 1.0))[:3]
    radius = float(truth["object"]["radius"])
    data = json.loads((root / "scan.json").read_text())
    scan = load_scan(root)
    for cam in data["cameras"].values():
        cam["modality"] = "visual"
    for v, view in zip(data["views"], scan.views):
        rgb, mask = render_painted_sphere(scan.camera(view), centre, radius)
        name = f"frames/{view.id}.png"
        cv2.imwrite(str(root / name), rgb[..., ::-1])
        cv2.imwrite(str(root / v["mask"]), mask.astype(np.uint8) * 255)
        v["image"] = name
    (root / "scan.json").write_text(json.dumps(data))
    return root, centre


def test_colour_fusion_recovers_known_vertex_colours(painted):
    root, centre = painted
    with pytest.warns(UserWarning, match="no thermal views"):
        mesh, summary = reconstruct(root, level=7)
    assert summary["fused"] == "colour" and summary["observed_fraction"] > 0.9
    pd = mesh.GetPointData()
    colour = vtk_to_numpy(pd.GetArray("Color")).astype(float)
    seen = vtk_to_numpy(pd.GetArray("Observed")).astype(bool)
    pts = vtk_to_numpy(mesh.GetPoints().GetData())
    direction = (pts - centre) / np.linalg.norm(pts - centre, axis=1, keepdims=True)
    error = np.abs(colour[seen] - paint(direction[seen]))
    assert error.mean() <= 2.0, error.mean()
    assert np.all(colour[~seen] == 0)
