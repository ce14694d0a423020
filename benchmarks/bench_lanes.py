"""Per tracer-period cost of every tracer output's kernel against ``tumblerstudy.iterate``.

    python benchmarks/bench_lanes.py [--tracers 2048] [--periods 300] [--rows 4] [--repeats 3]

Everything runs in this process on one thread, on the same tracers (the transect seeds of
``escape_rate`` on the shell rbar = 0.9 of ``rows`` grid points eps_x = 0.15 * (1.01 ..
1.2), eps_z = 0.15, theta = pi), and the ratios are printed side by side:

* ``iterate``: :func:`tumblerstudy.iterate` of each row's seeds (the baseline, 1.00x);
* ``escape_rate``: :func:`tumblerstudy.scenes.escape.escape_run`, all estimators
  (slope, windows, dispersion, first passage) updated every period (target <= 1.3x);
* ``poincare``: :func:`tumblerstudy.scenes.poincare.poincare_run` storing every
  10th period with its bulk radius (target <= 1.3x);
* ``plain escape``: the version-1 scheme -- one tracer at a time through the scalar
  ``period_map`` plus a second ``streamline_state`` per period for the bulk radius
  (written here, for the comparison);
* ``scalar period_map``: ``period_map`` in a loop over tracers (no lanes);
* ``exact32 iterate`` / ``exact32 escape_rate``: the float32 lanes (method exact32), and
  their speed-up over the float64 lanes (target >= 1.5x).
"""

from __future__ import annotations

import argparse
import math
import os
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # time the compiled kernels, not scenes/escape_numpy

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numba  # noqa: E402
import numpy as np  # noqa: E402
from _clock import cpu, load  # noqa: E402

import tumblerstudy as ts  # noqa: E402
from tumblerstudy.dynamics.actions import bulk_action  # noqa: E402
from tumblerstudy.dynamics.seeds import seed_points  # noqa: E402
from tumblerstudy.model.exact import period_map  # noqa: E402
from tumblerstudy.model.integrators import get_method  # noqa: E402
from tumblerstudy.scenes import escape, poincare  # noqa: E402

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@numba.njit(**_JIT)
def plain_escape(P, seeds, n_periods, slope):
    """Version 1's escape scheme: tracer by tracer, scalar map, bulk radius recomputed."""
    nt = seeds.shape[0] // P.shape[0]
    for t in range(seeds.shape[0]):
        j = t // nt
        ez, ex, tz, tx = P[j, 0], P[j, 1], P[j, 2], P[j, 3]
        x, y, z = seeds[t, 0], seeds[t, 1], seeds[t, 2]
        r0 = math.sqrt(x * x + y * y + z * z)
        k, mn, md, cnd, m2n, m2d, dmax = 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        for n in range(1, n_periods + 1):
            x, y, z = period_map(x, y, z, ez, ex, tz, tx)
            d = bulk_action(x, y, z, ez) - r0
            k, mn, md, cnd, m2n, m2d, dmax = escape._welford(k, mn, md, cnd, m2n, m2d, dmax, n, d)
        slope[t] = cnd / m2n


@numba.njit(**_JIT)
def scalar_iterate(P, seeds, n_periods, out):
    nt = seeds.shape[0] // P.shape[0]
    for t in range(seeds.shape[0]):
        j = t // nt
        x, y, z = seeds[t, 0], seeds[t, 1], seeds[t, 2]
        for _ in range(n_periods):
            x, y, z = period_map(x, y, z, P[j, 0], P[j, 1], P[j, 2], P[j, 3])
        out[t, 0], out[t, 1], out[t, 2] = x, y, z


def _best(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = cpu()
        fn()
        times.append(cpu() - t0)
    return min(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracers", type=int, default=2048, help="tracers per grid row")
    ap.add_argument("--periods", type=int, default=300)
    ap.add_argument("--rows", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    nt, N = args.tracers, args.periods
    ratios = np.linspace(1.01, 1.2, args.rows)
    P = np.array([[0.15, 0.15 * q, math.pi, math.pi, 0.9] for q in ratios])
    seeds = np.empty((args.rows * nt, 3))
    for j in range(args.rows):
        seed_points(0.9, P[j, 1], nt, 0, seeds[j * nt:(j + 1) * nt])
    protos = [ts.Protocol(*P[j, :4]) for j in range(args.rows)]
    rowseeds = [seeds[j * nt:(j + 1) * nt] for j in range(args.rows)]
    e32 = get_method("exact32")
    kn_e = dict(tracers=nt, periods=N, seeding="transect", tolerance=1e-6, estimator="window",
                window=10, band=0.01, dispersion_periods=50)
    kn_p = dict(tracers=nt, periods=N, every=10, first=0, seeding="transect", points=[])
    out = np.empty_like(seeds)
    slope = np.empty(seeds.shape[0])

    def run_iterate():
        for s, p in zip(rowseeds, protos):
            ts.iterate(s, p, N)

    def run_iterate32():
        for s, p in zip(rowseeds, protos):
            e32.iterate(s, p.eps_z, p.eps_x, p.theta_z, p.theta_x, N)

    cases = [
        ("iterate (baseline)", run_iterate),
        ("escape_rate lanes", lambda: escape._raw_statistics(P, nt, N, "transect", 10, 0.01, 50,
                                                               None)),
        ("poincare lanes", lambda: poincare.poincare_points(P, kn_p)),
        ("plain escape (v1)", lambda: plain_escape(P, seeds, N, slope)),
        ("scalar period_map", lambda: scalar_iterate(P, seeds, N, out)),
        ("exact32 iterate", run_iterate32),
        ("exact32 escape_rate", lambda: escape._raw_statistics(P, nt, N, "transect", 10, 0.01, 50,
                                                                 {"kind": "exact32"})),
    ]
    # compile / load the caches outside the timing
    small = dict(kn_p, tracers=2, periods=2)
    ts.iterate(rowseeds[0][:2], protos[0], 1)
    e32.iterate(rowseeds[0][:2], *P[0, :4], 1)
    escape._raw_statistics(P[:1], 2, 3, "transect", 2, 0.01, 2, None)
    escape._raw_statistics(P[:1], 2, 3, "transect", 2, 0.01, 2, {"kind": "exact32"})
    poincare.poincare_points(P[:1], small)
    plain_escape(P[:1], seeds[:2], 2, slope[:2])
    scalar_iterate(P[:1], seeds[:2], 2, out[:2])
    work = seeds.shape[0] * N
    print(f"{args.rows} rows x {nt} tracers x {N} periods, best of {args.repeats}, one thread "
          "(escape_rate: window 10, dispersion_periods 50; poincare: every 10)")
    base = None
    res = {}
    for name, fn in cases:
        t = _best(fn, args.repeats)
        res[name] = t
        base = base or t
        print(f"  {name:20s} {1e9 * t / work:8.1f} ns/tracer-period   {t / base:5.2f}x iterate")
    print(f"  exact32 speed-up over exact lanes: iterate {base / res['exact32 iterate']:.2f}x, "
          f"escape_rate {res['escape_rate lanes'] / res['exact32 escape_rate']:.2f}x  (target >= 1.5)")
    print(f"  escape_rate / iterate: {res['escape_rate lanes'] / base:.2f}  poincare / iterate: "
          f"{res['poincare lanes'] / base:.2f}  (targets <= 1.3)")


if __name__ == "__main__":
    print(f"times are CPU seconds (process_time + children); {load()}")
    main()
    print(load())
