"""Transcendental functions that give the same bits on every x86-64 CPU (docs/reproducibility.md).

Why
---
numpy's ``sin, cos, exp, log, arctan2, arccos, cbrt, ...`` pick their SIMD loop at run
time by the features of the processor (``NPY_DISABLE_CPU_FEATURES``): the AVX-512 loops of
an Intel CPU and the AVX2 loops of an AMD Zen 3 differ in the last bit.  ``math.sin``,
``math.cos`` (Python's and numba's) call the C library, whose x86-64 variants (FMA or not)
and versions differ too.  A last-bit difference in a seed grows to 1e-4 in the statistics
of a chaotic orbit within a few tens of periods, so every value that feeds an orbit is
computed here, with IEEE additions, multiplications, divisions and square roots only (no
FMA contraction, no fastmath): the result is the same bit for bit on every IEEE machine and
in scalar and vectorised code.

Functions (``@njit``; the array wrappers at the end are plain numpy callables)
------------------------------------------------------------------------------
``sincos_turn(u)`` -> ``(sin 2 pi u, cos 2 pi u)`` for any finite ``u`` (angles in turns,
    so the reduction ``u - round(u)`` and ``w = u - q / 4`` is exact); then
    :func:`.fastmath.sincos` on ``|2 pi w| <= pi / 4``.  Error: that of ``sincos`` (< 1
    ulp) plus the rounding of ``2 pi w`` (half an ulp of the angle).
``cbrt(v)``: real cube root, any finite ``v`` (``frexp``/``ldexp`` scaling, exact, to
    ``[0.5, 4)``, then Newton's iteration from a linear guess, a fixed 6 steps); within 1
    ulp of the correctly rounded root (``tests/test_reproducible.py`` checks it against
    mpmath).
``exp(x)``: ``x = k ln 2 + r`` (Cody-Waite, ``k ln2_hi`` exact), ``|r| <= ln 2 / 2``,
    Taylor polynomial of degree 13 (truncation < 1e-17), ``ldexp``; within ~1 ulp.
``log(x)``, ``x > 0``: ``x = m 2^e``, ``m`` in ``[sqrt(1/2), sqrt 2)``, ``log m = 2 atanh s``,
    ``s = (m - 1)/(m + 1)``, odd series to ``s^25`` (``|s| <= 0.172``); within ~1 ulp.
``atan2_xpos(y, x)``: :func:`.fastmath.atan2_xpos` (re-exported), ``x >= 0``.

Array forms for numpy code: :func:`sincos_turn_array`, :func:`cbrt_array`,
:func:`atan2_xpos_array` (float64 in, float64 out, any shape).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .fastmath import atan2_xpos, sincos

__all__ = ["sincos_turn", "cbrt", "exp", "log", "atan2_xpos", "sincos_turn_array", "cbrt_array",
           "atan2_xpos_array", "TWO_PI"]

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_INLINE = dict(_JIT, inline="always")

TWO_PI = 6.283185307179586
#: ln 2 split so that k * LN2_HI is exact for |k| < 2^20 (its low 32 bits are zero)
LN2_HI = 6.93147180369123816490e-01
LN2_LO = 1.90821492927058770002e-10
INV_LN2 = 1.4426950408889634
SQRT_HALF = 0.7071067811865476


@numba.njit(**_INLINE)
def sincos_turn(u):
    """``(sin 2 pi u, cos 2 pi u)`` for finite ``u`` (see the module docstring)."""
    f = u - np.floor(u + 0.5)          # exact: f in [-1/2, 1/2]
    q = np.floor(4.0 * f + 0.5)        # quadrant -2..2
    w = f - 0.25 * q                   # exact (Sterbenz), |w| <= 1/8
    s, c = sincos(TWO_PI * w)
    qi = int(q) & 3                    # -2 and 2 are the same quadrant
    if qi == 0:
        return s, c
    if qi == 1:
        return c, -s
    if qi == 2:
        return -s, -c
    return -c, s


@numba.njit(**_INLINE)
def cbrt(v):
    """Real cube root of finite ``v`` (see the module docstring); ``cbrt(+-0) = +-0``."""
    a = abs(v)
    if a == 0.0 or not math.isfinite(a):
        return v
    m, e = math.frexp(a)               # a = m 2^e, m in [0.5, 1)
    q = e // 3
    m = math.ldexp(m, e - 3 * q)       # in [0.5, 4): a = m 2^(3q)
    y = 0.7 + 0.23 * m                 # relative error < 0.13 on [0.5, 4)
    for _ in range(6):
        y = y - (y * y * y - m) / (3.0 * y * y)
    return math.copysign(math.ldexp(y, q), v)


@numba.njit(**_INLINE)
def exp(x):
    """``e^x`` for any ``x`` (see the module docstring)."""
    if not x < 709.8:
        return x if x != x else math.inf
    if x < -745.2:
        return 0.0
    k = np.floor(x * INV_LN2 + 0.5)
    r = (x - k * LN2_HI) - k * LN2_LO
    p = 1.0 / 6227020800.0
    for d in (479001600.0, 39916800.0, 3628800.0, 362880.0, 40320.0, 5040.0, 720.0,
              120.0, 24.0, 6.0, 2.0):
        p = 1.0 / d + r * p               # Horner: sum_{j>=2} r^(j-2) / j!
    ki = int(k)
    y = 1.0 + (r + r * r * p)
    # two steps keep 2^k representable near the ends of the range
    h = ki // 2
    return math.ldexp(math.ldexp(y, h), ki - h)


@numba.njit(**_INLINE)
def log(x):
    """Natural logarithm of ``x`` (NaN for ``x < 0``, ``-inf`` at 0)."""
    if not x > 0.0:
        return -math.inf if x == 0.0 else math.nan
    if x == math.inf:
        return x
    m, e = math.frexp(x)                  # x = m 2^e, m in [0.5, 1)
    if m < SQRT_HALF:
        m = 2.0 * m
        e -= 1
    s = (m - 1.0) / (m + 1.0)
    z = s * s
    p = 1.0 / 25.0
    for d in (23.0, 21.0, 19.0, 17.0, 15.0, 13.0, 11.0, 9.0, 7.0, 5.0, 3.0):
        p = 1.0 / d + z * p               # sum_j z^j / (2j + 1), from j = 1
    ef = float(e)
    return ef * LN2_HI + (ef * LN2_LO + (2.0 * s + 2.0 * s * (z * p)))


@numba.njit(**_JIT)
def _sincos_turn_loop(u, s, c):
    for i in range(u.shape[0]):
        s[i], c[i] = sincos_turn(u[i])


@numba.njit(**_JIT)
def _cbrt_loop(v, out):
    for i in range(v.shape[0]):
        out[i] = cbrt(v[i])


@numba.njit(**_JIT)
def _atan2_loop(y, x, out):
    for i in range(y.shape[0]):
        out[i] = atan2_xpos(y[i], x[i])


def _flat(a):
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64).ravel())


def sincos_turn_array(u):
    """``(sin 2 pi u, cos 2 pi u)`` of an array (``u`` in turns), same shape as ``u``."""
    f = _flat(u)
    s, c = np.empty_like(f), np.empty_like(f)
    _sincos_turn_loop(f, s, c)
    return s.reshape(np.shape(u)), c.reshape(np.shape(u))


def cbrt_array(v):
    """Real cube root of an array, same shape."""
    f = _flat(v)
    out = np.empty_like(f)
    _cbrt_loop(f, out)
    return out.reshape(np.shape(v))


def atan2_xpos_array(y, x):
    """``atan2(y, x)`` for ``x >= 0``, arrays broadcast together."""
    y, x = np.broadcast_arrays(np.asarray(y, dtype=np.float64), np.asarray(x, dtype=np.float64))
    out = np.empty(y.size)
    _atan2_loop(_flat(y), _flat(x), out)
    return out.reshape(y.shape)
