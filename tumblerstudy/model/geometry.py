"""The shape of the tumbler: the only place it is written (half full: free surface ``y = 0``).

The tumbler is the unit ball filled to the plane ``y = 0`` through its centre.  A rotation
about z (x) moves points in the section ``z = b`` (``x = b``) -- a half-disc of the chord
half-length ``L`` -- along streamlines of the flowing layer above the interface
``y = -delta(a)`` and of the solid-body bulk below it (paper section 2, Eqs. delta_z,
delta_x).  Every model kernel takes these quantities from here:

* :func:`chord2` -- ``L^2 = 1 - b^2`` of the section ``b`` (a filling other than half will
  give ``1 - b^2 - y_s^2``, ``y_s`` the height of the free surface);
* :func:`depth` -- the interface depth ``delta = eps sqrt(L^2 - a^2)`` (0 beyond the chord);
* :func:`radius2` -- ``|X|^2`` (the wall is ``|X| = 1``);
* :func:`outside` / :func:`project` -- the distance by which ``(a, y)`` lies outside the
  section's half-disc, and the projection onto it (the ODE methods' only clamp).

All are ``inline="always"`` njit functions, generic over float64 / float32 through
:mod:`.precision`: inlined into the closed form and the ODE field they are the same IEEE
operations as the formulas written out there before (bit for bit).
"""

from __future__ import annotations

import numba
import numpy as np

from .fastmath import select
from .precision import consts

_INLINE = dict(cache=True, nogil=True, error_model="numpy", inline="always")


@numba.njit(**_INLINE)
def chord2(b):
    """``L^2 = (1 - b)(1 + b)``: the squared chord half-length of the section ``b`` (no
    cancellation as ``|b| -> 1``, the poles); ``<= 0`` outside the ball."""
    one = consts(b)[1]
    return (one - b) * (one + b)


@numba.njit(**_INLINE)
def depth(a, L2, eps):
    """Interface depth ``delta = eps sqrt(L^2 - a^2)`` (Eqs. delta_z, delta_x), 0 beyond the chord."""
    zero = consts(a)[0]
    da = L2 - a * a
    da = select(da < zero, zero, da)
    return eps * np.sqrt(da)


@numba.njit(**_INLINE)
def radius2(a, y, b):
    """``|X|^2 = a^2 + y^2 + b^2`` (in this order of the additions)."""
    return a * a + y * y + b * b


@numba.njit(**_INLINE)
def outside(a, y, L2):
    """Distance by which ``(a, y)`` lies outside the section's half-disc (0 inside)."""
    zero = consts(a)[0]
    d = select(y > zero, y, zero)
    r = np.sqrt(a * a + y * y) - np.sqrt(L2)
    return select(r > d, r, d)


@numba.njit(**_INLINE)
def project(a, y, L2):
    """Project ``(a, y)`` onto the section's half-disc: ``y -> min(y, 0)``, then onto the
    circle of radius ``L`` if outside it."""
    zero = consts(a)[0]
    if y > zero:
        y = zero
    r2 = a * a + y * y
    if r2 > L2:
        f = np.sqrt(L2 / r2)
        a = a * f
        y = y * f
    return a, y


# --------------------------------------------------------------------------- any fill level
def surface_height(fill):
    """``ys(f)``: the free surface ``y = ys`` below which the unit ball holds the volume share
    ``f`` (root in [-1, 1] of ``ys^3 - 3 ys + 4 f - 2 = 0``, ``ys = 2 sin(asin(2f - 1)/3)``;
    exactly ``0.0`` at ``f = 1/2``).  Python only: computed once per protocol where the
    parameter record is built (``protocol.YS``), never in a kernel."""
    import math

    return 2.0 * math.sin(math.asin(2.0 * float(fill) - 1.0) / 3.0)


@numba.njit(**_INLINE)
def bulk_w(W, eps, ys):
    """``w >= 0`` with ``(1 - eps^2) w^2 + 2 eps ys w = W`` (``W = 1 - |X|^2 >= 0``): where the
    bulk circle of wall distance ``W`` meets the interface ``y = ys - eps w`` (written without
    cancellation for either sign of ``ys``; docs/fill_fraction.md section 2.2)."""
    zero = consts(W)[0]
    one = consts(W)[1]
    e2 = eps * eps
    q = np.sqrt(e2 * ys * ys + (one - e2) * W)
    return select(ys > zero, W / (eps * ys + q), (q - eps * ys) / (one - e2))


# --------------------------------------------------------------------------- float32 results
# (numpy, after a kernel: exact32's positions rounded into the closed domain)

def _into_domain32(out, ys=np.float32(0.0)):
    """Round float32 results into the closed half-ball, in place.

    Points on the wall come out of the float32 closed forms with ``|X|`` up to a few
    float32 ULPs above 1 (and ``y`` may round to ``+0``); such a point would be
    rejected by :func:`.api.as_points` (tolerance 1e-10) if fed back.  Rows with
    ``|X| > 1`` (checked in float64) are scaled by ``1/|X|`` and stepped towards 0
    one float32 ULP at a time until inside; this moves them by ~1e-7, the method's
    own precision.  The kernels themselves stay pure float32.
    """
    np.minimum(out[:, 1], ys, out=out[:, 1])            # the free surface y = ys
    r2 = np.einsum("ij,ij->i", out.astype(np.float64), out.astype(np.float64))
    over = np.flatnonzero(r2 > 1.0)
    if over.size:
        v = out[over].astype(np.float64) / np.sqrt(r2[over])[:, None]
        v = v.astype(np.float32)
        for _ in range(8):
            r = np.einsum("ij,ij->i", v.astype(np.float64), v.astype(np.float64))
            bad = r > 1.0
            if not bad.any():
                break
            v[bad] = np.nextafter(v[bad], np.float32(0.0))
        out[over] = v


def _round32_positions(out):
    """exact32: round float64-stored positions ``(..., 3)`` into the half-ball as float32."""
    o32 = out.reshape(-1, 3).astype(np.float32)
    _into_domain32(o32)
    out[...] = o32.reshape(out.shape)
