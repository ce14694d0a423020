"""``escape_rate`` of a small study in plain numpy: the same numbers as the Numba kernel, no compile.

The first run of a study after an install used to spend ~15 s of CPU compiling the
escape kernel chain for a computation of ~0.03 s (issue 22).  A study that is small
(:func:`eligible`: method ``exact``, half full, at most :data:`MAX_TRACER_PERIODS`
tracer-periods in a chunk) runs here instead: every lane of the chunk at once through
:mod:`tumblerstudy.closed_form_numpy`, the accumulator of
:mod:`.escape_kernels` (``_escape_init``/``_escape_fold``/``_escape_finish`` on the driver) as
array operations over lanes, and the final step of :func:`.escape_finish.finish_rows`.

Each step performs the compiled kernel's operations in its order, so the archive is the same
bit for bit whichever path ran (``tests/test_numpy_lanes.py`` compares them on studies at the
seams: theta = 0 and 2 pi, eps_x = eps_z, one and two tracers, a window longer than the run,
both seedings):

* seeds: :func:`.dynamics.seeds.seed_points` (the sums and square roots of ``_seed_cap``,
  its golden-angle spiral through ``closed_form_numpy.sincos_turn``);
* the Welford sums of the period counter in Python floats (IEEE doubles), the per-lane sums
  as float64 arrays, the mean squared change summed over a row's tracers in tracer order
  (the driver's lane order), the window histogram's bins with ``math.log10`` (the C
  library's, as the kernel's);
* the final step: :func:`.escape_estimators.finish_numpy` (its medians, quantiles and
  fractions are :func:`finish_rows`'s bit for bit, ``tests/test_escape_finish.py``) with the
  dispersion fit of ``_dispersion_row`` (closed-form sums in its order) in place of
  ``lstsq``.

The map itself runs from the shipped object code where :mod:`tumblerstudy.native` loads (the
kernels' ``advance_rb`` compiled ahead of time: every period's bulk radius at once, then the
accumulator folds them in order), else in numpy.  Cost: with the object ~0.06-0.13 us per
tracer-period for the map plus the accumulator's numpy calls (~20 us a period); in numpy
~0.5 us per tracer-period (numpy's per-call overhead on a few hundred lanes) against ~0.06 us
compiled, so beyond a few million tracer-periods the compiled kernel wins even with its
compile; ``python benchmarks/bench_first_contact.py`` measures them.
"""

from __future__ import annotations

import math

import numpy as np

from .. import closed_form_numpy as cfn
from .. import native
from ..method_names import is_plain_exact

#: outputs (a direct call: chunks) up to this many tracer-periods (tracers x periods x grid
#: points) run here
MAX_TRACER_PERIODS = 2_000_000
#: the switch of every numpy-lanes path (``closed_form_numpy.ENV_SWITCH``: "0" runs every
#: chunk compiled), and whether it is on
ENV_SWITCH, enabled = cfn.ENV_SWITCH, cfn.enabled
#: the seedings (dynamics.seeds.SEEDINGS: mode 0 and 1)
SEEDINGS = ("transect", "uniform")
#: dynamics.seeds._GOLDEN_TURN
_GOLDEN_TURN = 0.5 * (3.0 - math.sqrt(5.0))


def method_ok(method, fill=None) -> bool:
    """Whether ``method`` (a ``[method]`` dict or ``None``) and ``fill`` are what this path
    computes: ``exact`` without settings, on the CPU (:func:`~tumblerstudy.method_names.
    is_plain_exact`), every row half full."""
    return is_plain_exact(method) and (fill is None
                                       or not np.any(np.asarray(fill, dtype=float) != 0.5))


def runs_here(tracer_periods, method, fill=None) -> bool:
    """Whether a chunk of ``tracer_periods`` runs on the numpy lanes: they are on
    (:func:`enabled`), :func:`method_ok`, and then the method's ``lanes`` where the planner set
    it (``"numpy"``: the whole output is small, :func:`output_compiles`; ``"numba"``: it is
    not, so its chunks, small or not, run compiled), else (a direct call) at most
    :data:`MAX_TRACER_PERIODS` tracer-periods in the chunk."""
    if not (enabled() and method_ok(method, fill)):
        return False
    lanes = method.get("lanes") if isinstance(method, dict) else None
    if lanes is not None:
        return lanes == "numpy"
    return int(tracer_periods) <= MAX_TRACER_PERIODS


def eligible(P, fill, tracers, periods, method) -> bool:
    """Whether an ``escape_rate`` chunk of rows ``P`` runs here (:func:`runs_here`)."""
    return runs_here(P.shape[0] * int(tracers) * int(periods), method, fill)


def output_compiles(op, tracer_periods) -> bool:
    """Whether the planned output ``op`` (:class:`~tumblerstudy.study.plan.tasks.OutputPlan`)
    calls the Numba kernels, its ``Output.compiles``: not where the numpy lanes are on, every
    sweep block is exact and half full (:func:`method_ok`; a study naming a fill other than
    1/2 adds ``fill`` to the output's ``depends_on``) and the whole output is at most
    :data:`MAX_TRACER_PERIODS` tracer-periods (``tracer_periods(knobs)`` per grid point)."""
    if not enabled():
        return True
    fill = [0.0] if "fill" in op.output.depends_on else None     # a fill other than 1/2
    total = 0
    for knobs, method in op.combos():
        if not method_ok(method, fill):
            return True
        total += op.n_param * int(tracer_periods(knobs))
    return total > MAX_TRACER_PERIODS


def seeds(P, n, mode):
    """:func:`.escape_kernels._seed_all` (half full): ``(m * n, 3)``, tracer ``i`` of row ``j`` at
    ``j * n + i``."""
    out = np.empty((P.shape[0] * n, 3))
    k = np.arange(n)
    t = (k + 0.5) / n
    for j in range(P.shape[0]):
        rbar, emax = float(P[j, 4]), max(float(P[j, 0]), float(P[j, 1]))
        qlim = (rbar - emax) * (rbar + emax) / ((1.0 - emax) * (1.0 + emax)) * (1.0 - 1e-6)
        if mode == 0:
            x = math.sqrt(0.5 * qlim) * (2.0 * t - 1.0)
            z = -x
            q = 2.0 * x * x
        else:
            cmin = math.sqrt(max(0.0, 1.0 - qlim / (rbar * rbar)))
            c = 1.0 - t * (1.0 - cmin)
            v = (1.0 - c) * (1.0 + c)
            sphi = np.sqrt(np.where(v > 0.0, v, 0.0))
            sn, cs = cfn.sincos_turn(k * _GOLDEN_TURN)
            x = rbar * sphi * cs
            z = rbar * sphi * sn
            q = x * x + z * z
        sq = np.sqrt(q)
        v = (rbar - sq) * (rbar + sq)
        o = out[j * n:(j + 1) * n]
        o[:, 0] = x
        o[:, 1] = -np.sqrt(np.where(v > 0.0, v, 0.0))
        o[:, 2] = z
    return out


def _bins(v, log_min, per_decade, nbins):
    """:func:`.escape_kernels._hist_bin` of each value: ``math.log10`` per value (the C
    library's, as the kernel's call; numpy's own ``log10`` may be a SIMD loop of other last
    bits), the rest in IEEE arithmetic as there."""
    out = np.zeros(v.shape[0], dtype=np.int64)
    ok = v >= 10.0 ** log_min
    n = int(ok.sum())
    if n:
        lg = np.fromiter(map(math.log10, v[ok].tolist()), dtype=np.float64, count=n)
        out[ok] = np.minimum(1 + np.floor((lg - log_min) * per_decade).astype(np.int64), nbins - 1)
    return out


def lanes(P, nt, periods, mode, window, delta, L, hist_spec):
    """:func:`.escape_kernels.escape_run` with the exact map on the rows ``P`` (``(m, 5)``):
    ``(slope, stderr, maxdev, fpt)`` flat per tracer, ``hist`` ``(m, nbins)``, ``msd`` ``(m, L)``
    (sums over tracers)."""
    log_min, per_decade, nbins = hist_spec
    m = P.shape[0]
    rows = np.repeat(np.arange(m), nt)
    ez, ex, tz, tx, rb = (np.repeat(P[:, c], nt) for c in range(5))
    s = seeds(P, nt, mode)
    x, y, z = s[:, 0].copy(), s[:, 1].copy(), s[:, 2].copy()
    hist = np.zeros((m, nbins), dtype=np.int64)
    msd = np.zeros((m, L))
    rz, rx = cfn.Rotation(ez, tz), cfn.Rotation(ex, tx)
    br = cfn.bulk_radius(x, y, z, ez)                        # r_0 (_escape_init)
    r0, rw = br, br
    md = np.zeros_like(br)
    cnd = np.zeros_like(br)
    m2d = np.zeros_like(br)
    dmax = np.zeros_like(br)
    fp = np.full_like(br, -1.0)
    cnt = [1.0, 0.0, 0.0]                                    # k, mean n, M2 of n

    def fold(br, n):                                         # _escape_fold
        nonlocal md, cnd, m2d, dmax, fp, rw
        k = cnt[0] + 1.0
        dn = n - cnt[1]
        mn = cnt[1] + dn / k
        cnt[0], cnt[1], cnt[2] = k, mn, cnt[2] + dn * (n - mn)
        d = br - r0
        dd = d - md
        md = md + dd / k
        e = d - md                                           # the kernel's (d - md), once
        cnd = cnd + dn * e
        m2d = m2d + dd * e
        ad = np.abs(d)
        dmax = np.where(ad > dmax, ad, dmax)
        fp = np.where((fp < 0.0) & (np.abs(br - rb) > delta), float(n), fp)
        if n <= L:
            d2 = (d * d).reshape(m, nt)
            col = msd[:, n - 1]
            for i in range(nt):                              # the driver's lane order
                col += d2[:, i]
        if n % window == 0:
            np.add.at(hist, (rows, _bins(np.abs(br - rw), log_min, per_decade, nbins)), 1)
            rw = br

    path = np.empty((periods, x.shape[0])) if native.available() else None
    if path is not None:                                     # the map compiled (native.py)
        native.advance(x, y, z, ez, ex, tz, tx, periods, br=path)
    for n in range(1, periods + 1):
        if path is None:
            x, y, z, br = cfn.period_rb(x, y, z, rz, rx)
        else:
            br = path[n - 1]
        if n >= 2:
            fold(br, n - 1)
    fold(cfn.bulk_radius(x, y, z, ez), periods)              # r_N (_escape_finish)
    k, m2n = cnt[0], cnt[2]
    slope = cnd / m2n                                        # _finish
    ss = m2d - slope * cnd
    ss = np.where(ss < 0.0, 0.0, ss)
    stderr = np.sqrt(ss / (k - 2.0) / m2n) if k > 2.0 else np.full_like(ss, np.nan)
    return slope, stderr, dmax, fp, hist, msd


def dispersion_row(msd, roundoff):
    """:func:`.escape_finish._dispersion_row` of one row of mean squared changes, in its
    order of operations: ``(D, R^2, exponent)``."""
    v = msd.tolist()
    L = len(v)
    if L < 3:
        return np.nan, np.nan, np.nan
    nbar = (L + 1) / 2.0
    s = 0.0
    mx = -math.inf
    for x in v:
        s += x
        if x > mx or math.isnan(x):
            mx = x if not math.isnan(mx) else mx
    mbar = s / L
    sxx = sxy = ss = 0.0
    for i, x in enumerate(v):
        dx = (i + 1) - nbar
        dy = x - mbar
        sxx += dx * dx
        sxy += dx * dy
        ss += dy * dy
    b = sxy / sxx
    rss = 0.0
    for i, x in enumerate(v):
        e = (x - mbar) - b * ((i + 1) - nbar)
        rss += e * e
    r2 = 1.0 - rss / ss if ss > 0.0 else np.nan
    if not mx > roundoff:
        return 0.5 * b, np.nan, np.nan
    use = [(math.log(i + 1.0), math.log(x)) for i, x in enumerate(v)
           if x > 0.0 and (i + 1) >= L / 5.0]
    expo = np.nan
    if len(use) >= 3:
        sx = sy = 0.0
        for lx, ly in use:
            sx += lx
            sy += ly
        xb, yb = sx / len(use), sy / len(use)
        cxx = cxy = 0.0
        for lx, ly in use:
            dx = lx - xb
            cxx += dx * dx
            cxy += dx * (ly - yb)
        expo = cxy / cxx
    return 0.5 * b, r2, expo


def chunk_statistics(P, tracers, periods, seeding, window, delta, lags, tolerance,
                     slice_rows=512):
    """:func:`.escape.chunk_statistics` (method ``exact``, half full) of the rows ``P``:
    ``{name: array}``, the same numbers bit for bit.  The rows run in slices of ``slice_rows``
    (one slice's histogram, ``slice_rows x NBINS`` int64, is the working memory)."""
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
    rows = max(1, int(slice_rows))
    parts = [_slice_statistics(P[a:a + rows], tracers, periods, seeding, window, delta, lags,
                               tolerance) for a in range(0, P.shape[0], rows)]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _slice_statistics(P, tracers, periods, seeding, window, delta, lags, tolerance):
    from .escape_estimators import (HIST_LOG_MIN, HIST_PER_DECADE, MSD_ROUNDOFF, NBINS,
                                    finish_numpy)

    m, nt = P.shape[0], int(tracers)
    L = int(min(lags, periods))
    mode = SEEDINGS.index(seeding)
    slope, se, dev, fpt, hist, msd = lanes(P, nt, int(periods), mode, int(window), float(delta),
                                           L, (HIST_LOG_MIN, HIST_PER_DECADE, NBINS))
    mean = msd / nt
    out = finish_numpy(slope.reshape(m, nt), se.reshape(m, nt), dev.reshape(m, nt),
                       fpt.reshape(m, nt), hist, mean, window, tolerance, int(lags))
    fits = np.array([dispersion_row(r, MSD_ROUNDOFF) for r in mean]).reshape(m, 3)
    for c, name in enumerate(("escape_diffusion", "escape_diffusion_r2", "escape_msd_exponent")):
        out[name] = fits[:, c]
    return out
