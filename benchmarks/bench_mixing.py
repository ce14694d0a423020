"""Tracer-periods per second of the ``mixing`` kernel against the plain fast map.

    python benchmarks/bench_mixing.py [--tracers 20000] [--periods 100] [--repeats 5]

Both run in this process on one thread, side by side, on the same tracers and
protocol (eps = 0.15, theta_z = theta_x = pi/2, rbar = 0.6): the baseline is
``tumblerstudy.iterate`` (``exact.iterate_kernel``: the blocked lanes, nothing else);
the mixing kernel advances the same lanes one period at a time and bins every tracer
after every period (surface and volume domains).  Prints the medians of alternating
repeats and the median ratio of the mixing time to the iterate time (1.0 = binning is free).

Memory of a sweep: per grid point the kernel holds the tracers (3 float64 + 1 int64
each), the bins (2 int64 each) and the curve (3 x (periods + 1)); the archive holds
the scalars per point (and ``segregation`` only at the last period unless ``curve =
true``).  The estimate is printed for 10^5 grid points, together with the measured
peak of Python allocations (tracemalloc) of one point's computation.
"""

from __future__ import annotations

import argparse
import math
import os
import tracemalloc

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # ts.iterate: time the compiled kernel (api_numpy)

import numpy as np  # noqa: E402
from _clock import cpu, load  # noqa: E402

import tumblerstudy as ts  # noqa: E402
from tumblerstudy.dynamics import mixing as mx  # noqa: E402
from tumblerstudy.scenes.mixing import point  # noqa: E402


def _time(fn, repeats):
    ts_ = []
    for _ in range(repeats):
        t0 = cpu()
        fn()
        ts_.append(cpu() - t0)
    return float(np.median(ts_))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracers", type=int, default=20000)
    ap.add_argument("--periods", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args(argv)
    N, P = args.tracers, args.periods
    eps, th, rbar = 0.15, math.pi / 2, 0.6
    pts = mx.seed_surface(N, rbar, eps, np.random.default_rng(0))
    proto = ts.Protocol(eps, eps, th, th)

    def base():
        ts.iterate(pts, proto, P)

    def surf():
        mx.segregation_curve(eps, eps, th, th, rbar, points=pts, periods=P, bins=200)

    vol_pts = mx.seed_volume(N, mx.make_layout(200, radial=5), np.random.default_rng(0))

    def vol():
        mx.segregation_curve(eps, eps, th, th, None, points=vol_pts, periods=P, bins=200,
                             domain="volume", radial=5)

    def vol_base():
        ts.iterate(vol_pts, proto, P)

    for f in (base, surf, vol, vol_base):       # compile / warm caches
        f()
    # alternate baseline and mixing in every repeat, so that load changes of the shared
    # machine hit both alike; report medians and the median of the per-repeat ratios
    rows = {"surface": ([], [], []), "volume": ([], [], [])}
    for _ in range(args.repeats):
        for name, b, m in (("surface", base, surf), ("volume", vol_base, vol)):
            tb = _time(b, 1)
            tm = _time(m, 1)
            rows[name][0].append(tb)
            rows[name][1].append(tm)
            rows[name][2].append(tm / tb)
    tp = N * P
    print(f"tracers {N}, periods {P}, {args.repeats} alternating repeats (one thread, same process)")
    for name, (tb, tm, ratio) in rows.items():
        tb, tm, r = np.median(tb), np.median(tm), np.median(ratio)
        print(f"  {name:8s} ts.iterate {tp / tb:10.4g} tracer-periods/s ({1e9 * tb / tp:5.1f} ns)   "
              f"mixing {tp / tm:10.4g} tracer-periods/s ({1e9 * tm / tp:5.1f} ns)   "
              f"time ratio mixing/iterate {r:.2f} (range {min(ratio):.2f}-{max(ratio):.2f})")

    knobs = dict(tracers=N, bins=200, periods=P, layout="rings", split="x", domain="surface",
                 radial=5, fit_start=0, fit_end=0, curve=False, seed=0)
    point(dict(eps_z=eps, eps_x=eps, theta_z=th, theta_x=th, rbar=rbar), knobs)
    tracemalloc.start()
    point(dict(eps_z=eps, eps_x=eps, theta_z=th, theta_x=th, rbar=rbar), knobs)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    per_point_kernel = N * (3 * 8 + 8) + 2 * 8 * 200 * 5 + 3 * 8 * (P + 1)
    archive_scalars = 11 * 8 + 8
    print(f"memory per grid point in the kernel: ~{per_point_kernel / 1e6:.2f} MB "
          f"(tracers {N} x 32 B + bins + curve); measured peak of one point "
          f"(tracemalloc, incl. seeding temporaries): {peak / 1e6:.2f} MB")
    print(f"10^5-point sweep: points run one at a time per worker, so kernel memory is "
          f"~{per_point_kernel / 1e6:.2f} MB x workers; archive ~{1e5 * archive_scalars / 1e6:.0f} MB "
          f"of scalars (+ {1e5 * 8 * (P + 1) / 1e6:.0f} MB if curve = true)")


if __name__ == "__main__":
    print(f"times are CPU seconds (process_time + children); {load()}")
    main()
    print(load())
