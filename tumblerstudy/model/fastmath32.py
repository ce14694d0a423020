"""float32 polynomial ``sincos`` and ``atan2`` (and the float32 constants) of method ``exact32``.

The float32 twins of :mod:`.fastmath`: an AVX2 vector holds 8 float32 lanes against 4
float64 ones, and the polynomials are shorter (float32 needs ~1e-8 relative accuracy, not
~1e-17).  The closed form itself is written once, generic over the dtype
(:mod:`.closed_form`); :mod:`.precision` picks these functions for float32 arguments.

Polynomials (fitted for this module by iteratively reweighted least squares on
Chebyshev nodes, relative error; coefficients rounded to float32):

* ``sin r = r + r z S(z)``, degree 2 in ``z = r^2`` (3 terms) on ``|r| <= 1.02 pi/4``:
  4.4e-9 relative; ``cos r = 1 - z/2 + z^2 C(z)``, 3 terms: 1.4e-10;
* ``atan t = t + t z P(z)``, 5 terms on ``|t| <= 1.02 tan(pi/8)``: 8.4e-10;

all well below half a float32 ulp (3e-8), so the error is that of the float32
evaluation (a few ulps), as with the C library's ``atan2f``/``sinf``/``cosf``.  Every
literal is a ``np.float32`` constant, so no operation is promoted to float64
(``tests/test_integrators.py`` checks the IR).
"""


from __future__ import annotations

import math

import numba
import numpy as np

from .fastmath import select

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_INLINE = dict(_JIT, inline="always")

f32 = np.float32
F0 = f32(0.0)
F1 = f32(1.0)
F2 = f32(2.0)
FH = f32(0.5)
FPI = f32(math.pi)
FPIO2 = f32(math.pi / 2)
FPIO2_LO = f32(math.pi / 2 - float(f32(math.pi / 2)))
FPIO4 = f32(math.pi / 4)
FPIO4_LO = f32(math.pi / 4 - float(f32(math.pi / 4)))
FTWO_OVER_PI = f32(2.0 / math.pi)
FTAN_PI8 = f32(math.tan(math.pi / 8))
FTAN_3PI8 = f32(math.tan(3 * math.pi / 8))
#: float32 twin of :data:`.exact.WALL_SNAP`: ``1 - |X|^2`` below 4 float32 ulps counts as 0.
WALL_SNAP32 = f32(4.0 * 2.0 ** -23)
#: Veltkamp splitter for float32 (2^12 + 1) and the magnitude below which it cannot overflow.
FSPLIT = f32(4097.0)
FSPLIT_MAX = f32(1e30)

S1, S2, S3 = f32(-0.16666653752326965), f32(0.00833206344395876), f32(-0.00019502134819049388)
C1, C2, C3 = f32(0.04166664183139801), f32(-0.0013887184904888272), f32(2.4418128305114806e-05)
P1, P2, P3 = f32(-0.3333331048488617), f32(0.19998237490653992), f32(-0.14238913357257843)
P4, P5 = f32(0.10558436810970306), f32(-0.05985993519425392)


@numba.njit(**_INLINE)
def sincos32(x):
    """``(sin x, cos x)`` in float32 for ``|x| < 3 pi / 4``.

    As :func:`.fastmath.sincos`: the rounding error ``rl`` of the reduced argument is
    carried into both polynomials.
    """
    qf = np.floor(x * FTWO_OVER_PI + FH)
    r0 = x - qf * FPIO2
    ql = qf * FPIO2_LO
    r = r0 - ql
    rl = (r0 - r) - ql
    z = r * r
    s = r + (rl + r * (z * (S1 + z * (S2 + z * S3))))
    hz = FH * z
    w = F1 - hz
    c = w + ((((F1 - w) - hz) - r * rl) + (z * z) * (C1 + z * (C2 + z * C3)))
    q0 = qf == F0
    qp = qf > F0
    sn = select(q0, s, select(qp, c, -c))
    cs = select(q0, c, select(qp, -s, s))
    return np.copysign(sn, x), cs


@numba.njit(**_INLINE)
def atan2_xpos32(y, x):
    """float32 ``atan2(y, x)`` for ``x >= 0``; ``atan2_xpos32(0, 0) = 0``.

    As :func:`.fastmath.atan2_xpos`: octant reduction, the exact rounding errors of the
    middle octant's ``y - x``, ``y + x`` (Fast2Sum) and of the quotient (Dekker's
    product with the float32 splitter ``2^12 + 1``) corrected to first order.
    """
    ay = np.abs(y)
    ax = np.abs(x)
    big = ay > ax * FTAN_3PI8
    mid = ay > ax * FTAN_PI8
    nm = ay - ax
    dm = ay + ax
    ax_big = ax >= ay
    u = select(ax_big, -ax, ay)
    v = select(ax_big, ay, -ax)
    en = v - (nm - u)
    ed = select(ax_big, ay, ax) - (dm - select(ax_big, ax, ay))
    num = select(big, -ax, select(mid, nm, ay))
    den = select(big, ay, select(mid, dm, ax))
    hi = select(big, FPIO2, select(mid, FPIO4, F0))
    lo = select(big, FPIO2_LO, select(mid, FPIO4_LO, F0))
    dsafe = select(den != F0, den, F1)
    t = num / dsafe
    ph = t * den
    ca = FSPLIT * t
    th = ca - (ca - t)
    tt = t - th
    cb = FSPLIT * den
    dh = cb - (cb - den)
    dt = den - dh
    pl = ((th * dh - ph) + th * dt + tt * dh) + tt * dt
    in_mid = mid != big
    en = select(in_mid, en, F0)
    ed = select(in_mid, ed, F0)
    tl = (((num - ph) - pl) + (en - t * ed)) / dsafe
    tl = select((den > F0) & (den < FSPLIT_MAX), tl, F0)
    z = t * t
    p = P1 + z * (P2 + z * (P3 + z * (P4 + z * P5)))
    sh = hi + t
    el = t - (sh - hi)
    res = sh + ((el + lo) + (tl / (F1 + z) + t * (z * p)))
    return np.copysign(res, y)


