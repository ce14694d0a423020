"""``escape_rate``: how fast tracers leave the shell they start on (paper §4.3, Fig. escape_rates).

Seeds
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
    :func:`tumblerstudy.bulk_radius` with ``axis="z"``).  In the symmetric case this
    action is conserved by the whole map (paper §3), so every slope is zero to
    round-off.

Statistics (streamed, no trajectory stored)
    Per tracer, the least-squares slope of ``r_n - r_0`` against ``n = 0..periods``
    is accumulated on the fly inside one numba kernel with Welford's bivariate
    update (no cancellation for long runs), together with the slope's regression
    standard error and ``max_n |r_n - r_0|``.  Memory is ``O(tracers)`` whatever
    ``periods`` is.

Variables
    ``escape_rate``: median over tracers of ``|slope|`` (per period);
    ``escape_rate_max``: the largest ``|slope|``;
    ``escape_fraction``: share of tracers with ``max_n |r_n - r_0| > tolerance``;
    ``escape_rate_stderr``: error estimate of ``escape_rate``: the distribution-free
    standard error of a median (half the spread of the order statistics at ranks
    ``n/2 -+ sqrt(n)/2``) combined in quadrature with the median per-tracer
    regression standard error;
    ``escape_slope``: the signed slope of each tracer (``tracer`` dimension).

Methods
    ``[method] kind = "exact"`` runs :func:`escape_kernel` (the exact map inlined).
    Any other kind of the integrator registry (``exact32``, ``rk4``, ``dopri5``)
    runs its twin built on :func:`tumblerstudy.model.integrators.generic_period_map`
    with the method's settings; a point whose settings are unfit (e.g. rk4's ``dt``
    too large for the layer) or whose integration fails is stored as failed.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..model.exact import period_map, streamline_state
from .base import Knob, Output, Variable, all_methods, register_output

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))
SEEDINGS = ("transect", "uniform")

#: Number of kernel invocations in this process (tests use it to prove what ran).
KERNEL_CALLS = 0


@numba.njit(**_JIT)
def _q_max(rbar, emax):
    return (rbar - emax) * (rbar + emax) / ((1.0 - emax) * (1.0 + emax))


@numba.njit(**_JIT)
def seed_points(rbar, emax, n, mode, out):
    """Fill ``out[:n]`` with seeds (``mode`` 0: transect z = -x, 1: uniform on the cap)."""
    qlim = _q_max(rbar, emax) * (1.0 - 1e-6)
    for k in range(n):
        t = (k + 0.5) / n
        if mode == 0:
            x = math.sqrt(0.5 * qlim) * (2.0 * t - 1.0)
            z = -x
            q = 2.0 * x * x
        else:
            cmin = math.sqrt(max(0.0, 1.0 - qlim / (rbar * rbar)))
            c = 1.0 - t * (1.0 - cmin)
            sphi = math.sqrt(max(0.0, (1.0 - c) * (1.0 + c)))
            psi = k * _GOLDEN
            x = rbar * sphi * math.cos(psi)
            z = rbar * sphi * math.sin(psi)
            q = x * x + z * z
        out[k, 0] = x
        out[k, 1] = -math.sqrt(max(0.0, (rbar - math.sqrt(q)) * (rbar + math.sqrt(q))))
        out[k, 2] = z


@numba.njit(**_JIT)
def bulk_action(x, y, z, ez):
    """Radius in the bulk of the coming z rotation: ``|X|`` in the bulk, else from ``D``."""
    A, D, L2, s, T, lay = streamline_state(x, y, z, ez)
    if lay:
        return math.sqrt(max(0.0, 1.0 - (1.0 - ez * ez) * D))
    return math.sqrt(x * x + y * y + z * z)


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


@numba.njit(**_JIT)
def escape_kernel(P, n_tracers, n_periods, mode, slope, stderr, maxdev):
    """For each row ``(eps_z, eps_x, theta_z, theta_x, rbar)`` of ``P``: per-tracer statistics.

    Writes ``slope[j, i]``, ``stderr[j, i]`` and ``maxdev[j, i]`` of tracer ``i`` at
    grid point ``j``.  Serial (one dask worker thread); allocates only the seeds.
    """
    seeds = np.empty((n_tracers, 3))
    for j in range(P.shape[0]):
        ez = P[j, 0]
        ex = P[j, 1]
        tz = P[j, 2]
        tx = P[j, 3]
        rb = P[j, 4]
        seed_points(rb, max(ez, ex), n_tracers, mode, seeds)
        for i in range(n_tracers):
            x = seeds[i, 0]
            y = seeds[i, 1]
            z = seeds[i, 2]
            r0 = math.sqrt(x * x + y * y + z * z)
            # Welford bivariate accumulators over (n, d = r_n - r_0), starting at n = 0, d = 0.
            k = 1.0
            mn = 0.0
            md = 0.0
            cnd = 0.0
            m2n = 0.0
            m2d = 0.0
            dmax = 0.0
            for n in range(1, n_periods + 1):
                x, y, z = period_map(x, y, z, ez, ex, tz, tx)
                d = bulk_action(x, y, z, ez) - r0
                k, mn, md, cnd, m2n, m2d, dmax = _welford(k, mn, md, cnd, m2n, m2d, dmax, n, d)
            slope[j, i], stderr[j, i] = _finish(k, cnd, m2n, m2d)
            maxdev[j, i] = dmax


_GENERIC = None


def _generic_kernel():
    """Twin of :func:`escape_kernel` for the integrator registry's methods (compiled on first use).

    Kept apart so that the exact kernel's cache does not depend on the integrators.
    A tracer whose integration fails (step limit, underflow) gets NaN statistics.
    """
    global _GENERIC
    if _GENERIC is not None:
        return _GENERIC
    from ..model.integrators import OK, generic_period_map

    @numba.njit(**_JIT)
    def escape_kernel_method(P, n_tracers, n_periods, mode, mparams, slope, stderr, maxdev):
        seeds = np.empty((n_tracers, 3))
        for j in range(P.shape[0]):
            ez = P[j, 0]
            ex = P[j, 1]
            tz = P[j, 2]
            tx = P[j, 3]
            seed_points(P[j, 4], max(ez, ex), n_tracers, mode, seeds)
            for i in range(n_tracers):
                x = seeds[i, 0]
                y = seeds[i, 1]
                z = seeds[i, 2]
                r0 = math.sqrt(x * x + y * y + z * z)
                k = 1.0
                mn = 0.0
                md = 0.0
                cnd = 0.0
                m2n = 0.0
                m2d = 0.0
                dmax = 0.0
                ok = True
                for n in range(1, n_periods + 1):
                    x, y, z, st = generic_period_map(x, y, z, ez, ex, tz, tx, mparams)
                    if st != OK:
                        ok = False
                        break
                    d = bulk_action(x, y, z, ez) - r0
                    k, mn, md, cnd, m2n, m2d, dmax = _welford(k, mn, md, cnd, m2n, m2d, dmax, n, d)
                if ok:
                    slope[j, i], stderr[j, i] = _finish(k, cnd, m2n, m2d)
                    maxdev[j, i] = dmax
                else:
                    slope[j, i] = np.nan
                    stderr[j, i] = np.nan
                    maxdev[j, i] = np.nan

    _GENERIC = escape_kernel_method
    return _GENERIC


def median_stderr(a):
    """Distribution-free standard error of the median of each row of ``a`` (shape ``(m, n)``)."""
    a = np.sort(np.asarray(a, dtype=float), axis=-1)
    n = a.shape[-1]
    lo = int(max(0, math.floor(n / 2 - math.sqrt(n) / 2)))
    hi = int(min(n - 1, math.ceil(n / 2 + math.sqrt(n) / 2) - 1))
    return 0.5 * (a[..., hi] - a[..., lo])


def _check_points(P):
    emax = np.maximum(P[:, 0], P[:, 1])
    bad = np.flatnonzero(~(P[:, 4] > emax) | ~(P[:, 4] <= 1.0))
    if bad.size:
        j = bad[0]
        raise ValueError(f"escape_rate needs max(eps_z, eps_x) < rbar <= 1 (no bulk part of the shell "
                         f"otherwise); got rbar={P[j, 4]:g} with eps_z={P[j, 0]:g}, eps_x={P[j, 1]:g}")
    if not np.isfinite(P).all():
        raise ValueError("escape_rate: parameters must be finite")


def tracer_statistics(P, tracers, periods, seeding="transect", method=None):
    """Run the kernel on rows of ``P`` (``(m, 5)``); returns ``(slope, stderr, maxdev)``, each ``(m, tracers)``.

    ``method``: ``None``/``{"kind": "exact"}`` for the exact map, else a ``[method]``
    dict (kind and settings) of the integrator registry.
    """
    global KERNEL_CALLS
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
    _check_points(P)
    m = P.shape[0]
    slope = np.empty((m, tracers))
    se = np.empty((m, tracers))
    dev = np.empty((m, tracers))
    mode = SEEDINGS.index(seeding)
    kind = (method or {}).get("kind", "exact")
    KERNEL_CALLS += 1
    if kind == "exact":
        escape_kernel(P, int(tracers), int(periods), mode, slope, se, dev)
    else:
        from ..model.integrators import get_method

        meth = get_method(kind, **{k: v for k, v in method.items() if k != "kind"})
        for row in P:
            meth.check(row[0], row[1], row[2], row[3])       # e.g. rk4 dt too large for eps
        _generic_kernel()(P, int(tracers), int(periods), mode, meth.params, slope, se, dev)
        bad = np.flatnonzero(np.isnan(slope).any(axis=1))
        if bad.size:
            raise RuntimeError(f"{kind}: integration failed for {np.isnan(slope[bad[0]]).sum()} "
                               f"tracer(s) (step limit or step-size underflow)")
    return slope, se, dev


def _compute_chunk(params, knobs, method):
    P = np.column_stack([np.asarray(params[p], dtype=float)
                         for p in ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")])
    slope, se, dev = tracer_statistics(P, knobs["tracers"], knobs["periods"], knobs["seeding"], method)
    a = np.abs(slope)
    spread = median_stderr(a)
    fit = np.median(se, axis=1)
    return {
        "escape_rate": np.median(a, axis=1),
        "escape_rate_max": a.max(axis=1),
        "escape_fraction": (dev > knobs["tolerance"]).mean(axis=1),
        "escape_rate_stderr": np.sqrt(spread ** 2 + fit ** 2),
        "escape_slope": slope,
    }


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
    ),
    kernel="exact_map",
    methods=all_methods(),
    method_keys=("dt", "interface", "rtol", "atol", "max_steps"),
    variables=(
        Variable("escape_rate", "median escape rate of the bulk radius", "1",
                 "median over tracers of |d r / d n|, the least-squares slope of the bulk-radius "
                 "action against the period count n (radius per flow period)"),
        Variable("escape_rate_max", "largest escape rate of the bulk radius", "1",
                 "max over tracers of |d r / d n| (radius per flow period)"),
        Variable("escape_fraction", "fraction of tracers that left the shell", "1",
                 "share of tracers whose bulk radius moved by more than the tolerance knob "
                 "at some period"),
        Variable("escape_rate_stderr", "standard error of escape_rate", "1",
                 "distribution-free standard error of the median over tracers combined in "
                 "quadrature with the median per-tracer regression standard error"),
        Variable("escape_slope", "signed escape rate of each tracer", "1",
                 "least-squares slope of the bulk radius against the period count, per tracer",
                 dims=("tracer",)),
    ),
    extra_dims=lambda knobs: {"tracer": knobs["tracers"]},
    extra_coords=lambda knobs: {"tracer": (np.arange(knobs["tracers"]),
                                           {"long_name": "tracer index", "units": "1"})},
    cost=lambda knobs, method: float(knobs["tracers"] * knobs["periods"]),
    cost_unit="tracer-periods",
    seconds_per_unit=2.5e-7,
    compute_chunk=_compute_chunk,
    version="1",
))
