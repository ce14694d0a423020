"""KAM islands on the whole invariant surface (bulk shell + flowing-layer cap), symmetric case.

Extends :func:`tumblerstudy.dynamics.islands.shell_islands` (bulk elliptic points, rays
on the sphere ``|X| = rbar`` cut at the layer) in two ways:

* **layer (cap) elliptic points.**  In the symmetric case the points fixed by both
  rotations are the intersections of the z-streamline ``{z = z0, D = D0}`` with the
  x-streamline ``{x = x0, D = D0}``: each ``(x0, z0)`` of §4.2 gives one point on the bulk
  sheet and one on the cap (:mod:`tumblerstudy.dynamics.surface`), ``y`` from
  :func:`~tumblerstudy.dynamics.surface.sheet_y`.  The cap points are classified here
  from the Appendix-C Jacobian (``|tr DPhi - 1| < 2``: elliptic); their type need not be
  that of the bulk point above them.
* **rays that cross the interface.**  Seeds lie on *surface geodesics* from the elliptic
  point: on the bulk sheet exact great circles of ``|X| = rbar`` (the same seeds as
  ``shell_islands``), on the cap and after any crossing discrete straightest geodesics
  (step ``dr / substeps``: move along the tangent, project onto ``{D = D0}`` with
  :func:`~tumblerstudy.dynamics.surface.project`, carry the tangent by the minimal
  rotation between the two normals -- across the crease at the interface that rotation
  is about the crease line, i.e. the surface is unfolded there).  Seeds in the layer are
  tracked like any other (the exact map is defined everywhere), so a bulk island is
  followed across the interface instead of being cut.

Criteria, edges and ``truncated`` as in ``shell_islands`` (the ray now ends only at
``r_max``).  Area: ``sum_rays dphi int_0^{r*} J(r) dr`` with ``J`` the width of the
geodesic fan, ``J = rbar sin(r/rbar)`` exactly while a ray is still on the bulk sheet
(so an island that does not reach the layer has exactly ``shell_islands``' area), and
``|X(r, phi+dphi) - X(r, phi-dphi)| / (2 dphi)`` once the ray has entered the cap.  Area
fractions here are of the whole invariant surface (:func:`surface_area`), not of the
hemisphere ``2 pi rbar^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from . import surface as sf
from .islands import (BIRKHOFF_TURNS, CRITERIA, _check, _edges, _frame, _on_sphere, criteria,
                      islands_of, orbit_settings, shell_points, sphere_shape)

_JIT = dict(cache=True, nogil=True, error_model="numpy")
SUBSTEPS = 8


@numba.njit(**_JIT)
def _normals_kernel(p, eps, out):
    for i in range(p.shape[0]):
        gx, gy, gz = sf._label_grad(p[i, 0], p[i, 1], p[i, 2], eps)
        g = math.sqrt(gx * gx + gy * gy + gz * gz)
        out[i, 0], out[i, 1], out[i, 2] = gx / g, gy / g, gz / g


def normals(points, eps):
    """Unit normals ``grad D / |grad D|`` (one-sided at the interface)."""
    p = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
    out = np.empty_like(p)
    _normals_kernel(p, float(eps), out)
    return out


def surface_area(rbar, eps, n=20000):
    """Area of the invariant surface ``rbar``: bulk sheet (a spherical cap of ``|X| = rbar``,
    exact) + layer cap (surface of revolution about the y axis, polyline of ``n`` profile
    points clustered at the rim where the cap's slope is infinite)."""
    rho_max = math.sqrt(max(sf.rim_radius2(rbar, eps), 0.0))
    bulk = 2.0 * math.pi * rbar * (rbar - math.sqrt((rbar - rho_max) * (rbar + rho_max)))
    u = np.linspace(0.0, 1.0, n)
    rho = rho_max * (1.0 - (1.0 - u) ** 2)
    y = np.array([sf.sheet_y(r, 0.0, rbar, eps, 1) for r in rho])
    ds = np.hypot(np.diff(rho), np.diff(y))
    cap = float(np.sum(2.0 * math.pi * 0.5 * (rho[1:] + rho[:-1]) * ds))
    return bulk + cap, bulk, cap


def in_layer(points, eps):
    return sf.region(points, eps) == sf.LAYER


def geodesic_rays(E, t1, t2, rbar, eps, phi, r, substeps=SUBSTEPS):
    """Points ``(rays, seeds, 3)`` at arc lengths ``r`` along the surface geodesics from ``E``
    in the tangent directions ``cos(phi) t1 + sin(phi) t2``, and ``crossed (rays, seeds)``:
    True once the ray has left the bulk sheet (at or before that seed)."""
    phi = np.asarray(phi, float)
    r = np.asarray(r, float)
    nr = phi.size
    X = np.repeat(np.asarray(E, float)[None, :], nr, axis=0)
    T = np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2
    N = normals(X, eps)
    T -= np.sum(T * N, axis=1)[:, None] * N
    T /= np.linalg.norm(T, axis=1)[:, None]
    out = np.empty((nr, r.size, 3))
    crossed = np.zeros((nr, r.size), bool)
    gone = in_layer(X, eps)
    s = 0.0
    for k, rk in enumerate(r):
        seg = rk - s
        h = seg / substeps
        for _ in range(substeps):
            # bulk sheet, still on it after the step: exact great circle of |X| = rbar
            n_sph = X / rbar
            g = h / rbar
            Xs = rbar * (math.cos(g) * n_sph + math.sin(g) * T)
            Ts = -math.sin(g) * n_sph + math.cos(g) * T
            sph = ~gone & ~in_layer(Xs, eps)
            Xn = X.copy()
            Tn = T.copy()
            Xn[sph], Tn[sph] = Xs[sph], Ts[sph]
            o = ~sph
            if o.any():
                Xo = sf.project(X[o] + h * T[o], rbar, eps)
                n0 = normals(X[o], eps)
                n1 = normals(Xo, eps)
                To = T[o]
                # minimal rotation n0 -> n1 applied to To (To is orthogonal to n0)
                c = 1.0 + np.sum(n0 * n1, axis=1)
                To = To - (np.sum(n1 * To, axis=1) / c)[:, None] * (n0 + n1)
                To -= np.sum(To * n1, axis=1)[:, None] * n1
                To /= np.linalg.norm(To, axis=1)[:, None]
                Xn[o], Tn[o] = Xo, To
            X, T = Xn, Tn
            gone = gone | in_layer(X, eps)
        s = rk
        out[:, k] = X
        crossed[:, k] = gone
    return out, crossed


def fan_area(X, crossed, r, rstar, rbar, dphi):
    """Area of the star-shaped region ``r <= rstar(phi)`` in the geodesic polar chart of
    :func:`geodesic_rays` (see the module docstring)."""
    nr, ns, _ = X.shape
    J = rbar * np.sin(r / rbar)[None, :].repeat(nr, axis=0)
    num = np.linalg.norm(np.roll(X, -1, axis=0) - np.roll(X, 1, axis=0), axis=2) / (2.0 * dphi)
    J = np.where(crossed, num, J)
    rr = np.r_[0.0, r]
    JJ = np.concatenate([np.zeros((nr, 1)), J], axis=1)
    area = 0.0
    for j in range(nr):
        if rstar[j] <= 0:
            continue
        if not crossed[j].any() or rstar[j] <= r[np.argmax(crossed[j])] - (r[1] - r[0]):
            area += rbar * rbar * (1.0 - math.cos(rstar[j] / rbar))
            continue
        kc = int(np.argmax(crossed[j]))  # first crossed seed (index into r)
        r0 = rr[kc]  # last uncrossed seed distance (0 if the first seed is already crossed)
        area += rbar * rbar * (1.0 - math.cos(r0 / rbar))
        m = rr <= rstar[j] + 1e-12
        m[: kc] = False
        xs, js = rr[m], JJ[j, m]
        if xs.size:
            area += float(np.sum(0.5 * (js[1:] + js[:-1]) * np.diff(xs))) if xs.size > 1 else 0.0
    return area * dphi


def cap_points(eps, theta_z, theta_x, rbar, tol=1e-10):
    """Period-one points of the layer cap fixed by both rotations: ``(elliptic (k, 3),
    hyperbolic (l, 3))``.  The ``(x, z)`` of §4.2's construction with ``y`` on the cap; each
    is checked to be fixed by the exact map to ``tol`` and classified by its Jacobian."""
    from .. import analytic
    from ..model import jacobian
    from ..model import iterate
    from ..protocol import Protocol

    s = analytic.shell_fixed_points(eps, theta_z, theta_x, rbar)
    ok = np.asarray(s.exists) & bool(np.asarray(s.valid))
    pos = np.asarray(s.positions)[ok]
    ell, hyp = [], []
    P = Protocol(eps, eps, theta_z, theta_x)
    for x, _y, z in pos:
        X = np.array([[x, sf.sheet_y(x, z, rbar, eps, 1), z]])
        if not in_layer(X, eps)[0] or np.abs(iterate(X, P, 1) - X).max() > tol:
            continue
        J = jacobian(X[0], (eps, eps, theta_z, theta_x))
        half = 0.5 * (np.trace(J) - 1.0)
        (ell if abs(half) < 1.0 else hyp).append(X[0])
    return np.array(ell).reshape(-1, 3), np.array(hyp).reshape(-1, 3)


@dataclass
class SurfaceIslands:
    """Result of :func:`surface_islands`: per criterion, ``islands[crit]`` a list of
    :class:`~tumblerstudy.dynamics.islands.Island` (fractions of the surface area), with
    ``region[i]`` (0 bulk, 1 layer: where the elliptic point lies) and
    ``diagnostics["layer_area"][crit][i]`` (area of the island's part in the layer).
    ``cut[crit]``: the bulk islands from the same orbits with every ray cut at its first
    layer seed, areas over the hemisphere ``2 pi rbar^2`` -- ``shell_islands``' islands."""

    eps: float
    theta_z: float
    theta_x: float
    rbar: float
    area: float
    islands: dict = field(default_factory=dict)
    region: list = field(default_factory=list)
    elliptic: np.ndarray = None
    hyperbolic: np.ndarray = None
    diagnostics: dict = field(default_factory=dict)
    cut: dict = field(default_factory=dict)

    def count(self, criterion="divergence", region=None):
        return sum(1 for i, isl in enumerate(self.islands.get(criterion, []))
                   if isl.area > 0 and (region is None or self.region[i] == region))

    def total_area_fraction(self, criterion="divergence", region=None):
        return float(sum(isl.area_fraction for i, isl in enumerate(self.islands.get(criterion, []))
                         if region is None or self.region[i] == region))


def _tangent_frame(E, eps):
    n = normals(E[None, :], eps)[0]
    a = np.array([1.0, 0.0, -1.0])
    e1 = a - np.dot(a, n) * n
    if np.linalg.norm(e1) < 1e-8:
        a = np.array([0.0, 0.0, 1.0])
        e1 = a - np.dot(a, n) * n
    e1 /= np.linalg.norm(e1)
    return n, e1, np.cross(n, e1)


def surface_islands(eps, theta_z, theta_x, rbar, rays=32, seeds=48, periods=200, jump=0.1,
                    birkhoff_periods=1000, digits=7.0, reach=1.5, birkhoff_turns=BIRKHOFF_TURNS,
                    layer=True, cross=True, extra_hyperbolic=None, substeps=SUBSTEPS, refine=True):
    """Islands around the bulk and (``layer=True``) the cap elliptic points of surface ``rbar``.

    ``cross=False`` stops bulk rays at the interface (``shell_islands``' behaviour, areas
    still as fractions of the surface).  ``extra_hyperbolic``: further hyperbolic points of
    the surface (e.g. from the ``fixed_points`` surface search) used for ``r_max``.  Other
    arguments as :func:`~tumblerstudy.dynamics.islands.shell_islands`.
    """
    eps, theta_z, theta_x, rbar = float(eps), float(theta_z), float(theta_x), float(rbar)
    _check(eps, theta_z, theta_x, rbar)
    rays, seeds, periods = int(rays), int(seeds), int(periods)
    birkhoff_periods = int(birkhoff_periods)
    if rays < 3 or seeds < 4 or periods < 1 or birkhoff_periods < 10:
        raise ValueError("need rays >= 3, seeds >= 4, periods >= 1, birkhoff_periods >= 10")
    ell_b, hyp_b = shell_points(eps, theta_z, theta_x, rbar)
    if layer and sf.rim_radius2(rbar, eps) > 0:
        ell_c, hyp_c = cap_points(eps, theta_z, theta_x, rbar)
    else:
        ell_c, hyp_c = np.empty((0, 3)), np.empty((0, 3))
    hyp = np.concatenate([hyp_b, hyp_c] + ([np.asarray(extra_hyperbolic, float).reshape(-1, 3)]
                                           if extra_hyperbolic is not None else []))
    ell = np.concatenate([ell_b, ell_c])
    regions = [sf.BULK] * len(ell_b) + [sf.LAYER] * len(ell_c)
    total, _, _ = surface_area(rbar, eps)
    res = SurfaceIslands(eps, theta_z, theta_x, rbar, total, {c: [] for c in CRITERIA}, regions,
                         ell, hyp)
    res.diagnostics["layer_area"] = {c: [] for c in CRITERIA}
    res.cut = {c: [] for c in CRITERIA}
    phi = 2.0 * np.pi * np.arange(rays) / rays
    dphi = 2.0 * np.pi / rays
    for E, reg in zip(ell, regions):
        if reg == sf.BULK:
            n, e1, e2 = _frame(E, rbar)
        else:
            n, e1, e2 = _tangent_frame(E, eps)
        w, r_max = orbit_settings(E, hyp, rbar, eps, theta_z, theta_x, birkhoff_periods,
                                  birkhoff_turns, reach, res.diagnostics)
        for attempt in range(2):
            dr = r_max / seeds
            r = dr * np.arange(1, seeds + 1)
            X, crossed, lay, track, md, dig, ok_div, ok_wb = _measure(
                E, e1, e2, reg, rbar, eps, theta_z, theta_x, phi, r, cross, periods, w, jump,
                digits, substeps, rays, seeds)
            kmax = _edges(ok_div.reshape(-1), rays, seeds).max()
            # a layer island much smaller than its rays: measure again on rays about twice
            # its size (the bulk islands keep shell_islands' rays)
            if reg != sf.LAYER or not refine or attempt or (kmax + 1) * 3 > seeds:
                break
            r_max = 2.0 * (kmax + 2) * dr
        d = res.diagnostics
        d.setdefault("mean_distance", []).append(md)
        d.setdefault("birkhoff_digits", []).append(dig)
        d.setdefault("in_layer", []).append(lay)
        d.setdefault("crossed", []).append(crossed)
        d.setdefault("seeds", []).append(X)
        d.setdefault("r", []).append(r)
        d.setdefault("r_max", []).append(r_max)
        if reg == sf.BULK:
            # the same orbits, rays cut at the first layer seed: shell_islands' island
            cut = sphere_shape(E, e1, e2, rbar, phi)
            for crit, isl in islands_of(E, (ok_div & ~lay, ok_wb & ~lay), lay, dr, r_max, phi,
                                        cut).items():
                res.cut[crit].append(isl)

        def fan(crit, k, rstar, X=X, crossed=crossed, lay=lay, r=r, E=E):
            bnd = np.where((k >= 0)[:, None], X[np.arange(rays), np.maximum(k, 0)], E[None, :])
            area = fan_area(X, crossed, r, rstar, rbar, dphi)
            # the part of the island in the layer: the fan area beyond each ray's first
            # layer seed (to one seed spacing)
            inside = (np.arange(seeds)[None, :] <= k[:, None])
            d["layer_area"][crit].append(fan_layer_area(X, crossed, lay & inside, r, rbar, dphi))
            return bnd, area, area / total

        for crit, isl in islands_of(E, (ok_div, ok_wb), ~track, dr, r_max, phi, fan).items():
            res.islands[crit].append(isl)
    return res


def _measure(E, e1, e2, reg, rbar, eps, theta_z, theta_x, phi, r, cross, periods, w, jump,
             digits, substeps, rays, seeds):
    X, crossed = geodesic_rays(E, e1, e2, rbar, eps, phi, r, substeps)
    if reg == sf.BULK:
        # seeds still on the shell: the closed-form great circles of shell_islands, bit for
        # bit (the marched ones agree to ~1e-15, enough to change a chaotic seed's verdict)
        n = E / rbar
        X = np.where(crossed[..., None], X, _on_sphere(n, e1, e2, rbar, r[None, :], phi[:, None]))
    Xf = X.reshape(-1, 3)
    lay = in_layer(Xf, eps).reshape(rays, seeds)
    if reg == sf.BULK and not cross:
        track = ~crossed
    else:
        track = np.ones((rays, seeds), bool)
    md, dig, ok_div, ok_wb = criteria(Xf, track, r, E, eps, theta_z, theta_x, periods, w, jump,
                                      digits)
    return X, crossed, lay, track, md, dig, ok_div, ok_wb


def fan_layer_area(X, crossed, mask, r, rbar, dphi):
    """Area of the fan cells flagged in ``mask`` (cell ``k`` of ray ``j``: ``[r_{k-1}, r_k]``,
    trapezoidal ``J``, ``J(0) = 0``)."""
    nr = X.shape[0]
    J = rbar * np.sin(r / rbar)[None, :].repeat(nr, axis=0)
    num = np.linalg.norm(np.roll(X, -1, axis=0) - np.roll(X, 1, axis=0), axis=2) / (2.0 * dphi)
    J = np.where(crossed, num, J)
    Jm = 0.5 * (J + np.concatenate([np.zeros((nr, 1)), J[:, :-1]], axis=1))
    dr = r[1] - r[0]
    return float(np.sum(Jm * mask) * dr * dphi)


def _chart(X, E, eps):
    _n, e1, e2 = _tangent_frame(E, eps)
    d = np.asarray(X, float) - E
    u, v = d @ e1, d @ e2
    return np.hypot(u, v), np.mod(np.arctan2(v, u), 2.0 * np.pi)


def _chart_curve(curve, E, eps):
    rb, pb = _chart(curve, E, eps)
    o = np.argsort(pb)
    rb, pb = rb[o], pb[o]
    return lambda ph: np.interp(ph, np.r_[pb - 2 * np.pi, pb, pb + 2 * np.pi], np.r_[rb, rb, rb])


def mirror_check(res, criterion="divergence"):
    """For the two cap islands of ``res`` (``theta_z == theta_x``): distance, in seed
    spacings of island 0 and in the tangent-plane chart at its centre, of the mirror image
    across ``x = z`` of island 1's boundary from island 0's boundary and from ``P_z`` of it
    (``P_z`` by the exact map with ``theta_x = 0``).  Returns ``{"island0": (median, max),
    "pz_island0": (median, max)}`` or None without two cap islands."""
    from ..model import iterate
    from ..protocol import Protocol

    lay = sorted((i for i, g in enumerate(res.region) if g == sf.LAYER),
                 key=lambda i: -res.elliptic[i][0])
    if len(lay) != 2:
        return None
    b0, b1 = (res.islands[criterion][i] for i in lay)
    E0 = b0.center
    rm, pm = _chart(b1.boundary[:, ::-1], E0, res.eps)
    pz = iterate(b0.boundary, Protocol(res.eps, res.eps, res.theta_z, 0.0), 1)
    out = {}
    for name, curve in (("island0", b0.boundary), ("pz_island0", pz)):
        e = np.abs(rm - _chart_curve(curve, E0, res.eps)(pm)) / b0.dr
        out[name] = (float(np.median(e)), float(e.max()))
    return out


def main(argv=None):
    """``python -m tumblerstudy.dynamics.surface_islands [--rbar R ...] [--rays N] [--seeds M]
    [--eps E] [--theta T] [--mirror]``: one line per island (theta_z = theta_x = T)."""
    import argparse

    ap = argparse.ArgumentParser(description=main.__doc__.splitlines()[0])
    ap.add_argument("--rbar", type=float, nargs="+", default=[0.62])
    ap.add_argument("--rays", type=int, default=24)
    ap.add_argument("--seeds", type=int, default=32)
    ap.add_argument("--eps", type=float, default=0.15)
    ap.add_argument("--theta", type=float, default=math.pi)
    ap.add_argument("--mirror", action="store_true")
    ap.add_argument("--between", action="store_true",
                    help="Lyapunov exponents (2000 periods) of the cap-island seeds between the "
                         "Birkhoff and the divergence edge")
    a = ap.parse_args(argv)
    for rb in a.rbar:
        r = surface_islands(a.eps, a.theta, a.theta, rb, rays=a.rays, seeds=a.seeds)
        hemi = 2 * math.pi * rb * rb
        print(f"rbar = {rb:g}: surface area {r.area:.4f} (2 pi rbar^2 = {hemi:.4f})")
        for i, g in enumerate(r.region):
            d, b = r.islands["divergence"][i], r.islands["birkhoff"][i]
            print(f"  {sf.REGION_NAMES[g]:5s} E = ({d.center[0]:+.4f}, {d.center[1]:+.4f}, "
                  f"{d.center[2]:+.4f}) omega = {r.diagnostics['rotation_number'][i]:.4f}: "
                  f"area/surface divergence {d.area_fraction:.5f} birkhoff {b.area_fraction:.5f}"
                  f", in layer {r.diagnostics['layer_area']['divergence'][i] / r.area:.5f}, "
                  f"dr {d.dr:.4f}, open rays {int(d.truncated.sum())}")
            if g == sf.BULK:
                c = r.cut["divergence"][len([j for j in range(i) if r.region[j] == sf.BULK])]
                print(f"        cut at the layer (v1): area/2 pi rbar^2 {c.area_fraction:.5f}, "
                      f"truncated rays {int(c.truncated.sum())}; followed: "
                      f"{d.area / (2 * math.pi * rb * rb):.5f}")
        if a.between:
            from ..protocol import Protocol
            from .lyapunov import lyapunov

            for i, g in enumerate(r.region):
                if g != sf.LAYER:
                    continue
                d, b = r.islands["divergence"][i], r.islands["birkhoff"][i]
                kd = np.rint(d.radius / d.dr).astype(int) - 1
                kb = np.rint(b.radius / b.dr).astype(int) - 1
                X = r.diagnostics["seeds"][i]
                pts = np.array([X[j, k] for j in range(len(kd))
                                for k in range(max(kb[j], -1) + 1, kd[j] + 1)]).reshape(-1, 3)
                if len(pts) == 0:
                    print("  between the edges: no seed")
                    continue
                lam = lyapunov(pts, Protocol(a.eps, a.eps, a.theta, a.theta), 2000).exponent
                print(f"  cap island at x = {d.center[0]:+.4f}: {len(pts)} seeds between the "
                      f"edges, Lyapunov (n = 2000) median {np.median(lam):.4f}, max "
                      f"{lam.max():.4f}, fraction > 0.02: {np.mean(lam > 0.02):.2f}")
        if a.mirror:
            m = mirror_check(r)
            if m:
                print("  mirror(cap island 1) vs cap island 0: median %.2f max %.2f dr; vs "
                      "P_z(cap island 0): median %.2f max %.2f dr" % (*m["island0"],
                                                                      *m["pz_island0"]))


if __name__ == "__main__":
    main()
