"""What the device emulators share: a pseudo-terminal whose other end a serial port
opens (``port``), a thread that serves it, and a clean close."""
from __future__ import annotations

import os
import pty
import threading
import tty
from abc import ABC, abstractmethod

__all__ = ["PtyDevice"]


class PtyDevice(ABC):
    """A device on a pty; subclasses implement ``_run`` (the device's loop, which ends
    when ``_stop`` is set) and may extend ``start``."""

    def __init__(self):
        self.master, self._slave = pty.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=type(self).__name__, daemon=True)

    @abstractmethod
    def _run(self):
        """The device's loop: serve ``master`` until ``_stop`` is set."""

    def start(self):
        self._thread.start()
        return self

    def close(self):
        self._stop.set()
        self._thread.join(timeout=5)
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()
