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
no FMA contraction and no fastmath flags for method ``exact``): ``select`` is ``np.where``
(or ``np.putmask`` on a fresh temporary),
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

# Numpy's cost on a few hundred lanes is its per-call overhead (~0.3-1 us a call against
# ~0.2 us of arithmetic), so the functions below make fewer calls for the same operations:
#   * a constant is a 0-d array (a Python float is converted at every call, ~0.14 us);
#   * independent results that undergo the same operation are rows of one array, each row
#     written in place by its producer (``out=``: no copy), and the operation runs once on
#     the stack (e.g. the Dekker split of ``t`` and ``den`` in atan2, the clamps of ``D`` and
#     ``A^2``); the rows of a stack can be read in another order through strided views.
# Elementwise, every lane still sees the compiled kernel's operations in its order.
_K = np.array          # a 0-d float64 constant: _K(0.5)
_ZERO, _ONE, _TWO, _HALF = _K(0.0), _K(1.0), _K(2.0), _K(0.5)
_HALF_PI, _WALL_SNAP, _TWO_OVER_PI = _K(HALF_PI), _K(WALL_SNAP), _K(TWO_OVER_PI)
_SPLITTER, _SPLIT_MAX = _K(SPLITTER), _K(SPLIT_MAX)
_P = tuple(_K(c) for c in P)
#: ``x * TAN_3PI8`` and ``x * TAN_PI8`` of atan2 in one call, ``(2, 1)`` against ``(n,)``
_TAN_BM = np.array([[TAN_3PI8], [TAN_PI8]])
#: atan2's ``(hi, lo)`` of pi/4 as a column
_HL_MID = np.array([[PIO4_HI], [PIO4_LO]])
#: sincos's ``qf * PIO2_HI`` and ``qf * PIO2_LO`` in one call
_PIO2_HL = np.array([[PIO2_HI], [PIO2_LO]])


def _horner(z, coef):
    """``c0 + z (c1 + z (c2 + ...))``: the nesting of :mod:`.model.fastmath`'s polynomials
    (``z * p`` then ``+ c``, in place on a fresh array: addition and multiplication commute)."""
    p = z * coef[-1]
    np.add(p, coef[-2], out=p)
    for c in coef[-3::-1]:
        np.multiply(p, z, out=p)
        np.add(p, c, out=p)
    return p


#: the sine and cosine polynomials side by side (rows), evaluated in one Horner pass on (2, n)
_SC = tuple(np.array([[s], [c]]) for s, c in zip(S, C))


def sincos(x):
    """:func:`.model.fastmath.sincos` of an array (``|x| < 3 pi / 4``)."""
    n = x.shape[0]
    qf = np.floor(x * _TWO_OVER_PI + _HALF)
    qhl = qf * _PIO2_HL                       # qf * PIO2_HI, qf * PIO2_LO
    r0 = x - qhl[0]
    ql = qhl[1]
    r = r0 - ql
    rl = (r0 - r) - ql
    z = r * r
    ps, pc = _horner(z, _SC)          # each row its own polynomial, in its own order
    B = np.empty((4, n))              # s, c, -s, -c
    np.add(r, rl + r * (z * ps), out=B[0])
    hz = _HALF * z
    w = _ONE - hz
    np.add(w, (((_ONE - w) - hz) - r * rl) + (z * z) * pc, out=B[1])
    np.negative(B[0:2], out=B[2:4])
    q0 = qf == _ZERO
    qp = qf > _ZERO
    # sn = q0 ? s : (qp ? c : -c),  cs = q0 ? c : (qp ? -s : s)
    sc = where(q0, B[0:2], where(qp, B[1:3], B[3::-3]))
    return np.copysign(sc[0], x), sc[1]


def atan2_xpos(y, x):
    """:func:`.model.fastmath.atan2_xpos` of arrays (``x >= 0``)."""
    n = y.shape[0]
    G = np.empty((3, n))                      # |y|, -|x|, |x|
    ay = np.abs(y, out=G[0])
    ax = np.abs(x, out=G[2])
    np.negative(ax, out=G[1])                 # -|x|
    bm = ay > ax * _TAN_BM                    # big, mid
    big, mid = bm[0], bm[1]
    NM = np.empty((2, n))
    nm = np.subtract(ay, ax, out=NM[0])
    dm = np.add(ay, ax, out=NM[1])
    ax_big = ax >= ay
    uv = where(ax_big, G[1::-1], G[0:2])      # u = ax_big ? -|x| : |y|,  v = ax_big ? |y| : -|x|
    E = np.empty((2, n))                      # en, ed
    np.subtract(uv[1], nm - uv[0], out=E[0])
    w2 = where(ax_big, G[0::2], G[2::-2])     # ax_big ? |y| : |x|,  ax_big ? |x| : |y|
    np.subtract(w2[0], dm - w2[1], out=E[1])
    # num = big ? -|x| : (mid ? nm : |y|),  den = big ? |y| : (mid ? dm : |x|)
    ND = where(big, G[1::-1], where(mid, NM, G[0::2]))
    num, den = ND[0], ND[1]
    # hi, lo = big ? (pi/2 hi, lo) : mid ? (pi/4 hi, lo) : 0: big implies mid (ax >= 0, and
    # ax * TAN_3PI8 >= ax * TAN_PI8 after rounding), so that is (big + mid) (pi/4 hi, lo), a
    # product by 0, 1 or 2 and thus exact (pi/2's hi and lo are twice pi/4's)
    HL = np.add(big, mid, dtype=np.float64) * _HL_MID
    dsafe = where(den != _ZERO, den, _ONE)
    TD = np.empty((2, n))                     # t, den: their Dekker splits in one pass
    t = np.divide(num, dsafe, out=TD[0])
    TD[1] = den
    ph = t * den
    ca = _SPLITTER * TD
    SP = np.empty((2, 2, n))                  # (th, dh), (tt, dt)
    np.subtract(ca, ca - TD, out=SP[0])
    np.subtract(TD, SP[0], out=SP[1])
    PR = SP[:, 0, None, :] * SP[None, :, 1, :]     # (th dh, th dt), (tt dh, tt dt)
    pl = ((PR[0, 0] - ph) + PR[0, 1] + PR[1, 0]) + PR[1, 1]
    in_mid = mid != big
    E = where(in_mid, E, _ZERO)
    en, ed = E[0], E[1]
    tl = (((num - ph) - pl) + (en - t * ed)) / dsafe
    tl = where((den > _ZERO) & (den < _SPLIT_MAX), tl, _ZERO)
    z = t * t
    p = _horner(z, _P)
    hi = HL[0]
    sh = hi + t
    el = t - (sh - hi)
    res = sh + ((el + HL[1]) + (tl / (_ONE + z) + t * (z * p)))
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


putmask = np.putmask


def _section(a, y, b, eps):
    """:func:`.model.closed_form._section`: ``(L2, a2, delta, u)``."""
    L2 = (_ONE - b) * (_ONE + b)
    a2 = a * a
    da = L2 - a2
    putmask(da, da < _ZERO, _ZERO)
    dlt = eps * np.sqrt(da)
    return L2, a2, dlt, y + dlt


def _clamp(v, hi):
    """``v`` clamped to ``[0, hi]`` in place (``v`` a fresh array; ``(2, n)`` against ``hi``
    ``(n,)`` too: putmask repeats its values, i.e. broadcasts them along the rows)."""
    putmask(v, v < _ZERO, _ZERO)
    putmask(v, v > hi, hi)
    return v


def _radius(lay, L2, D, om, r2):
    """:func:`.model.closed_form._radius`; ``om = 1 - eps^2``, ``r2 = a^2 + y^2 + b^2``."""
    r_l = _ONE - om * D
    putmask(r_l, r_l < _ZERO, _ZERO)
    putmask(r2, lay & (L2 > _ZERO), r_l)
    return np.sqrt(r2, out=r2)


def advance_rb(a, y, b, rot, radius=True):
    """:func:`.model.closed_form.advance_rb` (``fast=None``) of arrays, ``rot`` a
    :class:`Rotation`: ``(a_new, y_new, rb)`` (``rb`` is ``None`` with ``radius=False``: the
    compiled loop computes it and LLVM drops it unused).  Shared subexpressions (``a^2``,
    ``-y``, ``|X|^2``, ``1 - eps^2``) are computed once: the same operation on the same
    operands.  The selects of ``theta == 0`` and of a degenerate section are skipped where no
    lane has them: selecting nothing leaves every value as it is.  A select ``c ? p : q``
    whose ``q`` is a fresh temporary is ``putmask(q, c, p)`` (the same values, in place)."""
    eps, epi, e2, om = rot.eps, rot.epi, rot.e2, rot.om
    n = a.shape[0]
    L2, a2, dlt, u = _section(a, y, b, eps)
    lay = u > _ZERO
    ny = -y
    # streamline label and wall distance, layer and bulk forms (streamline_bf), as the rows
    # (D, A^2) of one array each: the layer's select and both clamps run once on the pair
    w_l = u / eps
    DAb = np.empty((2, n))                         # the bulk form
    DAl = np.empty((2, n))                         # the layer form
    np.divide(ny * (u + dlt), e2, out=DAl[0])
    np.add(a2, w_l * w_l, out=DAl[1])
    r2 = a2 + y * y + b * b                       # geometry.radius2
    W = _ONE - r2
    putmask(W, W < _WALL_SNAP, _ZERO)
    np.divide(W, om, out=DAb[0])
    np.add(a2, ((ny - dlt) * (ny + dlt)) / om, out=DAb[1])
    D, A2 = _clamp(where(lay, DAl, DAb), L2)
    # the two angles in one call on twice the lanes (elementwise: the same bits, half the calls)
    YX = np.empty((2, 2 * n))
    A = np.sqrt(A2, out=YX[0, :n])
    YX[0, n:] = a
    np.multiply(eps, np.sqrt(D), out=YX[1, :n])
    w = YX[1, n:]
    w[...] = ny
    putmask(w, lay, w_l)
    both = atan2_xpos(YX[0], YX[1])
    alpha_e, ang = both[:n], both[n:]
    T = epi + _TWO * alpha_e
    s_l = eps * (ang + _HALF_PI)
    putmask(s_l, s_l > epi, epi)
    s = epi + (alpha_e - ang)                     # s_b, then the select
    putmask(s, s < epi, epi)
    putmask(s, s > T, T)
    putmask(s, lay, s_l)
    # advance along the streamline
    s = s + rot.theta
    s = s - T * np.floor(s / T)
    putmask(s, s >= T, _ZERO)
    inl = s < epi
    ph = alpha_e - (s - epi)
    putmask(ph, inl, s / eps - _HALF_PI)
    sn, cs = sincos(ph)
    c = A * cs
    rt = A * A + e2 * D
    putmask(rt, inl, D + c * c)
    rt = np.sqrt(rt, out=rt)
    den = c + rt
    npos = ~(den > _ZERO)
    putmask(den, npos, _ONE)
    y_new = rot.neps * D / den                    # y_l, then the select
    putmask(y_new, npos, _ZERO)
    q = -rt * cs
    putmask(y_new, ~inl, q)
    putmask(rt, inl, A)
    a_new = rt * sn
    deg = L2 <= _ZERO
    if deg.any():
        putmask(a_new, deg, _ZERO)
        putmask(y_new, deg, _ZERO)
    if rot.keep_any:
        putmask(a_new, rot.keep, a)
        putmask(y_new, rot.keep, y)
    return a_new, y_new, (_radius(lay, L2, D, om, r2) if radius else None)


def wall_distance(a, y, b, eps):
    """``D = L^2 - A^2`` of :func:`.model.exact.streamline_state` (``streamline_bf``'s layer and
    bulk forms, clamped to ``[0, L2]``, ``0`` on a degenerate section) of arrays, ``eps`` an
    array of the lanes' layer depth."""
    e2 = eps * eps
    L2, a2, dlt, u = _section(a, y, b, eps)
    lay = u > _ZERO
    D = ((-y) * (u + dlt)) / e2
    W = _ONE - (a2 + y * y + b * b)               # geometry.radius2
    putmask(W, W < _WALL_SNAP, _ZERO)
    putmask(D, ~lay, W / (_ONE - e2))
    _clamp(D, L2)
    putmask(D, L2 <= _ZERO, _ZERO)
    return D


def bulk_radius(a, y, b, eps):
    """:func:`.model.closed_form.bulk_radius_bf` of arrays (the z rotation: ``a = x``, ``b = z``)."""
    e2 = eps * eps
    L2, a2, dlt, u = _section(a, y, b, eps)
    D = _clamp(((-y) * (u + dlt)) / e2, L2)
    return _radius(u > _ZERO, L2, D, _ONE - e2, a2 + y * y + b * b)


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
