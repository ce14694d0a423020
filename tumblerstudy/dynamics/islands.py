"""KAM islands around the elliptic period-one points of an invariant surface, and KAM tubes.

Symmetric case ``eps_z = eps_x = eps`` only: then the surfaces parametrised by the bulk
radius ``rbar`` are invariant (paper §3) and each carries, for
``max(c1, c3) < rbar^2 < upper`` (§4.2), two elliptic period-one points in the bulk,
``(x, y, z)`` with ``x^2 = (rbar^2 - c3)/(1 - c3)``, ``z^2 = (rbar^2 - c1)/(1 - c1)``,
``xz < 0`` (:func:`tumblerstudy.analytic.shell_fixed_points`).  Stacking the islands of
many surfaces gives the KAM tube of Fig. kam_tubes, which pinches off at the parabolic
point as ``rbar -> sqrt(max(c1, c3))^+`` (Fig. psecs_dsnbf).

Seeds
    Around each elliptic point ``E`` (on the sphere ``|X| = rbar``), ``rays`` geodesic rays
    at equal angles ``phi`` in the tangent plane (basis: ``e1`` along the projection of
    ``(1, 0, -1)``, ``e2 = n x e1``, ``n = E/rbar``), each with ``seeds`` points at geodesic
    distances ``r_k = k r_max / seeds``, ``k = 1..seeds``.  ``r_max`` is ``reach = 1.5``
    times the geodesic distance from ``E`` to the nearest hyperbolic point of the shell
    (the island is bounded by curves through the hyperbolic points; at most a quarter
    great circle), so the seeds scale with the island as it pinches off.  A seed that is
    not in the bulk of both rotations is not tracked (the islands studied here are bulk
    islands; the ray ends there).

Criteria (both computed on the same orbits, on the exact-map lanes)
    * ``"divergence"`` (the paper's, §4.5): the mean chord distance ``m_k`` of the seed's
      orbit from ``E`` over ``periods`` (200) periods.  Inside the island ``m_k`` grows in
      proportion to ``r_k`` (nested invariant curves); a seed in the chaotic sea wanders
      the surface and ``m_k`` jumps.  The paper gives no number for "diverges"; here a
      seed diverges when the ratio ``m_k / r_k`` changes by more than ``jump`` (10 %)
      relative to the previous seed's on the same ray (on nested invariant curves the
      ratio, an aspect factor of the curves, varies by ~1 % per seed).
    * ``"birkhoff"`` (sharper; Das, Saiki, Sander & Yorke 2017): the weighted Birkhoff
      average of ``f(X) = x + sqrt(2) z + y/3`` with the weight ``exp(-1/(t(1-t)))``
      over periods ``[0, P)`` and ``[P, 2P)``, ``P >= birkhoff_periods = 1000`` (below).  On an
      invariant circle (quasi-periodic orbit of a smooth map) the two agree to 9-13
      digits at ``P = 1000``; on a chaotic orbit to 0-4 (measured at rbar = 0.62,
      theta = pi, eps = 0.15).  A seed is regular when ``-log10 |WB1 - WB2| >= digits``
      (default 7).

    Along each ray the island edge is the last seed before the first one that fails
    (so secondary island chains outside the first chaotic seed are not counted).  The
    island boundary is the closed curve of those edge points, one per ray, ordered by
    ``phi``; its area on the sphere is ``sum_rays rbar^2 (1 - cos(r*/rbar)) dphi``
    (polar geodesic coordinates, exact for a star-shaped region), reported as a
    fraction of the hemisphere ``2 pi rbar^2``.

Resolution: the edge is known to ``r_max / seeds`` along each ray; the area is
resolved to about ``2 dr / r*`` relative.  Layer (cap) elliptic points, whose islands
lie in the flowing-layer part of the surface, and bulk islands followed across the
interface are :mod:`tumblerstudy.dynamics.surface_islands` (used by the ``islands`` output).
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass, field

import numba
import numpy as np

from .. import analytic
from ..model.driver import accumulator, drive
from ..model.integrators import EXACT
from ..model.stepper import BLOCK, ClosedForm, for_record
from ..protocol import param_record

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_INLINE = dict(_JIT, inline="always")
CRITERIA = ("divergence", "birkhoff")
#: The Birkhoff averages run at least this many turns of the linearised rotation about
#: the elliptic point (``birkhoff_periods`` is the minimum), at most BIRKHOFF_MAX periods.
BIRKHOFF_TURNS = 70
BIRKHOFF_MAX = 20000


def rotation_number(E, eps, theta_z, theta_x):
    """Rotation per period (in turns) of the linearisation of Phi about the elliptic point ``E``:
    ``acos((tr DPhi - 1)/2) / (2 pi)`` (one eigenvalue of DPhi is 1, along the curve;
    central-difference Jacobian of Appendix C)."""
    from ..model import jacobian

    J = jacobian(np.asarray(E, float), (eps, eps, theta_z, theta_x))
    half = 0.5 * (np.trace(J) - 1.0)
    return math.acos(max(-1.0, min(1.0, half))) / (2.0 * math.pi)


@numba.njit(**_JIT)
def _f(x, y, z):
    return x + 1.4142135623730951 * z + y / 3.0


#: The criteria accumulator of the driver: ``e`` the elliptic point, ``n_dist`` and
#: ``weights`` the windows, ``mdist, wb1, wb2`` per seed; ``sd, s1, s2`` a block's sums (work).
Criteria = namedtuple("Criteria", ("e", "n_dist", "weights", "mdist", "wb1", "wb2",
                                   "sd", "s1", "s2"))


@numba.njit(**_INLINE)
def _crit_add(a, blk, m, it):
    """The sums of period ``it`` on the block's state ``X_it``."""
    P = a.weights.shape[0]
    sd = a.sd
    if it < a.n_dist:
        ex, ey, ez = a.e[0], a.e[1], a.e[2]
        for j in range(m):
            dx = blk.x[j] - ex
            dy = blk.y[j] - ey
            dz = blk.z[j] - ez
            sd[j] += math.sqrt(dx * dx + dy * dy + dz * dz)
    if it < P:
        w = a.weights[it]
        s1 = a.s1
        for j in range(m):
            s1[j] += w * _f(blk.x[j], blk.y[j], blk.z[j])
    elif it < 2 * P:
        w = a.weights[it - P]
        s2 = a.s2
        for j in range(m):
            s2[j] += w * _f(blk.x[j], blk.y[j], blk.z[j])


@numba.njit(**_JIT)
def _crit_init(a, blk, start, m):
    for j in range(m):
        a.sd[j] = 0.0
        a.s1[j] = 0.0
        a.s2[j] = 0.0
    _crit_add(a, blk, m, 0)


@numba.njit(**_INLINE)
def _crit_update(a, blk, start, m, n):
    _crit_add(a, blk, m, n)


@numba.njit(**_JIT)
def _crit_finish(a, blk, start, m, n):
    for j in range(m):
        a.mdist[start + j] = a.sd[j] / a.n_dist
        a.wb1[start + j] = a.s1[j]
        a.wb2[start + j] = a.s2[j]


accumulator(Criteria, _crit_init, _crit_update, _crit_finish, radius=False)


@numba.njit(**_JIT)
def criteria_run(kernel, R, pts, e, n_dist, weights, mdist, wb1, wb2):
    """:func:`island_kernel` under any method's stepper (``kernel``, protocol row ``R[0]``)."""
    P = weights.shape[0]
    total = max(n_dist, 2 * P)
    rows = np.zeros(pts.shape[0], dtype=np.int64)
    a = Criteria(e, n_dist, weights, mdist, wb1, wb2, np.empty(BLOCK), np.empty(BLOCK),
                 np.empty(BLOCK))
    # the sums use X_0 .. X_{total-1}: total - 1 periods
    drive(kernel, R, rows, pts, total - 1, a)


def island_kernel(pts, ex, ey, ez, eps_z, eps_x, theta_z, theta_x, n_dist, weights, mdist, wb1,
                  wb2, kernel=None):
    """Per seed: mean chord distance from ``E`` over the first ``n_dist`` periods, and the
    weighted Birkhoff averages of :func:`_f` over ``[0, P)`` and ``[P, 2P)``,
    ``P = len(weights)`` (one orbit of ``max(n_dist, 2P)`` periods on the driver; ``kernel``:
    the method's stepper record, default exact)."""
    if max(n_dist, 2 * weights.shape[0]) < 1:
        raise ValueError("island_kernel: n_dist or weights must be non-empty")
    R = param_record(eps_z, eps_x, theta_z, theta_x)
    criteria_run(for_record(ClosedForm(EXACT) if kernel is None else kernel, R), R,
                 np.ascontiguousarray(pts, dtype=np.float64), np.array([ex, ey, ez], float),
                 int(n_dist), np.ascontiguousarray(weights, dtype=np.float64), mdist, wb1, wb2)


def birkhoff_weights(P):
    """Normalised weights ``exp(-1/(t(1-t)))``, ``t = (n + 1/2)/P``, ``n = 0..P-1``."""
    t = (np.arange(P) + 0.5) / P
    w = np.exp(-1.0 / (t * (1.0 - t)))
    return w / w.sum()


@dataclass
class Island:
    """One island around the elliptic point ``center`` on the shell ``rbar``.

    ``boundary``: ``(rays, 3)`` closed curve (edge point per ray, ordered by angle;
    the centre where a ray's first seed already fails); ``radius``: ``(rays,)`` geodesic
    edge distance per ray; ``area``: on the sphere; ``area_fraction``: over ``2 pi rbar^2``;
    ``criterion``; ``dr``: the seed spacing along the rays (resolution of the edge);
    ``r_max``: ray length; ``phi``: ray angles; ``truncated``: ``(rays,)`` True where the
    ray's edge is not a detected island edge but the end of the bulk part of the shell
    or of the ray (every seed regular up to ``r_max``).
    """

    center: np.ndarray
    boundary: np.ndarray
    radius: np.ndarray
    area: float
    area_fraction: float
    criterion: str
    dr: float
    r_max: float
    phi: np.ndarray
    truncated: np.ndarray = None


@dataclass
class ShellIslands:
    """Result of :func:`shell_islands`: per criterion, a list of :class:`Island` (one per
    elliptic point), and the raw per-seed diagnostics."""

    eps: float
    theta_z: float
    theta_x: float
    rbar: float
    islands: dict = field(default_factory=dict)
    elliptic: np.ndarray = None
    hyperbolic: np.ndarray = None
    diagnostics: dict = field(default_factory=dict)

    def count(self, criterion="divergence"):
        return sum(1 for isl in self.islands.get(criterion, []) if isl.area > 0)

    def total_area_fraction(self, criterion="divergence"):
        return float(sum(isl.area_fraction for isl in self.islands.get(criterion, [])))


def _frame(E, rbar):
    n = E / rbar
    a = np.array([1.0, 0.0, -1.0])
    e1 = a - np.dot(a, n) * n
    if np.linalg.norm(e1) < 1e-8:
        a = np.array([0.0, 0.0, 1.0])
        e1 = a - np.dot(a, n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return n, e1, e2


def _on_sphere(n, e1, e2, rbar, r, phi):
    """Points at geodesic distance ``r`` in direction ``phi`` from ``rbar n`` (broadcast)."""
    g = np.asarray(r)[..., None] / rbar
    d = np.cos(phi)[..., None] * e1 + np.sin(phi)[..., None] * e2
    return rbar * (np.cos(g) * n + np.sin(g) * d)


def shell_points(eps, theta_z, theta_x, rbar):
    """``(elliptic (k, 3), hyperbolic (l, 3))`` bulk period-one points of the shell (§4.2)."""
    sf = analytic.shell_fixed_points(eps, theta_z, theta_x, rbar)
    types = np.asarray(sf.types)
    ok = np.asarray(sf.exists) & bool(np.asarray(sf.valid))
    pos = np.asarray(sf.positions)
    return pos[ok & (types == "elliptic")], pos[ok & (types == "hyperbolic")]


def _check(eps, theta_z, theta_x, rbar):
    for name, v in (("eps", eps), ("theta_z", theta_z), ("theta_x", theta_x), ("rbar", rbar)):
        if not np.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v!r}")
    if not (0.0 < eps < 1.0):
        raise ValueError(f"eps must lie in (0, 1), got {eps!r}")
    if not (eps < rbar <= 1.0):
        raise ValueError(f"rbar must lie in (eps, 1] = ({eps:g}, 1], got {rbar!r}")


def _edges(ok_seed, n_rays, n_seeds):
    """Index (per ray) of the last seed before the first failing one (-1: none)."""
    ok = ok_seed.reshape(n_rays, n_seeds)
    fail = ~ok
    first = np.where(fail.any(axis=1), fail.argmax(axis=1), n_seeds)
    return first - 1


def orbit_settings(E, hyp, rbar, eps, theta_z, theta_x, birkhoff_periods, birkhoff_turns, reach,
                   diagnostics):
    """Birkhoff weights and ray length ``r_max`` for the elliptic point ``E``.

    The Birkhoff window runs at least ``birkhoff_turns`` linearised turns about ``E``
    (at most :data:`BIRKHOFF_MAX` periods); ``r_max`` is ``reach`` times the geodesic
    distance (on the sphere ``rbar``) to the nearest of the hyperbolic points ``hyp``, at
    most a quarter great circle.  Appends ``rotation_number`` and ``birkhoff_periods`` to
    ``diagnostics``.
    """
    omega = rotation_number(E, eps, theta_z, theta_x)
    pb = birkhoff_periods
    if omega > 0:
        pb = int(min(BIRKHOFF_MAX, max(pb, math.ceil(birkhoff_turns / omega))))
    w = birkhoff_weights(pb)
    diagnostics.setdefault("rotation_number", []).append(omega)
    diagnostics.setdefault("birkhoff_periods", []).append(pb)
    chord = np.linalg.norm(hyp - E, axis=1).min() if hyp.shape[0] else rbar * math.sqrt(2.0)
    r_max = min(reach * 2.0 * rbar * math.asin(min(1.0, chord / (2.0 * rbar))),
                0.5 * math.pi * rbar)
    return w, r_max


def islands_of(E, verdicts, blocked, dr, r_max, phi, shape):
    """The criteria loop: one :class:`Island` per criterion of :data:`CRITERIA`.

    ``verdicts``: per criterion the ``(rays, seeds)`` regular/chaotic verdicts of the seeds;
    along each ray the edge is the last seed before the first failing one (index ``k``,
    -1: none), at ``r* = (k + 1) dr`` (0: none); ``truncated`` where that first failing
    seed is ``blocked`` (e.g. outside the bulk) or the ray ended with every seed regular.
    ``shape(crit, k, r*)`` gives ``(boundary, area, area_fraction)`` of the region.
    Returns ``{criterion: Island}``.
    """
    out = {}
    for crit, ok in zip(CRITERIA, verdicts):
        rays, seeds = ok.shape
        k = _edges(ok.reshape(-1), rays, seeds)
        rstar = np.where(k >= 0, (k + 1) * dr, 0.0)
        nxt = np.minimum(k + 1, seeds - 1)
        truncated = ((k + 1 < seeds) & blocked[np.arange(rays), nxt]) | (k + 1 == seeds)
        bnd, area, frac = shape(crit, k, rstar)
        out[crit] = Island(E.copy(), bnd, rstar, area, frac, crit, dr, r_max, phi, truncated)
    return out


def sphere_shape(E, e1, e2, rbar, phi):
    """``shape`` of :func:`islands_of` on the sphere ``|X| = rbar``: the boundary points at
    geodesic distance ``r*`` along the rays ``phi`` (frame ``e1, e2`` at ``E``) and the area
    ``sum_rays rbar^2 (1 - cos(r*/rbar)) dphi``, as a fraction of ``2 pi rbar^2``."""
    n = E / rbar
    dphi = 2.0 * np.pi / phi.size

    def shape(crit, k, rstar):
        area = float(np.sum(rbar * rbar * (1.0 - np.cos(rstar / rbar))) * dphi)
        return _on_sphere(n, e1, e2, rbar, rstar, phi), area, area / (2.0 * np.pi * rbar * rbar)
    return shape


def criteria(X, track, r, E, eps, theta_z, theta_x, periods, w, jump, digits):
    """Both island criteria on the ``(rays, seeds)`` seeds ``X`` (flattened ``(rays*seeds, 3)``)
    whose ``track`` is set: ``(mean distance, Birkhoff digits, ok_divergence, ok_birkhoff)``.

    The paper's: the mean distance from ``E`` over the orbit, relative to the seed's start
    distance ``r``, may not jump by more than ``jump`` from one seed to the next; the
    sharper one adds two weighted-Birkhoff windows agreeing to ``digits`` digits.  Untracked
    seeds count as outside.
    """
    rays, seeds = track.shape
    md = np.full(X.shape[0], np.inf)
    wb1 = np.zeros(X.shape[0])
    wb2 = np.full(X.shape[0], np.inf)
    tr = track.reshape(-1)
    if tr.any():
        Xb = np.ascontiguousarray(X[tr])
        a, b, c = (np.empty(Xb.shape[0]) for _ in range(3))
        island_kernel(Xb, E[0], E[1], E[2], eps, eps, theta_z, theta_x, periods, w, a, b, c)
        md[tr], wb1[tr], wb2[tr] = a, b, c
    md = md.reshape(rays, seeds)
    ratio = md / r[None, :]
    with np.errstate(invalid="ignore"):
        step = np.abs(np.diff(ratio, axis=1)) / ratio[:, :-1]
    ok_div = track.copy()
    ok_div[:, 1:] &= step <= jump
    with np.errstate(divide="ignore", invalid="ignore"):
        dig = -np.log10(np.abs(wb1 - wb2)).reshape(rays, seeds)
    ok_wb = (dig >= digits) & ok_div
    return md, dig, ok_div, ok_wb


def shell_islands(eps, theta_z, theta_x, rbar, rays=32, seeds=48, periods=200, jump=0.1,
                  birkhoff_periods=1000, digits=7.0, reach=1.5, birkhoff_turns=BIRKHOFF_TURNS):
    """Islands around the bulk elliptic period-one points of the invariant surface ``rbar``.

    Symmetric case (one ``eps`` for both rotations).  ``rays`` x ``seeds`` seeds per
    elliptic point; ``periods`` and ``jump`` for the divergence criterion,
    ``birkhoff_periods`` (the orbit runs twice that) and ``digits`` for the Birkhoff
    criterion (run for at least ``birkhoff_turns`` linearised turns about the elliptic
    point; 0 to use ``birkhoff_periods`` as given); see the module docstring.  Returns
    :class:`ShellIslands` with
    ``islands["divergence"]`` and ``islands["birkhoff"]``.
    """
    eps, theta_z, theta_x, rbar = float(eps), float(theta_z), float(theta_x), float(rbar)
    _check(eps, theta_z, theta_x, rbar)
    rays, seeds, periods, birkhoff_periods = int(rays), int(seeds), int(periods), int(birkhoff_periods)
    if rays < 3 or seeds < 4 or periods < 1 or birkhoff_periods < 10:
        raise ValueError("need rays >= 3, seeds >= 4, periods >= 1, birkhoff_periods >= 10")
    ell, hyp = shell_points(eps, theta_z, theta_x, rbar)
    res = ShellIslands(eps, theta_z, theta_x, rbar, {c: [] for c in CRITERIA}, ell, hyp)
    if ell.shape[0] == 0:
        return res
    phi = 2.0 * np.pi * np.arange(rays) / rays
    for E in ell:
        n, e1, e2 = _frame(E, rbar)
        w, r_max = orbit_settings(E, hyp, rbar, eps, theta_z, theta_x, birkhoff_periods,
                                  birkhoff_turns, reach, res.diagnostics)
        dr = r_max / seeds
        r = dr * np.arange(1, seeds + 1)
        X = _on_sphere(n, e1, e2, rbar, r[None, :], phi[:, None]).reshape(-1, 3)
        L2 = 1.0 - X[:, 0] ** 2 - X[:, 2] ** 2
        bulk = X[:, 1] < -eps * np.sqrt(np.clip(L2, 0.0, None))
        bulk = bulk.reshape(rays, seeds)
        md, dig, ok_div, ok_wb = criteria(X, bulk, r, E, eps, theta_z, theta_x, periods, w,
                                          jump, digits)
        res.diagnostics.setdefault("mean_distance", []).append(md)
        res.diagnostics.setdefault("birkhoff_digits", []).append(dig)
        res.diagnostics.setdefault("in_bulk", []).append(bulk)
        res.diagnostics.setdefault("r", []).append(r)
        # a ray whose first failing seed is outside the bulk is truncated: the island is cut
        # there
        cap = sphere_shape(E, e1, e2, rbar, phi)
        for crit, isl in islands_of(E, (ok_div, ok_wb), ~bulk, dr, r_max, phi, cap).items():
            res.islands[crit].append(isl)
    return res


def polar_coords(points, center, rbar):
    """Geodesic distance and angle ``phi`` (the frame of :func:`shell_islands`) of
    ``points`` on the sphere ``rbar`` around ``center``."""
    n, e1, e2 = _frame(np.asarray(center, float), rbar)
    P = np.asarray(points, float) / rbar
    cosg = np.clip(P @ n, -1.0, 1.0)
    t = P - cosg[:, None] * n
    return rbar * np.arccos(cosg), np.mod(np.arctan2(t @ e2, t @ e1), 2.0 * np.pi)


@dataclass
class KamTube:
    """Result of :func:`kam_tube`: one tube (around one elliptic curve) as stacked rings.

    ``rbar``: ``(m,)`` surfaces; ``rings``: ``(m, rays, 3)`` island boundaries (the centre
    repeated where a surface has no island); ``axis``: ``(m, 3)`` the elliptic period-one
    curve (its point on each surface); ``area_fraction``: ``(m,)``; ``triangles``:
    ``(t, 3)`` indices into ``rings.reshape(-1, 3)`` meshing consecutive rings (two
    triangles per quad, rings closed in ``phi``); ``criterion``.  The second tube
    (``which=1``) is the mirror image across ``x = z`` of ``P_z`` of this one when
    ``theta_z = theta_x`` (the mirror turns ``P_x P_z`` into ``P_z P_x``), close to but not
    exactly the mirror image of this one (docs/chaos.md).
    """

    rbar: np.ndarray
    rings: np.ndarray
    axis: np.ndarray
    area_fraction: np.ndarray
    triangles: np.ndarray
    criterion: str

    @property
    def vertices(self):
        return self.rings.reshape(-1, 3)


def ring_triangles(m, rays):
    """Triangles joining ``m`` stacked closed rings of ``rays`` vertices each."""
    tri = []
    for i in range(m - 1):
        for k in range(rays):
            a = i * rays + k
            b = i * rays + (k + 1) % rays
            c = (i + 1) * rays + k
            d = (i + 1) * rays + (k + 1) % rays
            tri.append((a, b, d))
            tri.append((a, d, c))
    return np.asarray(tri, dtype=np.int64).reshape(-1, 3)


def kam_tube(eps=0.15, theta_z=math.pi, theta_x=math.pi, rbar=None, criterion="divergence",
             which=0, rays=32, seeds=48, periods=200, jump=0.1, birkhoff_periods=1000,
             digits=7.0, reach=1.5, birkhoff_turns=BIRKHOFF_TURNS):
    """The KAM tube around one normally elliptic period-one curve (paper §4.5, Fig. kam_tubes).

    ``rbar``: the surfaces (default: 12 values from just above ``sqrt(max(c1, c3))`` to
    0.9 of the upper bound of §4.2); ``which``: 0 for the elliptic point with ``x > 0``,
    1 for ``x < 0``; other arguments as in :func:`shell_islands`.  Surfaces without an
    elliptic point give a degenerate ring (area 0) at NaN.
    """
    from ..validate import period_count, real_number, real_values

    eps = real_number("eps", eps)                  # e.g. kam_tube(Protocol) by mistake
    theta_z = real_number("theta_z", theta_z)
    theta_x = real_number("theta_x", theta_x)
    if not 0.0 < eps < 1.0:
        raise ValueError(f"eps must be in (0, 1), got {eps!r}")
    for name, v in (("rays", rays), ("seeds", seeds), ("periods", periods),
                    ("birkhoff_periods", birkhoff_periods)):
        if period_count(name, v) < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    if rbar is not None:
        real_values("rbar", rbar, 0.0, 1.0, lo_open=True)
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    if rbar is None:
        lo2, up2 = (float(v) for v in analytic.shell_bounds(eps, theta_z, theta_x))
        lo = math.sqrt(lo2)
        hi = math.sqrt(lo2 + 0.9 * (up2 - lo2))
        rbar = np.linspace(lo + 0.02 * (hi - lo), hi, 12)
    rbar = np.atleast_1d(np.asarray(rbar, float))
    rings = np.full((rbar.size, rays, 3), np.nan)
    axis = np.full((rbar.size, 3), np.nan)
    area = np.zeros(rbar.size)
    for i, rb in enumerate(rbar):
        res = shell_islands(eps, theta_z, theta_x, rb, rays, seeds, periods, jump, birkhoff_periods,
                            digits, reach, birkhoff_turns)
        isl = sorted(res.islands[criterion], key=lambda s: -s.center[0])
        if len(isl) > which:
            rings[i] = isl[which].boundary
            axis[i] = isl[which].center
            area[i] = isl[which].area_fraction
    return KamTube(rbar, rings, axis, area, ring_triangles(rbar.size, rays), criterion)
