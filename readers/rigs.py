"""Camera-rig importers: other tools' calibration files to a ThermoCarve scan folder.

``import_rig(format, file, images_dir, out_dir)`` writes ``scan.json`` and copies the
images into ``out_dir/frames``. Formats:

* ``middlebury``: ``*_par.txt``, a count line then ``name k11..k33 r11..r33 t1 t2 t3``;
* ``pmatrices``: a text file of stacked 3x4 projection matrices (optionally each
  preceded by a line naming its image; else the images in sorted order), decomposed
  into K, R, t;
* ``opencv``: an OpenCV FileStorage YAML/XML with ``camera_matrix``,
  ``distortion_coefficients`` and ``rvecs``/``tvecs`` (N x 3), optionally
  ``image_names``;
* ``colmap``: COLMAP's text model (``cameras.txt`` and ``images.txt`` side by side; give
  either file);
* ``vgg``: the Oxford VGG style, one ``NAME.P`` file (a 3x4 matrix) per view beside
  ``NAME.<image>``;
* ``meshroom``: Meshroom/AliceVision's ``cameras.sfm``.

Projection matrices of the other handedness (a mirrored world) are detected and the scan
worked on mirrored (``scan.json``'s ``world``); meshes are given back in the file's frame.
"""
from __future__ import annotations

import json
import shutil
from datetime import datetime
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from ..camera import TurntableRig, decompose_projection, is_rotation
from ..images import background_temperature, image_size
from ..scan import Intrinsics, Scan, View, orient_projections, save_scan, write_frame
from .errors import ReadError
from .thermal_frames import THERMAL_EXTENSIONS, read_thermal

__all__ = ["ReadError", "read_middlebury_par", "read_pmatrices", "read_opencv_storage", "read_colmap", "read_vgg", "read_meshroom", "import_rig",
           "RIG_FORMATS"]


def read_middlebury_par(path):
    """Parse a Middlebury ``*_par.txt``: list of ``(image name, K (3, 3), R (3, 3), t (3,))``."""
    path = Path(path)
    try:
        lines = [ln.split() for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    except (OSError, UnicodeDecodeError) as exc:
        msg = f"{path}: cannot read: {exc}"
        raise ReadError(msg) from exc
    if not lines:
        msg = f"{path}: empty file"
        raise ReadError(msg)
    try:
        count = int(lines[0][0])
    except ValueError as exc:
        msg = f"{path}: line 1 must be the number of images, got {' '.join(lines[0])!r}"
        raise ReadError(msg) from exc
    rows = lines[1:]
    if len(rows) != count:
        msg = f"{path}: line 1 announces {count} images but {len(rows)} lines follow"
        raise ReadError(msg)
    out = []
    for n, row in enumerate(rows, start=2):
        if len(row) != 22:
            msg = f"{path}: line {n}: expected an image name and 21 numbers, got {len(row)} fields"
            raise ReadError(msg)
        try:
            values = np.array([float(x) for x in row[1:]])
        except ValueError as exc:
            msg = f"{path}: line {n}: not a number: {exc}"
            raise ReadError(msg) from exc
        if not np.all(np.isfinite(values)):
            msg = f"{path}: line {n}: non-finite value"
            raise ReadError(msg)
        K, R, t = values[:9].reshape(3, 3), values[9:18].reshape(3, 3), values[18:]
        if not is_rotation(R, tol=1e-5):
            msg = f"{path}: line {n}: R is not a rotation matrix"
            raise ReadError(msg)
        out.append((row[0], K, R, t))
    return out


def import_rig(fmt, file, images_dir, out_dir, *, name=None, modality="visual", length_unit=None, views=None):
    """Write a scan folder from a rig file.

    Parameters
    ----------
    fmt : one of :data:`RIG_FORMATS`.
    file : the rig file. images_dir : where its images are.
    out_dir : the new scan folder (images are copied to ``frames/``).
    views : optional list of image names to import (e.g. the good-silhouette list).
    length_unit : the unit of the file's translations (middlebury: metres).

    Returns the path of ``scan.json``.
    """
    if fmt not in RIG_FORMATS:
        msg = f"unknown rig format {fmt!r}; known: {sorted(RIG_FORMATS)}"
        raise ReadError(msg)
    reader = RIG_FORMATS[fmt]
    entries = reader(file) if fmt == "middlebury" else reader(file, images_dir)
    mirrored = bool(getattr(entries, "mirrored", False))
    entries = [e if len(e) == 5 else (*e, np.zeros(5)) for e in entries]
    if views is not None:
        wanted = set(views)
        entries = [e for e in entries if e[0] in wanted]
        if not entries:
            msg = f"none of the requested views are in {file}"
            raise ReadError(msg)
    images_dir, out = Path(images_dir), Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    cameras, scan_views = {}, []
    for index, (image, K, R, t, dist) in enumerate(entries):
        src = images_dir / image
        size = image_size(src)
        if size is None:
            msg = f"{src}: missing or unreadable image"
            raise ReadError(msg)
        w, h = size
        key = None
        for cname, intr in cameras.items():
            if intr.width == w and intr.height == h and np.allclose(intr.K, K) and np.allclose(intr.distortion, dist):
                key = cname
        if key is None:
            key = f"cam{len(cameras)}"
            cameras[key] = Intrinsics(modality, w, h, K, np.asarray(dist, dtype=float))
        if modality == "thermal":
            dst = out / "frames" / (Path(image).stem + ".tiff")
            write_frame(dst, read_thermal(src).temperature, "thermal")
        else:
            dst = out / "frames" / Path(image).name
            shutil.copyfile(src, dst)
        if not is_rotation(R):
            msg = f"{file}: the pose of {image} is not a rotation"
            raise ReadError(msg)
        scan_views.append(View(Path(image).stem, f"frames/{dst.name}", key, R, t, float(index), 0, None))
    unit = length_unit or {"middlebury": "m", "colmap": "m"}.get(fmt, "mm")
    extra = {}
    if mirrored:
        extra["world"] = {"mirrored": True, "mirror": "z",
                          "why": "the views' P matrices are of the other handedness (det of the 3x3 block < 0, the object in front): "
                                 "the scan is worked on with z negated and its meshes are given back in the views' own frame"}
    scan = Scan(name=name or Path(file).stem, cameras=cameras, views=scan_views, root=out,
                units={"length": unit, "temperature": "degC", "time": "s"}, extra=extra)
    return save_scan(scan, out)


def _image_list(images_dir, count, path):
    exts = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".fff"}
    names = sorted(p.name for p in Path(images_dir).iterdir() if p.suffix.lower() in exts) if Path(images_dir).is_dir() else []
    if len(names) < count:
        msg = f"{path}: {count} cameras but only {len(names)} images in {images_dir}"
        raise ReadError(msg)
    return names[:count]


def read_pmatrices(path, images_dir=None):
    """Stacked 3x4 P matrices (12 numbers each, any whitespace); a line that is not numeric
    names the next matrix's image."""

    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        msg = f"{path}: cannot read: {exc}"
        raise ReadError(msg) from exc
    names, mats, numbers, pending = [], [], [], None
    for n, line in enumerate(lines, start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            numbers.extend(float(x) for x in line.replace(",", " ").split())
        except ValueError:
            if numbers:
                msg = f"{path}: line {n}: an image name inside a matrix"
                raise ReadError(msg) from None
            pending = line
            continue
        if len(numbers) >= 12:
            if len(numbers) > 12:
                msg = f"{path}: line {n}: a matrix has more than 12 numbers"
                raise ReadError(msg)
            mats.append(np.array(numbers).reshape(3, 4))
            names.append(pending)
            numbers, pending = [], None
    if numbers:
        msg = f"{path}: the last matrix has {len(numbers)} of its 12 numbers"
        raise ReadError(msg)
    if not mats:
        msg = f"{path}: no 3x4 matrix found"
        raise ReadError(msg)
    if any(nm is None for nm in names):
        if images_dir is None:
            msg = f"{path}: matrices without image names need the images folder"
            raise ReadError(msg)
        names = _image_list(images_dir, len(mats), path)
    return _decompose_all(path, names, mats)


class _Entries(list):
    """A reader's views, and whether their world had to be mirrored (P of the other handedness)."""

    mirrored = False


def _decompose_all(path, names, mats):
    """``(name, K, R, t)`` of every projection matrix, oriented together
    (:func:`~thermocarve.scan.orient_projections`: the object in front, a mirrored world
    worked on mirrored)."""
    for name, P in zip(names, mats):
        if not np.all(np.isfinite(P)):
            msg = f"{path}: matrix for {name} is not finite"
            raise ReadError(msg)
        if abs(np.linalg.det(P[:, :3])) == 0:
            msg = f"{path}: matrix for {name}: P is degenerate: its left 3x3 block is singular"
            raise ReadError(msg)
    try:
        mats, mirrored = orient_projections(mats)
    except (ValueError, np.linalg.LinAlgError) as exc:
        msg = f"{path}: {exc}"
        raise ReadError(msg) from exc
    out = _Entries()
    out.mirrored = mirrored
    for name, P in zip(names, mats):
        try:
            K, R, t = decompose_projection(P)
        except ValueError as exc:
            msg = f"{path}: matrix for {name}: {exc}"
            raise ReadError(msg) from exc
        out.append((name, K, R, t))
    return out


IMAGE_EXTENSIONS = (".png", ".pgm", ".ppm", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".fff")


def _numbers(path, count):
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        msg = f"{path}: cannot read: {exc}"
        raise ReadError(msg) from exc
    try:
        values = [float(x) for x in text.replace(",", " ").split()]
    except ValueError as exc:
        msg = f"{path}: not a list of numbers: {exc}"
        raise ReadError(msg) from exc
    if len(values) != count:
        msg = f"{path}: {len(values)} numbers, a 3x4 projection matrix has {count}"
        raise ReadError(msg)
    return np.array(values)


def read_vgg(path, images_dir=None):
    """The Oxford VGG multi-view style: one ``NAME.P`` text file per view (a 3x4 projection
    matrix, 12 numbers) beside the image ``NAME.<ext>``. ``path``: the folder of ``.P``
    files or one of them (its folder is read)."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    files = sorted(p for p in folder.iterdir() if p.suffix == ".P") if folder.is_dir() else []
    if not files:
        msg = f"{path}: no .P files (one 3x4 projection matrix per view) in {folder}"
        raise ReadError(msg)
    images = Path(images_dir) if images_dir is not None else folder
    names, mats = [], []
    for f in files:
        image = next((images / (f.stem + ext) for ext in IMAGE_EXTENSIONS if (images / (f.stem + ext)).is_file()), None)
        if image is None:
            msg = f"{f}: no image {f.stem}.* ({', '.join(IMAGE_EXTENSIONS)}) in {images}"
            raise ReadError(msg)
        names.append(image.name)
        mats.append(_numbers(f, 12).reshape(3, 4))
    return _decompose_all(path, names, mats)


def _meshroom_number(value, where, path):
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        msg = f"{path}: {where}: not a number ({value!r})"
        raise ReadError(msg) from exc
    if not np.isfinite(x):
        msg = f"{path}: {where}: not finite"
        raise ReadError(msg)
    return x


def read_meshroom(path, images_dir=None):
    """Meshroom/AliceVision ``cameras.sfm`` (JSON, numbers as strings): views (``path``,
    ``intrinsicId``, ``poseId``), intrinsics (``pxFocalLength``, or ``focalLength`` in mm
    with ``sensorWidth``, and ``pixelRatio``; ``principalPoint`` as an offset from the
    image centre, or absolute in files that wrote it so; ``distortionParams`` of the
    ``radial1``, ``radial3`` or ``brown`` models) and poses (``rotation``, 9 numbers in
    column order, world to camera, and the camera ``center``). Views without a pose
    (not reconstructed) are left out. Images are looked up by name in ``images_dir``."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        msg = f"{path}: not a readable cameras.sfm: {exc}"
        raise ReadError(msg) from exc
    if not isinstance(data, dict) or not all(isinstance(data.get(k), list) for k in ("views", "intrinsics", "poses")):
        msg = f"{path}: a cameras.sfm has lists 'views', 'intrinsics' and 'poses'"
        raise ReadError(msg)
    intrinsics = {}
    for i, intr in enumerate(data["intrinsics"]):
        where = f"intrinsics[{i}]"
        if not isinstance(intr, dict):
            msg = f"{path}: {where}: must be an object"
            raise ReadError(msg)
        W = _meshroom_number(intr.get("width"), f"{where}.width", path)
        H = _meshroom_number(intr.get("height"), f"{where}.height", path)
        if "pxFocalLength" in intr:
            fx = _meshroom_number(intr["pxFocalLength"], f"{where}.pxFocalLength", path)
        elif "focalLength" in intr and "sensorWidth" in intr:
            fx = _meshroom_number(intr["focalLength"], f"{where}.focalLength", path) / _meshroom_number(intr["sensorWidth"], f"{where}.sensorWidth", path) * W
        else:
            msg = f"{path}: {where}: no focal length (pxFocalLength, or focalLength and sensorWidth)"
            raise ReadError(msg)
        ratio = _meshroom_number(intr.get("pixelRatio", 1.0), f"{where}.pixelRatio", path)
        pp = intr.get("principalPoint", [0, 0])
        if not (isinstance(pp, list) and len(pp) == 2):
            msg = f"{path}: {where}.principalPoint: must be two numbers"
            raise ReadError(msg)
        px, py = (_meshroom_number(v, f"{where}.principalPoint", path) for v in pp)
        if abs(px) <= 0.25 * W and abs(py) <= 0.25 * H:
            px, py = px + 0.5 * W, py + 0.5 * H  # an offset from the image centre
        kind = str(intr.get("type", "pinhole"))
        d = [_meshroom_number(v, f"{where}.distortionParams", path) for v in intr.get("distortionParams", []) or []]
        if kind == "pinhole":
            dist = np.zeros(5)
        elif kind in ("radial1", "radial3") and len(d) == {"radial1": 1, "radial3": 3}[kind]:
            k = d + [0.0] * (3 - len(d))
            dist = np.array([k[0], k[1], 0.0, 0.0, k[2]])
        elif kind == "brown" and len(d) == 5:
            dist = np.array([d[0], d[1], d[3], d[4], d[2]])  # k1 k2 k3 t1 t2 -> OpenCV's k1 k2 p1 p2 k3
        else:
            msg = f"{path}: {where}: the {kind!r} camera model (with {len(d)} distortion parameters) is not OpenCV's pinhole model"
            raise ReadError(msg)
        K = np.array([[fx, 0.0, px], [0.0, fx / ratio, py], [0.0, 0.0, 1.0]])
        intrinsics[str(intr.get("intrinsicId"))] = (K, dist)
    poses = {}
    for i, pose in enumerate(data["poses"]):
        try:
            tr = pose["pose"]["transform"]
            R = np.array([_meshroom_number(v, f"poses[{i}].rotation", path) for v in tr["rotation"]]).reshape(3, 3, order="F")
            C = np.array([_meshroom_number(v, f"poses[{i}].center", path) for v in tr["center"]])
        except (KeyError, TypeError, ValueError) as exc:
            msg = f"{path}: poses[{i}]: needs pose.transform.rotation (9 numbers) and center (3): {exc}"
            raise ReadError(msg) from exc
        if C.shape != (3,) or not is_rotation(R, tol=1e-4):
            msg = f"{path}: poses[{i}]: the rotation is not a rotation matrix or the centre not 3 numbers"
            raise ReadError(msg)
        poses[str(pose.get("poseId"))] = (R, -R @ C)
    images = Path(images_dir) if images_dir is not None else path.parent
    out = []
    for i, view in enumerate(data["views"]):
        if not isinstance(view, dict):
            msg = f"{path}: views[{i}]: must be an object"
            raise ReadError(msg)
        pose = poses.get(str(view.get("poseId")))
        if pose is None:
            continue  # a view the reconstruction did not place
        intr = intrinsics.get(str(view.get("intrinsicId")))
        if intr is None:
            msg = f"{path}: views[{i}]: unknown intrinsicId {view.get('intrinsicId')!r}"
            raise ReadError(msg)
        name = Path(str(view.get("path", "")).replace("\\", "/")).name
        if not (images / name).is_file():
            msg = f"{path}: views[{i}]: image {name!r} is not in {images}"
            raise ReadError(msg)
        out.append((name, intr[0], pose[0], pose[1], intr[1]))
    if not out:
        msg = f"{path}: no view has a pose"
        raise ReadError(msg)
    return out


def read_opencv_storage(path, images_dir=None):
    """OpenCV FileStorage (YAML/XML) with camera_matrix, distortion_coefficients, rvecs, tvecs."""

    path = Path(path)
    if not path.is_file():
        msg = f"{path}: no such file"
        raise ReadError(msg)
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        msg = f"{path}: not an OpenCV FileStorage file: {exc}"
        raise ReadError(msg) from exc
    if not fs.isOpened():
        msg = f"{path}: not an OpenCV FileStorage file"
        raise ReadError(msg)
    try:
        def mat(*names):
            for name in names:
                node = fs.getNode(name)
                if not node.empty():
                    m = node.mat()
                    if m is not None:
                        return np.asarray(m, dtype=np.float64)
            return None

        K = mat("camera_matrix", "cameraMatrix", "K")
        dist = mat("distortion_coefficients", "dist_coeffs", "distCoeffs", "D")
        rvecs = mat("rvecs", "extrinsic_rvecs")
        tvecs = mat("tvecs", "extrinsic_tvecs")
        extr = mat("extrinsic_parameters")
        names_node = fs.getNode("image_names")
        names = [names_node.at(i).string() for i in range(names_node.size())] if not names_node.empty() else None
    finally:
        fs.release()
    if K is None or K.shape != (3, 3):
        msg = f"{path}: no 3x3 camera_matrix"
        raise ReadError(msg)
    if rvecs is None and extr is not None and extr.shape[1] == 6:  # OpenCV's calibration sample layout
        rvecs, tvecs = extr[:, :3], extr[:, 3:]
    if rvecs is None or tvecs is None:
        msg = f"{path}: no rvecs/tvecs (one pose per image)"
        raise ReadError(msg)
    rvecs, tvecs = rvecs.reshape(-1, 3), tvecs.reshape(-1, 3)
    if len(rvecs) != len(tvecs):
        msg = f"{path}: {len(rvecs)} rvecs but {len(tvecs)} tvecs"
        raise ReadError(msg)
    if names is None:
        if images_dir is None:
            msg = f"{path}: no image_names; give the images folder"
            raise ReadError(msg)
        names = _image_list(images_dir, len(rvecs), path)
    d = np.zeros(5)
    if dist is not None:
        flat = dist.ravel()[:5]
        d[: flat.size] = flat
    out = []
    for name, r, t in zip(names, rvecs, tvecs):
        R, _ = cv2.Rodrigues(r.reshape(3, 1))
        out.append((name, K, R, t, d))
    return out


def read_colmap(path, images_dir=None):
    """COLMAP text model: cameras.txt (PINHOLE, SIMPLE_PINHOLE, SIMPLE_RADIAL, RADIAL,
    OPENCV) and images.txt (IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then a line of
    2-D points)."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    cams_file, imgs_file = folder / "cameras.txt", folder / "images.txt"
    for f in (cams_file, imgs_file):
        if not f.is_file():
            msg = f"{f}: missing (a COLMAP text model needs cameras.txt and images.txt)"
            raise ReadError(msg)
    cameras = {}
    for n, line in enumerate(cams_file.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip() or line.startswith("#"):
            continue
        parts = line.split()
        try:
            cid, model, w, h = int(parts[0]), parts[1], int(parts[2]), int(parts[3])
            p = [float(x) for x in parts[4:]]
        except (ValueError, IndexError) as exc:
            msg = f"{cams_file}: line {n}: not a camera line"
            raise ReadError(msg) from exc
        d = np.zeros(5)
        if model == "SIMPLE_PINHOLE" and len(p) == 3:
            fx = fy = p[0]
            cx, cy = p[1], p[2]
        elif model == "PINHOLE" and len(p) == 4:
            fx, fy, cx, cy = p
        elif model == "SIMPLE_RADIAL" and len(p) == 4:
            fx = fy = p[0]
            cx, cy, d[0] = p[1], p[2], p[3]
        elif model == "RADIAL" and len(p) == 5:
            fx = fy = p[0]
            cx, cy, d[0], d[1] = p[1], p[2], p[3], p[4]
        elif model == "OPENCV" and len(p) == 8:
            fx, fy, cx, cy = p[:4]
            d[:4] = p[4:8]
        else:
            msg = f"{cams_file}: line {n}: camera model {model} with {len(p)} parameters is not supported"
            raise ReadError(msg)
        # COLMAP's pixel (0, 0) is the top-left corner of the top-left pixel: shift by half a pixel
        K = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
        cameras[cid] = (K, d, w, h)
    out = []
    lines = [ln for ln in imgs_file.read_text(encoding="utf-8").splitlines() if not ln.startswith("#")]
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if not line:
            continue
        parts = line.split()
        try:
            qw, qx, qy, qz, tx, ty, tz = (float(x) for x in parts[1:8])
            cid = int(parts[8])
            name = " ".join(parts[9:])
        except (ValueError, IndexError) as exc:
            msg = f"{imgs_file}: not an image line: {line[:60]!r}"
            raise ReadError(msg) from exc
        i += 1  # the POINTS2D line
        if cid not in cameras:
            msg = f"{imgs_file}: image {name} refers to the unknown camera {cid}"
            raise ReadError(msg)
        K, d, _, _ = cameras[cid]
        out.append((name, K, Rotation.from_quat([qx, qy, qz, qw]).as_matrix(), np.array([tx, ty, tz]), d))  # COLMAP writes QW first, scipy last
    if not out:
        msg = f"{imgs_file}: no images"
        raise ReadError(msg)
    return out


RIG_FORMATS = {"middlebury": read_middlebury_par, "pmatrices": read_pmatrices, "opencv": read_opencv_storage, "colmap": read_colmap,
               "vgg": read_vgg, "meshroom": read_meshroom}


def import_thermocarve_rig(rig_file, images_dir, out_dir, *, name=None, views=None):
    """A scan from ThermoCarve's own ``rig.json`` (``thermocarve calibrate-turntable``)
    and the frames taken on that rig: the frames (radiometric files in name order, or
    ``views``) are the rig's views ring by ring; capture times from a ``capture.jsonl``
    journal beside the frames, else from each FLIR file's own capture time; the ambient
    from the frames' background (the median of their outer band).

    Returns the path of ``scan.json``.
    """
    rig = TurntableRig.load(rig_file)
    images_dir, out = Path(images_dir), Path(out_dir)
    if not images_dir.is_dir():
        msg = f"{images_dir}: not a folder of frames"
        raise ReadError(msg)
    known = set(THERMAL_EXTENSIONS)
    names = list(views) if views is not None else sorted(p.name for p in images_dir.iterdir() if p.suffix.lower() in known)
    cams = rig.cameras()
    if len(names) != len(cams):
        msg = f"{rig_file} has {len(cams)} views ({', '.join(f'{r.name}: {r.n_views}' for r in rig.rings)}) but {images_dir} holds {len(names)} frames"
        raise ReadError(msg)
    journal = {}
    if (images_dir / "capture.jsonl").is_file():
        for raw in (images_dir / "capture.jsonl").read_text().splitlines():
            try:
                entry = json.loads(raw)
            except json.JSONDecodeError:
                continue  # a line cut short
            journal[Path(entry.get("file", "")).name] = entry
    (out / "frames").mkdir(parents=True, exist_ok=True)
    scan_views, stamps, ambients, from_journal = [], [], [], True
    for image, (ring, index, cam) in zip(names, cams):
        frame = read_thermal(images_dir / image)
        t = frame.temperature
        if rig.width is not None and (t.shape[1], t.shape[0]) != (rig.width, rig.height):
            msg = f"{images_dir / image}: {t.shape[1]}x{t.shape[0]}, but {rig_file} was calibrated for {rig.width}x{rig.height}"
            raise ReadError(msg)
        view_id = f"r{ring}-{index:02d}"
        write_frame(out / "frames" / f"{view_id}.tiff", t, "thermal")
        entry = journal.get(image)
        from_journal &= entry is not None
        stamps.append(entry["time_s"] if entry is not None else frame.metadata.get("capture_time"))
        h, w = t.shape
        ambients.append(background_temperature(t))
        scan_views.append(View(view_id, f"frames/{view_id}.tiff", "ir", cam.R, cam.t, 0.0, ring, None))
    if from_journal:
        times, source = [float(x) for x in stamps], "capture journal"
    elif all(isinstance(x, str) for x in stamps):
        first = min(datetime.fromisoformat(x) for x in stamps)
        times, source = [(datetime.fromisoformat(x) - first).total_seconds() for x in stamps], "the frames' capture times"
    else:
        msg = (f"{images_dir}: the frames carry no capture times (no capture.jsonl, not all FLIR files): the comparison needs them "
               "(the part cools during a scan)")
        raise ReadError(msg)
    for v, when in zip(scan_views, times):
        v.time = when
    intr = rig.intrinsics
    intr.width, intr.height = w, h
    ambient = float(np.median(ambients))
    scan = Scan(name=name or out.name, cameras={"ir": intr}, views=scan_views, root=out,
                environment={"ambient": ambient, "reflected": ambient, "emissivity": 0.95},
                rig={"turntable_axis": {"point": rig.axis_point.tolist(), "direction": rig.axis_direction.tolist()},
                     "rings": [r.to_dict() for r in rig.rings]},
                extra={"import": {"rig": str(rig_file), "times_from": source, "ambient_from": "the frames' background"}})
    return save_scan(scan, out)
