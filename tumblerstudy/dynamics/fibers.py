"""Strong stable/unstable fibres of points on a normally hyperbolic period-one curve.

For any ``eps_z, eps_x`` (the non-symmetric case ``eps_z != eps_x`` included) the period
map ``Phi`` has curves of fixed points (paper §4.1).  On a normally hyperbolic one every
point ``p`` has ``D Phi(p)`` eigenvalues ``1`` (along the curve), ``lambda_u`` and
``lambda_s = 1 / lambda_u`` (volume preservation).  Its 2D unstable manifold is the union of
the one-dimensional *strong unstable fibres* ``W^uu(p)``; since ``p`` is fixed, each fibre is
itself invariant: ``Phi(W^uu(p)) = W^uu(p)``, and on it ``Phi`` acts like ``t -> lambda_u t``
near ``p``.  So a fibre is grown exactly like the 1D manifold of a hyperbolic point, with
the same fundamental-domain grower (:mod:`tumblerstudy.dynamics.grow`), in 3D and with no
projection on any surface.  ``W^ss(p)`` is the strong unstable fibre of ``Phi^{-1}``.

What this module gives

* :func:`curve_point`: a point polished onto the fixed-point curve (minimum-norm
  Gauss-Newton on ``Phi(X) - X``; the null direction of ``D Phi - I`` is dropped).
* :func:`fiber`: both branches of ``W^uu(p)`` (``kind="unstable"``) or ``W^ss(p)``
  (``"stable"``), with the tangency direction (eigenvector of the 3x3 Appendix-C Jacobian)
  and the measured invariance error (the distance of ``Phi`` of segment midpoints from the
  polyline; ``Phi^{-1}`` for ``W^ss``), as an :class:`xarray.Dataset` laid out like
  :func:`tumblerstudy.manifold`'s.
* :func:`section_trace`: the trace of the 2D manifold ``W^u(curve)`` (or ``W^s``) on a
  plane ``n . X = c``, *sampled* as the crossings of the fibres of a given set of curve
  points with the plane.  The crossings are not joined into curves: how densely the trace
  is covered is set by the number of curve points given (nothing adaptive across fibres).

What is not here: the 2D manifold as a meshed surface, lobes between 2D manifolds (paper
§6 names both as open), isolated fixed points of ``Phi`` hyperbolic in all three
directions (the paper does not consider them, §4 intro; none is searched for here).

In the symmetric case ``eps_z == eps_x`` the fibre of a point of the curve lies on that
point's invariant surface and is the 1D manifold :func:`tumblerstudy.manifold` grows there
(tests/test_fibers.py checks both: the conserved label along a fibre grown in 3D, and
agreement with :func:`~tumblerstudy.manifold`).
"""

from __future__ import annotations


import numpy as np

from .grow import check_curve_args, grow_curve
from . import surface as S
from .manifolds import PERIODS, NotHyperbolicError, _maps, _protocol, branches_dataset

__all__ = ["curve_point", "fiber_data", "fiber", "section_trace"]


def _jacobian(X, p, h):
    from .classify import classify

    cl = classify(X[None], p.eps_z, p.eps_x, p.theta_z, p.theta_x, h=h)
    return cl["jacobian"][0], cl["eigenvalues"][0], cl


def curve_point(point, protocol, *, steps=30, h=1e-7):
    """Polish ``point`` onto the nearest fixed point of ``Phi``: ``(X, |Phi X - X|_inf)``.

    Minimum-norm Gauss-Newton on ``F(X) = Phi(X) - X`` in 3D: ``D F`` (central differences,
    step ``h``) has one singular value ~0 (the curve's direction); it is dropped, so each
    step is normal to the curve.
    """
    p = _protocol(protocol)
    fwd, _ = _maps(p)
    X = np.asarray(point, float).reshape(3).copy()

    def F(Y):
        return fwd(Y, 1)[0] - Y

    r = F(X)
    for _ in range(int(steps)):
        if np.abs(r).max() < 1e-15:
            break
        J = np.empty((3, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            J[:, j] = (F(X + e) - F(X - e)) / (2 * h)
        U, s, Vt = np.linalg.svd(J)
        d = -(Vt[:2].T @ ((U[:, :2].T @ r) / s[:2]))
        lam, ok = 1.0, False
        for _ in range(20):
            Xn = X + lam * d
            rn = F(Xn)
            if np.linalg.norm(rn) < np.linalg.norm(r):
                X, r, ok = Xn, rn, True
                break
            lam *= 0.5
        if not ok:
            break
    return X, float(np.abs(r).max())


def fiber_data(point, protocol, *, fixed_tol=1e-10, hyperbolic_tol=1e-6, jacobian_h=1e-6,
               max_shift=1e-3):
    """The curve point, its eigenvalues and the eigenvectors of ``lambda_u``, ``lambda_s``, 1.

    Raises :class:`~tumblerstudy.dynamics.manifolds.NotHyperbolicError` for a point that is
    not (near) a fixed point, or whose non-unit eigenvalues are not real with
    ``|lambda_u| > 1 + hyperbolic_tol``.
    """
    from ..model.api import as_points

    p = _protocol(protocol)
    X = as_points(point, "point")[0].reshape(-1, 3)
    if X.shape[0] != 1:
        raise ValueError("fiber: point must be one (x, y, z)")
    X_in = X[0].copy()
    X, res = curve_point(X_in, p)
    shift = float(np.linalg.norm(X - X_in))
    if not shift <= max_shift:
        raise NotHyperbolicError(f"fiber: point is not on a period-one curve: the nearest "
                                 f"fixed point found is {shift:.3g} away (> max_shift = "
                                 f"{max_shift:g})")
    if not res <= fixed_tol:
        raise NotHyperbolicError(f"fiber: |Phi X - X| = {res:.3g} > fixed_tol = {fixed_tol:g} "
                                 "after polishing (not a fixed point of Phi)")
    J, lam, cl = _jacobian(X, p, jacobian_h)
    lu = lam[1]
    if (abs(lu.imag) > 0 or not abs(lu.real) > 1.0 + hyperbolic_tol
            or not np.all(np.isfinite(J))):
        raise NotHyperbolicError(
            "fiber: the point is not normally hyperbolic: eigenvalues of D Phi (other than "
            f"the unit one) {lam[1]:.6g}, {lam[2]:.6g}; need real |lambda| > 1 + "
            f"{hyperbolic_tol:g}")
    w, V = np.linalg.eig(J)

    def vec(target):
        v = np.real(V[:, int(np.argmin(np.abs(w - target)))])
        v /= np.linalg.norm(v)
        return v * (1.0 if v[int(np.argmax(np.abs(v)))] > 0 else -1.0)

    return dict(point=X, residual=res, lambda_u=float(lu.real), lambda_s=float(lam[2].real),
                v_u=vec(lu.real), v_s=vec(lam[2].real), v_curve=vec(lam[0].real),
                eigenvalues=lam, det_error=float(cl["det_error"][0]),
                unit_error=float(cl["unit_error"][0]), jacobian=J, protocol=p)


def fiber(point, protocol, kind="unstable", *, periods=PERIODS, arc_length=3.0, alpha=1e-6,
          dmax=0.01, amax=0.3, chord_tol=1e-5, dmin=1e-7, max_vertices=200_000,
          max_evaluations=5_000_000, fixed_tol=1e-10, hyperbolic_tol=1e-6, max_shift=1e-3):
    """Both branches of the strong unstable (or stable) fibre of a curve point.

    Arguments as for :func:`tumblerstudy.manifold` (``alpha``: the first vertex's
    distance from the point along the eigenvector).  Returns an :class:`xarray.Dataset`:
    ``position`` (``branch``, ``vertex``, ``coord``), ``arc_length``, ``period``, ``tau``,
    per branch ``n_vertices``, ``periods_reached``, ``invariance_error`` (max distance of
    ``Phi(W)`` from ``W``; ``Phi^{-1}`` for ``W^ss``), ``invariance_error_median``,
    ``map_evaluations``, ``n_kinks``, ``stopped_by``; attributes: the polished point, the
    three eigenvalues, the eigenvector grown along, the curve's tangent, the Jacobian's
    volume error ``det_error`` and the protocol.
    """

    check_curve_args("fiber", kind, periods, alpha, arc_length)
    hd = fiber_data(point, protocol, fixed_tol=fixed_tol, hyperbolic_tol=hyperbolic_tol,
                    max_shift=max_shift)
    p, X0 = hd["protocol"], hd["point"]
    fwd, inv = _maps(p)
    g1 = fwd if kind == "unstable" else inv
    lam = hd["lambda_u"] if kind == "unstable" else 1.0 / hd["lambda_s"]
    v = hd["v_u"] if kind == "unstable" else hd["v_s"]
    # in 3D, no projection; chords across either layer interface are split down to dmin
    branches, step = grow_curve(g1, X0, v, lam, periods=periods, arc_length=arc_length,
                                alpha=alpha, dmax=dmax, amax=amax, chord_tol=chord_tol,
                                dmin=dmin, max_vertices=max_vertices,
                                max_evaluations=max_evaluations,
                                crease=lambda P: S.interface_crossings(P, p.eps_z, p.eps_x),
                                who="fiber")
    lam3 = hd["eigenvalues"]
    return branches_dataset(branches, step, "fibre vertex", "arc length from the first vertex",
                            "max distance of Phi(W) from W (Phi^-1 for W^ss)",
                            attrs=dict(kind=kind, what="strong " + kind + " fibre of a point on a normally "
                   "hyperbolic period-one curve", fixed_point=X0.tolist(),
                   fixed_point_residual=hd["residual"], lambda_u=hd["lambda_u"],
                   lambda_s=hd["lambda_s"], eigenvalues_re=np.real(lam3).tolist(),
                   eigenvalues_im=np.imag(lam3).tolist(), det_error=hd["det_error"],
                   unit_error=hd["unit_error"], eigenvector=v.tolist(),
                   curve_tangent=hd["v_curve"].tolist(), map_step=step,
                   eps_z=p.eps_z, eps_x=p.eps_x, theta_z=p.theta_z, theta_x=p.theta_x,
                   alpha=alpha, dmax=dmax, amax=amax, chord_tol=chord_tol, dmin=dmin,
                   periods=int(periods), arc_length_target=float(arc_length)))


def _crossings(P, s, normal, offset):
    """Points where the polyline ``P`` (arc length ``s``) crosses ``normal . X = offset``."""
    f = P @ normal - offset
    i = np.flatnonzero((f[:-1] == 0) | (np.sign(f[:-1]) * np.sign(f[1:]) < 0))
    t = np.where(f[i] == 0, 0.0, f[i] / np.where(f[i] == f[i + 1], 1.0, f[i] - f[i + 1]))
    return P[i] + t[:, None] * (P[i + 1] - P[i]), s[i] + t * (s[i + 1] - s[i])


def section_trace(curve_points, protocol, kind="unstable", *, normal=(0.0, 1.0, 0.0),
                  offset=-0.3, **grow):
    """Trace of ``W^u`` (or ``W^s``) of a normally hyperbolic curve on a plane, sampled.

    ``curve_points``: ``(n, 3)`` points on (or within ``max_shift`` of) a normally
    hyperbolic period-one curve; each is polished, its fibre grown (:func:`fiber`,
    ``**grow`` passed on) and the crossings of both branches with the plane
    ``normal . X = offset`` located on the polyline (linear between vertices: error below
    the chord tolerance).  Points that are not normally hyperbolic are skipped and counted.

    Returns an :class:`xarray.Dataset` with dim ``crossing``: ``position``, ``fiber`` (index
    into ``curve_points``), ``branch`` (0 ``+``, 1 ``-``), ``arc_length`` along the fibre;
    and dim ``fiber``: ``base_point``, ``lambda_u``, ``invariance_error`` (max over both
    branches), ``n_crossings``; attribute ``skipped``.
    """
    import xarray as xr

    nrm = np.asarray(normal, float).reshape(3)
    if not np.linalg.norm(nrm) > 0:
        raise ValueError("section_trace: normal must be a nonzero 3-vector")
    nrm = nrm / np.linalg.norm(nrm)
    C = np.atleast_2d(np.asarray(curve_points, float))
    pos, fib, br, arc = [], [], [], []
    n = len(C)
    base = np.full((n, 3), np.nan)
    lamu = np.full(n, np.nan)
    inv = np.full(n, np.nan)
    ncross = np.zeros(n, np.int64)
    skipped = 0
    p = _protocol(protocol)
    for k, X in enumerate(C):
        try:
            ds = fiber(X, p, kind, **grow)
        except NotHyperbolicError:
            skipped += 1
            continue
        base[k] = ds.attrs["fixed_point"]
        lamu[k] = ds.attrs["lambda_u"]
        inv[k] = float(np.nanmax(ds.invariance_error.values))
        for j, b in enumerate(("+", "-")):
            m = int(ds.n_vertices.sel(branch=b))
            P = ds.position.sel(branch=b).values[:m]
            s = ds.arc_length.sel(branch=b).values[:m]
            P = np.vstack([base[k][None], P])
            s = np.concatenate([[0.0], s + np.linalg.norm(P[1] - P[0])])
            q, sq = _crossings(P, s, nrm, float(offset))
            pos.append(q)
            fib.append(np.full(len(q), k))
            br.append(np.full(len(q), j))
            arc.append(sq)
            ncross[k] += len(q)
    cat = (lambda a, w=None: np.concatenate(a) if a else np.zeros((0,) if w is None else (0, w)))
    return xr.Dataset(
        {"position": (("crossing", "coord"), cat(pos, 3),
                      {"long_name": "crossing of a fibre with the plane", "units": "1"}),
         "fiber": (("crossing",), cat(fib).astype(np.int64)),
         "branch": (("crossing",), cat(br).astype(np.int64), {"long_name": "0: +, 1: -"}),
         "arc_length": (("crossing",), cat(arc), {"long_name": "arc length along the fibre"}),
         "base_point": (("fiber", "coord"), base),
         "lambda_u": (("fiber",), lamu),
         "invariance_error": (("fiber",), inv),
         "n_crossings": (("fiber",), ncross)},
        coords={"coord": ["x", "y", "z"]},
        attrs=dict(kind=kind, normal=nrm.tolist(), offset=float(offset), skipped=skipped,
                   eps_z=p.eps_z, eps_x=p.eps_x, theta_z=p.theta_z, theta_x=p.theta_x))
