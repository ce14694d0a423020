"""One-sentence argument checks of the public API (``ts.Protocol``, ``ts.iterate``, ...).

Each helper raises ``TypeError`` (wrong kind of value) or ``ValueError`` (a value out of
range) with one sentence naming the argument and what is allowed, before any numpy or
numba code can raise an ``OverflowError`` or a ``TypeError`` of its own.

* :func:`real_number` -- a finite real number (not a bool, a string, a complex number,
  ``None``, or an integer too large for a float);
* :func:`period_count` -- an integer number of periods within :data:`MAX_PERIODS`;
* :func:`plain_array` -- refuses masked arrays (their masks would be silently dropped);
* :func:`did_you_mean` -- the closest allowed name to a misspelt one, for the message.
"""

from __future__ import annotations

import math
import numbers

class ArgumentTypeError(TypeError, ValueError):
    """A wrong kind of argument: a ``TypeError``, and a ``ValueError`` too, so callers of
    the API that caught ``ValueError`` for bad arguments keep working."""


#: Largest |number of periods| any API call accepts (an int64 loop counter, with room).
MAX_PERIODS = 2**53


def real_number(name: str, value) -> float:
    """``value`` as a finite float, or ``TypeError``/``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArgumentTypeError(f"{name} must be a real number, got {type(value).__name__} {value!r:.60}")
    try:
        v = float(value)
    except (OverflowError, ValueError, TypeError):
        raise ValueError(f"{name} must be a finite real number; {str(value)[:40]}... does not fit "
                         "a float") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite real number, got {v!r}")
    return v


def period_count(name: str, value) -> int:
    """``value`` as an ``int`` number of periods with ``|value| <= MAX_PERIODS``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            f = float(value)
            if math.isfinite(f) and f.is_integer():
                value = int(f)
            else:
                raise ValueError(f"{name} must be a whole number of periods, got {value!r}")
        else:
            raise ArgumentTypeError(f"{name} must be an integer number of periods, got "
                            f"{type(value).__name__} {value!r:.60}")
    n = int(value)
    if abs(n) > MAX_PERIODS:
        raise ValueError(f"{name} must be at most 2**53 in magnitude, got {n}")
    return n


def plain_array(name: str, value):
    """Refuse a masked array (``numpy.ma``): the kernels would ignore its mask."""
    import numpy as np

    if isinstance(value, np.ma.MaskedArray):
        raise ArgumentTypeError(f"{name} is a masked array; its mask would be ignored: pass "
                        f"{name}.filled(...) or {name}[~{name}.mask] (plain values)")
    return value


def real_values(name: str, value, lo=None, hi=None, *, lo_open=False, hi_open=False,
                allowed=""):
    """Check a number or an array of numbers (numpy, xarray) without changing it: every
    value real, not NaN, within ``lo``/``hi`` (open where told).  Returns ``value``."""
    import numpy as np

    plain_array(name, value)
    try:
        a = np.asarray(value)
    except Exception:
        a = np.asarray(None)
    if a.dtype.kind not in "biuf":
        raise ArgumentTypeError(f"{name} must be a real number or an array of them, got "
                                f"{type(value).__name__} {value!r:.60}")
    a = a.astype(float, copy=False)
    rng = allowed or (("(" if lo_open else "[") + f"{lo}, {hi}" + (")" if hi_open else "]"))
    bad = np.isnan(a)
    if lo is not None:
        bad |= (a <= lo) if lo_open else (a < lo)
    if hi is not None:
        bad |= (a >= hi) if hi_open else (a > hi)
    if bad.any():
        raise ValueError(f"{name} must be in {rng}, got {float(a[bad].ravel()[0])!r}"
                         + (f" ({int(bad.sum())} values outside)" if bad.sum() > 1 else ""))
    return value


__all__ = ["ArgumentTypeError", "real_values", "MAX_PERIODS", "real_number", "period_count", "plain_array"]


def did_you_mean(word, choices) -> str:
    """``"did you mean 'theta_z'? "`` for the closest of ``choices`` to a misspelt
    ``word`` (difflib), else ``""``; put in front of the list of what is allowed."""
    import difflib

    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f"did you mean {close[0]!r}? " if close else ""
