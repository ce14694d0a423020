"""Cost per tracer-period of ``tumblerstudy.lyapunov`` against the plain map ``ts.iterate``.

    python benchmarks/bench_lyapunov.py [--tracers 4096] [--periods 200] [--repeats 3]

Both run in this process on one thread, side by side, on the same seeds (the bulk
shell rbar = 0.62 of the symmetric protocol theta = pi, eps = 0.15).  The tangent
kernel advances three lanes per period (reference and the two central-difference
companions) and renormalises the tangent, so the expected ratio is a little above 3.
Prints the medians of the repeats and the ratio lyapunov / iterate.
"""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # ts.iterate: time the compiled kernel (api_numpy)

import numpy as np  # noqa: E402
from _clock import cpu, load  # noqa: E402

import tumblerstudy as ts  # noqa: E402
from tumblerstudy.dynamics.lyapunov import lyapunov  # noqa: E402
from tumblerstudy.dynamics.seeds import seed_points  # noqa: E402


def _median_time(fn, repeats):
    ts_ = []
    for _ in range(repeats):
        t0 = cpu()
        fn()
        ts_.append(cpu() - t0)
    return float(np.median(ts_))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracers", type=int, default=4096)
    ap.add_argument("--periods", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    p = ts.Protocol(0.15, 0.15, math.pi, math.pi)
    pts = np.empty((a.tracers, 3))
    seed_points(0.62, 0.15, a.tracers, 1, pts)
    lyapunov(pts[:8], p, 8)           # compile / load the cache outside the timing
    ts.iterate(pts[:8], p, 8)
    work = a.tracers * a.periods
    t_map = _median_time(lambda: ts.iterate(pts, p, a.periods), a.repeats)
    t_lya = _median_time(lambda: lyapunov(pts, p, a.periods), a.repeats)
    print(f"tracer-periods: {work:.3g} ({a.tracers} tracers x {a.periods} periods), one thread")
    print(f"ts.iterate    : {1e9 * t_map / work:8.1f} ns per tracer-period")
    print(f"ts.lyapunov   : {1e9 * t_lya / work:8.1f} ns per tracer-period")
    print(f"ratio lyapunov / iterate = {t_lya / t_map:.2f}  (3 map lanes + tangent update)")


if __name__ == "__main__":
    print(f"times are CPU seconds (process_time + children); {load()}")
    main()
    print(load())
