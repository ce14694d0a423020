"""Period-one points on the whole invariant surface (bulk shell and layer cap), symmetric case.

The invariant surface ``rbar`` of the symmetric case (:mod:`tumblerstudy.dynamics.surface`)
is two graphs over one disk: the bulk shell (sheet 0) and the cap through the flowing layer
(sheet 1).  On each sheet both searches of :mod:`tumblerstudy.dynamics.fp_search` run: the period equations
(points fixed by both rotations, ``k, m <= kmax``) and the multi-start Gauss-Newton on
``Phi(X) - X`` (other period-one points, a lower bound).  Every point found is classified
with the Appendix-C Jacobian (:func:`tumblerstudy.dynamics.classify.classify`), which also gives its three
eigenvalues.  The paper constructs only the bulk points (§4.2) and draws the manifolds of the
two hyperbolic points in the layer of ``rbar = 0.62`` (Fig. 3d_manifolds a, b); this is the
search that finds them.
"""

from __future__ import annotations

import numpy as np

from ..dynamics.classify import KIND_HYPERBOLIC, classify
from ..dynamics.fp_search import ContinuumError, constructed_fixed_points, other_fixed_points

#: ``surface_fixed_point_origin`` codes.
ORIGIN_NONE, ORIGIN_CONSTRUCTED, ORIGIN_RESONANT, ORIGIN_OTHER = -1, 0, 1, 2
REGION_NONE, REGION_BULK, REGION_LAYER = -1, 0, 1


def surface_fixed_points(eps, theta_z, theta_x, rbar, *, n_seeds=24, n_seeds_other=40, kmax=4,
                         period_tol=1e-13, map_tol=1e-12, verify_tol=1e-10, dedupe_tol=1e-6,
                         jacobian_h=1e-6, parabolic_tol=1e-6, method=None):
    """All period-one points found on the invariant surface ``rbar`` (``eps_z = eps_x = eps``).

    Returns a dict of arrays over the points (sorted by region, then ``x``, then ``z``):
    ``points (n, 3)``, ``region`` (0 bulk, 1 layer), ``origin`` (0 fixed by both rotations
    with ``k = m = 1``, 1 resonant ``(k, m) != (1, 1)``, 2 fixed by ``Phi`` only),
    ``kind`` (:data:`tumblerstudy.dynamics.classify.KIND_*`), ``eigenvalues (n, 3)`` complex, ``residual`` (``|Phi X - X|``),
    ``jacobian (n, 3, 3)``.  Raises :class:`ContinuumError` where the fixed set is a continuum.
    """
    pts, region, origin, resid = [], [], [], []
    for sheet in (0, 1):
        found = constructed_fixed_points(eps, eps, theta_z, theta_x, rbar, n_seeds=n_seeds,
                                         kmax=kmax, period_tol=period_tol,
                                         verify_tol=verify_tol, dedupe_tol=dedupe_tol,
                                         sheet=sheet)
        for d in found:
            pts.append((d["x"], d["y"], d["z"]))
            region.append(sheet)
            origin.append(ORIGIN_CONSTRUCTED if (d["k"], d["m"]) == (1, 1) else ORIGIN_RESONANT)
            resid.append(d["residual_map"])
        other, _again = other_fixed_points(eps, eps, theta_z, theta_x, rbar,
                                           n_seeds_other=n_seeds_other, map_tol=map_tol,
                                           verify_tol=verify_tol, dedupe_tol=dedupe_tol,
                                           sheet=sheet)
        for d in other:
            pts.append((d["x"], d["y"], d["z"]))
            region.append(sheet)
            origin.append(ORIGIN_OTHER)
            resid.append(d["residual_map"])
    P = np.array(pts, float).reshape(-1, 3)
    region = np.array(region, int)
    origin = np.array(origin, int)
    resid = np.array(resid, float)
    order = np.lexsort((P[:, 2], P[:, 0], region)) if len(P) else np.arange(0)
    P, region, origin, resid = P[order], region[order], origin[order], resid[order]
    cl = classify(P, eps, eps, theta_z, theta_x, h=jacobian_h, parabolic_tol=parabolic_tol,
                  method=method)
    return dict(points=P, region=region, origin=origin, kind=cl["kind"],
                eigenvalues=cl["eigenvalues"], residual=resid, jacobian=cl["jacobian"],
                det_error=cl["det_error"])


def surface_outputs(params, knobs, meth):
    """The ``surface_*`` variables of ``fixed_points`` for one grid point."""
    ez, ex = float(params["eps_z"]), float(params["eps_x"])
    tz, tx = float(params["theta_z"]), float(params["theta_x"])
    rbar = float(params["rbar"])
    n = int(knobs["max_surface_fixed_points"])
    nan = np.nan
    out = {}
    res = None
    if ez == ex and tz != 0.0 and tx != 0.0 and knobs["search_surface"]:
        try:
            res = surface_fixed_points(ez, tz, tx, rbar, n_seeds=knobs["n_seeds"],
                                       n_seeds_other=knobs["n_seeds_other"], kmax=knobs["kmax"],
                                       period_tol=knobs["period_tol"], map_tol=knobs["map_tol"],
                                       verify_tol=knobs["verify_tol"],
                                       dedupe_tol=knobs["dedupe_tol"],
                                       jacobian_h=knobs["jacobian_h"],
                                       parabolic_tol=knobs["parabolic_tol"], method=meth)
        except ContinuumError:
            res = None
    if res is None:
        for v in ("n_surface_fixed_points", "n_surface_fixed_points_layer",
                  "n_surface_hyperbolic_points_bulk", "n_surface_hyperbolic_points_layer"):
            out[v] = np.float64(nan)
        P = np.empty((0, 3))
        reg = orig = kind = np.empty(0, int)
        eig = np.empty((0, 3), complex)
        resid = np.empty(0)
    else:
        P, reg, orig, kind = res["points"], res["region"], res["origin"], res["kind"]
        eig, resid = res["eigenvalues"], res["residual"]
        hyp = kind == KIND_HYPERBOLIC
        out["n_surface_fixed_points"] = np.float64(len(P))
        out["n_surface_fixed_points_layer"] = np.float64((reg == REGION_LAYER).sum())
        out["n_surface_hyperbolic_points_bulk"] = np.float64((hyp & (reg == REGION_BULK)).sum())
        out["n_surface_hyperbolic_points_layer"] = np.float64((hyp & (reg == REGION_LAYER)).sum())
    m = min(len(P), n)
    out["n_surface_fixed_points_stored"] = np.float64(nan if res is None else m)
    out["surface_fixed_points_truncated"] = np.int8(0 if res is None else int(len(P) > n))

    def pad(v, fill, dtype):
        a = np.full(n, fill, dtype=dtype)
        a[:m] = np.asarray(v)[:m]
        return a

    for i, c in enumerate("xyz"):
        out[f"surface_fixed_point_{c}"] = pad(P[:, i], nan, float)
    out["surface_fixed_point_region"] = pad(reg, REGION_NONE, np.int8)
    out["surface_fixed_point_origin"] = pad(orig, ORIGIN_NONE, np.int8)
    out["surface_fixed_point_kind"] = pad(kind, 0, np.int8)
    out["surface_fixed_point_residual"] = pad(resid, nan, float)
    er = np.full((n, 3), nan)
    ei = np.full((n, 3), nan)
    er[:m] = eig[:m].real
    ei[:m] = eig[:m].imag
    out["surface_fixed_point_eigenvalue_re"] = er
    out["surface_fixed_point_eigenvalue_im"] = ei
    return out


def surface_variables(Variable, kind_doc, kind_flags=None):
    V = Variable
    sp = ("surface_fixed_point",)
    se = ("surface_fixed_point", "eigenvalue")
    vs = [
        V("n_surface_fixed_points", "period-one points on the surface", "1",
          "bulk shell and layer cap of the surface rbar (symmetric case eps_z = eps_x; NaN "
          "otherwise or where the fixed set is a continuum): the period-equation points (any "
          "k, m <= kmax) and the other points of the Phi search (a lower bound)"),
        V("n_surface_fixed_points_layer", "period-one points found on the layer cap", "1",
          "points of n_surface_fixed_points with y > -eps sqrt(1 - x^2 - z^2)"),
        V("n_surface_hyperbolic_points_bulk", "hyperbolic period-one points on the bulk shell",
          "1", "FD-Jacobian classification (Appendix C), any origin"),
        V("n_surface_hyperbolic_points_layer", "hyperbolic period-one points on the layer cap",
          "1", "FD-Jacobian classification (Appendix C), any origin; Fig. 3d_manifolds a, b"),
    ]
    for c in "xyz":
        vs.append(V(f"surface_fixed_point_{c}", f"{c} of the surface period-one points", "1",
                    "sorted by region (bulk first), then x, then z; NaN padded", dims=sp))
    vs += [
        V("surface_fixed_point_region", "region of the point", "1",
          "-1 no point, 0 bulk shell, 1 layer cap", dims=sp, dtype="i1",
          flags={-1: "no_point", 0: "bulk_shell", 1: "layer_cap"}),
        V("surface_fixed_point_origin", "how the point was found", "1",
          "-1 no point, 0 fixed by both rotations (T_z = theta_z, T_x = theta_x), "
          "1 resonant (T = theta/k, (k, m) != (1, 1)), 2 fixed by Phi only", dims=sp, dtype="i1",
          flags={-1: "no_point", 0: "fixed_by_both_rotations", 1: "resonant",
                 2: "fixed_by_phi_only"}),
        V("surface_fixed_point_kind", "stability type of the surface point", "1", kind_doc,
          dims=sp, dtype="i1", flags=kind_flags),
        V("surface_fixed_point_residual", "|Phi X - X| at the surface point", "1",
          "max norm, exact map", dims=sp),
        V("surface_fixed_point_eigenvalue_re", "real part of the eigenvalues of D Phi", "1",
          "FD Jacobian (Appendix C, Richardson step); eigenvalue 0 is the one closest to 1 "
          "(along the period-one curve), 1 and 2 by decreasing modulus (hyperbolic: lambda_u, "
          "lambda_s = 1/lambda_u)", dims=se),
        V("surface_fixed_point_eigenvalue_im", "imaginary part of the eigenvalues of D Phi", "1",
          "same order as surface_fixed_point_eigenvalue_re", dims=se),
    ]
    return vs
