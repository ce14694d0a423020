"""The dtype of the closed form: its constants and its ``sincos``/``atan2``, picked by argument type.

The closed form of Appendix A (:mod:`.closed_form`) and the geometry (:mod:`.geometry`) are
written once; numba compiles them for float64 (method ``exact``) and for float32 (method
``exact32``) from the type of their arguments.  What differs between the two is here and
only here:

* :func:`consts` -- the literals of the formulas as constants of the argument's type
  ``(0, 1, 2, 1/2, pi, wall snap, wrap negative phases)``; a float64 literal in float32 code
  would promote every operation after it to float64;
* :func:`sincos` / :func:`atan2_xpos` -- the polynomials of :mod:`.fastmath` (float64) or
  :mod:`.fastmath32` (float32).

All three are ``@overload`` s inlined into the caller at numba-IR level
(``inline="always"``), so the generated code is that of the hand-written twins they
replace: the constants fold, and a flag such as "wrap negative phases" (float32 only) is a
compile-time ``False`` in float64 code that LLVM removes.
"""

from __future__ import annotations

import math

from numba import types
from numba.extending import overload

from . import fastmath as _f64
from . import fastmath32 as _f32
from .fastmath32 import F0, F1, F2, FH, FPI, WALL_SNAP32

_JIT = dict(cache=True, nogil=True, error_model="numpy")

PI = math.pi
#: ``1 - |X|^2`` below this counts as 0 (the wall), float64.  Rounding |X|^2 of a point on
#: the wall leaves a residue of a few 1e-16, and near the free-surface corners (x = ±L,
#: y = 0) a streamline at wall distance W has layer depth ~ eps sqrt(W): without the snap,
#: a wall point would come back ~1e-9 off the wall there.  float32: :data:`WALL_SNAP32`.
WALL_SNAP = 1e-15


def consts(x):
    """``(zero, one, two, half, pi, wall_snap, wrap_negative)`` in the type of ``x`` (njit only).

    ``wrap_negative``: whether the phase after ``s - T floor(s / T)`` is also reset when it
    rounds below 0 (float32; in float64 that rounding does not occur and the test is absent).
    """
    raise NotImplementedError("consts is for numba-compiled code")


def sincos(x):
    """``(sin x, cos x)`` of the type of ``x`` for ``|x| < 3 pi / 4`` (njit only)."""
    raise NotImplementedError("sincos is for numba-compiled code")


def atan2_xpos(y, x):
    """``atan2(y, x)`` for ``x >= 0`` in the type of the arguments (njit only)."""
    raise NotImplementedError("atan2_xpos is for numba-compiled code")


def _c64(x):
    return 0.0, 1.0, 2.0, 0.5, PI, WALL_SNAP, False


def _c32(x):
    return F0, F1, F2, FH, FPI, WALL_SNAP32, True


@overload(consts, inline="always", jit_options=_JIT)
def _ov_consts(x):
    if x == types.float32:
        return _c32
    if x == types.float64:
        return _c64
    return None


@overload(sincos, inline="always", jit_options=_JIT)
def _ov_sincos(x):
    if x == types.float32:
        return _f32.sincos32.py_func
    if x == types.float64:
        return _f64.sincos.py_func
    return None


@overload(atan2_xpos, inline="always", jit_options=_JIT)
def _ov_atan2(y, x):
    if y == types.float32 and x == types.float32:
        return _f32.atan2_xpos32.py_func
    if y == types.float64 and x == types.float64:
        return _f64.atan2_xpos.py_func
    return None
