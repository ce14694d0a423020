"""Findings for ``docs/manifolds.md``: the manifold grower, the figure, connections and the
homoclinic critical point (see :mod:`tumblerstudy.findings`).

* ``manifold_cost`` (cheap): evaluations per unit arc length and the invariance error of the
  unstable manifolds of Fig. 3d_manifolds' forward points (``benchmarks/bench_manifold.py``'s
  setting), and the error against the tolerances (layer point);
* ``manifold_limits`` (cheap): what stops a branch -- ``periods = 40``, the branch that crawls
  into the other saddle, the join gap past it -- and the numbers of the ``manifolds`` figure;
* ``connections_pi`` (expensive, ~1 min): the ``connections`` output on rbar = 0.56 and 0.62
  (theta = pi): the cases the text discusses one by one;
* ``homoclinic_critical_19`` (expensive, ~1 min): the critical rbar at theta_x = 19 pi / 20.

The map is the exact one, bit for bit the same on every x86-64 CPU (docs/reproducibility.md);
the seeds of the manifolds are eigenvectors from LAPACK, whose last bits may depend on the CPU.
So every number is printed at 2 significant digits (3 where the text has them, lengths and
rbar) or rounded (counts of evaluations to 100 or 1000), far above that noise; each finding's
``notes`` says how many digits it checks.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

PI = math.pi
EPS, RBAR = 0.15, 0.62


def _e(x, d=2):
    """``x`` in the docs' ``6.6e-6`` style (``d`` significant digits)."""
    m, e = f"{x:.{d - 1}e}".split("e")
    return f"{m}e{int(e)}"


def _protocol(theta_x=PI):
    import tumblerstudy as ts

    return ts.Protocol(EPS, EPS, PI, theta_x)


def _points():
    from .scenes.connections import hyperbolic_points

    return hyperbolic_points(EPS, PI, PI, RBAR)


def _quiet(fn, *a, **kw):
    from .dynamics.grow import GrowthStoppedWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GrowthStoppedWarning)
        return fn(*a, **kw)


def _length(ds, br):
    return float(ds.arc_length.sel(branch=br).max())


# --------------------------------------------------------------------------- cost, tolerances
def _cost_compute(arch):
    import tumblerstudy as ts

    pts, prot = _points(), _protocol()
    out = {}
    for name, key, alpha in (("layer", (1, 0), 1e-6), ("bulk", (0, 0), 1e-3)):
        ds = ts.manifold(pts[key], prot, "unstable", periods=200, arc_length=3.0, alpha=alpha)
        length = float(np.nansum(ds.arc_length.max("vertex")))
        out[f"{name}_evals_per_length"] = int(ds.map_evaluations.sum()) / length
        out[f"{name}_error"] = float(ds.invariance_error.max())
    out["layer_error_by_tolerance"] = [
        float(ts.manifold(pts[(1, 0)], prot, "unstable", periods=200, arc_length=3.0,
                          alpha=1e-6, dmax=dm, chord_tol=ct).invariance_error.max())
        for dm, ct in ((0.02, 1e-3), (0.01, 1e-4), (0.005, 1e-5), (0.0025, 1e-6))]
    return out


def _cost_quotes(v):
    sweep = ", ".join(_e(x) for x in v["layer_error_by_tolerance"])
    return [("docs/manifolds.md", f"max error `{sweep}` (it falls with the tolerances)"),
            ("docs/manifolds.md", f"With the defaults `(0.01, 1e-5)` it is "
                                  f"`{_e(v['layer_error'])}` for the layer point and `{_e(v['bulk_error'])}` for the bulk "
                                  f"point"),
            ("docs/manifolds.md", f"about {round(v['layer_evals_per_length'], -2):,.0f} map "
                                  f"evaluations per unit arc length for the layer point and "
                                  f"{round(v['bulk_evals_per_length'], -3):,.0f} for the bulk "
                                  f"point")]


# --------------------------------------------------------------------------- limits, figure
def _limits_compute(arch):
    import tumblerstudy as ts
    from .figures._common import use_agg
    from .figures.manifolds import manifolds

    pts, prot = _points(), _protocol()
    fwd, rear = pts[(0, 0)], pts[(0, 1)]
    out = {}
    ds = _quiet(ts.manifold, fwd, prot, "unstable", periods=40, arc_length=3.0, alpha=1e-6)
    out["periods40_length"] = max(_length(ds, b) for b in "+-")
    ds = ts.manifold(fwd, prot, "unstable", periods=200, arc_length=10.0, alpha=1e-6)
    out["periods_for_10"] = int(ds.periods_reached.max())
    ds = _quiet(ts.manifold, fwd, prot, "stable", periods=200, arc_length=2.0)
    short = [b for b in "+-" if str(ds.stopped_by.sel(branch=b).values) != "arc_length"]
    b = short[0]
    n = int(ds.n_vertices.sel(branch=b))
    out["crawl_end"] = float(np.linalg.norm(ds.position.sel(branch=b).values[n - 1] - rear))
    out["crawl_length"] = _length(ds, b)
    ds = ts.manifold(fwd, prot, "stable", periods=200, arc_length=3.0, alpha=1e-4)
    k = int(np.argmax(ds.join_gap.values))
    out["join_gap"] = float(ds.join_gap.values[k])
    out["join_periods"] = int(ds.periods_reached.values[k])
    out["join_error"] = float(ds.invariance_error.values[k])
    use_agg()
    _fig, data = _quiet(manifolds)
    per = {r: [p for key, e in data.items() if key.startswith(r) and "point" in e
               for kind in ("stable", "unstable") for p, s in
               zip(e[f"{kind}_periods_reached"], e[f"{kind}_stopped_by"]) if s == "arc_length"]
           for r in ("layer", "bulk")}
    crawl = [p for key, e in data.items() if key.startswith("bulk") and "point" in e
             for kind in ("stable", "unstable") for p, s in
             zip(e[f"{kind}_periods_reached"], e[f"{kind}_stopped_by"]) if s != "arc_length"]
    co = [e for key, e in data.items() if "coincidence" in key]
    out["figure"] = {
        "layer_periods": [min(per["layer"]), max(per["layer"])],
        "bulk_periods": [min(per["bulk"]), max(per["bulk"])],
        "crawl_periods": crawl,
        "coincidences_bulk": sum("bulk_coincidence" in k for k in data),
        "coincidences_layer": sum("layer_coincidence" in k for k in data),
        "coincidence_length": co[0]["length"] if co else math.nan,
        "coincidence_distance": co[0]["max_distance"] if co else math.nan,
        "errors": {r: [data[f"{r}_forward"]["stable_invariance_error"],
                       data[f"{r}_forward"]["unstable_invariance_error"]]
                   for r in ("layer", "bulk")}}
    return out


def _limits_quotes(v):
    f = v["figure"]
    err = {r: sorted(f["errors"][r], reverse=True) for r in ("layer", "bulk")}
    co = ("the whole heteroclinic connection (arc length "
          f"{f['coincidence_length']:.2f}, largest distance {_e(f['coincidence_distance'])})"
          if f["coincidences_bulk"] == 1 else f"{f['coincidences_bulk']} bulk coincidences")
    layer = ("no pair of branches coincides" if f["coincidences_layer"] == 0
             else f"{f['coincidences_layer']} pairs coincide")
    crawl = " and ".join(str(p) for p in sorted(f["crawl_periods"], reverse=True))
    return [("docs/manifolds.md", f"stopped at arc length {v['periods40_length']:.2f} from "
                                  f"`alpha = 1e-6`; they need about "
                                  f"{round(v['periods_for_10'], -1):.0f} periods for arc length "
                                  f"10"),
            ("docs/manifolds.md", f"ends {_e(v['crawl_end'], 1)} from the rear point at arc length "
                                  f"{v['crawl_length']:.2f}"),
            ("docs/manifolds.md", f"{v['join_gap']:.2f} on the stable branch of the bulk point of "
                                  f"0.62 grown with `alpha = 1e-4` past the rear saddle, "
                                  f"{v['join_periods']} periods, whose invariance error is then "
                                  f"{_e(v['join_error'])}"),
            ("docs/manifolds.md", f"The layer branches reach it in {f['layer_periods'][0]} to "
                                  f"{f['layer_periods'][1]} periods, the bulk ones in "
                                  f"{f['bulk_periods'][0]} to {f['bulk_periods'][1]}"),
            ("docs/manifolds.md", f"crawling into it, {crawl} periods)"),
            ("docs/manifolds.md", f"In the bulk it is {co}; in the layer {layer}"),
            ("docs/manifolds.md", f"Invariance errors: {_e(err['layer'][0])} and "
                                  f"{_e(err['layer'][1])} (layer), {_e(err['bulk'][0])} and "
                                  f"{_e(err['bulk'][1])} (bulk)")]


# --------------------------------------------------------------------------- connections
def _connections(rbar, theta_x=PI):
    from .scenes import load_builtin_outputs
    from .scenes.base import get_output

    load_builtin_outputs()
    conn = get_output("connections")
    return conn.run_point({"eps_z": EPS, "eps_x": EPS, "theta_z": PI, "theta_x": theta_x,
                           "rbar": rbar}, conn.validate_knobs({}), {"kind": "exact"})


def _conn_compute(arch):
    from .scenes.connections import BRANCHES

    out = {}
    for rbar in (0.56, 0.62):
        r = _connections(rbar)
        st, sp = r["connection_status"], r["connection_split_max"]
        dl, lobe = r["connection_domain_length"], r["connection_lobe_area"]

        def pick(reg, s, t, bs, bu):
            i = (reg, s, t, BRANCHES.index(bs), BRANCHES.index(bu))
            return {"status": int(st[i]), "split": float(sp[i]), "domain": float(dl[i]),
                    "lobe": float(lobe[i])}
        out[rbar] = {"rear_rear_+-": pick(0, 1, 1, "+", "-"),
                     "fwd_fwd_+-": pick(0, 0, 0, "+", "-"),
                     "layer_fwd_rear_-+": pick(1, 0, 1, "-", "+"),
                     "layer_lobes": [float(a) for a in lobe[1, 0, 1].ravel()] +
                                    [float(a) for a in lobe[1, 1, 0].ravel()]}
    return out


def _conn_quotes(v):
    a, lay = v[0.56], v[0.56]["layer_fwd_rear_-+"]
    lobes = [x for x in v[0.62]["layer_lobes"] if np.isfinite(x)]
    first = max(abs(x) for x in lobes) if lobes else math.nan
    st = {1: "intact", 0: "broken"}
    return [("docs/manifolds.md", f"The rear homoclinic pair `+-` has `split_max` "
                                  f"{_e(a['rear_rear_+-']['split'], 1)}"),
            ("docs/manifolds.md", f"The forward homoclinic `+-` pair coincides over a domain of "
                                  f"length {a['fwd_fwd_+-']['domain']:.2g} (`split_max` "
                                  f"{_e(a['fwd_fwd_+-']['split'])})"),
            ("docs/manifolds.md", f"one layer pair flagged {st.get(lay['status'], lay['status'])} "
                                  f"at `rbar = 0.56` (`split_max` {_e(lay['split'])})"),
            ("docs/manifolds.md", f"coincide over a fundamental domain of length "
                                  f"{lay['domain']:.2g}"),
            ("docs/manifolds.md", f"first lobe area {_e(first)} at 0.62")]


# --------------------------------------------------------------------------- critical point
def _crit_compute(arch):
    from .scenes.homoclinic import critical_point

    r = critical_point(EPS, PI, 19 * PI / 20)
    return {"rbar": float(r["homoclinic_critical_rbar"]),
            "low": float(r["homoclinic_critical_low"]),
            "high": float(r["homoclinic_critical_high"]),
            "scan_rbar": [float(x) for x in r["homoclinic_scan_rbar"]],
            "scan_state": [int(x) for x in r["homoclinic_scan_state"]],
            "evaluations": int(r["homoclinic_evaluations"]),
            "transitions": int(r["homoclinic_transitions"])}


def _crit_quotes(v):
    s = v["scan_rbar"]
    scan = f"{s[0]:.3f}, {s[1]:.3f}, {s[2]:.3f}, ..., {s[-1]:.3f}"
    return [("docs/manifolds.md", f"{v['evaluations']} evaluations): the scan {scan} reads "
                                  f"{', '.join(str(x) for x in v['scan_state'])} ("
                                  + ("one transition" if v["transitions"] == 1 else
                                     f"{v['transitions']} transitions") + ")"),
            ("docs/manifolds.md", f"critical rbar = {v['rbar']:.4f}, bracket [{v['low']:.4f}, "
                                  f"{v['high']:.4f}]")]


def findings(Finding):
    """The findings of this module, built with :class:`tumblerstudy.findings.Finding`."""
    return [
        Finding("manifold_cost", "unstable manifolds of Fig. 3d_manifolds' forward points "
                "(rbar = 0.62, theta = pi, eps = 0.15), arc length 3 per branch: evaluations per "
                "unit length, invariance error, and the error against the tolerances", (), True,
                _cost_compute, _cost_quotes,
                notes="checks 2 significant digits of the errors and the evaluation counts to "
                      "100 (layer) / 1000 (bulk); the seeds' eigenvectors (LAPACK) may differ in "
                      "the last bits between CPUs, far below that"),
        Finding("manifold_limits", "what stops a branch (periods = 40, the branch that crawls "
                "into the other bulk saddle, the join gap past it) and the numbers of the "
                "manifolds figure", (), True, _limits_compute, _limits_quotes,
                notes="periods and counts exactly, lengths to 2 decimals, errors and distances "
                      "to 1-2 significant digits; ~15 s"),
        Finding("connections_pi", "connections output on rbar = 0.56 and 0.62, theta = pi: "
                "the homoclinic and layer pairs the text discusses, the first layer lobe",
                (), False, _conn_compute, _conn_quotes,
                notes="1-2 significant digits of split_max and lobe area, 2 of the domain "
                      "lengths; ~1 min"),
        Finding("homoclinic_critical_19", "homoclinic_critical at eps = 0.15, theta_z = pi, "
                "theta_x = 19 pi / 20 (default knobs): scan, bracket, evaluations", (), False,
                _crit_compute, _crit_quotes,
                notes="the bracket to 4 decimals (the bisection's tol is 2e-3: its ends are "
                      "rbar values it chose, not measured digits), the scan exactly; ~1 min"),
    ]
