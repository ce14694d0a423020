"""Progress of a run: a tqdm bar on a terminal or in a notebook, periodic lines in a log.

* terminal (stderr is a tty): ``tqdm`` bar, shown after :data:`SHOW_AFTER` seconds;
* Jupyter / IPython kernel: ``tqdm.auto`` (a widget where ipywidgets is installed, else
  the text bar);
* anything else (a batch job's log, a pipe): one line every :data:`LOG_EVERY` seconds
  (``TUMBLERSTUDY_PROGRESS_EVERY`` overrides it) and a last line at the end.

``enabled=False`` shows nothing.  ``auto=True`` (``run_study(quiet=None)``) shows the
bar on a terminal and in a notebook but no log lines (a library call in someone
else's script stays silent unless asked).
"""

from __future__ import annotations

import os
import sys
import time

SHOW_AFTER = 1.5
LOG_EVERY = 30.0


def _fmt_time(s):
    if s != s or s == float("inf"):
        return "--:--"
    s = int(round(s))
    h, r = divmod(s, 3600)
    m, s = divmod(r, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


def in_notebook() -> bool:
    ip = sys.modules.get("IPython")
    if ip is None:
        return False
    try:
        shell = ip.get_ipython()
    except Exception:  # pragma: no cover
        return False
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def _log_every():
    try:
        v = float(os.environ.get("TUMBLERSTUDY_PROGRESS_EVERY", LOG_EVERY))
        return v if v > 0 else LOG_EVERY
    except ValueError:
        return LOG_EVERY


def _sized_terminal(stream) -> bool:
    """A terminal a bar can redraw: it has a width (an unsized pty -- CI, ``ssh -t`` without
    a size -- reports 0 columns, and a bar there prints empty lines) and is not ``dumb``."""
    if os.environ.get("TERM", "") == "dumb":
        return False
    try:
        cols = os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, ValueError, OSError):
        return False
    return cols > 0


class Progress:
    def __init__(self, total: int, enabled: bool = True, stream=None, width: int = 30, auto=False):
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.total = total
        self.done = 0
        self.t0 = time.monotonic()
        self._bar = None
        self._last_log = self.t0
        self.mode = "off"
        if enabled and total > 0:
            try:
                tty = bool(isatty())
            except Exception:
                tty = False
            if in_notebook():
                self.mode = "notebook"
            elif tty and _sized_terminal(self.stream):
                self.mode = "terminal"
            elif not auto:
                self.mode = "log"
        if self.mode in ("notebook", "terminal"):
            try:
                import importlib.util

                if self.mode == "notebook" and importlib.util.find_spec("ipywidgets") is not None:
                    from tqdm.auto import tqdm  # a widget
                else:
                    from tqdm import tqdm  # text; a notebook's stderr honours the carriage return
            except ImportError:  # pragma: no cover - tqdm is a dependency
                self.mode = "log"
            else:
                self._bar = tqdm(total=total, unit="pt", file=self.stream,
                                 bar_format="{bar:30} {n_fmt}/{total_fmt} points  {rate_fmt}  "
                                            "elapsed {elapsed}  ETA {remaining}",
                                 delay=SHOW_AFTER,
                                 mininterval=0.1, dynamic_ncols=True, leave=True)
        self.every = _log_every()
        self._logged = None              # ``done`` at the last log line (never printed twice)

    def update(self, n: int):
        self.done += n
        if self._bar is not None:
            self._bar.update(n)
        elif self.mode == "log":
            now = time.monotonic()
            if now - self._last_log >= self.every:
                self._last_log = now
                self._line(now)

    def _line(self, now):
        if self._logged == self.done:
            return
        self._logged = self.done
        el = now - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        self.stream.write(f"tumblerstudy: {self.done}/{self.total} points "
                          f"({100.0 * self.done / self.total:.0f}%), {rate:.3g} pt/s, "
                          f"elapsed {_fmt_time(el)}, ETA {_fmt_time(eta)}\n")
        self.stream.flush()

    def close(self):
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.mode == "log" and time.monotonic() - self.t0 >= self.every:
            self._line(time.monotonic())
            self.mode = "off"
