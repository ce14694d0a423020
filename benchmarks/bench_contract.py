"""The kernel contract's cost: the driver against the loops it replaced, side by side, CPU time.

    python benchmarks/bench_contract.py [--base REV] [--rounds 3] [--scale 1.0]

Runs the same measurements in fresh interpreters on two trees -- ``REV`` (default: the
merge-base with ``main``, i.e. the code before the contract), checked out in a temporary
``git worktree``, and this working tree -- alternating between them ``--rounds`` times and
keeping each case's least CPU time (``time.process_time``: the machine may be shared; the
1-minute load average is printed beside every round).  Both trees are driven through the
entry points they share (``ts.iterate``, ``escape.chunk_statistics``,
``poincare.poincare_points``), so the old kernels run as they were.  Printed per case: ns per
tracer-period on each tree and their ratio (this tree / base; < 1 is faster), and each tree's
tracer outputs relative to its own ``ts.iterate`` (the issue's targets are stated that way).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # time the compiled kernels, not scenes/escape_numpy
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _clock import against_base  # noqa: E402

CHILD = r"""
import json, math, os, sys, time
import numpy as np
import tumblerstudy as ts
from tumblerstudy.scenes import escape, poincare
from tumblerstudy.scenes import lyapunov as lyap
from tumblerstudy.dynamics import mixing as mx

scale = float(sys.argv[1])
only = sys.argv[2].split(",") if len(sys.argv) > 2 and sys.argv[2] else None
rng = np.random.default_rng(1)
n = int(20000 * scale)
v = rng.normal(size=(n, 3)); v /= np.linalg.norm(v, axis=1)[:, None]
pts = v * rng.uniform(0, 1, (n, 1)) ** (1 / 3); pts[:, 1] = -np.abs(pts[:, 1])
prot = (0.15, 0.165, math.pi, 0.7 * math.pi)
rows = 8
P = np.array([[0.15, 0.15 + 0.005 * j, math.pi, 0.7 * math.pi + 0.1 * j, 0.9] for j in range(rows)])
nt = max(1, int(250 * scale))

def knobs(periods, every):
    return dict(tracers=nt, periods=periods, every=every, first=0, seeding="transect", points=[])

cases = {
    "iterate exact": (lambda: ts.iterate(pts, prot, 100), n * 100),
    "iterate exact32": (lambda: ts.iterate(pts, prot, 100, method="exact32"), n * 100),
    "escape_rate exact": (lambda: escape.chunk_statistics(P, nt, 1000, "transect", 10, 0.01, 50,
                                                          1e-6, None), rows * nt * 1000),
    "escape_rate exact32": (lambda: escape.chunk_statistics(P, nt, 1000, "transect", 10, 0.01, 50,
                                                            1e-6, {"kind": "exact32"}),
                            rows * nt * 1000),
    "poincare every 10": (lambda: poincare.poincare_points(P, knobs(1000, 10)), rows * nt * 1000),
    "poincare every 1": (lambda: poincare.poincare_points(P, knobs(400, 1)), rows * nt * 400),
    "escape_rate rk4": (lambda: escape.chunk_statistics(P[:2], 10, 10, "transect", 2, 0.01, 5,
                                                        1e-6, {"kind": "rk4", "dt": 0.01}),
                        2 * 10 * 10),
    # shared entry points of both trees: segregation_curve, shell_exponents (exact)
    "mixing exact": (lambda: mx.segregation_curve(0.15, 0.15, math.pi, 0.7 * math.pi, 0.8,
                                                  tracers=n, bins=200, periods=50),
                     n * 51),
    "lyapunov exact": (lambda: lyap.shell_exponents(P, nt, 400), rows * nt * 400),
}
if only:
    cases = {k: v for k, v in cases.items() if k == "iterate exact" or any(o in k for o in only)}
# compile (or load) everything first: the timings are of the warm kernels
ts.iterate(pts[:3], prot, 2); ts.iterate(pts[:3], prot, 2, method="exact32")
escape.chunk_statistics(P[:1], 2, 3, "transect", 2, 0.01, 2, 1e-6, None)
escape.chunk_statistics(P[:1], 2, 3, "transect", 2, 0.01, 2, 1e-6, {"kind": "exact32"})
escape.chunk_statistics(P[:1], 2, 3, "transect", 2, 0.01, 2, 1e-6, {"kind": "rk4", "dt": 0.01})
poincare.poincare_points(P[:1], dict(knobs(3, 1), tracers=2))
mx.segregation_curve(0.15, 0.15, math.pi, 0.7 * math.pi, 0.8, tracers=64, bins=16, periods=5)
lyap.shell_exponents(P[:1], 2, 8)
out = {}
for name, (f, tp) in cases.items():
    best = math.inf
    for _ in range(2):
        t = time.process_time()
        f()
        best = min(best, time.process_time() - t)
    out[name] = best / tp * 1e9
out["_load"] = os.getloadavg()[0]
print(json.dumps(out))
"""


def _run(tree: Path, scale: float, only: str = "") -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", CHILD, str(scale), only], cwd=tree, env=env,
                       capture_output=True, text=True)
    if p.returncode:
        raise SystemExit(f"measurement failed in {tree}:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", default=None, help="revision to compare with (default: merge-base "
                                                  "of HEAD and main)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scale", type=float, default=1.0, help="problem size factor")
    ap.add_argument("--only", default="", help="comma-separated substrings of the cases to run "
                                               "(iterate exact always runs), e.g. mixing,lyapunov")
    a = ap.parse_args()
    git = ["git", "-C", str(HERE)]
    base = a.base or subprocess.run(git + ["merge-base", "HEAD", "main"], capture_output=True,
                                    text=True, check=True).stdout.strip()
    best = against_base(HERE, base, a.rounds, lambda tree, key: _run(tree, a.scale, a.only))
    b, t = best["base"], best["this"]
    print(f"\nns per tracer-period, least CPU time of {a.rounds} rounds (base = {base[:10]})")
    print(f"{'case':22s} {'base':>9s} {'this':>9s} {'this/base':>10s}")
    for k in b:
        print(f"{k:22s} {b[k]:9.1f} {t[k]:9.1f} {t[k] / b[k]:10.3f}")
    print("\nrelative to the tree's own iterate exact:")
    for key, d in (("base", b), ("this", t)):
        it = d["iterate exact"]
        print(f"  {key}: " + ", ".join(f"{k} {d[k] / it:.2f}x" for k in d if k != "iterate exact"))
    print(f"load average now: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()
