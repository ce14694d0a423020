"""``tumblerstudy demo``: iterate the map and print the symmetric-case invariant and a bowl depth.

A smoke test of an installation (of its compiled kernels: it calls :mod:`tumblerstudy.model`,
not the facade, whose small calls may run in numpy) that needs no study file: it checks the two facts the
rest of the package stands on (paper section 3: the bulk radius is conserved when
eps_z == eps_x and not otherwise; section 4.1: the bowl of period-one points has depth
sqrt(c)) and prints them.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .cli_parser import Parser


def main(argv=None) -> int:
    ap = Parser(prog="tumblerstudy demo", description=(
        "Smoke test of an installation that needs no study file: iterate the map and print the "
        "symmetric-case invariant (the bulk radius is conserved when eps_z == eps_x, paper section "
        "3) and a bowl depth (sqrt(c), section 4.1)."))
    ap.add_argument("--eps", type=float, default=0.15, help="layer depth eps (default 0.15)")
    ap.add_argument("--theta", type=str, default="pi",
                    help="rotation angle in radians, an expression such as pi/2 (default pi)")
    ap.add_argument("--tracers", type=int, default=1000, help="number of tracers (default 1000)")
    ap.add_argument("--periods", type=int, default=1000, help="periods of the map per tracer (default 1000)")
    args = ap.parse_args(argv)

    import tumblerstudy as ts
    from tumblerstudy.analytic import bowl_depth
    from tumblerstudy.model import api as kernels   # the compiled kernels, whatever the size
    from tumblerstudy.study.spec import parse_expr

    theta = parse_expr(args.theta)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, size=(4 * args.tracers, 3))
    pts[:, 1] = -np.abs(pts[:, 1])
    pts = pts[np.einsum("ij,ij->i", pts, pts) < 1][: args.tracers]

    print(f"tumblerstudy {ts.__version__}: {len(pts)} tracers x {args.periods} periods")
    for eps_x in (args.eps, 1.1 * args.eps):
        p = ts.Protocol(args.eps, eps_x, theta, theta)
        r0 = kernels.bulk_radius(pts, p.eps_z, "z")
        t0 = time.perf_counter()
        end = kernels.iterate(pts, p, args.periods)
        dt = time.perf_counter() - t0
        drift = np.abs(kernels.bulk_radius(end, p.eps_z, "z") - r0).max()
        print(f"  {p}\n    max |change of bulk radius| = {drift:.3e}   ({dt:.2f} s)")

    eps = args.eps
    # numeric depth on the column x = z = 0: the bulk point whose z-streamline period is theta
    ys = -np.linspace(eps + 1e-9, 1 - 1e-9, 20001)
    col = np.column_stack([np.zeros_like(ys), ys, np.zeros_like(ys)])
    T = ts.streamline_period(col, eps, "z")
    k = np.flatnonzero(np.diff(np.sign(T - theta)))
    print(f"  bowl depth at eps={eps:g}, theta={theta / math.pi:g}*pi: "
          f"analytic sqrt(c) = {float(bowl_depth(eps, theta)):.6f}", end="")
    if k.size:
        i = k[0]
        y = ys[i] + (theta - T[i]) * (ys[i + 1] - ys[i]) / (T[i + 1] - T[i])
        print(f", numeric (period = theta on x=z=0) = {-y:.6f}")
    else:
        print(", numeric: no streamline has period theta")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
