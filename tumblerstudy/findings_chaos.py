"""Findings for ``docs/chaos.md`` and ``docs/manifolds.md`` (see :mod:`tumblerstudy.findings`).

* ``lyapunov_sea`` (cheap): notebook 08's chaos indicator -- 64 area-uniform seeds on the
  shell rbar = 0.62, theta = pi, eps = 0.15, 2000 periods, and the single-axis twist map;
* ``surface_fixed_points`` (cheap): the period-one points of the paper's surface
  (rbar = 0.62) that ``docs/manifolds.md`` quotes, from the ``fixed_points`` output;
* ``chaos_map`` (expensive, ~1 min): ``studies/chaos_map.toml``'s chaotic fraction and island
  area.

Every number here is computed from seeds and arithmetic that are the same bit for bit on
every x86-64 CPU (docs/reproducibility.md), so the printed digits are reproducible there.
What they *mean* is another matter, stated in each finding's ``notes``: the Lyapunov medians
and the chaotic fractions near the threshold move when the seeds move by an ulp.
"""

from __future__ import annotations

import math

import numpy as np

PI = math.pi


# --------------------------------------------------------------------------- Lyapunov sea
def _lyap_compute(arch):
    import tumblerstudy as ts
    from .dynamics.seeds import seed_points

    eps = 0.15
    seeds = np.empty((64, 3))
    seed_points(0.62, eps, 64, 1, seeds)
    res = ts.lyapunov(seeds, ts.Protocol(eps, eps, PI, PI), periods=2000)
    ch = res.exponent > 0.05
    twist = ts.lyapunov(seeds, ts.Protocol(eps, eps, PI, 0.0), periods=2000)
    return {"chaotic_pct": 100.0 * float(ch.mean()),
            "median": [float(v) for v in np.median(res.history[ch], axis=0)],
            "checkpoints": [int(c) for c in res.checkpoints],
            "regular_max": float(res.exponent[~ch].max()),
            "twist_max": float(twist.exponent.max()), "log_n_over_n": math.log(2000) / 2000}


def _lyap_quotes(v):
    m = ", ".join(f"{x:.2f}" for x in v["median"])
    n = ", ".join(str(c) for c in v["checkpoints"])
    return [("docs/chaos.md", f"{v['chaotic_pct']:.0f} % of the seeds are chaotic, median exponent "
                              f"of those {m} at n = {n}; the regular ones ≤ {v['regular_max']:.2g}"),
            ("docs/chaos.md", f"the largest exponent is {v['twist_max']:.2g} ≈ log(n)/n = "
                              f"{v['log_n_over_n']:.2g}")]


# --------------------------------------------------------------------------- fixed points
def _fp_compute(arch):
    from .scenes import load_builtin_outputs
    from .dynamics.classify import KIND_HYPERBOLIC
    from .scenes.base import get_output

    load_builtin_outputs()
    out = get_output("fixed_points")
    cols = {"eps_z": np.array([0.15]), "eps_x": np.array([0.15]), "theta_z": np.array([PI]),
            "theta_x": np.array([PI]), "rbar": np.array([0.62])}
    r = out.run_chunk(cols, out.validate_knobs({}), {"kind": "exact"})
    g = {k[len("surface_fixed_point_"):]: np.asarray(v)[0] for k, v in r.items()
         if k.startswith("surface_fixed_point_")}
    ev = g["eigenvalue_re"][:, 1:]                      # the unit eigenvalue is first
    lam = np.where(np.abs(ev[:, 0]) >= np.abs(ev[:, 1]), ev[:, 0], ev[:, 1])
    both = g["origin"] == 0
    layer, bulk = both & (g["region"] == 1), both & (g["region"] == 0)
    hyp = g["kind"] == KIND_HYPERBOLIC
    xz = g["x"] * g["z"]
    other = g["origin"] == 2
    return {"n_layer": int(layer.sum()), "layer_xz": float(np.abs(g["x"][layer]).max()),
            "layer_xz_spread": float(np.ptp(np.abs(np.r_[g["x"][layer], g["z"][layer]]))),
            "layer_y": float(g["y"][layer].max()),
            "layer_hyperbolic_xz_positive": bool(np.all(xz[layer & hyp] > 0)
                                                 and np.all(xz[layer & ~hyp] < 0)),
            "lambda_layer": float(np.max(lam[layer & hyp])),
            "lambda_bulk": float(np.max(lam[bulk & hyp])),
            "n_other": int(other.sum()), "n_reversing": int((other & (lam < -1)).sum()),
            "lambda_reversing": float(np.min(lam[other]))}


def _fp_quotes(v):
    words = {4: "four", 6: "six"}
    hyp = "hyperbolic at `xz > 0`" if v["layer_hyperbolic_xz_positive"] else "hyperbolic (xz mixed)"
    return [("docs/manifolds.md",
             f"{words.get(v['n_layer'], v['n_layer'])} layer points at `|x| = |z| = "
             f"{v['layer_xz']:.5f}`, `y = {v['layer_y']:.5f}`, {hyp} with `lambda_u = "
             f"{v['lambda_layer']:.4f}` (bulk: `{v['lambda_bulk']:.4f}`)"),
            ("docs/manifolds.md",
             f"plus {words.get(v['n_other'], v['n_other'])} points not fixed by the rotations "
             f"near the rim of the disk, {words.get(v['n_reversing'], v['n_reversing'])} of them "
             f"orientation reversing (`lambda_u = {v['lambda_reversing']:.2f}`)")]


# --------------------------------------------------------------------------- chaos map
CHAOS_MAP = "studies/chaos_map.toml"


def _map_compute(arch):
    ds = arch[CHAOS_MAP].squeeze()
    cf = ds.chaotic_fraction
    inner = cf.where(cf.rbar <= 0.85 + 1e-9, drop=True).values.ravel()
    inner = inner[np.isfinite(inner)]
    ia = ds.island_area
    k = np.unravel_index(int(np.nanargmax(ia.values)), ia.shape)
    at = {d: float(ds[d].values[i]) for d, i in zip(ia.dims, k)}
    wall = float(cf.sel(theta_z=1.1 * PI, rbar=0.95, method="nearest"))
    return {"share_095_pct": 100.0 * float((inner >= 0.95).mean()), "lowest": float(inner.min()),
            "largest_area": float(ia.max()), "largest_at": at, "wall": wall}


def _pi(theta):
    t = theta / PI
    return "π" if abs(t - 1) < 1e-9 else f"{t:g}π"


def _map_quotes(v):
    at = v["largest_at"]
    return [("docs/chaos.md",
             f"the chaotic fraction is ≥ 0.95 at {v['share_095_pct']:.0f} % of the grid points "
             f"with rbar ≤ 0.85 (lowest {v['lowest']:.2f}); islands appear only near and between "
             f"the bounds (largest total area {v['largest_area']:.3f} at θz = "
             f"{_pi(at['theta_z'])}, rbar = {at['rbar']:.2f}), and the seeds near the wall at "
             f"θz = 1.1π, rbar = 0.95 are mostly regular (chaotic fraction {v['wall']:.2f})")]


def findings(Finding):
    """The findings of this module, built with :class:`tumblerstudy.findings.Finding`."""
    return [
        Finding("lyapunov_sea", "notebook 08's chaos indicator: 64 uniform seeds on rbar = 0.62, "
                "theta = pi, eps = 0.15, 2000 periods; chaotic share, medians, regular bound, and "
                "the twist map theta_x = 0", (), True, _lyap_compute, _lyap_quotes,
                notes="checks 2 decimals of the medians, which are good to about +-0.03 only "
                      "(an ulp in the seeds moves them that much); bit-reproducible on x86-64"),
        Finding("surface_fixed_points", "the period-one points of the surface rbar = 0.62, "
                "theta = pi, eps = 0.15 (fixed_points output): layer points, lambda_u, the "
                "orientation-reversing ones", (), True, _fp_compute, _fp_quotes,
                notes="Newton-converged: the CPU changes them by < 1e-13, far below the 5 digits "
                      "checked"),
        Finding("chaos_map", "studies/chaos_map.toml: chaotic fraction and island area over "
                "(theta_z, rbar), theta_x = pi, eps = 0.15", (CHAOS_MAP,), False, _map_compute,
                _map_quotes,
                notes="about 1 minute on 2 cores; the lowest and the wall fractions are counts "
                      "of 64 seeds near the threshold: they move when the seeds move by an ulp "
                      "(0.39 and 0.31 with the former C-library seeding), reproducible on x86-64"),
    ]
