"""A capture session: turn, confirm, settle, grab, write, journal; at the end a scan.

For each view: the turntable turns to the view's angle and confirms it, the session
waits ``settle`` seconds, the camera grabs, the frame is written under a temporary name,
flushed to disk and renamed (so a file under its final name is always whole), and one
line is appended to the journal ``capture.jsonl`` (flushed to disk: view, commanded and
reported angle, UTC and seconds from the first shot, camera, file, SHA-256). Killed at
any moment, a session loses at most the frame in flight; ``resume=True`` continues from
the journal with no view lost or taken twice. At the end ``scan.json`` is written (the
rig's poses, the capture times, the ambient from the frames' background), ready for
``thermocarve reconstruct``.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from datetime import datetime, timezone
from pathlib import Path

import cv2
import numpy as np

from ..errors import DeviceError, InputError
from ..images import background_temperature
from ..jsonio import dumps
from ..outputs import write_bytes_atomic
from ..scan import Scan, View, save_scan
from .turntable import Turntable

__all__ = ["capture", "read_journal", "encode_frame", "write_capture_scan", "JOURNAL"]

JOURNAL = "capture.jsonl"


def encode_frame(frame):
    """A frame (H, W) °C as the bytes of a float32 TIFF."""
    ok, buf = cv2.imencode(".tiff", np.ascontiguousarray(frame, dtype=np.float32))
    if not ok:
        msg = "OpenCV could not encode the frame as TIFF"
        raise OSError(msg)
    return buf.tobytes()


def read_journal(path):
    """The journal's complete lines (a line cut short by a kill is left out)."""
    path = Path(path)
    if not path.exists():
        return []
    out = []
    for raw in path.read_bytes().split(b"\n"):
        if not raw.strip():
            continue
        try:
            out.append(json.loads(raw))
        except json.JSONDecodeError:
            continue  # the last line, cut short
    return out


def capture(out_dir, *, rig, turntable, camera, ring=0, views=None, step_deg=None, settle=0.0, resume=False, name=None, progress=None,
            clock=time.monotonic, wait=time.sleep):
    """Capture one ring of views into ``out_dir`` and write its ``scan.json``.

    Parameters
    ----------
    rig : :class:`~thermocarve.camera.TurntableRig` (from ``calibrate-turntable``, or the
        simulator's): the camera's intrinsics and the ring's poses; with several cameras a
        list, one rig each, all in one world (calibrated against the same target placement).
    turntable : a :class:`~thermocarve.acquisition.turntable.Turntable`.
    camera : a :class:`~thermocarve.acquisition.cameras.ThermalCamera`, or a list: every
        camera shoots at every position, so N cameras placed around the table need only
        1/N of the turn (and 1/N of the time the part cools).
    views, step_deg : how many positions (default the ring's views, divided among the
        cameras) and the step between them (default the ring's step, or 360 / views).
    settle : seconds between the confirmed position and the grab (the table stops shaking).
    resume : continue the journal of an interrupted session.

    Returns
    -------
    Path of ``scan.json``.
    """
    if not isinstance(turntable, Turntable):
        msg = f"turntable must be a Turntable driver, got {type(turntable).__name__}"
        raise InputError(msg)
    cameras = list(camera) if isinstance(camera, (list, tuple)) else [camera]
    rigs = list(rig) if isinstance(rig, (list, tuple)) else [rig]
    if len(rigs) != len(cameras):
        msg = f"{len(cameras)} cameras but {len(rigs)} rigs: each camera needs its own calibration"
        raise InputError(msg)
    ring_spec = rigs[0].rings[ring]
    if views is not None:
        n = int(views)
        step = float(step_deg) if step_deg is not None else 360.0 / n
    else:
        n = -(-ring_spec.n_views // len(cameras))
        step = float(step_deg) if step_deg is not None else ring_spec.step_deg
    if n < 1 or not step > 0 or not settle >= 0:
        msg = f"a capture needs at least one view, a positive step and a non-negative settle time (got {n}, {step}, {settle})"
        raise InputError(msg)
    out = Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    journal_path = out / JOURNAL
    done = {}
    if journal_path.exists():
        if not resume:
            msg = f"{out} holds a capture already ({JOURNAL}): give resume to continue it, or another folder"
            raise InputError(msg)
        for entry in read_journal(journal_path):
            file = out / entry["file"]
            if file.is_file() and hashlib.sha256(file.read_bytes()).hexdigest() == entry["sha256"]:
                done[entry["view"]] = entry
    for stale in (out / "frames").glob(".*.tmp"):
        stale.unlink()  # a frame in flight when the last session was killed
    start_utc = next(iter(done.values()))["start_utc"] if done else datetime.now(timezone.utc).isoformat(timespec="microseconds")
    for cam in cameras:
        cam.open()
    turntable.connect()
    single = len(cameras) == 1

    def view_id(c, k):
        return f"r{ring}-{k:02d}" if single else f"c{c}-{k:02d}"

    try:
        if not done:
            turntable.zero()
        with open(journal_path, "a", encoding="utf-8") as journal:
            for k in range(n):
                if all(view_id(c, k) in done for c in range(len(cameras))):
                    continue
                angle = ring_spec.start_deg + k * step
                reported = turntable.goto(angle)
                if settle:
                    wait(settle)
                for c, cam in enumerate(cameras):
                    vid = view_id(c, k)
                    if vid in done:
                        continue
                    grab = cam.grab()
                    data = encode_frame(grab.temperature)
                    rel = f"frames/{vid}.tiff"
                    write_bytes_atomic(out / rel, data)
                    first = _earliest([e["time_utc"] for e in done.values()] + [grab.time_utc])
                    entry = {"view": vid, "index": k, "ring": ring, "camera_index": c, "angle_deg": angle, "reported_deg": float(reported),
                             "time_utc": grab.time_utc, "time_s": _seconds_between(first, grab.time_utc), "camera": cam.name, "file": rel,
                             "sha256": hashlib.sha256(data).hexdigest(), "start_utc": start_utc, "ambient_c": background_temperature(grab.temperature),
                             "shape": list(grab.temperature.shape)}
                    journal.write(dumps(entry) + "\n")
                    journal.flush()
                    os.fsync(journal.fileno())
                    done[vid] = entry
                if progress is not None:
                    progress(k + 1, n)
    except KeyboardInterrupt:
        turntable.stop()
        raise
    except DeviceError:
        turntable.stop()
        raise
    finally:
        turntable.close()
        for cam in cameras:
            cam.close()
    return write_capture_scan(out, rigs, ring, done, name)


def _earliest(stamps):
    """The earliest of ISO 8601 time stamps (compared as times, whatever their zones)."""
    return min(stamps, key=datetime.fromisoformat)


def _seconds_between(a, b):
    return (datetime.fromisoformat(b) - datetime.fromisoformat(a)).total_seconds()


def write_capture_scan(out, rig, ring, done, name, times=None):
    """``scan.json`` of the journal's entries (``rig``: one rig, or one per camera);
    ``times`` (seconds from the first view, by view id) where the frames' own clock is not
    UTC (a simulated stream)."""
    rigs = list(rig) if isinstance(rig, (list, tuple)) else [rig]
    entries = sorted(done.values(), key=lambda e: (e["index"], e.get("camera_index", 0)))
    first = _earliest([e["time_utc"] for e in entries])
    cameras, views = {}, []
    for e in entries:
        c = e.get("camera_index", 0)
        key = "ir" if len(rigs) == 1 else f"ir{c}"
        height, width = e["shape"]
        r = rigs[c]
        if key not in cameras:
            if r.width is not None and (width, height) != (r.width, r.height):
                msg = f"camera {c}'s frames are {width}x{height} but its rig was calibrated for {r.width}x{r.height}"
                raise InputError(msg)
            intr = r.intrinsics
            intr.width, intr.height = width, height
            cameras[key] = intr
        R, t = r.pose_at(r.rings[ring], e["reported_deg"])
        when = times[e["view"]] if times else _seconds_between(first, e["time_utc"])
        views.append(View(e["view"], e["file"], key, R, t, when, ring if len(rigs) == 1 else c, None))
    ambient = float(np.median([e["ambient_c"] for e in entries]))
    main = rigs[0]
    scan = Scan(
        name=name or out.name,
        cameras=cameras,
        views=views,
        root=out,
        environment={"ambient": ambient, "reflected": ambient, "emissivity": 0.95},
        rig={"turntable_axis": {"point": main.axis_point.tolist(), "direction": main.axis_direction.tolist()},
             "rings": [r.to_dict() for rr in rigs for r in rr.rings]},
        extra={"capture": {"start_utc": first, "journal": JOURNAL, "views": len(entries), "cameras": len(rigs), "ambient_from": "the frames' background"}},
    )
    return save_scan(scan, out)
