"""A stepper turntable speaking ThermoCarve's line protocol (the Arduino sketch of
``docs/acquisition.md``) on a pseudo-terminal, for the driver's tests."""
from __future__ import annotations

import os
import re
import select

from .pty_device import PtyDevice

__all__ = ["LineEmulator"]


class LineEmulator(PtyDevice):
    """``ID``, ``POS?``, ``GOTO``, ``ROT``, ``ZERO``, ``STOP``, each answered when done;
    ``slip_deg`` makes every move land that far off (a slipping belt)."""

    def __init__(self, *, steps_per_turn=3200, slip_deg=0.0):
        super().__init__()
        self.steps = int(steps_per_turn)
        self.slip = float(slip_deg)
        self.angle = 0.0
        self.lines = []

    def _say(self, text):
        os.write(self.master, (text + "\r\n").encode("ascii"))

    def _run(self):
        buffer = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.01)
            if not ready:
                continue
            try:
                buffer += os.read(self.master, 1024)
            except OSError:
                return
            while b"\n" in buffer:
                raw, _, buffer = buffer.partition(b"\n")
                line = raw.decode("ascii", "replace").strip()
                self.lines.append(line)
                self._answer(line)

    def _answer(self, line):
        step = 360.0 / self.steps
        m = re.fullmatch(r"(GOTO|ROT)\s+([-+]?\d+(?:\.\d*)?)", line)
        if line == "ID":
            self._say(f"THERMOCARVE-TT 1 {self.steps}")
        elif line == "POS?":
            self._say(f"POS {self.angle:.4f}")
        elif line == "ZERO":
            self.angle = 0.0
            self._say("OK 0")
        elif line == "STOP":
            self._say(f"OK {self.angle:.4f}")
        elif m:
            value = float(m.group(2))
            target = value if m.group(1) == "GOTO" else self.angle + value
            self.angle = round(target / step) * step + self.slip  # whole steps
            self._say(f"OK {self.angle:.4f}")
        else:
            self._say(f"ERR unknown command '{line}'")
