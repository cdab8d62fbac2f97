"""Continuous rotation: the table turns at a constant speed while the camera streams;
each frame's angle comes from its time and the table's reported positions (interpolated
between the reports that bracket it), and the frames nearest the wanted angles (or all
of them) become views. This is the hardware route against cooling: no stop and settle
at every view.
"""
from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..images import background_temperature
from ..jsonio import dumps
from ..outputs import write_bytes_atomic
from .capture import JOURNAL, encode_frame, write_capture_scan

__all__ = ["VirtualClock", "angles_at", "pick_views", "capture_continuous"]


class VirtualClock:
    """A clock that moves only when told to (simulated streams): call it for the time."""

    def __init__(self, start=0.0):
        self.t = float(start)

    def __call__(self):
        return self.t

    def advance_to(self, t):
        self.t = max(self.t, float(t))


def angles_at(times, sample_times, sample_angles):
    """Angles (deg) at ``times`` from the table's reported ``(sample_times,
    sample_angles)``: linear between the reports that bracket each time, the end
    segments' speed beyond them."""
    st = np.asarray(sample_times, dtype=float)
    sa = np.asarray(sample_angles, dtype=float)
    t = np.asarray(times, dtype=float)
    if len(st) < 2:
        msg = "the angle of a frame needs at least two position reports"
        raise InputError(msg)
    out = np.interp(t, st, sa)
    lo, hi = t < st[0], t > st[-1]
    out[lo] = sa[0] + (t[lo] - st[0]) * (sa[1] - sa[0]) / max(st[1] - st[0], 1e-12)
    out[hi] = sa[-1] + (t[hi] - st[-1]) * (sa[-1] - sa[-2]) / max(st[-1] - st[-2], 1e-12)
    return out


def pick_views(frame_angles, wanted):
    """For each wanted angle, the index of the frame nearest it (angles in degrees, not
    wrapped: a second turn's frames are nearest the wanted angles + 360)."""
    fa = np.asarray(frame_angles, dtype=float)
    return [int(np.argmin(np.abs(fa - w))) for w in wanted]


def capture_continuous(out_dir, *, rig, turntable, camera, views=18, speed_deg_s=20.0, turns=1, keep="views", ring=0, name=None, progress=None):
    """Turn the table ``turns`` times at ``speed_deg_s`` while ``camera`` streams; write
    the views (``keep="views"``: the frame nearest each of ``views`` angles a turn;
    ``"all"``: every frame) with the angle estimated for each, and ``scan.json``.

    ``turntable`` must offer ``start_rotation(delta, speed)``, ``moving()`` and
    ``position()`` during the motion; ``camera.grab()`` blocks until the next frame of the
    stream (its ``time_monotonic`` is the exposure time on the table's clock).
    Returns the path of ``scan.json``.
    """
    if keep not in ("views", "all"):
        msg = f"keep must be 'views' or 'all', got {keep!r}"
        raise InputError(msg)
    if not speed_deg_s > 0 or views < 1 or turns < 1:
        msg = "a continuous capture needs a positive speed, at least one view and one turn"
        raise InputError(msg)
    out = Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    total = 360.0 * turns
    camera.open()
    turntable.connect()
    clock = getattr(turntable, "clock", time.monotonic)
    frames, samples = [], []
    try:
        turntable.zero()
        samples.append((clock(), turntable.position()))
        # a little beyond the last wanted angle: a frame on both sides of it
        step = 360.0 / views
        turntable.start_rotation(total - step + 2.0 * step, speed_deg_s)
        while turntable.moving():
            grab = camera.grab()
            frames.append(grab)
            samples.append((clock(), turntable.position()))
            if progress is not None:
                progress(min(int(samples[-1][1]), int(total)), int(total))
    finally:
        turntable.close()
        camera.close()
    times = np.array([f.time_monotonic for f in frames])
    st, sa = zip(*samples)
    est = angles_at(times, st, sa)
    wanted = [k * step for k in range(views * turns)]
    chosen = pick_views(est, wanted) if keep == "views" else list(range(len(frames)))
    done = {}
    t0 = times[chosen[0]] if chosen else 0.0
    with open(out / JOURNAL, "w", encoding="utf-8") as journal:
        for k, i in enumerate(chosen):
            view_id = f"r{ring}-{k:03d}" if keep == "all" else f"r{ring}-{k:02d}"
            data = encode_frame(frames[i].temperature)
            rel = f"frames/{view_id}.tiff"
            write_bytes_atomic(out / rel, data)
            entry = {"view": view_id, "index": k, "ring": ring, "angle_deg": wanted[k] if keep == "views" else float(est[i]),
                     "reported_deg": float(est[i]), "time_utc": frames[i].time_utc, "time_s": float(times[i] - t0), "camera": camera.name,
                     "file": rel, "sha256": hashlib.sha256(data).hexdigest(), "frame": int(i), "continuous": True,
                     "ambient_c": background_temperature(frames[i].temperature), "shape": list(frames[i].temperature.shape),
                     "true_deg": frames[i].metadata.get("angle_deg")}
            journal.write(dumps(entry) + "\n")
            journal.flush()
            os.fsync(journal.fileno())
            done[view_id] = entry
    return write_capture_scan(out, rig, ring, done, name, times={e["view"]: e["time_s"] for e in done.values()})
