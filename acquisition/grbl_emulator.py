"""A GRBL 1.1 controller on a pseudo-terminal, written from GRBL's documented protocol
(the grbl wiki's "Grbl v1.1 Interface", "Commands" and "Error codes" pages), so that the
turntable driver's own pyserial code is what the tests run.

What it does as the firmware does:

- the start-up banner ``Grbl 1.1h ['$' for help]`` (again after a soft reset, 0x18);
- every line answered ``ok`` or ``error:N``; a motion line (``G1``/``G0``) is answered as
  soon as it is in the planner, before the motion ends; a dwell (``G4 P…``) waits for
  every motion before it, so its ``ok`` means the motion is done;
- real-time commands outside the line buffer: ``?`` (status report
  ``<Idle|MPos:x,y,z|FS:feed,0>``, ``Run`` while moving, ``Hold:0``/``Hold:1``,
  ``Alarm``, ``Home``), ``!`` feed hold, ``~`` cycle start, 0x18 soft reset (during a
  motion: ``ALARM:3``, position lost, the machine locked until ``$X``);
- ``$$`` (settings), ``$X`` (unlock), ``$H`` (homing, ``error:5`` when ``$22=0``),
  ``$N=value``; three axes only (``A`` is ``error:20``); G90/G91/G20/G21/G92;
- a 128-byte receive buffer: bytes beyond it are lost (``overflowed`` counts them), as
  on the real board, so a host must count characters.

Faults for the tests: ``stall()`` (the axis stops moving), ``hard_limit()`` (``ALARM:1``
during a motion), ``spontaneous_reset()`` (the board resets: a new banner),
``drop_next_answer()`` and ``disconnect()``. ``speed`` scales the motion time (10 runs
ten times faster than the real feed rate), so that tests do not wait for real motion.
"""
from __future__ import annotations

import os
import re
import select
import threading
import time

from .pty_device import PtyDevice

__all__ = ["GrblEmulator", "BANNER"]

BANNER = "Grbl 1.1h ['$' for help]"
RX_BUFFER = 128
PLANNER_BLOCKS = 15

DEFAULT_SETTINGS = {
    0: 10, 1: 25, 2: 0, 3: 0, 4: 0, 5: 0, 6: 0, 10: 1, 11: 0.010, 12: 0.002, 13: 0, 20: 0, 21: 0, 22: 0, 23: 0, 24: 25.0, 25: 500.0,
    26: 250, 27: 1.0, 30: 1000, 31: 0, 32: 0, 100: 250.0, 101: 250.0, 102: 250.0, 110: 500.0, 111: 500.0, 112: 500.0,
    120: 10.0, 121: 10.0, 122: 10.0, 130: 200.0, 131: 200.0, 132: 200.0,
}


class GrblEmulator(PtyDevice):
    """GRBL 1.1 on a pty; ``port`` is the device path a serial port opens."""

    def __init__(self, *, settings=None, speed=1.0):
        super().__init__()
        self.settings = dict(DEFAULT_SETTINGS)
        self.settings.update(settings or {})
        self.speed = float(speed)
        self.position = [0.0, 0.0, 0.0]
        self.state = "Idle"
        self.overflowed = 0
        self.lines = []  # every line received, for the tests
        self._rx = bytearray()
        self._queue = []  # planner blocks: ("move", target, feed) or ("dwell", seconds, callback)
        self._feed = 0.0
        self._relative = False
        self._inches = False
        self._hold = False
        self._stalled = False
        self._drop = 0
        self._triggers = []  # (travel in X, action): faults that strike part-way through a motion
        self._travel = 0.0
        self._lock = threading.RLock()
        self._connected = True

    # -- life cycle ---------------------------------------------------------------------
    def start(self):
        super().start()
        self._say("")
        self._say(BANNER)
        if self.settings[22]:
            self.state = "Alarm"  # homing enabled: locked until homed or unlocked
            self._say("[MSG:'$H'|'$X' to unlock]")
        return self

    # -- faults -------------------------------------------------------------------------
    def stall(self):
        """The axis stops moving (a jammed table, a lost step driver)."""
        self._stalled = True

    def hard_limit(self):
        """A limit switch trips during the motion: ALARM:1, motion killed."""
        with self._lock:
            self._queue.clear()
            self.state = "Alarm"
            self._say("ALARM:1")

    def spontaneous_reset(self):
        """The board resets by itself (a brown-out): a new banner, the position lost."""
        with self._lock:
            self._queue.clear()
            self.position = [0.0, 0.0, 0.0]
            self.state = "Idle"
            self._rx.clear()
            self._say("")
            self._say(BANNER)

    def when_moved(self, travel, action):
        """Call ``action`` (a fault above) once the X axis has moved ``travel`` units in
        all, so that a fault strikes in the middle of a motion without any timing."""
        self._triggers.append((self._travel + float(travel), action))

    def drop_next_answer(self):
        """The next ``ok``/``error`` never arrives (a noisy line)."""
        self._drop += 1

    def disconnect(self):
        """The cable is pulled: the pty's controlling side goes away."""
        self._connected = False
        self._stop.set()
        try:
            os.close(self.master)
        except OSError:
            pass

    # -- I/O ----------------------------------------------------------------------------
    def _say(self, text, *, answer=False):
        if answer and self._drop:
            self._drop -= 1
            return
        if not self._connected:
            return
        try:
            os.write(self.master, (text + "\r\n").encode("ascii"))
        except OSError:
            self._connected = False

    def _run(self):
        last = time.monotonic()
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.master], [], [], 0.002)
            except (OSError, ValueError):
                return
            if ready:
                try:
                    data = os.read(self.master, 1024)
                except OSError:
                    return
                self._receive(data)
            now = time.monotonic()
            self._advance(now - last)
            last = now
            self._parse_lines()

    def _receive(self, data):
        with self._lock:
            for byte in data:
                ch = bytes([byte])
                if ch == b"?":
                    self._say(self._status())
                elif ch == b"!":
                    if self.state in ("Run", "Idle") and self._queue:
                        self._hold = True
                elif ch == b"~":
                    self._hold = False
                elif byte == 0x18:
                    self._soft_reset()
                elif len(self._rx) >= RX_BUFFER:
                    self.overflowed += 1  # the serial buffer is full: the byte is lost
                else:
                    self._rx.append(byte)

    def _soft_reset(self):
        moving = bool(self._queue) and self._queue[0][0] == "move"
        self._queue.clear()
        self._rx.clear()
        self._hold = False
        if moving:
            self.state = "Alarm"
            self._say("ALARM:3")  # reset while in motion: position lost
        self._say("")
        self._say(BANNER)
        if self.state == "Alarm":
            self._say("[MSG:'$H'|'$X' to unlock]")

    def _status(self):
        state = self.state
        if self._hold:
            state = "Hold:1" if not self._moving() or self._stalled else "Hold:0"
        pos = ",".join(f"{p:.3f}" for p in self.position)
        feed = int(round(self._feed)) if self._moving() else 0
        return f"<{state}|MPos:{pos}|FS:{feed},0>"

    def _moving(self):
        return bool(self._queue) and self._queue[0][0] == "move"

    def _advance(self, dt):
        with self._lock:
            budget = dt * self.speed
            while self._queue and budget > 0:
                block = self._queue[0]
                if self._hold or self.state == "Alarm":
                    return
                if block[0] == "move":
                    _, target, feed = block
                    self.state = "Run"
                    self._feed = feed
                    if self._stalled:
                        return
                    dist = max(abs(t - p) for t, p in zip(target, self.position))
                    rate = feed / 60.0  # units a second
                    before = self.position[0]
                    if dist <= rate * budget:
                        self.position = list(target)
                        budget -= dist / rate if rate > 0 else budget
                        self._queue.pop(0)
                    else:
                        f = rate * budget / dist
                        self.position = [p + (t - p) * f for t, p in zip(target, self.position)]
                        budget = 0
                    self._travel += abs(self.position[0] - before)
                    fired = [tr for tr in self._triggers if self._travel >= tr[0]]
                    self._triggers = [tr for tr in self._triggers if self._travel < tr[0]]
                    for _, action in fired:
                        action()
                    if fired:
                        return
                else:  # a dwell: after every motion before it
                    _, left, done = block
                    if left > budget:
                        self._queue[0] = ("dwell", left - budget, done)
                        budget = 0
                    else:
                        budget -= left
                        self._queue.pop(0)
                        done()
            if not self._queue and self.state in ("Run", "Home"):
                self.state = "Idle"

    # -- lines --------------------------------------------------------------------------
    def _parse_lines(self):
        with self._lock:
            while b"\n" in self._rx:
                # GRBL parses a line only when the planner has room and no dwell is pending
                if len(self._queue) >= PLANNER_BLOCKS or any(b[0] == "dwell" for b in self._queue):
                    return
                raw, _, rest = bytes(self._rx).partition(b"\n")
                self._rx = bytearray(rest)
                line = raw.decode("ascii", "replace").strip().replace(" ", "").upper()
                self.lines.append(line)
                if not line:
                    self._say("ok", answer=True)
                    continue
                self._line(line)

    def _line(self, line):
        if line.startswith("$"):
            return self._system(line)
        if self.state == "Alarm":
            return self._say("error:9", answer=True)  # G-code locked out during alarm
        words = re.findall(r"([A-Z])([-+]?[0-9]*\.?[0-9]*)", line)
        if "".join(a + b for a, b in words) != line:
            return self._say("error:1", answer=True)  # expected command letter
        values = {}
        gcodes = []
        for letter, number in words:
            if number in ("", "+", "-", ".") or number.count(".") > 1:
                return self._say("error:2", answer=True)  # bad number format
            value = float(number)
            if letter == "G":
                gcodes.append(value)
            elif letter in "XYZFP":
                values[letter] = value
            else:
                return self._say("error:20", answer=True)  # unsupported command (an axis it lacks: A, B, C)
        for g in gcodes:
            if g == 90:
                self._relative = False
            elif g == 91:
                self._relative = True
            elif g == 20:
                self._inches = True
            elif g == 21:
                self._inches = False
            elif g not in (0, 1, 4, 92):
                return self._say("error:20", answer=True)
        if "F" in values:
            self._feed = values["F"] * (25.4 if self._inches else 1.0)
        if 4 in gcodes:
            if "P" not in values:
                return self._say("error:28", answer=True)  # value word missing

            def done():
                self._say("ok", answer=True)

            self._queue.append(("dwell", max(values["P"], 0.0), done))
            return None
        axes = {a: values[a] * (25.4 if self._inches else 1.0) for a in "XYZ" if a in values}
        if 92 in gcodes:
            return self._say("ok", answer=True)
        if axes:
            motion = 0 if 0 in gcodes else 1
            if motion == 1 and self._feed <= 0:
                return self._say("error:22", answer=True)  # feed rate not set
            start = list(self._queue[-1][1]) if self._queue and self._queue[-1][0] == "move" else list(self.position)
            target = list(start)
            for i, a in enumerate("XYZ"):
                if a in axes:
                    target[i] = start[i] + axes[a] if self._relative else axes[a]
            feed = self._feed if motion == 1 else self.settings[110]
            self._queue.append(("move", target, feed))
            if self.state == "Idle":
                self.state = "Run"  # the cycle starts by itself once a motion is planned
        return self._say("ok", answer=True)

    def _system(self, line):
        if line == "$$":
            for key in sorted(self.settings):
                value = self.settings[key]
                self._say(f"${key}={value:.3f}" if isinstance(value, float) else f"${key}={value}")
            return self._say("ok", answer=True)
        if line == "$X":
            if self.state == "Alarm":
                self.state = "Idle"
                self._say("[MSG:Caution: Unlocked]")
            return self._say("ok", answer=True)
        if line == "$H":
            if not self.settings[22]:
                return self._say("error:5", answer=True)  # homing not enabled
            self.state = "Home"
            self._queue.append(("move", [0.0, 0.0, 0.0], self.settings[25]))

            def done():
                self.state = "Idle"
                self._say("ok", answer=True)

            self._queue.append(("dwell", 0.0, done))
            return None
        m = re.fullmatch(r"\$(\d+)=([-+]?[0-9]*\.?[0-9]+)", line)
        if m:
            key = int(m.group(1))
            if key not in self.settings:
                return self._say("error:3", answer=True)  # invalid $ statement
            self.settings[key] = float(m.group(2)) if isinstance(self.settings[key], float) else int(float(m.group(2)))
            return self._say("ok", answer=True)
        if line in ("$I",):
            self._say("[VER:1.1h.20190830:]")
            self._say("[OPT:V,15,128]")
            return self._say("ok", answer=True)
        return self._say("error:3", answer=True)
