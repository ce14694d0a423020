"""The fit of a mixing curve: ``I(n) ~ A e^{-n/tau} + bias`` (variable projection over
``tau``, closed-form ``A`` and ``bias`` for each ``tau``), and its status codes.

Split from :mod:`.mixing` (which re-exports every name); the definitions of ``tau`` and
``bias`` and why they are fitted this way are in that module's docstring.  ``exp`` and ``log``
are :mod:`tumblerstudy.model.detmath`'s, so the fit is the same on every CPU.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..model.detmath import exp as dm_exp, log as dm_log

_JIT = dict(cache=True, nogil=True, error_model="numpy")

#: fit status codes (``mixing_fit_status``)
OK, NO_DECAY, FAST, SLOW, FAILED = 0, 1, 2, 3, 4
STATUS = {
    OK: "ok",
    NO_DECAY: "no_decay",      # I does not drop: no time constant (tau, bias = NaN)
    FAST: "fast",              # tau < 0.5 period: the decay is over after one period (tau unresolved)
    SLOW: "slow",              # tau > window/3: the plateau is extrapolated (bias unreliable)
    FAILED: "failed",          # non-finite curve or window too short (tau, bias = NaN)
}


# ----------------------------------------------------------------------------- fit


@numba.njit(**_JIT)
def _vp(n, I, tau):
    """Least squares of ``I ~ A e^{-n/tau} + b`` for fixed ``tau``: ``(rss, A, b)``."""
    k = n.shape[0]
    se = 0.0
    see = 0.0
    sy = 0.0
    sey = 0.0
    for i in range(k):
        e = dm_exp(-n[i] / tau)
        se += e
        see += e * e
        sy += I[i]
        sey += e * I[i]
    det = see * k - se * se
    if det <= 1e-300 * max(1.0, see * k):
        b = sy / k
        A = 0.0
    else:
        A = (k * sey - se * sy) / det
        b = (see * sy - se * sey) / det
    rss = 0.0
    for i in range(k):
        r = I[i] - A * dm_exp(-n[i] / tau) - b
        rss += r * r
    return rss, A, b


@numba.njit(**_JIT)
def fit_decay(n, I, tau_min, tau_max):
    """``(tau, A, bias, rss, se_tau, se_bias)`` of the least-squares fit ``A e^{-n/tau} + bias``."""
    lo = dm_log(tau_min)
    hi = dm_log(tau_max)
    G = 64
    best = 0
    brss = np.inf
    for g in range(G + 1):
        rss, A, b = _vp(n, I, dm_exp(lo + (hi - lo) * g / G))
        if rss < brss:
            brss = rss
            best = g
    a = lo + (hi - lo) * max(best - 1, 0) / G
    c = lo + (hi - lo) * min(best + 1, G) / G
    gr = 0.5 * (math.sqrt(5.0) - 1.0)
    x1 = c - gr * (c - a)
    x2 = a + gr * (c - a)
    f1 = _vp(n, I, dm_exp(x1))[0]
    f2 = _vp(n, I, dm_exp(x2))[0]
    for _ in range(60):
        if f1 < f2:
            c = x2
            x2 = x1
            f2 = f1
            x1 = c - gr * (c - a)
            f1 = _vp(n, I, dm_exp(x1))[0]
        else:
            a = x1
            x1 = x2
            f1 = f2
            x2 = a + gr * (c - a)
            f2 = _vp(n, I, dm_exp(x2))[0]
    tau = dm_exp(0.5 * (a + c))
    rss, A, b = _vp(n, I, tau)
    k = n.shape[0]
    # Gauss-Newton covariance from the Jacobian in (A, tau, b).  J^T J and its inverse in
    # plain loops and cofactors, not BLAS/LAPACK: their kernels (and so the last bits)
    # depend on the CPU (docs/reproducibility.md).
    M = np.zeros((3, 3))
    for i in range(k):
        e = dm_exp(-n[i] / tau)
        row = (e, A * e * n[i] / (tau * tau), 1.0)
        for a in range(3):
            for c in range(3):
                M[a, c] += row[a] * row[c]
    se_tau = np.nan
    se_b = np.nan
    if k > 3:
        s2 = rss / (k - 3)
        # cofactors of the symmetric M; its inverse is cofactor / det
        c00 = M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1]
        c01 = M[1, 2] * M[2, 0] - M[1, 0] * M[2, 2]
        c02 = M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]
        det = M[0, 0] * c00 + M[0, 1] * c01 + M[0, 2] * c02
        if abs(det) > 1e-300:
            v_tau = (M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0]) / det * s2
            v_b = (M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]) / det * s2
            if v_tau >= 0.0:
                se_tau = math.sqrt(v_tau)
            if v_b >= 0.0:
                se_b = math.sqrt(v_b)
    return tau, A, b, rss, se_tau, se_b


def fit_curve(I, fit_start=0, fit_end=None, min_drop=0.02):
    """Fit one curve ``I[0..P]`` over ``fit_start <= n <= fit_end``; returns a dict with
    ``tau, bias, amplitude, residual (rms), tau_stderr, bias_stderr, status``.

    ``status`` (see :data:`STATUS`): ``no_decay`` when ``I`` drops by less than
    ``max(min_drop, 3 rms residual)`` between the start of the window and its last
    tenth (tau, bias NaN); ``failed`` for a non-finite curve or a window of < 5
    periods (NaN); ``fast`` when ``tau < 0.5``; ``slow`` when ``tau`` exceeds a third
    of the window; else ``ok``.
    """
    I = np.asarray(I, dtype=float)
    P = I.shape[0] - 1
    n1 = P if fit_end is None or fit_end <= 0 else min(int(fit_end), P)
    n0 = int(fit_start)
    nan = float("nan")
    res = dict(tau=nan, bias=nan, amplitude=nan, residual=nan, tau_stderr=nan, bias_stderr=nan,
               status=FAILED)
    if n1 - n0 + 1 < 5:
        return res
    n = np.arange(n0, n1 + 1, dtype=float)
    y = I[n0:n1 + 1]
    if not np.isfinite(y).all():
        return res
    width = n1 - n0
    tau, A, b, rss, se_tau, se_b = fit_decay(n - n0, y, 0.05, 100.0 * width)
    rms = math.sqrt(rss / y.size)
    res.update(residual=rms)
    tail = y[-max(1, y.size // 10):].mean()
    if y[0] - tail < max(min_drop, 3.0 * rms) or A <= 0.0:
        res["status"] = NO_DECAY
        return res
    res.update(tau=tau, bias=b, amplitude=A * dm_exp(n0 / tau) if tau > 0 else nan,
               tau_stderr=se_tau, bias_stderr=se_b)
    res["status"] = FAST if tau < 0.5 else (SLOW if tau > width / 3.0 else OK)
    return res
