"""Seeding of the mixing curves: tracers on an invariant surface by the flow's invariant
measure, or stratified uniform in volume over a bin layout, and the two species.

Split from :mod:`.mixing` (which re-exports every name and explains the measures); the
transcendental functions are :mod:`tumblerstudy.model.detmath`'s, so seeds are the same on
every CPU.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..model.detmath import atan2_xpos_array, cbrt_array, sincos_turn_array
from ..model.exact import position

_JIT = dict(cache=True, nogil=True, error_model="numpy")
PI = math.pi
SPLITS = ("x", "z")


@numba.njit(**_JIT)
def _surface_positions(zs, ss, dbar, eps, out):
    for i in range(zs.shape[0]):
        z = zs[i]
        L2 = (1.0 - z) * (1.0 + z)
        A2 = L2 - dbar
        A = math.sqrt(A2) if A2 > 0.0 else 0.0
        x, y = position(A, dbar, eps, ss[i])
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


def streamline_period_at(z, dbar, eps):
    """Period ``T`` of the z-streamline with ``D = dbar`` in section ``z`` (Eq. period)."""
    A = np.sqrt(np.maximum(0.0, (1.0 - z) * (1.0 + z) - dbar))
    return eps * PI + 2.0 * atan2_xpos_array(A, eps * math.sqrt(dbar))  # same on every CPU


def seed_surface(n, rbar, eps, rng):
    """``n`` tracers on the invariant surface of bulk radius ``rbar`` (symmetric case),
    distributed by the flow's invariant measure ``dz ds`` (module docstring)."""
    if not (eps < rbar <= 1.0):
        raise ValueError(f"surface seeding needs eps < rbar <= 1, got rbar={rbar:g}, eps={eps:g}")
    dbar = (1.0 - rbar) * (1.0 + rbar) / ((1.0 - eps) * (1.0 + eps))
    zmax = math.sqrt(max(0.0, 1.0 - dbar))
    tmax = eps * PI + PI
    zs = np.empty(0)
    while zs.size < n:
        zc = rng.uniform(-zmax, zmax, size=2 * (n - zs.size) + 16)
        keep = rng.uniform(0.0, tmax, size=zc.size) < streamline_period_at(zc, dbar, eps)
        zs = np.concatenate([zs, zc[keep]])
    zs = zs[:n]
    ss = rng.uniform(0.0, 1.0, size=n) * streamline_period_at(zs, dbar, eps)
    out = np.empty((n, 3))
    _surface_positions(zs, ss, dbar, eps, out)
    return out


def seed_volume(n, lay, rng):
    """``n`` tracers in the cells of ``lay`` (a :class:`.mixing.BinLayout`), stratified uniform in volume: ``n // cells`` per cell (the rest in
    random cells), uniform inside each cell."""
    C = lay.n_cells
    per = np.full(C, n // C, dtype=np.int64)
    per[rng.choice(C, size=n - per.sum(), replace=False)] += 1
    cell = np.repeat(np.arange(C), per)
    A = lay.angular
    j, a = np.divmod(cell, A)
    k = np.searchsorted(lay.band_off, a, side="right") - 1
    sec = a - lay.band_off[k]
    r3lo = lay.r3_edges[j]
    r3hi = np.minimum(lay.r3_edges[j + 1], 1.0)
    r = cbrt_array(rng.uniform(r3lo, r3hi))     # libm-free (detmath): the same on every CPU
    h = rng.uniform(lay.h_edges[k], lay.h_edges[k + 1])
    sin_phi, cos_phi = sincos_turn_array((sec + rng.uniform(0.0, 1.0, size=n)) / lay.band_m[k])
    rho = r * np.sqrt(np.maximum(0.0, (1.0 - h) * (1.0 + h)))
    pts = np.column_stack([rho * cos_phi, -r * h, rho * sin_phi])
    return pts[rng.permutation(n)]


def species_of(pts, split):
    """Species 1 (``uint8``) on the negative side of the split plane ``x = 0`` or ``z = 0``."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    return (pts[:, 0 if split == "x" else 2] < 0.0).astype(np.int64)


