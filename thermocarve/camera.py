"""Pinhole camera and turntable rig model, in OpenCV's conventions.

Conventions (``docs/camera.md``):

* ``x_cam = R @ X + t``; the camera looks along its +z axis, x to the right, y down.
* pixel ``(u, v) = K @ distort(x_cam / z)``; distortion ``(k1, k2, p1, p2, k3)`` is
  OpenCV's Brown-Conrady model; ``u`` is the column, ``v`` the row, and pixel
  ``(0, 0)`` is the centre of the top-left pixel.
* A turntable turns the part about an axis (point ``c``, unit direction ``a``) by
  ``step_deg`` per view. Turning the part by ``Q_i`` about that axis is the same as
  looking at the unturned part with ``R_i = R Q_i`` and ``t_i = t + R (c - Q_i c)``.
  For the axis world Y through the origin this is the thesis' ``P_i = K [R ΔR^(i-1) | t]``
  (section 3.4, with its views numbered from 1).

No VTK here: this module is the shared vocabulary of every layer.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.linalg import rq

from .errors import CameraError
from .jsonio import write_json

__all__ = [
    "Intrinsics",
    "Camera",
    "Ring",
    "TurntableRig",
    "axis_angle_matrix",
    "decompose_projection",
    "look_at",
    "is_rotation",
    "load_camera_file",
    "check_file_header",
]

CAMERA_FORMAT = "thermocarve.camera"
RIG_FORMAT = "thermocarve.rig"
FILE_VERSION = 1


def _as_matrix(value, shape, name):
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        msg = f"{name} must have shape {shape}, got {array.shape}"
        raise CameraError(msg)
    # (the values as Python floats: a camera is made for every view of every stage, and
    # numpy's calls on nine numbers cost more than the test)
    if not all(map(math.isfinite, array.ravel().tolist())):
        msg = f"{name} must be finite, got {array.tolist()}"
        raise CameraError(msg)
    return array


def is_rotation(R, *, tol=1e-5):
    """True when ``R`` (3x3) is orthonormal with determinant +1 within ``tol``: every
    entry of ``R^T R - I`` and ``det R - 1`` within it."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        return False
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    if not all(map(math.isfinite, (a, b, c, d, e, f, g, h, i))):
        return False
    cols = ((a, d, g), (b, e, h), (c, f, i))
    for j in range(3):
        for k in range(j, 3):
            dot = cols[j][0] * cols[k][0] + cols[j][1] * cols[k][1] + cols[j][2] * cols[k][2]
            if not abs(dot - (1.0 if j == k else 0.0)) <= tol:
                return False
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return abs(det - 1.0) <= tol


def axis_angle_matrix(direction, angle_rad):
    """Rotation matrix (3x3) by ``angle_rad`` about the unit vector ``direction``
    (right-hand rule), by Rodrigues' formula."""
    a = np.asarray(direction, dtype=float)
    norm = np.linalg.norm(a)
    if not norm > 0:
        msg = f"rotation axis direction must be non-zero, got {a.tolist()}"
        raise CameraError(msg)
    a = a / norm
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    ax = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return c * np.eye(3) + s * ax + (1.0 - c) * np.outer(a, a)


def look_at(eye, target, up=(0.0, 1.0, 0.0)):
    """World-to-camera ``(R, t)`` of a camera at ``eye`` looking at ``target``, with
    world ``up`` appearing up in the image (camera y points down, against ``up``)."""
    eye = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - eye
    z /= np.linalg.norm(z)
    up = np.asarray(up, dtype=float)
    x = np.cross(-up, z)
    if np.linalg.norm(x) < 1e-12:
        msg = "look_at: the viewing direction is parallel to 'up'"
        raise CameraError(msg)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.vstack([x, y, z])
    return R, -R @ eye


def decompose_projection(P):
    """Split a 3x4 projection ``P ~ K [R | t]`` into ``K, R, t``.

    RQ decomposition of ``P[:, :3]`` with the signs fixed so that the focal lengths
    are positive, ``K[2, 2] == 1`` and ``det R = +1`` (``P`` is defined up to scale,
    including sign).

    Returns
    -------
    K : (3, 3) upper triangular; R : (3, 3) rotation; t : (3,)
    """

    P = _as_matrix(P, (3, 4), "P")
    M = P[:, :3]
    det = np.linalg.det(M)
    if abs(det) < 1e-300:
        msg = "P is degenerate: its left 3x3 block is singular"
        raise CameraError(msg)
    if det < 0:
        P = -P
        M = P[:, :3]
    K, R = rq(M)
    s = np.sign(np.diag(K))
    s[s == 0] = 1.0
    signs = np.diag(s)
    K = K @ signs
    R = signs @ R
    t = np.linalg.solve(K, P[:, 3])
    scale = K[2, 2]
    K = K / scale
    return K, R, t


def check_file_header(data, path, fmt, version=FILE_VERSION):
    """Check the ``format`` and ``version`` of a loaded JSON file (a dict); a file written
    before these were recorded (neither field) is taken as version 1."""
    if not isinstance(data, dict):
        msg = f"{path}: not a {fmt} file (a JSON object is expected, got {type(data).__name__})"
        raise CameraError(msg)
    if "format" in data and data["format"] != fmt:
        msg = f"{path}: field 'format' is {data['format']!r}, expected {fmt!r}"
        raise CameraError(msg)
    if data.get("version", version) != version:
        msg = f"{path}: field 'version' is {data.get('version')!r}; this ThermoCarve reads {fmt} version {version}"
        raise CameraError(msg)


def _load_json(path, fmt):
    """A JSON file of format ``fmt`` (checked with :func:`check_file_header`)."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except json.JSONDecodeError as exc:
        msg = f"{path}: not JSON ({exc})"
        raise CameraError(msg) from exc
    check_file_header(data, path, fmt)
    return data


def _field(data, key, path, shape=None):
    if key not in data:
        msg = f"{path}: field {key!r} is missing"
        raise CameraError(msg)
    if shape is None:
        return data[key]
    try:
        return _as_matrix(data[key], shape, key)
    except (CameraError, TypeError, ValueError) as exc:
        msg = f"{path}: field {key!r}: {exc}"
        raise CameraError(msg) from exc


@dataclass
class Intrinsics:
    """One physical camera: image size, ``K`` (3x3, px), distortion ``(k1, k2, p1, p2,
    k3)`` and modality (``thermal`` or ``visual``). A scan's cameras, ``camera.json``
    (:func:`load_camera_file`) and a rig's camera are all this."""

    modality: str
    width: int
    height: int
    K: np.ndarray
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(5))

    def to_dict(self):
        return {
            "modality": self.modality,
            "width": int(self.width),
            "height": int(self.height),
            "K": np.asarray(self.K).tolist(),
            "distortion": np.asarray(self.distortion).tolist(),
        }


def load_camera_file(path, *, modality="thermal"):
    """The :class:`Intrinsics` of a ``camera.json`` written by ``thermocarve calibrate``
    (format ``thermocarve.camera``, version 1), and the whole file as a dict. Raises
    :class:`~thermocarve.errors.CameraError` naming the file and the field."""
    data = _load_json(path, CAMERA_FORMAT)
    K = _field(data, "K", path, (3, 3))
    dist = np.zeros(5)
    d = np.ravel(np.asarray(data.get("distortion", []), dtype=float)) if isinstance(data.get("distortion", []), list) else None
    if d is None or d.size > 5 or not np.all(np.isfinite(d)):
        msg = f"{path}: field 'distortion' must be up to 5 finite numbers (k1 k2 p1 p2 k3)"
        raise CameraError(msg)
    dist[: d.size] = d
    size = data.get("image_size")
    if size is not None and not (isinstance(size, list) and len(size) == 2 and all(isinstance(x, int) and x > 0 for x in size)):
        msg = f"{path}: field 'image_size' must be [width, height] in pixels, got {size!r}"
        raise CameraError(msg)
    W, H = size if size is not None else (None, None)
    return Intrinsics(modality, W, H, K, dist), data


@dataclass
class Camera:
    """A calibrated pinhole camera (OpenCV model).

    Parameters
    ----------
    K : (3, 3) intrinsic matrix, pixels.
    R : (3, 3) world-to-camera rotation.
    t : (3,) world-to-camera translation, in the scan's length unit.
    distortion : (5,) ``k1, k2, p1, p2, k3``.
    width, height : image size in pixels (``None`` when unknown).
    """

    K: np.ndarray
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(5))
    width: int | None = None
    height: int | None = None

    def __post_init__(self):
        self.K = _as_matrix(self.K, (3, 3), "K")
        self.R = _as_matrix(self.R, (3, 3), "R")
        self.t = _as_matrix(np.ravel(self.t), (3,), "t")
        distortion = np.zeros(5)
        d = np.ravel(np.asarray(self.distortion, dtype=float))
        if d.size > 5:
            msg = f"distortion must hold at most 5 coefficients (k1 k2 p1 p2 k3), got {d.size}"
            raise CameraError(msg)
        distortion[: d.size] = d
        self.distortion = distortion
        if not is_rotation(self.R):
            msg = f"R is not a rotation matrix (orthonormal, det +1): {self.R.tolist()}"
            raise CameraError(msg)
        if self.K[0, 0] <= 0 or self.K[1, 1] <= 0:
            msg = f"K must have positive focal lengths, got fx={self.K[0, 0]}, fy={self.K[1, 1]}"
            raise CameraError(msg)

    # -- geometry -----------------------------------------------------------------
    @property
    def P(self):
        """The 3x4 projection matrix ``K [R | t]`` (ignores distortion)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def center(self):
        """Camera centre in world coordinates, ``-R^T t``."""
        return -self.R.T @ self.t

    @property
    def viewing_direction(self):
        """Unit optical axis in world coordinates (the camera's +z)."""
        return self.R[2].copy()

    @property
    def has_distortion(self):
        return bool(np.any(self.distortion != 0))

    @classmethod
    def from_projection(cls, P, *, width=None, height=None):
        K, R, t = decompose_projection(P)
        return cls(K=K, R=R, t=t, width=width, height=height)

    def to_camera(self, X):
        """World points (N, 3) to camera coordinates (N, 3)."""
        X = np.asarray(X, dtype=float).reshape(-1, 3)
        return X @ self.R.T + self.t

    def distort_normalized(self, x, y):
        """Apply the lens distortion to normalised coordinates ``x = X/Z, y = Y/Z``."""
        if not self.has_distortion:
            return x, y
        k1, k2, p1, p2, k3 = self.distortion
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return xd, yd

    def project(self, X, *, return_depth=False):
        """Project world points ``X`` (N, 3) to pixels (N, 2), with distortion.

        Points at or behind the camera plane get NaN pixels. With
        ``return_depth`` also returns the camera-frame depth ``z`` (N,).
        """
        Xc = self.to_camera(X)
        z = Xc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(z > 0, Xc[:, 0] / z, np.nan)
            y = np.where(z > 0, Xc[:, 1] / z, np.nan)
        xd, yd = self.distort_normalized(x, y)
        K = self.K
        uv = np.column_stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]])
        if return_depth:
            return uv, z
        return uv

    def undistort_pixels(self, uv):
        """Pixels (N, 2) to normalised, undistorted image coordinates (N, 2)."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        if not self.has_distortion:
            K = self.K
            y = (uv[:, 1] - K[1, 2]) / K[1, 1]
            x = (uv[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
            return np.column_stack([x, y])

        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
        out = cv2.undistortPointsIter(
            uv.reshape(-1, 1, 2), self.K, self.distortion, None, None, criteria
        )
        return out.reshape(-1, 2)

    def backproject(self, uv):
        """Rays through pixels ``uv`` (N, 2): ``(origins (N, 3), unit directions (N, 3))``
        in world coordinates. The ray ``o + s d`` (s > 0) projects back to ``uv``."""
        xy = self.undistort_pixels(uv)
        d_cam = np.column_stack([xy, np.ones(len(xy))])
        d = d_cam @ self.R  # R^T d_cam for each row
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return np.broadcast_to(self.center, d.shape).copy(), d

    def pixel_rays(self):
        """Rays through every pixel centre, in row-major (v, u) order: (H*W, 3) twice."""
        if self.width is None or self.height is None:
            msg = "pixel_rays needs the camera's width and height"
            raise CameraError(msg)
        v, u = np.mgrid[0 : self.height, 0 : self.width]
        return self.backproject(np.column_stack([u.ravel(), v.ravel()]).astype(float))

    # -- serialisation ---------------------------------------------------------------
    def to_dict(self):
        return {
            "K": self.K.tolist(),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "distortion": self.distortion.tolist(),
            "width": self.width,
            "height": self.height,
        }

    @classmethod
    def from_dict(cls, data):
        return cls(
            K=data["K"],
            R=data.get("R", np.eye(3)),
            t=data.get("t", np.zeros(3)),
            distortion=data.get("distortion", np.zeros(5)),
            width=data.get("width"),
            height=data.get("height"),
        )

    def with_pose(self, R, t):
        return Camera(K=self.K, R=R, t=t, distortion=self.distortion, width=self.width, height=self.height)


@dataclass
class Ring:
    """One ring of views: the camera pose of its first view, a step and a count.

    Parameters
    ----------
    name : label, e.g. ``"horizontal"`` or ``"inclined"``.
    R, t : world-to-camera pose of view 0 of this ring.
    n_views : number of views.
    step_deg : turntable step between consecutive views, degrees.
    start_deg : turntable angle of view 0 (normally 0).
    """

    name: str
    R: np.ndarray
    t: np.ndarray
    n_views: int = 18
    step_deg: float = 20.0
    start_deg: float = 0.0

    def __post_init__(self):
        self.R = _as_matrix(self.R, (3, 3), f"ring {self.name!r} R")
        self.t = _as_matrix(np.ravel(self.t), (3,), f"ring {self.name!r} t")
        if not is_rotation(self.R):
            msg = f"ring {self.name!r}: R is not a rotation matrix"
            raise CameraError(msg)
        if int(self.n_views) != self.n_views or self.n_views < 1:
            msg = f"ring {self.name!r}: n_views must be a positive integer, got {self.n_views}"
            raise CameraError(msg)
        self.n_views = int(self.n_views)

    def to_dict(self):
        return {
            "name": self.name,
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "n_views": self.n_views,
            "step_deg": float(self.step_deg),
            "start_deg": float(self.start_deg),
        }

    @classmethod
    def from_dict(cls, data):
        return cls(**{k: data[k] for k in ("name", "R", "t", "n_views", "step_deg", "start_deg") if k in data})


@dataclass
class TurntableRig:
    """A fixed camera (shared intrinsics) looking at a turntable, with one or more rings
    of views (a horizontal ring, an inclined ring from a robot arm, ...).

    Parameters
    ----------
    K, distortion, width, height : the camera's intrinsics.
    axis_point, axis_direction : the turntable axis in world coordinates.
    rings : list of :class:`Ring`.
    """

    K: np.ndarray
    rings: list
    axis_point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis_direction: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(5))
    width: int | None = None
    height: int | None = None

    def __post_init__(self):
        self.K = _as_matrix(self.K, (3, 3), "K")
        self.axis_point = _as_matrix(np.ravel(self.axis_point), (3,), "axis_point")
        direction = _as_matrix(np.ravel(self.axis_direction), (3,), "axis_direction")
        norm = np.linalg.norm(direction)
        if not norm > 0:
            msg = "axis_direction must be non-zero"
            raise CameraError(msg)
        self.axis_direction = direction / norm
        self.distortion = np.asarray(self.distortion, dtype=float).ravel()
        self.rings = [r if isinstance(r, Ring) else Ring.from_dict(r) for r in self.rings]
        names = [r.name for r in self.rings]
        if len(set(names)) != len(names):
            msg = f"ring names must be unique, got {names}"
            raise CameraError(msg)

    def turn(self, angle_deg):
        """The rotation (3x3) of the turntable by ``angle_deg``."""
        return axis_angle_matrix(self.axis_direction, np.deg2rad(angle_deg))

    def view_pose(self, ring, index):
        """World-to-camera ``(R_i, t_i)`` of view ``index`` of ``ring`` (a Ring or its name)."""
        ring = self.ring(ring)
        return self.pose_at(ring, ring.start_deg + index * ring.step_deg)

    def pose_at(self, ring, angle_deg):
        """World-to-camera ``(R, t)`` of ``ring``'s camera with the table turned to ``angle_deg``."""
        ring = self.ring(ring)
        Q = self.turn(angle_deg)
        c = self.axis_point
        return ring.R @ Q, ring.t + ring.R @ (c - Q @ c)

    def ring(self, ring):
        if isinstance(ring, Ring):
            return ring
        for r in self.rings:
            if r.name == ring:
                return r
        msg = f"no ring named {ring!r}; rings are {[r.name for r in self.rings]}"
        raise CameraError(msg)

    def cameras(self):
        """Every view's :class:`Camera`, ring by ring: a list of ``(ring_index, view_index, Camera)``."""
        out = []
        for ring_index, ring in enumerate(self.rings):
            for i in range(ring.n_views):
                R, t = self.view_pose(ring, i)
                cam = Camera(K=self.K, R=R, t=t, distortion=self.distortion, width=self.width, height=self.height)
                out.append((ring_index, i, cam))
        return out

    def to_dict(self):
        return {
            "format": RIG_FORMAT,
            "version": FILE_VERSION,
            "K": self.K.tolist(),
            "distortion": self.distortion.tolist(),
            "width": self.width,
            "height": self.height,
            "turntable_axis": {"point": self.axis_point.tolist(), "direction": self.axis_direction.tolist()},
            "rings": [r.to_dict() for r in self.rings],
        }

    @classmethod
    def from_dict(cls, data):
        axis = data.get("turntable_axis", {})
        return cls(
            K=data["K"],
            distortion=data.get("distortion", np.zeros(5)),
            width=data.get("width"),
            height=data.get("height"),
            axis_point=axis.get("point", [0.0, 0.0, 0.0]),
            axis_direction=axis.get("direction", [0.0, 1.0, 0.0]),
            rings=[Ring.from_dict(r) for r in data["rings"]],
        )

    def save(self, path):
        write_json(path, self.to_dict(), indent=2)

    @classmethod
    def load(cls, path):
        """A ``rig.json`` (format ``thermocarve.rig``, version 1); errors name the file and field."""
        data = _load_json(path, RIG_FORMAT)
        for key in ("K", "rings"):
            _field(data, key, path)
        if not isinstance(data["rings"], list) or not all(isinstance(r, dict) for r in data["rings"]):
            msg = f"{path}: field 'rings' must be a list of rings (objects)"
            raise CameraError(msg)
        if not isinstance(data.get("turntable_axis", {}), dict):
            msg = f"{path}: field 'turntable_axis' must be an object with 'point' and 'direction'"
            raise CameraError(msg)
        try:
            return cls.from_dict(data)
        except (KeyError, ValueError, TypeError) as exc:
            msg = f"{path}: not a valid rig file: {exc}"
            raise CameraError(msg) from exc

    @property
    def intrinsics(self):
        """The rig camera's :class:`Intrinsics` (thermal)."""
        return Intrinsics("thermal", self.width, self.height, self.K, self.distortion)
