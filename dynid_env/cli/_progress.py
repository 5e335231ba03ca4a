"""A one-line progress display on stderr (no dependency), shared by long-running commands."""

from __future__ import annotations

import math
import sys
import time


class Progress:
    """``Progress("cells")(done, total, eta)`` redraws ``[#####.....] 12/40 cells  ETA 0:31``.

    On a non-terminal stream it prints a line at most every ``every`` seconds
    (and at the end) instead of redrawing, so logs stay readable.
    """

    def __init__(self, unit: str, *, stream=None, width: int = 30, every: float = 5.0) -> None:
        self.unit, self.stream, self.width, self.every = unit, stream or sys.stderr, width, every
        self._last = -math.inf
        self._tty = getattr(self.stream, "isatty", lambda: False)()

    def __call__(self, done: int, total: int, eta: float | None = None) -> None:
        now = time.monotonic()
        final = done >= total
        if not self._tty and not final and now - self._last < self.every:
            return
        self._last = now
        frac = done / total if total else 1.0
        bar = "#" * int(round(frac * self.width))
        eta_txt = "" if eta is None or not math.isfinite(eta) else f"  ETA {int(eta) // 60}:{int(eta) % 60:02d}"
        line = f"[{bar:<{self.width}}] {done}/{total} {self.unit}{eta_txt}"
        if self._tty:
            self.stream.write("\r" + line + ("\n" if final else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
