"""Cost of ``tumblerstudy.manifold``: time and map evaluations per unit arc length.

    python benchmarks/bench_manifold.py [--arc 3] [--repeats 3]
    python benchmarks/bench_manifold.py --fibres [--arc 2]
    python benchmarks/bench_manifold.py --splitting [--arc 5]

Grows the unstable manifold of the forward hyperbolic points of Fig. 3d_manifolds
(rbar = 0.62, theta = pi, eps = 0.15; one in the layer, one in the bulk) to ``--arc`` per
branch with the default tolerances, and prints per point: vertices, map evaluations and
seconds per unit arc length, and the invariance error reached.  Baseline, timed in the same
process: the same number of map evaluations spent by ``iterate`` on one block of tracers
(the lane kernel at full throughput); the ratio grower / baseline is the grower's overhead
(Python bookkeeping, insertion passes, small batches).  Timings are noisy: compare ratios.

``--fibres``: the strong unstable fibre (:func:`tumblerstudy.dynamics.fibers.fiber`) of the
bulk hyperbolic curve point nearest to Eq. xyz_soln_case1's point of rbar = 0.6 (theta = pi,
eps_z = 0.15), for eps_x = 0.15 (symmetric: the fibre is the surface's manifold) and for
non-symmetric eps_x; prints the polished point's residual, the eigenvalues and their product,
the invariance error, the spread of the symmetric case's label D along the fibre (0 on an
invariant surface), map evaluations per unit arc length and the grower / iterate time ratio;
then the crossings of the fibres of 9 curve points with the plane y = -0.3.

``--splitting``: the ``connections`` output at theta_x = 0.975 pi (eps = 0.15, theta_z = pi),
rbar = 0.58, 0.60, 0.62 (round 1: no verdict at arc length 2), grown to ``--arc`` (default 5)
with the default tolerances and with ``(chord_tol, dmax)`` ten and two times smaller: per
resolved pair the status, ``split_max`` and ``accuracy`` at both.  A real splitting keeps
its ``split_max`` while the accuracy falls; a coincidence falls with it.
"""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # ts.iterate: time the compiled kernel (api_numpy)

import numpy as np  # noqa: E402
from _clock import cpu, load  # noqa: E402

import tumblerstudy as ts  # noqa: E402

EPS, R = 0.15, 0.62


def points():
    D0 = (1 - R * R) / (1 - EPS ** 2)
    A = EPS * math.sqrt(D0) * math.tan(0.5 * (math.pi - EPS * math.pi))
    s = math.sqrt(1 - D0 - A * A)
    d = EPS * math.sqrt(1 - 2 * s * s)
    layer = np.array([s, -d + math.sqrt(d * d - EPS ** 2 * D0), s])
    t2 = math.tan(0.5 * (math.pi - EPS * math.pi)) ** 2
    c = EPS ** 2 * (1 + t2) / (1 + EPS ** 2 * t2)
    x = math.sqrt((R * R - c) / (1 - c))
    bulk = np.array([x, -math.sqrt(c - (1 + c) / (1 - c) * (R * R - c)), x])
    return {"layer": (layer, 1e-6), "bulk": (bulk, 1e-3)}


def fibres(arc):
    from tumblerstudy.dynamics.fibers import fiber, section_trace

    t2 = math.tan(0.5 * (math.pi - EPS * math.pi)) ** 2
    c = EPS ** 2 * (1 + t2) / (1 + EPS ** 2 * t2)

    def bulk(r):
        x = math.sqrt((r * r - c) / (1 - c))
        return np.array([x, -math.sqrt(c - (1 + c) / (1 - c) * (r * r - c)), x])

    def label(P):
        d = EPS * np.sqrt(np.clip(1 - P[:, 0] ** 2 - P[:, 2] ** 2, 0, None))
        return np.where(P[:, 1] + d > 0, -P[:, 1] * (P[:, 1] + 2 * d) / EPS ** 2,
                        (1 - (P ** 2).sum(1)) / (1 - EPS ** 2))

    print(f"strong unstable fibres, bulk hyperbolic curve, theta = pi, eps_z = {EPS}, "
          f"arc = {arc} per branch, alpha = 1e-5, default tolerances")
    print(f"{'eps_x':>7s} {'shift':>8s} {'|PhiX-X|':>9s} {'lambda_1':>12s} {'lambda_u':>9s} "
          f"{'prod-1':>9s} {'inv.err':>9s} {'D spread':>9s} {'evals/len':>9s} {'ratio':>6s}")
    X = bulk(0.6)
    for ex in (0.15, 0.1515, 0.16, 0.2):
        prot = ts.Protocol(EPS, ex, math.pi, math.pi)
        fiber(X, prot, arc_length=0.01, alpha=1e-5, max_shift=0.05)      # warm
        t0 = cpu()
        ds = fiber(X, prot, arc_length=arc, periods=300, alpha=1e-5, max_shift=0.05)
        tg = cpu() - t0
        ev = int(ds.map_evaluations.sum())
        t0 = cpu()
        ts.iterate(np.tile(X, (256, 1)) + 1e-3, prot, max(1, ev // 256))
        tb = cpu() - t0
        P = np.vstack([ds.position.sel(branch=b).values[:int(ds.n_vertices.sel(branch=b))]
                       for b in "+-"])
        lam = np.array(ds.attrs["eigenvalues_re"])
        length = float(np.nansum(ds.arc_length.max("vertex")))
        print(f"{ex:7.4f} {np.linalg.norm(np.array(ds.attrs['fixed_point']) - X):8.2e} "
              f"{ds.attrs['fixed_point_residual']:9.1e} {lam[0]:12.9f} {lam[1]:9.5f} "
              f"{lam.prod() - 1:9.1e} {float(ds.invariance_error.max()):9.2e} "
              f"{np.ptp(label(P)):9.2e} {ev / length:9.0f} {tg / tb:6.1f}")
    prot = ts.Protocol(EPS, 0.1515, math.pi, math.pi)
    C = np.array([bulk(r) for r in np.linspace(0.57, 0.65, 9)])
    t0 = cpu()
    tr = section_trace(C, prot, normal=(0, 1, 0), offset=-0.3, arc_length=arc, periods=300,
                       alpha=1e-5)
    print(f"section y = -0.3, eps_x = 0.1515, 9 fibres: {tr.sizes['crossing']} crossings "
          f"(per fibre {tr.n_crossings.values.tolist()}), skipped {tr.attrs['skipped']}, "
          f"max invariance error {float(np.nanmax(tr.invariance_error)):.2e}, "
          f"{cpu() - t0:.1f} s")


def splitting(arc):
    from tumblerstudy.scenes import connections as C

    base = {k.name: k.default for k in C.CONNECTIONS.knobs}
    base["arc_length"] = arc
    fine = dict(base, chord_tol=base["chord_tol"] / 10, dmax=base["dmax"] / 2)
    print(f"connections, eps = {EPS}, theta_z = pi, theta_x = 0.975 pi, arc = {arc}; "
          f"default (chord_tol, dmax) = ({base['chord_tol']:g}, {base['dmax']:g}) | "
          f"({fine['chord_tol']:g}, {fine['dmax']:g})")
    for rbar in (0.58, 0.6, 0.62):
        par = dict(eps_z=EPS, eps_x=EPS, theta_z=math.pi, theta_x=0.975 * math.pi, rbar=rbar)
        t0 = cpu()
        a = C._compute(par, base, "exact")
        b = C._compute(par, fine, "exact")
        print(f"rbar = {rbar}: ({cpu() - t0:.0f} s)")
        st = a["connection_status"]
        for idx in zip(*np.nonzero(st >= 0)):
            name = "/".join([C.REGIONS[idx[0]], C.ROLES[idx[1]], C.ROLES[idx[2]],
                             C.BRANCHES[idx[3]] + C.BRANCHES[idx[4]]])
            print(f"  {name:24s} status {int(st[idx]):2d} | {int(b['connection_status'][idx]):2d}"
                  f"  split_max {a['connection_split_max'][idx]:.4g} | "
                  f"{b['connection_split_max'][idx]:.4g}  accuracy "
                  f"{a['connection_accuracy'][idx]:.2g} | {b['connection_accuracy'][idx]:.2g}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arc", type=float, default=3.0, help="arc length per branch")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fibres", action="store_true",
                    help="fibres of the normally hyperbolic curve (non-symmetric case)")
    ap.add_argument("--splitting", action="store_true",
                    help="connections at theta_x = 0.975 pi grown longer, two tolerances")
    a = ap.parse_args(argv)
    if a.splitting:
        return splitting(a.arc if a.arc != 3.0 else 5.0)
    if a.fibres:
        return fibres(a.arc if a.arc != 3.0 else 2.0)
    prot = ts.Protocol(EPS, EPS, math.pi, math.pi)
    ts.manifold(points()["layer"][0], prot, periods=5, arc_length=1e-3)  # compile / warm
    print(f"unstable manifolds, rbar = {R}, theta = pi, eps = {EPS}, arc = {a.arc} per branch")
    print(f"{'point':6s} {'vertices':>9s} {'evals/len':>10s} {'s/len':>9s} {'baseline s/len':>15s}"
          f" {'ratio':>7s} {'inv. error':>10s}")
    for name, (X, alpha) in points().items():
        tg, tb = [], []
        for _ in range(a.repeats):
            t0 = cpu()
            ds = ts.manifold(X, prot, "unstable", periods=200, arc_length=a.arc, alpha=alpha)
            tg.append(cpu() - t0)
            ev = int(ds.map_evaluations.sum())
            pts = np.tile(X, (256, 1)) + 1e-3
            per = max(1, ev // 256)
            t0 = cpu()
            ts.iterate(pts, prot, per)
            tb.append(cpu() - t0)
        length = float(np.nansum(ds.arc_length.max("vertex")))
        g, b = np.median(tg), np.median(tb)
        print(f"{name:6s} {int(ds.n_vertices.sum()):9d} {ev / length:10.0f} {g / length:9.4f} "
              f"{b / length:15.5f} {g / b:7.1f} {float(ds.invariance_error.max()):10.2e}")


if __name__ == "__main__":
    print(f"times are CPU seconds (process_time + children); {load()}")
    main()
    print(load())
