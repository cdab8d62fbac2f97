"""Turntables: one small interface, and drivers for GRBL 1.1 boards, a simple line
protocol (an Arduino stepper sketch, ``docs/acquisition.md``), a table turned by hand, and
a simulated one.

Every driver's ``goto``/``rotate_by`` returns only when the motion is finished and the
position confirmed, and approaches every stop from the same direction (backlash).
Faults (no answer in time, an alarm, a board that reset, a position that is not the one
asked for) raise :class:`~thermocarve.errors.DeviceError` naming the device and what it
said.
"""
from __future__ import annotations

import re
import sys
import time
from abc import ABC, abstractmethod

import serial

from ..errors import DeviceError, InputError

__all__ = ["Turntable", "GrblTurntable", "LineTurntable", "ManualTurntable", "SimulatedTurntable", "open_turntable",
           "GRBL_ERRORS", "GRBL_ALARMS"]

# from the grbl wiki, "Grbl v1.1 Interface" and "Error codes"
GRBL_ERRORS = {
    1: "G-code words consist of a letter and a value. Letter was not found.",
    2: "Numeric value format is not valid or missing an expected value.",
    3: "Grbl '$' system command was not recognized or supported.",
    4: "Negative value received for an expected positive value.",
    5: "Homing cycle is not enabled via settings.",
    6: "Minimum step pulse time must be greater than 3usec.",
    7: "EEPROM read failed. Reset and restored to default values.",
    8: "Grbl '$' command cannot be used unless Grbl is IDLE.",
    9: "G-code locked out during alarm or jog state.",
    10: "Soft limits cannot be enabled without homing also enabled.",
    11: "Max characters per line exceeded. Line was not processed and executed.",
    12: "Grbl '$' setting value exceeds the maximum step rate supported.",
    13: "Safety door detected as opened and door state initiated.",
    14: "Build info or startup line exceeded EEPROM line length limit.",
    15: "Jog target exceeds machine travel. Command ignored.",
    16: "Jog command with no '=' or contains prohibited g-code.",
    17: "Laser mode requires PWM output.",
    20: "Unsupported or invalid g-code command found in block.",
    21: "More than one g-code command from same modal group found in block.",
    22: "Feed rate has not yet been set or is undefined.",
    23: "G-code command in block requires an integer value.",
    24: "Two G-code commands that both require the use of the XYZ axis words were detected in the block.",
    25: "A G-code word was repeated in the block.",
    26: "A G-code command implicitly or explicitly requires XYZ axis words in the block, but none were detected.",
    27: "N line number value is not within the valid range of 1 - 9,999,999.",
    28: "A G-code command was sent, but is missing some required P or L value words in the line.",
    29: "Grbl supports six work coordinate systems G54-G59. G59.1, G59.2, and G59.3 are not supported.",
    30: "The G53 G-code command requires either a G0 seek or G1 feed motion mode to be active.",
    31: "There are unused axis words in the block and G80 motion mode cancel is active.",
    32: "A G2 or G3 arc was commanded but there are no XYZ axis words in the selected plane to trace the arc.",
    33: "The motion command has an invalid target.",
    34: "A G2 or G3 arc, traced with the radius definition, had a mathematical error when computing the arc geometry.",
    35: "A G2 or G3 arc, traced with the offset definition, is missing the IJK offset word in the selected plane.",
    36: "There are unused, leftover G-code words that aren't used by any command in the block.",
    37: "The G43.1 dynamic tool length offset command cannot apply an offset to an axis other than its configured axis.",
    38: "Tool number greater than max supported value.",
}
GRBL_ALARMS = {
    1: "Hard limit triggered. Machine position is likely lost due to sudden and immediate halt. Re-homing is highly recommended.",
    2: "G-code motion target exceeds machine travel. Machine position safely retained. Alarm may be unlocked.",
    3: "Reset while in motion. Grbl cannot guarantee position. Lost steps are likely. Re-homing is highly recommended.",
    4: "Probe fail. The probe is not in the expected initial state before starting probe cycle.",
    5: "Probe fail. Probe did not contact the workpiece within the programmed travel.",
    6: "Homing fail. Reset during active homing cycle.",
    7: "Homing fail. Safety door was opened during active homing cycle.",
    8: "Homing fail. Cycle failed to clear limit switch when pulling off.",
    9: "Homing fail. Could not find limit switch within search distance.",
}
RX_BUFFER = 128  # GRBL's serial receive buffer (bytes)


class Turntable(ABC):
    """The interface every turntable driver has (angles in degrees)."""

    name = "turntable"

    def connect(self):
        return self

    def identify(self):
        """What the device says it is."""
        return self.name

    def home(self):
        """Find the reference position (or take the current one as 0)."""
        self.zero()

    @abstractmethod
    def zero(self):
        """Take the current position as 0."""

    @abstractmethod
    def goto(self, angle_deg):
        """Turn to ``angle_deg`` (absolute); returns the confirmed position."""

    def rotate_by(self, delta_deg):
        """Turn by ``delta_deg``; returns the confirmed position."""
        return self.goto(self.position() + float(delta_deg))

    @abstractmethod
    def position(self):
        """The current angle (degrees)."""

    def status(self):
        return {"device": self.name, "position_deg": self.position()}

    def stop(self):  # noqa: B027 - nothing to stop unless the driver moves by itself
        """Stop any motion now."""

    def close(self):  # noqa: B027 - nothing to release unless the driver holds a port
        """Release the device."""

    def __enter__(self):
        return self.connect()

    def __exit__(self, *exc):
        self.close()


class SimulatedTurntable(Turntable):
    """A table that is where it is told to be (for simulated captures and tests); a
    continuous rotation follows a trapezoidal speed profile (``acceleration`` °/s²) on
    ``clock``, so that its angle between position reports is not a straight line."""

    name = "simulated turntable"

    def __init__(self, *, clock=time.monotonic, acceleration=90.0):
        self._angle = 0.0
        self.moves = []
        self.clock = clock
        self.acceleration = float(acceleration)
        self._motion = None  # (t0, start angle, total, speed) of a continuous rotation

    def zero(self):
        self._angle = 0.0

    def goto(self, angle_deg):
        self._motion = None
        self._angle = float(angle_deg)
        self.moves.append(self._angle)
        return self._angle

    def start_rotation(self, delta_deg, speed_deg_s):
        """Start turning by ``delta_deg`` at ``speed_deg_s`` and return at once."""
        self._motion = (self.clock(), self._angle, float(delta_deg), float(speed_deg_s))

    def angle_at(self, t):
        """The true angle at clock time ``t`` (the motion's profile)."""
        if self._motion is None:
            return self._angle
        t0, a0, total, v = self._motion
        a = self.acceleration
        dt = max(0.0, t - t0)
        ramp = v / a  # seconds to full speed
        sign = 1.0 if total >= 0 else -1.0
        dist = abs(total)
        if dist < v * ramp:  # never reaches full speed
            ramp = (dist / a) ** 0.5
            v = a * ramp
        cruise = (dist - v * ramp) / v  # seconds at full speed
        if dt < ramp:
            s = 0.5 * a * dt * dt
        elif dt < ramp + cruise:
            s = 0.5 * v * ramp + v * (dt - ramp)
        else:
            left = max(0.0, 2 * ramp + cruise - dt)
            s = dist - 0.5 * a * left * left
        return a0 + sign * min(s, dist)

    def moving(self):
        if self._motion is None:
            return False
        t0, a0, total, _ = self._motion
        return abs(self.angle_at(self.clock()) - (a0 + total)) > 1e-9

    def position(self):
        return round(self.angle_at(self.clock()), 3)  # reported to a thousandth of a degree, as GRBL does


class ManualTurntable(Turntable):
    """A table turned by hand: each move asks the user to turn it and press Enter (a foot
    switch that types Enter works the same)."""

    name = "manual turntable"

    def __init__(self, *, ask=None, stream=None):
        self._angle = 0.0
        self._stream = stream or sys.stderr
        self._ask = ask or (lambda prompt: input(prompt))

    def zero(self):
        self._angle = 0.0

    def goto(self, angle_deg):
        angle = float(angle_deg)
        answer = self._ask(f"turn the table to {angle:.2f}° (by {angle - self._angle:+.2f}°) and press Enter (q to stop): ")
        if answer is not None and answer.strip().lower() in ("q", "quit", "stop"):
            msg = "manual turntable: the user stopped the capture"
            raise DeviceError(msg)
        self._angle = angle
        return angle

    def position(self):
        return self._angle


class _SerialDevice(Turntable):
    """What the serial drivers share: a pyserial port opened on a URL or device path,
    lines read with a deadline."""

    def __init__(self, port, *, baudrate=115200, timeout=30.0, serial_factory=None):
        self.port_name = str(port)
        self.baudrate = int(baudrate)
        self.timeout = float(timeout)
        self._serial_factory = serial_factory
        self.ser = None
        self._buffer = b""

    def _open(self):
        factory = self._serial_factory or (lambda: serial.serial_for_url(self.port_name, baudrate=self.baudrate, timeout=0.05))
        try:
            self.ser = factory()
        except (serial.SerialException, OSError, ValueError) as exc:
            msg = f"{self.name} on {self.port_name}: cannot open the port: {exc}"
            raise DeviceError(msg) from exc

    def close(self):
        if self.ser is not None:
            try:
                self.ser.close()
            finally:
                self.ser = None

    def _write(self, data):
        try:
            self.ser.write(data)
            self.ser.flush()
        except (serial.SerialException, OSError) as exc:
            msg = f"{self.name} on {self.port_name}: the port went away while writing ({exc})"
            raise DeviceError(msg) from exc

    def _readline(self, deadline, what):
        """One line (without its end), or DeviceError when ``deadline`` (monotonic) passes."""
        while b"\n" not in self._buffer:
            if time.monotonic() > deadline:
                msg = f"{self.name} on {self.port_name}: no answer within {self.timeout:g} s while waiting for {what}"
                raise DeviceError(msg)
            try:
                chunk = self.ser.read(self.ser.in_waiting or 1)
            except (serial.SerialException, OSError, TypeError) as exc:
                msg = f"{self.name} on {self.port_name}: the port went away while waiting for {what} ({exc})"
                raise DeviceError(msg) from exc
            self._buffer += chunk
        line, _, self._buffer = self._buffer.partition(b"\n")
        return line.decode("ascii", "replace").strip()


class GrblTurntable(_SerialDevice):
    """A turntable on a GRBL 1.1 board, its rotary axis on X in degrees (``$100`` =
    steps per degree).

    Parameters
    ----------
    port : a device path (``/dev/ttyUSB0``) or a pyserial URL.
    steps_per_degree : what ``$100`` should be; a different value on the board is warned
        about (a wrong setting turns the table by the wrong angle).
    feed_deg_per_min : the rotation speed.
    backlash_deg : every stop is approached in the positive direction; a move in the
        negative direction first overshoots by this much.
    tolerance_deg : the reported position must be within this of the one asked for.
    timeout : seconds for any answer (and for a motion: plus the time it takes at the feed).
    homing : run ``$H`` in :meth:`home` (the board must have ``$22=1`` and a switch).
    """

    name = "GRBL turntable"

    def __init__(self, port, *, steps_per_degree=None, feed_deg_per_min=720.0, backlash_deg=1.0, tolerance_deg=0.01, timeout=30.0,
                 homing=False, baudrate=115200, boot_time=2.5, serial_factory=None, warn=None):
        super().__init__(port, baudrate=baudrate, timeout=timeout, serial_factory=serial_factory)
        self.steps_per_degree = steps_per_degree
        self.feed = float(feed_deg_per_min)
        self.backlash = float(backlash_deg)
        self.tolerance = float(tolerance_deg)
        self.homing = bool(homing)
        self.boot_time = float(boot_time)
        self.banner = None
        self.settings = {}
        self._pending = []  # lengths of the lines sent and not yet answered (character counting)
        self._warn = warn or (lambda text: print(f"warning: {text}", file=sys.stderr))
        if not self.feed > 0:
            msg = f"feed_deg_per_min must be positive, got {feed_deg_per_min}"
            raise InputError(msg)

    # -- connection ---------------------------------------------------------------------
    def connect(self):
        """Open the port and wait for the banner: opening the port resets an Arduino board
        (DTR), which then boots for about two seconds; without a banner then, a soft
        reset (0x18) asks for one."""
        self._open()
        try:
            self.banner = self._wait_banner(time.monotonic() + self.boot_time, quiet=True)
            if self.banner is None:
                self._write(b"\x18")
                self.banner = self._wait_banner(time.monotonic() + self.timeout)
            self._pending.clear()
            state = self._status()["state"]
            if state.startswith("Alarm"):
                if self.homing:
                    self.home()
                else:
                    msg = (f"{self.name} on {self.port_name}: the board is in alarm (homing enabled, or a limit): home it ($H) "
                           "or unlock it ($X) first, or use homing")
                    raise DeviceError(msg)
            self.settings = self._read_settings()
            have = self.settings.get(100)
            if self.steps_per_degree is not None and have is not None and abs(have - float(self.steps_per_degree)) > 1e-6 * max(1.0, have):
                self._warn(f"{self.name} on {self.port_name}: $100 is {have:g} steps per unit, the configuration says "
                           f"{float(self.steps_per_degree):g} steps per degree: the table would turn by the wrong angle "
                           f"(set it with ${100}={float(self.steps_per_degree):g})")
        except BaseException:
            self.close()
            raise
        return self

    def _wait_banner(self, deadline, *, quiet=False):
        while True:
            try:
                line = self._readline(deadline, "the GRBL start-up banner")
            except DeviceError:
                if quiet:
                    return None
                raise
            if line.startswith("Grbl "):
                if not line.startswith("Grbl 1.1"):
                    self._warn(f"{self.name} on {self.port_name}: '{line}' is not GRBL 1.1; the protocol may differ")
                return line

    def identify(self):
        return f"{self.banner} on {self.port_name}"

    # -- the protocol -------------------------------------------------------------------
    def _check_line(self, line, what):
        """Raise on what GRBL says when something went wrong."""
        if line.startswith("Grbl "):
            msg = f"{self.name} on {self.port_name}: the board reset ('{line}') while {what}: its position is lost; home it and start again"
            raise DeviceError(msg)
        m = re.fullmatch(r"ALARM:(\d+)", line)
        if m:
            code = int(m.group(1))
            msg = f"{self.name} on {self.port_name}: ALARM:{code} while {what}: {GRBL_ALARMS.get(code, 'unknown alarm')}"
            raise DeviceError(msg)

    def _send(self, line, what=None, *, wait_for=None):
        """Send a line within the 128-byte receive buffer (character counting: wait for the
        answers of earlier lines while it would not fit) and, by default, wait for its own
        ``ok``. Returns the informational lines received meanwhile."""
        data = (line.strip() + "\n").encode("ascii")
        what = what or f"'{line.strip()}'"
        if len(data) >= RX_BUFFER:
            msg = f"line longer than GRBL's {RX_BUFFER}-byte buffer: {line!r}"
            raise InputError(msg)
        info = []
        deadline = time.monotonic() + (wait_for if wait_for is not None else self.timeout)
        while sum(self._pending) + len(data) >= RX_BUFFER:
            info += self._answer(deadline, what)
        self._write(data)
        self._pending.append(len(data))
        while self._pending:
            info += self._answer(deadline, what)
        return info

    def _answer(self, deadline, what):
        """Lines up to the next ``ok``/``error`` (which frees its line's bytes)."""
        info = []
        while True:
            line = self._readline(deadline, f"the answer to {what}")
            if not line:
                continue
            self._check_line(line, what)
            if line == "ok":
                self._pending.pop(0)
                return info
            m = re.fullmatch(r"error:(\d+)", line)
            if m:
                self._pending.pop(0)
                code = int(m.group(1))
                msg = f"{self.name} on {self.port_name}: error:{code} for {what}: {GRBL_ERRORS.get(code, 'unknown error')}"
                raise DeviceError(msg)
            if line.startswith("<"):
                continue  # a status report asked for earlier
            info.append(line)

    def _status(self):
        """``?`` (a real-time command, outside the line buffer): state and machine position."""
        self._write(b"?")
        deadline = time.monotonic() + self.timeout
        while True:
            line = self._readline(deadline, "a status report")
            self._check_line(line, "asking for the status")
            m = re.fullmatch(r"<([A-Za-z]+(?::\d)?)\|MPos:([-\d.]+),([-\d.]+),([-\d.]+)(?:\|.*)?>", line)
            if m:
                return {"state": m.group(1), "mpos": [float(m.group(k)) for k in (2, 3, 4)]}
            if line.startswith("<"):
                msg = f"{self.name} on {self.port_name}: a status report without MPos: '{line}' (set $10=1)"
                raise DeviceError(msg)

    def _read_settings(self):
        out = {}
        for line in self._send("$$", "reading the settings ($$)"):
            m = re.fullmatch(r"\$(\d+)=([-\d.]+)", line)
            if m:
                out[int(m.group(1))] = float(m.group(2))
        return out

    # -- motion -------------------------------------------------------------------------
    def position(self):
        return self._status()["mpos"][0]

    def status(self):
        s = self._status()
        return {"device": self.identify(), "state": s["state"], "position_deg": s["mpos"][0], "steps_per_degree": self.settings.get(100)}

    def zero(self):
        self._send("G92 X0", "setting the position to 0 (G92 X0)")

    def home(self):
        if not self.homing:
            return self.zero()
        if self._status()["state"].startswith("Alarm"):
            self._send("$X", "unlocking before homing ($X)")
        self._send("$H", "homing ($H)", wait_for=self.timeout + 360.0 / self.feed * 60.0)
        return None

    def _move(self, delta):
        """A relative move, then a dwell whose ``ok`` arrives when the motion is done."""
        self._send(f"G91 G1 X{delta:.4f} F{self.feed:.1f}", f"the move by {delta:+.4f}°")
        seconds = abs(delta) / self.feed * 60.0
        self._send("G4 P0.01", f"the end of the move by {delta:+.4f}°", wait_for=self.timeout + seconds)

    def goto(self, angle_deg):
        self._rotation_target = None
        target = float(angle_deg)
        start = self.position()
        delta = target - start
        if delta < 0 and self.backlash > 0:
            self._move(delta - self.backlash)  # past the stop, then back to it the positive way
            self._move(self.backlash)
        elif abs(delta) > 0:
            self._move(delta)
        # the motion is over: the board must say Idle at the position asked for
        deadline = time.monotonic() + self.timeout
        while True:
            s = self._status()
            if s["state"] == "Idle":
                break
            if time.monotonic() > deadline:
                msg = f"{self.name} on {self.port_name}: still '{s['state']}' {self.timeout:g} s after the move to {target:.3f}°"
                raise DeviceError(msg)
        got = s["mpos"][0]
        if abs(got - target) > self.tolerance:
            msg = f"{self.name} on {self.port_name}: asked for {target:.3f}°, the board reports {got:.3f}° (a stalled or slipping table?)"
            raise DeviceError(msg)
        return got

    def start_rotation(self, delta_deg, speed_deg_s):
        """Start turning by ``delta_deg`` at ``speed_deg_s`` and return at once (GRBL
        answers a motion line when it is planned); :meth:`position` follows the motion."""
        start = self.position()
        self._send(f"G91 G1 X{float(delta_deg):.4f} F{60.0 * float(speed_deg_s):.1f}", f"the continuous rotation by {float(delta_deg):+.2f}°")
        self._rotation_target = start + float(delta_deg)

    def moving(self):
        """Whether the table is still turning (a board may say Idle for a moment after a
        motion is planned and before it starts: not yet at the target is moving too)."""
        s = self._status()
        if s["state"] in ("Run", "Hold:0", "Jog"):
            return True
        target = getattr(self, "_rotation_target", None)
        return s["state"] == "Idle" and target is not None and abs(s["mpos"][0] - target) > self.tolerance

    def stop(self):
        """Feed hold (``!``) then a soft reset (0x18): the motion stops at once, and GRBL
        locks itself (``ALARM:3``) when the reset came during a motion."""
        if self.ser is not None:
            self._write(b"!")
            self._write(b"\x18")
            self._pending.clear()


class LineTurntable(_SerialDevice):
    """A stepper turntable running ThermoCarve's line protocol (``docs/acquisition.md``):

    ===============  ===========================  ======================================
    host sends       device answers               meaning
    ===============  ===========================  ======================================
    ``ID``           ``THERMOCARVE-TT 1 <steps>``  protocol version 1, steps per turn
    ``POS?``         ``POS <deg>``                the current angle
    ``ROT <deg>``    ``OK <deg>``                 turned by <deg>; answered at the end
    ``GOTO <deg>``   ``OK <deg>``                 turned to <deg>; answered at the end
    ``ZERO``         ``OK 0``                     the current angle is 0
    ``STOP``         ``OK <deg>``                 stopped
    any              ``ERR <text>``               refused, with the reason
    ===============  ===========================  ======================================
    """

    name = "line-protocol turntable"

    def __init__(self, port, *, backlash_deg=1.0, tolerance_deg=0.05, timeout=60.0, baudrate=115200, serial_factory=None):
        super().__init__(port, baudrate=baudrate, timeout=timeout, serial_factory=serial_factory)
        self.backlash = float(backlash_deg)
        self.tolerance = float(tolerance_deg)
        self.ident = None

    def connect(self):
        self._open()
        try:
            # an Arduino resets when the port opens: the first ID may be lost while it boots
            for attempt in range(3):
                try:
                    self.ident = self._ask("ID", "its identity", timeout=2.0 if attempt < 2 else self.timeout)
                    break
                except DeviceError:
                    if attempt == 2:
                        raise
            if not self.ident.startswith("THERMOCARVE-TT 1"):
                msg = f"{self.name} on {self.port_name}: '{self.ident}' does not speak ThermoCarve's line protocol 1"
                raise DeviceError(msg)
        except BaseException:
            self.close()
            raise
        return self

    def identify(self):
        return f"{self.ident} on {self.port_name}"

    def _ask(self, command, what, *, timeout=None):
        self._write((command + "\n").encode("ascii"))
        deadline = time.monotonic() + (timeout if timeout is not None else self.timeout)
        while True:
            line = self._readline(deadline, what)
            if line.startswith("ERR"):
                msg = f"{self.name} on {self.port_name}: '{command}' refused: {line[3:].strip()}"
                raise DeviceError(msg)
            if line:
                return line

    def _number(self, line, prefix, command):
        m = re.fullmatch(rf"{prefix}\s+([-+]?\d+(?:\.\d*)?)", line)
        if not m:
            msg = f"{self.name} on {self.port_name}: unexpected answer '{line}' to '{command}'"
            raise DeviceError(msg)
        return float(m.group(1))

    def position(self):
        return self._number(self._ask("POS?", "the position"), "POS", "POS?")

    def zero(self):
        self._number(self._ask("ZERO", "zeroing"), "OK", "ZERO")

    def goto(self, angle_deg):
        target = float(angle_deg)
        if target < self.position() and self.backlash > 0:
            self._number(self._ask(f"GOTO {target - self.backlash:.4f}", "the end of the move"), "OK", "GOTO")
        got = self._number(self._ask(f"GOTO {target:.4f}", "the end of the move"), "OK", "GOTO")
        if abs(got - target) > self.tolerance:
            msg = f"{self.name} on {self.port_name}: asked for {target:.3f}°, the device reports {got:.3f}°"
            raise DeviceError(msg)
        return got

    def stop(self):
        if self.ser is not None:
            self._write(b"STOP\n")


def open_turntable(spec, **options):
    """A turntable from a spec: ``grbl:PORT``, ``line:PORT``, ``manual`` or ``simulated``
    (PORT a device path or a pyserial URL)."""
    kind, _, port = str(spec).partition(":")
    kind = kind.strip().lower()
    if kind == "simulated":
        return SimulatedTurntable()
    if kind == "manual":
        return ManualTurntable(**options)
    if kind in ("grbl", "line"):
        if not port:
            msg = f"turntable {spec!r}: give the port, e.g. {kind}:/dev/ttyUSB0"
            raise InputError(msg)
        return (GrblTurntable if kind == "grbl" else LineTurntable)(port, **options)
    msg = f"turntable {spec!r}: use grbl:PORT, line:PORT, manual or simulated"
    raise InputError(msg)
