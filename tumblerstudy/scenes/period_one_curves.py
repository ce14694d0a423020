"""The ``period_one_curves`` output: the period-one curves Upsilon of paper §4.1.

The algorithm (analytic surfaces, their intersections refined onto the zero set, the
continuation through the bands, the type by rule and by Jacobian, the residual against
the exact map) is :mod:`tumblerstudy.dynamics.period_one`; this module stores its result
in fixed-size, NaN-padded variables.
"""

from __future__ import annotations

import numpy as np

from ..dynamics.period_one import (REGIONS, TYPES, Curve, PeriodOneCurves,  # noqa: F401
                                   period_one_curves)

# --------------------------------------------------------------------------- output
from .base import Knob, Output, Variable, all_methods, register_output  # noqa: E402
from .poincare import COORD_ATTRS, COORD_LABELS  # noqa: E402  (the same coord dimension)


def _compute(params, knobs, method):
    p = (params["eps_z"], params["eps_x"], params["theta_z"], params["theta_x"])
    r = period_one_curves(p, resolution=knobs["resolution"], vertices=knobs["vertices"],
                          parabolic_tol=knobs["parabolic_tol"])
    mc, nv = knobs["max_curves"], knobs["vertices"]
    pos = np.full((mc, nv, 3), np.nan)
    trace = np.full((mc, nv), np.nan)
    region = np.zeros(mc, np.int8)
    trule = np.zeros(mc, np.int8)
    tjac = np.zeros(mc, np.int8)
    resid = np.full(mc, np.nan)
    curves = sorted(r.curves, key=lambda c: (REGIONS.index(c.region), c.points[0, 0], c.points[0, 2]))
    if len(curves) > mc:
        raise ValueError(f"period_one_curves: {len(curves)} polylines exceed max_curves = {mc}")
    for i, c in enumerate(curves):
        m = len(c.points)
        pos[i, :m] = c.points
        trace[i, :m] = c.trace
        region[i] = REGIONS.index(c.region) + 1
        trule[i] = TYPES.index(c.type_rule)
        tjac[i] = TYPES.index(c.type_jacobian)
        resid[i] = c.residual
    return {"p1_curve_position": pos, "p1_curve_trace": trace, "p1_curve_region": region,
            "p1_curve_type": trule, "p1_curve_type_jacobian": tjac, "p1_curve_residual": resid,
            "n_p1_curves": np.array(len(curves), dtype=np.int32)}


_TYPE_FLAGS = {0: "undetermined", 1: "normally_hyperbolic", 2: "normally_elliptic", 3: "parabolic"}
_TYPE_DOC = "0 none/undetermined, 1 normally hyperbolic, 2 normally elliptic, 3 parabolic"
_REGION_DOC = ("0 unused slot, 1 bulk (Sigma_1 ∩ Sigma_2), 2 layer (cap ∩ cap), 3 bulk of z and "
               "layer of x (Sigma_1 ∩ cap_2), 4 layer of z and bulk of x (cap_1 ∩ Sigma_2)")


PERIOD_ONE_CURVES = register_output(Output(
    name="period_one_curves",
    description="Period-one curves Upsilon of §4.1 (Fig. p1_curv_exmpl): intersections of the "
                "bowls and caps, as ordered polylines with their type, checked against Phi "
                "(the exact map whatever the study's [method]: the method does not enter).",
    depends_on=("eps_z", "eps_x", "theta_z", "theta_x"),
    knobs=(
        Knob("resolution", 401, int, min=21, max=4001, doc="contour grid points per axis"),
        Knob("vertices", 100, int, min=3, max=10_000, doc="vertices per polyline (arc-length "
             "resampled, each refined onto the curve)"),
        Knob("max_curves", 24, int, min=1, max=1000, doc="length of the curve dimension"),
        Knob("parabolic_tol", 1e-3, float, min=0.0, max=0.5,
             doc="| |lambda_2 + lambda_3| - 2 | below this: parabolic"),
    ),
    kernel="exact_map",
    methods=all_methods(),  # the method does not enter; accepted so studies can mix outputs
    variables=(
        Variable("p1_curve_position", "vertices of the period-one curves", "1",
                 "ordered (x, y, z) vertices of each polyline; NaN padded",
                 dims=("curve", "vertex", "coord")),
        Variable("p1_curve_trace", "Jacobian trace lambda_2 + lambda_3", "1",
                 "sum of the eigenvalues other than the one closest to 1 (Appendix C, h = 1e-6); "
                 "NaN where the stencil would cross an interface", dims=("curve", "vertex")),
        Variable("p1_curve_region", "which surfaces intersect", "1", _REGION_DOC, dims=("curve",),
                 dtype="i1", flags={0: "unused", 1: "bulk", 2: "layer", 3: "bulk_z_layer_x",
                                    4: "layer_z_bulk_x"}),
        Variable("p1_curve_type", "type by the xz sign rule of §4.1", "1", _TYPE_DOC,
                 dims=("curve",), dtype="i1", flags=_TYPE_FLAGS),
        Variable("p1_curve_type_jacobian", "type from the Jacobian eigenvalues", "1", _TYPE_DOC,
                 dims=("curve",), dtype="i1", flags=_TYPE_FLAGS),
        Variable("p1_curve_residual", "max |Phi X - X| on the polyline", "1",
                 "check of the analytic curves against the exact map", dims=("curve",)),
        Variable("n_p1_curves", "number of polylines", "1", "curves are split at xz = 0",
                 dtype="i4"),
    ),
    extra_dims=lambda knobs: {"curve": knobs["max_curves"], "vertex": knobs["vertices"],
                              "coord": 3},
    extra_coords=lambda knobs: {
        "curve": (np.arange(knobs["max_curves"]), {"long_name": "polyline slot", "units": "1"}),
        "vertex": (np.arange(knobs["vertices"]), {"long_name": "vertex index along the polyline",
                                                  "units": "1"}),
        "coord": (np.array(COORD_LABELS), COORD_ATTRS)},
    # the grid scan (4 res^2) and resampling, plus the continuation along the curves, which
    # dominates and hardly depends on the knobs (bench_plan: 0.4-0.65 s per point at res
    # 101..401, eps 0.15-0.2, theta 0.8-1.1 pi; ~2.5e6 evaluations at 2e-7 s)
    cost=lambda knobs, method: float(4 * knobs["resolution"] ** 2 + 40 * knobs["vertices"]
                                     + 2.5e6),
    cost_unit="surface evaluations",
    seconds_per_unit=2e-7,
    compute=_compute,
    version="1",
))
