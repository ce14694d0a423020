"""The exact map from the shipped object code (``tumblerstudy/native.py``) beside the Numba kernel
and the numpy lanes: CPU per tracer-period, and what loading the object costs.

    python benchmarks/bench_native.py [--lanes 480 4096] [--periods 1000] [--repeat 5]

In this process, one thread, the same lanes for every path (points of the ball, the
quickstart's protocol eps_z = 0.15, eps_x = 0.165, theta = pi): ``ts.iterate`` compiled
(``tumblerstudy.model.api``, warm: the baseline, 1.00x), each object this processor can run
(forced by name), and ``closed_form_numpy``'s numpy lanes (fewer periods: they are ~10x
slower).  Least of ``--repeat``.  Then, in fresh processes: ``import numpy, tumblerstudy``
against the same plus loading the object (the CPU the first small study pays for it).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _clock import load  # noqa: E402

from tumblerstudy import closed_form_numpy as cfn  # noqa: E402
from tumblerstudy import native  # noqa: E402
from tumblerstudy.model import api  # noqa: E402

PROT = (0.15, 0.165, np.pi, np.pi)


def _points(n):
    rng = np.random.default_rng(3)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    p *= rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    p[:, 1] = -np.abs(p[:, 1])
    return api.as_points(p)[0]


def _best(f, repeat):
    out = []
    for _ in range(repeat):
        t = resource.getrusage(resource.RUSAGE_SELF)
        f()
        u = resource.getrusage(resource.RUSAGE_SELF)
        out.append((u.ru_utime - t.ru_utime) + (u.ru_stime - t.ru_stime))
    return min(out)


def _fresh(target):
    os.environ[native.ENV_SWITCH] = target
    native._state = dict(native.FRESH)
    return native.available()


def _child(code):
    a = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", code], check=True)
    b = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (b.ru_utime - a.ru_utime) + (b.ru_stime - a.ru_stime)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", type=int, nargs="+", default=[480, 4096])
    ap.add_argument("--periods", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    print(load())
    targets = [t for t in ("x86-64-v3", "x86-64") if _fresh(t)]
    for n in a.lanes:
        pts = _points(n)
        e = [np.full(n, v) for v in PROT]
        per = a.periods
        api.iterate(pts[:4], PROT, 2)                               # compile/load first
        base = _best(lambda: api.iterate(pts, PROT, per), a.repeat) / (n * per)
        print(f"{n} lanes x {per} periods: Numba kernel {base * 1e6:.4f} us per tracer-period "
              "(1.00x)")
        for t in targets:
            _fresh(t)
            c = _best(lambda: cfn.iterate(pts, *e, per), a.repeat) / (n * per)
            print(f"  object {t:10s} {c * 1e6:.4f} us ({c / base:.2f}x)")
        _fresh("0")
        p2 = max(per // 10, 1)
        c = _best(lambda: cfn.iterate(pts, *e, p2), a.repeat) / (n * p2)
        print(f"  numpy lanes       {c * 1e6:.4f} us ({c / base:.2f}x; {p2} periods)")
    os.environ.pop(native.ENV_SWITCH, None)
    plain = "import numpy, tumblerstudy"
    loaded = plain + "; from tumblerstudy import native; assert native.available()"
    t0 = min(_child(plain) for _ in range(a.repeat))
    t1 = min(_child(loaded) for _ in range(a.repeat))
    print(f"loading the object in a fresh process: {t1 - t0:.3f} s CPU ({t1:.3f} - {t0:.3f}); "
          f"{load()}")


if __name__ == "__main__":
    main()
