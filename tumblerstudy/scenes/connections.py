"""Output ``connections``: heteroclinic/homoclinic connections of hyperbolic points (paper §5.2).

Per grid point (symmetric case ``eps_z == eps_x``; the surface ``rbar``):

1. The hyperbolic period-one points fixed by both rotations (``T_z = theta_z``,
   ``T_x = theta_x``) on the bulk shell and on the layer cap of the invariant surface
   (:func:`tumblerstudy.scenes.fixed_points.constructed_fixed_points` with ``sheet`` 0 / 1,
   classified with the Appendix-C Jacobian).  In each region the one with the larger
   ``x + z`` is ``forward``, the other ``rear`` (the paper's names, Fig. 3d_manifolds).
2. Both branches of ``W^u`` and ``W^s`` of each (:func:`tumblerstudy.manifold`, grown to
   ``arc_length`` per branch; ``alpha_bulk`` / ``alpha_layer`` the first segment).
3. For every ordered pair (source, target) in a region (``source == target``: homoclinic)
   and every branch of ``W^u(source)`` and of ``W^s(target)``:
   :func:`tumblerstudy.dynamics.connections.splitting`: the approach distance, the
   splitting over a fundamental domain (least and largest distance of ``W^u`` from
   ``W^s``), the status (1 intact, 0 broken, -1 the branches do not approach within the
   grown length, -2 no such point, -3 they approach within capture but no fundamental
   domain fits on the grown part: no verdict), the intersection angle and the first lobe's area
   where they cross.

"Intact to the map's accuracy": ``split_max <= intact_factor * accuracy``, with
``accuracy`` the local invariance error of the two manifolds on the fundamental domain (the
distance of ``Phi(W)`` from ``W``): a coincidence cannot be resolved below it, and a real
splitting does not shrink when the grower's tolerances do (``tests/test_connections.py``).  The paper's claim (§5.2, Fig. barriers): connections
persist in the bulk and break in the layer, for ``theta_z = theta_x = pi`` (heteroclinic)
and ``theta_x = 19 pi / 20`` (homoclinic).  ``studies/connections.toml`` sweeps it.

Non-symmetric case: no invariant surfaces, nothing computed (status -2, NaN).
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics.fp_search import hyperbolic_points  # noqa: F401  (re-exported)
from .base import Knob, Output, Variable, all_methods, register_output, resolve_method

REGIONS = ("bulk", "layer")
ROLES = ("forward", "rear")
BRANCHES = ("+", "-")
DIMS = ("region", "source", "target", "branch_u", "branch_s")
SHAPE = (2, 2, 2, 2, 2)


def _branch(ds, br):
    n = int(ds.n_vertices.sel(branch=br))
    b = ds.sel(branch=br)
    return b.position.values[:n], b.arc_length.values[:n], b.period.values[:n]


def _compute(params, knobs, method):
    resolve_method(method, "connections")          # the registry's refusal, if any
    from ..dynamics import surface as S
    from ..dynamics.connections import ABSENT, splitting
    from ..dynamics.grow import GrowthStoppedWarning
    from ..dynamics.manifolds import _maps, manifold
    from ..protocol import Protocol
    import warnings

    ez, ex = float(params["eps_z"]), float(params["eps_x"])
    tz, tx = float(params["theta_z"]), float(params["theta_x"])
    rbar = float(params["rbar"])
    nan = math.nan
    out = {k: np.full(SHAPE, nan) for k in ("connection_approach", "connection_split_min",
                                             "connection_split_max", "connection_accuracy",
                                             "connection_angle",
                                             "connection_lobe_area", "connection_domain_length")}
    out["connection_status"] = np.full(SHAPE, ABSENT, np.int8)
    out["connection_point"] = np.full((2, 2, 3), nan)
    out["connection_lambda_u"] = np.full((2, 2), nan)
    out["connection_invariance_error"] = np.full((2, 2), nan)
    for r in REGIONS:
        out[f"n_connections_intact_{r}"] = np.float64(nan)
        out[f"n_connections_broken_{r}"] = np.float64(nan)
    if ez != ex or tz == 0.0 or tx == 0.0 or not (ez < rbar <= 1.0):
        return out
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prot = Protocol(ez, ex, tz, tx)
    pts = hyperbolic_points(ez, tz, tx, rbar)
    grow = dict(periods=knobs["periods"], arc_length=knobs["arc_length"], dmax=knobs["dmax"],
                chord_tol=knobs["chord_tol"])
    Wu, Ws, info = {}, {}, {}
    for (reg, role), X in pts.items():
        alpha = knobs["alpha_bulk"] if reg == 0 else knobs["alpha_layer"]
        try:
            with warnings.catch_warnings():
                # a branch along a connection crawls to the other saddle and stops at a
                # limit (stopped_by); that is what this output measures, not a failure
                warnings.simplefilter("ignore", GrowthStoppedWarning)
                u = manifold(X, prot, "unstable", alpha=alpha, **grow)
                s = manifold(X, prot, "stable", alpha=alpha, **grow)
        except ValueError:
            continue
        Wu[reg, role], Ws[reg, role] = u, s
        info[reg, role] = (X, u.attrs["map_step"])
        out["connection_point"][reg, role] = u.attrs["fixed_point"]
        out["connection_lambda_u"][reg, role] = u.attrs["lambda_u"]
        out["connection_invariance_error"][reg, role] = float(
            max(u.invariance_error.max(), s.invariance_error.max()))
    fwd, inv = _maps(prot)

    def project(P):
        return S.project(P, rbar, ez)

    def normal(P):
        g = np.array([S._label_grad(p[0], p[1], p[2], ez) for p in P])
        return g / np.linalg.norm(g, axis=1)[:, None]

    for reg in (0, 1):
        intact = broken = 0
        for a in (0, 1):
            for b in (0, 1):
                if (reg, a) not in Wu or (reg, b) not in Ws:
                    continue
                A, step = info[reg, a]
                B = info[reg, b][0]
                for iu, bu in enumerate(BRANCHES):
                    P, su, lu = _branch(Wu[reg, a], bu)
                    for js, bs in enumerate(BRANCHES):
                        Q, _, ls = _branch(Ws[reg, b], bs)
                        r = splitting(P, su, Q, A, B, lambda q: fwd(q, step),
                                      lambda q: inv(q, info[reg, b][1]), project, normal,
                                      lev_u=lu, lev_s=ls,
                                      exclude=knobs["exclude"], capture=knobs["capture"],
                                      intact_factor=knobs["intact_factor"])
                        k = (reg, a, b, iu, js)
                        out["connection_status"][k] = r["status"]
                        for name in ("approach", "split_min", "split_max", "accuracy", "angle",
                                     "lobe_area", "domain_length"):
                            out[f"connection_{name}"][k] = r[name]
                        intact += r["status"] == 1
                        broken += r["status"] == 0
        if any(key[0] == reg for key in Wu):
            out[f"n_connections_intact_{REGIONS[reg]}"] = np.float64(intact)
            out[f"n_connections_broken_{REGIONS[reg]}"] = np.float64(broken)
    return out


def _variables():
    V = Variable
    d = DIMS
    vs = [
        V("connection_status", "connection W^u(source) -> W^s(target)", "1",
          "1 intact (coincide to the manifolds' accuracy over a fundamental domain), 0 broken "
          "(split: transverse tangle or miss), -1 the branches do not come within capture of "
          "each other in the grown lengths, -2 no such point or not computed (non-symmetric), "
          "-3 they approach within capture but no fundamental domain fits on the grown part "
          "of W^u (no verdict; grow longer)",
          dims=d, dtype="i1", fill_value=-2,
          flags={-3: "no_verdict", -2: "no_point", -1: "no_approach", 0: "broken", 1: "intact"}),
        V("connection_approach", "least W^u-W^s distance", "1",
          "over the vertices of W^u outside the exclude balls around source and target", dims=d),
        V("connection_split_min", "least W^u-W^s distance on the domain", "1",
          "domain [q0, Phi(q0)) of W^u from its first vertex within capture of W^s", dims=d),
        V("connection_split_max", "splitting distance (largest)", "1",
          "~ the manifolds' accuracy where the connection is intact; the lobe height where "
          "broken", dims=d),
        V("connection_accuracy", "manifold accuracy on the domain", "1",
          "largest distance of Phi (Phi^-1) of the domain's segment midpoints from W^u (W^s)",
          dims=d),
        V("connection_angle", "angle of the first transverse intersection", "radian",
          "between the tangents of W^u and W^s at the first sign change of the signed "
          "distance in the domain; NaN where intact or no crossing", dims=d),
        V("connection_lobe_area", "area of the first lobe", "1",
          "enclosed by W^u and W^s between the first two intersections (vector area of the "
          "loop); NaN where intact or fewer than two crossings", dims=d),
        V("connection_domain_length", "arc length of the fundamental domain used", "1", "",
          dims=d),
        V("connection_point", "hyperbolic point (x, y, z)", "1",
          "forward = larger x + z; NaN where absent", dims=("region", "role", "coord")),
        V("connection_lambda_u", "unstable eigenvalue of the point", "1",
          "Appendix-C FD Jacobian", dims=("region", "role")),
        V("connection_invariance_error", "manifold invariance error",
          "1", "max over W^u, W^s and branches of the distance of Phi(W) from W (chord "
          "midpoints of the polyline W mapped once)",
          dims=("region", "role")),
    ]
    for r in REGIONS:
        vs.append(V(f"n_connections_intact_{r}", f"intact connections in the {r}", "1",
                    "count of status 1 over pairs and branches; NaN where not computed"))
        vs.append(V(f"n_connections_broken_{r}", f"broken connections in the {r}", "1",
                    "count of status 0 over pairs and branches"))
    return tuple(vs)


def _coords(knobs):
    lab = lambda v, n: (np.array(v), {"long_name": n, "units": "1"})  # noqa: E731
    return {"region": lab(list(REGIONS), "region of the hyperbolic points"),
            "source": lab(list(ROLES), "point whose W^u is followed"),
            "target": lab(list(ROLES), "point whose W^s is followed"),
            "role": lab(list(ROLES), "hyperbolic point"),
            "branch_u": lab(list(BRANCHES), "branch of W^u (sign along the eigenvector)"),
            "branch_s": lab(list(BRANCHES), "branch of W^s"),
            "coord": lab(["x", "y", "z"], "coordinate")}


CONNECTIONS = register_output(Output(
    name="connections",
    description="Heteroclinic/homoclinic connections of the hyperbolic points on the invariant "
                "surface rbar (paper section 5.2): splitting, angle, lobe area, intact flag.",
    depends_on=("eps_z", "eps_x", "theta_z", "theta_x", "rbar"),
    knobs=(
        Knob("arc_length", 5.0, float, min=0.05, max=100.0, doc="arc length grown per branch"),
        Knob("periods", 300, int, min=1, max=100_000,
             doc="most periods a manifold vertex is iterated"),
        Knob("alpha_bulk", 1e-4, float, min=1e-9, max=1e-2, doc="first segment, bulk points"),
        Knob("alpha_layer", 1e-6, float, min=1e-9, max=1e-2, doc="first segment, layer points"),
        Knob("dmax", 0.01, float, min=1e-4, max=0.2, doc="longest manifold segment"),
        Knob("chord_tol", 1e-5, float, min=1e-9, max=1e-2, doc="polyline chord tolerance"),
        Knob("exclude", 0.05, float, min=0.0, max=0.5,
             doc="radius around the points left out of the approach search"),
        Knob("capture", 0.02, float, min=1e-6, max=0.5,
             doc="W^u counts as approaching W^s within this distance"),
        Knob("intact_factor", 10.0, float, min=1.0, max=1e6,
             doc="intact if split_max <= this * the local accuracy of the manifolds"),
    ),
    kernel="exact_map",
    methods=all_methods("connections"),
    variables=_variables(),
    extra_dims=lambda knobs: {"region": 2, "source": 2, "target": 2, "branch_u": 2,
                              "branch_s": 2, "role": 2, "coord": 3},
    extra_coords=_coords,
    cost=lambda knobs, method: 8.0 * knobs["arc_length"],
    cost_unit="manifold-arc",
    seconds_per_unit=0.04,  # benchmarks/bench_plan.py: 0.66 s at arc 2 (default), 0.26 s at 0.5
    compute=_compute,
    # 3: the manifolds refine chords across the crease and report the invariance error of
    # the chord midpoints as they are (tumblerstudy.dynamics.grow.invariance_error)
    version="3",
))
