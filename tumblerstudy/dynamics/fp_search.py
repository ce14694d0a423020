"""Search kernels of the fixed-point outputs: period equations and ``Phi(X) = X`` on a sheet.

The sheet of the invariant surface ``rbar`` is a graph over the disk ``x^2 + z^2 <
rho_max^2`` (:mod:`tumblerstudy.dynamics.surface`): sheet 0 the bulk shell ``|X| = rbar``,
sheet 1 the cap in the flowing layer (symmetric case; ``eps_s`` is the layer parameter of
the surface).  See :mod:`tumblerstudy.scenes.fixed_points` for the method.  :func:`hyperbolic_points`
gives the constructed hyperbolic points that the connections and transport start from.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .surface import _surf_y, _to_points, bulk_disk_radius2
from ..model.exact import advance, period_map, streamline_state

_JIT = dict(cache=True, nogil=True, error_model="numpy")
PI = math.pi

DEFAULTS = dict(n_seeds=24, n_seeds_other=40, kmax=4, period_tol=1e-13, map_tol=1e-12,
                verify_tol=1e-10, dedupe_tol=1e-6, parabolic_tol=1e-6, jacobian_h=1e-6,
                max_fixed_points=8)


# --------------------------------------------------------------------------- kernels

@numba.njit(**_JIT)
def _period_residual(x, z, rbar, eps_z, eps_x, tz, tx, sheet):
    y = _surf_y(x, z, rbar, eps_z, sheet)
    Tz = streamline_state(x, y, z, eps_z)[4]
    Tx = streamline_state(z, y, x, eps_x)[4]
    return Tz - tz, Tx - tx


@numba.njit(**_JIT)
def _newton_periods(x, z, rbar, eps_z, eps_x, tz, tx, rho2max, tol, sheet, out):
    """Damped Newton on the period equations from ``(x, z)``; ``out = (x, z, |g|)``."""
    h = 1e-7
    g1, g2 = _period_residual(x, z, rbar, eps_z, eps_x, tz, tx, sheet)
    nrm = max(abs(g1), abs(g2))
    # Iterate past ``tol`` while the residual still decreases (polish to the round-off
    # floor): a double root (tangent shell) converges only linearly, and stopping at
    # ``tol`` would leave seeds from either side ~sqrt(tol/T'') apart.
    for it in range(80):
        if nrm == 0.0:
            break
        a1, a2 = _period_residual(x + h, z, rbar, eps_z, eps_x, tz, tx, sheet)
        b1, b2 = _period_residual(x - h, z, rbar, eps_z, eps_x, tz, tx, sheet)
        c1, c2 = _period_residual(x, z + h, rbar, eps_z, eps_x, tz, tx, sheet)
        d1, d2 = _period_residual(x, z - h, rbar, eps_z, eps_x, tz, tx, sheet)
        j11 = (a1 - b1) / (2 * h)
        j21 = (a2 - b2) / (2 * h)
        j12 = (c1 - d1) / (2 * h)
        j22 = (c2 - d2) / (2 * h)
        det = j11 * j22 - j12 * j21
        if det == 0.0 or not math.isfinite(det):
            break
        dx = -(j22 * g1 - j12 * g2) / det
        dz = -(-j21 * g1 + j11 * g2) / det
        lam = 1.0
        accepted = False
        for _ in range(40):
            xn = x + lam * dx
            zn = z + lam * dz
            if xn * xn + zn * zn < rho2max:
                n1, n2 = _period_residual(xn, zn, rbar, eps_z, eps_x, tz, tx, sheet)
                nn = max(abs(n1), abs(n2))
                if nn < nrm:
                    x, z, g1, g2, nrm = xn, zn, n1, n2, nn
                    accepted = True
                    break
            lam *= 0.5
        if not accepted:
            break
    out[0] = x
    out[1] = z
    out[2] = nrm


@numba.njit(**_JIT)
def _period_roots_kernel(seeds, rbar, eps_z, eps_x, tz, tx, rho2max, tol, sheet, out):
    for i in range(seeds.shape[0]):
        _newton_periods(seeds[i, 0], seeds[i, 1], rbar, eps_z, eps_x, tz, tx, rho2max, tol,
                        sheet, out[i])


@numba.njit(**_JIT)
def _map_residual(x, z, rbar, eps_z, eps_x, theta_z, theta_x, sheet):
    y = _surf_y(x, z, rbar, eps_z, sheet)
    X, Y, Z = period_map(x, y, z, eps_z, eps_x, theta_z, theta_x)
    return X - x, Y - y, Z - z


@numba.njit(**_JIT)
def _gauss_newton_map(x, z, rbar, eps_z, eps_x, theta_z, theta_x, rho2max, tol, sheet, out):
    """Damped Gauss-Newton on ``Phi(X(x, z)) - X(x, z)``; ``out = (x, z, |r|_inf)``."""
    h = 1e-7
    r1, r2, r3 = _map_residual(x, z, rbar, eps_z, eps_x, theta_z, theta_x, sheet)
    nrm = math.sqrt(r1 * r1 + r2 * r2 + r3 * r3)
    for it in range(100):
        if max(abs(r1), abs(r2), abs(r3)) <= tol:
            break
        a1, a2, a3 = _map_residual(x + h, z, rbar, eps_z, eps_x, theta_z, theta_x, sheet)
        b1, b2, b3 = _map_residual(x - h, z, rbar, eps_z, eps_x, theta_z, theta_x, sheet)
        c1, c2, c3 = _map_residual(x, z + h, rbar, eps_z, eps_x, theta_z, theta_x, sheet)
        d1, d2, d3 = _map_residual(x, z - h, rbar, eps_z, eps_x, theta_z, theta_x, sheet)
        jx1 = (a1 - b1) / (2 * h)
        jx2 = (a2 - b2) / (2 * h)
        jx3 = (a3 - b3) / (2 * h)
        jz1 = (c1 - d1) / (2 * h)
        jz2 = (c2 - d2) / (2 * h)
        jz3 = (c3 - d3) / (2 * h)
        # normal equations (J^T J) d = -J^T r
        m11 = jx1 * jx1 + jx2 * jx2 + jx3 * jx3
        m12 = jx1 * jz1 + jx2 * jz2 + jx3 * jz3
        m22 = jz1 * jz1 + jz2 * jz2 + jz3 * jz3
        q1 = -(jx1 * r1 + jx2 * r2 + jx3 * r3)
        q2 = -(jz1 * r1 + jz2 * r2 + jz3 * r3)
        det = m11 * m22 - m12 * m12
        if not (det > 0.0) or not math.isfinite(det):
            break
        dx = (m22 * q1 - m12 * q2) / det
        dz = (-m12 * q1 + m11 * q2) / det
        lam = 1.0
        accepted = False
        for _ in range(40):
            xn = x + lam * dx
            zn = z + lam * dz
            if xn * xn + zn * zn < rho2max:
                n1, n2, n3 = _map_residual(xn, zn, rbar, eps_z, eps_x, theta_z, theta_x, sheet)
                nn = math.sqrt(n1 * n1 + n2 * n2 + n3 * n3)
                if nn < nrm:
                    x, z, r1, r2, r3, nrm = xn, zn, n1, n2, n3, nn
                    accepted = True
                    break
            lam *= 0.5
        if not accepted:
            break
    out[0] = x
    out[1] = z
    out[2] = max(abs(r1), abs(r2), abs(r3))


@numba.njit(**_JIT)
def _map_roots_kernel(seeds, rbar, eps_z, eps_x, theta_z, theta_x, rho2max, tol, sheet,
                      out):
    for i in range(seeds.shape[0]):
        _gauss_newton_map(seeds[i, 0], seeds[i, 1], rbar, eps_z, eps_x, theta_z, theta_x,
                          rho2max, tol, sheet, out[i])


@numba.njit(**_JIT)
def _verify_kernel(pts, eps_z, eps_x, theta_z, theta_x, out):
    """Per point: ``|P_z X - X|, |P_x X - X|, |Phi X - X|`` (max norm) and the bulk margins."""
    for i in range(pts.shape[0]):
        x, y, z = pts[i, 0], pts[i, 1], pts[i, 2]
        ax, ay = advance(x, y, z, eps_z, theta_z)
        ez = max(abs(ax - x), abs(ay - y))
        bz, by = advance(z, y, x, eps_x, theta_x)
        ex = max(abs(bz - z), abs(by - y))
        X, Y, Z = period_map(x, y, z, eps_z, eps_x, theta_z, theta_x)
        ep = max(abs(X - x), abs(Y - y), abs(Z - z))
        w = 1.0 - x * x - z * z
        if w < 0.0:
            w = 0.0
        out[i, 0] = ez
        out[i, 1] = ex
        out[i, 2] = ep
        out[i, 3] = -y - max(eps_z, eps_x) * math.sqrt(w)  # > 0: bulk of both rotations
        out[i, 4] = streamline_state(x, y, z, eps_z)[4]
        out[i, 5] = streamline_state(z, y, x, eps_x)[4]


#: More distinct roots than this for one (k, m) (or for the Phi search) mean the fixed
#: set is not a set of isolated points (e.g. theta = (1 + eps) pi on the wall rbar = 1,
#: where every point has the period (1 + eps) pi).
MAX_ISOLATED = 16
#: For the Phi search, a continuum shows as distinct roots from most seeds; many
#: resonant isolated points (large theta, small eps) can exceed 64, so the limit is
#: half the seeds.
MAX_ISOLATED_OTHER_FRACTION = 0.5


class ContinuumError(ValueError):
    """The fixed set on the shell is a continuum (a curve or the whole shell)."""


# --------------------------------------------------------------------------- helpers

def seed_grid(rho2max, n):
    """Nodes of an ``n x n`` cell-centred grid on ``[-rho, rho]^2`` inside the disk."""
    rho = math.sqrt(max(rho2max, 0.0))
    g = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    X, Z = np.meshgrid(g * rho, g * rho, indexing="ij")
    s = np.stack([X.ravel(), Z.ravel()], axis=1)
    s = s[(s ** 2).sum(axis=1) < rho2max * (1.0 - 1e-12)]
    return np.ascontiguousarray(s)


def _dedupe(xz, tol, residual=None):
    """Merge roots into clusters (single linkage at distance ``tol``); one per cluster.

    Single linkage makes the result independent of the seed order: four roots closer
    than ``tol`` to their neighbours (a nearly tangent shell) become one point, not two.
    The representative is the member with the smallest ``residual`` (a verified root).
    """
    xz = np.asarray(xz, float).reshape(-1, 2)
    n = len(xz)
    if n == 0:
        return xz
    res = np.zeros(n) if residual is None else np.asarray(residual, float)
    # compress exact/near-exact duplicates first (most seeds converge to the same roots)
    key = np.round(xz / (0.01 * tol)).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.ravel()
    best = np.full(len(first), -1)
    for i in range(n):
        j = inv[i]
        if best[j] < 0 or res[i] < res[best[j]]:
            best[j] = i
    pts, pres = xz[best], res[best]
    m = len(pts)
    parent = np.arange(m)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    for i, j in zip(*np.nonzero(np.triu(d <= tol, 1))):
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[rj] = ri
    roots = np.array([find(i) for i in range(m)])
    keep = []
    for r in np.unique(roots):
        members = np.flatnonzero(roots == r)
        keep.append(members[np.argmin(pres[members])])
    return pts[np.sort(keep)]


def _admissible(eps, theta, kmax):
    ks = []
    lo, hi = eps * PI, (1.0 + eps) * PI
    slack = 1e-12
    for k in range(1, kmax + 1):
        t = theta / k
        if lo - slack <= t <= hi + slack:
            ks.append(k)
    return ks




# --------------------------------------------------------------------------- searches

def _check_sheet(sheet, eps_z, eps_x):
    if sheet not in (0, 1):
        raise ValueError(f"sheet must be 0 (bulk shell) or 1 (cap), got {sheet!r}")
    if sheet == 1 and eps_z != eps_x:
        raise ValueError("the cap is an invariant surface only in the symmetric case "
                         "eps_z == eps_x")


def _on_sheet(margin, sheet):
    """``margin = -y - eps sqrt(1 - x^2 - z^2)``: > 0 bulk of both rotations, < 0 layer."""
    return margin > 0.0 if sheet == 0 else margin < 0.0


def constructed_fixed_points(eps_z, eps_x, theta_z, theta_x, rbar, *, n_seeds=None, kmax=None,
                             period_tol=None, verify_tol=None, dedupe_tol=None, sheet=0):
    """Bulk points of the shell ``|X| = rbar`` fixed by both rotations.

    ``sheet=1``: the points of the cap of the invariant surface ``rbar`` (in the flowing
    layer; symmetric case only) instead.

    Returns a list of dicts ``{x, y, z, k, m, residual_period, residual_map, ...}``,
    sorted by ``(k, m, x, z)``.  ``theta == 0`` (a rotation that is the identity) makes
    the fixed set a curve or the whole shell: raises ``ValueError`` (callers report NaN).
    """
    o = dict(DEFAULTS)
    for key, v in dict(n_seeds=n_seeds, kmax=kmax, period_tol=period_tol,
                       verify_tol=verify_tol, dedupe_tol=dedupe_tol).items():
        if v is not None:
            o[key] = v
    if theta_z == 0.0 or theta_x == 0.0:
        raise ContinuumError("a zero rotation angle fixes a continuum of points")
    _check_sheet(sheet, eps_z, eps_x)
    rho2 = bulk_disk_radius2(rbar, eps_z, eps_x)
    if rho2 <= 0.0:
        return []
    seeds = seed_grid(rho2, int(o["n_seeds"]))
    found = []
    for k in _admissible(eps_z, theta_z, int(o["kmax"])):
        for m in _admissible(eps_x, theta_x, int(o["kmax"])):
            out = np.empty((seeds.shape[0], 3))
            _period_roots_kernel(seeds, float(rbar), float(eps_z), float(eps_x), theta_z / k,
                                 theta_x / m, rho2, float(o["period_tol"]), int(sheet), out)
            good = out[out[:, 2] <= o["period_tol"]]
            if good.size == 0:
                continue
            xz = _dedupe(good[:, :2], o["dedupe_tol"], good[:, 2])
            if len(xz) > MAX_ISOLATED:
                raise ContinuumError(f"{len(xz)} distinct roots of T_z = theta_z/{k}, "
                                     f"T_x = theta_x/{m}: the fixed set is a continuum")
            pts = _to_points(xz, rbar, eps_z, sheet)
            ver = np.empty((len(pts), 6))
            _verify_kernel(pts, eps_z, eps_x, theta_z, theta_x, ver)
            for p, v, g in zip(pts, ver, xz):
                if not _on_sheet(v[3], sheet):
                    continue  # not in the bulk of both rotations (sheet 0) / the layer (1)
                if max(v[0], v[1], v[2]) > o["verify_tol"]:
                    continue  # a period root that the exact map does not confirm
                found.append(dict(x=p[0], y=p[1], z=p[2], k=k, m=m,
                                  residual_period=max(abs(v[4] - theta_z / k),
                                                      abs(v[5] - theta_x / m)),
                                  residual_map=v[2], residual_z=v[0], residual_x=v[1]))
    found.sort(key=lambda d: (d["k"], d["m"], d["x"], d["z"]))
    return found


def other_fixed_points(eps_z, eps_x, theta_z, theta_x, rbar, *, n_seeds_other=None,
                       map_tol=None, verify_tol=None, dedupe_tol=None, sheet=0):
    """Multi-start search for period-one points of Phi on the bulk part of the shell.

    ``sheet=1``: on the cap of the invariant surface ``rbar`` (flowing layer) instead.

    Returns ``(other, rediscovered)``: lists of dicts ``{x, y, z, residual_map}``; points
    fixed by both rotations go to ``rediscovered``.  A lower bound on the number of
    period-one points.  Symmetric case only (raises ``ValueError`` otherwise).
    """
    o = dict(DEFAULTS)
    for key, v in dict(n_seeds_other=n_seeds_other, map_tol=map_tol, verify_tol=verify_tol,
                       dedupe_tol=dedupe_tol).items():
        if v is not None:
            o[key] = v
    if eps_z != eps_x:
        raise ValueError("the shell is invariant only in the symmetric case")
    _check_sheet(sheet, eps_z, eps_x)
    rho2 = bulk_disk_radius2(rbar, eps_z, eps_x)
    if rho2 <= 0.0:
        return [], []
    seeds = seed_grid(rho2, int(o["n_seeds_other"]))
    out = np.empty((seeds.shape[0], 3))
    _map_roots_kernel(seeds, float(rbar), float(eps_z), float(eps_x), float(theta_z),
                      float(theta_x), rho2, float(o["map_tol"]), int(sheet), out)
    good = out[out[:, 2] <= o["map_tol"]]
    xz = _dedupe(good[:, :2], o["dedupe_tol"], good[:, 2])
    if len(xz) > max(MAX_ISOLATED, MAX_ISOLATED_OTHER_FRACTION * len(seeds)):
        raise ContinuumError(f"{len(xz)} distinct roots of Phi(X) = X: a continuum")
    pts = _to_points(xz, rbar, eps_z, sheet)
    ver = np.empty((len(pts), 6))
    _verify_kernel(pts, eps_z, eps_x, theta_z, theta_x, ver)
    other, again = [], []
    for p, v in zip(pts, ver):
        if not _on_sheet(v[3], sheet) or v[2] > o["verify_tol"]:
            continue
        d = dict(x=p[0], y=p[1], z=p[2], residual_map=v[2])
        if v[0] <= o["verify_tol"] and v[1] <= o["verify_tol"]:
            again.append(d)
        else:
            other.append(d)
    other.sort(key=lambda d: (d["x"], d["z"]))
    again.sort(key=lambda d: (d["x"], d["z"]))
    return other, again


def hyperbolic_points(eps, theta_z, theta_x, rbar):
    """``{(region, role): point}`` of the constructed hyperbolic points on the surface."""
    from .classify import KIND_HYPERBOLIC, classify

    out = {}
    for reg in (0, 1):
        found = [d for d in constructed_fixed_points(eps, eps, theta_z, theta_x, rbar, sheet=reg)
                 if (d["k"], d["m"]) == (1, 1)]
        if not found:
            continue
        P = np.array([[d["x"], d["y"], d["z"]] for d in found])
        kind = classify(P, eps, eps, theta_z, theta_x)["kind"]
        H = P[kind == KIND_HYPERBOLIC]
        if len(H) == 0:
            continue
        s = H[:, 0] + H[:, 2]
        out[(reg, 0)] = H[int(np.argmax(s))]
        if len(H) > 1:
            out[(reg, 1)] = H[int(np.argmin(s))]
    return out
