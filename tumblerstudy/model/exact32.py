"""Method ``exact32``: the exact map of :mod:`.exact` in float32, on the same vectorised lanes.

``exact32`` exists to trade accuracy for speed and memory.  It is the closed form of
:mod:`.closed_form` (streamline label, phase, modulo the period, rebuild; same wall snap,
same selects) compiled for float32 arguments: every quantity in float32, with the float32
polynomial ``atan2`` and ``sincos`` of :mod:`.fastmath32` (re-exported here) picked by
:mod:`.precision`.  An AVX2 vector holds 8 float32 lanes against 4 float64 ones, and the
polynomials are shorter, so the lane kernel runs about twice as fast as the float64 one
(``benchmarks/bench_lanes.py`` prints the ratio).  No float64 operation is left in the
float32 code (``tests/test_integrators.py`` checks the IR).
"""

from __future__ import annotations

import numba
import numpy as np

from .closed_form import advance_rb
from .fastmath import select
from .fastmath32 import (C1, C2, C3, F0, F1, F2, FH, FPI, FPIO2, FPIO2_LO,  # noqa: F401
                         FPIO4, FPIO4_LO, FSPLIT, FSPLIT_MAX, FTAN_3PI8, FTAN_PI8,
                         FTWO_OVER_PI, P1, P2, P3, P4, P5, S1, S2, S3, WALL_SNAP32,
                         atan2_xpos32, f32, sincos32)

_JIT = dict(cache=True, nogil=True, error_model="numpy")
BLOCK = 256
#: the float32 name of the one closed form (:func:`.closed_form.advance_rb`)
_advance_rb32 = advance_rb


@numba.njit(**_JIT)
def advance32(a, y, b, eps, theta):
    """Advance ``(a, y)`` in section ``b`` by ``theta`` (float32 scalars)."""
    a_new, y_new, rb = advance_rb(a, y, b, eps, theta)
    return a_new, y_new


@numba.njit(**_JIT)
def period_map32(x, y, z, eps_z, eps_x, theta_z, theta_x):
    """float32 Phi: z rotation then x rotation (float32 scalars; same bits as the lanes)."""
    x, y = advance32(x, y, z, eps_z, theta_z)
    z, y = advance32(z, y, x, eps_x, theta_x)
    return x, y, z


@numba.njit(**_JIT)
def inverse_period_map32(x, y, z, eps_z, eps_x, theta_z, theta_x):
    z, y = advance32(z, y, x, eps_x, -theta_x)
    x, y = advance32(x, y, z, eps_z, -theta_z)
    return x, y, z


@numba.njit(**_JIT)
def _lanes32(bx, by, bz, m, eps_z, eps_x, theta_z, theta_x, forward):
    """float32 twin of :func:`.exact._lanes` (one period or one inverse period of a block)."""
    e1 = select(forward, eps_z, eps_x)
    e2 = select(forward, eps_x, eps_z)
    t1 = select(forward, theta_z, -theta_x)
    t2 = select(forward, theta_x, -theta_z)
    for j in range(m):
        x = bx[j]
        y = by[j]
        z = bz[j]
        a, y, r = advance_rb(select(forward, x, z), y, select(forward, z, x), e1, t1)
        x = select(forward, a, x)
        z = select(forward, z, a)
        a, y, r = advance_rb(select(forward, z, x), y, select(forward, x, z), e2, t2)
        z = select(forward, a, z)
        x = select(forward, x, a)
        bx[j] = x
        by[j] = y
        bz[j] = z


@numba.njit(**_JIT)
def _iterate_block32(pts, start, m, eps_z, eps_x, theta_z, theta_x, n_periods, out, bx, by, bz):
    for j in range(m):
        bx[j] = pts[start + j, 0]
        by[j] = pts[start + j, 1]
        bz[j] = pts[start + j, 2]
    for _ in range(abs(n_periods)):
        _lanes32(bx, by, bz, m, eps_z, eps_x, theta_z, theta_x, n_periods >= 0)
    for j in range(m):
        out[start + j, 0] = bx[j]
        out[start + j, 1] = by[j]
        out[start + j, 2] = bz[j]


@numba.njit(**_JIT)
def iterate_kernel32(pts, eps_z, eps_x, theta_z, theta_x, n_periods, out):
    """float32 ``out[i] = Phi^n(pts[i])`` (float32 arrays and parameters), blocked lanes."""
    n = pts.shape[0]
    bx = np.empty(BLOCK, dtype=np.float32)
    by = np.empty(BLOCK, dtype=np.float32)
    bz = np.empty(BLOCK, dtype=np.float32)
    for start in range(0, n, BLOCK):
        m = min(BLOCK, n - start)
        _iterate_block32(pts, start, m, eps_z, eps_x, theta_z, theta_x, n_periods, out, bx, by, bz)


@numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)
def iterate_kernel32_parallel(pts, eps_z, eps_x, theta_z, theta_x, n_periods, out):
    """Thread-parallel twin of :func:`iterate_kernel32` (use only outside dask workers)."""
    n = pts.shape[0]
    nb = (n + BLOCK - 1) // BLOCK
    for k in numba.prange(nb):
        bx = np.empty(BLOCK, dtype=np.float32)
        by = np.empty(BLOCK, dtype=np.float32)
        bz = np.empty(BLOCK, dtype=np.float32)
        start = k * BLOCK
        m = min(BLOCK, n - start)
        _iterate_block32(pts, start, m, eps_z, eps_x, theta_z, theta_x, n_periods, out, bx, by, bz)


@numba.njit(**_JIT)
def orbit_kernel32(pts, eps_z, eps_x, theta_z, theta_x, n_periods, out):
    """float32 ``out[i, k] = Phi^{±k}(pts[i])``, ``k = 0..|n_periods|`` (blocked lanes)."""
    n = pts.shape[0]
    bx = np.empty(BLOCK, dtype=np.float32)
    by = np.empty(BLOCK, dtype=np.float32)
    bz = np.empty(BLOCK, dtype=np.float32)
    for start in range(0, n, BLOCK):
        m = min(BLOCK, n - start)
        for j in range(m):
            bx[j] = pts[start + j, 0]
            by[j] = pts[start + j, 1]
            bz[j] = pts[start + j, 2]
            out[start + j, 0, 0] = bx[j]
            out[start + j, 0, 1] = by[j]
            out[start + j, 0, 2] = bz[j]
        for k in range(1, abs(n_periods) + 1):
            _lanes32(bx, by, bz, m, eps_z, eps_x, theta_z, theta_x, n_periods > 0)
            for j in range(m):
                out[start + j, k, 0] = bx[j]
                out[start + j, k, 1] = by[j]
                out[start + j, k, 2] = bz[j]
