"""The escape estimators' final step: from the streamed sums of the lane kernel to the numbers.

:func:`tumblerstudy.scenes.escape.escape_run` streams, per grid point, a histogram of the
window changes, the mean squared change per lag and, per tracer, the least-squares sums
and the first-passage period; these turn them into the variables of the
``escape_rate`` output (``docs/escape_estimators.md``).

Two implementations of the same step:

* :func:`finish_rows` (numba, no GIL; in :mod:`.escape_finish`, so that this module imports
  no Numba): what ``escape_rate`` runs, every variable of a slice of grid rows in one call;
* the plain-numpy functions (:func:`window_rate`, :func:`dispersion_fit`,
  :func:`median_stderr`, :func:`first_passage_median`, and :func:`finish_numpy`, which
  applies them row by row): written first, kept as the independent reference of the
  tests (``tests/test_escape_finish.py``) and of ``benchmarks/bench_escape_finish.py``.
"""

from __future__ import annotations

import math

import numpy as np

#: Window-change histogram: bin 0 holds ``|dr| < 10**HIST_LOG_MIN`` (and exact zeros),
#: bin ``b >= 1`` holds ``10**(HIST_LOG_MIN + (b - 1)/HIST_PER_DECADE) <= |dr| <`` the next edge.
HIST_LOG_MIN = -20.0
HIST_PER_DECADE = 100.0
NBINS = 2 + int(-HIST_LOG_MIN * HIST_PER_DECADE) + 40      # up to |dr| = 2.5


def median_stderr(a):
    """Distribution-free standard error of the median of each row of ``a`` (shape ``(m, n)``)."""
    a = np.sort(np.asarray(a, dtype=float), axis=-1)
    n = a.shape[-1]
    lo = int(max(0, math.floor(n / 2 - math.sqrt(n) / 2)))
    hi = int(min(n - 1, math.ceil(n / 2 + math.sqrt(n) / 2) - 1))
    return 0.5 * (a[..., hi] - a[..., lo])


def hist_quantile(hist, ranks):
    """Values at 0-based fractional ``ranks`` of the sample binned in ``hist`` (one row).

    Inside a bin the value is interpolated geometrically between its edges (counts spread
    evenly in log); bin 0 (below ``10**HIST_LOG_MIN``) reads as 0.  The bins are 1/100 of
    a decade wide (2.3 %), so a quantile is exact to better than that.
    """
    cum = np.cumsum(hist)
    out = []
    for q in np.atleast_1d(ranks):
        b = int(np.searchsorted(cum, q + 0.5, side="left"))
        if b == 0 or cum[-1] == 0:
            out.append(0.0)
            continue
        before = cum[b - 1]
        frac = (q + 0.5 - before) / hist[b]
        lo = HIST_LOG_MIN + (b - 1) / HIST_PER_DECADE
        out.append(10.0 ** (lo + frac / HIST_PER_DECADE))
    return np.array(out)


def window_rate(hist, window):
    """``(median, stderr)`` of ``|r_{qw} - r_{(q-1)w}| / w`` over all windows of one row."""
    n = int(hist.sum())
    if n == 0:
        return np.nan, np.nan
    lo = max(0.0, math.floor(n / 2 - math.sqrt(n) / 2))
    hi = min(n - 1.0, math.ceil(n / 2 + math.sqrt(n) / 2) - 1)
    med, qlo, qhi = hist_quantile(hist, [(n - 1) / 2.0, lo, hi])
    return med / window, 0.5 * (qhi - qlo) / window


#: Mean squared radius change at or below this is round-off (an rms change of 1e-12, four
#: orders of magnitude above the ulp of a radius): no dispersion to fit.
MSD_ROUNDOFF = 1e-24


def dispersion_fit(msd):
    """Fit ``MSD(n) = c + 2 D n`` over ``n = 1..len(msd)``: ``(D, R^2, exponent)``.

    ``exponent`` is the least-squares slope of ``log MSD`` against ``log n`` (1 for
    diffusive spreading, 2 for ballistic drift) over the lags ``n >= len(msd) / 5`` where
    MSD > 0: a seed deep in the bulk keeps its radius until it first meets a layer, and
    that onset (a few periods) would otherwise dominate the log-log slope.
    """
    L = msd.shape[0]
    if L < 3:
        return np.nan, np.nan, np.nan
    n = np.arange(1, L + 1, dtype=float)
    A = np.column_stack([np.ones(L), n])
    coef, *_ = np.linalg.lstsq(A, msd, rcond=None)
    resid = msd - A @ coef
    ss = float(((msd - msd.mean()) ** 2).sum())
    r2 = 1.0 - float((resid ** 2).sum()) / ss if ss > 0 else np.nan
    if not float(np.max(msd)) > MSD_ROUNDOFF:
        # no radial change beyond round-off (the symmetric case): the shape of the MSD curve
        # is noise, so its fit quality and growth exponent mean nothing
        return 0.5 * coef[1], np.nan, np.nan
    pos = (msd > 0) & (n >= L / 5.0)
    expo = np.polyfit(np.log(n[pos]), np.log(msd[pos]), 1)[0] if pos.sum() >= 3 else np.nan
    return 0.5 * coef[1], r2, expo


def first_passage_median(fpt):
    """Median first-passage period of one row, tracers that never left counting as later than
    every period; NaN when half or more never left."""
    f = np.where(fpt < 0, np.inf, fpt)
    med = float(np.median(f))
    return med if np.isfinite(med) else np.nan


# --- the whole final step, row by row in numpy (the reference) ---------------------------
#: Per-point (scalar) variables, in the order of the rows of :func:`finish_rows`'s ``stats``.
STATS = ("escape_window_rate", "escape_window_rate_stderr", "escape_slope_rate",
         "escape_slope_rate_stderr", "escape_rate_max", "escape_fraction", "escape_diffusion",
         "escape_diffusion_r2", "escape_msd_exponent", "escape_first_passage",
         "escape_never_left")
NSTAT = len(STATS)


def finish_numpy(slope, stderr, maxdev, fpt, hist, msd, window, tolerance, lags):
    """The variables of ``escape_rate`` from the raw lane outputs, in numpy, one grid row at a
    time: ``slope, stderr, maxdev, fpt`` are ``(m, tracers)``, ``hist`` ``(m, NBINS)``,
    ``msd`` ``(m, L)`` the mean (over tracers) squared change at lags ``1..L``,
    ``L = min(lags, periods)``.  Returns ``{name: array}`` for :data:`STATS` plus
    ``escape_slope``, ``escape_msd`` (``(m, lags)``, NaN beyond ``L``) and
    ``escape_first_passage_tracer``."""
    a = np.abs(slope)
    win = np.array([window_rate(h, window) for h in hist]).reshape(-1, 2)
    disp = np.array([dispersion_fit(mr) for mr in msd]).reshape(-1, 3)
    msd_out = np.full((slope.shape[0], lags), np.nan)
    msd_out[:, :msd.shape[1]] = msd
    return {
        "escape_window_rate": win[:, 0],
        "escape_window_rate_stderr": win[:, 1],
        "escape_slope_rate": np.median(a, axis=1),
        "escape_slope_rate_stderr": np.sqrt(median_stderr(a) ** 2
                                            + np.median(stderr, axis=1) ** 2),
        "escape_rate_max": a.max(axis=1),
        "escape_fraction": (maxdev > tolerance).mean(axis=1),
        "escape_slope": slope,
        "escape_diffusion": disp[:, 0],
        "escape_diffusion_r2": disp[:, 1],
        "escape_msd_exponent": disp[:, 2],
        "escape_msd": msd_out,
        "escape_first_passage": np.array([first_passage_median(f) for f in fpt]),
        "escape_never_left": (fpt < 0).mean(axis=1),
        "escape_first_passage_tracer": np.where(fpt < 0, np.nan, fpt),
    }
