"""Counts and durations in human units for what ``tumblerstudy plan`` and ``run`` print:
``4.0 h``, ``12 min``, ``3.2 s``, ``14,300``."""

from __future__ import annotations

import math

#: (seconds per unit, unit), largest first.
_UNITS = ((86400.0, "d"), (3600.0, "h"), (60.0, "min"), (1.0, "s"), (1e-3, "ms"), (1e-6, "us"))


def fmt_duration(seconds) -> str:
    """``seconds`` in the largest unit that keeps the number >= 1 (under 2 days in hours):
    one decimal below 10 (``4.0 h``, ``3.2 s``), whole numbers from 10 up (``12 min``)."""
    s = float(seconds)
    if not math.isfinite(s):
        return "unknown time" if s != s else "forever"
    if s == 0:
        return "0 s"
    for size, unit in _UNITS:
        if unit == "d" and abs(s) < 2 * 86400:
            continue
        if abs(s) >= size or unit == "us":
            v = s / size
            return f"{v:.1f} {unit}" if abs(v) < 10 else f"{v:,.0f} {unit}"
    return f"{s:.3g} s"  # pragma: no cover


def fmt_count(n) -> str:
    """A count with thousands separators (``14,300``); a non-integral or huge value with
    three significant digits (``2.5``, ``1.2e+18``)."""
    x = float(n)
    if math.isfinite(x) and x.is_integer() and abs(x) < 1e15:
        return f"{int(x):,}"
    return f"{x:.3g}"
