"""Cold numba compile of each output's kernels: the first call with an empty cache.

    python benchmarks/bench_cold_compile.py [OUTPUT[:METHOD] ...]

For each output (default: the tracer and search outputs, exact map; ``escape_rate:rk4``
etc. picks a method), starts a fresh Python with ``NUMBA_CACHE_DIR`` set to a new empty
folder, imports the package, runs one ``run_chunk`` of a single tiny grid point and
prints the process CPU time of the import and of that first call (compiles included).
CPU time, not wall time: on shared cores the wall time of a compile varies by 2x.
About 5-10 s per output.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # time the compiled kernels, not scenes/escape_numpy

CHILD = r'''
import sys, time
t0 = time.process_time()
import numpy as np
from tumblerstudy.scenes import load_builtin_outputs
from tumblerstudy.scenes.base import get_output
load_builtin_outputs()
t1 = time.process_time()
name, kind = sys.argv[1], sys.argv[2]
meth = {"exact": {"kind": "exact"}, "exact32": {"kind": "exact32"},
        "rk4": {"kind": "rk4", "dt": 0.01}, "dopri5": {"kind": "dopri5", "rtol": 1e-6}}[kind]
small = {"escape_rate": {"tracers": 2, "periods": 5}, "poincare": {"tracers": 2, "periods": 5},
         "lyapunov": {"tracers": 2, "periods": 8},
         "mixing": {"tracers": 100, "bins": 10, "periods": 5, "radial": 1},
         "islands": {"rays": 3, "seeds": 5, "periods": 5, "birkhoff_periods": 10},
         "fixed_points": {"n_seeds": 4, "n_seeds_other": 4, "kmax": 1}}[name]
eps_x = 0.165 if name in ("escape_rate", "poincare") else 0.15
P = dict(eps_z=0.15, eps_x=eps_x, theta_z=np.pi, theta_x=np.pi, rbar=0.6)
out = get_output(name)
out.run_chunk({p: np.array([v]) for p, v in P.items()}, out.validate_knobs(small), meth)
t2 = time.process_time()
print(f"{name:14s} {kind:8s} import {t1 - t0:5.1f} s   first call {t2 - t1:5.1f} s CPU")
'''

DEFAULT = ("escape_rate", "escape_rate:exact32", "escape_rate:rk4", "poincare", "lyapunov",
           "mixing", "islands", "fixed_points")


def main(which):
    for item in which or DEFAULT:
        name, _, kind = item.partition(":")
        with tempfile.TemporaryDirectory() as d:
            env = dict(os.environ, NUMBA_CACHE_DIR=d)
            r = subprocess.run([sys.executable, "-c", CHILD, name, kind or "exact"], env=env,
                               capture_output=True, text=True)
            print(r.stdout.strip() or r.stderr.strip().splitlines()[-1], flush=True)
    print(f"CPU time of each child (process_time); load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main(sys.argv[1:])
