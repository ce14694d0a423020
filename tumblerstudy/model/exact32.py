"""Method ``exact32``: the exact map of :mod:`.exact` in float32, on the same vectorised lanes.

``exact32`` exists to trade accuracy for speed and memory.  It is the closed form of
:mod:`.closed_form` (streamline label, phase, modulo the period, rebuild; same wall snap,
same selects) compiled for float32 arguments: every quantity in float32, with the float32
polynomial ``atan2`` and ``sincos`` of :mod:`.fastmath32` (re-exported here) picked by
:mod:`.precision`.  An AVX2 vector holds 8 float32 lanes against 4 float64 ones, and the
polynomials are shorter, so the lane kernel runs about twice as fast as the float64 one
(``benchmarks/bench_lanes.py`` prints the ratio).  No float64 operation is left in the
float32 code (``tests/test_integrators.py`` checks the IR).  The lanes of ``exact32`` are
those of every method (:mod:`.stepper`, :mod:`.driver`).
"""

from __future__ import annotations

import numba

from .closed_form import advance_rb
from .fastmath32 import (C1, C2, C3, F0, F1, F2, FH, FPI, FPIO2, FPIO2_LO,  # noqa: F401
                         FPIO4, FPIO4_LO, FSPLIT, FSPLIT_MAX, FTAN_3PI8, FTAN_PI8,
                         FTWO_OVER_PI, P1, P2, P3, P4, P5, S1, S2, S3, WALL_SNAP32,
                         atan2_xpos32, f32, sincos32)

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: the float32 name of the one closed form (:func:`.closed_form.advance_rb`)
_advance_rb32 = advance_rb


@numba.njit(**_JIT)
def advance32(a, y, b, eps, theta):
    """Advance ``(a, y)`` in section ``b`` by ``theta`` (float32 scalars)."""
    a_new, y_new, rb = advance_rb(a, y, b, eps, theta)
    return a_new, y_new


@numba.njit(**_JIT)
def period_map32(x, y, z, eps_z, eps_x, theta_z, theta_x):
    """float32 Phi: z rotation then x rotation (float32 scalars; same bits as the lanes)."""
    x, y = advance32(x, y, z, eps_z, theta_z)
    z, y = advance32(z, y, x, eps_x, theta_x)
    return x, y, z


@numba.njit(**_JIT)
def inverse_period_map32(x, y, z, eps_z, eps_x, theta_z, theta_x):
    z, y = advance32(z, y, x, eps_x, -theta_x)
    x, y = advance32(x, y, z, eps_z, -theta_z)
    return x, y, z
