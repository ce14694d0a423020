"""CPU time of the transport kernel against ts.iterate per tracer-period (side by side).

``python benchmarks/bench_transport.py [--periods 400] [--spacing 0.01] [--partition x=z]``:
the same tracers (both sheets of rbar = 0.62, theta = pi, eps = 0.15),
``transport(..., partition, layer=True)`` and ``ts.iterate(pts, P, periods)``, best of 3, CPU
time (time.process_time), load average.  For ``barrier`` and ``tangle`` (whose curves are
grown by the manifold code first) the streaming alone is timed: ``periods + 1`` periods minus
one period, once with the exact lookup grids of ``dynamics/transport_lookup.py`` (the default)
and once with ``lookup_grid=False`` (every lane through the exact test: the code before the
grids), side by side in the same run.
"""

import argparse
import math
import os
import time

os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # ts.iterate: time the compiled kernel (api_numpy)

import numpy as np

import tumblerstudy as ts
from tumblerstudy.dynamics.island_grid import sheet_grid
from tumblerstudy.dynamics.transport import transport


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=400)
    ap.add_argument("--spacing", type=float, default=0.01)
    ap.add_argument("--partition", default="x=z")
    a = ap.parse_args(argv)
    P = ts.Protocol(0.15, 0.15, math.pi, math.pi)
    pts = np.concatenate([sheet_grid(0.62, 0.15, s, a.spacing)[0] for s in (0, 1)])
    part = a.partition
    transport(0.15, math.pi, math.pi, 0.62, part, periods=2, spacing=a.spacing, layer=True)
    ts.iterate(pts[:10], P, 2)
    curves = part in ("barrier", "tangle")

    def run(n, grid=True):
        return transport(0.15, math.pi, math.pi, 0.62, part, periods=n, spacing=a.spacing,
                         layer=True, lookup_grid=grid)
    best = {}
    for _ in range(3):
        fns = [("transport", lambda: run(a.periods + curves)),
               ("iterate", lambda: ts.iterate(pts, P, a.periods))]
        if curves:
            fns += [("setup", lambda: run(1)), ("no grid", lambda: run(a.periods + 1, False)),
                    ("setup ng", lambda: run(1, False))]
        for name, fn in fns:
            t = time.process_time()
            fn()
            best[name] = min(best.get(name, 1e9), time.process_time() - t)
    if curves:
        best["transport"] -= best.pop("setup")
        best["no grid"] -= best.pop("setup ng")
    n = pts.shape[0] * a.periods
    for k, v in best.items():
        print(f"{k:9s} {v:.3f} s CPU, {v / n * 1e9:.1f} ns per tracer-period")
    load = os.getloadavg()[0]
    for k in ("transport", "no grid")[: 1 + curves]:
        print(f"ratio {k} / iterate = {best[k] / best['iterate']:.2f} ({part}, "
              f"{pts.shape[0]} tracers x {a.periods} periods; load {load:.1f})")


if __name__ == "__main__":
    main()
