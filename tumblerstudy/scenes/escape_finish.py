"""escape_rate's final step in Numba: every per-point variable of a slice of grid rows in one
call, without the GIL (:func:`finish_rows`); the numpy reference it equals is
:func:`.escape_estimators.finish_numpy` (``tests/test_escape_finish.py``).  Split from
:mod:`.escape_estimators` so that the estimators' constants and numpy functions import no Numba
(a small study runs :mod:`.escape_numpy` without it).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .escape_estimators import HIST_LOG_MIN, HIST_PER_DECADE, MSD_ROUNDOFF

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@numba.njit(**_JIT)
def _sort(a, n):
    """Sort ``a[:n]`` in place in np.sort's order (NaN last): NaNs moved to the end, then
    insertion sort for a few tracers, heapsort beyond (O(n log n)).  Written out rather than
    numba's ``ndarray.sort``, which adds ~0.4 s to the cold compile."""
    k = 0
    for i in range(n):
        if not math.isnan(a[i]):
            a[k], a[i] = a[i], a[k]
            k += 1
    if k <= 16:
        for i in range(1, k):
            v = a[i]
            j = i - 1
            while j >= 0 and v < a[j]:
                a[j + 1] = a[j]
                j -= 1
            a[j + 1] = v
        return
    start = k // 2
    end = k
    while end > 1:
        if start > 0:                    # heapify
            start -= 1
        else:                            # pop the largest to the end
            end -= 1
            a[0], a[end] = a[end], a[0]
        root = start
        while True:
            c = 2 * root + 1
            if c >= end:
                break
            if c + 1 < end and a[c] < a[c + 1]:
                c += 1
            if not a[root] < a[c]:
                break
            a[root], a[c] = a[c], a[root]
            root = c


@numba.njit(**_JIT)
def _median_sorted(a, n):
    """``np.median`` of the sorted ``a[:n]`` (NaN sorts last and makes the median NaN)."""
    if math.isnan(a[n - 1]):
        return np.nan
    h = n // 2
    if n % 2 == 1:
        return a[h]
    return (a[h - 1] + a[h]) / 2.0


@numba.njit(**_JIT)
def _stderr_ranks(n):
    """Ranks ``lo, hi`` (0-based) of the distribution-free standard error of a median of ``n``."""
    lo = max(0.0, math.floor(n / 2 - math.sqrt(n) / 2))
    hi = min(n - 1.0, math.ceil(n / 2 + math.sqrt(n) / 2) - 1.0)
    return lo, hi


@numba.njit(**_JIT)
def _hist_value(hist, b, before, q, ten):
    """:func:`hist_quantile`'s value at rank ``q`` found in bin ``b`` (``before``: the count
    below it), geometric inside the bin; bin 0 reads as 0."""
    if b == 0:
        return 0.0
    frac = (q + 0.5 - before) / hist[b]
    lo = HIST_LOG_MIN + (b - 1) / HIST_PER_DECADE
    return ten ** (lo + frac / HIST_PER_DECADE)


@numba.njit(**_JIT)
def _first_reaching(h, t, b, cum):
    """First bin ``>= b`` at which the cumulative count (``cum`` before bin ``b``) reaches
    ``t``: ``(bin, count before it)``.  Skips 16 bins at a time while their sum falls short
    (the histogram is mostly empty; same integer sums, so the same bin as a bin-by-bin scan)."""
    nb = h.shape[0]
    while b + 16 <= nb:
        s = 0
        for i in range(b, b + 16):
            s += h[i]
        if cum + s >= t:
            break
        cum += s
        b += 16
    while True:
        if cum + h[b] >= t:
            return b, cum
        cum += h[b]
        b += 1


@numba.njit(**_JIT)
def _window_rate_row(h, window, ten):
    """:func:`window_rate` of one histogram row.  The ranks lo <= (n-1)/2 <= hi are found in
    one sweep of the cumulative counts (``searchsorted(cum, q + 0.5)`` of hist_quantile)."""
    n = 0
    for b in range(h.shape[0]):
        n += h[b]
    if n == 0:
        return np.nan, np.nan
    lo, hi = _stderr_ranks(float(n))
    q0 = (n - 1) / 2.0
    b1, c1 = _first_reaching(h, lo + 0.5, n - n, n - n)      # (n - n: int64, not a literal)
    b0, c0 = _first_reaching(h, q0 + 0.5, b1, c1)
    b2, c2 = _first_reaching(h, hi + 0.5, b0, c0)
    med = _hist_value(h, b0, c0, q0, ten)
    qlo = _hist_value(h, b1, c1, lo, ten)
    qhi = _hist_value(h, b2, c2, hi, ten)
    return med / window, 0.5 * (qhi - qlo) / window


@numba.njit(**_JIT)
def _dispersion_row(msd, nt):
    """:func:`dispersion_fit` of ``msd / nt`` (``msd``: the sums over tracers), closed-form
    least squares on centred sums."""
    L = msd.shape[0]
    if L < 3:
        return np.nan, np.nan, np.nan
    nbar = (L + 1) / 2.0
    s = 0.0
    mx = -np.inf
    for i in range(L):
        v = msd[i] / nt
        s += v
        if v > mx or math.isnan(v):      # NaN propagates, as np.max
            mx = v if not math.isnan(mx) else mx
    mbar = s / L
    sxx = 0.0
    sxy = 0.0
    ss = 0.0
    for i in range(L):
        dx = (i + 1) - nbar
        dy = msd[i] / nt - mbar
        sxx += dx * dx
        sxy += dx * dy
        ss += dy * dy
    b = sxy / sxx
    rss = 0.0
    for i in range(L):
        e = (msd[i] / nt - mbar) - b * ((i + 1) - nbar)
        rss += e * e
    r2 = 1.0 - rss / ss if ss > 0.0 else np.nan
    if not mx > MSD_ROUNDOFF:            # round-off only (the symmetric case): no shape to fit
        return 0.5 * b, np.nan, np.nan
    # log-log slope over the lags n >= L/5 with MSD > 0
    cnt = 0
    sx = 0.0
    sy = 0.0
    for i in range(L):
        v = msd[i] / nt
        if v > 0.0 and (i + 1) >= L / 5.0:
            cnt += 1
            sx += math.log(i + 1.0)
            sy += math.log(v)
    expo = np.nan
    if cnt >= 3:
        xb = sx / cnt
        yb = sy / cnt
        cxx = 0.0
        cxy = 0.0
        for i in range(L):
            v = msd[i] / nt
            if v > 0.0 and (i + 1) >= L / 5.0:
                dx = math.log(i + 1.0) - xb
                cxx += dx * dx
                cxy += dx * (math.log(v) - yb)
        expo = cxy / cxx
    return 0.5 * b, r2, expo


@numba.njit(**_JIT)
def finish_rows(row0, nt, slope, stderr, maxdev, fpt, hist, msd, window, tolerance, ten, stats,
                msd_out, fpt_out, clear):
    """Every per-point variable of ``escape_rate`` for the grid rows ``row0 .. row0 + m - 1``
    (``m = hist.shape[0]``), without the GIL.

    ``slope, stderr, maxdev, fpt``: the lane outputs of the whole chunk, flat (tracer ``i``
    of row ``r`` at ``r * nt + i``); ``hist`` ``(m, NBINS)`` and ``msd`` ``(m, L)`` (sums over
    tracers, not means): those of the slice.  Fills ``stats[k, r]`` (``k`` indexes
    :data:`STATS`), ``msd_out[r]`` (the mean, NaN-padded to ``msd_out.shape[1]`` lags) and
    ``fpt_out[r * nt + i]`` (NaN for a tracer that never left).  ``ten`` is 10.0, an argument
    so that no compiler can rewrite ``pow(10.0, x)`` into ``exp10(x)``, whose last bit may
    differ: the quantiles are then libm's ``pow``, as numpy's scalar ``10.0 ** x`` in
    :func:`hist_quantile` (with numba 0.68 the literal gives the same bits too; numpy's
    *array* power does not, in ~5 % of values).  ``clear``: zero ``hist``
    and ``msd`` on return, ready for the lanes of the next slice.  The numbers are those of
    :func:`finish_numpy` (tests/test_escape_finish.py).
    """
    m = hist.shape[0]
    L = msd.shape[1]
    buf = np.empty(nt)
    for j in range(m):
        r = row0 + j
        base = r * nt
        wr, wse = _window_rate_row(hist[j], window, ten)
        stats[0, r] = wr
        stats[1, r] = wse
        # |slope|: median, its distribution-free standard error, max (NaN last, as np.sort)
        for i in range(nt):
            buf[i] = abs(slope[base + i])
        _sort(buf, nt)
        med = _median_sorted(buf, nt)
        lo, hi = _stderr_ranks(float(nt))
        mse = 0.5 * (buf[int(hi)] - buf[int(lo)])
        stats[4, r] = buf[nt - 1]
        for i in range(nt):
            buf[i] = stderr[base + i]
        _sort(buf, nt)
        sme = _median_sorted(buf, nt)
        stats[2, r] = med
        stats[3, r] = math.sqrt(mse * mse + sme * sme)
        nesc = 0
        for i in range(nt):
            if maxdev[base + i] > tolerance:
                nesc += 1
        stats[5, r] = nesc / nt
        d, r2, ex = _dispersion_row(msd[j], nt)
        stats[6, r] = d
        stats[7, r] = r2
        stats[8, r] = ex
        for i in range(L):
            msd_out[r, i] = msd[j, i] / nt
        for i in range(L, msd_out.shape[1]):
            msd_out[r, i] = np.nan
        # first passage: never-leavers later than all (inf), NaN when that reaches the median
        never = 0
        for i in range(nt):
            f = fpt[base + i]
            if f < 0.0:
                never += 1
                buf[i] = np.inf
                fpt_out[base + i] = np.nan
            else:
                buf[i] = f
                fpt_out[base + i] = f
        _sort(buf, nt)
        fm = _median_sorted(buf, nt)
        stats[9, r] = fm if math.isfinite(fm) else np.nan
        stats[10, r] = never / nt
        if clear:
            for b in range(hist.shape[1]):
                hist[j, b] = 0
            for i in range(L):
                msd[j, i] = 0.0
