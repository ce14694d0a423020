"""What each method does as the flowing layer thins (issue 5, 'Stability at the extremes').

For eps in {1e-3, 1e-2, 0.1, 0.5}: one rotation of angle pi about z of 20 tracers
(uniform in the half-ball), against the exact map.  Prints, per method and setting,
the median and max position error, the median number of trial steps per rotation,
and what happened (ok / refused / flagged).

    python benchmarks/bench_tradeoff_stiffness.py
"""

from __future__ import annotations

import math

import numpy as np

from tumblerstudy.model import integrators as I
from tumblerstudy.model import exact


def main():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(20, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    p *= rng.random(20)[:, None] ** (1 / 3)
    p[:, 1] = -np.abs(p[:, 1])
    print(f"{'eps':>6s} {'method':8s} {'setting':22s} {'err median':>10s} {'err max':>9s} "
          f"{'steps/rot':>9s}  outcome")
    for eps in (1e-3, 1e-2, 0.1, 0.5):
        ref = np.empty_like(p)
        exact.single_axis_kernel(p, eps, math.pi, 0, ref)
        cases = [("rk4", {"dt": 1e-2}), ("rk4", {"dt": 0.5 * eps}), ("rk4", {"dt": 0.1 * eps}),
                 ("dopri5", {"rtol": 1e-6}), ("dopri5", {"rtol": 1e-9}),
                 ("dopri5", {"rtol": 1e-9, "max_steps": 2000})]
        for name, kw in cases:
            m = I.get_method(name, **kw)
            label = ", ".join(f"{k}={v:g}" for k, v in kw.items())
            try:
                m.check(eps, eps, math.pi, math.pi)
            except I.StiffnessError as exc:
                print(f"{eps:6g} {name:8s} {label:22s} {'-':>10s} {'-':>9s} {'-':>9s}  refused: "
                      f"{str(exc)[:60]}...")
                continue
            out = np.empty_like(p)
            st = np.zeros(len(p), np.int8)
            ns = np.zeros(len(p), np.int64)
            c, dt, rt, at, loc, ms = m.params
            I.ode_single_axis_kernel(p, eps, math.pi, 0, c, dt, rt, at, loc, ms, out, st, ns)
            e = np.linalg.norm(out - ref, axis=1)
            ok = st == 0
            outcome = "ok" if ok.all() else f"flagged {np.count_nonzero(~ok)}/{len(p)} (max_steps)"
            em = np.median(e[ok]) if ok.any() else float("nan")
            ex = e[ok].max() if ok.any() else float("nan")
            assert np.isfinite(out).all() and np.linalg.norm(out, axis=1).max() <= 1 + 1e-12
            print(f"{eps:6g} {name:8s} {label:22s} {em:10.1e} {ex:9.1e} {np.median(ns):9.0f}  {outcome}")


if __name__ == "__main__":
    main()
