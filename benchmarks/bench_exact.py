"""Tracer-periods per second of ``tumblerstudy.iterate`` against a numpy baseline.

    python benchmarks/bench_exact.py [--tracers 100000] [--periods 100] [--repeats 3]

Both run in this process on one thread (numba's serial kernel; numpy is element-wise
and single threaded).  The baseline is the same exact map (streamline label, phase,
modulo the period, rebuild) written with whole-array numpy operations, as a user
without numba would write it.  It is checked against the kernel before timing.
Prints the median of the repeats and the ratio kernel / baseline (target >= 2), and
beside them the same kernel with the C library's atan2/sin/cos
(``iterate_kernel_libm`` of ``tests/reference_libm.py``, the implementation before the inline polynomials of
``model/fastmath.py``), to show what the polynomials buy.
"""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # ts.iterate: time the compiled kernel (api_numpy)

import numpy as np  # noqa: E402
from _clock import cpu, load  # noqa: E402

import sys  # noqa: E402

import tumblerstudy as ts  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
import reference_libm as exact  # noqa: E402  (the C-library twin: a test reference)


def _advance_np(a, y, b, eps, theta):
    L2 = np.maximum(1.0 - b * b, 0.0)
    dlt = eps * np.sqrt(np.maximum(L2 - a * a, 0.0))
    u = y + dlt
    lay = u > 0
    e2 = eps * eps
    w = u / eps
    W = 1.0 - (a * a + y * y + b * b)
    W = np.where(W < 1e-15, 0.0, W)
    D = np.where(lay, (-y) * (u + dlt) / e2, W / (1 - e2))
    A2 = np.where(lay, a * a + w * w, a * a + (-y - dlt) * (-y + dlt) / (1 - e2))
    D = np.clip(D, 0.0, L2)
    A = np.sqrt(np.clip(A2, 0.0, L2))
    ae = np.arctan2(A, eps * np.sqrt(D))
    T = eps * math.pi + 2 * ae
    s_layer = np.minimum(eps * (np.arctan2(a, w) + 0.5 * math.pi), eps * math.pi)
    s_bulk = np.clip(eps * math.pi + ae - np.arctan2(a, -y), eps * math.pi, T)
    s = np.where(lay, s_layer, s_bulk) + theta
    s = s - T * np.floor(s / T)
    s = np.where(s >= T, 0.0, s)
    in_l = s < eps * math.pi
    phi = s / eps - 0.5 * math.pi
    c = A * np.cos(phi)
    den = c + np.sqrt(D + c * c)
    with np.errstate(invalid="ignore", divide="ignore"):
        y_l = np.where(den > 0, -eps * D / den, 0.0)
    alpha = ae - (s - eps * math.pi)
    rho = np.sqrt(A * A + e2 * D)
    a_new = np.where(in_l, A * np.sin(phi), rho * np.sin(alpha))
    y_new = np.where(in_l, y_l, -rho * np.cos(alpha))
    deg = L2 <= 0
    return np.where(deg, 0.0, a_new), np.where(deg, 0.0, y_new)


def iterate_numpy(pts, p, n):
    x, y, z = (pts[:, i].copy() for i in range(3))
    for _ in range(n):
        x, y = _advance_np(x, y, z, p.eps_z, p.theta_z)
        z, y = _advance_np(z, y, x, p.eps_x, p.theta_x)
    return np.column_stack([x, y, z])


def random_points(n, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    while sum(len(o) for o in out) < n:
        q = rng.uniform(-1, 1, size=(2 * n, 3))
        q[:, 1] = -np.abs(q[:, 1])
        out.append(q[np.einsum("ij,ij->i", q, q) < 1])
    return np.vstack(out)[:n]


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = cpu()
        fn()
        times.append(cpu() - t0)
    return float(np.median(times))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracers", type=int, default=100_000)
    ap.add_argument("--periods", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    p = ts.Protocol(0.15, 0.165, math.pi, math.pi)
    pts = random_points(args.tracers)
    # correctness of the baseline first (few periods: the map is chaotic)
    small = pts[:2000]
    np.testing.assert_allclose(iterate_numpy(small, p, 3), ts.iterate(small, p, 3), atol=1e-10)
    ts.iterate(pts[:10], p, 1)  # compile / load cache outside the timing
    out = np.empty_like(pts)

    def libm():
        exact.iterate_kernel_libm(pts, p.eps_z, p.eps_x, p.theta_z, p.theta_x, args.periods, out)

    exact.iterate_kernel_libm(pts[:10], p.eps_z, p.eps_x, p.theta_z, p.theta_x, 1, out[:10])
    work = args.tracers * args.periods
    t_nb = _median_time(lambda: ts.iterate(pts, p, args.periods), args.repeats)
    t_lm = _median_time(libm, args.repeats)
    t_np = _median_time(lambda: iterate_numpy(pts, p, args.periods), args.repeats)
    print(f"{args.tracers} tracers x {args.periods} periods, median of {args.repeats}, one thread")
    print(f"  numba iterate : {work / t_nb:12.4g} tracer-periods/s  ({t_nb:.3f} s)")
    print(f"  numba, libm   : {work / t_lm:12.4g} tracer-periods/s  ({t_lm:.3f} s)"
          "  [iterate_kernel_libm: C-library atan2/sin/cos, reference]")
    print(f"  numpy baseline: {work / t_np:12.4g} tracer-periods/s  ({t_np:.3f} s)")
    print(f"  ratio numba/numpy: {t_np / t_nb:.2f}x  (target >= 2);  libm kernel/numpy: "
          f"{t_np / t_lm:.2f}x")


if __name__ == "__main__":
    print(f"times are CPU seconds (process_time + children); {load()}")
    main()
    print(load())
