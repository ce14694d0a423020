"""Accuracy of the exact map itself: float64 kernels against a 50-digit mpmath
evaluation of the paper's Appendix A closed forms (``tests/naive_mp.py``).

Run ``python benchmarks/exact_ulps.py [--dps 50] [--seed 0]``.  For every point
category (random and every seam) and every case (single z-rotation at several
``eps, theta`` including ``theta = eps*pi``, ``(1+eps)*pi``, ``50*pi``, a single
x-rotation, and the full period map), the table gives the error of each output
coordinate in

* ``ulp``: ``|computed - reference| / spacing(max(|reference|, 2^-10))``: ULPs of each
  coordinate, with the reference floored at ``2^-10`` so that coordinates that are
  (nearly) zero -- ``y`` on the free surface, ``x`` at a stagnation point -- count
  against ``1e-3`` instead of against a denormal spacing,
* ``abs/u``: the absolute error in units of ``u = 2^-52`` (the ULP of 1, i.e. of the
  domain's scale),

as median and max over points x coordinates.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from naive_mp import mp_advance, mp_period_map, seam_points  # noqa: E402

from tumblerstudy.model import exact  # noqa: E402
from _clock import cpu, load  # noqa: E402

U = 2.0 ** -52


def _ulps(c, r):
    c = np.asarray(c, float)
    r = np.asarray(r, float)  # the reference rounded to float64 (0.5 ulp)
    err = np.abs(c - r)
    sp = np.spacing(np.maximum(np.abs(r), 2.0 ** -10))
    return err / sp, err / U


def cases():
    pi = math.pi
    return [
        ("z eps=0.15 th=pi", "z", 0.15, pi),
        ("z eps=0.15 th=eps*pi", "z", 0.15, 0.15 * pi),
        ("z eps=0.15 th=(1+eps)pi", "z", 0.15, 1.15 * pi),
        ("z eps=0.01 th=pi/2", "z", 0.01, pi / 2),
        ("z eps=0.5 th=50pi", "z", 0.5, 50 * pi),
        ("x eps=0.15 th=pi", "x", 0.15, pi),
        ("Phi (0.15,0.15,pi,pi)", "phi", (0.15, 0.15, pi, pi), None),
        ("Phi (0.1,0.2,1.3pi,0.7pi)", "phi", (0.1, 0.2, 1.3 * pi, 0.7 * pi), None),
    ]


def run(dps=50, seed=0, n_random=400, n_seam=80):
    rng = np.random.default_rng(seed)
    pts = seam_points(0.15, rng, n_random=n_random, n_seam=n_seam)
    rows = []
    allu = []
    alla = []
    for cname, kind, eps, th in cases():
        for cat, P in pts.items():
            comp = []
            ref = []
            for x, y, z in P:
                if kind == "z":
                    c = exact.advance(x, y, z, eps, th)
                    r = mp_advance(x, y, z, eps, th, dps=dps)
                elif kind == "x":
                    c = exact.advance(z, y, x, eps, th)
                    r = mp_advance(z, y, x, eps, th, dps=dps)
                else:
                    c = exact.period_map(x, y, z, *eps)
                    r = mp_period_map(x, y, z, *eps, dps=dps)
                comp.append(c)
                ref.append([float(v) for v in r])
            ul, ab = _ulps(comp, ref)
            rows.append((cname, cat, P.shape[0], np.median(ul), ul.max(), np.median(ab), ab.max()))
            allu.append(ul.ravel())
            alla.append(ab.ravel())
    allu = np.concatenate(allu)
    alla = np.concatenate(alla)
    return rows, allu, alla, sum(p.shape[0] for p in pts.values())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dps", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    t0 = cpu()
    rows, allu, alla, npts = run(a.dps, a.seed)
    print(f"exact (float64) vs mpmath ({a.dps} digits, Appendix A closed forms): "
          f"{npts} points per case, {len(cases())} cases")
    print(f"{'case':28s} {'points':14s} {'n':>4s} {'ulp med':>8s} {'ulp max':>10s} "
          f"{'abs/u med':>9s} {'abs/u max':>10s}")
    for cname, cat, n, um, ux, am, ax in rows:
        print(f"{cname:28s} {cat:14s} {n:4d} {um:8.2g} {ux:10.3g} {am:9.2g} {ax:10.3g}")
    cats = sorted({r[1] for r in rows}, key=[r[1] for r in rows].index)
    print("by point category (all cases):")
    for cat in cats:
        sel = [r for r in rows if r[1] == cat]
        print(f"  {cat:14s} ulp max {max(r[4] for r in sel):10.3g}   abs/u max {max(r[6] for r in sel):10.3g}")
    print(f"ALL ({allu.size} coordinates): ulp median {np.median(allu):.3g}, max {allu.max():.3g}; "
          f"abs/u median {np.median(alla):.3g}, max {alla.max():.3g}  [{cpu() - t0:.1f} s CPU]")


if __name__ == "__main__":
    print(load())
    main()
