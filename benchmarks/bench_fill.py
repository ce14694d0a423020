"""The fill fraction's cost, CPU time side by side: the map at f != 1/2 against f = 1/2 (this
tree, one process), and the half-full map against the tree before the parameter existed.

    python benchmarks/bench_fill.py [--base REV] [--rounds 3] [--scale 1.0]

``REV`` (default ``main``) is checked out in a temporary ``git worktree``; the two trees run
the same half-full measurement in fresh interpreters, alternating ``--rounds`` times, and each
case keeps its least CPU time (``time.process_time``; the 1-minute load average is printed
beside every round).  The fill cases run in this tree's interpreter, in the same process as
its half-full case.  Printed: ns per tracer-period and the ratios (f != 1/2 over f = 1/2,
issue 25's target 1.3x; this tree's half-full over the base's, target <= 1).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _clock import against_base  # noqa: E402

CHILD = r"""
import json, math, os, sys, time
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")   # ts.iterate: the compiled kernel
import numpy as np
import tumblerstudy as ts

scale, with_fill = float(sys.argv[1]), sys.argv[2] == "1"
rng = np.random.default_rng(1)
n = int(20000 * scale)
v = rng.normal(size=(n, 3)); v /= np.linalg.norm(v, axis=1)[:, None]
pts = v * rng.uniform(0, 1, (n, 1)) ** (1 / 3); pts[:, 1] = -np.abs(pts[:, 1])
prot = (0.15, 0.165, math.pi, 0.7 * math.pi)
N = 100
cases = {"exact f=0.5": lambda: ts.iterate(pts, prot, N),
         "exact32 f=0.5": lambda: ts.iterate(pts, prot, N, method="exact32")}
if with_fill:
    from tumblerstudy.model.geometry import surface_height
    from tumblerstudy.model.integrators import get_method
    for f in (0.35, 0.65):
        ys = surface_height(f)
        q = pts.copy(); q[:, 1] = np.minimum(q[:, 1], ys)       # inside the filled ball
        R = ts.Protocol(*prot, fill=f).record
        for meth in ("exact", "exact32"):
            m = get_method(meth)
            cases[f"{meth} f={f}"] = (lambda m=m, q=q, R=R: m.iterate_record(q, R, N))
ts.iterate(pts[:3], prot, 2); ts.iterate(pts[:3], prot, 2, method="exact32")
if with_fill:
    for k, f in cases.items():
        if "f=0.5" not in k:
            f()
out = {}
for name, f in cases.items():
    best = math.inf
    for _ in range(3):
        t = time.process_time(); f(); best = min(best, time.process_time() - t)
    out[name] = best / (n * N) * 1e9
out["_load"] = os.getloadavg()[0]
print(json.dumps(out))
"""


def _run(tree: Path, scale: float, with_fill: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", CHILD, str(scale), "1" if with_fill else "0"],
                       cwd=tree, env=env, capture_output=True, text=True)
    if p.returncode:
        raise SystemExit(f"measurement failed in {tree}:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", default="main", help="revision before the parameter (default main)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scale", type=float, default=1.0, help="problem size factor")
    a = ap.parse_args()
    git = ["git", "-C", str(HERE)]
    base = subprocess.run(git + ["rev-parse", a.base], capture_output=True, text=True,
                          check=True).stdout.strip()
    best = against_base(HERE, base, a.rounds, lambda tree, key: _run(tree, a.scale, key == "this"))
    b, t = best["base"], best["this"]
    print(f"\nns per tracer-period (ts.iterate, 100 periods), least CPU time of {a.rounds} rounds "
          f"(base = {base[:10]})")
    for k, v in t.items():
        meth = k.split()[0]
        rel = f"{v / t[meth + ' f=0.5']:.3f}x this tree's f=0.5"
        vs = f", {v / b[k]:.3f}x base" if k in b else ""
        print(f"  {k:16s} {v:8.1f}   {rel}{vs}")
    print(f"load average now: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()
