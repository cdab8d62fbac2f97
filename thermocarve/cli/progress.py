"""The command line's progress bar."""
from __future__ import annotations

import sys
import time


class Progress:
    """A one-line progress bar on stderr: ``Progress("carving")(done, total)``."""

    def __init__(self, label, stream=None, width=30):
        self.label, self.width = label, width
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self._last = -1

    def __call__(self, done, total):
        total = max(int(total), 1)
        filled = int(self.width * done / total)
        if filled == self._last and done != total:
            return
        interactive = getattr(self.stream, "isatty", lambda: False)()
        if not interactive and done != total:
            return  # logs get one line per task, terminals a live bar
        self._last = filled
        bar = "#" * filled + "-" * (self.width - filled)
        elapsed = time.perf_counter() - self.start
        end = "\n" if done >= total else ""
        self.stream.write(f"\r{self.label:<14} [{bar}] {done}/{total} {elapsed:6.1f} s{end}")
        self.stream.flush()
