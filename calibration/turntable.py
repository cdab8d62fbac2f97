"""The turntable: its axis from target poses at known steps, every pose refined jointly
under that constraint (one ring, or a further ring sharing a rig's axis)."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from scipy.optimize import least_squares

from ..camera import Ring, TurntableRig, axis_angle_matrix
from ..errors import CalibrationError
from ..jsonio import write_json
from ..threads import ordered_imap
from .detect import detect_target
from .target import Detection

__all__ = ["calibrate_turntable", "symmetric_labellings", "shared_axis", "rig_with_ring", "save_rig"]


def symmetric_labellings(spec, object_points):
    """The object points of one detection under each numbering that the target's own
    symmetry allows (the first is the detection's): a half turn of a symmetric planar
    grid (a chessboard with cols + rows even, a symmetric circle grid, a net), quarter
    turns as well when it is square, the three-fold turn about a three-faced box's
    diagonal."""
    out = [object_points]
    if spec.is_box:
        if spec.faces == 3:
            out += [np.roll(object_points, k, axis=1) for k in (1, 2)]
        return out
    symmetric = spec.kind in ("circles", "net") or (spec.kind == "chessboard" and (spec.cols + spec.rows) % 2 == 0)
    if symmetric:
        far = np.array([(spec.cols - 1) * spec.size, (spec.rows - 1) * spec.size])
        turned = object_points.copy()
        turned[:, :2] = far - object_points[:, :2]
        out.append(turned)
        if spec.cols == spec.rows:  # a square grid: quarter turns as well
            for q in (object_points, turned):
                quarter = q.copy()
                quarter[:, 0], quarter[:, 1] = q[:, 1], far[0] - q[:, 0]
                out.append(quarter)
    return out


def _rot(rvec):
    return cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0]


def calibrate_turntable(images, steps, spec, K, distortion, *, names=None, axis=None):
    """Turntable axis and poses from target images at known turntable angles.

    Parameters
    ----------
    images : the target on the turntable, seen by the fixed camera.
    steps : turntable angle of each image, degrees (e.g. ``[0, 20, 40, 60]``).
    K, distortion : the camera's intrinsics (from :func:`calibrate`).
    axis : ``(direction, point)`` of an axis already known in the world frame (a rig's
        first ring): only this camera's pose is fitted, so that a further ring (an
        inclined one from a robot arm) shares the rig's axis and world. The target must
        have stayed where it was on the turntable.

    Returns
    -------
    dict: ``axis_direction`` and ``axis_point`` in the world frame, which is the target's
    frame with the turntable at angle 0; ``R``/``t``, the camera's pose in it (world ->
    camera; view i sees the target turned by ``steps[i]`` about the axis, as
    :class:`~thermocarve.camera.TurntableRig` models a ring with ``start_deg`` 0);
    ``rms`` (px) of the joint fit, the images used and their angles. The fit is robust
    (soft-L1 loss, 0.3 px scale): a few poorly measured points (a steep face of a box)
    do not pull the axis.
    """


    images = list(images)
    steps = np.asarray(steps, dtype=float)
    if len(images) != len(steps):
        msg = f"{len(images)} images but {len(steps)} turntable angles"
        raise CalibrationError(msg)
    K = np.asarray(K, dtype=float)
    dist = np.asarray(distortion, dtype=float).ravel()
    names = list(names) if names is not None else [f"image-{i}" for i in range(len(images))]
    dets, angles, used = [], [], []
    # side by side, in order (OpenCV's detectors run without Python's lock)
    for name, d, a in zip(names, ordered_imap(lambda im: detect_target(im, spec), images), steps):
        if d is not None:
            dets.append(d)
            angles.append(float(a))
            used.append(name)
    need = 1 if axis is not None else 2
    if len(dets) < need:
        msg = (f"the turntable needs the target in at least {need} image(s)" + ("" if axis is not None else " at different angles")
               + f"; found in {len(dets)}")
        raise CalibrationError(msg)

    def pose(obj, img):
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:
            msg = "a target pose could not be estimated"
            raise CalibrationError(msg)
        return _rot(rvec), tvec.ravel()

    def turn(direction, centre, a_deg):
        Q = axis_angle_matrix(direction, np.deg2rad(a_deg))
        return Q, centre - Q @ centre

    def project_all(Rc, tc, direction, centre, which):
        res = []
        for d, a in zip(which, angles):
            Q, q = turn(direction, centre, a)
            Ri, ti = Rc @ Q, Rc @ q + tc
            proj, _ = cv2.projectPoints(d.object_points, cv2.Rodrigues(Ri)[0], ti, K, dist)
            res.append((proj.reshape(-1, 2) - d.image_points).ravel())
        return np.concatenate(res)

    def choose_numbering(first_pose):
        # a symmetric target may be numbered from another corner in some image: keep the
        # numbering whose rotation from the first image is the turntable's turn
        poses = [first_pose]
        for k in range(1, len(dets)):
            turn_deg = abs((angles[k] - angles[0] + 180.0) % 360.0 - 180.0)
            best = None
            for obj in symmetric_labellings(spec, dets[k].object_points):
                Rk, tk = pose(obj, dets[k].image_points)
                ang = np.degrees(np.arccos(np.clip((np.trace(Rk @ first_pose[0].T) - 1.0) / 2.0, -1.0, 1.0)))
                if best is None or abs(ang - turn_deg) < best[0]:
                    best = (abs(ang - turn_deg), obj, (Rk, tk))
            dets[k] = Detection(dets[k].image_points, best[1], dets[k].inverted, dets[k].extra)
            poses.append(best[2])
        return poses

    if axis is not None:
        a_w = np.asarray(axis[0], dtype=float)
        a_w = a_w / np.linalg.norm(a_w)
        c_w = np.asarray(axis[1], dtype=float)
        best = None
        first = dets[0]
        for obj in symmetric_labellings(spec, first.object_points):
            dets[0] = Detection(first.image_points, obj, first.inverted, first.extra)
            R0, t0 = pose(obj, first.image_points)
            choose_numbering((R0, t0))
            Q0, q0 = turn(a_w, c_w, angles[0])
            p0 = np.concatenate([cv2.Rodrigues(R0 @ Q0)[0].ravel(), R0 @ q0 + t0])
            fit = least_squares(lambda p: project_all(_rot(p[:3]), p[3:6], a_w, c_w, dets), p0, method="trf", loss="soft_l1", f_scale=0.3, x_scale="jac")
            if best is None or fit.cost < best[0].cost:
                best = (fit, list(dets))
        fit, dets[:] = best
        Rc, tc, direction, centre = _rot(fit.x[:3]), fit.x[3:6], a_w, c_w
    else:
        poses = choose_numbering(pose(dets[0].object_points, dets[0].image_points))
        R0, t0 = poses[0]
        # axis direction (camera frame) from the relative rotations, sign-aligned with the steps
        axes = []
        for (Ri, _), a in zip(poses[1:], angles[1:]):
            rv, _ = cv2.Rodrigues(Ri @ R0.T)
            rv = rv.ravel()
            ang = np.linalg.norm(rv)
            if ang < 1e-6:
                continue
            delta = (a - angles[0] + 180.0) % 360.0 - 180.0
            axes.append(rv / ang * (1.0 if delta > 0 else -1.0))  # Rodrigues' angle is in [0, pi]
        if not axes:
            msg = "the images show the target at one turntable angle only"
            raise CalibrationError(msg)
        a_cam = np.mean(axes, axis=0)
        a_cam /= np.linalg.norm(a_cam)
        # axis point (camera frame): X_i = Q_i (X_0 - c) + c  =>  (I - Q_i) c = t_i - Q_i t_0
        A, b = [], []
        for (_, ti), a in zip(poses[1:], angles[1:]):
            Q = axis_angle_matrix(a_cam, np.deg2rad(a - angles[0]))
            A.append(np.eye(3) - Q)
            b.append(ti - Q @ t0)
        c_cam, *_ = np.linalg.lstsq(np.vstack(A), np.concatenate(b), rcond=None)
        # the target's frame in the first image; the axis is the same line in the world frame
        # (the target at angle 0), which that image's angle turns about it
        a_w = R0.T @ a_cam
        c_w = R0.T @ (c_cam - t0)
        c_w = c_w - a_w * (c_w @ a_w)
        Q0, q0 = turn(a_w, c_w, angles[0])
        Rc0, tc0 = R0 @ Q0, R0 @ q0 + t0  # x = R0 (Q0 X + q0) + t0

        def unpack(p):
            theta, phi = p[6], p[7]
            direction = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
            return _rot(p[:3]), p[3:6], direction, p[8:11]

        theta0 = np.arccos(np.clip(a_w[2], -1, 1))
        phi0 = np.arctan2(a_w[1], a_w[0])
        p0 = np.concatenate([cv2.Rodrigues(Rc0)[0].ravel(), tc0, [theta0, phi0], c_w])
        fit = least_squares(lambda p: project_all(*unpack(p), dets), p0, method="trf", loss="soft_l1", f_scale=0.3, x_scale="jac")
        Rc, tc, direction, centre = unpack(fit.x)
        centre = centre - direction * (centre @ direction)  # the axis point nearest the world origin
    r = project_all(Rc, tc, direction, centre, dets).reshape(-1, 2)
    return {
        "axis_direction": np.asarray(direction).tolist(),
        "axis_point": np.asarray(centre).tolist(),
        "R": Rc.tolist(),
        "t": np.asarray(tc).tolist(),
        "rms": float(np.sqrt(np.mean(np.sum(r**2, axis=1)))),
        "images_used": used,
        "angles_deg": angles,
        "axis_fixed": axis is not None,
    }


def shared_axis(rig, ring_name):
    """``(direction, point)`` of ``rig``'s axis for a further ring ``ring_name`` (the
    rings of one rig share its axis and world: the target left where it was), or
    ``None`` when there is no rig or it holds only that ring."""
    if rig is None or not any(r.name != ring_name for r in rig.rings):
        return None
    return rig.axis_direction, rig.axis_point


def rig_with_ring(fit, intrinsics, *, ring_name, n_views, step_deg, rig=None):
    """The :class:`~thermocarve.camera.TurntableRig` with ring ``ring_name`` from a
    :func:`calibrate_turntable` ``fit``, added to (or replacing the ring of that name in)
    ``rig``. The rings of one rig share one camera: a rig calibrated with other
    intrinsics is refused."""
    if rig is not None and not np.allclose(rig.K, np.asarray(intrinsics.K, dtype=float), rtol=1e-6, atol=1e-9):
        msg = "the rig was calibrated with other intrinsics than this camera: the rings of one rig share one camera"
        raise CalibrationError(msg)
    ring = Ring(ring_name, np.array(fit["R"]), np.array(fit["t"]), n_views=n_views, step_deg=step_deg, start_deg=0.0)
    rings = [ring] if rig is None else [r for r in rig.rings if r.name != ring_name] + [ring]
    return TurntableRig(K=intrinsics.K, distortion=intrinsics.distortion, width=intrinsics.width, height=intrinsics.height,
                        axis_point=fit["axis_point"], axis_direction=fit["axis_direction"], rings=rings)


def save_rig(path, rig, fit, ring_name):
    """Write ``rig`` to ``path`` (``rig.json``) with each ring's fit under
    ``turntable_fit``: the fits of the file's other rings are kept."""
    path = Path(path)
    fits = {}
    if path.exists():
        with open(path, encoding="utf-8") as fh:
            fits = json.load(fh).get("turntable_fit", {})
        if "rms" in fits:  # a file written by an earlier version: one ring's fit
            fits = {}
    fits[ring_name] = {k: fit[k] for k in ("rms", "images_used", "angles_deg", "axis_fixed")}
    data = rig.to_dict()
    data["turntable_fit"] = {name: fits[name] for name in (r.name for r in rig.rings) if name in fits}
    write_json(path, data)
    return path
