"""Seeds on the bulk part of the shell ``|X| = rbar`` (shared by escape_rate, poincare, lyapunov).

A seed is strictly in the bulk of *both* rotations: ``y < -max(eps_z, eps_x) sqrt(1 - x^2 -
z^2)``.  On the shell that is ``q = x^2 + z^2 < q_max = (rbar^2 - e^2) / (1 - e^2)`` with
``e = max(eps_z, eps_x)``, so ``rbar > e`` is required.  At a fill other than 1/2
(:func:`seed_points_fill`) the cap ends where the shell meets the interface below ``y = ys``
(:func:`q_max_fill`), and ``rbar > e sqrt(1 - ys^2) - ys`` is required (:func:`rbar_min_fill`).

* ``"transect"`` (mode 0, as in the paper): uniformly along the transect ``z = -x``, at the
  midpoints of ``n`` equal intervals of ``x in [-x_lim, x_lim]``, ``x_lim = sqrt(q_max
  (1 - 1e-6) / 2)`` -- the outermost seed is half an interval inside the interface.
* ``"uniform"`` (mode 1): area-uniform over the same cap, deterministic (a golden-angle
  spiral in ``cos`` of the polar angle from ``(0, -1, 0)``, midpoint rule), so results are
  reproducible without a random seed.
"""

from __future__ import annotations

import math

import numba

from ..model.detmath import sincos_turn

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: The golden angle pi (3 - sqrt 5) in turns (sincos_turn takes turns).
_GOLDEN_TURN = 0.5 * (3.0 - math.sqrt(5.0))
SEEDINGS = ("transect", "uniform")


@numba.njit(**_JIT)
def q_max(rbar, emax):
    """``x^2 + z^2`` where the shell ``rbar`` meets the interface (``emax = max(eps_z, eps_x)``)."""
    return (rbar - emax) * (rbar + emax) / ((1.0 - emax) * (1.0 + emax))


@numba.njit(**_JIT)
def q_max_fill(rbar, emax, ys):
    """:func:`q_max` at a free surface ``y = ys`` (any fill; docs/fill_fraction.md section 4.2):
    on the shell every interface point has the same ``w`` with ``(1 - e^2) w^2 + 2 e ys w =
    1 - rbar^2`` (both rotations' interfaces are ``y = ys - e sqrt(1 - ys^2 - x^2 - z^2)``), so
    ``q_max = 1 - ys^2 - w^2``.  Where the crossing ``y = ys - e w`` lies above ``y = 0``
    (well above half full) the whole lower half-shell is bulk: ``q_max = rbar^2`` (the seeds stay
    on the lower half)."""
    e2 = emax * emax
    W = (1.0 - rbar) * (1.0 + rbar)
    q = math.sqrt(e2 * ys * ys + (1.0 - e2) * W)
    w = W / (emax * ys + q) if ys > 0.0 else (q - emax * ys) / (1.0 - e2)
    if ys - emax * w >= 0.0:
        return rbar * rbar
    return min(1.0 - ys * ys - w * w, rbar * rbar)


def rbar_min_fill(emax, ys):
    """The fill-aware strict R-bar bound: the shell's lowest point ``(0, -rbar, 0)`` lies below
    the lens bottom ``ys - e sqrt(1 - ys^2)`` iff ``rbar > e sqrt(1 - ys^2) - ys`` (``= e`` at
    ``ys = 0``)."""
    return emax * math.sqrt(1.0 - ys * ys) - ys


@numba.njit(**_JIT)
def seed_points(rbar, emax, n, mode, out):
    """Fill ``out[:n]`` with seeds (``mode`` 0: transect z = -x, 1: uniform on the cap)."""
    _seed_cap(rbar, q_max(rbar, emax) * (1.0 - 1e-6), n, mode, out)


@numba.njit(**_JIT)
def seed_points_fill(rbar, emax, ys, n, mode, out):
    """:func:`seed_points` on the bulk cap of a tumbler with free surface ``y = ys``."""
    _seed_cap(rbar, q_max_fill(rbar, emax, ys) * (1.0 - 1e-6), n, mode, out)


@numba.njit(**_JIT)
def _seed_cap(rbar, qlim, n, mode, out):
    """The seeds of :func:`seed_points` on the cap ``x^2 + z^2 < qlim`` of the lower shell."""
    for k in range(n):
        t = (k + 0.5) / n
        if mode == 0:
            x = math.sqrt(0.5 * qlim) * (2.0 * t - 1.0)
            z = -x
            q = 2.0 * x * x
        else:
            cmin = math.sqrt(max(0.0, 1.0 - qlim / (rbar * rbar)))
            c = 1.0 - t * (1.0 - cmin)
            sphi = math.sqrt(max(0.0, (1.0 - c) * (1.0 + c)))
            sn, cs = sincos_turn(k * _GOLDEN_TURN)  # libm-free: the same on every CPU
            x = rbar * sphi * cs
            z = rbar * sphi * sn
            q = x * x + z * z
        out[k, 0] = x
        out[k, 1] = -math.sqrt(max(0.0, (rbar - math.sqrt(q)) * (rbar + math.sqrt(q))))
        out[k, 2] = z


def check_rbar_fill(name, P, fill):
    """The fill-aware R-bar rule of the rows of ``P`` (``(m, 5)``) whose ``fill`` is not 1/2:
    one line naming the output, the row and the allowed range (``rbar_min_fill``)."""
    import numpy as np

    from ..protocol import FILL_HALF, surface_heights

    ys = surface_heights(fill)
    for j in np.flatnonzero(np.asarray(fill) != FILL_HALF):
        lo = rbar_min_fill(max(P[j, 0], P[j, 1]), ys[j])
        if not lo < P[j, 4] <= 1.0:
            raise ValueError(f"{name}: rbar = {P[j, 4]:g} at eps_z = {P[j, 0]:g}, eps_x = "
                             f"{P[j, 1]:g}, fill = {fill[j]:g} is outside the allowed range "
                             f"({lo:.6g}, 1] (rbar > max(eps_z, eps_x) sqrt(1 - ys^2) - ys: the "
                             f"shell must reach below the free surface and outside the layer)")


@numba.njit(**_JIT)
def seed_row(rbar, emax, fill, ys, n, mode, out):
    """The seeds of one row at its fill: half full (``fill == 0.5``) the very :func:`seed_points`
    call, else :func:`seed_points_fill` below ``y = ys``."""
    if fill != 0.5:
        seed_points_fill(rbar, emax, ys, n, mode, out)
    else:
        seed_points(rbar, emax, n, mode, out)
