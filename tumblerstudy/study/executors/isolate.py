"""Running a plugin's kernel so that it cannot take the run down.

* :data:`CAUGHT`: what a kernel may raise and still only fail its points -- every
  ``Exception``, ``SystemExit`` (a ``sys.exit`` in a plugin must not end the command
  with exit 0 and no archive, nor kill a dask worker thread) and, off the main thread,
  ``KeyboardInterrupt`` (a real Ctrl-C lands only in the main thread; on the inline
  executor it still interrupts the run).
* :func:`check_result`: a kernel's results must have the declared shape and a dtype
  that converts to the declared one without loss (no strings, no objects, no complex
  values into a real variable: those become failed points, not an internal error nor
  a silently dropped imaginary part).
* :func:`quiet_stdout`: while a plugin's kernel runs, what it prints goes to the log
  (logger ``tumblerstudy.plugin``), never into the command's stdout.  Only Python-level
  writes to ``sys.stdout`` are caught; a compiled kernel writing to file descriptor 1
  directly is not.
"""

from __future__ import annotations

import contextlib
import io
import logging
import sys
import threading

import numpy as np

log = logging.getLogger("tumblerstudy.plugin")


def caught(exc: BaseException) -> bool:
    """Does ``exc``, raised by an output's kernel, only fail its points?"""
    if isinstance(exc, (Exception, SystemExit)):
        return True
    return isinstance(exc, KeyboardInterrupt) and threading.current_thread() is not threading.main_thread()


_SAFE = {"f": "biuf", "i": "biu", "u": "bu", "b": "b", "c": "biufc"}


def check_result(out, var, value, shape, strict=True):
    """``value`` as an array, or :class:`ValueError` unless it has ``shape`` and a dtype
    storable as ``var``'s.  ``strict=False`` (built-in outputs, whose results are
    tested) checks the leading dimension only, as before."""
    a = np.asarray(value)
    if not strict:
        if a.shape[:1] != tuple(shape)[:1]:
            raise ValueError(f"{out.name}.{var.name}: expected leading dimension {shape[0]}, "
                             f"got shape {a.shape}")
        return a
    want = np.dtype(var.dtype)
    if a.dtype.kind not in _SAFE.get(want.kind, want.kind):
        raise ValueError(f"{out.name}.{var.name}: result of dtype {a.dtype} ({a.dtype.kind!r}); "
                         f"expected numbers storable as {want}")
    if a.shape != tuple(shape):
        raise ValueError(f"{out.name}.{var.name}: result of shape {a.shape}; expected {tuple(shape)}")
    return a


class _Router(io.TextIOBase):
    """``sys.stdout`` while plugins run: a thread in :func:`quiet_stdout` writes to the log."""

    def __init__(self, real):
        self.real = real
        self.local = threading.local()

    def _quiet(self):
        return getattr(self.local, "depth", 0) > 0

    def write(self, s):
        if self._quiet():
            for line in str(s).splitlines():
                if line.strip():
                    log.info("plugin output: %s", line)
            return len(s)
        return self.real.write(s)

    def flush(self):
        if not self._quiet():
            self.real.flush()

    def __getattr__(self, name):
        return getattr(self.real, name)


_lock = threading.Lock()


@contextlib.contextmanager
def quiet_stdout(enabled=True):
    if not enabled:
        yield
        return
    with _lock:
        router = sys.stdout if isinstance(sys.stdout, _Router) else None
        if router is None:
            router = _Router(sys.stdout)
            sys.stdout = router
    router.local.depth = getattr(router.local, "depth", 0) + 1
    try:
        yield
    finally:
        router.local.depth -= 1
