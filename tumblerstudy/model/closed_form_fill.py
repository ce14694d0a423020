"""The closed form at any fill fraction, written once for float64 and float32.

The model and every formula are derived in ``docs/fill_fraction.md`` (sections 1-2, and the
replacement table of section 8); :mod:`.fill_closed_form` is the plain-Python reference these
kernels are tested against.  ``ys`` is the height of the free surface (``protocol.YS``,
computed once per protocol where the record is built), so no kernel solves the volume cubic.

The formulas are those of :mod:`.closed_form` in the shifted depth ``y' = y - ys`` on the
chord ``L^2 = 1 - b^2 - ys^2``, with the bulk quadratic, a full-range ``atan2`` / ``sincos``
(an arc about the axis may exceed pi above half full), the rigid core (a bulk circle that never
meets the layer turns rigidly, period 2 pi) and two failure codes:

* :data:`CORNER` (``ys < 0``): a layer streamline with ``D < w*^2`` crosses the wall (the
  stated field has no closed circuit there);
* :data:`OUTSIDE` (``ys < 0``): a section with no material (``L^2 <= 0 < R^2``).

A failing lane keeps its point.  At ``ys == 0.0`` every new term is an exact no-op in IEEE
arithmetic (``y - 0.0 == y``, ``x + (+-0.0) == x`` for the nonzero ``x`` that occur, the
reflections of the full-range functions are not taken), so the results are bit for bit those of
:func:`.closed_form.advance_rb` (``tests/test_fill_kernel.py`` checks it on points that include
the surface, the wall, the axis and the degenerate sections).  The stepper nevertheless runs
:func:`.closed_form.advance_rb` itself on blocks whose lanes are all half full.
"""

from __future__ import annotations

import numba
import numpy as np

from .fastmath import select
from .geometry import bulk_w, chord2, depth, radius2
from .precision import atan2_xpos, consts, sincos

_INLINE = dict(cache=True, nogil=True, error_model="numpy", inline="always")

#: Lane status codes of the closed form (next to :mod:`.ode`'s 1, 2).
CORNER, OUTSIDE = 3, 4
STATUS_TEXT = {CORNER: "corner: a layer streamline crosses the wall (fill < 1/2)",
               OUTSIDE: "no material in this section (fill < 1/2)"}


@numba.njit(**_INLINE)
def atan2_full(y, x):
    """``atan2(y, x)`` on ``[-pi, pi]`` from :func:`.precision.atan2_xpos` of ``|x|``
    (for ``x >= 0`` exactly ``atan2_xpos(y, x)``)."""
    Z, O, TWO, H, PI, SNAP, W = consts(x)
    neg = x < Z
    t = atan2_xpos(y, select(neg, -x, x))
    return select(neg, select(y < Z, -PI, PI) - t, t)


@numba.njit(**_INLINE)
def sincos_full(x):
    """``(sin x, cos x)`` for ``|x| <= pi`` (a reflection about ``pi/2``; for
    ``|x| <= pi/2`` exactly :func:`.precision.sincos`)."""
    Z, O, TWO, H, PI, SNAP, W = consts(x)
    big = (x > H * PI) | (x < -H * PI)
    r = select(big, select(x > Z, PI - x, -PI - x), x)
    sn, cs = sincos(r)
    return sn, select(big, -cs, cs)


@numba.njit(**_INLINE)
def advance_fill(a, y, b, eps, theta, ys):
    """Advance ``(a, y)`` in the section ``b`` by ``theta`` (any sign) in a tumbler filled
    below ``y = ys``: ``(a_new, y_new, rb, status)``, ``rb`` the bulk radius of the input
    point (``|X|`` in the bulk, ``sqrt(1 - (1 - eps^2) D - 2 eps ys sqrt(D))`` in the layer),
    ``status`` 0, :data:`CORNER` or :data:`OUTSIDE` (the point is returned unchanged)."""
    Z, O, TWO, H, PI, SNAP, WRAP = consts(a)
    epi = eps * PI
    e2 = eps * eps
    om = O - e2
    R2 = chord2(b)
    L2 = R2 - ys * ys
    a2 = a * a
    dlt = depth(a, L2, eps)
    yp = y - ys
    u = yp + dlt
    lay = u > Z
    # layer label (the paper's, in the shifted depth)
    w_l = u / eps
    D_l = (-yp) * (u + dlt) / e2
    A2_l = a2 + w_l * w_l
    # bulk label: the circle about the axis meets the interface at w (the quadratic)
    W = O - radius2(a, y, b)
    W = select(W < SNAP, Z, W)
    up = ys > Z
    w = bulk_w(W, eps, ys)
    D_b = select(up, w * w, (W - TWO * eps * ys * w) / om)
    beyond = up & (a2 > L2)              # beyond the chord's end (f > 1/2): delta^2 < 0
    P = select(beyond, yp * yp + e2 * (a2 - L2), (-yp - dlt) * (-yp + dlt))
    A2_b = a2 + (P + TWO * ys * (yp + eps * w)) / om
    core = up & (~lay) & ((w * w > L2) | (L2 <= Z))
    D = select(lay, D_l, D_b)
    A2 = select(lay, A2_l, A2_b)
    D = select(D < Z, Z, D)
    D = select(D > L2, L2, D)
    A2 = select(A2 < Z, Z, A2)
    A2 = select(A2 > L2, L2, A2)
    A = np.sqrt(A2)
    sq = np.sqrt(D)
    alpha_e = atan2_full(A, eps * sq - ys)
    T = select(core, TWO * PI, epi + TWO * alpha_e)
    # phase
    ang = atan2_full(a, select(lay, w_l, -y))
    s_l = eps * (ang + H * PI)
    s_l = select(s_l > epi, epi, s_l)
    s_b = epi + (alpha_e - ang)
    s_b = select(s_b < epi, epi, s_b)
    s_b = select(s_b > T, T, s_b)
    s = select(lay, s_l, select(core, PI - ang, s_b))
    # advance along the streamline
    s = s + theta
    s = s - T * np.floor(s / T)
    s = select((s >= T) | (WRAP & (s < Z)), Z, s)
    # rebuild (layer: phi; bulk: alpha from the downward vertical; core: the rigid angle)
    inl = (s < epi) & (~core)
    sn, cs = sincos_full(select(inl, s / eps - H * PI,
                                select(core, PI - s, alpha_e - (s - epi))))
    c = A * cs
    rb2 = A * A + (e2 * D + ys * (ys - TWO * eps * sq))
    rt = np.sqrt(select(inl, D + c * c, select(core, a2 + y * y, rb2)))
    den = c + rt
    pos = den > Z
    y_l = select(pos, -eps * D / select(pos, den, O), Z)
    a_new = select(inl, A, rt) * sn
    y_new = select(inl, y_l - (Z - ys), -rt * cs)       # y_l + ys (y_l exactly at ys = +0.0)
    # failures keep the point; degenerate section (|b| = 1) and theta == 0 as advance_rb
    corner = (ys < Z) & lay & (D < (TWO * eps * ys / om) * (TWO * eps * ys / om))
    outside = (ys < Z) & (L2 <= Z) & (R2 > Z)
    fail = corner | outside
    deg = R2 <= Z
    keep = (theta == Z) | fail
    a_new = select(keep, a, select(deg, Z, a_new))
    y_new = select(keep, y, select(deg, Z, y_new))
    st = select(corner, np.int8(CORNER), select(outside, np.int8(OUTSIDE), np.int8(0)))
    r_l = O - om * D - TWO * eps * ys * sq
    r_l = select(r_l < Z, Z, r_l)
    rb = np.sqrt(select(lay & (L2 > Z), r_l, a2 + y * y + b * b))
    return a_new, y_new, rb, st


@numba.njit(**_INLINE)
def bulk_radius_fill(a, y, b, eps, ys):
    """The ``rb`` of :func:`advance_fill` alone (the same operations on the same inputs)."""
    Z, O, TWO, H, PI, SNAP, WRAP = consts(a)
    e2 = eps * eps
    L2 = chord2(b) - ys * ys
    a2 = a * a
    dlt = depth(a, L2, eps)
    yp = y - ys
    u = yp + dlt
    lay = u > Z
    D = (-yp) * (u + dlt) / e2
    D = select(D < Z, Z, D)
    D = select(D > L2, L2, D)
    r_l = O - (O - e2) * D - TWO * eps * ys * np.sqrt(D)
    r_l = select(r_l < Z, Z, r_l)
    return np.sqrt(select(lay & (L2 > Z), r_l, a2 + y * y + b * b))
