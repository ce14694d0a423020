"""A dependency-free progress bar: points done / total, rate, ETA, on stderr.

Shown only when enabled, the stream is a terminal, and the run has lasted longer
than :data:`SHOW_AFTER` seconds; redrawn at most 10 times a second.
"""

from __future__ import annotations

import sys
import time

SHOW_AFTER = 1.5


def _fmt_time(s):
    if s != s or s == float("inf"):
        return "--:--"
    s = int(round(s))
    h, r = divmod(s, 3600)
    m, s = divmod(r, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    def __init__(self, total: int, enabled: bool = True, stream=None, width: int = 30):
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.enabled = bool(enabled and total > 0 and isatty())
        self.total = total
        self.done = 0
        self.width = width
        self.t0 = time.monotonic()
        self._last = 0.0
        self._shown = False

    def update(self, n: int):
        self.done += n
        if not self.enabled:
            return
        now = time.monotonic()
        el = now - self.t0
        if el < SHOW_AFTER or (now - self._last < 0.1 and self.done < self.total):
            return
        self._last = now
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        fill = int(self.width * self.done / self.total)
        bar = "#" * fill + "-" * (self.width - fill)
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} points  {rate:.3g} pt/s  "
                          f"elapsed {_fmt_time(el)}  ETA {_fmt_time(eta)} ")
        self.stream.flush()
        self._shown = True

    def close(self):
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
