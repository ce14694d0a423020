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

:func:`iterate` (and the callers in ``scenes/escape_numpy.py``, ``scenes/poincare_numpy.py``)
run the map from the shipped object code of the same closed form where
:mod:`tumblerstudy.native` loads it: the same bits, ~10x fewer CPU seconds.
"""

from __future__ import annotations

import os

import numpy as np

from . import native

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
#   * a result is written over a temporary that nothing else reads any more (``t -= u``,
#     ``np.sqrt(t, t)``, ``np.subtract(u, t, t)``) rather than into a fresh array: on a few
#     hundred lanes a fresh result costs ~0.1-0.15 us of allocation on top of the ~0.3 us of
#     the call.  ``t += u`` is ``t + u`` (IEEE addition and multiplication commute), and a
#     non-commutative operation keeps its operands' order through the ufunc's ``out``.
# Elementwise, every lane still sees the compiled kernel's operations in its order.
_mul, _add, _sub, _div = np.multiply, np.add, np.subtract, np.divide
_sqrt, _neg, _abs = np.sqrt, np.negative, np.abs
_K = np.array          # a 0-d float64 constant: _K(0.5)
_ZERO, _ONE, _TWO, _HALF = _K(0.0), _K(1.0), _K(2.0), _K(0.5)
_HALF_PI, _WALL_SNAP, _TWO_OVER_PI = _K(HALF_PI), _K(WALL_SNAP), _K(TWO_OVER_PI)
_SPLITTER, _SPLIT_MAX = _K(SPLITTER), _K(SPLIT_MAX)
_P = tuple(_K(c) for c in P)
#: ``x * TAN_3PI8`` and ``x * TAN_PI8`` of atan2 in one call, ``(2, 1)`` against ``(n,)``
_TAN_BM = np.array([[TAN_3PI8], [TAN_PI8]])
#: atan2's ``(hi, lo)`` of pi/4 as a column
_HL_MID = np.array([[PIO4_HI], [PIO4_LO]])
_PIO2_HI0, _PIO2_LO0 = _K(PIO2_HI), _K(PIO2_LO)


def _horner(z, coef):
    """``c0 + z (c1 + z (c2 + ...))``: the nesting of :mod:`.model.fastmath`'s polynomials
    (``z * p`` then ``+ c``, in place on a fresh array: addition and multiplication commute)."""
    p = z * coef[-1]
    p += coef[-2]
    for c in coef[-3::-1]:
        p *= z
        p += c
    return p


#: the sine and cosine polynomials side by side (rows), evaluated in one Horner pass on (2, n)
_SC = tuple(np.array([[s], [c]]) for s, c in zip(S, C))
#: up to this many lanes the pass runs on a flat (2 n,) array against flat coefficients (a
#: (2, n) operand broadcast against (2, 1) or (n,) costs numpy ~0.5 us more a call than
#: same-shape operands: ~6 us an advance on 480 lanes)
_FLAT_MAX = 4096
_sc_cache: dict = {}


def _sc_flat(n):
    """:data:`_SC` as flat ``(2 n,)`` coefficient arrays (sine's n times, then cosine's), kept
    for the last few lane counts."""
    c = _sc_cache.get(n)
    if c is None:
        if len(_sc_cache) >= 4:
            _sc_cache.pop(next(iter(_sc_cache)))
        c = _sc_cache[n] = tuple(np.repeat(np.array([sv, cv]), n) for sv, cv in zip(S, C))
    return c


def sincos(x):
    """:func:`.model.fastmath.sincos` of an array (``|x| < 3 pi / 4``)."""
    n = x.shape[0]
    qf = x * _TWO_OVER_PI
    qf += _HALF
    np.floor(qf, qf)
    r0 = qf * _PIO2_HI0
    _sub(x, r0, r0)                           # x - qf PIO2_HI
    ql = qf * _PIO2_LO0
    r = r0 - ql
    rl = r0 - r
    rl -= ql                                  # (r0 - r) - ql
    if n <= _FLAT_MAX:                # each half its own polynomial, in its own order
        Z = np.empty(2 * n)
        z = _mul(r, r, Z[:n])
        Z[n:] = z
        ps, pc = _horner(Z, _sc_flat(n)).reshape(2, n)
    else:
        z = r * r
        ps, pc = _horner(z, _SC)
    B = np.empty((4, n))              # s, c, -s, -c
    ps *= z
    ps *= r                           # r * (z * ps)
    ps += rl                          # rl + r * (z * ps)
    _add(r, ps, B[0])
    hz = _HALF * z
    w = _ONE - hz
    u = _ONE - w
    u -= hz
    r *= rl
    u -= r                            # ((1 - w) - hz) - r * rl
    z *= z
    z *= pc                           # (z * z) * pc
    u += z
    _add(w, u, B[1])
    _neg(B[0:2], B[2:4])
    q0 = qf == _ZERO
    qp = qf > _ZERO
    # sn = q0 ? s : (qp ? c : -c),  cs = q0 ? c : (qp ? -s : s)
    sc = where(q0, B[0:2], where(qp, B[1:3], B[3::-3]))
    return np.copysign(sc[0], x, sc[0]), sc[1]


def atan2_xpos(y, x):
    """:func:`.model.fastmath.atan2_xpos` of arrays (``x >= 0``)."""
    n = y.shape[0]
    G = np.empty((3, n))                      # |y|, -|x|, |x|
    ay = _abs(y, G[0])
    ax = _abs(x, G[2])
    _neg(ax, G[1])                            # -|x|
    bm = ay > ax * _TAN_BM                    # big, mid
    big, mid = bm[0], bm[1]
    NM = np.empty((2, n))
    nm = _sub(ay, ax, NM[0])
    dm = _add(ay, ax, NM[1])
    ax_big = ax >= ay
    uv = where(ax_big, G[1::-1], G[0:2])      # u = ax_big ? -|x| : |y|,  v = ax_big ? |y| : -|x|
    E = np.empty((2, n))                      # en, ed
    _sub(nm, uv[0], E[0])
    _sub(uv[1], E[0], E[0])                   # v - (nm - u)
    w2 = where(ax_big, G[0::2], G[2::-2])     # ax_big ? |y| : |x|,  ax_big ? |x| : |y|
    _sub(dm, w2[1], E[1])
    _sub(w2[0], E[1], E[1])
    # num = big ? -|x| : (mid ? nm : |y|),  den = big ? |y| : (mid ? dm : |x|)
    ND = where(big, G[1::-1], where(mid, NM, G[0::2]))
    num, den = ND[0], ND[1]
    # hi, lo = big ? (pi/2 hi, lo) : mid ? (pi/4 hi, lo) : 0: big implies mid (ax >= 0, and
    # ax * TAN_3PI8 >= ax * TAN_PI8 after rounding), so that is (big + mid) (pi/4 hi, lo), a
    # product by 0, 1 or 2 and thus exact (pi/2's hi and lo are twice pi/4's)
    HL = np.add(big, mid, dtype=np.float64) * _HL_MID
    dsafe = where(den != _ZERO, den, _ONE)
    TD = np.empty((2, n))                     # t, den: their Dekker splits in one pass
    t = _div(num, dsafe, TD[0])
    TD[1] = den
    ph = t * den
    ca = _SPLITTER * TD
    SP = np.empty((2, 2, n))                  # (th, dh), (tt, dt)
    _sub(ca, TD, SP[1])
    _sub(ca, SP[1], SP[0])                    # ca - (ca - TD)
    _sub(TD, SP[0], SP[1])
    PR = SP[:, 0, None, :] * SP[None, :, 1, :]     # (th dh, th dt), (tt dh, tt dt)
    pl = PR[0, 0] - ph
    pl += PR[0, 1]
    pl += PR[1, 0]
    pl += PR[1, 1]                            # ((th dh - ph) + th dt + tt dh) + tt dt
    in_mid = mid != big
    E = where(in_mid, E, _ZERO)
    en, ed = E[0], E[1]
    tl = num - ph
    tl -= pl
    ed *= t                                   # t * ed
    _sub(en, ed, ed)
    tl += ed                                  # ((num - ph) - pl) + (en - t * ed)
    tl /= dsafe
    np.putmask(tl, ~((den > _ZERO) & (den < _SPLIT_MAX)), _ZERO)
    z = t * t
    p = _horner(z, _P)
    hi = HL[0]
    sh = hi + t
    el = sh - hi
    _sub(t, el, el)                           # t - (sh - hi)
    el += HL[1]                               # el + lo
    q = _ONE + z
    _div(tl, q, q)                            # tl / (1 + z)
    p *= z
    p *= t                                    # t * (z * p)
    q += p
    el += q
    _add(sh, el, el)
    return np.copysign(el, y, el)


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
    L2 = _ONE - b
    L2 *= _ONE + b                            # (1 - b) * (1 + b)
    a2 = a * a
    da = L2 - a2
    putmask(da, da < _ZERO, _ZERO)
    _sqrt(da, da)
    da *= eps                                 # eps * sqrt(da)
    return L2, a2, da, y + da


def _clamp(v, hi):
    """``v`` clamped to ``[0, hi]`` in place (``v`` a fresh array; ``(2, n)`` against ``hi``
    ``(n,)`` too: putmask repeats its values, i.e. broadcasts them along the rows)."""
    putmask(v, v < _ZERO, _ZERO)
    putmask(v, v > hi, hi)
    return v


def _radius(lay, L2, D, om, r2):
    """:func:`.model.closed_form._radius`; ``om = 1 - eps^2``, ``r2 = a^2 + y^2 + b^2`` (a
    fresh array: written over)."""
    r_l = om * D
    _sub(_ONE, r_l, r_l)                      # 1 - om D
    putmask(r_l, r_l < _ZERO, _ZERO)
    putmask(r2, lay & (L2 > _ZERO), r_l)
    return _sqrt(r2, r2)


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
    t = u + dlt
    t *= ny
    _div(t, e2, DAl[0])                            # (-y (u + delta)) / eps^2
    _mul(w_l, w_l, DAl[1])
    DAl[1] += a2                                   # a2 + w_l^2
    r2 = y * y
    r2 += a2
    r2 += b * b                                    # geometry.radius2: a^2 + y^2 + b^2
    W = _ONE - r2
    putmask(W, W < _WALL_SNAP, _ZERO)
    _div(W, om, DAb[0])
    t = ny - dlt
    t *= ny + dlt
    t /= om
    _add(a2, t, DAb[1])                            # a2 + ((-y - delta)(-y + delta)) / om
    D, A2 = _clamp(where(lay, DAl, DAb), L2)
    # the two angles in one call on twice the lanes (elementwise: the same bits, half the calls)
    YX = np.empty((2, 2 * n))
    A = _sqrt(A2, YX[0, :n])
    YX[0, n:] = a
    t = _sqrt(D, YX[1, :n])
    t *= eps                                       # eps sqrt(D)
    w = YX[1, n:]
    w[...] = ny
    putmask(w, lay, w_l)
    both = atan2_xpos(YX[0], YX[1])
    alpha_e, ang = both[:n], both[n:]
    T = _TWO * alpha_e
    T += epi                                       # eps pi + 2 alpha_e
    s_l = ang + _HALF_PI
    s_l *= eps
    putmask(s_l, s_l > epi, epi)
    s = alpha_e - ang
    s += epi                                       # s_b, then the select
    putmask(s, s < epi, epi)
    putmask(s, s > T, T)
    putmask(s, lay, s_l)
    # advance along the streamline
    s += rot.theta
    q = s / T
    np.floor(q, q)
    q *= T
    s -= q                                         # s - T floor(s / T)
    putmask(s, s >= T, _ZERO)
    inl = s < epi
    ph = s - epi
    _sub(alpha_e, ph, ph)                          # alpha_e - (s - eps pi)
    q = s / eps
    q -= _HALF_PI
    putmask(ph, inl, q)
    sn, cs = sincos(ph)
    c = A * cs
    rt = A * A
    rt += e2 * D
    q = c * c
    q += D
    putmask(rt, inl, q)                            # inl ? D + c^2 : A^2 + eps^2 D
    _sqrt(rt, rt)
    den = c + rt
    npos = ~(den > _ZERO)
    putmask(den, npos, _ONE)
    y_new = rot.neps * D
    y_new /= den                                   # y_l, then the select
    putmask(y_new, npos, _ZERO)
    q = -rt
    q *= cs
    putmask(y_new, ~inl, q)
    putmask(rt, inl, A)
    a_new = rt
    a_new *= sn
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


def iterate(seeds, ez, ex, tz, tx, n_periods, path=False):
    """``Phi^n`` of the rows of ``seeds`` (``(m, 3)``; ``n < 0``: the inverse), protocol arrays
    per lane: ``(m, 3)``, or with ``path`` the positions after ``0..|n|`` periods
    ``(m, |n| + 1, 3)``.  The inverse rotates about x by ``-theta_x``, then about z by
    ``-theta_z``, as the kernel's ``stepper._closed_plain`` selects them."""
    n = int(n_periods)
    forward = n >= 0
    x, y, z = (np.array(seeds[:, k], dtype=np.float64) for k in range(3))
    if native.available():                      # the same operations, compiled (native.py)
        steps = np.empty((abs(n), 3, x.shape[0])) if path else None
        if forward:
            native.advance(x, y, z, ez, ex, tz, tx, n, path=steps)
        else:
            native.advance(x, y, z, ex, ez, -np.asarray(tx, dtype=np.float64),
                           -np.asarray(tz, dtype=np.float64), -n, inverse=True, path=steps)
        if not path:
            return np.column_stack([x, y, z])
        out = np.empty((x.shape[0], abs(n) + 1, 3))
        out[:, 0] = seeds
        out[:, 1:] = steps.transpose(2, 0, 1)
        return out
    if forward:
        r1, r2 = Rotation(ez, tz), Rotation(ex, tx)
    else:
        r1, r2 = Rotation(ex, -np.asarray(tx)), Rotation(ez, -np.asarray(tz))
    if path:
        out = np.empty((x.shape[0], abs(n) + 1, 3))
        out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = x, y, z
    for k in range(abs(n)):
        if forward:
            x, y, _ = advance_rb(x, y, z, r1, False)      # about z: a = x, b = z
            z, y, _ = advance_rb(z, y, x, r2, False)      # about x: a = z, b = x
        else:
            z, y, _ = advance_rb(z, y, x, r1, False)
            x, y, _ = advance_rb(x, y, z, r2, False)
        if path:
            out[:, k + 1, 0], out[:, k + 1, 1], out[:, k + 1, 2] = x, y, z
    return out if path else np.column_stack([x, y, z])


def radius_from_wall_distance(D, eps):
    """The bulk radius ``sqrt(max(1 - (1 - eps^2) D, 0))`` of a streamline with wall distance
    ``D`` (``eps`` a float): the last step of ``ts.bulk_radius`` on either path."""
    return np.sqrt(np.clip(1.0 - (1.0 - eps * eps) * D, 0.0, None))


#: set to "0" to run every small study and API call compiled (benchmarks that time the
#: kernels, debugging): :mod:`tumblerstudy.scenes.escape_numpy`, :mod:`tumblerstudy.api_numpy`
ENV_SWITCH = "TUMBLERSTUDY_NUMPY_LANES"


def enabled() -> bool:
    """Whether the numpy lanes may run (the environment variable :data:`ENV_SWITCH` is not "0")."""
    return os.environ.get(ENV_SWITCH, "1") != "0"
