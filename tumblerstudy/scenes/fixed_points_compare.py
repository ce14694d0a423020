"""``tumblerstudy compare`` hook of the ``fixed_points`` output: counts, positions and stability types of the period-one points against the paper's construction (§4.1-4.2).

Registered with :func:`tumblerstudy.scenes.comparing.register_comparison` (the engine's
``study/compare.py`` names no output); moved here unchanged from ``study/compare.py``.
"""

from __future__ import annotations

import numpy as np

from .comparing import Comparison, register_comparison
from .comparing import AGREE_ATTRS, rows_for, set_variable


def _compare_fixed_points(ds, rows, position_tol):
    import xarray as xr

    if "n_fixed_points" not in ds or "n_fixed_points_analytic" not in ds:
        return
    num = ds["n_fixed_points"]
    an = ds["n_fixed_points_analytic"]
    proven = ds["fixed_points_analytic_proven"] == 1 if "fixed_points_analytic_proven" in ds \
        else xr.ones_like(num, dtype=bool)
    sym = ds["eps_z"] == ds["eps_x"]
    sym = xr.broadcast(sym, num)[0]
    comparable = np.isfinite(num) & np.isfinite(an)
    for label, n in (("fixed_points", num),
                     ("fixed_points_all",
                      num + ds["n_fixed_points_resonant"] if "n_fixed_points_resonant" in ds
                      else None)):
        if n is None:
            continue
        eq = comparable & (n == an)
        agree = xr.where(comparable, xr.where(eq, 1, 0), -1).astype(np.int8)
        vname = "fixed_points_count_agree" if label == "fixed_points" else \
            "fixed_points_all_count_agree"
        what = ("n_fixed_points" if label == "fixed_points"
                else "n_fixed_points + n_fixed_points_resonant")
        set_variable(ds, vname, agree, dict(AGREE_ATTRS, long_name=f"{what} equals n_fixed_points_analytic",
                                    description="-1 where either is NaN (non-symmetric case: "
                                                "no analytic result; zero angle: continuum)"))
        extra = "" if label == "fixed_points" else \
            " (resonant points T = theta/k fixed by both rotations are not in the count)"
        cats = [
            ("agree, symmetric, bowls valid (proven)", eq & proven, "agree"),
            ("agree, bowls invalid", eq & ~proven & sym, "agree"),
            ("DISAGREE, symmetric, bowls valid (proven)" + extra, comparable & ~eq & proven,
             "differ"),
            ("disagree, bowls invalid (formula outside its domain)" + extra,
             comparable & ~eq & ~proven & sym, "differ"),
            ("non-symmetric: the paper has no result", ~sym & np.isfinite(num), "uncovered"),
            ("numeric undefined (the fixed set is a continuum)", ~np.isfinite(num), "info"),
        ]
        rows += rows_for(ds, label, agree, cats)
        if label == "fixed_points" and "fixed_points_position_error" in ds:
            pe = ds["fixed_points_position_error"]
            okp = eq & np.isfinite(pe)
            bad = okp & (pe > position_tol)
            tangent = (ds["fixed_point_kind_analytic"] == 3).any("analytic_fixed_point") \
                if "fixed_point_kind_analytic" in ds else xr.zeros_like(bad)
            rows += rows_for(ds, "fixed_point_positions", pe, [
                (f"positions within {position_tol:g}", okp & ~bad, "agree"),
                (f"positions off by more than {position_tol:g}", bad & ~tangent, "differ"),
                (f"positions off by more than {position_tol:g} on a tangent shell (double "
                 "root: the numeric position is resolved only to ~sqrt(round-off))",
                 bad & tangent, "differ"),
            ])
    if "fixed_point_kind_analytic" in ds and "n_fixed_points_hyperbolic" in ds:
        # stability types: numeric FD-Jacobian counts vs the paper's xz-sign rule
        ka = ds["fixed_point_kind_analytic"]
        same = comparable & (num == an)
        for kind, code in (("hyperbolic", 1), ("elliptic", 2), ("parabolic", 3)):
            same = same & (ds[f"n_fixed_points_{kind}"] == (ka == code).sum("analytic_fixed_point"))
        tag = xr.where(comparable & (num == an), xr.where(same, 1, 0), -1).astype(np.int8)
        set_variable(ds, "fixed_points_types_agree", tag,
             dict(AGREE_ATTRS, long_name="numeric stability types match the analytic ones",
                  description="hyperbolic, elliptic and parabolic counts equal where the total "
                              "counts agree; -1 where not comparable"))
        unres = ds["n_fixed_points_unresolved"] > 0 if "n_fixed_points_unresolved" in ds \
            else xr.zeros_like(tag, dtype=bool)
        rows += rows_for(ds, "fixed_point_types", tag, [
            ("types agree (where counts agree)", tag == 1, "agree"),
            ("types differ (FD-Jacobian vs xz-sign rule)", (tag == 0) & ~unres, "differ"),
            ("types unresolved (FD Jacobian fails the volume check near an interface)",
             (tag == 0) & unres, "differ"),
        ])
    if "n_fixed_points_other" in ds:
        oth = ds["n_fixed_points_other"]
        rows += rows_for(ds, "other_fixed_points (lower bound)", oth, [
            ("none found", oth == 0, "info"),
            ("found (not of the constructed type; the paper leaves them aside)", oth > 0, "info"),
        ])


register_comparison(Comparison("fixed_points", "fixed_points", _compare_fixed_points, "position_tol",
                               1e-9, order=20))
