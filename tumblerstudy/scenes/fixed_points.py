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

import numba
import numpy as np

from ..model.exact import advance, period_map, streamline_state

_JIT = dict(cache=True, nogil=True, error_model="numpy")
PI = math.pi

KIND_NONE, KIND_HYPERBOLIC, KIND_ELLIPTIC, KIND_PARABOLIC, KIND_UNRESOLVED = 0, 1, 2, 3, 4
KIND_NAMES = {KIND_HYPERBOLIC: "hyperbolic", KIND_ELLIPTIC: "elliptic",
              KIND_PARABOLIC: "parabolic", KIND_UNRESOLVED: "unresolved"}

DEFAULTS = dict(n_seeds=24, n_seeds_other=40, kmax=4, period_tol=1e-13, map_tol=1e-12,
                verify_tol=1e-10, dedupe_tol=1e-6, parabolic_tol=1e-6, jacobian_h=1e-6,
                max_fixed_points=8)


# --------------------------------------------------------------------------- kernels

@numba.njit(**_JIT)
def _shell_y(x, z, rbar):
    w = (rbar - math.sqrt(x * x + z * z)) * (rbar + math.sqrt(x * x + z * z))
    if w < 0.0:
        w = 0.0
    return -math.sqrt(w)


@numba.njit(**_JIT)
def _period_residual(x, z, rbar, eps_z, eps_x, tz, tx):
    y = _shell_y(x, z, rbar)
    Tz = streamline_state(x, y, z, eps_z)[4]
    Tx = streamline_state(z, y, x, eps_x)[4]
    return Tz - tz, Tx - tx


@numba.njit(**_JIT)
def _newton_periods(x, z, rbar, eps_z, eps_x, tz, tx, rho2max, tol, out):
    """Damped Newton on the period equations from ``(x, z)``; ``out = (x, z, |g|)``."""
    h = 1e-7
    g1, g2 = _period_residual(x, z, rbar, eps_z, eps_x, tz, tx)
    nrm = max(abs(g1), abs(g2))
    # Iterate past ``tol`` while the residual still decreases (polish to the round-off
    # floor): a double root (tangent shell) converges only linearly, and stopping at
    # ``tol`` would leave seeds from either side ~sqrt(tol/T'') apart.
    for it in range(80):
        if nrm == 0.0:
            break
        a1, a2 = _period_residual(x + h, z, rbar, eps_z, eps_x, tz, tx)
        b1, b2 = _period_residual(x - h, z, rbar, eps_z, eps_x, tz, tx)
        c1, c2 = _period_residual(x, z + h, rbar, eps_z, eps_x, tz, tx)
        d1, d2 = _period_residual(x, z - h, rbar, eps_z, eps_x, tz, tx)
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
                n1, n2 = _period_residual(xn, zn, rbar, eps_z, eps_x, tz, tx)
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
def _period_roots_kernel(seeds, rbar, eps_z, eps_x, tz, tx, rho2max, tol, out):
    for i in range(seeds.shape[0]):
        _newton_periods(seeds[i, 0], seeds[i, 1], rbar, eps_z, eps_x, tz, tx, rho2max, tol,
                        out[i])


@numba.njit(**_JIT)
def _map_residual(x, z, rbar, eps_z, eps_x, theta_z, theta_x):
    y = _shell_y(x, z, rbar)
    X, Y, Z = period_map(x, y, z, eps_z, eps_x, theta_z, theta_x)
    return X - x, Y - y, Z - z


@numba.njit(**_JIT)
def _gauss_newton_map(x, z, rbar, eps_z, eps_x, theta_z, theta_x, rho2max, tol, out):
    """Damped Gauss-Newton on ``Phi(X(x, z)) - X(x, z)``; ``out = (x, z, |r|_inf)``."""
    h = 1e-7
    r1, r2, r3 = _map_residual(x, z, rbar, eps_z, eps_x, theta_z, theta_x)
    nrm = math.sqrt(r1 * r1 + r2 * r2 + r3 * r3)
    for it in range(100):
        if max(abs(r1), abs(r2), abs(r3)) <= tol:
            break
        a1, a2, a3 = _map_residual(x + h, z, rbar, eps_z, eps_x, theta_z, theta_x)
        b1, b2, b3 = _map_residual(x - h, z, rbar, eps_z, eps_x, theta_z, theta_x)
        c1, c2, c3 = _map_residual(x, z + h, rbar, eps_z, eps_x, theta_z, theta_x)
        d1, d2, d3 = _map_residual(x, z - h, rbar, eps_z, eps_x, theta_z, theta_x)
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
                n1, n2, n3 = _map_residual(xn, zn, rbar, eps_z, eps_x, theta_z, theta_x)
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
def _map_roots_kernel(seeds, rbar, eps_z, eps_x, theta_z, theta_x, rho2max, tol, out):
    for i in range(seeds.shape[0]):
        _gauss_newton_map(seeds[i, 0], seeds[i, 1], rbar, eps_z, eps_x, theta_z, theta_x,
                          rho2max, tol, out[i])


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

def bulk_disk_radius2(rbar, eps_z, eps_x):
    """``rho_max^2`` of the bulk part of the shell (<= 0: the bulk part is empty)."""
    e = max(eps_z, eps_x)
    return (rbar - e) * (rbar + e) / ((1.0 - e) * (1.0 + e))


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


def _to_points(xz, rbar):
    pts = np.empty((len(xz), 3))
    for i, (x, z) in enumerate(xz):
        pts[i] = (x, _shell_y(x, z, rbar), z)
    return pts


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
    ``h`` (the step used).

    ``method``: ``None`` (the exact map) or an integrator
    (:func:`tumblerstudy.model.integrators.get_method`) whose map's Jacobian is used
    (central differences of ``method.iterate``; see :func:`_method_fd` for its step and
    volume tolerance).
    """
    from ..protocol import Protocol

    pts = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
    n = pts.shape[0]
    res = dict(kind=np.zeros(n, int), s=np.full(n, np.nan), det_error=np.full(n, np.nan),
               unit_error=np.full(n, np.nan), h=np.full(n, np.nan))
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
        if hs[i] < h_min or not abs(res["det_error"][i]) <= det_tol:
            res["kind"][i] = KIND_UNRESOLVED
        elif abs(s) > 2.0 + parabolic_tol:
            res["kind"][i] = KIND_HYPERBOLIC
        elif abs(s) < 2.0 - parabolic_tol:
            res["kind"][i] = KIND_ELLIPTIC
        else:
            res["kind"][i] = KIND_PARABOLIC
    return res


# --------------------------------------------------------------------------- searches

def constructed_fixed_points(eps_z, eps_x, theta_z, theta_x, rbar, *, n_seeds=None, kmax=None,
                             period_tol=None, verify_tol=None, dedupe_tol=None):
    """Bulk points of the shell ``|X| = rbar`` fixed by both rotations.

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
    rho2 = bulk_disk_radius2(rbar, eps_z, eps_x)
    if rho2 <= 0.0:
        return []
    seeds = seed_grid(rho2, int(o["n_seeds"]))
    found = []
    for k in _admissible(eps_z, theta_z, int(o["kmax"])):
        for m in _admissible(eps_x, theta_x, int(o["kmax"])):
            out = np.empty((seeds.shape[0], 3))
            _period_roots_kernel(seeds, float(rbar), float(eps_z), float(eps_x), theta_z / k,
                                 theta_x / m, rho2, float(o["period_tol"]), out)
            good = out[out[:, 2] <= o["period_tol"]]
            if good.size == 0:
                continue
            xz = _dedupe(good[:, :2], o["dedupe_tol"], good[:, 2])
            if len(xz) > MAX_ISOLATED:
                raise ContinuumError(f"{len(xz)} distinct roots of T_z = theta_z/{k}, "
                                     f"T_x = theta_x/{m}: the fixed set is a continuum")
            pts = _to_points(xz, rbar)
            ver = np.empty((len(pts), 6))
            _verify_kernel(pts, eps_z, eps_x, theta_z, theta_x, ver)
            for p, v, g in zip(pts, ver, xz):
                if v[3] <= 0.0:
                    continue  # not in the bulk of both rotations
                if max(v[0], v[1], v[2]) > o["verify_tol"]:
                    continue  # a period root that the exact map does not confirm
                found.append(dict(x=p[0], y=p[1], z=p[2], k=k, m=m,
                                  residual_period=max(abs(v[4] - theta_z / k),
                                                      abs(v[5] - theta_x / m)),
                                  residual_map=v[2], residual_z=v[0], residual_x=v[1]))
    found.sort(key=lambda d: (d["k"], d["m"], d["x"], d["z"]))
    return found


def other_fixed_points(eps_z, eps_x, theta_z, theta_x, rbar, *, n_seeds_other=None,
                       map_tol=None, verify_tol=None, dedupe_tol=None):
    """Multi-start search for period-one points of Phi on the bulk part of the shell.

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
    rho2 = bulk_disk_radius2(rbar, eps_z, eps_x)
    if rho2 <= 0.0:
        return [], []
    seeds = seed_grid(rho2, int(o["n_seeds_other"]))
    out = np.empty((seeds.shape[0], 3))
    _map_roots_kernel(seeds, float(rbar), float(eps_z), float(eps_x), float(theta_z),
                      float(theta_x), rho2, float(o["map_tol"]), out)
    good = out[out[:, 2] <= o["map_tol"]]
    xz = _dedupe(good[:, :2], o["dedupe_tol"], good[:, 2])
    if len(xz) > max(MAX_ISOLATED, MAX_ISOLATED_OTHER_FRACTION * len(seeds)):
        raise ContinuumError(f"{len(xz)} distinct roots of Phi(X) = X: a continuum")
    pts = _to_points(xz, rbar)
    ver = np.empty((len(pts), 6))
    _verify_kernel(pts, eps_z, eps_x, theta_z, theta_x, ver)
    other, again = [], []
    for p, v in zip(pts, ver):
        if v[3] <= 0.0 or v[2] > o["verify_tol"]:
            continue
        d = dict(x=p[0], y=p[1], z=p[2], residual_map=v[2])
        if v[0] <= o["verify_tol"] and v[1] <= o["verify_tol"]:
            again.append(d)
        else:
            other.append(d)
    other.sort(key=lambda d: (d["x"], d["z"]))
    again.sort(key=lambda d: (d["x"], d["z"]))
    return other, again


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
    else:
        out["n_fixed_points_other"] = np.float64(nan)
        out["n_fixed_points_rediscovered"] = np.float64(nan)
        for c in "xyz":
            out[f"other_fixed_point_{c}"] = np.full(nmax, nan)
        out["other_fixed_point_kind"] = np.zeros(nmax, np.int8)
    return out


_KIND_DOC = ("0 no point, 1 hyperbolic, 2 elliptic, 3 parabolic, 4 unresolved (the FD Jacobian "
             "fails the volume check |det - 1| <= 1e-6)")


def _variables():
    V = Variable
    fp = ("fixed_point",)
    ap = ("analytic_fixed_point",)
    op = ("other_fixed_point",)
    vs = [
        V("n_fixed_points", "number of constructed-type period-one points on the bulk shell", "1",
          "numeric count of bulk points of the shell |X| = rbar with T_z = theta_z and "
          "T_x = theta_x (fixed by both rotations, paper section 4.1); float, NaN where the "
          "fixed set is a continuum (a zero angle; theta = (1+eps) pi on the wall rbar = 1)"),
        V("n_fixed_points_analytic", "analytic number of period-one points on the bulk shell", "1",
          "from Eqs. case1_rb2_ineq / case2_inequality_final (tumblerstudy.analytic."
          "shell_fixed_point_count); NaN in the non-symmetric case, which the paper does not treat"),
        V("fixed_points_analytic_proven", "1 where the paper's shell results apply", "1",
          "symmetric case eps_z = eps_x and both bowls valid (eps*pi <= theta <= (1+eps)*pi)",
          dtype="i1"),
        V("n_fixed_points_hyperbolic", "number of hyperbolic constructed-type points", "1",
          "FD-Jacobian classification (Appendix C): |lambda_2 + lambda_3| > 2 + parabolic_tol"),
        V("n_fixed_points_elliptic", "number of elliptic constructed-type points", "1",
          "|lambda_2 + lambda_3| < 2 - parabolic_tol"),
        V("n_fixed_points_parabolic", "number of parabolic constructed-type points", "1",
          "||lambda_2 + lambda_3| - 2| <= parabolic_tol"),
        V("n_fixed_points_unresolved", "number of constructed-type points left unclassified", "1",
          "the FD Jacobian fails Appendix C's volume check |det - 1| <= 1e-6 even with the step "
          "reduced for the distance to the layer interface (the map is not differentiable there)"),
        V("n_fixed_points_resonant", "number of resonant points fixed by both rotations", "1",
          "bulk shell points with T_z = theta_z/k, T_x = theta_x/m, (k, m) != (1, 1), "
          "k, m <= kmax: also fixed by Phi, not constructed in the paper"),
        V("n_fixed_points_other", "period-one points of Phi not fixed by the rotations (lower bound)",
          "1", "multi-start Gauss-Newton on Phi(X) - X over the bulk shell; a lower bound; "
          "symmetric case only (NaN otherwise)"),
        V("n_fixed_points_rediscovered", "constructed-type points found again by the Phi search",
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
          dtype="i1"),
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
                dtype="i1"))
    for c in "xyz":
        vs.append(V(f"other_fixed_point_{c}", f"{c} of the other period-one points", "1",
                    "sorted by (x, z); NaN padded", dims=op))
    vs.append(V("other_fixed_point_kind", "stability type of the other points", "1", _KIND_DOC,
                dims=op, dtype="i1"))
    return tuple(vs)


def _coords(knobs):
    n = knobs["max_fixed_points"]
    return {"fixed_point": (np.arange(n), {"long_name": "numeric fixed point slot", "units": "1"}),
            "other_fixed_point": (np.arange(n), {"long_name": "other fixed point slot",
                                                 "units": "1"}),
            "analytic_fixed_point": (np.arange(1, 5), {"long_name": "analytic point slot "
                                                       "(Eq. xyz_list_case1 order)", "units": "1"})}


def _cost(knobs, method):
    k = knobs["kmax"]
    return float(k * k * knobs["n_seeds"] ** 2 + 5 * knobs["n_seeds_other"] ** 2)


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
    ),
    kernel="exact_map",
    methods=all_methods(),
    method_keys=("dt", "interface", "rtol", "atol", "max_steps"),
    variables=_variables(),
    extra_dims=lambda knobs: {"fixed_point": knobs["max_fixed_points"],
                              "other_fixed_point": knobs["max_fixed_points"],
                              "analytic_fixed_point": 4},
    extra_coords=_coords,
    cost=_cost,
    cost_unit="seed-pairs",
    seconds_per_unit=1.5e-5,  # measured: ~0.25 s per point with the defaults (2400-case sweep)
    compute=_compute,
    version="5",
))
