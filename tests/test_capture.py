"""Capture sessions: a simulated turntable and camera give the scan that the simulator
gives; a capture killed at any moment resumes with every view exactly once; the GRBL
driver drives a whole session; the folder camera takes only complete new files."""
import hashlib
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from thermocarve.acquisition.cameras import FolderCamera, SimulatedCamera
from thermocarve.acquisition.capture import capture, read_journal
from thermocarve.acquisition.grbl_emulator import GrblEmulator
from thermocarve.acquisition.turntable import GrblTurntable, SimulatedTurntable
from thermocarve.errors import DeviceError
from thermocarve.filters.carving import octree_carve
from thermocarve.filters.silhouettes import extract_silhouette
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan

SETTINGS = SimulationSettings(size=(160, 120), rings=[RingSpec(0.0, 340.0, 12)], noise=0.1)


def _occupancy(scan, bounds):
    masks = [extract_silhouette(scan.frame(v), method="threshold", ambient=22.0, margin=2.0)[0] for v in scan.views]
    return octree_carve(masks, [scan.camera(v) for v in scan.views], bounds, max_level=6).full_occupancy()


def test_a_simulated_capture_reconstructs_to_the_simulators_hull(tmp_path):
    table = SimulatedTurntable()
    camera = SimulatedCamera(table, kind="sphere", settings=SETTINGS, seed=4)
    path = capture(tmp_path / "captured", rig=camera.rig, turntable=table, camera=camera)
    captured = load_scan(path)
    assert [v.id for v in captured.views] == [f"r0-{k:02d}" for k in range(12)]
    assert table.moves == [30.0 * k for k in range(12)]
    assert captured.environment["ambient"] == pytest.approx(22.0, abs=0.05)  # the frames' background
    assert all(b >= a for a, b in zip([v.time for v in captured.views], [v.time for v in captured.views][1:]))
    simulate_scan(tmp_path / "simulated", kind="sphere", settings=SETTINGS)
    simulated = load_scan(tmp_path / "simulated")
    bounds = simulated.bounds
    a, b = _occupancy(captured, bounds), _occupancy(simulated, bounds)
    iou = (a & b).sum() / (a | b).sum()
    assert iou >= 0.99, iou


def test_a_capture_through_the_grbl_driver(tmp_path):
    with GrblEmulator(speed=200.0) as emu:
        table = GrblTurntable(emu.port, timeout=5.0, boot_time=0.5)
        camera = SimulatedCamera(table, kind="cylinder", settings=SimulationSettings(size=(80, 60), rings=[RingSpec(0.0, 340.0, 6)]))
        path = capture(tmp_path, rig=camera.rig, turntable=table, camera=camera)
        journal = read_journal(tmp_path / "capture.jsonl")
        assert [round(e["reported_deg"], 3) for e in journal] == [0.0, 60.0, 120.0, 180.0, 240.0, 300.0]
        assert emu.overflowed == 0  # never more than GRBL's 128-byte buffer in flight
        assert len(load_scan(path).views) == 6


def test_a_capture_that_cannot_turn_stops_and_keeps_what_it_has(tmp_path):
    with GrblEmulator(speed=200.0) as emu:
        table = GrblTurntable(emu.port, timeout=5.0, boot_time=0.5)
        camera = SimulatedCamera(table, kind="cylinder", settings=SimulationSettings(size=(80, 60), rings=[RingSpec(0.0, 340.0, 6)]))
        emu.when_moved(100.0, emu.hard_limit)  # between the second and the third view
        with pytest.raises(DeviceError, match="ALARM:1"):
            capture(tmp_path, rig=camera.rig, turntable=table, camera=camera)
    journal = read_journal(tmp_path / "capture.jsonl")
    assert [e["view"] for e in journal] == ["r0-00", "r0-01"]
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == ["r0-00.tiff", "r0-01.tiff"]
    with pytest.raises(ValueError, match="give resume"):
        capture(tmp_path, rig=camera.rig, turntable=SimulatedTurntable(), camera=camera)


def test_killed_at_random_moments_a_capture_resumes_with_every_view_once(tmp_path):
    import time

    rng = np.random.default_rng(2026)
    n = 24
    # the sphere: the quickest object to render (what is tested is the journal, not the part)
    command = [sys.executable, "-m", "thermocarve", "capture", "--turntable", "simulated", "--camera", "simulated:sphere", "--views", str(n)]
    # how long a whole capture takes here: the kills fall at random moments within it
    t = time.monotonic()
    subprocess.run([*command, str(tmp_path / "whole")], check=True, capture_output=True, timeout=300)
    whole = time.monotonic() - t
    partial = 0
    for run in range(20):
        out = tmp_path / f"run{run}"
        proc = subprocess.Popen([*command, str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            proc.wait(timeout=float(rng.uniform(0.3, 1.0)) * whole)
        except subprocess.TimeoutExpired:
            proc.kill()  # SIGKILL: no clean-up of any kind
            proc.wait()
        partial += 0 < len(read_journal(out / "capture.jsonl")) < n
        resumed = subprocess.run([*command, str(out), "--resume"], capture_output=True, text=True, timeout=300)
        assert resumed.returncode == 0, resumed.stderr
        journal = read_journal(out / "capture.jsonl")
        views = [e["view"] for e in journal]
        assert sorted(views) == [f"r0-{k:02d}" for k in range(n)], views  # every view, exactly once
        for e in journal:
            data = (out / e["file"]).read_bytes()
            assert hashlib.sha256(data).hexdigest() == e["sha256"]
            frame = cv2.imread(str(out / e["file"]), cv2.IMREAD_UNCHANGED)
            assert frame is not None and frame.shape == (240, 320)
        assert not list((out / "frames").glob(".*.tmp"))
        assert len(load_scan(out).views) == n
    assert partial >= 5  # the kills did land in the middle of captures


def test_the_folder_camera_takes_only_complete_new_files(tmp_path):
    clock = [0.0]
    writes = []

    def wait(seconds):  # the vendor's software writes while the camera waits
        clock[0] += seconds
        if writes:
            writes.pop(0)()

    old = tmp_path / "old.npy"
    np.save(old, np.full((4, 5), 30.0))
    camera = FolderCamera(tmp_path, timeout=5.0, stable_s=0.2, clock=lambda: clock[0], wait=wait).open()
    target = tmp_path / "new.npy"
    np.save(tmp_path / "full.npy", np.full((4, 5), 41.5))
    full = (tmp_path / "full.npy").read_bytes()
    (tmp_path / "full.npy").unlink()
    writes += [lambda: target.write_bytes(full[:40]), lambda: target.write_bytes(full[:90]), lambda: target.write_bytes(full)]
    grab = camera.grab()
    assert grab.metadata["source"] == str(target)
    assert np.allclose(grab.temperature, 41.5)
    with pytest.raises(DeviceError, match="no new complete frame"):
        camera.grab()  # the old file is never taken


def test_turntable_command(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "turntable", "simulated", "goto", "30"], capture_output=True, text=True)
    assert proc.returncode == 0 and "at 30.000°" in proc.stdout
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "turntable", "grbl:/dev/does-not-exist", "status"], capture_output=True, text=True)
    assert proc.returncode == 2 and "cannot open the port" in proc.stderr and "Traceback" not in proc.stderr
    status = subprocess.run([sys.executable, "-m", "thermocarve", "turntable", "simulated", "status"], capture_output=True, text=True)
    assert json.loads(status.stdout.split("\n", 1)[1])["position_deg"] == 0.0


def test_a_rig_json_and_its_frames_become_a_scan(tmp_path):
    # the simulator's frames, taken on its rig: imported through the rig file, every view
    # gets the rig's pose, the journal's capture time and the background's ambient
    simulate_scan(tmp_path / "sim", kind="sphere", settings=SimulationSettings(size=(80, 60), rings=[RingSpec(0.0, 340.0, 6)], noise=0.0))
    truth = json.loads((tmp_path / "sim" / "truth.json").read_text())
    from thermocarve.camera import TurntableRig

    rig = TurntableRig.from_dict(truth["rig"])
    rig.save(tmp_path / "rig.json")
    frames = tmp_path / "sim" / "frames"
    with open(frames / "capture.jsonl", "w") as fh:
        for k in range(6):
            fh.write(json.dumps({"file": f"frames/r0-{k:02d}.tiff", "time_s": 21.5 * k}) + "\n")
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "import-rig", "thermocarve", str(tmp_path / "rig.json"), "--images", str(frames),
                           "-o", str(tmp_path / "imported")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    imported, original = load_scan(tmp_path / "imported"), load_scan(tmp_path / "sim")
    assert [v.time for v in imported.views] == [21.5 * k for k in range(6)]
    assert imported.environment["ambient"] == pytest.approx(22.0, abs=1e-6)
    for a, b in zip(imported.views, original.views):
        assert np.allclose(a.R, b.R, atol=1e-9) and np.allclose(a.t, b.t, atol=1e-9)
        assert np.array_equal(imported.frame(a), original.frame(b))
    (frames / "capture.jsonl").unlink()
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "import-rig", "thermocarve", str(tmp_path / "rig.json"), "--images", str(frames),
                           "-o", str(tmp_path / "untimed")], capture_output=True, text=True)
    assert proc.returncode == 2 and "carry no capture times" in proc.stderr


def test_two_cameras_halve_the_turn_and_give_the_same_hull(tmp_path):
    # a second camera on the far side of the table (its rig: the first one's turned by
    # 180°): nine positions of 20° give the eighteen views of one full ring
    from thermocarve.camera import Ring, TurntableRig

    table = SimulatedTurntable()
    settings = SimulationSettings(size=(160, 120), rings=[RingSpec(0.0, 340.0, 18)], noise=0.1)
    near = SimulatedCamera(table, kind="sphere", settings=settings, seed=1)
    r0 = near.rig.rings[0]
    R, t = near.rig.pose_at(r0, 180.0)
    far_rig = TurntableRig(K=near.rig.K, distortion=near.rig.distortion, width=near.rig.width, height=near.rig.height,
                           axis_point=near.rig.axis_point, axis_direction=near.rig.axis_direction, rings=[Ring("far", R, t, 18, 20.0)])
    far = SimulatedCamera(table, kind="sphere", settings=settings, seed=2, rig=far_rig)
    path = capture(tmp_path / "two", rig=[near.rig, far_rig], turntable=table, camera=[near, far], views=9, step_deg=20.0)
    scan = load_scan(path)
    assert table.moves == [20.0 * k for k in range(9)]  # 160°: less than half a turn
    assert sorted(scan.cameras) == ["ir0", "ir1"] and len(scan.views) == 18
    simulate_scan(tmp_path / "one", kind="sphere", settings=settings)
    one = load_scan(tmp_path / "one")
    a, b = _occupancy(scan, one.bounds), _occupancy(one, one.bounds)
    assert (a & b).sum() / (a | b).sum() >= 0.99


def test_uvc_radiometric_frames_to_celsius():
    from thermocarve.acquisition.cameras import UvcCamera, split_frame_to_celsius, y16_to_celsius

    # a Lepton 3.5 in TLinear mode: centikelvin, 30000 -> 300.00 K -> 26.85 °C
    y16 = np.full((120, 160), 30000, np.uint16)
    y16[10, 20] = 31500  # 315.00 K -> 41.85 °C
    t = y16_to_celsius(y16)
    assert t[0, 0] == pytest.approx(26.85, abs=1e-4) and t[10, 20] == pytest.approx(41.85, abs=1e-4)
    # a TC001 frame: the picture on top, below it 16-bit words of 1/64 K, low byte first
    counts = np.full((192, 256), 19210, np.uint16)  # 19210 / 64 = 300.15625 K -> 27.00625 °C
    split = np.zeros((384, 256, 2), np.uint8)
    split[192:, :, 0], split[192:, :, 1] = counts & 0xFF, counts >> 8
    assert np.allclose(split_frame_to_celsius(split), 27.00625, atol=1e-4)
    with pytest.raises(DeviceError, match="uint16"):
        y16_to_celsius(np.zeros((4, 4), np.uint8))

    class Capture:  # what OpenCV's VideoCapture gives for a Y16 stream with RGB conversion off
        def __init__(self):
            self.props = {}

        def isOpened(self):
            return True

        def set(self, key, value):
            self.props[key] = value
            return True

        def read(self):
            return True, y16

        def release(self):
            self.props["released"] = True

    cap = Capture()
    cam = UvcCamera(0, capture_factory=lambda: cap).open()
    assert cap.props[cv2.CAP_PROP_CONVERT_RGB] == 0 and cap.props[cv2.CAP_PROP_FOURCC] == cv2.VideoWriter_fourcc(*"Y16 ")
    assert cam.grab().temperature[10, 20] == pytest.approx(41.85, abs=1e-4)
    cam.close()
    assert cap.props["released"]
