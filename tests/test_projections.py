"""Views given as projection matrices of either handedness: a world mirrored relative to
the cameras (some classic multi-view sets) is worked on mirrored and the mesh given back
in the views' own frame, triangles facing outwards; a camera may be named without K."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

from thermocarve.cli import main
from thermocarve.scan import MIRROR, load_scan, orient_projections
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan


@pytest.fixture(scope="module")
def scan_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("projections") / "scan"
    simulate_scan(root, kind="sphere", settings=SimulationSettings(size=(160, 120), rings=[RingSpec(0.0, 340.0, 10), RingSpec(40.0, 340.0, 6)], noise=0.0))
    return root


def _as_projections(data, *, mirror, scales):
    """scan.json's views as P = scale K [R | t] (x MIRROR: the same cameras in a world of
    the other handedness), the camera named without K."""
    out = json.loads(json.dumps(data))
    cams = out["cameras"]
    for k, v in enumerate(out["views"]):
        K = np.array(cams[v["camera"]]["K"])
        P = K @ np.hstack([np.array(v.pop("R")), np.array(v.pop("t"))[:, None]])
        if mirror:
            P = P @ MIRROR
        v["P"] = (scales[k % len(scales)] * P).tolist()
    for cam in cams.values():
        cam.pop("K")
    if mirror and out.get("bounds") is not None:
        b = out["bounds"]
        out["bounds"] = [b[0], b[1], b[2], b[3], -b[5], -b[4]]
    out.pop("part_placement", None)
    return out


def _mesh(path):
    r = vtkXMLPolyDataReader()
    r.SetFileName(str(path))
    r.Update()
    return r.GetOutput()


def _outward(mesh):
    """The share of triangles whose winding normal points away from the mesh's centre."""
    pts = vtk_to_numpy(mesh.GetPoints().GetData())
    tri = vtk_to_numpy(mesh.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    n = np.cross(b - a, c - a)
    return float(np.mean(np.einsum("ij,ij->i", n, (a + b + c) / 3 - pts.mean(axis=0)) > 0))


@pytest.mark.parametrize("mirror", [False, True], ids=["right-handed", "mirrored"])
def test_projection_matrices_of_either_handedness_reconstruct_in_the_users_frame(scan_dir, tmp_path, mirror, capsys):
    reference = tmp_path / "reference.vtp"
    assert main(["reconstruct", str(scan_dir), "-o", str(reference), "--level", "6"]) == 0
    data = json.loads((scan_dir / "scan.json").read_text())
    p_dir = tmp_path / "p-scan"
    p_dir.mkdir()
    for sub in ("frames", "masks"):
        if (scan_dir / sub).exists():
            shutil.copytree(scan_dir / sub, p_dir / sub)
    # P is defined up to a scale of either sign: some views are given as -2.5 P
    (p_dir / "scan.json").write_text(json.dumps(_as_projections(data, mirror=mirror, scales=[1.0, -2.5, 0.01])))
    scan = load_scan(p_dir)
    assert bool((scan.extra.get("world") or {}).get("mirrored")) is mirror
    out, summary = tmp_path / "p.vtp", tmp_path / "summary.json"
    assert main(["reconstruct", str(p_dir), "-o", str(out), "--level", "6", "--summary", str(summary)]) == 0
    ref, got = _mesh(reference), _mesh(out)
    ref_pts = vtk_to_numpy(ref.GetPoints().GetData())
    got_pts = vtk_to_numpy(got.GetPoints().GetData())
    expected = ref_pts * ([1, 1, -1] if mirror else [1, 1, 1])
    # the same hull, in the views' own frame
    assert got.GetNumberOfPoints() == ref.GetNumberOfPoints()
    assert np.abs(np.sort(got_pts, axis=0) - np.sort(expected, axis=0)).max() < 1e-6
    assert _outward(got) > 0.99 and _outward(ref) > 0.99
    normals = vtk_to_numpy(got.GetPointData().GetNormals())
    assert np.mean(np.einsum("ij,ij->i", normals, got_pts - got_pts.mean(axis=0)) > 0) > 0.99
    assert ("world" in json.loads(summary.read_text())) is mirror


def test_views_of_both_handednesses_are_refused(scan_dir, tmp_path, capsys):
    data = json.loads((scan_dir / "scan.json").read_text())
    mixed = _as_projections(data, mirror=False, scales=[1.0])
    mixed["views"][3]["P"] = (np.array(mixed["views"][3]["P"]) @ MIRROR).tolist()
    p_dir = tmp_path / "mixed"
    p_dir.mkdir()
    shutil.copytree(scan_dir / "frames", p_dir / "frames")
    (p_dir / "scan.json").write_text(json.dumps(mixed))
    assert main(["reconstruct", str(p_dir), "-o", str(tmp_path / "m.vtp")]) == 2
    err = capsys.readouterr().err
    assert "both handednesses" in err and "15 right-handed, 1 mirrored" in err


def test_orienting_keeps_the_object_in_front():
    K = np.array([[500.0, 0, 80], [0, 500, 60], [0, 0, 1]])
    P = K @ np.hstack([np.eye(3), [[0.0], [0.0], [400.0]]])
    for given, mirrored in ((P, False), (-3 * P, False), (P @ MIRROR, True), (-P @ MIRROR, True)):
        (out,), m = orient_projections([given], bounds=[-10, 10, -10, 10, -10, 10] if not mirrored else [-10, 10, -10, 10, -10, 10])
        assert m is mirrored
        assert np.linalg.det(out[:, :3]) > 0 and out[2] @ [0, 0, 0, 1] > 0


def _views_krt(scan_dir):
    scan = load_scan(scan_dir)
    return {Path(v.image).stem: scan.camera(v) for v in scan.views}


def _masks_as_images(scan_dir, folder):
    """The scan's masks as the images of another tool's set (visual, a white object)."""
    import cv2

    folder.mkdir()
    for v in load_scan(scan_dir).views:
        mask = cv2.imread(str(scan_dir / v.mask), cv2.IMREAD_GRAYSCALE)
        cv2.imwrite(str(folder / (Path(v.image).stem + ".png")), cv2.merge([mask, mask, mask]))


@pytest.mark.parametrize("mirror", [False, True], ids=["right-handed", "mirrored"])
def test_import_of_an_oxford_vgg_style_set(scan_dir, tmp_path, mirror, capsys):
    truth = _views_krt(scan_dir)
    folder = tmp_path / "vgg"
    _masks_as_images(scan_dir, folder)
    for stem, cam in truth.items():
        P = cam.P @ MIRROR if mirror else cam.P
        (folder / f"{stem}.P").write_text("\n".join(" ".join(f"{x:.12g}" for x in row) for row in (-7.0 * P if stem.endswith("3") else P)) + "\n")
    out = tmp_path / "imported"
    assert main(["import-rig", "vgg", str(folder), "--images", str(folder), "-o", str(out)]) == 0
    scan = load_scan(out)
    assert bool((scan.extra.get("world") or {}).get("mirrored")) is mirror
    for v in scan.views:
        cam, ref = scan.camera(v), truth[v.id]
        assert np.allclose(cam.K, ref.K, atol=1e-6) and np.allclose(cam.R, ref.R, atol=1e-9) and np.allclose(cam.t, ref.t, atol=1e-6)
    # the hull in the set's own frame, as the views' silhouettes say
    with pytest.warns(UserWarning, match="no thermal views"):
        assert main(["reconstruct", str(out), "-o", str(tmp_path / "hull.vtp"), "--level", "6"]) == 0
    hull = _mesh(tmp_path / "hull.vtp")
    pts = vtk_to_numpy(hull.GetPoints().GetData())
    centre = load_scan(scan_dir).bounds
    z_mid = 0.5 * (centre[4] + centre[5])
    assert abs(pts[:, 2].mean() - (-z_mid if mirror else z_mid)) < 5.0
    assert _outward(hull) > 0.99


def test_import_of_a_meshroom_cameras_sfm(scan_dir, tmp_path, capsys):
    truth = _views_krt(scan_dir)
    folder = tmp_path / "images"
    _masks_as_images(scan_dir, folder)
    stems = sorted(truth)
    cam0 = truth[stems[0]]
    W, H = cam0.width, cam0.height
    sensor = 6.4  # mm
    sfm = {"version": ["1", "2", "4"],
           "views": [{"viewId": str(i), "poseId": str(100 + i), "intrinsicId": "7", "path": f"C:\\\\shots\\\\{s}.png", "width": str(W), "height": str(H)}
                     for i, s in enumerate(stems)] + [{"viewId": "999", "poseId": "999", "intrinsicId": "7", "path": "/x/unplaced.png"}],
           "intrinsics": [{"intrinsicId": "7", "width": str(W), "height": str(H), "type": "radial3", "sensorWidth": str(sensor), "sensorHeight": "4.8",
                           "focalLength": str_(cam0.K[0, 0] * sensor / W), "pixelRatio": str_(cam0.K[0, 0] / cam0.K[1, 1]),
                           "principalPoint": [str_(cam0.K[0, 2] - W / 2), str_(cam0.K[1, 2] - H / 2)], "distortionParams": ["0", "0", "0"]}],
           "poses": [{"poseId": str(100 + i), "pose": {"transform": {"rotation": [str_(x) for x in truth[s].R.ravel(order="F")],
                                                                     "center": [str_(x) for x in truth[s].center]}, "locked": "0"}}
                     for i, s in enumerate(stems)]}
    (tmp_path / "cameras.sfm").write_text(json.dumps(sfm))
    out = tmp_path / "imported"
    assert main(["import-rig", "meshroom", str(tmp_path / "cameras.sfm"), "--images", str(folder), "-o", str(out)]) == 0
    scan = load_scan(out)
    assert len(scan.views) == len(stems)  # the view without a pose is left out
    for v in scan.views:
        cam, ref = scan.camera(v), truth[v.id]
        assert np.allclose(cam.K, ref.K, atol=1e-6) and np.allclose(cam.R, ref.R, atol=1e-9) and np.allclose(cam.t, ref.t, atol=1e-6)
    bad = dict(sfm, intrinsics=[dict(sfm["intrinsics"][0], type="fisheye4", distortionParams=["0.1", "0", "0", "0"])])
    (tmp_path / "bad.sfm").write_text(json.dumps(bad))
    assert main(["import-rig", "meshroom", str(tmp_path / "bad.sfm"), "--images", str(folder), "-o", str(tmp_path / "x")]) == 2
    assert "fisheye4" in capsys.readouterr().err


def str_(x):
    """A number as cameras.sfm writes it: a string."""
    return f"{float(x):.17g}"
