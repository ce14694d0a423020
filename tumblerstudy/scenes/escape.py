"""``escape_rate``: how fast tracers leave the shell they start on (paper §4.3, Fig. escape_rates).

Seeds (:mod:`tumblerstudy.dynamics.seeds`)
    ``tracers`` points on the bulk part of the shell ``|X| = rbar``, strictly in the
    bulk of *both* rotations: ``y < -max(eps_z, eps_x) sqrt(1 - x^2 - z^2)``.  On the
    shell that is ``q = x^2 + z^2 < q_max = (rbar^2 - e^2) / (1 - e^2)`` with
    ``e = max(eps_z, eps_x)``, so ``rbar > e`` is required.

    * ``seeding = "transect"`` (default, as in the paper): uniformly along the
      transect ``z = -x``, at the midpoints of ``tracers`` equal intervals of
      ``x in [-x_lim, x_lim]``, ``x_lim = sqrt(q_max (1 - 1e-6) / 2)`` -- the
      outermost seed is half an interval inside the interface (the margin).
    * ``seeding = "uniform"``: area-uniform over the same cap, deterministic
      (a golden-angle spiral in ``cos`` of the polar angle from ``(0, -1, 0)``,
      midpoint rule), so results are reproducible without a random seed.

Action recorded per period
    After each period ``n`` the tracer is at ``X_n``; the next rotation is about z.
    The recorded radius ``r_n`` is the radius the tracer has in the bulk of that
    rotation: ``|X_n|`` when ``X_n`` is in the bulk, else the bulk radius of its
    z-streamline, ``sqrt(1 - (1 - eps_z^2) D)`` with ``D = L^2 - A^2`` from
    :func:`tumblerstudy.model.exact.streamline_state` (the semantics of
    :func:`tumblerstudy.bulk_radius` with ``axis="z"``; :func:`tumblerstudy.dynamics.actions.
    bulk_action`).  In the symmetric case this
    action is conserved by the whole map (paper §3), so every slope is zero to
    round-off.

Statistics (streamed on the driver :mod:`tumblerstudy.model.driver`, no trajectory stored)
    Per tracer, the least-squares slope of ``r_n - r_0`` against ``n = 0..periods``
    (Welford's bivariate update, no cancellation for long runs; its regression standard
    error; ``max_n |r_n - r_0|``), the first period with ``|r_n - rbar| > band``; per grid
    point, the changes ``|r_{qw} - r_{(q-1)w}|`` over windows of ``window`` periods (a
    histogram of 0.01-decade bins) and ``MSD(n)`` for ``n = 1..dispersion_periods``.
    The bulk radius comes from the streamline state the z rotation of the next period
    computes anyway.  Memory is ``O(tracers)`` whatever ``periods`` is.  From these sums
    :func:`tumblerstudy.scenes.escape_finish.finish_rows` (numba, without the GIL) computes
    every per-point variable; :func:`chunk_statistics` runs a chunk in slices of
    :data:`SLICE_ROWS` grid rows, so its working memory does not grow with the chunk.

Variables (see ``docs/escape_estimators.md`` for the measured values and why)
    ``escape_rate``: the estimator of the knob ``estimator`` -- ``"window"`` (default):
    ``escape_window_rate``, the median windowed change per period, the paper's reading
    ("slopes of 1e-3, a 1 % radial change per 10 iterations"); ``"slope"``:
    ``escape_slope_rate``, the median |least-squares slope| over all periods (version 1's
    ``escape_rate``, which reports the net drift of staircases that go up and down);
    ``escape_rate_stderr`` the matching standard error; ``escape_rate_max``, the largest
    |slope|; ``escape_fraction``: share of tracers with ``max_n |r_n - r_0| > tolerance``;
    ``escape_slope``: the signed slope per tracer; ``escape_diffusion`` (+ ``_r2``,
    ``escape_msd_exponent``, ``escape_msd``): radial dispersion; ``escape_first_passage``,
    ``escape_never_left``, ``escape_first_passage_tracer``: first passage out of the band.

Methods
    Every method runs the one loop :func:`escape_run`: the driver of
    :mod:`tumblerstudy.model.driver` with this module's accumulator (:data:`Escape`), the
    method selected by the type of its stepper record (``exact``: float64 lanes, ``exact32``:
    float32 lanes, ``rk4``/``dopri5``: one lane at a time with a status); a point whose settings
    are unfit (e.g. rk4's ``dt`` too large for the layer) or whose integration fails is stored
    as failed.
"""

from __future__ import annotations

import numpy as np

from ..method_names import METHOD_KINDS
from ..protocol import FILL_HALF, param_record, rbar_message, rbar_violation
from . import escape_numpy, lazy_kernels
from .base import Knob, Output, Variable, method_cost_factor, register_output, resolve_method
from .escape_estimators import (HIST_LOG_MIN, HIST_PER_DECADE, NBINS, NSTAT,  # noqa: F401
                                STATS, dispersion_fit, finish_numpy, first_passage_median,
                                hist_quantile, median_stderr, window_rate)
from .escape_numpy import SEEDINGS

#: The Numba side of this output, imported on first use (PEP 562: ``escape.escape_run`` and
#: ``from tumblerstudy.scenes.escape import escape_run`` work as before), so that declaring
#: the output and running a small study through :mod:`.escape_numpy` load no Numba.
_KERNEL_NAMES = {
    "tumblerstudy.scenes.escape_kernels": (
        "_JIT", "_INLINE", "_P_IS_RECORD", "_welford", "_finish", "NACC", "_hist_bin",
        "_acc_start", "_acc_update", "_acc_write", "_seed_all", "_seed_all_fill", "Escape",
        "_escape_init", "_escape_fold", "_escape_update", "_escape_finish", "escape_run",
        "escape_run_seeded", "_count", "escape_kernel"),
    "tumblerstudy.scenes.escape_fill": ("LOST", "_lost", "_raise_failed", "_rerun_survivors"),
    "tumblerstudy.scenes.escape_finish": ("finish_rows",),
    "tumblerstudy.dynamics.seeds": ("seed_points",),
}
#: the modules this output's kernels live in (the compile notice looks at those that define any)
KERNEL_MODULES = tuple(_KERNEL_NAMES)


__getattr__ = lazy_kernels(__name__, _KERNEL_NAMES)


def _check_points(P, fill=None):
    if not np.isfinite(P).all():
        raise ValueError("escape_rate: parameters must be finite")
    half = np.ones(P.shape[0], dtype=bool) if fill is None else (fill == FILL_HALF)
    j = rbar_violation(P[half, 4], P[half, 0], P[half, 1], strict=True)
    if j is not None:
        j = np.flatnonzero(half)[j]
        raise ValueError("escape_rate: " + rbar_message(P[j, 4], P[j, 0], P[j, 1], True,
                                                         "escape_rate"))
    if fill is not None and not half.all():
        from ..dynamics.seeds import check_rbar_fill

        check_rbar_fill("escape_rate", P, fill)


def _prepare(P, tracers, method, fill=None):
    """Checked float64 rows of ``P``, their parameter record (at ``fill``, one per row; ``None``:
    half full), ``m``, ``tracers``, the method and a zeroed status array (one int8 per tracer)."""
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
    if fill is not None:
        fill = np.broadcast_to(np.asarray(fill, dtype=np.float64), P.shape[:1]).copy()
    _check_points(P, fill)
    if fill is None:
        R = param_record(P[:, 0], P[:, 1], P[:, 2], P[:, 3])
    else:
        R = param_record(P[:, 0], P[:, 1], P[:, 2], P[:, 3], fill)
    m, nt = P.shape[0], int(tracers)
    meth = resolve_method(method)
    meth.check_record(R)                                      # e.g. rk4 dt too large for eps
    return P, R, m, nt, meth, np.zeros(m * nt, dtype=np.int8)


def _run(P, R, nt, periods, mode, window, delta, meth, flat, hist, msd, status):
    """One driver call on the rows ``P``; ``flat``, ``hist``, ``msd``, ``status`` are theirs."""
    from ..model.stepper import for_record
    from .escape_kernels import escape_run

    # escape_rate runs half full only (it refuses fill != 1/2): no fill lanes compiled
    escape_run(for_record(meth.kernel, R), R, P, nt, int(periods), mode, int(window),
               float(delta), *flat, hist, msd, status)


def _raw_statistics(P, tracers, periods, seeding, window, delta, lags, method, fill=None):
    """Run the lane kernel on rows of ``P`` (``(m, 5)``); per-tracer arrays are ``(m, tracers)``."""
    P, R, m, nt, meth, status = _prepare(P, tracers, method, fill)
    flat = [np.empty(m * nt) for _ in range(4)]
    hist = np.zeros((m, NBINS), dtype=np.int64)
    msd = np.zeros((m, int(min(lags, periods))))
    from .escape_fill import _lost, _raise_failed

    _run(P, R, nt, periods, SEEDINGS.index(seeding), window, delta, meth, flat, hist, msd, status)
    _raise_failed(meth, status, m, nt, R)
    if _lost(status, m, nt).any():
        raise RuntimeError("escape_rate: tracers lost to the corner set (fill < 1/2); use "
                           "chunk_statistics, which excludes them")
    slope, se, dev, fpt = (a.reshape(m, nt) for a in flat)
    return {"slope": slope, "stderr": se, "maxdev": dev, "fpt": fpt, "hist": hist,
            "msd": msd / nt}


def tracer_statistics(P, tracers, periods, seeding="transect", method=None):
    """Slope statistics on rows of ``P`` (``(m, 5)``): ``(slope, stderr, maxdev)``, each
    ``(m, tracers)`` (the interface of output version 1).

    ``method``: ``None``/``{"kind": "exact"}`` for the exact map, else a ``[method]``
    dict (kind and settings) of the integrator registry.
    """
    r = _raw_statistics(P, tracers, periods, seeding, max(int(periods), 1), 1.0, 0, method)
    return r["slope"], r["stderr"], r["maxdev"]


#: Grid rows per lane call of :func:`chunk_statistics`: the per-row histogram is NBINS int64
#: (16 KB), so a slice holds at most 8 MB whatever the chunk size.
SLICE_ROWS = 512


def chunk_statistics(P, tracers, periods, seeding, window, delta, lags, tolerance, method,
                     slice_rows=SLICE_ROWS, fill=None, lanes="auto"):
    """Every variable of ``escape_rate`` for the rows of ``P`` (``(m, 5)``), except the choice
    of ``escape_rate`` itself: ``{name: array}``.

    The rows go through the lanes and :func:`finish_rows` in slices of ``slice_rows``, reusing
    one histogram and one MSD buffer (working memory O(slice), not O(chunk)); both kernels run
    without the GIL, so the Python work (and the GIL) is O(1) per slice.  The numbers do not
    depend on ``slice_rows`` (every lane is one tracer; tests/test_escape_finish.py).

    ``lanes``: ``"auto"`` runs a small chunk (:func:`.escape_numpy.eligible`) in numpy, nothing
    compiled, with the same numbers bit for bit (tests/test_numpy_lanes.py), others on the
    Numba driver; ``"numba"`` always the driver.
    """
    if lanes == "auto" and escape_numpy.eligible(np.reshape(P, (-1, 5)), fill, tracers, periods,
                                                 method):
        P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
        _check_points(P)
        return escape_numpy.chunk_statistics(P, tracers, periods, seeding, window, delta, lags,
                                             tolerance, slice_rows)
    from .escape_finish import finish_rows
    from .escape_fill import _lost, _raise_failed, _rerun_survivors
    from .escape_kernels import _seed_all_fill, escape_run_seeded

    P, R, m, nt, meth, status = _prepare(P, tracers, method, fill)
    L = int(min(lags, periods))
    flat = [np.empty(m * nt) for _ in range(4)]
    stats = np.empty((NSTAT, m))
    msd_out = np.empty((m, int(lags)))
    fpt_out = np.empty(m * nt)
    rows = max(1, min(int(slice_rows), m))
    hist = np.zeros((rows, NBINS), dtype=np.int64)
    msd = np.zeros((rows, L))
    mode = SEEDINGS.index(seeding)
    for a in range(0, m, rows):
        b = min(a + rows, m)
        _run(P[a:b], R[a:b], nt, periods, mode, window, delta, meth,
             [f[a * nt:b * nt] for f in flat], hist[:b - a], msd[:b - a], status[a * nt:b * nt])
        finish_rows(a, nt, *flat, hist[:b - a], msd[:b - a], float(window), float(tolerance),
                    10.0, stats, msd_out, fpt_out, True)
    _raise_failed(meth, status, m, nt, R)
    lost = _lost(status, m, nt)
    for j in np.flatnonzero(lost.any(axis=1)):
        _rerun_survivors(j, P, R, nt, periods, mode, window, delta, L, tolerance, meth,
                         ~lost[j], flat, stats, msd_out, fpt_out, _seed_all_fill, escape_run_seeded)
    out = dict(zip(STATS, stats))
    out["escape_slope"] = flat[0].reshape(m, nt)
    out["escape_msd"] = msd_out
    out["escape_first_passage_tracer"] = fpt_out.reshape(m, nt)
    return out


def _chunk_inputs(params, knobs):
    """Knobs with defaults filled (callers may pass a few), the ``(m, 5)`` points and the
    window (a run shorter than a window is one window)."""
    knobs = {**{k.name: k.default for k in ESCAPE_RATE.knobs}, **knobs}
    P = np.column_stack([np.asarray(params[p], dtype=float)
                         for p in ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")])
    return knobs, P, min(knobs["window"], knobs["periods"]), params.get("fill")


def _with_estimator(knobs, out):
    """``out`` plus ``escape_rate`` and its stderr: the estimator the knob names."""
    est = {"window": "escape_window_rate", "slope": "escape_slope_rate"}[knobs["estimator"]]
    return {"escape_rate": out[est], "escape_rate_stderr": out[est + "_stderr"], **out}


def _compute_chunk(params, knobs, method):
    knobs, P, w, fill = _chunk_inputs(params, knobs)
    r = chunk_statistics(P, knobs["tracers"], knobs["periods"], knobs["seeding"], w,
                         knobs["band"], knobs["dispersion_periods"], knobs["tolerance"], method,
                         fill=fill)
    return _with_estimator(knobs, r)


def _compute_chunk_numpy(params, knobs, method):
    """:func:`_compute_chunk` as it was before :func:`finish_rows`: the lanes, then the numpy
    reference :func:`finish_numpy` row by row (holding the GIL).  For the tests and
    benchmarks/bench_escape_finish.py."""
    knobs, P, w, fill = _chunk_inputs(params, knobs)
    r = _raw_statistics(P, knobs["tracers"], knobs["periods"], knobs["seeding"], w,
                        knobs["band"], knobs["dispersion_periods"], method, fill)
    return _with_estimator(knobs, finish_numpy(r["slope"], r["stderr"], r["maxdev"], r["fpt"],
                                               r["hist"], r["msd"], w, knobs["tolerance"],
                                               knobs["dispersion_periods"]))


def _compiles(op):
    """Whether the planned output ``op`` calls the Numba kernels (:func:`.escape_numpy.
    output_compiles`; the planner then sends the chunks of a small one to the numpy lanes,
    ``lanes = "numpy"``; a larger output runs every chunk compiled, however small its chunks)."""
    return escape_numpy.output_compiles(op, lambda k: int(k["tracers"]) * int(k["periods"]))


ESTIMATORS = ("window", "slope")

ESCAPE_RATE = register_output(Output(
    name="escape_rate",
    description="Rate at which tracers seeded on the bulk part of the shell rbar leave it (paper §4.3).",
    depends_on=("eps_z", "eps_x", "theta_z", "theta_x", "rbar"),
    knobs=(
        Knob("tracers", 20, int, min=1, max=100_000, doc="number of seeds on the shell"),
        Knob("periods", 500, int, min=2, max=100_000_000, doc="flow periods per tracer"),
        Knob("seeding", "transect", str, choices=SEEDINGS,
             doc="'transect': along z = -x (paper); 'uniform': area-uniform over the bulk cap"),
        Knob("tolerance", 1e-6, float, min=0.0, max=1.0, min_open=True,
             doc="radius change counted as escape in escape_fraction"),
        Knob("estimator", "window", str, choices=ESTIMATORS,
             doc="what escape_rate holds: 'window' (median |r change| over windows of `window` "
                 "periods / window, the paper's reading) or 'slope' (median |least-squares slope| "
                 "over all periods, output version 1)"),
        Knob("window", 10, int, min=1, max=100_000_000,
             doc="periods per window of the windowed rate (the paper's 'per 10 iterations'); "
                 "periods if fewer"),
        Knob("band", 0.01, float, min=0.0, max=1.0, min_open=True,
             doc="half-width delta of the band |r - rbar| <= delta of the first-passage time"),
        Knob("dispersion_periods", 50, int, min=3, max=100_000,
             doc="lags n = 1..this of the mean squared radius change fitted for the diffusion"),
    ),
    kernel="exact_map",
    methods=METHOD_KINDS,
    method_keys=("dt", "interface", "rtol", "atol", "max_steps"),
    variables=(
        Variable("escape_rate", "escape rate of the bulk radius (estimator knob)", "1",
                 "the estimator chosen by the knob `estimator`: escape_window_rate (default, "
                 "'window') or escape_slope_rate ('slope'); radius per flow period"),
        Variable("escape_rate_stderr", "standard error of escape_rate", "1",
                 "escape_window_rate_stderr or escape_slope_rate_stderr, as escape_rate"),
        Variable("escape_window_rate", "windowed escape rate of the bulk radius", "1",
                 "median over all tracers and all consecutive windows of `window` periods of "
                 "|r_{q w} - r_{(q-1) w}| / w, r_n the bulk-radius action after n periods "
                 "(radius per flow period; binned in 0.01-decade bins, exact to < 2.3 %)"),
        Variable("escape_window_rate_stderr", "standard error of escape_window_rate", "1",
                 "half the spread of the window changes / w at ranks N/2 -+ sqrt(N)/2 of the N "
                 "windows (distribution-free standard error of a median)"),
        Variable("escape_slope_rate", "median least-squares escape rate", "1",
                 "median over tracers of |d r / d n|, the least-squares slope of the bulk-radius "
                 "action against the period count n = 0..periods (output version 1's escape_rate)"),
        Variable("escape_slope_rate_stderr", "standard error of escape_slope_rate", "1",
                 "distribution-free standard error of the median over tracers combined in "
                 "quadrature with the median per-tracer regression standard error"),
        Variable("escape_rate_max", "largest least-squares escape rate", "1",
                 "max over tracers of |d r / d n| (least-squares slope, radius per flow period)"),
        Variable("escape_fraction", "fraction of tracers that left the shell", "1",
                 "share of tracers whose bulk radius moved by more than the tolerance knob "
                 "at some period"),
        Variable("escape_slope", "signed escape rate of each tracer", "1",
                 "least-squares slope of the bulk radius against the period count, per tracer",
                 dims=("tracer",)),
        Variable("escape_diffusion", "effective radial diffusion coefficient", "1",
                 "D of the least-squares fit MSD(n) = c + 2 D n over n = 1..dispersion_periods, "
                 "MSD(n) the mean over tracers of (r_n - r_0)^2 (radius^2 per flow period)"),
        Variable("escape_diffusion_r2", "fit quality of escape_diffusion", "1",
                 "coefficient of determination R^2 of the linear fit of MSD(n)"),
        Variable("escape_msd_exponent", "mean squared displacement exponent", "1",
                 "least-squares slope of log MSD(n) against log n over dispersion_periods/5 <= n <= "
                 "dispersion_periods "
                 "(1: diffusive spreading, 2: ballistic drift)"),
        Variable("escape_msd", "mean squared change of the bulk radius", "1",
                 "MSD(n) = mean over tracers of (r_n - r_0)^2 after n = 1..dispersion_periods "
                 "periods (NaN beyond periods)", dims=("lag",)),
        Variable("escape_first_passage", "median first-passage time out of the band", "1",
                 "median over tracers of the first period n with |r_n - rbar| > band (flow "
                 "periods); tracers that never leave count as later than all; NaN if half or "
                 "more never leave"),
        Variable("escape_never_left", "fraction of tracers that never leave the band", "1",
                 "share of tracers with |r_n - rbar| <= band for all n = 0..periods"),
        Variable("escape_first_passage_tracer", "first-passage time out of the band per tracer",
                 "1", "first period n with |r_n - rbar| > band (flow periods), NaN if never",
                 dims=("tracer",)),
    ),
    extra_dims=lambda knobs: {"tracer": knobs["tracers"], "lag": knobs["dispersion_periods"]},
    extra_coords=lambda knobs: {
        "tracer": (np.arange(knobs["tracers"]), {"long_name": "tracer index", "units": "1"}),
        "lag": (np.arange(1, knobs["dispersion_periods"] + 1),
                {"long_name": "periods since the seed", "units": "1"})},
    # tracer-periods on the lanes, plus the per-point final step (finish_rows: histogram
    # quantiles, medians, dispersion fit, ~3.5 us = 60 units; 38-69 units measured by
    # `python benchmarks/bench_escape_finish.py --cost`, 2 x 4 .. 2 x 50 tracers x periods;
    # it was 5000 units while that step ran in numpy)
    cost=lambda knobs, method: (float(knobs["tracers"] * knobs["periods"])
                                * method_cost_factor(method) + 60.0),
    cost_unit="tracer-periods",
    seconds_per_unit=6e-8,
    compute_chunk=_compute_chunk,
    compiles=_compiles,
    needs_bulk_shell=lambda knobs: True,
    # seeds below the free surface (dynamics/seeds.py q_max_fill); tracers lost to the corner
    # set of fill < 1/2 are excluded (NaN in escape_slope; docs/fill_fraction.md section 9)
    any_fill=True,
    version="3",
))
