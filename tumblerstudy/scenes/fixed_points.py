"""Output ``fixed_points``: period-one points of Phi on the bulk part of a shell (paper §4.1-4.2).

What is searched
----------------
The *shell* of radius ``rbar`` is the sphere ``|X| = rbar``; its *bulk part* is where a
point is in the bulk of both rotations, ``y < -max(eps_z, eps_x) sqrt(1 - x^2 - z^2)``
(in the symmetric case ``eps_z == eps_x`` both interfaces coincide).  It is a graph over
the disk ``x^2 + z^2 < rho_max^2 = (rbar^2 - e^2)/(1 - e^2)``, ``e = max(eps_z, eps_x)``,
and is parametrised by ``(x, z)`` with ``y = -sqrt(rbar^2 - x^2 - z^2)``.

1. **Constructed type** (the paper's §4.1): points fixed by *both* single-axis
   rotations.  A point returns after a rotation ``theta`` iff ``theta = k T`` for a whole
   number ``k`` of its streamline periods ``T``.  The paper constructs ``k = m = 1``:
   ``T_z(X) = theta_z`` and ``T_x(X) = theta_x``; these are counted in
   ``n_fixed_points`` and their positions are stored.  Points with
   ``T_z = theta_z/k``, ``T_x = theta_x/m``, ``(k, m) != (1, 1)``, ``k, m <= kmax``, are
   also fixed by Phi; they are counted separately in ``n_fixed_points_resonant``.

   Method: for every admissible ``(k, m)`` (``theta/k`` inside the period range
   ``[eps*pi, (1 + eps)*pi]``), damped Newton on the two period equations
   ``T_z(x, z) - theta_z/k = 0``, ``T_x(x, z) - theta_x/m = 0`` from every node of a
   ``n_seeds x n_seeds`` grid over the disk, with the exact streamline period of
   :func:`tumblerstudy.model.exact.streamline_state` and a central-difference Jacobian;
   converged when ``max |residual| <= period_tol`` (radian).  Roots are verified with the
   exact maps: ``|P_z X - X|``, ``|P_x X - X|`` and ``|Phi X - X|`` must be
   ``<= verify_tol``.  Roots closer than ``dedupe_tol`` are one point.

   Degeneracy: at ``rbar^2 = max(c1, c3)`` a period equation has a double root (the
   shell is tangent to the period-one curve).  Newton converges only linearly there;
   it is continued past ``period_tol`` while the residual still decreases (to the
   round-off floor), which locates a double root to ``~sqrt(ulp(T) / T'')``, about
   ``1e-7``.  Roots closer than ``dedupe_tol`` (default ``1e-6``) are one point, so the
   four (case 1) or two-plus-two (case 2) points of shells with ``|rbar^2 - max(c)|``
   below about ``1e-12`` merge into the one (two) parabolic point(s) of the paper, and
   positions on a tangent shell are accurate only to ``~1e-7`` (exact degeneracy is
   ill-conditioned; a radius a tiny offset away is well-conditioned again).  This is
   the resolution of the method, not a tuning, and it is documented in the knobs.

2. **Other period-one points** of Phi on the bulk part of the shell (not fixed by the
   single rotations, the "isolated periodic points" the paper leaves aside in its §4
   introduction).  Symmetric case only, where the shell is part of an invariant surface
   (paper §3): damped Gauss-Newton on the 3-vector ``Phi(X(x, z)) - X(x, z)`` from a
   ``n_seeds_other x n_seeds_other`` grid, converged at ``|Phi X - X|_inf <= map_tol``.
   Roots fixed by both rotations are constructed-type points found again (counted in
   ``n_fixed_points_rediscovered``, a consistency check); the rest are counted in
   ``n_fixed_points_other``.  A multi-start search can miss points with tiny basins, so
   this count is a **lower bound**.  In the non-symmetric case the shell is not
   invariant, fixed points of Phi are generically isolated in 3D and not on a prescribed
   sphere, so the count is NaN there.

3. **The whole invariant surface** (``surface_*`` variables, version 6; symmetric case,
   knob ``search_surface``).  The invariant surface ``rbar`` is the bulk shell plus a cap
   through the flowing layer, both graphs over one disk (:mod:`tumblerstudy.dynamics.surface`);
   searches 1 and 2 run on both sheets (:mod:`._fp_surface`), and every point found is stored
   with its region (bulk/layer), how it was found, its type and the three eigenvalues of
   the FD Jacobian.  The hyperbolic points of the layer are the ones whose manifolds the
   paper draws in Fig. 3d_manifolds (a, b).  The existing variables keep their meaning
   (bulk shell only).  With a ``[method]`` other than ``exact`` the surface points are
   located with the exact map and classified with the method's Jacobian.

Capped lists (version 7): the ``fixed_point``, ``other_fixed_point`` and
``surface_fixed_point`` slots hold at most ``max_fixed_points`` /
``max_surface_fixed_points`` points.  The counts (``n_fixed_points``,
``n_fixed_points_other``, ``n_surface_fixed_points``) are always of all points found;
``n_*_stored`` says how many are in the slots and ``*_truncated`` is 1 where some were
dropped.

Classification (Appendix C): the central-difference Jacobian ``D Phi`` (``h = 1e-6``,
:func:`tumblerstudy.model.jacobian`) at each point, at ``h`` and ``h/2`` combined by one
Richardson step (``(4 J(h/2) - J(h))/3``; the O(h^2) error of ``J(h)`` alone reached
``2e-6`` in the trace near the stagnation streamline).  ``Phi`` is not differentiable
where ``X`` or ``P_z X`` lies on a layer interface (the velocity jumps there); near the
upper end of the rbar window the points approach the interface, so the step is reduced
to keep the stencil's images on one side (``h <= margin/(8 max|J|)``, not below
``1e-9``), and a point whose Jacobian still fails the volume check ``|det - 1| <= 1e-6``
is "unresolved" (``n_fixed_points_unresolved``).  Stored checks: ``det D Phi - 1``
(volume preservation) and the distance from 1 of the eigenvalue closest to 1 (the unit
eigenvalue along the period-one curve).  The type uses ``s = lambda_2 + lambda_3 =
tr(D Phi) - 1`` (with ``lambda_1 = 1``): hyperbolic if ``|s| > 2 + parabolic_tol``,
elliptic if ``|s| < 2 - parabolic_tol``, parabolic otherwise.  The trace is as accurate
as the FD entries (~1e-10), while the eigenvalues of a nearly parabolic matrix (a
Jordan-like block) move by ~(FD error)^(1/2..1/3), so near the tangent shell the unit
eigenvalue check is loose (~1e-5..1e-4) although the trace is not.  With the default
``parabolic_tol = 1e-6`` points within about ``1e-6`` (case 1, ``s - 2 ~ rbar^2 - c``) or
``3e-11`` (case 2, ``s - 2 ~ sqrt(rbar^2 - c)``) of the tangent shell count as parabolic.

Methods (``[method] kind``)
---------------------------
``exact`` is the path above.  With ``exact32``, ``rk4`` or ``dopri5`` (the study's
settings):

* the points are *located* as with ``exact`` (both searches above, exact map and exact
  periods: the period equations are properties of the exact flow, and the multi-start
  ``other`` search would cost ~10^5 map evaluations per grid point with an ODE method);
* each located point (constructed-type incl. resonant, and ``other``) is then *refined*
  to the least-squares fixed point of the method's Phi on the shell: at most
  ``METHOD_NEWTON_STEPS`` damped Gauss-Newton steps on ``Phi_m(X(x, z)) - X(x, z)`` with a
  central-difference Jacobian of the method map (:func:`refine_with_method`, via the
  method's ``iterate``).  The method map keeps neither the fixed-point curve nor the shell
  exactly, so the residual does not vanish: ``fixed_point_residual`` is the method's
  ``|Phi_m X - X|`` there and ``fixed_point_method_shift`` how far the method moved the
  point (measured at eps = 0.15, theta = pi, rbar = 0.6: dopri5 rtol = 1e-10 with the
  default atol = 1e-10 ~1e-9, residual ~2e-10; rk4 dt = 1e-3 ~2e-11, dt = 1e-2 ~2e-7;
  exact32 ~1e-9..5e-7, residual ~8e-8; at rbar = 0.55, nearer the tangent shell, the
  shifts grow: exact32 2.5e-6, rk4 dt = 1e-2 6e-7);
  ``fixed_point_period_residual`` is the exact periods' mismatch at the moved point;
* they are classified with the method map's Jacobian (:func:`classify` with
  ``method``; exact32 with ``h >= EXACT32_H`` and the volume check loosened to
  ``EXACT32_DET_TOL``, as its rounding makes smaller steps noise; exact32 points whose
  interface margin forces a smaller step come out unresolved);
* the counts are those of the located points (a refinement never drops a point);
  slot ``i`` holds the method's twin of the exact point of slot ``i``.

A point whose method fails (rk4 ``dt`` too large for eps: ``StiffnessError``; dopri5
non-convergence: ``NonConvergenceError``) fails the grid point with the method's message.

Analytic comparison: ``n_fixed_points_analytic`` and the analytic positions come from
:mod:`tumblerstudy.analytic` (Eqs. xyz_soln_case1/2, case1_rb2_ineq,
case2_inequality_final).  The paper proves them **only in the symmetric case**
``eps_z == eps_x`` (the shell invariance of §3 and the bulk constraint with one
``eps``).  In the non-symmetric case they are evaluated as the natural extension (bowls
``c(eps_z, theta_z)``, ``c(eps_x, theta_x)``, bulk constraint with ``max(eps_z, eps_x)``)
and flagged by ``fixed_points_analytic_proven = 0``.
"""


from __future__ import annotations

import math

import numpy as np

from ..dynamics.classify import *  # noqa: F401,F403
from ..dynamics.classify import (KIND_ELLIPTIC, KIND_HYPERBOLIC, KIND_NONE, KIND_PARABOLIC,
                                 KIND_UNRESOLVED, classify, get_method_of, refine_with_method)
from ..dynamics.fp_search import *  # noqa: F401,F403
from ..dynamics.fp_search import (_verify_kernel, DEFAULTS, ContinuumError, constructed_fixed_points,
                         other_fixed_points)
from ._fp_surface import surface_fixed_points, surface_outputs, surface_variables  # noqa: F401

# --------------------------------------------------------------------------- output

from .base import Knob, Output, Variable, all_methods, register_output  # noqa: E402


def _hausdorff(a, b):
    """Hausdorff distance between two point sets (rows); NaN if either is empty."""
    if len(a) == 0 or len(b) == 0:
        return math.nan
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def analytic_points(eps_z, eps_x, theta_z, theta_x, rbar):
    """Analytic count, existing positions (n, 3), kinds and a 'proven' flag (paper §4.2).

    Symmetric case only (``eps_z == eps_x``); in the non-symmetric case the paper has no
    result: count NaN, no positions, proven False.  ``proven`` is True where the paper's
    derivation applies: symmetric and both bowls valid.
    """
    from .. import analytic

    if eps_z != eps_x:
        return math.nan, np.empty((0, 3)), np.empty(0, int), False
    sfp = analytic.shell_fixed_points(eps_z, theta_z, theta_x, rbar)
    count = float(np.asarray(analytic.shell_fixed_point_count(eps_z, theta_z, theta_x, rbar)))
    pos = np.asarray(sfp.positions, float).reshape(4, 3)
    ex = np.asarray(sfp.exists, bool).reshape(4)
    types = np.asarray(sfp.types).reshape(4)
    code = {analytic.HYPERBOLIC: KIND_HYPERBOLIC, analytic.ELLIPTIC: KIND_ELLIPTIC,
            analytic.PARABOLIC: KIND_PARABOLIC}
    kinds = np.array([code.get(str(t), KIND_NONE) for t in types])
    return count, pos[ex], kinds[ex], bool(np.asarray(sfp.valid))


def _pad(values, n, fill=np.nan, dtype=float):
    out = np.full(n, fill, dtype=dtype)
    v = np.asarray(values, dtype=dtype).ravel()[:n]
    out[:v.size] = v
    return out


def _stored(prefix, found, cap):
    """``n_<prefix>_stored`` and ``<prefix>_truncated`` for a capped point list: how many
    of the ``found`` points fit the ``cap`` slots, and 1 where some were dropped (issue 16:
    truncation is never silent).  ``found`` None (not searched): NaN and 0."""
    if found is None:
        return {f"n_{prefix}_stored": np.float64(math.nan), f"{prefix}_truncated": np.int8(0)}
    return {f"n_{prefix}_stored": np.float64(min(found, cap)),
            f"{prefix}_truncated": np.int8(1 if found > cap else 0)}


def stored_variables(V, prefix, count, knob):
    """The two variables :func:`_stored` fills, described once for every capped list."""
    return [
        V(f"n_{prefix}_stored", f"stored points of {count}", "1",
          f"min({count}, {knob}); the slots past this are padding; NaN where not searched"),
        V(f"{prefix}_truncated", f"{count} truncated", "1",
          f"some points found were not stored (the first {knob} in slot order were kept); "
          f"raise {knob} to keep them all", dtype="i1", flags={0: "complete", 1: "truncated"}),
    ]


def _refine_found(meth, found, ez, ex, tz, tx, rbar):
    """The constructed-type points (found with the exact period equations) moved to the
    method's fixed points: positions, ``residual_map`` (the method's ``|Phi_m X - X|``),
    ``method_shift`` (distance moved) and ``residual_period`` (exact periods there)."""
    X0 = np.array([[d["x"], d["y"], d["z"]] for d in found])
    X1, r = refine_with_method(meth, X0, ez, ex, tz, tx, rbar)
    ver = np.empty((len(X1), 6))
    _verify_kernel(np.ascontiguousarray(X1), ez, ex, tz, tx, ver)
    new = []
    for d, p, q, v, rr in zip(found, X0, X1, ver, r):
        d = dict(d, x=q[0], y=q[1], z=q[2], residual_map=float(rr),
                 method_shift=float(np.linalg.norm(q - p)),
                 residual_period=max(abs(v[4] - tz / d["k"]), abs(v[5] - tx / d["m"])))
        new.append(d)
    return new  # the exact points' order: slot i is the method's twin of exact slot i


def _compute(params, knobs, method):
    ez, ex = float(params["eps_z"]), float(params["eps_x"])
    tz, tx = float(params["theta_z"]), float(params["theta_x"])
    rbar = float(params["rbar"])
    nmax = int(knobs["max_fixed_points"])
    nan = math.nan
    out = {}
    cnt_an, pos_an, kind_an, valid_an = analytic_points(ez, ex, tz, tx, rbar)
    out["n_fixed_points_analytic"] = np.float64(cnt_an)
    out["fixed_points_analytic_proven"] = np.int8(1 if (valid_an and ez == ex) else 0)
    out["fixed_point_x_analytic"] = _pad(pos_an[:, 0], 4)
    out["fixed_point_y_analytic"] = _pad(pos_an[:, 1], 4)
    out["fixed_point_z_analytic"] = _pad(pos_an[:, 2], 4)
    out["fixed_point_kind_analytic"] = _pad(kind_an, 4, 0, np.int8)
    if not (0.0 < rbar <= 1.0):
        raise ValueError(f"fixed_points needs 0 < rbar <= 1, got {rbar:g}")
    degenerate = tz == 0.0 or tx == 0.0
    found = []
    if not degenerate:
        try:
            found = constructed_fixed_points(ez, ex, tz, tx, rbar, n_seeds=knobs["n_seeds"],
                                             kmax=knobs["kmax"], period_tol=knobs["period_tol"],
                                             verify_tol=knobs["verify_tol"],
                                             dedupe_tol=knobs["dedupe_tol"])
        except ContinuumError:
            degenerate = True
    meth = get_method_of(method)
    if meth is not None and found:
        found = _refine_found(meth, found, ez, ex, tz, tx, rbar)
    main = [d for d in found if d["k"] == 1 and d["m"] == 1]
    res = [d for d in found if not (d["k"] == 1 and d["m"] == 1)]
    P = np.array([[d["x"], d["y"], d["z"]] for d in main]).reshape(-1, 3)
    cl = classify(P, ez, ex, tz, tx, h=knobs["jacobian_h"], parabolic_tol=knobs["parabolic_tol"],
                  method=meth)
    kinds = cl["kind"]
    cnt = lambda v: nan if degenerate else np.float64(v)  # noqa: E731
    out["n_fixed_points"] = cnt(len(main))
    out["n_fixed_points_hyperbolic"] = cnt((kinds == KIND_HYPERBOLIC).sum())
    out["n_fixed_points_elliptic"] = cnt((kinds == KIND_ELLIPTIC).sum())
    out["n_fixed_points_parabolic"] = cnt((kinds == KIND_PARABOLIC).sum())
    out["n_fixed_points_unresolved"] = cnt((kinds == KIND_UNRESOLVED).sum())
    out["fixed_point_jacobian_h"] = _pad(cl["h"], nmax)
    out["n_fixed_points_resonant"] = cnt(len(res))
    out["fixed_point_x"] = _pad(P[:, 0], nmax)
    out["fixed_point_y"] = _pad(P[:, 1], nmax)
    out["fixed_point_z"] = _pad(P[:, 2], nmax)
    out["fixed_point_kind"] = _pad(kinds, nmax, 0, np.int8)
    out["fixed_point_trace"] = _pad(cl["s"], nmax)
    out["fixed_point_det_error"] = _pad(cl["det_error"], nmax)
    out["fixed_point_unit_eigenvalue_error"] = _pad(cl["unit_error"], nmax)
    out["fixed_point_residual"] = _pad([d["residual_map"] for d in main], nmax)
    out["fixed_point_period_residual"] = _pad([d["residual_period"] for d in main], nmax)
    out["fixed_point_method_shift"] = _pad([d.get("method_shift", 0.0) for d in main], nmax)
    out.update(_stored("fixed_points", len(main), nmax))
    out["fixed_points_max_residual"] = np.float64(
        max([d["residual_map"] for d in found], default=nan))
    out["fixed_points_position_error"] = np.float64(_hausdorff(P, pos_an))
    # isolated period-one points of Phi (symmetric case only)
    other = None
    if ez == ex and not degenerate and knobs["search_other"]:
        try:
            other, again = other_fixed_points(ez, ex, tz, tx, rbar,
                                              n_seeds_other=knobs["n_seeds_other"],
                                              map_tol=knobs["map_tol"],
                                              verify_tol=knobs["verify_tol"],
                                              dedupe_tol=knobs["dedupe_tol"])
        except ContinuumError:
            other = None
    if other is not None:
        O = np.array([[d["x"], d["y"], d["z"]] for d in other]).reshape(-1, 3)
        if meth is not None:
            O = refine_with_method(meth, O, ez, ex, tz, tx, rbar)[0]
        clo = classify(O, ez, ex, tz, tx, h=knobs["jacobian_h"],
                       parabolic_tol=knobs["parabolic_tol"], method=meth)
        out["n_fixed_points_other"] = np.float64(len(other))
        out["n_fixed_points_rediscovered"] = np.float64(len(again))
        out["other_fixed_point_x"] = _pad(O[:, 0], nmax)
        out["other_fixed_point_y"] = _pad(O[:, 1], nmax)
        out["other_fixed_point_z"] = _pad(O[:, 2], nmax)
        out["other_fixed_point_kind"] = _pad(clo["kind"], nmax, 0, np.int8)
        out.update(_stored("other_fixed_points", len(other), nmax))
    else:
        out["n_fixed_points_other"] = np.float64(nan)
        out["n_fixed_points_rediscovered"] = np.float64(nan)
        for c in "xyz":
            out[f"other_fixed_point_{c}"] = np.full(nmax, nan)
        out["other_fixed_point_kind"] = np.zeros(nmax, np.int8)
        out.update(_stored("other_fixed_points", None, nmax))
    out.update(surface_outputs(params, knobs, meth))
    return out


#: the category codes of every ``*_kind`` variable (CF flag_values / flag_meanings)
KIND_FLAGS = {0: "no_point", 1: "hyperbolic", 2: "elliptic", 3: "parabolic", 4: "unresolved"}
_KIND_DOC = ("0 no point, 1 hyperbolic, 2 elliptic, 3 parabolic, 4 unresolved (the FD Jacobian "
             "fails the volume check |det - 1| <= 1e-6)")


def _variables():
    V = Variable
    fp = ("fixed_point",)
    ap = ("analytic_fixed_point",)
    op = ("other_fixed_point",)
    vs = [
        V("n_fixed_points", "constructed-type points on the shell", "1",
          "numeric count of bulk points of the shell |X| = rbar with T_z = theta_z and "
          "T_x = theta_x (fixed by both rotations, paper section 4.1); float, NaN where the "
          "fixed set is a continuum (a zero angle; theta = (1+eps) pi on the wall rbar = 1)"),
        V("n_fixed_points_analytic", "analytic number of shell points", "1",
          "from Eqs. case1_rb2_ineq / case2_inequality_final (tumblerstudy.analytic."
          "shell_fixed_point_count); NaN in the non-symmetric case, which the paper does not treat"),
        V("fixed_points_analytic_proven", "1 where the paper's shell results apply", "1",
          "symmetric case eps_z = eps_x and both bowls valid (eps*pi <= theta <= (1+eps)*pi)",
          dtype="i1", flags={0: "not_proven", 1: "proven"}),
        V("n_fixed_points_hyperbolic", "number of hyperbolic constructed-type points", "1",
          "FD-Jacobian classification (Appendix C): |lambda_2 + lambda_3| > 2 + parabolic_tol"),
        V("n_fixed_points_elliptic", "number of elliptic constructed-type points", "1",
          "|lambda_2 + lambda_3| < 2 - parabolic_tol"),
        V("n_fixed_points_parabolic", "number of parabolic constructed-type points", "1",
          "||lambda_2 + lambda_3| - 2| <= parabolic_tol"),
        V("n_fixed_points_unresolved", "unclassified constructed-type points", "1",
          "the FD Jacobian fails Appendix C's volume check |det - 1| <= 1e-6 even with the step "
          "reduced for the distance to the layer interface (the map is not differentiable there)"),
        V("n_fixed_points_resonant", "number of resonant points fixed by both rotations", "1",
          "bulk shell points with T_z = theta_z/k, T_x = theta_x/m, (k, m) != (1, 1), "
          "k, m <= kmax: also fixed by Phi, not constructed in the paper"),
        V("n_fixed_points_other", "other period-one points (lower bound)",
          "1", "multi-start Gauss-Newton on Phi(X) - X over the bulk shell; a lower bound; "
          "symmetric case only (NaN otherwise)"),
        V("n_fixed_points_rediscovered", "points rediscovered by the Phi search",
          "1", "consistency check of the two searches (any k, m); NaN where not searched"),
        V("fixed_points_max_residual", "largest |Phi X - X| of the numeric points", "1",
          "max norm over all constructed-type points incl. resonant (error estimate)"),
        V("fixed_points_position_error", "Hausdorff distance numeric vs analytic positions", "1",
          "between the k = m = 1 numeric points and the analytic points that exist; NaN if "
          "either set is empty"),
    ]
    for c in "xyz":
        vs.append(V(f"fixed_point_{c}", f"{c} of the numeric constructed-type points", "1",
                    "sorted by (x, z); NaN padded", dims=fp))
    vs += [
        V("fixed_point_kind", "stability type of the numeric points", "1", _KIND_DOC, dims=fp,
          dtype="i1", flags=KIND_FLAGS),
        V("fixed_point_trace", "lambda_2 + lambda_3 of the FD Jacobian", "1",
          "sum of the two eigenvalues other than the one closest to 1", dims=fp),
        V("fixed_point_det_error", "det(D Phi) - 1 of the FD Jacobian", "1",
          "volume preservation check (Appendix C)", dims=fp),
        V("fixed_point_unit_eigenvalue_error", "distance of the eigenvalue closest to 1 from 1",
          "1", "unit eigenvalue check (Appendix C: lambda_1 = 1 along the curve)", dims=fp),
        V("fixed_point_residual", "|Phi X - X| at the numeric point", "1",
          "max norm, with the study's [method] Phi (the exact map for method exact)", dims=fp),
        V("fixed_point_jacobian_h", "finite-difference step used for D Phi", "1",
          "jacobian_h, reduced near a layer interface (see classify)", dims=fp),
        V("fixed_point_period_residual", "max(|T_z - theta_z|, |T_x - theta_x|)", "radian",
          "exact streamline periods at the numeric point", dims=fp),
        V("fixed_point_method_shift", "distance the study's method moves the point", "1",
          "|X_method - X_exact|: from the exact-map point (period equations) to the least-squares "
          "fixed point of the [method]'s Phi on the shell; 0 for method exact", dims=fp),
    ]
    for c in "xyz":
        vs.append(V(f"fixed_point_{c}_analytic", f"{c} of the analytic points", "1",
                    "Eqs. xyz_soln_case1/2, existing points in the paper's slot order; NaN padded",
                    dims=ap))
    vs.append(V("fixed_point_kind_analytic", "analytic stability type", "1", _KIND_DOC, dims=ap,
                dtype="i1", flags=KIND_FLAGS))
    for c in "xyz":
        vs.append(V(f"other_fixed_point_{c}", f"{c} of the other period-one points", "1",
                    "sorted by (x, z); NaN padded", dims=op))
    vs.append(V("other_fixed_point_kind", "stability type of the other points", "1", _KIND_DOC,
                dims=op, dtype="i1", flags=KIND_FLAGS))
    vs += stored_variables(V, "fixed_points", "n_fixed_points", "max_fixed_points")
    vs += stored_variables(V, "other_fixed_points", "n_fixed_points_other", "max_fixed_points")
    vs += surface_variables(V, _KIND_DOC, KIND_FLAGS)
    vs += stored_variables(V, "surface_fixed_points", "n_surface_fixed_points",
                           "max_surface_fixed_points")
    return tuple(vs)


def _coords(knobs):
    n = knobs["max_fixed_points"]
    return {"fixed_point": (np.arange(n), {"long_name": "numeric fixed point slot", "units": "1"}),
            "other_fixed_point": (np.arange(n), {"long_name": "other fixed point slot",
                                                 "units": "1"}),
            "analytic_fixed_point": (np.arange(1, 5), {"long_name": "analytic point slot "
                                                       "(Eq. xyz_list_case1 order)", "units": "1"}),
            "surface_fixed_point": (np.arange(knobs["max_surface_fixed_points"]),
                                    {"long_name": "surface period-one point slot", "units": "1"}),
            "eigenvalue": (np.arange(3), {"long_name": "eigenvalue slot (0: closest to 1)",
                                          "units": "1"})}


def _cost(knobs, method):
    """Seed-pairs of the exact searches, plus (a method other than ``exact``) the
    refinement and classification of the located points with the method's map, in
    seed-pair equivalents: measured ~3.5 x the method's cost factor with the surface
    search, half that without (``benchmarks/bench_plan.py``: rk4 dt = 1e-2, dopri5
    rtol = 1e-8 at eps = 0.15, theta = pi, rbar = 0.6)."""
    k = knobs["kmax"]
    c = float(k * k * knobs["n_seeds"] ** 2 + 5 * knobs["n_seeds_other"] ** 2)
    surf = 2.0 if knobs["search_surface"] else 1.0
    meth = get_method_of(method)             # None: the exact map, nothing to refine
    refine = 0.0 if meth is None else 1.75 * meth.cost_factor
    return surf * (c + refine)


FIXED_POINTS = register_output(Output(
    name="fixed_points",
    description="Period-one points of Phi on the bulk part of the shell rbar (paper sections "
                "4.1-4.2): numeric search, FD-Jacobian classification, analytic count.",
    depends_on=("eps_z", "eps_x", "theta_z", "theta_x", "rbar"),
    knobs=(
        Knob("n_seeds", DEFAULTS["n_seeds"], int, min=2, max=2000,
             doc="seed grid per axis for the period equations"),
        Knob("n_seeds_other", DEFAULTS["n_seeds_other"], int, min=2, max=2000,
             doc="seed grid per axis for the search of other period-one points"),
        Knob("kmax", DEFAULTS["kmax"], int, min=1, max=64,
             doc="largest resonance order searched (periods theta/k, k <= kmax)"),
        Knob("period_tol", DEFAULTS["period_tol"], float, min=0.0, max=1e-6, min_open=True,
             doc="Newton convergence on the period equations (radian)"),
        Knob("map_tol", DEFAULTS["map_tol"], float, min=0.0, max=1e-6, min_open=True,
             doc="Gauss-Newton convergence on |Phi X - X|"),
        Knob("verify_tol", DEFAULTS["verify_tol"], float, min=0.0, max=1e-4, min_open=True,
             doc="a root counts only if |P_z X - X|, |P_x X - X|, |Phi X - X| <= this"),
        Knob("dedupe_tol", DEFAULTS["dedupe_tol"], float, min=0.0, max=1e-2, min_open=True,
             doc="roots closer than this are one point (sets the degeneracy resolution)"),
        Knob("parabolic_tol", DEFAULTS["parabolic_tol"], float, min=0.0, max=0.5,
             doc="| |lambda_2 + lambda_3| - 2 | below this: parabolic"),
        Knob("jacobian_h", DEFAULTS["jacobian_h"], float, min=0.0, max=1e-2, min_open=True,
             doc="finite-difference step of D Phi (Appendix C uses 1e-6)"),
        Knob("max_fixed_points", DEFAULTS["max_fixed_points"], int, min=4, max=1000,
             doc="length of the fixed_point dimensions"),
        Knob("search_other", True, bool, doc="search period-one points not fixed by the rotations"),
        Knob("search_surface", True, bool,
             doc="search the whole invariant surface (bulk shell and layer cap; symmetric case)"),
        Knob("max_surface_fixed_points", 16, int, min=4, max=1000,
             doc="length of the surface_fixed_point dimension"),
    ),
    kernel="exact_map",
    methods=all_methods(),
    method_keys=("dt", "interface", "rtol", "atol", "max_steps"),
    variables=_variables(),
    extra_dims=lambda knobs: {"fixed_point": knobs["max_fixed_points"],
                              "other_fixed_point": knobs["max_fixed_points"],
                              "analytic_fixed_point": 4,
                              "surface_fixed_point": knobs["max_surface_fixed_points"],
                              "eigenvalue": 3},
    extra_coords=_coords,
    cost=_cost,
    cost_unit="seed-pairs",
    seconds_per_unit=8.5e-6,  # bench_plan: 0.30 s per point with the defaults (exact)
    compute=_compute,
    version="7",  # 7: n_*_stored and *_truncated for the capped point lists (issue 16)
))
