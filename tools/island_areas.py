"""Island areas as intervals, and the Lyapunov grid at a fine spacing.

``python tools/island_areas.py [--rbar R ...] [--fine 0.006]``: per surface (theta_z =
theta_x = pi, eps = 0.15, the `islands` output's default knobs) the bulk (bowl) and cap
areas by the divergence and Birkhoff ray criteria, the default Lyapunov grid (0.01: inner,
outer), the interval, and the Lyapunov grid at ``--fine`` spacing, all as fractions of
the hemisphere 2 pi rbar^2 (the unit of docs/chaos.md's tables) and CPU seconds.
"""

import argparse
import math
import time

import numpy as np

from tumblerstudy.dynamics.island_grid import intervals_of, sheet_regions
from tumblerstudy.dynamics.surface_islands import surface_islands


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rbar", type=float, nargs="+", default=[0.565, 0.58, 0.62])
    ap.add_argument("--fine", type=float, default=0.006)
    ap.add_argument("--eps", type=float, default=0.15)
    a = ap.parse_args(argv)
    th = math.pi
    for rb in a.rbar:
        t0 = time.process_time()
        res = surface_islands(a.eps, th, th, rb)
        iv = intervals_of(res)
        f = res.area / (2 * math.pi * rb * rb)
        ell, reg = np.asarray(res.elliptic), np.asarray(res.region)
        for g, name in ((0, "bowl"), (1, "cap ")):
            gr = iv.grid[g]
            if gr is None:
                print(f"rbar {rb:g} {name}: no elliptic point")
                continue
            fine = sheet_regions(a.eps, th, th, rb, g, ell[reg == g], spacing=a.fine,
                                 surface_total=res.area)
            print(f"rbar {rb:g} {name}: divergence {iv.divergence[g] * f:.4f} birkhoff "
                  f"{iv.birkhoff[g] * f:.4f} grid(0.01) {gr.inner * f:.4f}-{gr.outer * f:.4f} "
                  f"-> interval [{iv.lower[g] * f:.4f}, {iv.upper[g] * f:.4f}]; grid({a.fine:g}) "
                  f"{fine.inner * f:.4f}-{fine.outer * f:.4f}; connected regions {gr.count} "
                  f"(fine {fine.count})")
        print(f"  cpu {time.process_time() - t0:.1f} s")


if __name__ == "__main__":
    main()
