"""Finite-difference Jacobian of the period map (paper, Appendix C)."""

from __future__ import annotations

import numpy as np

from .api import _as_protocol, as_points
from . import exact


def jacobian(points, protocol, h=1e-6, n_periods=1):
    """Central-difference Jacobian ``D Phi^n`` at each point (Appendix C, default ``h = 1e-6``).

    Returns ``(n, 3, 3)`` (or ``(3, 3)`` for a single point) with ``J[i, :, j] =
    (Phi(X + h e_j) - Phi(X - h e_j)) / (2h)``.  The stencil is evaluated by the kernel
    directly, so it may poke up to ``h`` outside the domain at the boundary (the kernel
    clamps there); keep points at least ``h`` inside when that matters.
    """
    pts, single = as_points(points)
    p = _as_protocol(protocol)
    n = pts.shape[0]
    stencil = np.repeat(pts[:, None, :], 6, axis=1)
    for j in range(3):
        stencil[:, 2 * j, j] += h
        stencil[:, 2 * j + 1, j] -= h
    flat = np.ascontiguousarray(stencil.reshape(-1, 3))
    out = np.empty_like(flat)
    exact.iterate_kernel(flat, p.eps_z, p.eps_x, p.theta_z, p.theta_x, int(n_periods), out)
    out = out.reshape(n, 6, 3)
    J = np.empty((n, 3, 3))
    for j in range(3):
        J[:, :, j] = (out[:, 2 * j] - out[:, 2 * j + 1]) / (2.0 * h)
    return J[0] if single else J


def volume_factor(points, protocol):
    """det D Phi implied by the model as written (Eq. vel_z), per point.

    The paper states that Phi is volume preserving.  Inside each region the velocity
    field of Eq. vel_z is divergence free, but its normal component jumps at the
    interface ``y = -delta``: the bulk carries the flux ``(1 - eps^2) x dx`` into the
    layer, the layer carries ``x dx`` (``d psi`` along the interface differs by the
    factor ``1 - eps^2`` between Eq. streamfunction's two branches).  In streamline
    coordinates (label ``A``, time ``s``) the area element is ``(1 - eps^2) A dA ds`` in
    the bulk and ``A dA ds`` in the layer, and each rotation translates ``s``.  Hence a
    rotation that starts in the bulk and ends in the layer has ``det = 1/(1 - eps^2)``;
    layer -> bulk has ``1 - eps^2``; bulk -> bulk and layer -> layer have 1.  Over a
    whole circuit the factors cancel, so volume is preserved on average but not
    pointwise.  This returns the product of the two rotations' factors, for comparison
    with the finite-difference ``det(jacobian(...))``; the kinematics are left as the
    paper writes them.
    """
    from .api import in_layer, rotate

    pts, single = as_points(points)
    p = _as_protocol(protocol)
    mid = rotate(pts, p.eps_z, p.theta_z, "z")
    end = rotate(mid, p.eps_x, p.theta_x, "x")

    def factor(start, stop, eps, axis):
        b0 = ~in_layer(start, eps, axis)
        b1 = ~in_layer(stop, eps, axis)
        return (1.0 - eps * eps) ** (b1.astype(float) - b0.astype(float))

    f = factor(pts, mid, p.eps_z, "z") * factor(mid, end, p.eps_x, "x")
    return f[0] if single else f
