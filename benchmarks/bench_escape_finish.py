"""escape_rate's per-point final step: the numpy reference against the numba finish_rows.

    python benchmarks/bench_escape_finish.py [--points 4000] [--repeats 3]

For two settings, 2 tracers x 4 periods (the per-point statistics dominate) and the default
20 x 500, on ``points`` grid points (eps_x / eps_z in 1.01 .. 1.2, rbar in 0.85 .. 0.95):

* ``finish``: the step alone on the same lane outputs -- :func:`finish_numpy` (row by row,
  numpy, as ``_compute_chunk`` did before) against :func:`finish_rows` (numba, one call per
  slice of rows), microseconds per point and their ratio;
* ``chunk``: the whole ``compute_chunk`` (lanes + finish), old path (``_compute_chunk_numpy``)
  against the new (``_compute_chunk``);
* ``2 threads``: two chunks on a 2-thread ``ThreadPoolExecutor`` (the engine's in-process
  executor) against one chunk alone: ``2 * t(one) / t(two)``, 2.0 when the chunk never holds
  the GIL and two cores are free (the cores of this machine are shared: read it against the
  old path's number printed beside it).

Best of ``repeats`` wall times, printed side by side.

``--cost``: the per-point constant of ``escape_rate``'s cost model instead -- thread CPU time
per point of one large chunk (so the per-chunk work, the engine's task overhead, is spread
thin) minus the lanes' term ``tracers * periods * method factor``, in cost units
(``seconds_per_unit``), for small and default knobs.  At small work the constant is what is
left; at 20 x 500 it drowns in the lanes' own 5-10 % model error.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _clock import cpu, load  # noqa: E402

from tumblerstudy.scenes import escape  # noqa: E402
from tumblerstudy.scenes.escape_estimators import NSTAT, finish_numpy  # noqa: E402
from tumblerstudy.scenes.escape_finish import finish_rows  # noqa: E402

PNAMES = ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")


def grid(m, seed=0):
    rng = np.random.default_rng(seed)
    return {"eps_z": np.full(m, 0.15), "eps_x": 0.15 * rng.uniform(1.01, 1.2, m),
            "theta_z": np.full(m, math.pi), "theta_x": np.full(m, math.pi),
            "rbar": rng.uniform(0.85, 0.95, m)}


def best(fn, repeats, clock=cpu):
    t = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        t.append(clock() - t0)
    return min(t)


def finish_only(params, kn, repeats):
    """Seconds for the numpy and the numba finish on the same lane outputs (all points)."""
    P = np.column_stack([params[p] for p in PNAMES])
    nt, N = kn["tracers"], kn["periods"]
    w, lags = min(10, N), 50
    r = escape._raw_statistics(P, nt, N, "transect", w, 0.01, lags, None)
    m = P.shape[0]
    flat = [r[k].ravel() for k in ("slope", "stderr", "maxdev", "fpt")]
    msum = r["msd"] * nt
    stats, mo, fo = np.empty((NSTAT, m)), np.empty((m, lags)), np.empty(m * nt)

    def new():
        for a in range(0, m, escape.SLICE_ROWS):
            b = min(a + escape.SLICE_ROWS, m)
            finish_rows(a, nt, *flat, r["hist"][a:b], msum[a:b], float(w), 1e-6, 10.0, stats,
                        mo, fo, False)

    def old():
        finish_numpy(r["slope"], r["stderr"], r["maxdev"], r["fpt"], r["hist"], r["msd"], w,
                     1e-6, lags)

    return best(old, repeats), best(new, repeats)


def two_threads(fn, p1, p2, kn, repeats):
    """``2 t(one chunk) / t(two chunks on two threads)``: a speed-up, so in wall time (the
    one figure here that CPU time cannot give; it is only meaningful on an idle machine,
    hence the load printed beside it)."""
    one = best(lambda: fn(p1, kn, None), repeats, time.perf_counter)
    with ThreadPoolExecutor(2) as ex:
        def both():
            list(ex.map(lambda p: fn(p, kn, None), (p1, p2)))
        two = best(both, repeats, time.perf_counter)
    return one, two, 2 * one / two


def cost_constant(points, repeats):
    from tumblerstudy.scenes.base import method_cost_factor

    out = escape.ESCAPE_RATE
    print(f"per-point constant of the escape_rate cost (units of {out.seconds_per_unit:g} s; "
          f"the model has {out.cost({'tracers': 0, 'periods': 0}, None):g})")
    for meth in ({"kind": "exact"}, {"kind": "exact32"}):
        for nt, N in ((2, 4), (2, 50), (4, 2), (20, 500)):
            kn = out.validate_knobs({"tracers": nt, "periods": N})
            m = points if nt * N <= 100 else max(4, points // 20)
            p = grid(m, 3)
            out.run_chunk(grid(2), kn, meth)
            per = []
            for _ in range(repeats):
                t = time.thread_time()
                out.run_chunk(p, kn, meth)
                per.append((time.thread_time() - t) / m)
            t = min(per)
            lanes = nt * N * method_cost_factor(meth) * out.seconds_per_unit
            print(f"  {meth['kind']:8s} {nt:3d} x {N:4d} ({m:5d} points): CPU {1e6 * t:8.2f} us/pt, "
                  f"lanes' model {1e6 * lanes:8.2f}, rest {(t - lanes) / out.seconds_per_unit:7.0f}"
                  " units")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=4000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cost", action="store_true", help="measure the cost model's constant")
    args = ap.parse_args(argv)
    if args.cost:
        print(f"thread CPU time, {load()}")
        return cost_constant(args.points, args.repeats)
    small = grid(2)
    for kn in ({"tracers": 2, "periods": 4}, {"tracers": 20, "periods": 500}):
        escape._compute_chunk(small, kn, None)           # compile / load the caches
        escape._compute_chunk_numpy(small, kn, None)
    for kn in ({"tracers": 2, "periods": 4}, {"tracers": 20, "periods": 500}):
        m = args.points if kn["periods"] < 100 else max(2, args.points // 20)
        p1, p2 = grid(m, 1), grid(m, 2)
        print(f"tracers={kn['tracers']} periods={kn['periods']}, {m} points per chunk, best of "
              f"{args.repeats} (us per point: numpy (old) | numba (new) | old/new)")
        fo, fn = finish_only(p1, kn, args.repeats)
        print(f"  finish     {1e6 * fo / m:9.2f} | {1e6 * fn / m:9.2f} | {fo / fn:7.1f}x")
        co = best(lambda: escape._compute_chunk_numpy(p1, kn, None), args.repeats)
        cn = best(lambda: escape._compute_chunk(p1, kn, None), args.repeats)
        print(f"  chunk      {1e6 * co / m:9.2f} | {1e6 * cn / m:9.2f} | {co / cn:7.1f}x")
        so = two_threads(escape._compute_chunk_numpy, p1, p2, kn, args.repeats)[2]
        sn = two_threads(escape._compute_chunk, p1, p2, kn, args.repeats)[2]
        print(f"  2 threads  speed-up {so:5.2f} (old) | {sn:5.2f} (new)   (ideal 2.00; wall "
              f"time, {load()})")
    print(f"CPU time (process_time), {load()}")


if __name__ == "__main__":
    main()
