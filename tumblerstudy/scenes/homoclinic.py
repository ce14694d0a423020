"""Output ``homoclinic_critical``: where along the hyperbolic period-one curve the bulk
homoclinic connection ceases to exist (the open question at the end of paper §5).

Per ``(eps, theta_z, theta_x)`` (symmetric case): the normally hyperbolic period-one curve
pierces the surfaces ``rbar`` in ``(sqrt(max(c1, c3)), sqrt(upper))`` (§4.2,
:func:`tumblerstudy.analytic.shell_bounds`).  On ``scan`` surfaces evenly inside that window
the ``connections`` output (:mod:`.connections`, its knobs ``arc_length``, ``periods``,
``capture``, ``intact_factor``; the others at their defaults) says whether a bulk homoclinic
connection exists: some pair ``W^u(P) -> W^s(P)`` of a bulk hyperbolic point ``P`` (either
role, any branches) has status 1 (intact to the manifolds' accuracy).  The first scan
interval where it goes from existing to not is bisected in ``rbar`` down to ``tol``.

``homoclinic_critical_rbar`` is the middle of the final bracket
``[homoclinic_critical_low, homoclinic_critical_high]`` (the last surface with, the first
without); NaN where no scan surface has a connection, the window's top where every one has.
``homoclinic_scan_*`` keep the scan (1 exists, 0 broken, -1 no bulk homoclinic pair
resolved: the predicate counts it as "does not exist"), ``homoclinic_transitions`` the
number of changes along it (more than one: the critical point is not unique and the output
gives the lowest).
"""

from __future__ import annotations

import math

import numpy as np

from .base import Knob, Output, Variable, all_methods, register_output, resolve_method

PASS = ("arc_length", "periods", "capture", "intact_factor")


def homoclinic_state(status):
    """1 / 0 / -1 from a ``connection_status`` array ``(region, source, target, bu, bs)``."""
    st = np.asarray(status)
    hom = np.concatenate([st[0, a, a].ravel() for a in (0, 1)])
    if np.any(hom == 1):
        return 1
    if np.any(hom == 0):
        return 0
    return -1


def critical_point(eps, theta_z, theta_x, tol=2e-3, scan=8, conn_knobs=None):
    """``dict`` of the output's values (see the module docstring)."""
    from .. import analytic
    from .base import get_output

    conn = get_output("connections")
    knobs = conn.validate_knobs(dict(conn_knobs or {}))
    lo2, up2 = (float(v) for v in analytic.shell_bounds(eps, theta_z, theta_x))
    out = {"homoclinic_critical_rbar": np.float64(np.nan),
           "homoclinic_critical_low": np.float64(np.nan),
           "homoclinic_critical_high": np.float64(np.nan),
           "homoclinic_scan_rbar": np.full(scan, np.nan),
           "homoclinic_scan_state": np.full(scan, -2, np.int64),
           "homoclinic_transitions": np.int64(-1),
           "homoclinic_evaluations": np.int64(0)}
    if not (0.0 <= lo2 < up2) or not math.isfinite(up2):
        return out
    a, b = math.sqrt(lo2), min(math.sqrt(up2), 1.0)
    a = max(a, eps)
    count = [0]

    def state(rb):
        count[0] += 1
        r = conn.run_point({"eps_z": eps, "eps_x": eps, "theta_z": theta_z, "theta_x": theta_x,
                            "rbar": rb}, knobs, {"kind": "exact"})
        return homoclinic_state(r["connection_status"])

    rs = a + (b - a) * (np.arange(scan) + 0.5) / scan
    st = np.array([state(float(x)) for x in rs], np.int64)
    out["homoclinic_scan_rbar"], out["homoclinic_scan_state"] = rs, st
    ex = st == 1
    out["homoclinic_transitions"] = np.int64(np.count_nonzero(ex[1:] != ex[:-1]))
    if not ex.any():
        out["homoclinic_evaluations"] = np.int64(count[0])
        return out
    first = int(np.argmax(ex))
    drop = [i for i in range(first + 1, scan) if not ex[i]]
    if not drop:
        lo, hi = float(rs[-1]), b
    else:
        lo, hi = float(rs[drop[0] - 1]), float(rs[drop[0]])
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            if state(mid) == 1:
                lo = mid
            else:
                hi = mid
    out.update({"homoclinic_critical_rbar": np.float64(0.5 * (lo + hi)),
                "homoclinic_critical_low": np.float64(lo),
                "homoclinic_critical_high": np.float64(hi),
                "homoclinic_evaluations": np.int64(count[0])})
    return out


def _compute(params, knobs, method):
    resolve_method(method, "homoclinic_critical")          # the registry's refusal, if any
    ez, ex = float(params["eps_z"]), float(params["eps_x"])
    if ez != ex:
        raise ValueError(f"homoclinic_critical: symmetric case only (eps_z == eps_x), got "
                         f"eps_z={ez:g}, eps_x={ex:g}")
    return critical_point(ez, float(params["theta_z"]), float(params["theta_x"]), knobs["tol"],
                          knobs["scan"], {k: knobs[k] for k in PASS})


V = Variable
HOMOCLINIC = register_output(Output(
    name="homoclinic_critical",
    description="Critical rbar along the normally hyperbolic period-one curve above which the "
                "bulk homoclinic connection is broken (bisection on the connections output).",
    depends_on=("eps_z", "eps_x", "theta_z", "theta_x"),
    knobs=(
        Knob("tol", 2e-3, float, min=1e-5, max=0.1, doc="width of the final rbar bracket"),
        Knob("scan", 8, int, min=2, max=64, doc="surfaces scanned across the window"),
        Knob("arc_length", 5.0, float, min=0.05, max=100.0, doc="connections: arc per branch"),
        Knob("periods", 300, int, min=1, max=100_000, doc="connections: periods per vertex"),
        Knob("capture", 0.02, float, min=1e-6, max=0.5, doc="connections: approach distance"),
        Knob("intact_factor", 10.0, float, min=1.0, max=1e6,
             doc="connections: intact if split_max <= this * accuracy"),
    ),
    kernel="exact_map",
    methods=all_methods("homoclinic_critical"),
    variables=(
        V("homoclinic_critical_rbar", "critical rbar of the bulk homoclinic connection", "1",
          "middle of [homoclinic_critical_low, homoclinic_critical_high]; NaN where no scanned "
          "surface has a bulk homoclinic connection"),
        V("homoclinic_critical_low", "last rbar with intact connection", "1",
          "lower end of the bisection bracket"),
        V("homoclinic_critical_high", "first rbar without one", "1",
          "upper end of the bracket (the window's top where every scanned surface has one)"),
        V("homoclinic_scan_rbar", "scanned surfaces", "1",
          "evenly inside (sqrt(max(c1, c3)), sqrt(upper)) of paper 4.2",
          dims=("homoclinic_scan",)),
        V("homoclinic_scan_state", "homoclinic connection per scanned rbar", "1",
          "1 some bulk pair W^u(P) -> W^s(P) intact, 0 broken, -1 none resolved, -2 no window",
          dims=("homoclinic_scan",), dtype="i8", fill_value=-2,
          flags={-2: "no_window", -1: "none_resolved", 0: "broken", 1: "intact"}),
        V("homoclinic_transitions", "changes of existence along the scan", "1",
          "1 for a single critical point; more: the lowest is reported", dtype="i8"),
        V("homoclinic_evaluations", "connections evaluations", "1", "scan + bisection",
          dtype="i8"),
    ),
    extra_dims=lambda knobs: {"homoclinic_scan": knobs["scan"]},
    extra_coords=lambda knobs: {"homoclinic_scan": (np.arange(knobs["scan"]),
                                                    {"long_name": "scan index", "units": "1"})},
    # scan + ~log2(window / scan / tol) bisections, each one connections point
    cost=lambda knobs, method: float((knobs["scan"] + max(1.0, math.log2(
        0.1 / knobs["scan"] / knobs["tol"]))) * 8.0 * knobs["arc_length"]),
    cost_unit="manifold-arc",
    seconds_per_unit=0.04,
    compute=_compute,
    version="1",
))
