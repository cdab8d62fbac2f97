"""Turntable drivers against emulators that speak the real protocols over a real serial
device (a pseudo-terminal opened by pyserial): GRBL 1.1 and ThermoCarve's line protocol."""
import pytest

from thermocarve.acquisition.grbl_emulator import GrblEmulator
from thermocarve.acquisition.line_emulator import LineEmulator
from thermocarve.acquisition.turntable import GrblTurntable, LineTurntable, ManualTurntable, SimulatedTurntable, open_turntable
from thermocarve.errors import DeviceError

FAST = 40.0  # the emulator runs its motions 40 times faster than the feed rate says


@pytest.fixture
def grbl():
    with GrblEmulator(speed=FAST) as emu:
        yield emu


def driver(emu, **options):
    options.setdefault("timeout", 5.0)
    options.setdefault("boot_time", 0.5)
    return GrblTurntable(emu.port, **options).connect()


def test_connect_reads_the_banner_and_the_settings(grbl):
    warnings = []
    table = driver(grbl, steps_per_degree=100.0, warn=warnings.append)
    try:
        assert table.identify().startswith("Grbl 1.1h ['$' for help] on /dev/")
        assert table.settings[100] == 250.0  # the emulator's (GRBL's default) $100
        # the configured steps per degree differ from the board's: the user is told
        assert len(warnings) == 1 and "$100 is 250" in warnings[0]
        assert table.status()["state"] == "Idle"
    finally:
        table.close()


def test_a_move_returns_when_the_motion_is_over_at_the_position(grbl):
    table = driver(grbl)
    try:
        got = table.goto(90.0)
        # the driver returned after the motion: the board is there and idle
        assert got == pytest.approx(90.0, abs=1e-3)
        assert grbl.position[0] == pytest.approx(90.0, abs=1e-3) and grbl.state == "Idle"
        # a relative move, then the dwell whose ok means the motion is done
        assert grbl.lines[-2:] == ["G91G1X90.0000F720.0", "G4P0.01"]
        assert table.rotate_by(20.0) == pytest.approx(110.0, abs=1e-3)
    finally:
        table.close()


def test_every_stop_is_approached_in_the_positive_direction(grbl):
    table = driver(grbl, backlash_deg=2.0)
    try:
        table.goto(40.0)
        n = len(grbl.lines)
        assert table.goto(30.0) == pytest.approx(30.0, abs=1e-3)
        # past the stop by the backlash, then back to it the positive way
        assert [line for line in grbl.lines[n:] if line.startswith("G91")] == ["G91G1X-12.0000F720.0", "G91G1X2.0000F720.0"]
    finally:
        table.close()


def test_grbl_errors_are_named(grbl):
    table = driver(grbl)
    try:
        with pytest.raises(DeviceError, match=r"error:20 .*Unsupported or invalid g-code"):
            table._send("G91 G1 A10 F100")  # three axes only: A is not one
    finally:
        table.close()


def test_an_alarm_during_the_move(grbl):
    table = driver(grbl)
    try:
        grbl.when_moved(10.0, grbl.hard_limit)
        with pytest.raises(DeviceError, match=r"ALARM:1 .*Hard limit triggered"):
            table.goto(90.0)
    finally:
        table.close()


def test_a_board_that_resets_during_the_move(grbl):
    table = driver(grbl)
    try:
        grbl.when_moved(10.0, grbl.spontaneous_reset)
        with pytest.raises(DeviceError, match="the board reset .* position is lost"):
            table.goto(90.0)
    finally:
        table.close()


def test_a_stalled_table_times_out(grbl):
    table = driver(grbl, timeout=0.5)
    try:
        grbl.when_moved(5.0, grbl.stall)
        with pytest.raises(DeviceError, match="no answer within 0.5 s while waiting for the answer to the end of the move"):
            table.goto(30.0)
    finally:
        table.close()


def test_a_lost_answer_times_out(grbl):
    table = driver(grbl, timeout=0.5)
    try:
        grbl.drop_next_answer()
        with pytest.raises(DeviceError, match="no answer within 0.5 s"):
            table.zero()
    finally:
        table.close()


def test_a_disconnect_in_the_middle_of_a_move(grbl):
    table = driver(grbl, timeout=1.0)
    try:
        grbl.when_moved(10.0, grbl.disconnect)
        with pytest.raises(DeviceError, match="went away|no answer"):
            table.goto(90.0)
    finally:
        table.close()


def test_stop_is_a_soft_reset_that_locks_the_board(grbl):
    table = driver(grbl)
    try:
        grbl.when_moved(10.0, table.stop)
        with pytest.raises(DeviceError, match="ALARM:3|the board reset"):
            table.goto(90.0)
        assert grbl.state == "Alarm"
    finally:
        table.close()


def test_homing_when_the_board_asks_for_it():
    with GrblEmulator(settings={22: 1}, speed=FAST) as emu:
        # homing enabled: the board starts locked, and a driver that may not home says so
        with pytest.raises(DeviceError, match="in alarm"):
            driver(emu)
    with GrblEmulator(settings={22: 1}, speed=FAST) as emu:
        table = driver(emu, homing=True)
        try:
            assert emu.state == "Idle" and "$H" in emu.lines
            assert table.goto(15.0) == pytest.approx(15.0, abs=1e-3)
        finally:
            table.close()


def test_the_line_protocol_turntable():
    with LineEmulator() as emu:
        table = LineTurntable(emu.port, timeout=5.0).connect()
        try:
            assert table.identify().startswith("THERMOCARVE-TT 1 3200")
            assert table.goto(45.0) == pytest.approx(45.0, abs=0.06)
            n = len(emu.lines)
            table.goto(20.0)
            assert emu.lines[n:] == ["POS?", "GOTO 19.0000", "GOTO 20.0000"]  # the backlash approach
        finally:
            table.close()
    with LineEmulator(slip_deg=0.5) as emu:
        table = LineTurntable(emu.port, timeout=5.0).connect()
        try:
            with pytest.raises(DeviceError, match="asked for 45.000°, the device reports 45.5"):
                table.goto(45.0)
        finally:
            table.close()


def test_manual_and_simulated_tables_and_specs():
    asked = []
    table = ManualTurntable(ask=lambda prompt: asked.append(prompt) or "")
    assert table.goto(40.0) == 40.0 and "turn the table to 40.00°" in asked[0]
    stopper = ManualTurntable(ask=lambda prompt: "q")
    with pytest.raises(DeviceError, match="stopped"):
        stopper.goto(20.0)
    sim = open_turntable("simulated")
    assert isinstance(sim, SimulatedTurntable) and sim.rotate_by(20.0) == 20.0
    with pytest.raises(ValueError, match="give the port"):
        open_turntable("grbl")
    with pytest.raises(ValueError, match="use grbl:PORT"):
        open_turntable("stepper:/dev/x")
    with pytest.raises(DeviceError, match="cannot open the port"):
        GrblTurntable("/dev/does-not-exist", timeout=0.2).connect()
