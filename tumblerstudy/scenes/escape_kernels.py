"""The kernels of ``escape_rate``: seeding of a grid row's tracers, the running statistics of
the bulk radius (Welford, window and first-passage counts, histogram, mean-square
displacement) as an accumulator of :mod:`tumblerstudy.model.driver`, and the loops that
run it (``escape_run``) or the exact map's own reference loop (``escape_kernel``).

Split from :mod:`.escape` (the output, which re-exports every name; its docstring defines
the statistics).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numba
import numpy as np

from ..dynamics.seeds import seed_points, seed_points_fill
from ..model.driver import accumulator, drive
from ..model.fastmath import select
from ..model.integrators import EXACT
from ..model.stepper import BLOCK, ClosedForm, block_radius, flat_rows
from ..protocol import EPS_X, EPS_Z, FILL, FILL_HALF, NPARAM, THETA_X, THETA_Z, YS
from .escape_estimators import HIST_LOG_MIN, HIST_PER_DECADE, NBINS

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: the per-period accumulator functions are inlined into the driver's loop (no call per period:
#: see tumblerstudy.model.driver)
_INLINE = dict(_JIT, inline="always")
#: the grid rows ``P`` of this output are ``(eps_z, eps_x, theta_z, theta_x, rbar)``: their first
#: columns are those of the parameter record
_P_IS_RECORD = (EPS_Z, EPS_X, THETA_Z, THETA_X) == (0, 1, 2, 3) == tuple(range(FILL))
assert _P_IS_RECORD

@numba.njit(**_JIT)
def _welford(k, mn, md, cnd, m2n, m2d, dmax, n, d):
    """One streamed update of the bivariate Welford sums of (period n, radius change d)."""
    k += 1.0
    dn = n - mn
    mn += dn / k
    dd = d - md
    md += dd / k
    cnd += dn * (d - md)
    m2n += dn * (n - mn)
    m2d += dd * (d - md)
    ad = abs(d)
    if ad > dmax:
        dmax = ad
    return k, mn, md, cnd, m2n, m2d, dmax


@numba.njit(**_JIT)
def _finish(k, cnd, m2n, m2d):
    """Slope and its regression standard error from the Welford sums."""
    b = cnd / m2n
    ss = m2d - b * cnd
    if ss < 0.0:
        ss = 0.0
    se = math.sqrt(ss / (k - 2.0) / m2n) if k > 2.0 else np.nan
    return b, se


# --- the escape accumulator on the driver (tumblerstudy.model.driver) ------------------
#: Rows of the per-lane accumulator array ``acc`` (shape ``(NACC, BLOCK)``).
R0, MD, CND, M2D, DMAX, FP, RW, RBAR = range(8)
NACC = 8
# window-change histogram: HIST_LOG_MIN, HIST_PER_DECADE, NBINS (escape_estimators)


@numba.njit(**_JIT)
def _hist_bin(v):
    if not v >= 10.0 ** HIST_LOG_MIN:
        return 0
    b = 1 + int(math.floor((math.log10(v) - HIST_LOG_MIN) * HIST_PER_DECADE))
    return min(b, NBINS - 1)


@numba.njit(**_JIT)
def _acc_start(acc, br, rbl, m):
    """Period 0: ``br`` holds the seeds' bulk radii ``r_0``."""
    for j in range(m):
        acc[R0, j] = br[j]
        acc[MD, j] = 0.0
        acc[CND, j] = 0.0
        acc[M2D, j] = 0.0
        acc[DMAX, j] = 0.0
        acc[FP, j] = -1.0
        acc[RW, j] = br[j]
        acc[RBAR, j] = rbl[j]


@numba.njit(**_JIT)
def _acc_update(acc, br, rowl, m, n, k, dn, window, delta, hist, msd):
    """Period ``n >= 1``: fold ``r_n = br`` into the accumulators of the ``m`` lanes.

    ``k`` is the number of samples including this one and ``dn = n - mean_{<n}(n)``
    (lane independent, so computed once by the caller): the bivariate Welford update of
    :func:`_welford`, operation for operation.
    """
    r0 = acc[R0]
    md = acc[MD]
    cnd = acc[CND]
    m2d = acc[M2D]
    dmax = acc[DMAX]
    fp = acc[FP]
    rb = acc[RBAR]
    fn = float(n)
    for j in range(m):
        d = br[j] - r0[j]
        dd = d - md[j]
        mnew = md[j] + dd / k
        md[j] = mnew
        cnd[j] += dn * (d - mnew)
        m2d[j] += dd * (d - mnew)
        ad = abs(d)
        dmax[j] = select(ad > dmax[j], ad, dmax[j])
        fp[j] = select((fp[j] < 0.0) & (abs(br[j] - rb[j]) > delta), fn, fp[j])
    if n <= msd.shape[1]:
        for j in range(m):
            d = br[j] - r0[j]
            msd[rowl[j], n - 1] += d * d
    if n % window == 0:
        rw = acc[RW]
        for j in range(m):
            hist[rowl[j], _hist_bin(abs(br[j] - rw[j]))] += 1
            rw[j] = br[j]


@numba.njit(**_JIT)
def _acc_write(acc, start, m, k, m2n, slope, stderr, maxdev, fpt):
    for j in range(m):
        t = start + j
        slope[t], stderr[t] = _finish(k, acc[CND, j], m2n, acc[M2D, j])
        maxdev[t] = acc[DMAX, j]
        fpt[t] = acc[FP, j]


@numba.njit(**_JIT)
def _seed_all(P, n_tracers, mode):
    """Seeds of every row of ``P``, flat (tracer ``i`` of row ``j`` at ``j * n_tracers + i``)."""
    seeds = np.empty((P.shape[0] * n_tracers, 3))
    for j in range(P.shape[0]):
        seed_points(P[j, 4], max(P[j, 0], P[j, 1]), n_tracers,
                    mode, seeds[j * n_tracers:(j + 1) * n_tracers])
    return seeds


@numba.njit(**_JIT)
def _seed_all_fill(P, R, n_tracers, mode):
    """:func:`_seed_all` at each row's fill (record ``R``): half-full rows take the very same
    :func:`seed_points` call, others :func:`seed_points_fill` below ``y = R[j, YS]``."""
    seeds = np.empty((P.shape[0] * n_tracers, 3))
    for j in range(P.shape[0]):
        out = seeds[j * n_tracers:(j + 1) * n_tracers]
        if R[j, FILL] != FILL_HALF:
            seed_points_fill(P[j, 4], max(P[j, 0], P[j, 1]), R[j, YS], n_tracers, mode, out)
        else:
            seed_points(P[j, 4], max(P[j, 0], P[j, 1]), n_tracers, mode, out)
    return seeds


#: The escape accumulator on the driver (:mod:`tumblerstudy.model.driver`): the per-tracer
#: results, the per-row sums, and the work arrays of one block (``acc`` rows :data:`R0` ..,
#: the lanes' rows and rbar, and ``cnt`` = the period counter's Welford sums ``k, mn, m2n``).
Escape = namedtuple("Escape", ("rows", "rbar", "window", "delta", "slope", "stderr", "maxdev",
                               "fpt", "hist", "msd", "status", "acc", "rowl", "rbl", "cnt"))


@numba.njit(**_JIT)
def _escape_init(e, blk, start, m):
    """Period 0: the seeds' bulk radii ``r_0``."""
    for j in range(m):
        e.rowl[j] = e.rows[start + j]
        e.rbl[j] = e.rbar[e.rowl[j]]
    block_radius(blk, m)
    _acc_start(e.acc, blk.br, e.rbl, m)
    e.cnt[0] = 1.0
    e.cnt[1] = 0.0
    e.cnt[2] = 0.0


@numba.njit(**_INLINE)
def _escape_fold(e, br, m, n):
    """Fold ``r_n = br`` of the ``m`` lanes into the sums."""
    c = e.cnt
    k, mn, m2n, dn = _count(c[0], c[1], c[2], n)
    c[0] = k
    c[1] = mn
    c[2] = m2n
    _acc_update(e.acc, br, e.rowl, m, n, k, dn, e.window, e.delta, e.hist, e.msd)


@numba.njit(**_INLINE)
def _escape_update(e, blk, start, m, n):
    """After period ``n``: ``blk.br`` is ``r_{n-1}`` (period 0 was folded by the init)."""
    if n >= 2:
        _escape_fold(e, blk.br, m, n - 1)


@numba.njit(**_JIT)
def _escape_finish(e, blk, start, m, n):
    block_radius(blk, m)                                    # r_N
    if n >= 1:
        _escape_fold(e, blk.br, m, n)
    _acc_write(e.acc, start, m, e.cnt[0], e.cnt[2], e.slope, e.stderr, e.maxdev, e.fpt)
    for j in range(m):
        e.status[start + j] = blk.status[j]


accumulator(Escape, _escape_init, _escape_update, _escape_finish)


@numba.njit(**_JIT)
def escape_run(kernel, R, P, n_tracers, n_periods, mode, window, delta, slope, stderr, maxdev,
               fpt, hist, msd, status):
    """Escape statistics of ``n_tracers`` seeds of every row ``(eps_z, eps_x, theta_z, theta_x,
    rbar)`` of ``P`` (parameter record ``R``, one row per row of ``P``) under the method
    ``kernel`` (:mod:`tumblerstudy.model.stepper`), on the driver.

    Per flat tracer ``t = row * n_tracers + i``: ``slope[t]``, ``stderr[t]`` (least
    squares of ``r_n - r_0`` on ``n = 0..n_periods``), ``maxdev[t] = max |r_n - r_0|``,
    ``fpt[t]`` (first ``n`` with ``|r_n - rbar| > delta``, -1 if none), ``status[t]`` (0 ok).
    Per row: ``hist[row]`` counts ``|r_{qw} - r_{(q-1)w}|`` over windows of ``window``
    periods, ``msd[row, n-1]`` sums ``(r_n - r_0)^2`` over tracers for ``n = 1..msd.shape[1]``.
    The statistics are accumulated in float64 whatever the lanes' dtype.
    """
    escape_run_seeded(kernel, R, P, _seed_all_fill(P, R, n_tracers, mode), n_tracers,
                      n_periods, window, delta, slope, stderr, maxdev, fpt, hist, msd, status)


@numba.njit(**_INLINE)
def escape_run_seeded(kernel, R, P, seeds, n_tracers, n_periods, window, delta, slope, stderr,
                      maxdev, fpt, hist, msd, status):
    """:func:`escape_run` from given ``seeds`` (``(m * n_tracers, 3)``)."""
    rows = flat_rows(P.shape[0], n_tracers)
    e = Escape(rows, P[:, 4].copy(), window, delta, slope, stderr, maxdev, fpt, hist, msd, status,
               np.empty((NACC, BLOCK)), np.empty(BLOCK, dtype=np.int64), np.empty(BLOCK),
               np.empty(3))
    drive(kernel, R, rows, seeds, n_periods, e)


@numba.njit(**_JIT)
def _count(k, mn, m2n, n):
    """The lane-independent half of :func:`_welford` (the period counter's sums)."""
    k += 1.0
    dn = n - mn
    mn += dn / k
    m2n += dn * (n - mn)
    return k, mn, m2n, dn


@numba.njit(**_JIT)
def escape_kernel(P, n_tracers, n_periods, mode, slope, stderr, maxdev):
    """Slope statistics only (the interface of version 1): ``slope[j, i]`` etc. of tracer
    ``i`` at grid row ``j``, through :func:`escape_run` with the exact map."""
    m = P.shape[0]
    fpt = np.empty(m * n_tracers)
    hist = np.zeros((m, NBINS), dtype=np.int64)
    msd = np.zeros((m, 0))
    s = np.empty(m * n_tracers)
    e = np.empty(m * n_tracers)
    d = np.empty(m * n_tracers)
    R = np.empty((m, NPARAM))
    for j in range(m):
        for c in range(FILL):
            R[j, c] = P[j, c]       # P's first columns are the record's (_P_IS_RECORD)
        R[j, FILL] = FILL_HALF
        R[j, YS] = 0.0
    escape_run(ClosedForm(EXACT), R, P, n_tracers, n_periods, mode, max(n_periods, 1), 1.0, s, e,
               d, fpt, hist, msd, np.zeros(m * n_tracers, dtype=np.int8))
    for j in range(m):
        for i in range(n_tracers):
            slope[j, i] = s[j * n_tracers + i]
            stderr[j, i] = e[j * n_tracers + i]
            maxdev[j, i] = d[j * n_tracers + i]


