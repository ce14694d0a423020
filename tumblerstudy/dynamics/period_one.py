"""Period-one curves Upsilon of paper §4.1 (Fig. p1_curv_exmpl), from the analytic surfaces.

Surfaces (graphs ``y = Y(x, z)`` over the disk ``x^2 + z^2 < 1``, NaN outside their domain)

* bowl ``Sigma_1`` (Eq. sigma_1): ``x^2 + y^2 + c1 z^2 = c1``, ``y = -sqrt(c1 (1 - z^2) - x^2)``,
  in the bulk of the z rotation (``y <= -delta_z``), ``c1 = c(eps_z, theta_z)`` (Eq. c_bowls);
* cap ``Sigma^_1``: ``y delta_z + y^2/2 = delta_z(0, z)^2 (d1^2/2 - d1)`` (Eqs. y0_p1_fl,
  surf_fl_z), solved for the root in the layer:
  ``y = eps_z (sqrt(A1^2 - x^2) - sqrt(L^2 - x^2))``, ``A1 = (1 - d1) L(z)``, ``L(z) = sqrt(1 - z^2)``
  (the same quadratic, written without cancellation; ``z`` is the parameter of the
  family of sections, as in the paper), defined for ``|x| <= A1``;
* ``Sigma_2``, ``Sigma^_2``: the same with ``x`` and ``z`` exchanged, ``(eps_x, theta_x)``
  (Eqs. sigma_2, surf_fl_x).

A surface exists only where the bowl formulas are valid (``eps pi <= theta <= (1+eps) pi``,
:func:`tumblerstudy.analytic.bowl_valid`).

Intersections
    For each pair (surface of the z rotation, surface of the x rotation) the curve is the
    zero set of ``F(x, z) = Y_z(x, z) - Y_x(x, z)``.  Its topology and order come from a
    marching-squares contour of ``F`` on a ``resolution x resolution`` grid
    (contourpy, the contouring library matplotlib uses); every vertex is then moved onto
    the exact zero set by a safeguarded root finder in numpy: bracket a sign change of
    ``F`` along the normal ``grad F`` within two grid steps and bisect to the last bit.
    The paper's Upsilon is ``(Sigma_1 ∩ Sigma_2) ∪ (Sigma^_1 ∩ Sigma^_2)``
    (regions ``"bulk"`` and ``"layer"``).  In the non-symmetric case the layers differ and
    the mixed intersections ``Sigma_1 ∩ Sigma^_2`` (``"bulk_z_layer_x"``: bulk of the z
    rotation, layer of the x rotation) and ``Sigma^_1 ∩ Sigma_2`` (``"layer_z_bulk_x"``)
    are period-one points of both rotations too; the paper does not discuss them, they
    are reported with their own region label.  Polylines are split where ``xz`` changes
    sign (the parabolic points) and resampled to ``vertices`` points equally spaced in
    arc length, each refined again.  The contour stops short of the edge of the
    surfaces' domain (interface, wall, end of a cap: there the graphs have vertical
    tangents) and fragments along the thin band between two unequal interfaces, so with
    ``extend_ends`` (the default) every piece is put on the smooth 3D system of its two
    surface equations (:func:`_band_system`) and followed by predictor-corrector steps
    (tangent ``grad G_z x grad G_x``, minimum-norm Newton correction) to the edge of its
    region, the last step bisected onto the interface or the wall; fragments it then
    covers are dropped and the pieces are resampled in 3D.  In the non-symmetric case the
    bulk pieces, the bridging pieces through the band and the layer pieces then join end
    to end (to ~1e-12): one connected curve (tests/test_period_one_curves.py).

Type
    ``type_rule``: the paper's symmetry rule (§4.1, [smow08, App. E]): normally
    hyperbolic where ``xz > 0``, normally elliptic where ``xz < 0``.
    ``type_jacobian``: from the central-difference Jacobian of Phi (Appendix C,
    ``h = 1e-6``) at each vertex at least ``4 h`` away from both interfaces: one
    eigenvalue is 1 (along the curve), the other two have ``s = lambda_2 + lambda_3``;
    hyperbolic if ``|s| > 2 + tol``, elliptic if ``|s| < 2 - tol``; the curve's type is
    the majority over its vertices.  ``agree`` says whether the two coincide.
    :attr:`Curve.type` is the rule's type on the paper's Upsilon and the Jacobian's on the
    mixed intersections.

    What the check finds (tests/test_period_one_curves.py): on the paper's three examples
    of Fig. p1_curv_exmpl the rule and the Jacobian agree on every bulk and layer curve;
    in the symmetric cases vertex by vertex away from ``xz = 0``, in the non-symmetric
    case (c) on the bulk curves vertex by vertex and on the layer curves for
    all but 6 % of the vertices (the change of type is shifted slightly off ``xz = 0``;
    the share is re-measured by ``tumblerstudy findings --only p1_curve_types``).  On
    the mixed intersections of case (c) the rule is reversed: the Jacobian finds them
    normally elliptic where ``xz > 0`` and hyperbolic where ``xz < 0``.

Check against the exact map: ``residual`` is ``max |Phi X - X|`` over each polyline.

Methods: every ``[method] kind`` is accepted and none enters: the curves come from the
analytic surfaces, and the Jacobian type and the residual are checks against the exact
map (the reference the surfaces describe), so a study may combine ``period_one_curves``
with outputs that honour an integrator and gets the same values as with ``kind = "exact"``.
"""


from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import analytic
from ..model import jacobian as _jacobian
from ..model import exact as _exact

REGIONS = ("bulk", "layer", "bulk_z_layer_x", "layer_z_bulk_x")
TYPES = ("none", "hyperbolic", "elliptic", "parabolic")
_PAIRS = (("bowl_z", "bowl_x", "bulk"), ("cap_z", "cap_x", "layer"),
          ("bowl_z", "cap_x", "bulk_z_layer_x"), ("cap_z", "bowl_x", "layer_z_bulk_x"))


@dataclass
class Curve:
    """One ordered polyline of period-one points."""

    points: np.ndarray            #: (n, 3) ordered vertices (x, y, z)
    region: str                   #: one of :data:`REGIONS`
    type_rule: str                #: "hyperbolic" / "elliptic" by the xz sign rule
    type_jacobian: str            #: majority type from the Jacobian ("none" if undetermined)
    trace: np.ndarray             #: (n,) lambda_2 + lambda_3 (NaN where not evaluated)
    residual: float               #: max |Phi X - X| over the vertices

    @property
    def agree(self) -> bool:
        return self.type_rule == self.type_jacobian

    @property
    def type(self) -> str:
        """The paper's rule on Upsilon (bulk, layer); the Jacobian's type on mixed pieces."""
        return self.type_rule if self.region in ("bulk", "layer") else self.type_jacobian


@dataclass
class PeriodOneCurves:
    """Result of :func:`period_one_curves`: the protocol and its list of :class:`Curve`."""

    eps_z: float
    eps_x: float
    theta_z: float
    theta_x: float
    curves: list = field(default_factory=list)

    def select(self, region=None, type=None):
        return [c for c in self.curves if (region is None or c.region == region)
                and (type is None or c.type == type)]

    @property
    def max_residual(self) -> float:
        return max((c.residual for c in self.curves), default=float("nan"))


# --------------------------------------------------------------------------- surfaces
def _surfaces(ez, ex, tz, tx):
    """Graph functions ``Y(x, z)`` of the four surfaces (NaN outside their domains)."""
    c1 = float(analytic.c(ez, tz))
    c3 = float(analytic.c(ex, tx))
    a1 = 1.0 - float(analytic.d(ez, tz))      # A1 / L(z)
    a3 = 1.0 - float(analytic.d(ex, tx))
    ok_z = bool(analytic.bowl_valid(ez, tz))
    ok_x = bool(analytic.bowl_valid(ex, tx))

    def wall(x, z):
        return np.clip(1.0 - x * x - z * z, 0.0, None)

    # each graph in the section of its rotation: ``u`` across it (x for z, z for x), ``v``
    # along the axis; ``w = wall(x, z)`` and ``q2 = x^2 + z^2`` are computed in (x, z) order
    def bowl(c, eps, ok_axis, u, v, w):
        with np.errstate(invalid="ignore"):
            q = c * (1.0 - v) * (1.0 + v) - u * u
            y = -np.sqrt(q)
            ok = (q >= 0.0) & (y <= -eps * np.sqrt(w)) & ok_axis
        return np.where(ok, y, np.nan)

    def cap(a, eps, ok_axis, u, v, w, q2):
        with np.errstate(invalid="ignore"):
            A2 = a * a * (1.0 - v) * (1.0 + v)
            q = A2 - u * u
            y = eps * (np.sqrt(q) - np.sqrt(w))
            ok = (q > 0.0) & (q2 < 1.0) & ok_axis
        return np.where(ok, y, np.nan)

    def bowl_z(x, z):
        return bowl(c1, ez, ok_z, x, z, wall(x, z))

    def bowl_x(x, z):
        return bowl(c3, ex, ok_x, z, x, wall(x, z))

    def cap_z(x, z):
        return cap(a1, ez, ok_z, x, z, wall(x, z), x * x + z * z)

    def cap_x(x, z):
        return cap(a3, ex, ok_x, z, x, wall(x, z), x * x + z * z)

    return {"bowl_z": bowl_z, "bowl_x": bowl_x, "cap_z": cap_z, "cap_x": cap_x}


def _refine(F, p, h, iters=60):
    """Move points ``p`` (``(n, 2)`` as ``(x, z)``) onto ``F = 0`` along ``grad F``.

    Brackets a sign change on ``t in [-2h, 2h]`` (17 samples, the one nearest 0 wins),
    then bisects.  Points without a bracket (next to the edge of ``F``'s domain, where the
    samples on one side are undefined) are retried with brackets 16 and 256 times
    smaller.  Returns ``(points, ok)``; ``ok`` is False where no bracket was found.
    """
    p = np.asarray(p, float)
    out = p.copy()
    # points already on the zero set to round-off (e.g. curve ends refined before, which
    # sit on the domain edge where no two-sided bracket exists) are kept as they are
    f0 = np.abs(F(p[:, 0], p[:, 1]))
    ok = f0 <= 1e-15
    todo = np.flatnonzero(~ok)
    for scale in (1.0, 1.0 / 16, 1.0 / 256):
        if todo.size == 0:
            break
        q, good = _refine_once(F, p[todo], h * scale, iters)
        out[todo[good]] = q[good]
        ok[todo[good]] = True
        todo = todo[~good]
    return out, ok


def _refine_once(F, p, h, iters):
    g = 1e-7 if h > 1e-6 else 0.1 * h
    gx = (F(p[:, 0] + g, p[:, 1]) - F(p[:, 0] - g, p[:, 1])) / (2 * g)
    gz = (F(p[:, 0], p[:, 1] + g) - F(p[:, 0], p[:, 1] - g)) / (2 * g)
    # one-sided differences where a central one pokes out of the domain
    f0 = F(p[:, 0], p[:, 1])
    gx = np.where(np.isfinite(gx), gx, np.where(np.isfinite(F(p[:, 0] + g, p[:, 1])),
                                                (F(p[:, 0] + g, p[:, 1]) - f0) / g,
                                                (f0 - F(p[:, 0] - g, p[:, 1])) / g))
    gz = np.where(np.isfinite(gz), gz, np.where(np.isfinite(F(p[:, 0], p[:, 1] + g)),
                                                (F(p[:, 0], p[:, 1] + g) - f0) / g,
                                                (f0 - F(p[:, 0], p[:, 1] - g)) / g))
    nrm = np.hypot(gx, gz)
    good = np.isfinite(nrm) & (nrm > 0)
    nx = np.where(good, gx / np.where(good, nrm, 1.0), 1.0)
    nz = np.where(good, gz / np.where(good, nrm, 1.0), 0.0)
    ts = np.linspace(-2 * h, 2 * h, 17)
    vals = F(p[:, 0, None] + ts * nx[:, None], p[:, 1, None] + ts * nz[:, None])  # (n, 17)
    sgn = np.sign(vals)
    change = (sgn[:, :-1] * sgn[:, 1:] <= 0) & np.isfinite(vals[:, :-1]) & np.isfinite(vals[:, 1:])
    mid = 0.5 * (ts[:-1] + ts[1:])
    dist = np.where(change, np.abs(mid), np.inf)
    k = np.argmin(dist, axis=1)
    rows = np.arange(len(k))
    ok = np.isfinite(dist[rows, k])
    lo = ts[k].copy()
    hi = ts[k + 1].copy()
    flo = vals[rows, k]
    for _ in range(iters):
        m = 0.5 * (lo + hi)
        fm = F(p[:, 0] + m * nx, p[:, 1] + m * nz)
        left = np.sign(fm) == np.sign(flo)
        lo = np.where(left, m, lo)
        flo = np.where(left, fm, flo)
        hi = np.where(left, hi, m)
    fhi = F(p[:, 0] + hi * nx, p[:, 1] + hi * nz)
    t = np.where(~np.isfinite(fhi) | (np.abs(flo) <= np.abs(fhi)), lo, hi)
    out = np.column_stack([p[:, 0] + t * nx, p[:, 1] + t * nz])
    return out, ok & np.isfinite(F(out[:, 0], out[:, 1]))


def _resample(xz, n):
    seg = np.hypot(*np.diff(xz, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] == 0.0:
        return xz[:1].repeat(n, axis=0)
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, xz[:, 0]), np.interp(u, s, xz[:, 1])])


def _split_xz(xz):
    """Split an ordered polyline where ``x z`` changes sign (a vertex with ``xz = 0`` ends
    one piece and starts the next)."""
    sg = np.sign(xz[:, 0] * xz[:, 1])
    pieces, start, cur = [], 0, 0.0
    for i, si in enumerate(sg):
        if si == 0.0:
            if i > start:
                pieces.append(xz[start:i + 1])
            start, cur = i, 0.0
        elif cur != 0.0 and si != cur:
            pieces.append(xz[start:i])
            start, cur = i, si
        else:
            cur = si
    pieces.append(xz[start:])
    return [pc for pc in pieces if len(pc) >= 2]


def _classify_trace(s, tol):
    a = np.abs(s)
    return np.where(~np.isfinite(s), 0, np.where(a > 2 + tol, 1, np.where(a < 2 - tol, 2, 3)))


def _drop_overlaps(lines, tol):
    """Remove vertices lying within ``tol`` of a longer line (fragmented contours along a
    domain edge cover the same curve twice); returns the contiguous runs left that are
    at least ``4 tol`` long (shorter scraps of a fragmented contour are dropped)."""
    out = []
    kept = np.zeros((0, lines[0].shape[1])) if lines else None
    for xz in sorted(lines, key=len, reverse=True):
        if len(kept):
            d = np.min(np.hypot(xz[:, None, 0] - kept[None, :, 0], xz[:, None, 1] - kept[None, :, 1]),
                       axis=1)
            free = d > tol
        else:
            free = np.ones(len(xz), bool)
        edges = np.flatnonzero(np.diff(np.r_[0, free.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2]):
            run = xz[a:b]
            if b - a >= 3 and np.hypot(*np.diff(run, axis=0).T).sum() >= 4 * tol:
                out.append(run)
        kept = np.vstack([kept, xz[free]])
    return out


def _near_edge(F, p, h):
    """True where ``F`` is undefined somewhere within ``1.5 h`` of ``p`` (a domain edge)."""
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    qx = p[0] + 1.5 * h * np.cos(ang)
    qz = p[1] + 1.5 * h * np.sin(ang)
    return not np.isfinite(F(qx, qz)).all()


def _extend_ends(F, xz, h, steps=6, bisect=16):
    """Continue an ordered zero line of ``F`` beyond its ends up to the edge of ``F``'s domain.

    The marching-squares contour stops one grid cell short of a domain edge (the
    interface, the wall, the end of a cap).  At an end near an edge, predictor steps of
    ``h/2`` along the tangent, each corrected onto ``F = 0`` by :func:`_refine`, are taken
    until the correction fails; the last step is then bisected (``bisect`` halvings).
    Close to the edge the one-sided correction itself fails first, so the curve still
    ends short of the edge (by much less than a grid cell); :func:`_continue_in_band`
    then takes it onto the edge in 3D.  Ends away from an edge (e.g. at the saddle where
    branches cross) are left alone.
    """
    out = [xz]
    for end in (0, 1):
        line = out[0] if end == 1 else out[0][::-1]
        p = line[-1]
        back = line[:-1][np.hypot(*(line[:-1] - p).T) > 1e-3 * h]
        if back.size == 0 or not _near_edge(F, p, h):
            continue
        q = back[-1]
        added = []
        for _ in range(steps):
            t = (p - q) / np.hypot(*(p - q))
            nxt, ok = _refine_once(F, (p + 0.5 * h * t)[None], 0.25 * h, 60)
            if not ok[0] or np.hypot(*(nxt[0] - p)) > h:
                def at(mid):
                    cand, ok = _refine_once(F, (p + mid * t)[None], 0.25 * mid + 1e-15, 45)
                    good = ok[0] and np.hypot(*(cand[0] - p)) <= 2 * mid + 1e-15
                    return cand[0] if good else None
                best = _bisect_step(at, 0.5 * h, bisect)
                if best is not None:
                    added.append(best)
                break
            q, p = p, nxt[0]
            added.append(p)
        if added:
            line = np.vstack([line, np.array(added)])
        out[0] = line if end == 1 else line[::-1]
    return out[0]


# bridging pieces (continuation through a band) live in ._p1c_bridge
from ._p1c_bridge import (_band_system, _bisect_step, _newton, _tangent,  # noqa: E402,F401
                          _continue_in_band, _resample3)


def period_one_curves(protocol, resolution=401, vertices=100, parabolic_tol=1e-3,
                      jacobian_h=1e-6, regions=REGIONS, extend_ends=True):
    """Period-one curves of ``protocol`` (a :class:`tumblerstudy.Protocol` or 4-tuple).

    Returns :class:`PeriodOneCurves`; see the module docstring for the method.
    ``extend_ends`` continues every piece from the contour's last cell to the edge of its
    region (interface, wall) by predictor-corrector steps in 3D (onto the edge to
    round-off), so that the pieces join.  ``regions`` selects which intersections are computed (default all four; the paper's
    Upsilon is ``("bulk", "layer")``).
    """
    from ..model.api import _as_protocol

    import contourpy

    p = _as_protocol(protocol)
    ez, ex, tz, tx = p.eps_z, p.eps_x, p.theta_z, p.theta_x
    S = _surfaces(ez, ex, tz, tx)
    res = PeriodOneCurves(ez, ex, tz, tx)
    n = int(resolution)
    g = np.linspace(-1.0, 1.0, n)
    h = g[1] - g[0]
    X, Z = np.meshgrid(g, g, indexing="xy")
    for sa, sb, region in _PAIRS:
        if region not in regions:
            continue
        fa, fb = S[sa], S[sb]

        def F(x, z, fa=fa, fb=fb):
            return fa(x, z) - fb(x, z)

        vals = F(X, Z)
        if not np.isfinite(vals).any():
            continue
        gen = contourpy.contour_generator(g, g, np.ma.masked_invalid(vals),
                                          line_type=contourpy.LineType.Separate)
        lines = []
        for line in gen.lines(0.0):
            if len(line) < 3:
                continue
            xz, ok = _refine(F, line, h)
            xz = xz[ok]
            if len(xz) < 3:
                continue
            if extend_ends and region in ("bulk", "layer"):
                # (the mixed pieces run along the edge of their thin domain, where the
                # contour is fragmented; continuing fragments would make them overlap)
                xz = _extend_ends(F, xz, h)
            lines.append(xz)
        if region not in ("bulk", "layer"):
            lines = _drop_overlaps(lines, 0.5 * h)
        if extend_ends and lines:
            _bridge(lines, fa, region, ez, ex, tz, tx, h, int(vertices), p, parabolic_tol,
                    jacobian_h, res)
            continue
        for xz in lines:
            for piece in _split_xz(xz):
                if len(piece) < 3:
                    continue
                rs, ok = _refine(F, _resample(piece, int(vertices)), h)
                rs = rs[ok]
                if len(rs) < 2:
                    continue
                res.curves.append(_make_curve(rs, fa, region, p, parabolic_tol, jacobian_h))
    return res


def _bridge(lines, fa, region, ez, ex, tz, tx, h, vertices, p, tol, hj, res):
    """The mixed pieces, continued in 3D across the band between the two interfaces.

    The contour of the graphs' difference is fragmented along the band (the zero line runs
    close to the edge of its domain), so each fragment is put on the smooth system of
    :func:`_band_system`, followed to the band's edges (the interfaces, where it meets
    the bulk and the layer pieces), and the fragments it then covers are dropped.
    """
    G, J, margin = _band_system(region, ez, ex, float(analytic.c(ez, tz)), float(analytic.c(ex, tx)),
                                float(analytic.d(ez, tz)), float(analytic.d(ex, tx)))
    full = []
    for xz in lines:
        P = np.column_stack([xz[:, 0], fa(xz[:, 0], xz[:, 1]), xz[:, 1]])
        P, ok = _newton(G, J, P[np.isfinite(P[:, 1])])
        P = P[ok]
        if len(P) < 3:
            continue
        full.append(_continue_in_band(G, J, margin, P, 0.25 * h))
    # as (x, z, y) columns: _drop_overlaps and _split_xz look at the first two
    swapped = [P[:, [0, 2, 1]] for P in full]
    if region not in ("bulk", "layer"):
        swapped = _drop_overlaps(swapped, 0.5 * h)
    for Q in swapped:
        for piece in _split_xz(Q):
            if len(piece) < 3:
                continue
            rs = _resample3(piece[:, [0, 2, 1]], vertices, G, J)
            if len(rs) >= 2:
                res.curves.append(_make_curve(rs[:, [0, 2]], fa, region, p, tol, hj, pts=rs))


def _make_curve(xz, fa, region, p, tol, hj, pts=None):
    x, z = xz[:, 0], xz[:, 1]
    if pts is None:
        pts = np.column_stack([x, fa(x, z), z])
    y = pts[:, 1]
    out = np.empty_like(pts)
    _exact.iterate_kernel(np.ascontiguousarray(pts), p.eps_z, p.eps_x, p.theta_z, p.theta_x, 1, out)
    residual = float(np.max(np.abs(out - pts)))
    # Jacobian only where the stencil stays inside one region of both rotations and the ball
    w = np.clip(1.0 - x * x - z * z, 0.0, None)
    clear = ((np.abs(y + p.eps_z * np.sqrt(w)) > 4 * hj) & (np.abs(y + p.eps_x * np.sqrt(w)) > 4 * hj)
             & (np.sqrt(np.einsum("ij,ij->i", pts, pts)) < 1 - 4 * hj) & (y < -4 * hj))
    trace = np.full(len(pts), np.nan)
    if clear.any():
        J = _jacobian(pts[clear], p, h=hj)
        ev = np.linalg.eigvals(J)
        k = np.argmin(np.abs(ev - 1.0), axis=1)
        mask = np.ones_like(ev, dtype=bool)
        mask[np.arange(len(k)), k] = False
        trace[clear] = np.real(ev[mask].reshape(-1, 2).sum(axis=1))
    kinds = _classify_trace(trace, tol)
    counts = np.bincount(kinds[kinds > 0], minlength=4)
    tj = TYPES[int(np.argmax(counts))] if counts.sum() else "none"
    xzm = np.median(x * z)
    tr = "hyperbolic" if xzm > 0 else ("elliptic" if xzm < 0 else "parabolic")
    return Curve(points=pts, region=region, type_rule=tr, type_jacobian=tj, trace=trace,
                 residual=residual)


