"""Stable and unstable manifolds of hyperbolic period-one points (paper §5, Appendix C).

``manifold(point, protocol, kind="unstable")`` grows both branches of the one-dimensional
manifold of a hyperbolic fixed point of ``Phi`` on an invariant surface of the symmetric
case ``eps_z == eps_x`` (paper §3: the surface ``{D = D0}`` through the point, a bulk shell
closed by a cap in the flowing layer, :mod:`tumblerstudy.dynamics.surface`).

Method
------
1. The point is polished onto the fixed point of ``Phi`` on its surface (Gauss-Newton on
   ``Phi(X) - X`` in the surface's ``(x, z)`` chart); it must move less than ``max_shift``
   and end with ``|Phi X - X| <= fixed_tol``.
2. ``D Phi`` by central differences (Appendix C, ``h = 1e-6``, one Richardson step, the step
   reduced near a layer interface: :func:`tumblerstudy.dynamics.classify.classify`).  The
   eigenvalue closest to 1 belongs to the period-one curve (transverse to the surface); the
   other two must be real with ``|lambda_u| > 1 + hyperbolic_tol`` or the point is refused
   (:class:`NotHyperbolicError`).  The eigenvector of ``lambda_u`` (``W^u``, grown with
   ``Phi``) or of ``lambda_s = 1/lambda_u`` (``W^s``, grown with ``Phi^{-1}``, for which it is
   the expanding direction) is projected on the surface's tangent plane.
3. Fundamental domain (Appendix C): the seed ``s(tau) = proj(X* + sign alpha |lambda|^tau v)``,
   ``tau in [0, 1]``, projected on the surface (``proj``: Newton on ``D = D0`` along ``grad D``);
   an orientation-reversing point (``lambda < 0``) is grown with ``Phi^2`` (each branch is
   invariant under it).  Growth, insertion criteria and the treatment of the kinks at the
   layer interface: :mod:`tumblerstudy.dynamics.grow`.
   Chords that cross the crease of the surface (the layer interface, where the bulk sheet
   meets the cap) are split down to ``dmin`` like a kink: the curve has a corner there that
   the turning angles at the chord's ends need not show.
4. Accuracy, measured and stored: ``invariance_error`` is the one-sided distance of
   ``Phi(W)`` from ``W`` (``Phi^{-1}`` for ``W^s``), ``W`` the whole polyline through the
   fixed point: the midpoint of every chord whose image lies inside the grown part
   (:func:`tumblerstudy.dynamics.grow.invariance_error`), mapped once as it is (a point of
   the polyline, not put on the surface), and its distance from ``W`` (max and median; the
   chords counted in ``invariance_chords``).  Vertices themselves are exact images; a
   chord's midpoint is off the surface by its sagitta, and the map can stretch that offset
   (by ~40 near the rim of the cap), so this is the error of the polyline as drawn.
5. Limits: a branch stops at ``arc_length`` or at the first limit it reaches (``periods``,
   ``max_evaluations``, ``max_vertices``); ``stopped_by`` names it, and a limit before
   ``arc_length`` also raises a :class:`~tumblerstudy.dynamics.grow.GrowthStoppedWarning`.
   A branch that follows a connection to another saddle crawls there (each level adds
   little length) and is stopped by ``max_evaluations``.

The paper reports (Appendix C) that its adaptive algorithm failed at the interface, where the
manifolds are continuous but not differentiable; here a corner is accepted once its segments
are shorter than ``dmin``, and the number of such vertices is stored (``n_kinks``).

Non-symmetric case ``eps_z != eps_x``: no invariant surfaces; the period-one sets are
normally hyperbolic curves whose manifolds are two-dimensional surfaces, unions of the
strong fibres of the curve's points.  ``manifold`` raises ``ValueError`` for it; the fibres
and sampled section traces are :mod:`tumblerstudy.dynamics.fibers` (docs/manifolds.md).
"""

from __future__ import annotations

import warnings

import numpy as np

from . import surface as S
from .grow import check_curve_args, grow_curve

__all__ = ["manifold", "NotHyperbolicError", "hyperbolic_data"]

#: Default most periods per vertex: the bulk points of the paper (``lambda_u = 1.27``) need
#: about 60 to grow from ``alpha = 1e-6`` to arc length 10; ``max_evaluations`` bounds the
#: cost of a branch that crawls along a connection to another saddle instead.
PERIODS = 200


class NotHyperbolicError(ValueError):
    """The point is not a hyperbolic fixed point of the period map."""


def _protocol(protocol):
    from ..model.api import _as_protocol

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _as_protocol(protocol)


def _maps(p):
    """``Phi^n`` and ``Phi^{-n}`` of the exact map on the driver (``ts.iterate``'s kernel)."""
    from ..model.driver import iterate_records
    from ..model.integrators import get_method

    R = p.record
    k = get_method("exact").kernel_for(R)

    def make(sign):
        def g(points, n):
            pts = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
            out = np.empty_like(pts)
            iterate_records(k, R, np.zeros(pts.shape[0], np.int64), pts, sign * int(n), out,
                            np.zeros(pts.shape[0], np.int8))
            return out
        return g
    return make(1), make(-1)


def _polish(X, p, rbar, steps=30):
    """Gauss-Newton on ``Phi(X) - X`` in the ``(x, z)`` chart of the sheet containing ``X``."""
    eps = p.eps_z
    sheet = int(S.region(X, eps)[0])
    fwd, _ = _maps(p)

    def lift(xz):
        return np.array([xz[0], S.sheet_y(xz[0], xz[1], rbar, eps, sheet), xz[1]])

    xz = np.array([X[0], X[2]], float)
    r = fwd(lift(xz), 1)[0] - lift(xz)
    h = 1e-7
    for _ in range(steps):
        if np.abs(r).max() < 1e-15:
            break
        J = np.empty((3, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = h
            J[:, j] = ((fwd(lift(xz + e), 1)[0] - lift(xz + e))
                       - (fwd(lift(xz - e), 1)[0] - lift(xz - e))) / (2 * h)
        d = np.linalg.lstsq(J, -r, rcond=None)[0]
        lam, ok = 1.0, False
        for _ in range(20):
            xn = xz + lam * d
            rn = fwd(lift(xn), 1)[0] - lift(xn)
            if np.linalg.norm(rn) < np.linalg.norm(r):
                xz, r, ok = xn, rn, True
                break
            lam *= 0.5
        if not ok:
            break
    return lift(xz), float(np.abs(r).max())


def hyperbolic_data(point, protocol, *, fixed_tol=1e-9, hyperbolic_tol=1e-6, jacobian_h=1e-6,
                    max_shift=1e-4):
    """Fixed point on its surface, ``rbar``, eigenvalues and surface-tangent eigenvectors.

    Returns a dict ``point, rbar, region, lambda_u, lambda_s, v_u, v_s, eigenvalues,
    residual``.  Raises :class:`NotHyperbolicError` or ``ValueError`` with the reason.
    """
    from ..model.api import as_points
    from .classify import classify

    p = _protocol(protocol)
    if p.eps_z != p.eps_x:
        raise ValueError(f"manifold: only the symmetric case eps_z == eps_x is supported (got "
                         f"eps_z = {p.eps_z:g}, eps_x = {p.eps_x:g}); for eps_z != eps_x use "
                         "tumblerstudy.dynamics.fibers.fiber (docs/manifolds.md)")
    X = as_points(point, "point")[0].reshape(-1, 3)
    if X.shape[0] != 1:
        raise ValueError("manifold: point must be one (x, y, z)")
    X = X[0]
    eps = p.eps_z
    rbar = float(S.bulk_radius_of_label(S.label_of(X[0], X[1], X[2], eps), eps))
    if rbar <= eps:
        raise ValueError(f"manifold: the point's surface has bulk radius {rbar:.6g} <= eps "
                         f"= {eps:g} (no bulk part; not supported)")
    X_in = X.copy()
    X, res = _polish(X, p, rbar)
    shift = float(np.linalg.norm(X - X_in))
    if not shift <= max_shift:
        raise NotHyperbolicError(f"manifold: point is not a fixed point of Phi: the nearest "
                                 f"fixed point found is {shift:.3g} away (> max_shift = "
                                 f"{max_shift:g})")
    if not res <= fixed_tol:
        raise NotHyperbolicError(f"manifold: point is not a fixed point of Phi: |Phi X - X| = "
                                 f"{res:.3g} > fixed_tol = {fixed_tol:g} after polishing")
    cl = classify(X[None], eps, eps, p.theta_z, p.theta_x, h=jacobian_h)
    lam = cl["eigenvalues"][0]
    J = cl["jacobian"][0]
    lu = lam[1]
    if (abs(lu.imag) > 0 or not abs(lu.real) > 1.0 + hyperbolic_tol
            or not np.all(np.isfinite(J))):
        raise NotHyperbolicError(
            "manifold: the point is not hyperbolic: eigenvalues of D Phi (other than the unit "
            f"one) {lam[1]:.6g}, {lam[2]:.6g}; need real |lambda| > 1 + {hyperbolic_tol:g}")
    lu = float(lu.real)
    ls = float(lam[2].real)
    w, V = np.linalg.eig(J)
    n = np.array(S._label_grad(X[0], X[1], X[2], eps))
    n /= np.linalg.norm(n)

    def tangent(target):
        v = np.real(V[:, int(np.argmin(np.abs(w - target)))])
        v = v - (v @ n) * n
        v /= np.linalg.norm(v)
        return v * (1.0 if v[int(np.argmax(np.abs(v)))] > 0 else -1.0)

    return dict(point=X, rbar=rbar, region=int(S.region(X, eps)[0]), lambda_u=lu, lambda_s=ls,
                v_u=tangent(lu), v_s=tangent(ls), eigenvalues=lam, residual=res, protocol=p)


def manifold(point, protocol, kind="unstable", *, periods=PERIODS, arc_length=10.0, alpha=1e-6,
             dmax=0.01, amax=0.3, chord_tol=1e-5, dmin=1e-7, max_vertices=200_000,
             max_evaluations=5_000_000, fixed_tol=1e-9, hyperbolic_tol=1e-6, max_shift=1e-4):
    """Both branches of the stable or unstable manifold of a hyperbolic period-one point.

    ``point``: ``(x, y, z)`` near a hyperbolic fixed point of ``Phi`` on an invariant surface
    (symmetric case; polished onto it first).  ``periods``: the most periods of ``Phi`` a
    vertex is iterated; ``arc_length``: target length per branch (whichever comes first).
    ``alpha``: distance of the first vertex from the point (the fundamental domain starts there);
    ``dmax`` / ``amax`` (radian) / ``chord_tol``: insertion tolerances; ``dmin``: shortest
    segment that is still split (corners at the layer interface); ``max_vertices`` and
    ``max_evaluations`` (map evaluations) per branch (a branch stopped by one of them before
    ``arc_length`` warns, :class:`~tumblerstudy.dynamics.grow.GrowthStoppedWarning`).
    Returns an :class:`xarray.Dataset`
    with dims ``branch`` (``+``/``-`` along the
    eigenvector), ``vertex``, ``coord``: ``position``, ``arc_length``, ``period`` (periods of
    ``Phi`` that produced the vertex), ``tau``, per branch ``n_vertices``,
    ``periods_reached``, ``invariance_error`` (max), ``invariance_error_median``,
    ``invariance_chords``, ``map_evaluations``, ``n_kinks``, ``n_unresolved``, ``join_gap``, ``stopped_by`` (``arc_length``,
    ``periods``, ``max_evaluations`` or ``max_vertices``); attributes: the point, eigenvalues,
    ``rbar``, region and settings.
    """
    check_curve_args("manifold", kind, periods, alpha, arc_length)
    hd = hyperbolic_data(point, protocol, fixed_tol=fixed_tol, hyperbolic_tol=hyperbolic_tol,
                         max_shift=max_shift)
    p = hd["protocol"]
    eps, rbar, X0 = p.eps_z, hd["rbar"], hd["point"]
    fwd, inv = _maps(p)
    g1 = fwd if kind == "unstable" else inv
    lam = hd["lambda_u"] if kind == "unstable" else 1.0 / hd["lambda_s"]
    v = hd["v_u"] if kind == "unstable" else hd["v_s"]
    # the seed is put on the surface; chords across its crease (the layer interface) are
    # split down to dmin
    branches, step = grow_curve(g1, X0, v, lam, periods=periods, arc_length=arc_length,
                                alpha=alpha, dmax=dmax, amax=amax, chord_tol=chord_tol,
                                dmin=dmin, max_vertices=max_vertices,
                                max_evaluations=max_evaluations,
                                project=lambda q: S.project(q, rbar, eps),
                                crease=lambda P: S.interface_crossings(P, eps), who="manifold")
    return branches_dataset(branches, step, "manifold vertex",
                            "arc length from the fixed point's first vertex",
                            "max distance of Phi(W) from W (Phi^-1 for W^s)",
                            attrs=dict(kind=kind, fixed_point=X0.tolist(),
                                       fixed_point_residual=hd["residual"], rbar=rbar,
                                       region=S.REGION_NAMES[hd["region"]], lambda_u=hd["lambda_u"],
                                       lambda_s=hd["lambda_s"], eigenvector=v.tolist(), map_step=step,
                                       eps_z=p.eps_z, eps_x=p.eps_x, theta_z=p.theta_z, theta_x=p.theta_x,
                                       alpha=alpha, dmax=dmax, amax=amax, chord_tol=chord_tol, dmin=dmin,
                                       periods=int(periods), arc_length_target=float(arc_length)))


def branches_dataset(branches, step, what, arc_what, inv_what, attrs):
    """The two grown branches (``+``/``-``) as one Dataset: ``position``, ``arc_length``,
    ``period`` (``level`` times the map ``step``; -1 where a branch has no vertex), ``tau``
    and per branch the counts, invariance errors and stopping reason.  Shared by
    :func:`manifold` and :func:`tumblerstudy.dynamics.fibers.fiber`."""
    import xarray as xr

    m = max(len(b.points) for b in branches)

    def stack(attr, fill, dtype=float, width=None):
        shape = (2, m) if width is None else (2, m, width)
        a = np.full(shape, fill, dtype=dtype)
        for i, b in enumerate(branches):
            a[i, :len(b.points)] = getattr(b, attr)
        return a

    period = stack("level", -1, np.int64)
    period[period >= 0] *= step
    return xr.Dataset(
        {"position": (("branch", "vertex", "coord"), stack("points", np.nan, float, 3),
                      {"long_name": what, "units": "1"}),
         "arc_length": (("branch", "vertex"), stack("arc_length", np.nan),
                        {"long_name": arc_what, "units": "1"}),
         "period": (("branch", "vertex"), period,
                    {"long_name": "periods of Phi (Phi^-1 for stable) that produced the vertex",
                     "units": "1", "missing": -1}),
         "tau": (("branch", "vertex"), stack("tau", np.nan),
                 {"long_name": "fundamental-domain parameter", "units": "1"}),
         "n_vertices": (("branch",), np.array([len(b.points) for b in branches])),
         "periods_reached": (("branch",), np.array([b.levels_reached * step for b in branches])),
         "invariance_error": (("branch",), np.array([b.info["inv_max"] for b in branches]),
                              {"long_name": inv_what, "units": "1"}),
         "invariance_error_median": (("branch",),
                                     np.array([b.info["inv_med"] for b in branches])),
         "invariance_chords": (("branch",), np.array([b.info["inv_chords"] for b in branches]),
                               {"long_name": "chords whose midpoint's image is measured"}),
         "map_evaluations": (("branch",), np.array([b.evaluations * step for b in branches])),
         "n_kinks": (("branch",), np.array([b.n_kinks for b in branches])),
         "join_gap": (("branch",), np.array([b.join_gap for b in branches]),
                      {"long_name": "largest gap where one level joins the next (the seed's "
                                    "O(alpha^2) error, stretched along the branch)",
                       "units": "1"}),
         "n_unresolved": (("branch",), np.array([b.n_unresolved for b in branches]),
                          {"long_name": "intervals left unsplit at the tau_min limit (the map "
                                        "amplifies round-off there; accuracy lost)"}),
         "stopped_by": (("branch",), np.array([b.stopped_by for b in branches]),
                        {"long_name": "what stopped the branch: arc_length (reached), or the "
                                      "limit periods, max_evaluations or max_vertices"})},
        coords={"branch": ["+", "-"], "coord": ["x", "y", "z"]}, attrs=attrs)
