"""The float64 closed form of :mod:`.model.closed_form` in plain numpy: nothing to compile.

(Outside :mod:`tumblerstudy.model` on purpose: importing anything of that package imports
Numba and defines its kernels, ~0.25 s, which a small study that runs here does not need.)

What it is for
--------------
A small study (the README's quickstart: 480 tracers x 1000 periods) costs the exact map
~0.03 s of CPU, but the first run after an install spends ~15 s compiling the Numba kernels
it calls (issue 22).  This module evaluates the same closed form over whole arrays of
lanes with numpy ufuncs, so a small study runs at once, cold or warm; :mod:`tumblerstudy.
scenes.escape_numpy` drives it for ``escape_rate``.  It imports no Numba.

The same bits as the compiled kernel
------------------------------------
Every function here performs the operations of its compiled twin, in the same order, with
IEEE additions, multiplications, divisions and square roots only (the compiled kernels use
no FMA contraction and no fastmath flags for method ``exact``): ``select`` is ``np.where``,
``math.copysign`` is ``np.copysign``, the polynomials of :mod:`.model.fastmath` are evaluated in
the same Horner order.  Elementwise IEEE arithmetic rounds the same in a numpy loop as in a
vectorised LLVM loop, so the results equal the kernel's bit for bit on every input
(``tests/test_numpy_lanes.py`` checks it against ``ts.iterate`` and against the Numba
``escape_rate``).  An edit of :mod:`.model.closed_form`, :mod:`.model.geometry` or :mod:`.model.fastmath` must be
mirrored here; that test fails otherwise.

Float64 and method ``exact`` only (no reciprocal form, no float32, half full: ``ys = 0``).
"""

from __future__ import annotations

import numpy as np

# the constants of model.fastmath and model.precision (float64), repeated here so that this module
# imports no Numba; tests/test_numpy_lanes.py checks that they are the same numbers
PI = 3.141592653589793
HALF_PI = 0.5 * PI
WALL_SNAP = 1e-15
PIO2_HI = 1.5707963267948966
PIO2_LO = 6.123233995736766e-17
PIO4_HI = 0.7853981633974483
PIO4_LO = 3.061616997868383e-17
TAN_PI8 = 0.41421356237309503
TAN_3PI8 = 2.414213562373095
TWO_OVER_PI = 0.6366197723675814
SPLITTER = 134217729.0
SPLIT_MAX = 1e300
S = (-0.1666666666666662, 0.008333333333319651, -0.00019841269827577815, 2.755731291298078e-06,
     -2.5050635503602426e-08, 1.588966002750348e-10)
C = (0.041666666666666644, -0.001388888888887971, 2.480158729194694e-05, -2.755731484737892e-07,
     2.087576798729777e-09, -1.1361039960526487e-11)
P = (-0.3333333333333322, 0.19999999999951226, -0.14285714279481782, 0.11111110732193541,
     -0.09090895969687111, 0.0769202429604167, -0.06662660232129311, 0.058444595420475726,
     -0.050231413810281116, 0.03763964296309256, -0.017429501616068144)
TWO_PI = 6.283185307179586

where = np.where


def _horner(z, coef):
    """``c0 + z (c1 + z (c2 + ...))``: the nesting of :mod:`.model.fastmath`'s polynomials."""
    p = coef[-1]
    for c in coef[-2::-1]:
        p = c + z * p
    return p


#: the sine and cosine polynomials side by side (rows), evaluated in one Horner pass on (2, n)
_SC = tuple(np.array([[s], [c]]) for s, c in zip(S, C))


def sincos(x):
    """:func:`.model.fastmath.sincos` of an array (``|x| < 3 pi / 4``)."""
    qf = np.floor(x * TWO_OVER_PI + 0.5)
    r0 = x - qf * PIO2_HI
    ql = qf * PIO2_LO
    r = r0 - ql
    rl = (r0 - r) - ql
    z = r * r
    ps, pc = _horner(z, _SC)          # each row its own polynomial, in its own order
    s = r + (rl + r * (z * ps))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + ((((1.0 - w) - hz) - r * rl) + (z * z) * pc)
    q0 = qf == 0.0
    qp = qf > 0.0
    sn = where(q0, s, where(qp, c, -c))
    cs = where(q0, c, where(qp, -s, s))
    return np.copysign(sn, x), cs


def atan2_xpos(y, x):
    """:func:`.model.fastmath.atan2_xpos` of arrays (``x >= 0``)."""
    ay = np.abs(y)
    ax = np.abs(x)
    nax = -ax
    big = ay > ax * TAN_3PI8
    mid = ay > ax * TAN_PI8
    nm = ay - ax
    dm = ay + ax
    ax_big = ax >= ay
    u = where(ax_big, nax, ay)
    v = where(ax_big, ay, nax)
    en = v - (nm - u)
    ed = where(ax_big, ay, ax) - (dm - where(ax_big, ax, ay))
    num = where(big, nax, where(mid, nm, ay))
    den = where(big, ay, where(mid, dm, ax))
    hi = where(big, PIO2_HI, where(mid, PIO4_HI, 0.0))
    lo = where(big, PIO2_LO, where(mid, PIO4_LO, 0.0))
    dsafe = where(den != 0.0, den, 1.0)
    t = num / dsafe
    ph = t * den
    ca = SPLITTER * t
    th = ca - (ca - t)
    tt = t - th
    cb = SPLITTER * den
    dh = cb - (cb - den)
    dt = den - dh
    pl = ((th * dh - ph) + th * dt + tt * dh) + tt * dt
    in_mid = mid != big
    en = where(in_mid, en, 0.0)
    ed = where(in_mid, ed, 0.0)
    tl = (((num - ph) - pl) + (en - t * ed)) / dsafe
    tl = where((den > 0.0) & (den < SPLIT_MAX), tl, 0.0)
    z = t * t
    p = _horner(z, P)
    sh = hi + t
    el = t - (sh - hi)
    res = sh + ((el + lo) + (tl / (1.0 + z) + t * (z * p)))
    return np.copysign(res, y)


def sincos_turn(u):
    """:func:`.model.detmath.sincos_turn` of an array (angles in turns)."""
    f = u - np.floor(u + 0.5)
    q = np.floor(4.0 * f + 0.5)
    w = f - 0.25 * q
    s, c = sincos(TWO_PI * w)
    qi = q.astype(np.int64) & 3
    sn = where(qi == 0, s, where(qi == 1, c, where(qi == 2, -s, -c)))
    cs = where(qi == 0, c, where(qi == 1, -s, where(qi == 2, -c, s)))
    return sn, cs


class Rotation:
    """The per-lane constants of one rotation (layer depth ``eps``, angle ``theta``), computed
    once per run rather than once per period: the kernel's ``eps pi``, ``eps^2``, ``1 - eps^2``,
    ``-eps`` (the same operations on the same inputs, so the same values), and which lanes
    have ``theta == 0``."""

    def __init__(self, eps, theta):
        self.eps = np.asarray(eps, dtype=np.float64)
        self.theta = np.asarray(theta, dtype=np.float64)
        self.epi = self.eps * PI
        self.e2 = self.eps * self.eps
        self.om = 1.0 - self.e2
        self.neps = -self.eps
        self.keep = self.theta == 0.0
        self.keep_any = bool(self.keep.any())


def _section(a, y, b, eps):
    """:func:`.model.closed_form._section`: ``(L2, a2, delta, u)``."""
    L2 = (1.0 - b) * (1.0 + b)
    a2 = a * a
    da = L2 - a2
    da = where(da < 0.0, 0.0, da)
    dlt = eps * np.sqrt(da)
    return L2, a2, dlt, y + dlt


def _clamp(v, hi):
    v = where(v < 0.0, 0.0, v)
    return where(v > hi, hi, v)


def _radius(lay, L2, D, om, r2):
    """:func:`.model.closed_form._radius`; ``om = 1 - eps^2``, ``r2 = a^2 + y^2 + b^2``."""
    r_l = 1.0 - om * D
    r_l = where(r_l < 0.0, 0.0, r_l)
    return np.sqrt(where(lay & (L2 > 0.0), r_l, r2))


def advance_rb(a, y, b, rot, radius=True):
    """:func:`.model.closed_form.advance_rb` (``fast=None``) of arrays, ``rot`` a
    :class:`Rotation`: ``(a_new, y_new, rb)`` (``rb`` is ``None`` with ``radius=False``: the
    compiled loop computes it and LLVM drops it unused).  Shared subexpressions (``a^2``,
    ``-y``, ``|X|^2``, ``1 - eps^2``) are computed once: the same operation on the same
    operands.  The selects of ``theta == 0`` and of a degenerate section are skipped where no
    lane has them: selecting nothing leaves every value as it is."""
    eps, epi, e2, om = rot.eps, rot.epi, rot.e2, rot.om
    L2, a2, dlt, u = _section(a, y, b, eps)
    lay = u > 0.0
    ny = -y
    # streamline label and wall distance, layer and bulk forms (streamline_bf)
    w_l = u / eps
    D_l = (ny * (u + dlt)) / e2
    A2_l = a2 + w_l * w_l
    r2 = a2 + y * y + b * b                       # geometry.radius2
    W = 1.0 - r2
    W = where(W < WALL_SNAP, 0.0, W)
    D_b = W / om
    A2_b = a2 + ((ny - dlt) * (ny + dlt)) / om
    D = _clamp(where(lay, D_l, D_b), L2)
    A2 = _clamp(where(lay, A2_l, A2_b), L2)
    A = np.sqrt(A2)
    # the two angles in one call on twice the lanes (elementwise: the same bits, half the calls)
    n = A.shape[0]
    both = atan2_xpos(np.concatenate([A, a]), np.concatenate([eps * np.sqrt(D),
                                                              where(lay, w_l, ny)]))
    alpha_e, ang = both[:n], both[n:]
    T = epi + 2.0 * alpha_e
    s_l = eps * (ang + HALF_PI)
    s_l = where(s_l > epi, epi, s_l)
    s_b = epi + (alpha_e - ang)
    s_b = where(s_b < epi, epi, s_b)
    s_b = where(s_b > T, T, s_b)
    s = where(lay, s_l, s_b)
    # advance along the streamline
    s = s + rot.theta
    s = s - T * np.floor(s / T)
    s = where(s >= T, 0.0, s)
    inl = s < epi
    sn, cs = sincos(where(inl, s / eps - HALF_PI, alpha_e - (s - epi)))
    c = A * cs
    rt = np.sqrt(where(inl, D + c * c, A * A + e2 * D))
    den = c + rt
    pos = den > 0.0
    y_l = where(pos, rot.neps * D / where(pos, den, 1.0), 0.0)
    a_new = where(inl, A, rt) * sn
    y_new = where(inl, y_l, -rt * cs)
    deg = L2 <= 0.0
    if deg.any():
        a_new = where(deg, 0.0, a_new)
        y_new = where(deg, 0.0, y_new)
    if rot.keep_any:
        a_new = where(rot.keep, a, a_new)
        y_new = where(rot.keep, y, y_new)
    return a_new, y_new, (_radius(lay, L2, D, om, r2) if radius else None)


def bulk_radius(a, y, b, eps):
    """:func:`.model.closed_form.bulk_radius_bf` of arrays (the z rotation: ``a = x``, ``b = z``)."""
    e2 = eps * eps
    L2, a2, dlt, u = _section(a, y, b, eps)
    D = _clamp(((-y) * (u + dlt)) / e2, L2)
    return _radius(u > 0.0, L2, D, 1.0 - e2, a2 + y * y + b * b)


def period_rb(x, y, z, rz, rx):
    """One forward period of every lane (:func:`.model.stepper._closed_forward`), ``rz``/``rx``
    the :class:`Rotation` s about z and x: ``(x, y, z, rb)``, ``rb`` the bulk radius of the
    state before it."""
    x, y, r = advance_rb(x, y, z, rz)              # about z: a = x, b = z
    z, y, _ = advance_rb(z, y, x, rx, False)       # about x: a = z, b = x
    return x, y, z, r


def iterate(seeds, ez, ex, tz, tx, n_periods):
    """``Phi^n`` of the rows of ``seeds`` (``(n, 3)``), protocol arrays per lane (forward only)."""
    x, y, z = (np.array(seeds[:, k], dtype=np.float64) for k in range(3))
    rz, rx = Rotation(ez, tz), Rotation(ex, tx)
    for _ in range(int(n_periods)):
        x, y, z, _r = period_rb(x, y, z, rz, rx)
    return np.column_stack([x, y, z])
