"""Cost per surface of the ``islands`` output against the plain map on the same work.

    python benchmarks/bench_islands.py [--rays 32] [--seeds 48] [--repeats 3]

One surface of the symmetric protocol (theta = pi, eps = 0.15, rbar = 0.62, two elliptic
points) with the output's defaults: ``2 x rays x seeds`` seeds, those in the bulk run for
``2 P`` periods, ``P = max(1000, 70 turns about the elliptic point) = 1830`` here.
Beside it, in the same process on one thread, ``ts.iterate`` of the same number of
tracer-periods (the baseline); prints seconds per surface, ns per tracer-period of both
and their ratio (the accumulators of mean distance and Birkhoff averages, the Jacobian
for the rotation number and the set-up over the bare map).  Last line: the whole-surface
version (``surface_islands``, used by the output since version 2: every seed tracked, the
cap islands measured twice with refined rays) against ``shell_islands``, same process.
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
from tumblerstudy.dynamics.islands import shell_islands  # noqa: E402
from tumblerstudy.dynamics.surface_islands import surface_islands  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rays", type=int, default=32)
    ap.add_argument("--seeds", type=int, default=48)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    p = ts.Protocol(0.15, 0.15, math.pi, math.pi)
    shell_islands(0.15, math.pi, math.pi, 0.62, rays=3, seeds=4, birkhoff_periods=10)  # compile
    r = shell_islands(0.15, math.pi, math.pi, 0.62, rays=a.rays, seeds=a.seeds)
    n_seeds = int(sum(b.sum() for b in r.diagnostics["in_bulk"]))
    periods = 2 * max(r.diagnostics["birkhoff_periods"])
    pts = np.tile([[0.3, -0.4, -0.3]], (n_seeds, 1))
    pts *= 0.62 / np.linalg.norm(pts[0])
    ts.iterate(pts[:4], p, 4)
    surface_islands(0.15, math.pi, math.pi, 0.62, rays=3, seeds=4, birkhoff_periods=10)
    t_isl, t_map, t_surf = [], [], []
    for _ in range(a.repeats):
        t0 = cpu()
        shell_islands(0.15, math.pi, math.pi, 0.62, rays=a.rays, seeds=a.seeds)
        t_isl.append(cpu() - t0)
        t0 = cpu()
        ts.iterate(pts, p, periods)
        t_map.append(cpu() - t0)
        t0 = cpu()
        surface_islands(0.15, math.pi, math.pi, 0.62, rays=a.rays, seeds=a.seeds)
        t_surf.append(cpu() - t0)
    ti, tm = float(np.median(t_isl)), float(np.median(t_map))
    work = n_seeds * periods
    print(f"one surface: {n_seeds} seeds in the bulk x {periods} periods = {work:.3g} "
          f"tracer-periods, one thread")
    print(f"islands     : {ti:.3f} s per surface ({1e9 * ti / work:.1f} ns per tracer-period)")
    print(f"ts.iterate  : {tm:.3f} s for the same tracer-periods ({1e9 * tm / work:.1f} ns)")
    print(f"ratio islands / iterate = {ti / tm:.2f}")
    ts_ = float(np.median(t_surf))
    print(f"surface_islands (bulk followed into the layer + 2 cap islands, the output's path): "
          f"{ts_:.3f} s; ratio surface_islands / shell_islands = {ts_ / ti:.2f}")


if __name__ == "__main__":
    print(f"times are CPU seconds (process_time + children); {load()}")
    main()
    print(load())
