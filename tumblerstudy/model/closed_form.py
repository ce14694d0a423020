"""The closed form of Appendix A, written once and compiled for float64 and float32.

One rotation about z (or x, with x and z exchanged) moves ``(a, y)`` in the section ``b``
along its streamline (module docstring of :mod:`.exact` for the formulation): the state
``(A, D, s, T)`` -- streamline label, ``D = L^2 - A^2``, phase and period -- then
``s -> (s + theta) mod T`` and the position rebuilt from the new phase.  The functions
here are branch-free (both the layer and the bulk formulas are evaluated and selected with
:func:`.fastmath.select`) and ``inline="always"``, so that a loop over a block of lanes of
them vectorises.

They are generic over the dtype: numba compiles them from the type of ``a, y, b, eps,
theta`` -- float64 for method ``exact`` (:mod:`.exact`), float32 for ``exact32``
(:mod:`.exact32`) -- with the constants and the ``sincos``/``atan2`` of that type
(:mod:`.precision`) and the shape of :mod:`.geometry`.  The float64 and float32 kernels are
therefore the same source; their results are bit for bit those of the hand-written twins
they replaced (``tests/test_lanes.py``, ``tests/test_model_reference.py``,
``tests/test_fastmath.py``).

* :func:`streamline_bf` -- the state of a point (what :func:`.exact.streamline_state` returns);
* :func:`advance_rb` -- the advance by ``theta`` and the bulk radius of the input point;
* :func:`bulk_radius_bf` -- the bulk radius alone (a third of the code: cold compile).

The same source also gives the form with fewer divisions of methods ``exact_fast`` and
``exact32_fast``: pass ``fast=True`` (its *type* selects, at compile time) and the divisions by
``eps``, ``eps^2``, ``1 - eps^2`` and ``T`` become products with reciprocals computed once per
rotation (:func:`quot`); the stepper compiles the loops that inline it with LLVM's
``contract`` and ``arcp`` flags (:mod:`.stepper`).  With the default ``fast=None`` the
reciprocals are never used (LLVM removes them) and the operations are ``exact``'s.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from .fastmath import select
from .geometry import chord2, depth, radius2
from .precision import atan2_xpos, consts, sincos

_INLINE = dict(cache=True, nogil=True, error_model="numpy", inline="always")


def _is_fast(fast):
    """Whether the numba type of the argument ``fast`` selects the reciprocal form."""
    return not isinstance(fast, (types.NoneType, types.Omitted))


@intrinsic
def quot(typingctx, fast, x, d, r):
    """``x / d`` (``fast`` None: ``exact``) or ``x * r`` with ``r = 1 / d`` computed once by the
    caller (``fast`` a bool: ``exact_fast``), chosen by the type of ``fast`` at compile time.
    The division is the instruction numba emits for ``x / d`` (``error_model="numpy"``)."""
    if not (x == d == r and isinstance(x, types.Float)):
        return None
    recip = _is_fast(fast)

    def codegen(context, builder, sig, args):
        _, xv, dv, rv = args
        return builder.fmul(xv, rv) if recip else builder.fdiv(xv, dv)

    return x(fast, x, d, r), codegen


@intrinsic
def is_fast(typingctx, fast):
    """The compile-time constant "``fast`` selects the reciprocal form" (see :func:`quot`)."""
    flag = _is_fast(fast)

    def codegen(context, builder, sig, args):
        return context.get_constant(types.boolean, flag)

    return types.boolean(fast), codegen


@numba.njit(**_INLINE)
def _section(a, y, b, eps):
    """``(L2, a2, delta, u, in_layer)``: the section's chord, ``a^2``, the interface depth
    at ``a``, the height ``u = y + delta`` above the interface and ``u > 0``."""
    zero = consts(a)[0]
    L2 = chord2(b)
    a2 = a * a
    dlt = depth(a, L2, eps)
    u = y + dlt
    return L2, a2, dlt, u, u > zero


@numba.njit(**_INLINE)
def _radius(lay, L2, D, e2, a2, y, b):
    """Bulk radius of a point: ``|X|`` in the bulk (and on a degenerate section),
    ``sqrt(1 - (1 - eps^2) D)`` in the layer (the semantics of ``tumblerstudy.bulk_radius``)."""
    c = consts(a2)
    zero = c[0]
    one = c[1]
    r_l = one - (one - e2) * D
    r_l = select(r_l < zero, zero, r_l)
    return np.sqrt(select(lay & (L2 > zero), r_l, a2 + y * y + b * b))


@numba.njit(**_INLINE)
def streamline_bf(a, y, b, eps, fast=None):
    """``(A, D, L2, s, T, in_layer, alpha_e, a2)`` of the point ``(a, y)`` in the section ``b``.

    ``A``: streamline label, ``D = L^2 - A^2`` (a form that never cancels near the wall),
    ``s`` the phase (time since entering the layer, ``0 <= s <= T``), ``T`` the period
    ``eps pi + 2 alpha_e``.  Interface points count as bulk.  No test of a degenerate
    section (``L2 <= 0``): the callers select their own values there.  ``fast``: the
    reciprocal form (module docstring, :func:`quot`).
    """
    Z, O, TWO, H, PI, SNAP, _ = consts(a)
    epi = eps * PI
    e2 = eps * eps
    ie = O / eps                     # the reciprocals of the fast form (unused by exact)
    om = O - e2
    iom = O / om
    L2, a2, dlt, u, lay = _section(a, y, b, eps)
    # streamline label and wall distance, layer and bulk forms
    w_l = quot(fast, u, eps, ie)
    D_l = quot(fast, (-y) * (u + dlt), e2, ie * ie)
    A2_l = a2 + w_l * w_l
    W = O - radius2(a, y, b)
    W = select(W < SNAP, Z, W)
    D_b = quot(fast, W, om, iom)
    A2_b = a2 + quot(fast, (-y - dlt) * (-y + dlt), om, iom)
    D = select(lay, D_l, D_b)
    A2 = select(lay, A2_l, A2_b)
    D = select(D < Z, Z, D)
    D = select(D > L2, L2, D)
    A2 = select(A2 < Z, Z, A2)
    A2 = select(A2 > L2, L2, A2)
    A = np.sqrt(A2)
    alpha_e = atan2_xpos(A, eps * np.sqrt(D))
    T = epi + TWO * alpha_e
    # phase
    ang = atan2_xpos(a, select(lay, w_l, -y))   # w > 0 in the layer, -y >= 0 in the bulk
    s_l = eps * (ang + H * PI)
    s_l = select(s_l > epi, epi, s_l)
    s_b = epi + (alpha_e - ang)
    s_b = select(s_b < epi, epi, s_b)
    s_b = select(s_b > T, T, s_b)
    s = select(lay, s_l, s_b)
    return A, D, L2, s, T, lay, alpha_e, a2


@numba.njit(**_INLINE)
def advance_rb(a, y, b, eps, theta, fast=None):
    """Advance ``(a, y)`` in the section ``b`` by a rotation of angle ``theta`` (any sign).

    Returns ``(a_new, y_new, rb)``: the advanced point and ``rb``, the bulk radius of the
    *input* point (:func:`_radius`; a lane driver gets it for a few flops and a square root
    from the state the advance computes anyway).  ``theta == 0`` returns the point
    unchanged (exactly); a degenerate section (``|b| = 1``) gives ``(0, 0)``.  ``fast``
    (a bool): the reciprocal form of ``exact_fast`` (``1/eps``, ``1/(1 - eps^2)``, ``1/T``: four
    divisions fewer; each reciprocal adds a rounding; NaN/inf propagate alike).
    """
    Z, O, TWO, H, PI, SNAP, WRAP = consts(a)
    epi = eps * PI
    e2 = eps * eps
    A, D, L2, s, T, lay, alpha_e, a2 = streamline_bf(a, y, b, eps, fast)
    # advance along the streamline
    s = s + theta
    s = s - T * np.floor(quot(fast, s, T, O / T))
    # floor rounding at an exact multiple (and, with a reciprocal, rounding either way)
    s = select((s >= T) | ((WRAP | is_fast(fast)) & (s < Z)), Z, s)
    # rebuild the position (layer: phi, bulk: alpha; both in [-pi/2, pi/2])
    inl = s < epi
    sn, cs = sincos(select(inl, quot(fast, s, eps, O / eps) - H * PI, alpha_e - (s - epi)))
    c = A * cs
    rt = np.sqrt(select(inl, D + c * c, A * A + e2 * D))
    den = c + rt
    pos = den > Z
    y_l = select(pos, -eps * D / select(pos, den, O), Z)
    a_new = select(inl, A, rt) * sn
    y_new = select(inl, y_l, -rt * cs)
    # degenerate section (|b| = 1) and theta == 0 (returned exactly)
    deg = L2 <= Z
    keep = theta == Z
    a_new = select(keep, a, select(deg, Z, a_new))
    y_new = select(keep, y, select(deg, Z, y_new))
    return a_new, y_new, _radius(lay, L2, D, e2, a2, y, b)


@numba.njit(**_INLINE)
def bulk_radius_bf(a, y, b, eps):
    """The ``rb`` of :func:`advance_rb` alone (no advance): the same operations on the same
    inputs, bit for bit -- where ``rb`` uses ``D`` (the layer) it is the layer's ``D``,
    clamped to ``[0, L^2]`` as there."""
    zero = consts(a)[0]
    e2 = eps * eps
    L2, a2, dlt, u, lay = _section(a, y, b, eps)
    D = (-y) * (u + dlt) / e2
    D = select(D < zero, zero, D)
    D = select(D > L2, L2, D)
    return _radius(lay, L2, D, e2, a2, y, b)
