"""A plain-text progress bar on stderr (no dependency).

On a terminal it redraws one line; when stderr is a file or pipe (CI logs) it prints a line
at every tenth of the run instead, so logs stay readable.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

_WIDTH = 30


class Progress:
    """Progress of a simulation in simulated seconds.

    Args:
        total: simulated seconds of the whole run.
        enabled: ``False`` makes every method a no-op.
        stream: where to draw (default ``sys.stderr``).
    """

    def __init__(self, total: float, *, enabled: bool = True, stream: TextIO | None = None):
        self.total = max(float(total), 1e-12)
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self._start = time.perf_counter()
        self._last_draw = -1.0
        self._last_tenth = -1
        self._drawn = False

    def update(self, t: float) -> None:
        """Report that the simulation reached ``t`` seconds (cheap when nothing is drawn)."""
        if not self.enabled:
            return
        fraction = min(max(t / self.total, 0.0), 1.0)
        if self.tty:
            now = time.perf_counter()
            if now - self._last_draw < 0.1 and fraction < 1.0:
                return
            self._last_draw = now
            self.stream.write("\r" + self._line(t, fraction))
            self.stream.flush()
            self._drawn = True
        else:
            tenth = int(fraction * 10 + 1e-9)
            if tenth > self._last_tenth:
                self._last_tenth = tenth
                self.stream.write(self._line(t, fraction) + "\n")
                self.stream.flush()

    def close(self) -> None:
        """End the bar's line."""
        if self.enabled and self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()

    def _line(self, t: float, fraction: float) -> str:
        filled = int(round(fraction * _WIDTH))
        wall = time.perf_counter() - self._start
        speed = f"{t / wall:6.1f}x real time" if wall > 0 and t > 0 else ""
        bar = "#" * filled + "." * (_WIDTH - filled)
        return f"sim [{bar}] {fraction * 100:5.1f}%  t = {t:6.2f} / {self.total:.2f} s  {speed}"
