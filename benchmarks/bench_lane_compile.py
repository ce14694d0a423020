"""Cold compile of the stepper's lane loops alone, and which of them each output compiles.

    python benchmarks/bench_lane_compile.py [poincare mixing escape_rate]

First part: in a fresh Python with an empty ``NUMBA_CACHE_DIR``, compiles each closed-form lane
loop of :mod:`tumblerstudy.model.stepper` (float64) by its signature and prints the CPU time
of each compile.  Second part: for each output named, runs one tiny ``run_chunk`` in a fresh
Python with an empty cache and prints the lane-loop specialisations it compiled (signature
tails), i.e. what a kernel of that output pays for.  CPU time; load average printed.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # time the compiled kernels, not scenes/escape_numpy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _clock import load  # noqa: E402

LANES = r'''
import time
from numba import types as T
from tumblerstudy.model import stepper as s
a = T.Array(T.float64, 1, "C"); p = T.Array(T.float64, 2, "C"); i8 = T.Array(T.int8, 1, "C")
def t(f, sig, name):
    c = time.process_time(); f.compile(sig)
    print(f"  {name:44s} {time.process_time() - c:5.2f} s CPU", flush=True)
t(s._half_full, (p, T.int64), "_half_full (first compile, LLVM start-up)")
t(s._closed_forward, (a, a, a, a, p, T.int64, T.none), "_closed_forward (step_rb, half full)")
t(s._closed_plain, (a, a, a, p, T.int64, T.boolean, T.none), "_closed_plain (step, half full)")
t(s._fill_lanes, (a, a, a, a, i8, p, T.int64, T.boolean, T.BooleanLiteral(False)),
  "_fill_lanes (step: forward, False)")
t(s._fill_lanes, (a, a, a, a, i8, p, T.int64, T.BooleanLiteral(True), T.BooleanLiteral(True)),
  "_fill_lanes (step_rb: True, True)")
'''

USED = r'''
import sys
import numpy as np
from tumblerstudy.scenes import load_builtin_outputs
from tumblerstudy.scenes.base import get_output
load_builtin_outputs()
name = sys.argv[1]
small = {"escape_rate": {"tracers": 2, "periods": 5}, "poincare": {"tracers": 2, "periods": 5},
         "mixing": {"tracers": 100, "bins": 10, "periods": 5, "radial": 1}}[name]
P = {k: np.array([v]) for k, v in dict(eps_z=0.15, eps_x=0.15, theta_z=np.pi, theta_x=np.pi,
                                         rbar=0.6).items()}
out = get_output(name)
out.run_chunk(P, out.validate_knobs(small), {"kind": "exact"})
from tumblerstudy.model import stepper
for f in ("_closed_forward", "_closed_plain", "_fill_lanes"):
    print(f"  {name:12s} {f:16s}", [str(sig[-2:]) for sig in getattr(stepper, f).signatures])
'''


def _fresh(code, *args):
    with tempfile.TemporaryDirectory() as d:
        r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                           env=dict(os.environ, NUMBA_CACHE_DIR=d))
    print(r.stdout.rstrip() or r.stderr.strip().splitlines()[-1], flush=True)


def main(which):
    print("lane loops, cold compile (float64):")
    _fresh(LANES)
    print("lane loops compiled by each output's kernel (signature tails):")
    for name in which or ("escape_rate", "poincare", "mixing"):
        _fresh(USED, name)
    print(load())


if __name__ == "__main__":
    main(sys.argv[1:])
