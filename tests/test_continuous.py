"""Continuous rotation: the simulated table turns with a trapezoidal speed profile while
the simulated camera streams at 9 and 30 frames a second; each view's angle, estimated
from its time and the table's position reports, is checked against the angle the frame
was really rendered at."""
import json

import numpy as np
import pytest

from thermocarve.acquisition.cameras import SimulatedCamera
from thermocarve.acquisition.continuous import VirtualClock, angles_at, capture_continuous, pick_views
from thermocarve.acquisition.grbl_emulator import GrblEmulator
from thermocarve.acquisition.turntable import GrblTurntable, SimulatedTurntable
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings


@pytest.mark.parametrize("fps", [9, 30])
def test_views_of_a_continuous_rotation_are_within_half_a_degree(tmp_path, fps):
    clock = VirtualClock()
    table = SimulatedTurntable(clock=clock, acceleration=60.0)
    settings = SimulationSettings(size=(80, 60), rings=[RingSpec(0.0, 340.0, 18)], noise=0.1)
    camera = SimulatedCamera(table, kind="cylinder", settings=settings, fps=fps, clock=clock)
    path = capture_continuous(tmp_path, rig=camera.rig, turntable=table, camera=camera, views=18, speed_deg_s=30.0)
    journal = [json.loads(line) for line in (tmp_path / "capture.jsonl").read_text().splitlines()]
    assert len(journal) == 18
    errors = np.array([e["reported_deg"] - e["true_deg"] for e in journal])
    assert np.abs(errors).max() < 0.5, errors
    # each view is the frame nearest its wanted angle: within half a frame's turn of it
    step = 30.0 / fps
    assert all(abs(e["reported_deg"] - e["angle_deg"]) <= 0.5 * step + 0.5 for e in journal)
    scan = load_scan(path)
    times = [v.time for v in scan.views]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:]))
    # the 18 views of one turn at 30 °/s: the last is seen about 340/30 s after the first
    assert times[-1] == pytest.approx(340.0 / 30.0, abs=1.0)


def test_angles_between_reports_and_the_nearest_frames():
    # reports at 0, 1, 2 s of a table at 10 °/s: a frame at 1.5 s is at 15°, beyond the last report the last speed holds
    assert np.allclose(angles_at([0.5, 1.5, 2.5], [0.0, 1.0, 2.0], [0.0, 10.0, 20.0]), [5.0, 15.0, 25.0])
    assert pick_views([0.0, 9.0, 21.0, 29.0], [0.0, 10.0, 20.0, 30.0]) == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="two position reports"):
        angles_at([1.0], [0.0], [0.0])


def test_grbl_reports_its_position_during_a_continuous_rotation():
    with GrblEmulator(speed=20.0) as emu:
        table = GrblTurntable(emu.port, timeout=5.0, boot_time=0.5).connect()
        try:
            table.start_rotation(180.0, 30.0)  # answered when planned: the table is still turning
            seen = []
            while table.moving():
                seen.append(table.position())
            assert len(seen) >= 3 and all(b >= a for a, b in zip(seen, seen[1:])) and seen[0] < 180.0
            assert table.position() == pytest.approx(180.0, abs=1e-3)
        finally:
            table.close()
