"""Classification of period-one points (Appendix C) and the ``[method]`` refinement.

Shared by the ``fixed_points`` output (:mod:`tumblerstudy.scenes.fixed_points`), the
manifolds and fibres (:mod:`tumblerstudy.dynamics.manifolds`, :mod:`.fibers`) and the
``connections`` output.
"""

from __future__ import annotations

import numpy as np

from .surface import _to_points, bulk_disk_radius2

KIND_NONE, KIND_HYPERBOLIC, KIND_ELLIPTIC, KIND_PARABOLIC, KIND_UNRESOLVED = 0, 1, 2, 3, 4
KIND_NAMES = {KIND_HYPERBOLIC: "hyperbolic", KIND_ELLIPTIC: "elliptic",
              KIND_PARABOLIC: "parabolic", KIND_UNRESOLVED: "unresolved"}

def _interface_margin(pts, eps_z, eps_x, theta_z):
    """Smallest vertical distance from the layer interfaces of the point and of ``P_z X``.

    ``Phi`` is continuous but not differentiable where ``X`` or the intermediate point
    ``P_z X`` lies on an interface (the velocity jumps there), so a central difference
    is valid only while the stencil's images stay on one side.
    """
    ys = [pts]
    mid = np.empty_like(pts)
    from ..model.exact import single_axis_kernel
    single_axis_kernel(np.ascontiguousarray(pts), eps_z, theta_z, 0, mid)
    ys.append(mid)
    m = np.full(len(pts), np.inf)
    for q in ys:
        w = np.sqrt(np.clip(1.0 - q[:, 0] ** 2 - q[:, 2] ** 2, 0.0, None))
        for e in (eps_z, eps_x):
            m = np.minimum(m, np.abs(q[:, 1] + e * w))
    return m


def _richardson(pts, prot, h, meth=None):
    if meth is not None:
        return (4.0 * _method_jacobian(meth, pts, prot, 0.5 * h)
                - _method_jacobian(meth, pts, prot, h)) / 3.0
    from ..model import jacobian

    n = len(pts)
    return (4.0 * jacobian(pts, prot, h=0.5 * h) - jacobian(pts, prot, h=h)).reshape(n, 3, 3) / 3.0


# --------------------------------------------------------------------------- other methods

#: exact32: the float32 map is piecewise constant on the scale of its rounding (~6e-8), so
#: its central differences need a step far above it: ``h >= EXACT32_H`` (Richardson at
#: ``h, h/2``: noise ~1e-7/h ~ 1e-4 in the entries), and the volume check is loosened to
#: ``EXACT32_DET_TOL``.  The float64 methods (rk4, dopri5) use ``jacobian_h`` and the
#: exact path's ``det_tol`` (measured at eps = 0.15, theta = pi, rbar = 0.6: their
#: ``det - 1`` is ~2e-9 with h = 1e-6).
EXACT32_H = 4e-3
EXACT32_DET_TOL = 1e-3
#: Gauss-Newton steps of the refinement on the method's map, and its FD step (float64).
METHOD_NEWTON_STEPS = 8
METHOD_NEWTON_H = 1e-6


def get_method_of(method):
    """The integrator of a ``[method]`` dict, or ``None`` for the exact map."""
    kind = (method or {}).get("kind", "exact")
    if kind == "exact":
        return None
    from ..model.integrators import get_method

    return get_method(kind, **{k: v for k, v in method.items() if k != "kind"})


def _method_fd(meth, h, det_tol):
    if meth.name == "exact32":
        return max(h, EXACT32_H), max(det_tol, EXACT32_DET_TOL)
    return h, det_tol


def _method_map(meth, pts, eps_z, eps_x, theta_z, theta_x):
    """One period of the method (float64 result); raises the method's errors
    (``StiffnessError`` for an unfit rk4 ``dt``, ``NonConvergenceError`` for dopri5)."""
    pts = np.ascontiguousarray(np.asarray(pts, float).reshape(-1, 3))
    return np.asarray(meth.iterate(pts, eps_z, eps_x, theta_z, theta_x, 1), dtype=float)


def _method_jacobian(meth, pts, prot, h):
    """Central-difference Jacobian of the method's Phi at each row of ``pts``, ``(n, 3, 3)``."""
    n = pts.shape[0]
    stencil = np.repeat(pts[:, None, :], 6, axis=1)
    for j in range(3):
        stencil[:, 2 * j, j] += h
        stencil[:, 2 * j + 1, j] -= h
    out = _method_map(meth, stencil.reshape(-1, 3), prot.eps_z, prot.eps_x, prot.theta_z,
                      prot.theta_x).reshape(n, 6, 3)
    J = np.empty((n, 3, 3))
    for j in range(3):
        J[:, :, j] = (out[:, 2 * j] - out[:, 2 * j + 1]) / (2.0 * h)
    return J


def refine_with_method(meth, points, eps_z, eps_x, theta_z, theta_x, rbar,
                       steps=METHOD_NEWTON_STEPS):
    """Move each point (on the shell ``rbar``) to the least-squares fixed point of the method's Phi.

    Damped Gauss-Newton (as in the exact ``other`` search) on the 3-vector
    ``Phi_m(X(x, z)) - X(x, z)`` over the shell parametrisation ``(x, z)``, with a
    central-difference Jacobian of the method map (``METHOD_NEWTON_H``; ``EXACT32_H`` for
    ``exact32``), at most ``steps`` steps, stopping when no halving of the step decreases
    the residual.  The method map does not keep the shell exactly, so the residual need
    not reach 0: it is what the method's error leaves.  Returns ``(pts, residual)``:
    the refined points ``(n, 3)`` and ``max |Phi_m X - X|`` there.
    """
    pts = np.asarray(points, float).reshape(-1, 3)
    n = len(pts)
    if n == 0:
        return pts.copy(), np.empty(0)
    h = EXACT32_H if meth.name == "exact32" else METHOD_NEWTON_H
    rho2 = bulk_disk_radius2(rbar, eps_z, eps_x)
    args = (eps_z, eps_x, theta_z, theta_x)

    def on_shell(xz):
        return _to_points(xz, rbar)

    xz = pts[:, [0, 2]].copy()
    r = _method_map(meth, on_shell(xz), *args) - on_shell(xz)
    nrm = np.linalg.norm(r, axis=1)
    active = np.ones(n, bool)
    for _ in range(steps):
        idx = np.flatnonzero(active & (nrm > 0.0))
        if idx.size == 0:
            break
        st = np.repeat(xz[idx][:, None, :], 4, axis=1)
        st[:, 0, 0] += h
        st[:, 1, 0] -= h
        st[:, 2, 1] += h
        st[:, 3, 1] -= h
        sp = on_shell(st.reshape(-1, 2))
        rs = (_method_map(meth, sp, *args) - sp).reshape(idx.size, 4, 3)
        for q, i in enumerate(idx):
            J = np.stack([(rs[q, 0] - rs[q, 1]) / (2 * h), (rs[q, 2] - rs[q, 3]) / (2 * h)], axis=1)
            d, *_ = np.linalg.lstsq(J, -r[i], rcond=None)
            lam, ok = 1.0, False
            for _ in range(12):
                xn = xz[i] + lam * d
                if xn @ xn < rho2:
                    pn = on_shell(xn[None])
                    rn = _method_map(meth, pn, *args)[0] - pn[0]
                    nn = float(np.linalg.norm(rn))
                    if nn < nrm[i]:
                        xz[i], r[i], nrm[i], ok = xn, rn, nn, True
                        break
                lam *= 0.5
            if not ok or lam * np.abs(d).max() < 1e-15:
                active[i] = False
    return on_shell(xz), np.abs(r).max(axis=1)


def classify(points, eps_z, eps_x, theta_z, theta_x, h=1e-6, parabolic_tol=1e-6, det_tol=1e-6,
             h_min=1e-9, method=None):
    """FD-Jacobian (Appendix C) classification of fixed points.

    Central differences at ``h`` and ``h/2`` combined by one Richardson step.  The step is
    reduced below ``h`` where the point (or ``P_z X``) is so close to a layer interface
    that the images of the stencil would cross it: ``h <= margin / (8 max|J|)``, not
    below ``h_min``.  A point whose Jacobian fails Appendix C's volume check
    ``|det - 1| <= det_tol`` (or needs ``h < h_min``) is ``unresolved`` (kind 4).

    Returns a dict of arrays: ``kind`` (1 hyperbolic, 2 elliptic, 3 parabolic,
    4 unresolved), ``s`` (``tr(D Phi) - 1 = lambda_2 + lambda_3``), ``det_error``
    (``det - 1``), ``unit_error`` (distance of the eigenvalue closest to 1 from 1),
    ``h`` (the step used), ``eigenvalues`` (``(n, 3)`` complex: the one closest to 1
    first, then the other two by decreasing modulus) and ``jacobian`` (``(n, 3, 3)``).

    ``method``: ``None`` (the exact map) or an integrator
    (:func:`tumblerstudy.model.integrators.get_method`) whose map's Jacobian is used
    (central differences of ``method.iterate``; see :func:`_method_fd` for its step and
    volume tolerance).
    """
    from ..protocol import Protocol

    pts = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
    n = pts.shape[0]
    res = dict(kind=np.zeros(n, int), s=np.full(n, np.nan), det_error=np.full(n, np.nan),
               unit_error=np.full(n, np.nan), h=np.full(n, np.nan),
               eigenvalues=np.full((n, 3), np.nan + 0j), jacobian=np.full((n, 3, 3), np.nan))
    if n == 0:
        return res
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prot = Protocol(eps_z, eps_x, theta_z, theta_x)
    # Richardson removes the O(h^2) truncation error, which reaches ~1e-6 in the trace
    # near the stagnation streamline with h = 1e-6 alone.
    if method is not None:
        h, det_tol = _method_fd(method, h, det_tol)
    J = _richardson(pts, prot, h, method)
    margin = _interface_margin(pts, eps_z, eps_x, theta_z)
    jmax = np.abs(J).reshape(n, -1).max(axis=1)
    hs = np.minimum(h, margin / (8.0 * np.maximum(jmax, 1.0)))
    for i in np.flatnonzero(hs < h):
        if hs[i] >= h_min:
            J[i] = _richardson(pts[i:i + 1], prot, hs[i], method)[0]
    for i in range(n):
        lam = np.linalg.eigvals(J[i])
        j = int(np.argmin(np.abs(lam - 1.0)))
        # lambda_2 + lambda_3 = tr(D Phi) - lambda_1 with lambda_1 = 1 (Appendix C): the
        # trace is as accurate as the FD entries, whereas the eigenvalues of a nearly
        # parabolic (Jordan-like) matrix move by ~ (FD error)^(1/2..1/3).
        s = float(np.trace(J[i])) - 1.0
        res["s"][i] = s
        res["h"][i] = hs[i]
        res["det_error"][i] = float(np.real(np.linalg.det(J[i]))) - 1.0
        res["unit_error"][i] = float(abs(lam[j] - 1.0))
        rest = [lam[q] for q in range(3) if q != j]
        rest.sort(key=lambda v: -abs(v))
        res["eigenvalues"][i] = [lam[j], *rest]
        res["jacobian"][i] = J[i]
        if hs[i] < h_min or not abs(res["det_error"][i]) <= det_tol:
            res["kind"][i] = KIND_UNRESOLVED
        elif abs(s) > 2.0 + parabolic_tol:
            res["kind"][i] = KIND_HYPERBOLIC
        elif abs(s) < 2.0 - parabolic_tol:
            res["kind"][i] = KIND_ELLIPTIC
        else:
            res["kind"][i] = KIND_PARABOLIC
    return res


