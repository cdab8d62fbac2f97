"""Infrared cameras: one small interface (open, grab one radiometric frame as °C with its
metadata and capture time, close), a camera that watches the folder a vendor's software
saves into, a replay of a recorded folder, and a simulated camera that renders the
simulator's part at the turntable's current angle (so that a capture runs end to end
without hardware)."""
from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import cv2
import numpy as np

from ..camera import Camera as PinholeCamera
from ..errors import DeviceError, InputError, ReadError
from ..readers.flir_sequence import read_seq
from ..readers.formats import extensions
from ..readers.thermal_frames import read_thermal
from ..simulation.scan_simulator import SimulationSettings, make_object, render_frame, simulated_rig

__all__ = ["Grab", "ThermalCamera", "SimulatedCamera", "FolderCamera", "ReplayCamera", "UvcCamera", "open_camera", "y16_to_celsius", "split_frame_to_celsius"]


@dataclass
class Grab:
    """One frame: ``temperature`` (H, W) float32 °C, when it was taken (UTC, and the
    monotonic clock for intervals), and what the camera or file said about it."""

    temperature: np.ndarray
    time_utc: str
    time_monotonic: float
    metadata: dict = field(default_factory=dict)


def _now():
    return datetime.now(timezone.utc).isoformat(timespec="microseconds"), time.monotonic()


class ThermalCamera(ABC):
    """The interface every camera has."""

    name = "camera"

    def open(self):
        return self

    @abstractmethod
    def grab(self):
        """One radiometric frame (:class:`Grab`)."""

    def close(self):  # noqa: B027 - nothing to release unless the camera holds a device
        """Release the camera."""

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc):
        self.close()


class SimulatedCamera(ThermalCamera):
    """Renders a known object (the simulator's ``cup``, ``sphere``, ...) from ring
    ``ring`` of ``rig`` with the table where ``turntable`` says it is, with Gaussian
    sensor noise of ``noise`` °C."""

    name = "simulated camera"

    def __init__(self, turntable, *, kind="cup", rig=None, ring=0, noise=0.1, seed=0, settings=None, defect=None, fps=None, clock=None):
        self.turntable = turntable
        self.object = make_object(kind, defect=defect)
        settings = settings or SimulationSettings()
        default, self.part_to_world = simulated_rig(self.object, settings)
        self.rig = rig or default
        self.ring = self.rig.rings[ring]
        self.width, self.height = self.rig.width, self.rig.height
        self.noise = float(noise)
        self.ambient = settings.ambient
        self._rng = np.random.default_rng(seed)
        # a stream: each grab waits for the next frame of a camera running at ``fps``, on
        # ``clock`` (a VirtualClock in simulations: the wait moves it on)
        self.fps, self.clock = fps, clock
        self._next = None

    def grab(self):
        if self.fps:
            now = self.clock()
            self._next = now if self._next is None else max(self._next + 1.0 / self.fps, now)
            self.clock.advance_to(self._next)
        exposure = self.clock() if self.clock is not None else None
        true_angle = getattr(self.turntable, "angle_at", None)
        angle = true_angle(exposure) if (true_angle is not None and exposure is not None) else self.turntable.position()
        R, t = self.rig.pose_at(self.ring, angle)
        cam = PinholeCamera(K=self.rig.K, R=R, t=t, distortion=self.rig.distortion, width=self.width, height=self.height)
        frame, _ = render_frame(self.object, cam, self.part_to_world, ambient=self.ambient)
        if self.noise > 0:
            frame = frame + self._rng.normal(0.0, self.noise, frame.shape)
        utc, mono = _now()
        if exposure is not None:
            mono = exposure
        return Grab(frame.astype(np.float32), utc, mono, {"camera": self.name, "angle_deg": angle})


class FolderCamera(ThermalCamera):
    """The folder a vendor's software (FLIR Tools / ResearchIR, Optris PIX Connect, ...)
    saves radiometric files into: each grab waits for the next new file that is complete
    (its size steady over ``stable_s`` and readable by ThermoCarve's readers), at most
    ``timeout`` seconds. Files there before :meth:`open` are not taken."""

    name = "folder camera"

    def __init__(self, folder, *, timeout=60.0, stable_s=0.2, poll_s=0.05, clock=time.monotonic, wait=time.sleep):
        self.folder = Path(folder)
        self.timeout, self.stable_s, self.poll_s = float(timeout), float(stable_s), float(poll_s)
        self._clock, self._wait = clock, wait
        self._seen = set()

    def _files(self):
        known = set(extensions("thermal"))
        return sorted(p for p in self.folder.iterdir() if p.is_file() and p.suffix.lower() in known)

    def open(self):
        if not self.folder.is_dir():
            msg = f"folder camera: {self.folder} is not a folder"
            raise InputError(msg)
        self._seen = set(self._files())
        return self

    def grab(self):
        deadline = self._clock() + self.timeout
        sizes = {}
        while self._clock() <= deadline:
            for path in self._files():
                if path in self._seen:
                    continue
                size = path.stat().st_size
                first = sizes.setdefault(path, (size, self._clock()))
                if first[0] != size:
                    sizes[path] = (size, self._clock())  # still being written
                    continue
                if self._clock() - first[1] < self.stable_s:
                    continue
                try:
                    frame = read_thermal(path)
                except ReadError:
                    continue  # not complete yet (or not a frame): looked at again
                self._seen.add(path)
                utc, mono = _now()
                meta = {k: v for k, v in frame.metadata.items() if k != "raw"}
                return Grab(np.asarray(frame.temperature, dtype=np.float32), meta.get("capture_time", utc), mono, {"source": str(path), **meta})
            self._wait(self.poll_s)
        msg = f"folder camera: no new complete frame in {self.folder} within {self.timeout:g} s"
        raise DeviceError(msg)


class ReplayCamera(ThermalCamera):
    """The frames of a recorded folder (in name order) or of a FLIR ``.seq``/``.csq`` sequence (in
    its order, with its capture times), one a grab."""

    name = "replay camera"

    def __init__(self, source):
        self.source = Path(source)
        self._queue = []

    def open(self):
        known = set(extensions("thermal"))
        if self.source.is_file() and self.source.suffix.lower() in (".seq", ".csq"):
            seq = read_seq(self.source)
            self._queue = [(frame, meta) for frame, meta in zip(seq.temperatures, seq.metadata)]
        elif self.source.is_dir():
            self._queue = sorted(p for p in self.source.iterdir() if p.is_file() and p.suffix.lower() in known)
        else:
            msg = f"replay camera: {self.source} is neither a folder of frames nor a .seq sequence"
            raise InputError(msg)
        return self

    def grab(self):
        if not self._queue:
            msg = f"replay camera: no frame left in {self.source}"
            raise DeviceError(msg)
        item = self._queue.pop(0)
        utc, mono = _now()
        if isinstance(item, tuple):
            frame, meta = item
            meta = {k: v for k, v in meta.items() if k != "radiometric"}
            return Grab(np.asarray(frame, dtype=np.float32), meta.get("capture_time", utc), mono, {"source": str(self.source), **meta})
        frame = read_thermal(item)
        meta = {k: v for k, v in frame.metadata.items() if k != "raw"}
        return Grab(np.asarray(frame.temperature, dtype=np.float32), meta.get("capture_time", utc), mono, {"source": str(item), **meta})


def y16_to_celsius(frame, *, scale=0.01, offset=-273.15):
    """A radiometric Y16 frame (uint16) to °C: a Lepton 3.5 on a PureThermal board in
    radiometric (TLinear) mode sends centikelvin, ``T = counts * 0.01 - 273.15``."""
    counts = np.asarray(frame)
    if counts.dtype != np.uint16 or counts.ndim != 2:
        msg = f"a Y16 frame is (H, W) uint16, got {counts.dtype} {counts.shape}"
        raise DeviceError(msg)
    return (counts.astype(np.float64) * scale + offset).astype(np.float32)


def split_frame_to_celsius(frame, *, scale=1.0 / 64.0, offset=-273.15):
    """The TC001 / P2 Pro style frame: the image half on top, the temperature half below
    as 16-bit words in units of 1/64 K (little-endian byte pairs, as the UVC stream
    delivers them: (2H, W, 2) uint8, or the raw (1, 2H*W*2) buffer with the height given
    by the array's own shape). Returns the bottom half as °C."""
    data = np.asarray(frame)
    if data.ndim != 3 or data.shape[2] != 2 or data.dtype != np.uint8 or data.shape[0] % 2:
        msg = f"a split frame is (2H, W, 2) uint8, got {data.dtype} {data.shape}"
        raise DeviceError(msg)
    half = data.shape[0] // 2
    words = data[half:].astype(np.uint16)
    counts = words[..., 0] | (words[..., 1] << 8)
    return (counts.astype(np.float64) * scale + offset).astype(np.float32)


class UvcCamera(ThermalCamera):
    """A radiometric UVC camera through OpenCV's V4L2 backend: ``mode="y16"`` for a
    Lepton on a PureThermal board (Y16 in centikelvin), ``mode="split"`` for TC001 /
    P2 Pro style cameras (image and temperature halves in one YUYV frame). RGB
    conversion is switched off so the 16-bit samples arrive as they are (OpenCV 4.11)."""

    name = "UVC camera"

    def __init__(self, index=0, *, mode="y16", width=None, height=None, capture_factory=None):
        if mode not in ("y16", "split"):
            msg = f"UVC mode must be 'y16' or 'split', got {mode!r}"
            raise InputError(msg)
        self.index, self.mode, self.width, self.height = index, mode, width, height
        self._factory = capture_factory or (lambda: cv2.VideoCapture(int(self.index), cv2.CAP_V4L2))
        self.cap = None

    def open(self):
        self.cap = self._factory()
        if self.cap is None or not self.cap.isOpened():
            msg = f"UVC camera {self.index}: cannot open it (is it plugged in, is /dev/video{self.index} readable?)"
            raise DeviceError(msg)
        if self.mode == "y16":
            self.cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"Y16 "))
        self.cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
        if self.width:
            self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
        if self.height:
            self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, 2 * self.height if self.mode == "split" else self.height)
        return self

    def grab(self):
        ok, frame = self.cap.read()
        if not ok or frame is None:
            msg = f"UVC camera {self.index}: no frame (unplugged, or another program holds it)"
            raise DeviceError(msg)
        utc, mono = _now()
        if self.mode == "y16":
            if frame.dtype == np.uint8 and frame.ndim == 2 and frame.shape[0] == 1 and self.width and self.height:
                frame = frame.view(np.uint16).reshape(self.height, self.width)  # a raw buffer: some OpenCV builds
            temp = y16_to_celsius(frame)
        else:
            temp = split_frame_to_celsius(frame)
        return Grab(temp, utc, mono, {"camera": self.name, "mode": self.mode})

    def close(self):
        if self.cap is not None:
            self.cap.release()
            self.cap = None


def open_camera(spec, *, turntable=None, rig=None):
    """A camera from a spec: ``simulated[:OBJECT]``, ``folder:DIR``, ``replay:DIR|FILE.seq``,
    ``uvc:N`` (Y16, a Lepton on PureThermal) or ``uvc-split:N`` (TC001 / P2 Pro)."""
    kind, _, arg = str(spec).partition(":")
    kind = kind.strip().lower()
    if kind == "simulated":
        if turntable is None:
            msg = "the simulated camera renders the part at the turntable's angle: it needs a turntable"
            raise InputError(msg)
        return SimulatedCamera(turntable, kind=arg or "cup", rig=rig)
    if kind in ("uvc", "uvc-split"):
        try:
            index = int(arg or 0)
        except ValueError as exc:
            msg = f"camera {spec!r}: the UVC device number, e.g. uvc:0"
            raise InputError(msg) from exc
        return UvcCamera(index, mode="y16" if kind == "uvc" else "split")
    if kind in ("folder", "replay"):
        if not arg:
            msg = f"camera {spec!r}: give the folder, e.g. {kind}:frames/"
            raise InputError(msg)
        return FolderCamera(arg) if kind == "folder" else ReplayCamera(arg)
    msg = f"camera {spec!r}: use simulated[:OBJECT], folder:DIR, replay:DIR|FILE.seq, uvc:N or uvc-split:N"
    raise InputError(msg)
