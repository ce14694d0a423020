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
