"""Engine cost per grid point against the grid size (issue 22), CPU time, load printed.

    python benchmarks/bench_engine_per_point.py [--points 24 24000 100000] [--tracers 20] [--periods 100]

For each size, an escape_rate study of ``points`` grid points (tracers x periods each) runs
as ``tumblerstudy run`` in a fresh process (CPU time of the child, ``RUSAGE_CHILDREN``:
interpreter start, imports, planning, the kernel, the archive), beside the kernel alone:
``escape.chunk_statistics`` on the same parameter rows, called directly in this process
(warm).  Printed: both CPU times and the engine per point beyond the kernel
``(run - kernel - run_of_an_empty_process) / points``.  Target (issue 22): flat in the grid
size, <= 0.15 ms per point at 1e5 points.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # time the compiled kernels, not scenes/escape_numpy
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _clock import cpu, load  # noqa: E402

STUDY = '''[study]
name = "scale"
[grid]
eps_z = 0.15
eps_x = {{start = 0.15, stop = 0.165, num = {n}}}
theta_z = "pi"
theta_x = "pi"
rbar = [0.6, 0.7, 0.8, 0.9]
[outputs]
escape_rate = {{tracers = {t}, periods = {p}}}
'''


def _child_cpu(args):
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, nargs="+", default=[24, 24000, 100000])
    ap.add_argument("--tracers", type=int, default=20)
    ap.add_argument("--periods", type=int, default=100)
    a = ap.parse_args(argv)
    from tumblerstudy.scenes import escape

    exe = [sys.executable, "-m", "tumblerstudy"]
    base = _child_cpu([sys.executable, "-c", "import tumblerstudy"])
    print(f"empty process (import tumblerstudy): {base:.3f} s CPU; {load()}")
    print(f"{'points':>8s} {'run s':>8s} {'kernel s':>9s} {'engine ms/pt':>13s}  load")
    with tempfile.TemporaryDirectory() as d:
        for n in a.points:
            n4 = max(1, n // 4)
            toml = Path(d, f"s{n}.toml")
            toml.write_text(STUDY.format(n=n4, t=a.tracers, p=a.periods))
            out = Path(d, f"s{n}.nc")
            _child_cpu(exe + ["run", str(toml), "-o", str(out), "--quiet"])   # warm the cache
            os.remove(out)
            run = _child_cpu(exe + ["run", str(toml), "-o", str(out), "--quiet"])
            ex = np.linspace(0.15, 0.165, n4) if n4 > 1 else np.array([0.15])
            P = np.array([[0.15, e, math.pi, math.pi, rb] for e in ex for rb in (0.6, 0.7, 0.8, 0.9)])
            escape.chunk_statistics(P[:4], a.tracers, a.periods, "transect", 10, 0.01, 50, 1e-6, None)
            t = cpu()
            for i in range(0, len(P), 4096):
                escape.chunk_statistics(P[i:i + 4096], a.tracers, a.periods, "transect", 10, 0.01,
                                        50, 1e-6, None)
            kern = cpu() - t
            eng = 1e3 * (run - kern - base) / len(P)
            print(f"{len(P):8d} {run:8.2f} {kern:9.2f} {eng:13.3f}  {load()}")


if __name__ == "__main__":
    main()
