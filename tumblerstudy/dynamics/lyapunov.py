"""Finite-time largest Lyapunov exponents of the period map Phi (chaos indicator).

Method
------
For each tracer a unit tangent vector ``v`` is carried along the orbit.  Every period
the tangent image ``DPhi(X) v`` is estimated by a *central difference on the current
point*::

    w = (Phi(X + h v) - Phi(X - h v)) / (2 h),     log_sum += log|w|,    v = w / |w|

and the reference point moves on to ``Phi(X)``.  The displacement is re-created at size
``h`` from the reference trajectory each period (renormalisation every period), so the
two companions never separate beyond ``h |DPhi|`` and the estimate is that of the
tangent map, with truncation error ``O(h^2)`` and round-off ``O(ulp / h)`` per step
(``h = 1e-7`` by default: both ~1e-9 relative).  The finite-time exponent after
``n`` periods is ``lambda_n = log_sum / n`` (natural log, per period).

Why not the analytic derivative: Phi is only piecewise smooth.  Its derivative jumps
where a point starts or ends a rotation on the bulk/layer interface (the two branches
of ``streamline_state``) and it is not Lipschitz at the wall and the poles
(``dT/dD ~ 1/sqrt(D)``).  A stencil of half-width ``h`` straddles the interface with
probability ``~ h`` per period; when it does, the step uses a mean of the two one-sided
derivatives (a bounded error for that one period, not a blow-up), which changes
``lambda_n`` by ``O(1/n)`` at most.  Near the wall (``D`` of order ``h``) the stencil
itself is clamped by the kernel; tracers seeded at ``rbar < 1`` in the symmetric case
never get there (their ``D`` is conserved).

Kernel
------
The tracers run on the driver of the kernel contract (:mod:`tumblerstudy.model.driver`)
with the accumulator :class:`Tangent`: each tracer takes three lanes of a block (reference,
plus and minus companions, up to :data:`TPB` tracers per block), so one step of the method's
stepper advances all three, and after each period the accumulator takes the tangent and
places the next companions.  The tangent update (:func:`_tangent_update`) is the same
numba loop for every map, so the linear-map check (:func:`linear_map_lyapunov`, a map with
a known exponent) runs the very renormalisation code the tumbler uses.

Methods: every method the registry does not refuse (``MethodEntry.refuses``): the
companion-trajectory estimate needs no tangent map of the method, only a period map smooth
on the scale ``h`` -- the closed form and a fixed-step Runge--Kutta map are; float32 lanes
(``exact32``: no resolution at ``h``) and adaptive step-size control (``dopri5``: a map rough
at the scale of its tolerance) are refused.

Convergence
-----------
``lambda_n`` is stored at the checkpoint periods (``n/8, n/4, n/2, n`` by default), so
regular and chaotic tracers can be told apart by the trend as well as by the value: on
an invariant circle the tangent grows linearly (shear), ``lambda_n ~ log(c n)/n``; in
the chaotic sea ``lambda_n`` levels off at a positive value.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numba
import numpy as np

from ..model.api import _as_protocol, as_points
from ..model.detmath import log as dm_log
from ..model.driver import accumulator, drive
from ..model.integrators import Method, get_method
from ..model.stepper import BLOCK

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_INLINE = dict(_JIT, inline="always")

#: Default stencil half-width of the central-difference tangent.
H_DEFAULT = 1e-7
#: Default start direction of the tangent vector (generic: not along a coordinate axis
#: or a symmetry plane of the tumbler).
V0_DEFAULT = (0.6, -0.48, 0.64)


@numba.njit(**_JIT)
def _companions(bx, by, bz, vx, vy, vz, px, py, pz, qx, qy, qz, m, h):
    """``P = X + h v``, ``Q = X - h v`` for the ``m`` tracers of a block."""
    for j in range(m):
        px[j] = bx[j] + h * vx[j]
        py[j] = by[j] + h * vy[j]
        pz[j] = bz[j] + h * vz[j]
        qx[j] = bx[j] - h * vx[j]
        qy[j] = by[j] - h * vy[j]
        qz[j] = bz[j] - h * vz[j]


@numba.njit(**_JIT)
def _tangent_update(vx, vy, vz, px, py, pz, qx, qy, qz, m, h, logsum):
    """Central-difference tangent image, log of its growth accumulated, ``v`` renormalised.

    Shared by every map (the tumbler's and :func:`linear_map_lyapunov`'s test maps).
    A tangent that collapses to 0 (a degenerate stencil) is reset to the default
    direction and contributes ``log(tiny)`` so the tracer is flagged, not hidden.
    """
    inv = 0.5 / h
    for j in range(m):
        wx = (px[j] - qx[j]) * inv
        wy = (py[j] - qy[j]) * inv
        wz = (pz[j] - qz[j]) * inv
        nrm = math.sqrt(wx * wx + wy * wy + wz * wz)
        if nrm > 0.0:
            logsum[j] += dm_log(nrm)  # libm-free: the same on every CPU
            vx[j] = wx / nrm
            vy[j] = wy / nrm
            vz[j] = wz / nrm
        else:
            logsum[j] += -745.0
            vx[j] = 0.6
            vy[j] = -0.48
            vz[j] = 0.64


#: Tracers per block of the driver: the ``c <= TPB`` tracers of a block take three lanes each,
#: the reference ``j`` and the companions ``c + j`` (``X + h v``) and ``2 c + j`` (``X - h v``).
TPB = BLOCK // 3

#: The accumulator of the driver: ``v`` the ``(n, 3)`` unit start tangents, ``ck`` the
#: checkpoints, ``out[t, k]`` / ``final[t]`` the results, ``status[t]`` the worst lane status of
#: tracer ``t``, ``h`` the stencil, ``n`` the number of tracers; ``vx, vy, vz, ls`` a block's
#: tangents and log sums and ``kk[0]`` its next checkpoint (work).
Tangent = namedtuple("Tangent", ("v", "ck", "out", "final", "status", "h", "n",
                                 "vx", "vy", "vz", "ls", "kk"))


@numba.njit(**_INLINE)
def _tracers_of(a, start):
    """First tracer and number of tracers of the block that starts at lane ``start``."""
    t0 = (start // BLOCK) * TPB
    return t0, min(TPB, a.n - t0)


@numba.njit(**_INLINE)
def _place(a, blk, c):
    """The companions ``X +- h v`` of the block's ``c`` references (lanes of the block)."""
    T2 = 2 * c
    _companions(blk.x, blk.y, blk.z, a.vx, a.vy, a.vz, blk.x[c:T2], blk.y[c:T2],
                blk.z[c:T2], blk.x[T2:], blk.y[T2:], blk.z[T2:], c, a.h)


@numba.njit(**_JIT)
def _tan_init(a, blk, start, m):
    t0, c = _tracers_of(a, start)
    for j in range(c):
        a.vx[j] = a.v[t0 + j, 0]
        a.vy[j] = a.v[t0 + j, 1]
        a.vz[j] = a.v[t0 + j, 2]
        a.ls[j] = 0.0
    a.kk[0] = 0
    _place(a, blk, c)


@numba.njit(**_INLINE)
def _tan_update(a, blk, start, m, n):
    t0, c = _tracers_of(a, start)
    T2 = 2 * c
    _tangent_update(a.vx, a.vy, a.vz, blk.x[c:T2], blk.y[c:T2], blk.z[c:T2],
                    blk.x[T2:], blk.y[T2:], blk.z[T2:], c, a.h, a.ls)
    ck = a.ck
    k = a.kk[0]
    while k < ck.shape[0] and ck[k] == n:
        for j in range(c):
            a.out[t0 + j, k] = a.ls[j] / n
        k += 1
    a.kk[0] = k
    _place(a, blk, c)


@numba.njit(**_JIT)
def _tan_finish(a, blk, start, m, n):
    t0, c = _tracers_of(a, start)
    for j in range(c):
        s = max(blk.status[j], blk.status[c + j], blk.status[2 * c + j])
        a.status[t0 + j] = s
        if s != 0:                      # an ODE method's failed lane: no exponent
            for k in range(a.ck.shape[0]):
                a.out[t0 + j, k] = np.nan
        a.final[t0 + j, 0] = blk.x[j]
        a.final[t0 + j, 1] = blk.y[j]
        a.final[t0 + j, 2] = blk.z[j]


accumulator(Tangent, _tan_init, _tan_update, _tan_finish)   # radius: the plain forward loop (measured faster)


@numba.njit(**_JIT)
def lane_layout(pts, rows):
    """Seeds and record rows of the driver's lanes: ``c <= TPB`` tracers per block, each in
    three lanes (reference and two companions, the companions placed by the accumulator); a
    full block's spare lane repeats its first tracer, the last block has ``3 c`` lanes."""
    n = pts.shape[0]
    nb = (n + TPB - 1) // TPB
    c_last = n - (nb - 1) * TPB
    seeds = np.empty(((nb - 1) * BLOCK + 3 * c_last, 3))
    lrows = np.empty(seeds.shape[0], dtype=np.int64)
    for b in range(nb):
        t0 = b * TPB
        c = min(TPB, n - t0)
        for lane in range(min(BLOCK, seeds.shape[0] - b * BLOCK)):
            t = t0 + (lane % c if lane < 3 * c else 0)
            seeds[b * BLOCK + lane, 0] = pts[t, 0]
            seeds[b * BLOCK + lane, 1] = pts[t, 1]
            seeds[b * BLOCK + lane, 2] = pts[t, 2]
            lrows[b * BLOCK + lane] = rows[t]
    return seeds, lrows


@numba.njit(**_JIT)
def tangent_run(kernel, R, rows, pts, v0, checkpoints, h, out, final, status):
    """``out[t, k] = lambda_{checkpoints[k]}`` of tracer ``t`` (seed ``pts[t]``, protocol
    ``R[rows[t]]``, start tangent ``v0[t]``) under ``kernel`` on the driver; ``final[t]`` its
    end point, ``status[t]`` its failure code (0 ok; else ``out[t]`` is NaN)."""
    seeds, lrows = lane_layout(pts, rows)
    a = Tangent(v0, checkpoints, out, final, status, h, pts.shape[0], np.empty(TPB),
                np.empty(TPB), np.empty(TPB), np.empty(TPB), np.zeros(1, np.int64))
    drive(kernel, R, lrows, seeds, checkpoints[checkpoints.shape[0] - 1], a)


@numba.njit(**_JIT)
def _linear_lanes(bx, by, bz, m, M, torus):
    """One step of the linear map ``X -> M X`` (``torus``: taken mod 1 in every coordinate)."""
    for j in range(m):
        x = bx[j]
        y = by[j]
        z = bz[j]
        nx = M[0, 0] * x + M[0, 1] * y + M[0, 2] * z
        ny = M[1, 0] * x + M[1, 1] * y + M[1, 2] * z
        nz = M[2, 0] * x + M[2, 1] * y + M[2, 2] * z
        if torus:
            nx -= math.floor(nx)
            ny -= math.floor(ny)
            nz -= math.floor(nz)
        bx[j] = nx
        by[j] = ny
        bz[j] = nz


@numba.njit(**_JIT)
def linear_map_kernel(pts, v0, M, checkpoints, h, out):
    """:func:`tangent_run` for ``X -> M X mod 1`` (same companions, same tangent update).

    The companions are mapped without the mod (``M (X +- h v)`` is the reference's image
    plus ``+- h M v``; the integer shift of the reference is applied to all three), so
    the stencil never wraps around the torus.
    """
    n = pts.shape[0]
    nper = checkpoints[checkpoints.shape[0] - 1]
    bx = np.empty(BLOCK)
    by = np.empty(BLOCK)
    bz = np.empty(BLOCK)
    vx = np.empty(BLOCK)
    vy = np.empty(BLOCK)
    vz = np.empty(BLOCK)
    px = np.empty(BLOCK)
    py = np.empty(BLOCK)
    pz = np.empty(BLOCK)
    qx = np.empty(BLOCK)
    qy = np.empty(BLOCK)
    qz = np.empty(BLOCK)
    ls = np.empty(BLOCK)
    for start in range(0, n, BLOCK):
        m = min(BLOCK, n - start)
        for j in range(m):
            bx[j] = pts[start + j, 0]
            by[j] = pts[start + j, 1]
            bz[j] = pts[start + j, 2]
            vx[j] = v0[start + j, 0]
            vy[j] = v0[start + j, 1]
            vz[j] = v0[start + j, 2]
            ls[j] = 0.0
        k = 0
        for it in range(1, nper + 1):
            _companions(bx, by, bz, vx, vy, vz, px, py, pz, qx, qy, qz, m, h)
            _linear_lanes(bx, by, bz, m, M, False)
            _linear_lanes(px, py, pz, m, M, False)
            _linear_lanes(qx, qy, qz, m, M, False)
            for j in range(m):  # the reference's integer shift, applied to all three
                sx = math.floor(bx[j])
                sy = math.floor(by[j])
                sz = math.floor(bz[j])
                bx[j] -= sx
                by[j] -= sy
                bz[j] -= sz
                px[j] -= sx
                py[j] -= sy
                pz[j] -= sz
                qx[j] -= sx
                qy[j] -= sy
                qz[j] -= sz
            _tangent_update(vx, vy, vz, px, py, pz, qx, qy, qz, m, h, ls)
            while k < checkpoints.shape[0] and checkpoints[k] == it:
                for j in range(m):
                    out[start + j, k] = ls[j] / it
                k += 1


@dataclass
class LyapunovResult:
    """Result of :func:`lyapunov`.

    ``exponent``: ``(n,)`` finite-time largest exponent after ``periods`` (per period,
    natural log); ``history``: ``(n, k)`` the exponent at each checkpoint;
    ``checkpoints``: ``(k,)`` the period counts; ``final``: ``(n, 3)`` end points
    ``Phi^periods(X)``; ``h``: the stencil half-width used.
    """

    exponent: np.ndarray
    history: np.ndarray
    checkpoints: np.ndarray
    final: np.ndarray
    h: float

    def chaotic(self, threshold):
        """Boolean per tracer: final exponent above ``threshold``."""
        return self.exponent > threshold

    @property
    def trend(self):
        """``lambda_n / lambda_{n/2}``-style ratio of the last two checkpoints (per tracer).

        About ``checkpoints[-2] / checkpoints[-1]`` (0.5 for the default doubling) times
        a log factor on a regular orbit, about 1 in the chaotic sea.
        """
        if self.history.shape[1] < 2:
            return np.full(self.history.shape[0], np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.history[:, -1] / self.history[:, -2]


def _checkpoints(periods, checkpoints):
    from ..validate import period_count

    if isinstance(periods, np.bool_):
        periods = bool(periods)
    periods = period_count("periods", periods)       # one sentence for 2**63, 'a', None, inf
    if periods < 1:
        raise ValueError(f"periods must be a positive integer, got {periods!r}")
    if checkpoints is None:
        ck = sorted({max(1, periods // 8), max(1, periods // 4), max(1, periods // 2), periods})
    else:
        ck = sorted({int(c) for c in np.atleast_1d(checkpoints)} | {periods})
        if ck[0] < 1 or ck[-1] > periods:
            raise ValueError(f"checkpoints must lie in [1, periods={periods}], got {list(checkpoints)}")
    return np.asarray(ck, dtype=np.int64)


def _start_vectors(n, vector):
    v = np.asarray(V0_DEFAULT if vector is None else vector, dtype=float)
    if v.shape == (3,):
        v = np.broadcast_to(v, (n, 3))
    if v.shape != (n, 3):
        raise ValueError(f"vector must have shape (3,) or ({n}, 3), got {v.shape}")
    nrm = np.linalg.norm(v, axis=1)
    if not np.all(nrm > 0) or not np.all(np.isfinite(v)):
        raise ValueError("vector: start tangents must be finite and non-zero")
    return np.ascontiguousarray(v / nrm[:, None])


def _check_h(h):
    h = float(h)
    if not (1e-12 <= h <= 1e-3):
        raise ValueError(f"h must lie in [1e-12, 1e-3] (stencil half-width), got {h!r}")
    return h


def lyapunov(points, protocol, periods=1000, checkpoints=None, h=H_DEFAULT, vector=None,
             method="exact"):
    """Finite-time largest Lyapunov exponent of ``Phi`` for each tracer.

    ``points``: ``(n, 3)`` (or ``(3,)``) in the filled half-ball; ``protocol``: a
    :class:`tumblerstudy.Protocol` (or dict / 4-tuple).  ``periods``: how many periods;
    ``checkpoints``: period counts at which the running exponent is also recorded
    (default ``periods/8, /4, /2, periods``); ``h``: stencil half-width of the
    central-difference tangent (see the module docstring); ``vector``: start tangent(s);
    ``method``: a name or :class:`~tumblerstudy.model.integrators.Method` (the driver runs
    its stepper; the registry's ``refuses`` says which methods the stencil cannot serve).

    Returns a :class:`LyapunovResult`.  A tracer in the chaotic sea has an exponent
    that levels off at a positive value; one on an invariant circle (an island, or a
    protocol without chaos) decays like ``log(n)/n``.
    """
    pts, single = as_points(points)
    p = _as_protocol(protocol)
    ck = _checkpoints(periods, checkpoints)
    h = _check_h(h)
    v0 = _start_vectors(pts.shape[0], vector)
    meth = get_method(method) if isinstance(method, (str, Method)) else method
    if meth.refusal("lyapunov"):
        raise ValueError(meth.refusal("lyapunov"))
    R = p.record
    meth.check_record(R)
    out = np.empty((pts.shape[0], ck.size))
    final = np.empty_like(pts)
    status = np.zeros(pts.shape[0], dtype=np.int8)
    tangent_run(meth.kernel_for(R), R, np.zeros(pts.shape[0], np.int64), pts, v0, ck, h, out, final,
                status)
    res = LyapunovResult(out[:, -1].copy(), out, ck, final, h)
    if single:
        res = LyapunovResult(res.exponent[0], out[0], ck, final[0], h)
    return res


def linear_map_lyapunov(points, matrix, periods=200, checkpoints=None, h=H_DEFAULT, vector=None):
    """Finite-time largest exponent of ``X -> M X (mod 1)`` through the same tangent code.

    A check with a known answer: for a hyperbolic integer matrix (a cat map) the
    exponent of almost every tracer is ``log |mu_max|``, the largest eigenvalue modulus.
    Returns ``(exponent (n,), history (n, k), checkpoints (k,))``.
    """
    pts = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {pts.shape}")
    M = np.ascontiguousarray(np.asarray(matrix, dtype=float))
    if M.shape != (3, 3):
        raise ValueError(f"matrix must be 3x3, got shape {M.shape}")
    ck = _checkpoints(periods, checkpoints)
    h = _check_h(h)
    v0 = _start_vectors(pts.shape[0], vector)
    out = np.empty((pts.shape[0], ck.size))
    linear_map_kernel(pts, v0, M, ck, h, out)
    return out[:, -1].copy(), out, ck
