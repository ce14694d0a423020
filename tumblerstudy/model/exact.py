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
"""

from __future__ import annotations

import math

import numba
import numpy as np

_JIT = dict(cache=True, nogil=True, error_model="numpy")
PI = math.pi
#: ``1 - |X|^2`` below this counts as 0 (the wall).  Rounding |X|^2 of a point on the
#: wall leaves a residue of a few 1e-16, and near the free-surface corners (x = ±L,
#: y = 0) a streamline at wall distance W has layer depth ~ eps sqrt(W): without the
#: snap, a wall point would come back ~1e-9 off the wall there.
WALL_SNAP = 1e-15


@numba.njit(**_JIT)
def streamline_state(a, y, b, eps):
    """Return ``(A, D, L2, s, T, in_layer)`` of the point ``(a, y)`` in the section ``b``.

    ``A`` is the streamline label (``|x1|``, Eq. x1_from_sbr/x1_from_fl), ``D = L^2 - A^2``,
    ``s`` the phase (time since the streamline last entered the layer) and ``T``
    its period (Eq. period).  The point is in the layer iff ``y > -delta(a)``
    (Eq. vel_z); interface points count as bulk, as in the paper.
    """
    L2 = 1.0 - b * b
    if L2 <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, eps * PI, False
    da = L2 - a * a
    if da < 0.0:
        da = 0.0
    dlt = eps * math.sqrt(da)
    u = y + dlt
    e2 = eps * eps
    if u > 0.0:
        in_layer = True
        D = (-y) * (u + dlt) / e2
        w = u / eps
        A2 = a * a + w * w
    else:
        in_layer = False
        W = 1.0 - (a * a + y * y + b * b)
        if W < WALL_SNAP:
            W = 0.0
        D = W / (1.0 - e2)
        A2 = a * a + (-y - dlt) * (-y + dlt) / (1.0 - e2)
    if D < 0.0:
        D = 0.0
    if D > L2:
        D = L2
    if A2 < 0.0:
        A2 = 0.0
    if A2 > L2:
        A2 = L2
    A = math.sqrt(A2)
    alpha_e = math.atan2(A, eps * math.sqrt(D))
    T = eps * PI + 2.0 * alpha_e
    if in_layer:
        phi = math.atan2(a, w)
        s = eps * (phi + 0.5 * PI)
        if s > eps * PI:
            s = eps * PI
    else:
        alpha = math.atan2(a, -y)
        s = eps * PI + (alpha_e - alpha)
        if s < eps * PI:
            s = eps * PI
        if s > T:
            s = T
    return A, D, L2, s, T, in_layer


@numba.njit(**_JIT)
def position(A, D, eps, s):
    """Point ``(a, y)`` at phase ``s`` (``0 <= s <= T``) on the streamline ``(A, D)``."""
    epi = eps * PI
    if s < epi:
        phi = s / eps - 0.5 * PI
        a = A * math.sin(phi)
        c = A * math.cos(phi)
        den = c + math.sqrt(D + c * c)
        y = 0.0
        if den > 0.0:
            y = -eps * D / den
        return a, y
    alpha = math.atan2(A, eps * math.sqrt(D)) - (s - epi)
    rho = math.sqrt(A * A + eps * eps * D)
    return rho * math.sin(alpha), -rho * math.cos(alpha)


@numba.njit(**_JIT)
def advance(a, y, b, eps, theta):
    """Advance ``(a, y)`` in section ``b`` by a rotation of angle ``theta`` (any sign).

    ``theta == 0`` returns the point unchanged (exactly, not up to the round-off of
    the round trip through streamline coordinates).
    """
    if theta == 0.0:
        return a, y
    A, D, L2, s, T, in_layer = streamline_state(a, y, b, eps)
    if L2 <= 0.0:
        return 0.0, 0.0
    s = s + theta
    s = s - T * math.floor(s / T)
    if s >= T:  # floor rounding at an exact multiple
        s = 0.0
    return position(A, D, eps, s)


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


@numba.njit(**_JIT)
def iterate_kernel(pts, eps_z, eps_x, theta_z, theta_x, n_periods, out):
    """``out[i] = Phi^n(pts[i])``; negative ``n_periods`` applies ``Phi^{-1}``."""
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        z = pts[i, 2]
        if n_periods >= 0:
            for _ in range(n_periods):
                x, y, z = period_map(x, y, z, eps_z, eps_x, theta_z, theta_x)
        else:
            for _ in range(-n_periods):
                x, y, z = inverse_period_map(x, y, z, eps_z, eps_x, theta_z, theta_x)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


@numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)
def iterate_kernel_parallel(pts, eps_z, eps_x, theta_z, theta_x, n_periods, out):
    """Thread-parallel twin of :func:`iterate_kernel` (use only outside dask workers)."""
    for i in numba.prange(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        z = pts[i, 2]
        if n_periods >= 0:
            for _ in range(n_periods):
                x, y, z = period_map(x, y, z, eps_z, eps_x, theta_z, theta_x)
        else:
            for _ in range(-n_periods):
                x, y, z = inverse_period_map(x, y, z, eps_z, eps_x, theta_z, theta_x)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


@numba.njit(**_JIT)
def orbit_kernel(pts, eps_z, eps_x, theta_z, theta_x, n_periods, out):
    """``out[i, k] = Phi^{±k}(pts[i])`` for ``k = 0..|n_periods|``."""
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        z = pts[i, 2]
        out[i, 0, 0] = x
        out[i, 0, 1] = y
        out[i, 0, 2] = z
        for k in range(1, abs(n_periods) + 1):
            if n_periods > 0:
                x, y, z = period_map(x, y, z, eps_z, eps_x, theta_z, theta_x)
            else:
                x, y, z = inverse_period_map(x, y, z, eps_z, eps_x, theta_z, theta_x)
            out[i, k, 0] = x
            out[i, k, 1] = y
            out[i, k, 2] = z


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
