"""escape_rate at a fill other than 1/2 (docs/fill_fraction.md section 10): the tracers lost to
the corner set below half full (excluded from the statistics by a rerun of the point from its
survivors' seeds).  The fill-aware R-bar rule is :func:`tumblerstudy.dynamics.seeds.check_rbar_fill`,
shared with lyapunov and poincare."""

from __future__ import annotations

import numpy as np

from ..model.closed_form_fill import CORNER, OUTSIDE
from ..protocol import FILL
from .escape_estimators import NBINS
from .escape_finish import finish_rows


#: Lane statuses of a tracer lost below half full (docs/fill_fraction.md section 1.3: its layer
#: streamline crosses the wall): excluded from the statistics, counted per point.
LOST = (CORNER, OUTSIDE)


def _lost(status, m, nt):
    return np.isin(status.reshape(m, nt), LOST)


def _raise_failed(meth, status, m, nt, R=None):
    st = status.reshape(m, nt)
    lost = _lost(status, m, nt)
    bad = np.flatnonzero((st != 0).any(axis=1) & ~(lost | (st == 0)).all(axis=1))
    if bad.size:
        raise RuntimeError(f"{meth.name}: integration failed for "
                           f"{np.count_nonzero((st[bad[0]] != 0) & ~lost[bad[0]])} "
                           f"tracer(s) (step limit or step-size underflow)")
    gone = np.flatnonzero(lost.all(axis=1))
    if gone.size:
        f = "" if R is None else f" at fill = {R[gone[0], FILL]:g}"
        raise RuntimeError(f"escape_rate: all {nt} tracers of a point{f} were lost to the corner "
                           f"set (their layer streamline crosses the wall, fill < 1/2)")


def _rerun_survivors(j, P, R, nt, periods, mode, window, delta, L, tolerance, meth, keep, flat,
                     stats, msd_out, fpt_out, seed_all_fill, escape_run_seeded):
    """Point ``j`` again from the seeds of its tracers that were not lost (the lanes are
    independent, so the survivors' paths are the same), so that every statistic of the point is
    over the survivors; the lost tracers' per-tracer values become NaN.  ``seed_all_fill`` and
    ``escape_run_seeded`` are escape's own (passed in: this module sits below it)."""
    idx = np.flatnonzero(keep)
    nk = idx.size
    seeds = np.ascontiguousarray(seed_all_fill(P[j:j + 1], R[j:j + 1], nt, mode)[idx])
    fl = [np.empty(nk) for _ in range(4)]
    hist = np.zeros((1, NBINS), dtype=np.int64)
    msd = np.zeros((1, L))
    st = np.zeros(nk, dtype=np.int8)
    escape_run_seeded(meth.kernel, R[j:j + 1], P[j:j + 1], seeds, nk, int(periods), int(window),
                      float(delta), *fl, hist, msd, st)
    if st.any():
        raise RuntimeError(f"escape_rate: a surviving tracer was lost on the rerun of a point "
                           f"at fill = {R[j, FILL]:g}")
    s1 = np.empty((stats.shape[0], 1))
    m1 = np.empty((1, msd_out.shape[1]))
    f1 = np.empty(nk)
    finish_rows(0, nk, *fl, hist, msd, float(window), float(tolerance), 10.0, s1, m1, f1, True)
    stats[:, j] = s1[:, 0]
    msd_out[j] = m1[0]
    for a, b in zip(flat, fl):
        a[j * nt:(j + 1) * nt] = np.nan
        a[j * nt + idx] = b
    fpt_out[j * nt:(j + 1) * nt] = np.nan
    fpt_out[j * nt + idx] = f1
