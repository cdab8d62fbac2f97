"""The scan format: ``scan.json`` plus frames, as fixed in ``docs/scan-format.md``.

A scan folder holds ``scan.json`` and the frames it names; every path is relative
and stays inside the folder. :func:`load_scan` validates everything it reads and
raises :class:`ScanError` naming the file and the field; :func:`save_scan` writes a
folder that :func:`load_scan` reads back unchanged.
"""
from __future__ import annotations

import copy
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .camera import Camera, Intrinsics, decompose_projection, is_rotation
from .errors import ScanError
from .images import image_size, read_image
from .jsonio import dumps
from .radiometry import SURFACES, reconvert

__all__ = [
    "FORMAT",
    "VERSION",
    "Intrinsics",
    "View",
    "Scan",
    "ScanError",
    "load_scan",
    "save_scan",
    "read_frame",
    "write_frame",
    "read_mask",
    "write_mask",
]

# faces of the bounds; ``table_face`` names the one the part rests on (the table)
TABLE_FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")

FORMAT = "thermocarve.scan"
VERSION = 1
MODALITIES = ("thermal", "visual")



@dataclass
class View:
    """One shot: the frame, its camera, its pose and capture time."""

    id: str
    image: str
    camera: str
    R: np.ndarray
    t: np.ndarray
    time: float = 0.0
    ring: int = 0
    mask: str | None = None

    def to_dict(self):
        return {
            "id": self.id,
            "image": self.image,
            "camera": self.camera,
            "R": np.asarray(self.R).tolist(),
            "t": np.asarray(self.t).tolist(),
            "time": float(self.time),
            "ring": int(self.ring),
            "mask": self.mask,
        }


@dataclass
class Scan:
    """A loaded scan. ``root`` is the folder its relative paths refer to."""

    name: str
    cameras: dict
    views: list
    root: Path | None = None
    units: dict = field(default_factory=lambda: {"length": "mm", "temperature": "degC", "time": "s"})
    bounds: list | None = None
    environment: dict = field(default_factory=lambda: {"ambient": 22.0, "reflected": 22.0, "emissivity": 0.95})
    rig: dict | None = None
    extra: dict = field(default_factory=dict)

    def camera(self, view):
        """The :class:`~thermocarve.camera.Camera` (intrinsics + pose) of a view
        (a :class:`View` or its index)."""
        if not isinstance(view, View):
            view = self.views[view]
        intr = self.cameras[view.camera]
        return Camera(
            K=intr.K, R=view.R, t=view.t, distortion=intr.distortion, width=intr.width, height=intr.height
        )

    def modality(self, view):
        if not isinstance(view, View):
            view = self.views[view]
        return self.cameras[view.camera].modality

    def frame(self, view):
        """The view's frame: float32 °C (H, W) for thermal views, uint8 RGB (H, W, 3)
        for visual ones."""
        if not isinstance(view, View):
            view = self.views[view]
        frame = read_frame(self._path(view.image), self.modality(view))
        done = self.environment.get("converted_with")
        if self.modality(view) == "thermal" and done:
            # the frames were converted with another emissivity or reflected temperature
            # than the scan's: read again from the same radiance
            eps, refl = float(self.environment["emissivity"]), float(self.environment["reflected"])
            if (float(done["emissivity"]), float(done["reflected"])) != (eps, refl):
                frame = reconvert(frame, from_emissivity=float(done["emissivity"]), from_reflected=float(done["reflected"]), to_emissivity=eps,
                                  to_reflected=refl, planck=done.get("planck")).astype(np.float32)
        return frame

    def mask(self, view):
        """The view's ready-made silhouette as bool (H, W), or ``None``."""
        if not isinstance(view, View):
            view = self.views[view]
        if view.mask is None:
            return None
        return read_mask(self._path(view.mask))

    def _path(self, relative):
        if self.root is None:
            msg = "this scan has no folder: load it with load_scan or give root"
            raise ScanError(msg)
        return self.root / relative

    def to_dict(self):
        data = {
            "format": FORMAT,
            "version": VERSION,
            "name": self.name,
            "units": dict(self.units),
            "cameras": {k: v.to_dict() for k, v in self.cameras.items()},
            "views": [v.to_dict() for v in self.views],
            "bounds": None if self.bounds is None else [float(b) for b in self.bounds],
            "environment": dict(self.environment),
            "rig": copy.deepcopy(self.rig),
        }
        data.update(copy.deepcopy(self.extra))
        return data


# -- frames ---------------------------------------------------------------------------
# PNGs are written with zlib's default strategy at its fastest level: OpenCV's default
# (run-length matches only) makes a 640x480 mask three times slower to read (2.0 against
# 0.63 ms; the inflate copies its matches a byte at a time), its files 2.1 KB against 2.9
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_DEFAULT]


def _params(path):
    return PNG_PARAMS if path.suffix.lower() == ".png" else []


def write_frame(path, array, modality="thermal"):
    """Write a frame: thermal as float32 TIFF (°C), visual as RGB PNG/TIFF."""

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    array = np.asarray(array)
    if modality == "thermal":
        if array.ndim != 2:
            msg = f"{path}: a thermal frame must be 2-D (H, W), got shape {array.shape}"
            raise ScanError(msg)
        ok = cv2.imwrite(str(path), array.astype(np.float32))
    else:
        if array.ndim != 3 or array.shape[2] != 3:
            msg = f"{path}: a visual frame must be (H, W, 3) RGB, got shape {array.shape}"
            raise ScanError(msg)
        ok = cv2.imwrite(str(path), np.ascontiguousarray(array[:, :, ::-1]), _params(path))
    if not ok:
        msg = f"{path}: OpenCV could not write this frame"
        raise OSError(msg)


def read_frame(path, modality="thermal"):
    """A scan's frame: thermal float32 °C (H, W), visual uint8 RGB (H, W, 3)."""
    image = read_image(path, error=ScanError, what="frame")
    if modality == "thermal":
        if image.ndim != 2:
            msg = f"{path}: a thermal frame must have one channel, got shape {image.shape}"
            raise ScanError(msg)
        if image.dtype != np.float32:
            msg = (
                f"{path}: a thermal frame in a scan must be float32 degrees Celsius, got {image.dtype} "
                "(convert radiometric files with 'thermocarve convert')"
            )
            raise ScanError(msg)
        return image
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    return np.ascontiguousarray(image[:, :, 2::-1])


def write_mask(path, mask):
    """Write a silhouette as an 8-bit PNG (or another format OpenCV writes), white the part."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), np.where(np.asarray(mask, dtype=bool), 255, 0).astype(np.uint8), _params(path)):
        msg = f"{path}: OpenCV could not write this mask"
        raise OSError(msg)


def read_mask(path):
    """A scan's ready-made silhouette as bool (H, W) (white is the part)."""
    return read_image(path, mode="gray", error=ScanError, what="mask") > 127


# -- validation -------------------------------------------------------------------------
class _Checker:
    def __init__(self, file):
        self.file = file

    def fail(self, where, what):
        msg = f"{self.file}: {where}: {what}"
        raise ScanError(msg)

    def matrix(self, value, shape, where):
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            self.fail(where, f"must be a numeric array of shape {list(shape)}")
        if array.shape != shape:
            self.fail(where, f"must have shape {list(shape)}, got {list(array.shape)}")
        if not np.all(np.isfinite(array)):
            self.fail(where, "must be finite")
        return array

    def number(self, value, where):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            self.fail(where, f"must be a finite number, got {value!r}")
        return float(value)

    def inside(self, root, relative, where):
        if not isinstance(relative, str) or not relative:
            self.fail(where, f"must be a relative path string, got {relative!r}")
        if os.path.isabs(relative) or relative.startswith(("/", "\\")):
            self.fail(where, f"path {relative!r} must be relative to the scan folder")
        full = (root / relative).resolve()
        if os.path.commonpath([str(full), str(root.resolve())]) != str(root.resolve()):
            self.fail(where, f"path {relative!r} leaves the scan folder")
        return full


MIRROR = np.diag([1.0, 1.0, -1.0, 1.0])  # the user's world = MIRROR x the working world when it is mirrored


def _object_point(Ps, bounds):
    """Where the object is: the bounds' centre, else the point nearest every camera's
    principal axis (the cameras look at the object)."""
    if bounds is not None:
        b = np.asarray(bounds, float)
        return np.array([0.5 * (b[0] + b[1]), 0.5 * (b[2] + b[3]), 0.5 * (b[4] + b[5])])
    A, rhs = np.zeros((3, 3)), np.zeros(3)
    for P in Ps:
        M = P[:, :3]
        C = -np.linalg.solve(M, P[:, 3])
        d = M[2] / np.linalg.norm(M[2])
        Q = np.eye(3) - np.outer(d, d)
        A += Q
        rhs += Q @ C
    return np.linalg.lstsq(A, rhs, rcond=None)[0]


def mirrored_world(data):
    """Whether a scan's (dict's) working world is the mirror image of the user's."""
    return bool((data.get("world") or {}).get("mirrored")) if isinstance(data.get("world"), dict) else False


def _only_projections(data, camera):
    views = data.get("views")
    mine = [v for v in views if isinstance(v, dict) and v.get("camera") == camera] if isinstance(views, list) else []
    return bool(mine) and all("P" in v for v in mine)


def orient_projections(Ps, bounds=None):
    """Projection matrices made right-handed with the object in front of every camera.

    ``P`` is defined up to a scale of either sign; a camera's ``P = λ K [R | t]`` has
    ``det P[:, :3]`` of the sign of ``λ`` times the world's handedness and puts a point in
    front at a third coordinate of the sign of ``λ``. A world of the other handedness
    (some classic sets, whose 3x3 blocks have det < 0 while the object projects with a
    positive third coordinate) is mirrored (``z -> -z``, :data:`MIRROR`) to work in.
    Returns ``(the matrices, mirrored)``; views of both handednesses raise ``ValueError``.
    """
    Ps = [np.asarray(P, float) for P in Ps]
    if not Ps:
        return Ps, False
    X = np.append(_object_point(Ps, bounds), 1.0)
    signs = []
    out = []
    for P in Ps:
        w = float(P[2] @ X)
        det = float(np.linalg.det(P[:, :3]))
        if w == 0 or det == 0:
            signs.append(0)
            out.append(P)
            continue
        signs.append(int(np.sign(w) * np.sign(det)))
        out.append(P * np.sign(w))
    if 1 in signs and -1 in signs:
        msg = (f"the views' P matrices mix both handednesses ({signs.count(1)} right-handed, {signs.count(-1)} mirrored, "
               f"judged at the object near {np.round(X[:3], 3).tolist()})")
        raise ValueError(msg)
    mirrored = -1 in signs
    if mirrored:
        out = [P @ MIRROR for P in out]
    return out, mirrored


def _parse(data, root, file, *, check_files=True):
    c = _Checker(file)
    if not isinstance(data, dict):
        c.fail("top level", "must be a JSON object")
    if data.get("format") != FORMAT:
        c.fail("format", f"must be {FORMAT!r}, got {data.get('format')!r}")
    version = data.get("version")
    if version != VERSION:
        c.fail("version", f"unknown format version {version!r}; this ThermoCarve reads version {VERSION}")
    for key, kind in (("units", dict), ("environment", dict), ("rig", dict), ("part_placement", dict), ("name", str)):
        if data.get(key) is not None and not isinstance(data[key], kind):
            c.fail(key, f"must be {'an object' if kind is dict else 'a string'}, got {type(data[key]).__name__}")
    placement = data.get("part_placement")
    if placement is not None:
        M = c.matrix(placement.get("to_world"), (4, 4), "part_placement.to_world")
        if not (is_rotation(M[:3, :3], tol=1e-3) and np.allclose(M[3], [0.0, 0.0, 0.0, 1.0])):
            c.fail("part_placement.to_world", "must be a rigid motion (a rotation and a translation, last row 0 0 0 1)")
    units = data.get("units") or {"length": "mm", "temperature": "degC", "time": "s"}
    if units.get("temperature", "degC") != "degC":
        c.fail("units.temperature", f"must be 'degC', got {units.get('temperature')!r}")
    if units.get("length", "mm") not in ("mm", "m", "cm", "in"):
        c.fail("units.length", f"must be one of mm, m, cm, in; got {units.get('length')!r}")

    cameras, cameraless = {}, {}
    raw_cameras = data.get("cameras")
    if not isinstance(raw_cameras, dict):
        c.fail("cameras", "must be an object of named cameras")
    for name, cam in raw_cameras.items():
        where = f"cameras.{name}"
        if not isinstance(cam, dict):
            c.fail(where, "must be an object")
        modality = cam.get("modality")
        if modality not in MODALITIES:
            c.fail(f"{where}.modality", f"must be one of {MODALITIES}, got {modality!r}")
        size = []
        for key in ("width", "height"):
            value = cam.get(key)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                c.fail(f"{where}.{key}", f"must be a positive integer, got {value!r}")
            size.append(value)
        if "K" not in cam and _only_projections(data, name):
            # a camera of views that all give P: it supplies the size and the modality
            dist = c.matrix(cam.get("distortion", [0, 0, 0, 0, 0]), (5,), f"{where}.distortion")
            cameraless[name] = Intrinsics(modality, size[0], size[1], np.eye(3), dist)
            continue
        K = c.matrix(cam.get("K"), (3, 3), f"{where}.K")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            c.fail(f"{where}.K", "focal lengths must be positive")
        if max(abs(K[1, 0]), abs(K[2, 0]), abs(K[2, 1])) > 1e-9 * abs(K[0, 0]) or abs(K[2, 2] - 1.0) > 1e-9:
            c.fail(f"{where}.K", f"must be upper triangular with K[2][2] = 1 (fx s cx / 0 fy cy / 0 0 1), got {K.tolist()}")
        dist = c.matrix(cam.get("distortion", [0, 0, 0, 0, 0]), (5,), f"{where}.distortion")
        if dist.size != 5:
            c.fail(f"{where}.distortion", f"must hold 5 numbers (k1 k2 p1 p2 k3), got {dist.size}")
        cameras[name] = Intrinsics(modality, size[0], size[1], K, dist)

    raw_views = data.get("views")
    if not isinstance(raw_views, list) or not raw_views:
        c.fail("views", "must be a non-empty list")
    projections, mirrored = {}, False
    for i, v in enumerate(raw_views):
        if isinstance(v, dict) and "P" in v:
            projections[i] = c.matrix(v["P"], (3, 4), f"views[{i}].P")
            if abs(np.linalg.det(projections[i][:, :3])) < 1e-300 * max(1.0, float(np.abs(projections[i]).max()) ** 3):
                c.fail(f"views[{i}].P", "P is degenerate: its left 3x3 block is singular")
    if projections:
        raw_bounds = data.get("bounds")
        try:
            guess = None if raw_bounds is None else c.matrix(raw_bounds, (6,), "bounds")
            oriented, mirrored = orient_projections(list(projections.values()), guess)
        except (ValueError, np.linalg.LinAlgError) as exc:
            c.fail("views", str(exc))
        projections = dict(zip(projections, oriented))
        if mirrored and data.get("part_placement") is not None:
            c.fail("part_placement", "a scan whose P matrices are of the other handedness cannot also give a part placement")
    views = []
    seen = set()
    for i, v in enumerate(raw_views):
        where = f"views[{i}]"
        if not isinstance(v, dict):
            c.fail(where, "must be an object")
        view_id = str(v.get("id", f"view-{i:03d}"))
        if view_id in seen:
            c.fail(f"{where}.id", f"duplicate view id {view_id!r}")
        seen.add(view_id)
        if "P" in v:
            P = projections[i]
            try:
                K, R, t = decompose_projection(P)
            except ValueError as exc:
                c.fail(f"{where}.P", str(exc))
            named = v.get("camera")
            if named is not None and named not in cameras and named not in cameraless:
                c.fail(f"{where}.camera", f"unknown camera {named!r}; cameras are {sorted(set(cameras) | set(cameraless))}")
            if named is not None:
                # the named camera gives the size, modality and distortion; the view's P its own K
                base = cameras.get(named) or cameraless[named]
                cam_name = f"{named}@{view_id}"
                cameras[cam_name] = Intrinsics(base.modality, base.width, base.height, K, base.distortion)
            else:
                cam_name = f"P-{view_id}"
                size = v.get("size")
                if not (isinstance(size, list) and len(size) == 2 and all(isinstance(x, int) and not isinstance(x, bool) and x > 0 for x in size)):
                    c.fail(f"{where}.size", "a view given by P with no known camera needs size [width, height] in pixels")
                modality = v.get("modality", "thermal")
                cameras[cam_name] = Intrinsics(modality, int(size[0]), int(size[1]), K, np.zeros(5))
        else:
            cam_name = v.get("camera")
            if cam_name not in cameras:
                c.fail(f"{where}.camera", f"unknown camera {cam_name!r}; cameras are {sorted(cameras)}")
            R = c.matrix(v.get("R"), (3, 3), f"{where}.R")
            t = c.matrix(v.get("t"), (3,), f"{where}.t")
            if not is_rotation(R):
                err = float(np.abs(R.T @ R - np.eye(3)).max())
                c.fail(f"{where}.R", f"not a rotation matrix (|R^T R - I| = {err:.3g}, det = {np.linalg.det(R):.4g})")
        time = c.number(v.get("time", 0.0), f"{where}.time")
        ring = v.get("ring", 0)
        if isinstance(ring, bool) or not isinstance(ring, int) or ring < 0:
            c.fail(f"{where}.ring", f"must be a non-negative integer, got {ring!r}")
        image = v.get("image")
        full = c.inside(root, image, f"{where}.image")
        mask = v.get("mask")
        mask_full = None if mask is None else c.inside(root, mask, f"{where}.mask")
        if check_files:
            intr = cameras[cam_name]
            for label, path in (("image", full), ("mask", mask_full)):
                if path is None:
                    continue
                if not path.is_file():
                    c.fail(f"{where}.{label}", f"file {path.relative_to(root.resolve())} is missing")
                size = image_size(path)  # the header only: the frames are decoded when used
                if size is None:
                    c.fail(f"{where}.{label}", f"{path.name} is not a readable image")
                if size != (intr.width, intr.height):
                    c.fail(
                        f"{where}.{label}",
                        f"{path.name} is {size[0]}x{size[1]} but camera {cam_name!r} is {intr.width}x{intr.height}",
                    )
        views.append(View(view_id, image, cam_name, R, t, time, ring, mask))

    bounds = data.get("bounds")
    if bounds is not None:
        b = c.matrix(bounds, (6,), "bounds")
        if not (b[0] < b[1] and b[2] < b[3] and b[4] < b[5]):
            c.fail("bounds", f"must be [xmin, xmax, ymin, ymax, zmin, zmax] with min < max, got {b.tolist()}")
        bounds = b.tolist()
        if mirrored:
            bounds = [b[0], b[1], b[2], b[3], -b[5], -b[4]]  # the working world's
    if mirrored and mirrored_world(data):
        c.fail("world", "the scan is marked mirrored and its P matrices are of the other handedness too")
    environment = {"ambient": 22.0, "reflected": 22.0, "emissivity": 0.95}
    environment.update(data.get("environment") or {})
    for key in ("ambient", "reflected", "emissivity"):
        c.number(environment[key], f"environment.{key}")
    if not 0 < environment["emissivity"] <= 1:
        c.fail("environment.emissivity", f"must be within (0, 1], got {environment['emissivity']!r}")
    done = environment.get("converted_with")
    if done is not None:
        if not isinstance(done, dict) or "emissivity" not in done or "reflected" not in done:
            c.fail("environment.converted_with", "must be an object with the emissivity and reflected temperature the frames were converted with")
        c.number(done["emissivity"], "environment.converted_with.emissivity")
        c.number(done["reflected"], "environment.converted_with.reflected")
        if not 0 < done["emissivity"] <= 1:
            c.fail("environment.converted_with.emissivity", f"must be within (0, 1], got {done['emissivity']!r}")
        planck = done.get("planck")
        if planck is not None and not (isinstance(planck, dict) and all(k in planck for k in ("R1", "R2", "B", "F", "O"))):
            c.fail("environment.converted_with.planck", "must give the camera's Planck constants R1, R2, B, F and O")
    if "surface" in environment and environment["surface"] not in SURFACES:
        c.fail("environment.surface", f"must be one of {sorted(SURFACES)} (the directional emissivity's class), got {environment['surface']!r}")
    if "humidity" in environment and not (c.number(environment["humidity"], "environment.humidity") >= 0 and environment["humidity"] <= 1):
        c.fail("environment.humidity", f"must be a fraction within [0, 1], got {environment['humidity']!r}")
    table = data.get("table_face")
    if table is not None and table not in TABLE_FACES:
        c.fail("table_face", f"must be one of {TABLE_FACES} (the face of the bounds the part rests on), got {table!r}")
    known = {"format", "version", "name", "units", "cameras", "views", "bounds", "environment", "rig"}
    extra = {k: v for k, v in data.items() if k not in known}
    if mirrored:
        extra["world"] = {"mirrored": True, "mirror": "z",
                          "why": "the views' P matrices are of the other handedness (det of the 3x3 block < 0, the object in front): "
                                 "the scan is worked on with z negated and its meshes are given back in the views' own frame"}
        if table in ("zmin", "zmax"):
            extra["table_face"] = {"zmin": "zmax", "zmax": "zmin"}[table]  # the working world's
    return Scan(
        name=str(data.get("name", root.name)),
        cameras=cameras,
        views=views,
        root=root,
        units=units,
        bounds=bounds,
        environment=environment,
        rig=data.get("rig"),
        extra=extra,
    )


def load_scan(path, *, check_files=True):
    """Read and validate a scan.

    Parameters
    ----------
    path : a scan folder or its ``scan.json``.
    check_files : also check that every frame and mask exists and has its camera's size.

    Raises
    ------
    ScanError
        naming the file and the field that breaks the format.
    """
    path = Path(path)
    file = path / "scan.json" if path.is_dir() else path
    if not file.is_file():
        msg = f"{file}: no scan.json here"
        raise ScanError(msg)
    try:
        with open(file, encoding="utf-8") as fh:
            data = json.load(fh)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        msg = f"{file}: not valid JSON: {exc}"
        raise ScanError(msg) from exc
    return _parse(data, file.parent, file, check_files=check_files)


def save_scan(scan, folder=None):
    """Write ``scan.json`` into ``folder`` (default ``scan.root``); frames must already
    be there. Returns the path of ``scan.json``."""
    folder = Path(folder if folder is not None else scan.root)
    folder.mkdir(parents=True, exist_ok=True)
    data = scan.to_dict()
    _parse(data, folder, folder / "scan.json", check_files=False)  # never write a file we would refuse
    file = folder / "scan.json"
    tmp = file.with_suffix(".json.tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(dumps(data, indent=1))
    os.replace(tmp, file)
    scan.root = folder
    return file
