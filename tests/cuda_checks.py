"""The CUDA backend against the CPU lanes (run as a script; ``tests/test_cuda_sim.py``).

Run by ``test_cuda_sim.py`` in a subprocess with ``NUMBA_ENABLE_CUDASIM=1`` (the variable must
be set before ``numba.cuda`` is imported, so not in the pytest process), or on a real GPU.
Prints one JSON object: for each check the largest difference from the CPU lanes (``max``,
absolute, NaN-aware) and whether the arrays are bit for bit equal (``equal``).  Small blocks
only: the simulator runs every thread in Python.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def _diff(a, b):
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    same_nan = bool(np.array_equal(np.isnan(a), np.isnan(b)))
    d = np.abs(a - b)
    return {"equal": bool(np.array_equal(a, b, equal_nan=True)) and same_nan,
            "max": float(np.nanmax(d)) if d.size and not np.all(np.isnan(d)) else 0.0,
            "nan_same": same_nan}


def _points(n, seed=1):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    v *= rng.uniform(0.02, 1.0, size=(n, 1)) ** (1 / 3)
    v[:, 1] = -np.abs(v[:, 1])
    v[:4] = [[0.0, -1.0, 0.0], [0.6, 0.0, -0.8], [0.0, 0.0, 0.0], [0.3, -0.2, 0.1]]  # wall, surface, centre
    return v


def positions(out):
    import tumblerstudy as ts

    pts = _points(40)
    for proto in ((0.15, 0.15, np.pi, np.pi), (0.1, 0.3, 2.0, 0.7)):
        for method in ("exact", "exact32"):
            key = f"{method} eps=({proto[0]:g},{proto[1]:g})"
            out[f"iterate {key}"] = _diff(ts.iterate(pts, proto, 6, method=method, device="cuda"),
                                          ts.iterate(pts, proto, 6, method=method))
            out[f"orbit-inverse {key}"] = _diff(
                ts.orbit(pts, proto, -3, method=method, device="cuda"),
                ts.orbit(pts, proto, -3, method=method))


def against_naive(out):
    """One period on the device against the scalar ODE reference of tests/naive.py."""
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    import naive

    import tumblerstudy as ts

    proto = (0.15, 0.2, 1.7, 2.2)
    pts = _points(8)[4:8]
    ref = np.array([naive.ode_period_map(p, *proto) for p in pts])
    out["naive one period exact"] = _diff(ts.iterate(pts, proto, 1, device="cuda"), ref)


def escape(out):
    from tumblerstudy.scenes import _cuda_outputs as co
    from tumblerstudy.scenes import escape as es

    P = np.array([[0.15, 0.15, 2.0, 1.3, 0.8], [0.1, 0.2, 1.0, 2.5, 0.6], [0.2, 0.1, 3.0, 3.0, 0.9]])
    for method in ("exact", "exact32"):
        for seeding, periods, window in (("transect", 25, 5), ("uniform", 12, 3)):
            args = (P, 6, periods, seeding, window, 0.01, 8, 1e-6, {"kind": method})
            g = co.escape_chunk_statistics(*args)
            c = es.chunk_statistics(*args)
            for k in c:
                out[f"escape {method} {seeding} {k}"] = _diff(g[k], c[k])


def poincare(out):
    from tumblerstudy.scenes import _cuda_outputs as co
    from tumblerstudy.scenes import poincare as po

    P = np.array([[0.15, 0.15, 2.0, 1.3, 0.8], [0.1, 0.2, 1.0, 2.5, 0.6]])
    for method in ("exact", "exact32"):
        for every, first in ((1, 0), (4, 2)):
            kn = {"tracers": 5, "periods": 10, "every": every, "first": first,
                  "seeding": "transect", "points": []}
            g = co.poincare_points(P, kn, {"kind": method})
            c = po.poincare_points(P, kn, {"kind": method})
            out[f"poincare {method} every={every} position"] = _diff(g[0], c[0])
            out[f"poincare {method} every={every} bulk_radius"] = _diff(g[1], c[1])


def mixing(out):
    from tumblerstudy.dynamics import mixing as mx
    from tumblerstudy.scenes import _cuda_outputs as co

    for domain, row, kw in (("surface", [0.15, 0.15, 2.0, 1.3, 0.8], {"layout": "rings"}),
                            ("volume", [0.15, 0.25, 2.0, 1.3, 0.8],
                             {"layout": "balanced", "radial": 2, "split": "z"})):
        g = co.segregation_curves(np.array([row, row]), tracers=240, bins=40, periods=5,
                                  domain=domain, **kw)
        c = mx.segregation_curve(*row, tracers=240, bins=40, periods=5, domain=domain, **kw)
        for k in ("I", "floor", "count"):
            out[f"mixing {domain} {k}"] = _diff(g[k][1], c[k])


def lyapunov(out):
    from tumblerstudy.scenes import _cuda_outputs as co
    from tumblerstudy.scenes import lyapunov as sl

    P = np.array([[0.15, 0.15, 2.0, 1.3, 0.8], [0.1, 0.2, 1.0, 2.5, 0.6]])
    for seeding in ("uniform", "transect"):
        g, gk = co.shell_exponents(P, 5, 16, seeding)
        c, ck = sl.shell_exponents(P, 5, 16, seeding)
        out[f"lyapunov {seeding} exponents"] = _diff(g, c)
        out[f"lyapunov {seeding} checkpoints"] = _diff(gk, ck)


def chunks(out):
    """Each output's chunk on the GPU against ``Output.run_chunk`` on the CPU (the engine's unit)."""
    from tumblerstudy.scenes import _cuda_outputs as co
    from tumblerstudy.scenes import get_output

    params = {"eps_z": np.array([0.15, 0.12]), "eps_x": np.array([0.15, 0.12]),
              "theta_z": np.array([2.0, 1.0]), "theta_x": np.array([1.3, 2.5]),
              "rbar": np.array([0.8, 0.7])}
    knobs = {"escape_rate": {"tracers": 5, "periods": 20, "dispersion_periods": 6},
             "poincare": {"tracers": 4, "periods": 9, "every": 3},
             "mixing": {"tracers": 200, "bins": 40, "periods": 6, "curve": True}}
    for name, kn in knobs.items():
        o = get_output(name)
        kn = o.validate_knobs(kn)
        for kind in ("exact", "exact32") if name != "mixing" else ("exact",):
            g = co.compute_chunk(name, params, kn, {"kind": kind, "device": "cuda"})
            c = o.run_chunk(params, kn, {"kind": kind})
            for v in c:
                out[f"chunk {name} {kind} {v}"] = _diff(g[v], c[v])


def main():
    from tumblerstudy.model.backends import cuda as cb

    out = {"device": cb.device_name()}
    for f in (positions, against_naive, escape, poincare, mixing, lyapunov, chunks):
        f(out)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
