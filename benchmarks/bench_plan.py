"""The cost model behind ``tumblerstudy plan`` against the measured kernel time, per output x method.

    python benchmarks/bench_plan.py [OUTPUT ...]

For every registered output and every method it accepts (one or two settings of each),
runs the output's kernel on one grid point once (after a warm-up call that compiles or
loads the cache) and prints the thread CPU time beside the plan's estimate
:func:`tumblerstudy.study.plan.seconds_per_point` (the output's ``cost * seconds_per_unit``,
times the engine's method factor where the cost ignores the method) and their ratio
(target: within 2x, i.e. 0.5 .. 2).  Thread CPU time, not wall time: on shared cores the
wall time varies by several times from run to run.  Knobs are small (a run of all of it
takes about a minute); the estimate is linear in the work, so the ratio carries over.
"""

from __future__ import annotations

import math
import os
import sys
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # time the compiled kernels, not scenes/escape_numpy
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from tumblerstudy.scenes import load_builtin_outputs  # noqa: E402
from tumblerstudy.scenes.base import get_output  # noqa: E402
from tumblerstudy.study.plan import seconds_per_point  # noqa: E402

PI = math.pi
EXACT = {"kind": "exact"}
EXACT32 = {"kind": "exact32"}
RK4_2 = {"kind": "rk4", "dt": 0.01, "interface": "locate"}
RK4_3 = {"kind": "rk4", "dt": 1e-3, "interface": "locate"}
DP_4 = {"kind": "dopri5", "rtol": 1e-4, "atol": 1e-6, "max_steps": 1_000_000, "interface": "locate"}
DP_8 = {"kind": "dopri5", "rtol": 1e-8, "atol": 1e-10, "max_steps": 1_000_000,
        "interface": "locate"}

ESCAPE = dict(eps_z=0.15, eps_x=0.165, theta_z=PI, theta_x=PI, rbar=0.9)
SYM = dict(eps_z=0.15, eps_x=0.15, theta_z=PI, theta_x=PI, rbar=0.6)

# (output, params, [(method, knobs), ...]): knobs sized for ~0.05-2 s per call
CASES = [
    (name, ESCAPE, [(EXACT, {"tracers": 256, "periods": 2000}),
                    (EXACT32, {"tracers": 256, "periods": 2000}),
                    (RK4_2, {"tracers": 4, "periods": 20}),
                    (RK4_3, {"tracers": 2, "periods": 5}),
                    (DP_4, {"tracers": 4, "periods": 40}),
                    (DP_8, {"tracers": 4, "periods": 40})])
    for name in ("escape_rate", "poincare")
] + [
    # the default knobs (20 tracers x 500 periods): the per-point terms (escape's window and
    # dispersion statistics) weigh as much as the lanes here
    (name, ESCAPE, [(EXACT, {}), (EXACT32, {})]) for name in ("escape_rate", "poincare")
] + [
    ("fixed_points", SYM, [(m, {"n_seeds": 12, "n_seeds_other": 16, "kmax": 2})
                           for m in (EXACT, EXACT32, RK4_2, DP_8)]),
    ("bowl_depth", SYM, [(m, {}) for m in (EXACT, RK4_3)]),
    ("period_one_curves", SYM, [(m, {"resolution": 101, "vertices": 40}) for m in (EXACT, RK4_3)]),
    ("lyapunov", SYM, [(EXACT, {"tracers": 16, "periods": 500})]),
    ("islands", SYM, [(EXACT, {"rays": 4, "seeds": 8, "periods": 100,
                               "birkhoff_periods": 200})]),
    ("mixing", SYM, [(EXACT, {"tracers": 4000, "bins": 50, "periods": 40})]),
    ("connections", dict(SYM, rbar=0.62), [(EXACT, {"arc_length": 0.5, "periods": 100}),
                                           (EXACT, {})]),
]


def label(meth):
    return meth["kind"] + "".join(f" {k}={meth[k]:g}" for k in ("dt", "rtol") if k in meth)


#: grid points per measured chunk (rbar spread by +-1 %): the per-chunk terms (a kernel
#: call, its setup) are the engine's task overhead, modelled apart from seconds_per_point
NPTS = 4


def measure(name, params, meth, knobs, npts=NPTS):
    """Thread CPU seconds per grid point of one chunk of ``npts`` points, and the plan's."""
    out = get_output(name)
    k = out.validate_knobs(knobs)
    cols = {p: np.full(npts, float(v)) for p, v in params.items()}
    cols["rbar"] = cols["rbar"] * np.linspace(0.99, 1.01, npts)
    out.run_chunk(cols, k, meth)                 # compile / load the cache
    t = time.thread_time()
    out.run_chunk(cols, k, meth)
    t = time.thread_time() - t
    return t / npts, seconds_per_point(out, k, meth)


def main(only=()):
    load_builtin_outputs()
    print(f"{'output':18s} {'method':18s} {'CPU s/pt':>10s} {'plan s/pt':>10s} {'plan/CPU':>9s}")
    worst = 1.0
    for name, params, runs in CASES:
        if only and name not in only:
            continue
        for meth, knobs in runs:
            t, est = measure(name, params, meth, knobs)
            r = est / t
            worst = max(worst, r, 1 / r)
            print(f"{name:18s} {label(meth):18s} {t:10.3e} {est:10.3e} {r:9.2f}", flush=True)
    print(f"worst factor {worst:.2f} (target <= 2)")
    print(f"CPU time of the thread (time.thread_time); load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main(tuple(sys.argv[1:]))
