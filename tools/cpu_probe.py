"""Fingerprint, bit for bit, what tumblerstudy computes on this CPU (docs/reproducibility.md).

    python tools/cpu_probe.py [--figures NAME,...|all] > probe.json

prints one JSON object ``{item: sha256 of the exact bytes}`` for: the seedings (escape
transect/uniform, mixing surface/volume), a short orbit of each, and the data of the named
gallery figures (every numeric leaf of ``figures.figure(NAME)[1]`` as float64 bytes).
Run it under the CPU overrides and diff the outputs::

    NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR" python tools/cpu_probe.py
    NUMBA_CPU_NAME=generic NUMBA_CACHE_DIR=$(mktemp -d) python tools/cpu_probe.py

``--diff A.json B.json`` lists the items that differ.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import numpy as np


def _h(*arrays) -> str:
    d = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
        d.update(str(a.shape).encode())
        d.update(a.tobytes())
    return d.hexdigest()[:16]


def seeding_items() -> dict:
    from tumblerstudy.dynamics import mixing as mx
    from tumblerstudy.dynamics import seeds
    from tumblerstudy.scenes import escape

    out = {}
    for mode, name in enumerate(seeds.SEEDINGS):
        s = np.empty((400, 3))
        seeds.seed_points(0.62, 0.15, 400, mode, s)
        out[f"seed/escape_{name}"] = _h(s)
    out["seed/mixing_surface"] = _h(mx.seed_surface(2000, 0.8, 0.15, np.random.default_rng(0)))
    lay = mx.make_layout(60, "rings", radial=5)
    out["seed/mixing_volume"] = _h(mx.seed_volume(2000, lay, np.random.default_rng(0)))
    return out


def orbit_items() -> dict:
    import tumblerstudy as ts
    from tumblerstudy.dynamics import mixing as mx
    from tumblerstudy.dynamics import seeds
    from tumblerstudy.scenes import escape

    out = {}
    proto = dict(eps_z=0.15, eps_x=0.15, theta_z=np.pi / 3, theta_x=2 * np.pi / 3)
    for mode, name in enumerate(seeds.SEEDINGS):
        s = np.empty((64, 3))
        seeds.seed_points(0.62, 0.15, 64, mode, s)
        out[f"orbit/escape_{name}"] = _h(ts.iterate(s, ts.Protocol(**proto), 30))
    for dom in ("surface", "volume"):
        r = mx.segregation_curve(0.15, 0.15, np.pi / 3, 2 * np.pi / 3, 0.8, tracers=1500,
                                 bins=60, periods=40, domain=dom, return_points=True)
        out[f"orbit/mixing_{dom}"] = _h(r["points"], r["I"], r["floor"])
        fit = mx.fit_curve(r["I"])
        out[f"stat/mixing_fit_{dom}"] = _h([fit[k] for k in ("tau", "bias", "amplitude",
                                                            "residual")])
        out[f"stat/mixing_fit_stderr_{dom}"] = _h([fit["tau_stderr"], fit["bias_stderr"]])
    return out


def figure_items(names) -> dict:
    from tumblerstudy import figures
    from tumblerstudy.figures._common import _leaves, use_agg

    use_agg()
    out = {}
    for name in names:
        _, data = figures.figure(name)
        for path, v in _leaves(data):
            out[f"figure/{name}{path}"] = (hashlib.sha256(v.encode()).hexdigest()[:16]
                                           if isinstance(v, str) else _h(v))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figures", default="", help="comma-separated gallery names, or 'all'")
    ap.add_argument("--no-orbits", action="store_true")
    ap.add_argument("--diff", nargs=2, metavar="JSON")
    a = ap.parse_args(argv)
    if a.diff:
        x, y = (json.load(open(p, encoding="utf-8")) for p in a.diff)
        bad = sorted(k for k in set(x) | set(y) if x.get(k) != y.get(k))
        print("\n".join(bad) if bad else f"identical ({len(x)} items)")
        return 1 if bad else 0
    out = seeding_items()
    if not a.no_orbits:
        out.update(orbit_items())
    if a.figures:
        from tumblerstudy import figures
        names = list(figures.FIGURES) if a.figures == "all" else a.figures.split(",")
        out.update(figure_items(names))
    json.dump(out, sys.stdout, indent=0, sort_keys=True)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
