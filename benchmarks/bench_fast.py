"""exact_fast / exact32_fast against exact / exact32, side by side in one process, CPU time.

    python benchmarks/bench_fast.py [--scale 1.0] [--rounds 3]

Cases per method: ``ts.iterate`` (the plain lanes, no bulk radius) and the escape_rate
statistics (the forward lanes with the bulk radius, on the driver), each the least CPU time
(``time.process_time``) of ``--rounds`` alternating rounds after one warm-up call that
compiles (or loads) the kernels.  Printed: ns per tracer-period and the ratio to ``exact``
(per tracer-period; > 1 is faster), the load average beside every round.
"""

from __future__ import annotations

import argparse
import math
import sys
import os
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # time the compiled kernels, not scenes/escape_numpy
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _clock import cpu, load  # noqa: E402

import tumblerstudy as ts  # noqa: E402
from tumblerstudy.scenes import escape  # noqa: E402

METHODS = ("exact", "exact_fast", "exact32", "exact32_fast")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args(argv)
    rng = np.random.default_rng(1)
    n = int(20000 * a.scale)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    pts = v * rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    pts[:, 1] = -np.abs(pts[:, 1])
    prot = (0.15, 0.165, math.pi, 0.7 * math.pi)
    rows = 8
    P = np.array([[0.15, 0.15 + 0.005 * j, math.pi, 0.7 * math.pi + 0.1 * j, 0.9]
                  for j in range(rows)])
    nt = max(1, int(250 * a.scale))
    cases = {}
    for m in METHODS:
        cases[f"iterate {m}"] = (lambda m=m: ts.iterate(pts, prot, 100, method=m), n * 100)
        cases[f"escape_rate {m}"] = (
            lambda m=m: escape.chunk_statistics(P, nt, 1000, "transect", 10, 0.01, 50, 1e-6,
                                                {"kind": m}), rows * nt * 1000)
    t0 = cpu()
    for f, _ in cases.values():
        f()                                   # compile or load from the cache
    print(f"warm-up (compile/load) {cpu() - t0:.2f} s CPU; {load()}")
    best = {k: math.inf for k in cases}
    for r in range(a.rounds):
        for k, (f, _) in cases.items():
            t = cpu()
            f()
            best[k] = min(best[k], cpu() - t)
        print(f"round {r + 1}: {load()}")
    print(f"{'case':28s} {'ns/tracer-period':>17s} {'speed-up vs exact':>18s}")
    for k, (f, work) in cases.items():
        kind = k.split()[0]
        ref = best[f"{kind} exact"]
        print(f"{k:28s} {1e9 * best[k] / work:17.2f} {ref / best[k]:18.2f}x")


if __name__ == "__main__":
    main()
