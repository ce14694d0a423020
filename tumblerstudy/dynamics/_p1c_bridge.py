"""Bridging pieces of ``period_one_curves``: continuation of a curve through a band.

Where a period-one curve passes from one region pair to another (bulk/layer of each
rotation), the grid scan of :mod:`.period_one` leaves a gap; these functions
write the region's pieces as the zero set of two smooth functions of ``(x, y, z)``
(:func:`_band_system`) and continue the curve through the band by pseudo-arclength
Newton steps (:func:`_continue_in_band`).  Split from ``period_one.py`` (issue 9:
one idea per module); the names are re-exported there.
"""

from __future__ import annotations


import numpy as np


def _band_system(region, ez, ex, c1, c3, d1, d3):
    """The pieces of ``region`` as the zero set of two smooth functions of ``(x, y, z)``.

    Each rotation contributes the equation of the surface of its own region, in the
    paper's form: in its bulk the bowl (Eq. sigma_1: ``x^2 + y^2 + c1 z^2 = c1``), in its
    layer the cap (Eqs. y0_p1_fl, surf_fl_z: ``y delta_z + y^2/2 = eps_z^2 L(z)^2
    (d1^2/2 - d1)``); the same with x and z exchanged for the x rotation.  Both are
    analytic beyond the region, so the curve can be followed in 3D up to the region's
    edges (the interfaces), where the graphs ``Y(x, z)`` have vertical tangents and a
    contour of their difference stops short or fragments.  Returns ``(G, J, margin)``:
    values ``(n, 2)``, gradients ``(n, 2, 3)``, and the distance in ``y`` to the nearer
    of the two interfaces bounding the region (>= 0 inside).
    """
    in_layer = {"bulk": (False, False), "layer": (True, True),
                "bulk_z_layer_x": (False, True), "layer_z_bulk_x": (True, False)}[region]

    def parts(p, axis):
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        u, v = (x, z) if axis == "z" else (z, x)       # u: flow direction, v: the axis
        eps, c, d = (ez, c1, d1) if axis == "z" else (ex, c3, d3)
        if in_layer[0 if axis == "z" else 1]:
            sw = np.sqrt(np.clip(1.0 - x * x - z * z, 1e-300, None))
            dl = eps * sw
            k = eps * eps * (0.5 * d * d - d)
            g = y * dl + 0.5 * y * y - k * (1.0 - v) * (1.0 + v)
            du = y * (-eps * u / sw)
            dv = y * (-eps * v / sw) + 2.0 * k * v
            dy = dl + y
        else:
            g = u * u + y * y - c * (1.0 - v) * (1.0 + v)
            du, dv, dy = 2.0 * u, 2.0 * c * v, 2.0 * y
        gx, gz = (du, dv) if axis == "z" else (dv, du)
        return g, np.stack([gx, dy, gz], axis=-1)

    def G(p):
        gz, _ = parts(p, "z")
        gx, _ = parts(p, "x")
        return np.stack([gz, gx], axis=-1)

    def J(p):
        _, jz = parts(p, "z")
        _, jx = parts(p, "x")
        return np.stack([jz, jx], axis=1)

    def margin(p):
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        sw = np.sqrt(np.clip(1.0 - x * x - z * z, 0.0, None))
        mz, mx = y + ez * sw, y + ex * sw          # > 0: in that rotation's layer
        return np.minimum(mz if in_layer[0] else -mz, mx if in_layer[1] else -mx)

    return G, J, margin


def _newton(G, J, p, iters=30, tol=1e-15):
    """Minimum-norm Newton steps onto ``G = 0``; returns ``(points, ok)``."""
    p = np.array(p, float, ndmin=2)
    for _ in range(iters):
        g = G(p)
        if np.all(np.abs(g) <= tol):
            break
        A = J(p)                                                      # (n, 2, 3)
        M = np.einsum("nij,nkj->nik", A, A)
        try:
            lam = np.linalg.solve(M, g[..., None])[..., 0]
        except np.linalg.LinAlgError:
            return p, np.zeros(len(p), bool)
        p = p - np.einsum("nij,ni->nj", A, lam)
    ok = np.all(np.abs(G(p)) <= 1e-12, axis=1) & np.all(np.isfinite(p), axis=1)
    return p, ok


def _tangent(J, p, ref):
    A = J(p[None])[0]
    t = np.cross(A[0], A[1])
    t /= np.linalg.norm(t)
    return t if np.dot(t, ref) >= 0 else -t


def _bisect_step(point_at, hi, n):
    """The point of the longest step in ``(0, hi]`` that ``point_at(length)`` accepts (a point,
    or ``None`` for a refused step), found by ``n`` bisections; ``None`` if none is accepted.
    The last step of a curve continued up to the edge of its domain (here and in
    :func:`.period_one._extend_ends`)."""
    lo, best = 0.0, None
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        cand = point_at(mid)
        if cand is None:
            hi = mid
        else:
            lo, best = mid, cand
    return best


def _continue_in_band(G, J, margin, line, step, max_steps=4000, bisect=50):
    """Follow ``G = 0`` from both ends of ``line`` (``(n, 3)``) to the edges of the band.

    Tangent predictor (``step`` long), Newton corrector; when a step leaves the band
    (or the ball, or ``y > 0``) its length is bisected ``bisect`` times so that the new
    end lies on the band's edge (an interface) to ``step / 2**bisect``.
    """
    def inside(q):
        return (margin(q[None])[0] >= 0.0) and (q @ q < 1.0) and (q[1] <= 0.0)

    out = line
    for end in (0, 1):
        seq = out if end == 1 else out[::-1]
        p = seq[-1]
        back = seq[:-1][np.linalg.norm(seq[:-1] - p, axis=1) > 1e-9]
        if back.size == 0:
            continue
        ref = p - back[-1]
        added = []
        for _ in range(max_steps):
            t = _tangent(J, p, ref)
            nxt, ok = _newton(G, J, p + step * t)
            if ok[0] and inside(nxt[0]) and np.linalg.norm(nxt[0] - p) < 2 * step:
                ref, p = nxt[0] - p, nxt[0]
                added.append(p)
                continue
            def at(mid):
                cand, ok = _newton(G, J, p + mid * t)
                good = ok[0] and inside(cand[0]) and np.linalg.norm(cand[0] - p) < 2 * mid + 1e-15
                return cand[0] if good else None
            best = _bisect_step(at, step, bisect)
            if best is not None:
                added.append(best)
            break
        if added:
            seq = np.vstack([seq, np.array(added)])
        out = seq if end == 1 else seq[::-1]
    return out


def _resample3(P, n, G, J):
    """``n`` vertices equally spaced in 3D arc length, moved back onto ``G = 0``; the two end
    vertices (on the band's edges) are kept as they are."""
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.linspace(0.0, s[-1], n)
    Q = np.column_stack([np.interp(u, s, P[:, k]) for k in range(3)])
    inner, ok = _newton(G, J, Q[1:-1])
    Q[1:-1] = inner
    keep = np.r_[True, ok, True]
    return Q[keep]
