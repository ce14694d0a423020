"""Exact piecewise-analytic single-axis advance (paper, Appendix A) as numba kernels.

Formulation
-----------
Rotation about z leaves z fixed; in the cross-section of half-length
``L = sqrt(1 - z^2)`` a point moves along a closed streamline made of

* a bulk arc of solid-body rotation (Eqs. xoft_sb, yoft_sb):
  ``x = rho sin(alpha)``, ``y = -rho cos(alpha)``, ``d alpha/dt = -1``;
* a flowing-layer arc (Eqs. xoft_fl, yoft_fl): with ``u = y + delta(x)`` the height
  above the interface ``y = -delta(x) = -eps sqrt(L^2 - x^2)``,
  ``x = A sin(phi)``, ``u / eps = A cos(phi)``, ``d phi/dt = 1/eps``.

Both arcs belong to the same streamline label ``A``: the streamline enters the
layer at ``x1 = -A`` (Eq. x1_from_sbr / x1_from_fl, ``A = |x1|``).  The paper's
``varkappa(x1, y1) = x1^2 - L^2`` turns Eq. yoft_fl into the ``(A, phi)`` form
above, which is exact and needs no ``asin`` of a ratio that can round past 1.

The state of a point on its streamline is ``(A, D, s)`` with
``D = L^2 - A^2`` (computed in a form that never cancels near the wall):

* layer ``(u > 0)``:  ``A^2 = x^2 + (u/eps)^2``,  ``D = (-y)(u + delta)/eps^2``;
* bulk  ``(u <= 0)``: ``A^2 = x^2 + (-y - delta)(-y + delta)/(1 - eps^2)``,
  ``D = (1 - |X|^2)/(1 - eps^2)``;

and the phase ``s`` (time since entering the layer), ``0 <= s < T`` with the
streamline period (Eq. period)

    ``T(A) = eps*pi + 2*atan2(A, eps*sqrt(D))``,

``eps*pi`` of it in the layer (paper, Appendix A.4).  Advancing by ``theta`` is
``s -> (s + theta) mod T``; any number of circuits, and negative ``theta`` runs
the rotation backwards (the inverse map).  Positions are rebuilt as

* layer ``(s < eps*pi)``: ``phi = s/eps - pi/2``, ``x = A sin(phi)``,
  ``y = -eps D / (A cos(phi) + sqrt(D + A^2 cos^2(phi)))``  (``<= 0`` by construction);
* bulk: ``alpha = atan2(A, eps sqrt D) - (s - eps*pi)``, ``rho = sqrt(A^2 + eps^2 D)``.

Rotation about x is the same map with x and z exchanged (paper section 2.2): the
kernels below take the flow coordinate ``a`` (x for z-rotation, z for x-rotation),
the depth ``y`` and the transverse coordinate ``b`` (held fixed).

Arithmetic and speed
--------------------
Every angle above is bounded (``phi, alpha`` in ``[-pi/2, pi/2]``; the ``atan2``
arguments have a known-sign second argument), so the public path uses the inline
polynomial ``atan2_xpos`` and ``sincos`` of :mod:`.fastmath` (<= 1 ulp) instead of
the C library's.  :func:`advance` is written branch-free (layer and bulk formulas both
evaluated, then selected), and the array kernels run the period loop over blocks of
:data:`BLOCK` tracers whose inner loop LLVM vectorises (AVX2 lanes of 4): about 3x the
throughput of the same map with C-library calls (``benchmarks/bench_exact.py``).  All
paths (scalar :func:`period_map`, :func:`iterate_kernel`, the driver of every method
(:mod:`.driver`), :func:`streamline_state` + :func:`position`) perform the same IEEE
operations and agree bit for bit.  The previous implementation, with ``math.atan2``,
``math.sin``, ``math.cos``, is a test reference now (``tests/reference_libm.py``, also
used by ``benchmarks/bench_exact.py``); the two differ by the last-ulp differences of
those functions, which the map amplifies only where it is itself ill-conditioned
(``tests/test_fastmath.py``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .closed_form import advance_rb, bulk_radius_bf, streamline_bf
from .fastmath import atan2_xpos, select, sincos
from .precision import WALL_SNAP  # noqa: F401  (the wall snap, for the record)

_JIT = dict(cache=True, nogil=True, error_model="numpy")
PI = math.pi
#: numba-IR inlining for the branch-free building blocks of the lane loops (LLVM does
#: not inline bodies this big by itself, and a call in the loop stops vectorisation).
_INLINE = dict(_JIT, inline="always")

# the closed form itself is written once for both precisions (.closed_form); these are its
# float64 names (numba compiles them for float64 from the arguments' type)
_advance_rb = advance_rb
_bulk_radius_bf = bulk_radius_bf


@numba.njit(**_JIT)
def streamline_state(a, y, b, eps):
    """Return ``(A, D, L2, s, T, in_layer)`` of the point ``(a, y)`` in the section ``b``.

    ``A`` is the streamline label (``|x1|``, Eq. x1_from_sbr/x1_from_fl), ``D = L^2 - A^2``,
    ``s`` the phase (time since the streamline last entered the layer) and ``T``
    its period (Eq. period).  The point is in the layer iff ``y > -delta(a)``
    (Eq. vel_z); interface points count as bulk, as in the paper.  The state of
    :func:`.closed_form.streamline_bf` (the operations of :func:`advance`); on a degenerate
    section (``|b| >= 1``) ``(0, 0, 0, 0, eps pi, False)``.  The C-library twin is
    ``streamline_state_libm`` of ``tests/reference_libm.py``.
    """
    A, D, L2, s, T, lay, alpha_e, a2 = streamline_bf(a, y, b, eps)
    deg = L2 <= 0.0
    return (select(deg, 0.0, A), select(deg, 0.0, D), select(deg, 0.0, L2),
            select(deg, 0.0, s), select(deg, eps * PI, T), select(deg, False, lay))


@numba.njit(**_JIT)
def position(A, D, eps, s):
    """Point ``(a, y)`` at phase ``s`` (``0 <= s <= T``) on the streamline ``(A, D)``.

    Same arithmetic as :func:`advance`; the C-library twin is in ``tests/reference_libm.py``.
    """
    epi = eps * PI
    if s < epi:
        phi = s / eps - 0.5 * PI
        sn, cs = sincos(phi)
        a = A * sn
        c = A * cs
        den = c + math.sqrt(D + c * c)
        y = 0.0
        if den > 0.0:
            y = -eps * D / den
        return a, y
    alpha = atan2_xpos(A, eps * math.sqrt(D)) - (s - epi)
    sn, cs = sincos(alpha)
    rho = math.sqrt(A * A + eps * eps * D)
    return rho * sn, -rho * cs


@numba.njit(**_INLINE)
def _advance_bf(a, y, b, eps, theta):
    """Branch-free :func:`advance`: both the layer and the bulk formulas are evaluated
    and selected (:func:`.fastmath.select`), so that a loop over tracers of it
    vectorises.  The operations (and so the results, bit for bit) are those of
    :func:`streamline_state` followed by :func:`position`.  (:func:`.closed_form.advance_rb`
    without the bulk radius; LLVM drops the unused square root.)
    """
    a_new, y_new, rb = _advance_rb(a, y, b, eps, theta)
    return a_new, y_new


@numba.njit(**_JIT)
def advance(a, y, b, eps, theta):
    """Advance ``(a, y)`` in section ``b`` by a rotation of angle ``theta`` (any sign).

    ``theta == 0`` returns the point unchanged (exactly, not up to the round-off of
    the round trip through streamline coordinates).  Inline polynomial ``atan2`` and
    ``sincos`` (:mod:`.fastmath`); the C-library twin is in ``tests/reference_libm.py``.
    """
    return _advance_bf(a, y, b, eps, theta)


@numba.njit(**_JIT)
def period_map(x, y, z, eps_z, eps_x, theta_z, theta_x):
    """One period Phi: rotate about z by theta_z, then about x by theta_x."""
    x, y = advance(x, y, z, eps_z, theta_z)
    z, y = advance(z, y, x, eps_x, theta_x)
    return x, y, z


@numba.njit(**_JIT)
def inverse_period_map(x, y, z, eps_z, eps_x, theta_z, theta_x):
    """Phi^{-1}: undo the x rotation, then the z rotation."""
    z, y = advance(z, y, x, eps_x, -theta_x)
    x, y = advance(x, y, z, eps_z, -theta_z)
    return x, y, z


#: Tracers per block of the lane kernels: the block's coordinates stay in L1 while
#: the period loop runs over it.
BLOCK = 256


@numba.njit(**_JIT)
def _lanes(bx, by, bz, m, eps_z, eps_x, theta_z, theta_x, forward):
    """One period (``forward``) or one inverse period for the ``m`` tracers of a block.

    The loop body is branch-free (the direction is a select on a loop-invariant flag)
    and LLVM vectorises it.  ``_advance_bf`` is inlined at two sites only: compile
    time grows quickly with the number of inlined copies.
    """
    e1 = select(forward, eps_z, eps_x)
    e2 = select(forward, eps_x, eps_z)
    t1 = select(forward, theta_z, -theta_x)
    t2 = select(forward, theta_x, -theta_z)
    for j in range(m):
        x = bx[j]
        y = by[j]
        z = bz[j]
        # first rotation: about z (a = x, b = z) forward, about x (a = z, b = x) inverse
        a, y = _advance_bf(select(forward, x, z), y, select(forward, z, x), e1, t1)
        x = select(forward, a, x)
        z = select(forward, z, a)
        # second rotation: the other axis
        a, y = _advance_bf(select(forward, z, x), y, select(forward, x, z), e2, t2)
        z = select(forward, a, z)
        x = select(forward, x, a)
        bx[j] = x
        by[j] = y
        bz[j] = z


@numba.njit(**_JIT)
def _iterate_block(pts, start, m, eps_z, eps_x, theta_z, theta_x, n_periods, out, bx, by, bz):
    for j in range(m):
        bx[j] = pts[start + j, 0]
        by[j] = pts[start + j, 1]
        bz[j] = pts[start + j, 2]
    for _ in range(abs(n_periods)):
        _lanes(bx, by, bz, m, eps_z, eps_x, theta_z, theta_x, n_periods >= 0)
    for j in range(m):
        out[start + j, 0] = bx[j]
        out[start + j, 1] = by[j]
        out[start + j, 2] = bz[j]


@numba.njit(**_JIT)
def iterate_kernel(pts, eps_z, eps_x, theta_z, theta_x, n_periods, out):
    """``out[i] = Phi^n(pts[i])``; negative ``n_periods`` applies ``Phi^{-1}``.

    Tracers are processed in blocks of :data:`BLOCK` with the period loop outside a
    branch-free loop over the block, which LLVM vectorises (same results, bit for bit,
    as :func:`period_map` applied point by point).
    """
    n = pts.shape[0]
    bx = np.empty(BLOCK)
    by = np.empty(BLOCK)
    bz = np.empty(BLOCK)
    for start in range(0, n, BLOCK):
        m = min(BLOCK, n - start)
        _iterate_block(pts, start, m, eps_z, eps_x, theta_z, theta_x, n_periods, out, bx, by, bz)


@numba.njit(**_JIT)
def single_axis_kernel(pts, eps, theta, axis, out):
    """Advance every point by one rotation about ``axis`` (0: z, 1: x) of angle ``theta``."""
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        z = pts[i, 2]
        if axis == 0:
            x, y = advance(x, y, z, eps, theta)
        else:
            z, y = advance(z, y, x, eps, theta)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


@numba.njit(**_JIT)
def streamline_kernel(pts, eps, axis, out):
    """Per point: ``out[i] = (A, D, L2, s, T, in_layer)`` for the streamline of ``axis``."""
    for i in range(pts.shape[0]):
        if axis == 0:
            a = pts[i, 0]
            b = pts[i, 2]
        else:
            a = pts[i, 2]
            b = pts[i, 0]
        A, D, L2, s, T, lay = streamline_state(a, pts[i, 1], b, eps)
        out[i, 0] = A
        out[i, 1] = D
        out[i, 2] = L2
        out[i, 3] = s
        out[i, 4] = T
        out[i, 5] = 1.0 if lay else 0.0
