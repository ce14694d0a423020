"""Fundamental-domain growth of a one-dimensional invariant manifold, for any map.

The grower knows nothing of the tumbler: it takes a vectorised map ``g(points, n)`` (``n``
applications to every row of a ``(m, d)`` array), a *seed* ``s(tau)``, ``tau in [0, 1]``, of
one branch (the fundamental domain: ``s(0) = p0 + alpha v``, ``s(1) ~ g(s(0))``), and grows
the branch as the sequence of levels ``W_n = g^n(s([0, 1]))``, ``n = 0, 1, ...``.

Every vertex is the exact image of a point of the seed: vertex ``(n, tau)`` is
``g^n(s(tau))``.  Level ``n`` starts from the images of level ``n - 1``'s vertices (one map
evaluation each) and is then refined by inserting the midpoint (in ``tau``) of an interval
and mapping it ``n`` times from the seed (``n`` evaluations), until

* every segment is shorter than ``dmax`` (distance criterion), and
* at every vertex the turning angle ``a`` between the two segments satisfies
  ``a <= amax`` and ``a * l <= chord_tol`` (``l`` the longer segment; the polyline then
  stays within about ``chord_tol / 4`` of a smooth curve: angle criteria),

except where the segment is already shorter than ``dmin`` (a kink of a piecewise smooth
map, e.g. at the tumbler's layer interface, where no insertion can straighten the corner)
or the ``tau`` gap fell below ``tau_min`` (the map amplifies round-off there).  No vertex is
ever interpolated across a kink: a new vertex is always an image of the seed.

Levels are joined into one polyline per branch (level ``n``'s ``tau = 1`` end is dropped,
it is level ``n + 1``'s ``tau = 0`` start up to ``O(alpha^2)``), cut where the arc length
reaches the target.  :func:`polyline_distance` gives the distance of points from a polyline
(one-sided invariance error of the result).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numba
import numpy as np


@dataclass
class Branch:
    """One grown branch: vertices in order along the manifold from the fixed point."""

    points: np.ndarray                 # (m, d)
    level: np.ndarray                  # (m,) level n of each vertex (g applied n times)
    tau: np.ndarray                    # (m,) fundamental-domain parameter of each vertex
    arc_length: np.ndarray             # (m,) arc length from the first vertex
    evaluations: int = 0               # map evaluations spent (single applications of g)
    levels_reached: int = 0
    stopped_by: str = ""               # "arc_length", "levels", "max_vertices", "max_evaluations"
    #                                    (grow_curve names "levels" "periods")
    n_kinks: int = 0                   # vertices left unrefined because of dmin
    n_unresolved: int = 0              # intervals the criteria would split, tau gap <= tau_min
    join_gap: float = 0.0              # max |level n at tau = 1 - level n + 1 at tau = 0|
    info: dict = field(default_factory=dict)


def _criteria(P, dmax, amax, chord_tol, dmin, crease=None):
    """Indices ``i`` of the intervals ``(i, i + 1)`` to split, and the kink count."""
    seg = np.diff(P, axis=0)
    d = np.sqrt((seg * seg).sum(axis=1))
    split = d > dmax
    if crease is not None:
        split |= np.asarray(crease(P), bool) & (d > dmin)
    kinks = 0
    if len(d) >= 2:
        a, b = seg[:-1], seg[1:]
        da, db = d[:-1], d[1:]
        with np.errstate(invalid="ignore", divide="ignore"):
            c = (a * b).sum(axis=1) / (da * db)
        ang = np.arccos(np.clip(np.nan_to_num(c, nan=1.0), -1.0, 1.0))
        bad = (ang > amax) | (ang * np.maximum(da, db) > chord_tol)
        left = bad & (da > dmin)
        right = bad & (db > dmin)
        kinks = int((bad & ~left & ~right).sum())
        split[:-1] |= left
        split[1:] |= right
    return np.flatnonzero(split), kinks


def _length(P):
    return float(np.sqrt((np.diff(P, axis=0) ** 2).sum(axis=1)).sum()) if len(P) > 1 else 0.0


def grow_branch(g, seed, *, levels, arc_length=math.inf, dmax=0.01, amax=0.3, chord_tol=1e-4,
                dmin=1e-8, tau_min=1e-13, max_vertices=200_000, n_initial=9, max_passes=60,
                max_evaluations=math.inf, crease=None):
    """Grow one branch (see the module docstring).  Returns a :class:`Branch`.

    ``crease(P)``: optional, ``(len(P) - 1,)`` booleans, True for the intervals that cross a
    crease of the space the curve lies in (where a smooth curve gets a corner that the
    turning angles at the interval's ends need not show): those are split like a kink,
    until shorter than ``dmin``.

    ``g(points, n)``: the map applied ``n >= 1`` times to an ``(m, d)`` array;
    ``seed(tau)``: ``(m, d)`` points of the fundamental domain for ``tau`` in ``[0, 1]``;
    ``levels``: the most levels grown (level 0 is the seed itself); growth also stops
    (``stopped_by``) at ``arc_length``, ``max_vertices`` or ``max_evaluations`` (an inserted
    vertex at level ``n`` costs ``n`` evaluations: a branch that crawls past another saddle
    needs many levels).
    """
    for name, v in dict(dmax=dmax, amax=amax, chord_tol=chord_tol).items():
        if not (v > 0):
            raise ValueError(f"{name} must be > 0, got {v!r}")
    if not (0 <= dmin < dmax):
        raise ValueError(f"dmin must be in [0, dmax), got {dmin!r}")
    tau = np.linspace(0.0, 1.0, int(n_initial))
    P = np.asarray(seed(tau), float)
    evals = 0
    out_tau, out_P, out_lev = [], [], []
    total = 0
    kinks = 0
    unresolved = 0
    join = 0.0
    arc = 0.0
    stopped = "levels"
    n = 0
    while True:
        if n > 0:
            end = P[-1].copy()                 # level n - 1 at tau = 1 (dropped in the join)
            P = np.asarray(g(P, 1), float)
            evals += len(P)
            join = max(join, float(np.sqrt(((P[0] - end) ** 2).sum())))
        # refine level n
        k_level = 0
        u_level = 0
        for _ in range(max_passes):
            idx, k_level = _criteria(P, dmax, amax, chord_tol, dmin, crease)
            if idx.size:
                wide = np.diff(tau)[idx] > tau_min
                u_level = int(idx.size - wide.sum())
                idx = idx[wide]
            else:
                u_level = 0
            if idx.size == 0:
                break
            if total + len(P) + idx.size > max_vertices:
                idx = idx[:max(0, max_vertices - total - len(P))]
                stopped = "max_vertices"
                if idx.size == 0:
                    break
            if evals + n * idx.size > max_evaluations:
                stopped = "max_evaluations"
                break
            tm = 0.5 * (tau[idx] + tau[idx + 1])
            Q = np.asarray(seed(tm), float)
            if n > 0:
                Q = np.asarray(g(Q, n), float)
                evals += n * len(tm)
            tau = np.insert(tau, idx + 1, tm)
            P = np.insert(P, idx + 1, Q, axis=0)
        kinks += k_level
        unresolved += u_level
        keep = slice(0, len(P) - 1)
        out_tau.append(tau[keep].copy())
        out_P.append(P[keep].copy())
        out_lev.append(np.full(len(P) - 1, n))
        total += len(P) - 1
        arc += _length(P)
        if arc >= arc_length:
            stopped = "arc_length"
            break
        if stopped in ("max_vertices", "max_evaluations") or n >= levels:
            break
        n += 1
    # the last level keeps its tau = 1 end
    out_tau[-1] = np.append(out_tau[-1], tau[-1])
    out_P[-1] = np.vstack([out_P[-1], P[-1:]])
    out_lev[-1] = np.append(out_lev[-1], n)
    Pall = np.vstack(out_P)
    s = np.concatenate([[0.0], np.cumsum(np.sqrt((np.diff(Pall, axis=0) ** 2).sum(axis=1)))])
    lev = np.concatenate(out_lev)
    ta = np.concatenate(out_tau)
    if s[-1] > arc_length:
        m = int(np.searchsorted(s, arc_length, side="left")) + 1
        Pall, s, lev, ta = Pall[:m], s[:m], lev[:m], ta[:m]
    return Branch(points=Pall, level=lev, tau=ta, arc_length=s, evaluations=evals,
                  levels_reached=int(lev[-1]), stopped_by=stopped, n_kinks=kinks,
                  n_unresolved=unresolved, join_gap=join)


class GrowthStoppedWarning(UserWarning):
    """A branch stopped at a limit (periods, evaluations, vertices) before its arc length."""


#: ``stopped_by`` of :func:`grow_curve`'s branches: the limit's name as its caller spells it.
LIMITS = {"levels": "periods", "max_vertices": "max_vertices",
          "max_evaluations": "max_evaluations", "arc_length": "arc_length"}


def _image_inside(lev, tau, step, end):
    """Whether ``g1`` of the vertices ``(lev, tau)`` of a branch lies in the grown part.

    ``step = 1``: vertex ``(n, tau)`` maps onto vertex ``(n + 1, tau)`` of its own branch;
    ``step = 2`` (``lam < 0``): onto the other branch at ``(n, tau + 1/2)`` or, past
    ``tau = 1``, ``(n + 1, tau - 1/2)`` (to first order in ``alpha``).  ``end = (L, tau)``:
    the last vertex of the branch the images fall on.
    """
    if step == 1:
        il, it = lev + 1, tau
    else:
        t2 = tau + 0.5
        il, it = np.where(t2 > 1.0, lev + 1, lev), np.where(t2 > 1.0, t2 - 1.0, t2)
    return (il < end[0]) | ((il == end[0]) & (it <= end[1]))


def invariance_error(g1, X0, branches, step):
    """Max and median over the chords of the curve ``W`` (the reversed ``-`` branch, ``X0``,
    the ``+`` branch) whose images lie in the grown part: the distance from ``W`` of ``g1``
    of the chord's midpoint (the midpoint itself, a point of the polyline, not put on any
    surface).  Per branch: the chords from ``X0`` to its last vertex.  Sets
    ``info["inv_max"]``, ``info["inv_med"]`` and ``info["inv_chords"]`` (how many)."""
    W = np.vstack([branches[1].points[::-1], X0[None, :], branches[0].points])
    for i, b in enumerate(branches):
        target = branches[i] if step == 1 else branches[1 - i]
        end = (target.level[-1], target.tau[-1])
        P = np.vstack([X0[None, :], b.points])
        ok = _image_inside(b.level, b.tau, step, end)      # chord j ends at vertex j
        mids = 0.5 * (P[:-1] + P[1:])[ok]
        b.info["inv_chords"] = int(ok.sum())
        if len(mids):
            d = polyline_distance(g1(mids, 1), W)
            b.info["inv_max"], b.info["inv_med"] = float(d.max()), float(np.median(d))
        else:
            b.info["inv_max"] = b.info["inv_med"] = math.nan


def grow_curve(g1, X0, v, lam, *, periods, arc_length, alpha, dmax, amax, chord_tol, dmin,
               max_vertices, max_evaluations, project=None, crease=None, who="grow_curve"):
    """Both branches (``+``, ``-`` along ``v``) of the invariant curve of the fixed point ``X0``
    of the map ``g1`` tangent to its eigenvector ``v`` with eigenvalue ``lam`` (``|lam| > 1``).

    The one grower of 1D manifolds (:func:`tumblerstudy.dynamics.manifolds.manifold`) and of
    strong fibres (:func:`tumblerstudy.dynamics.fibers.fiber`).  ``g1(points, n)``: ``n``
    applications of the map (``Phi`` for an unstable curve, ``Phi^{-1}`` for a stable one);
    ``lam < 0`` (orientation reversing) grows each branch with ``g1^2``.  The fundamental
    domain is ``s(tau) = X0 +- alpha |lam_g|^tau v`` (``lam_g`` the multiplier of the map
    grown with), put through ``project`` (e.g. onto an invariant surface; ``None``: as is),
    and :func:`grow_branch` grows it for at most ``periods`` applications of ``g1``, with
    ``crease`` (intervals split down to ``dmin``, see :func:`grow_branch`).

    Each branch's ``stopped_by`` is one of :data:`LIMITS`' values; a branch stopped by
    ``periods``, ``max_evaluations`` or ``max_vertices`` before ``arc_length`` also raises a
    :class:`GrowthStoppedWarning` (``who`` names the caller).  The invariance error is
    :func:`invariance_error`'s.  Returns ``(branches, step)``, ``step`` the number of ``g1``
    applications per level.
    """
    step = 2 if lam < 0 else 1
    lam_g = abs(lam) ** step
    g = g1 if step == 1 else (lambda q, n: g1(q, 2 * n))
    proj = (lambda q: q) if project is None else project
    branches = []
    for sign in (1.0, -1.0):
        def seed(tau, sign=sign):
            return proj(X0[None, :] + (sign * alpha * lam_g ** np.asarray(tau, float))[:, None]
                        * v)
        b = grow_branch(g, seed, levels=int(periods) // step, arc_length=float(arc_length),
                        dmax=dmax, amax=amax, chord_tol=chord_tol, dmin=dmin,
                        max_vertices=int(max_vertices), max_evaluations=max_evaluations / step,
                        crease=crease)
        b.stopped_by = LIMITS[b.stopped_by]
        branches.append(b)
    for name, b in zip("+-", branches):
        if b.stopped_by != "arc_length":
            value = dict(periods=periods, max_vertices=max_vertices,
                         max_evaluations=max_evaluations)[b.stopped_by]
            warnings.warn(f"{who}: branch {name} stopped at arc length {b.arc_length[-1]:.4g} of "
                          f"{float(arc_length):g} by {b.stopped_by} = {value:g} (raise it)",
                          GrowthStoppedWarning, stacklevel=3)
    invariance_error(g1, X0, branches, step)
    return branches, step


def check_curve_args(who, kind, periods, alpha, arc_length=None):
    """One-line errors for the arguments :func:`grow_curve`'s callers share
    (``arc_length``, where given: a finite number > 0)."""
    if arc_length is not None:
        try:
            a = float(arc_length)
        except (TypeError, ValueError, OverflowError):
            a = float("nan")
        if isinstance(arc_length, bool) or not (math.isfinite(a) and a > 0):
            raise ValueError(f"{who}: arc_length must be a finite number > 0, got {arc_length!r}")
    if kind not in ("unstable", "stable"):
        raise ValueError(f"{who}: kind must be 'unstable' or 'stable', got {kind!r}")
    if int(periods) != periods or periods < 1:
        raise ValueError(f"{who}: periods must be an integer >= 1, got {periods!r}")
    if not (0 < alpha < 0.1):
        raise ValueError(f"{who}: alpha must be in (0, 0.1), got {alpha!r}")


_JIT = dict(cache=True, nogil=True, error_model="numpy")
_BLOCK = 32


@numba.njit(**_JIT)
def _block_boxes(P, out):
    nseg = P.shape[0] - 1
    for b in range(out.shape[0]):
        lo = b * _BLOCK
        hi = min(lo + _BLOCK, nseg) + 1
        for c in range(3):
            mn = P[lo, c]
            mx = P[lo, c]
            for i in range(lo + 1, hi):
                v = P[i, c]
                if v < mn:
                    mn = v
                if v > mx:
                    mx = v
            out[b, c] = mn
            out[b, 3 + c] = mx


@numba.njit(**_JIT)
def _nearest_kernel(Q, P, boxes, dist, seg, foot):
    nseg = P.shape[0] - 1
    nb = boxes.shape[0]
    for q in range(Q.shape[0]):
        qx, qy, qz = Q[q, 0], Q[q, 1], Q[q, 2]
        best = np.inf
        bi = 0
        fx = fy = fz = 0.0
        # start with the block of the previous query's answer (queries are often ordered)
        for sweep in range(nb):
            b = (seg[q - 1] // _BLOCK + sweep) % nb if q > 0 else sweep
            g = 0.0
            for c in range(3):
                v = Q[q, c]
                if v < boxes[b, c]:
                    g += (boxes[b, c] - v) ** 2
                elif v > boxes[b, 3 + c]:
                    g += (v - boxes[b, 3 + c]) ** 2
            if g >= best * best:
                continue
            for i in range(b * _BLOCK, min(b * _BLOCK + _BLOCK, nseg)):
                ax, ay, az = P[i, 0], P[i, 1], P[i, 2]
                ex, ey, ez = P[i + 1, 0] - ax, P[i + 1, 1] - ay, P[i + 1, 2] - az
                L2 = ex * ex + ey * ey + ez * ez
                t = 0.0
                if L2 > 0.0:
                    t = ((qx - ax) * ex + (qy - ay) * ey + (qz - az) * ez) / L2
                    t = min(1.0, max(0.0, t))
                px, py, pz = ax + t * ex, ay + t * ey, az + t * ez
                d2 = (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2
                if d2 < best * best:
                    best = np.sqrt(d2)
                    bi = i
                    fx, fy, fz = px, py, pz
        dist[q] = best
        seg[q] = bi
        foot[q, 0], foot[q, 1], foot[q, 2] = fx, fy, fz


def nearest_on_polyline(Q, P):
    """Per row of ``Q``: ``(distance, segment index, foot point)`` on the polyline ``P``.

    Exact (every segment is considered; blocks of consecutive segments whose bounding box is
    farther than the best distance so far are skipped).
    """
    Q = np.ascontiguousarray(np.atleast_2d(np.asarray(Q, float)))
    P = np.ascontiguousarray(np.asarray(P, float))
    nq = len(Q)
    dist = np.full(nq, np.inf)
    seg = np.zeros(nq, np.int64)
    foot = np.zeros((nq, 3))
    if len(P) == 1:
        return np.linalg.norm(Q - P[0], axis=1), seg, np.repeat(P, nq, axis=0)
    if nq == 0 or len(P) == 0:
        return dist, seg, foot
    nb = (len(P) - 2) // _BLOCK + 1
    boxes = np.empty((nb, 6))
    _block_boxes(P, boxes)
    _nearest_kernel(Q, P, boxes, dist, seg, foot)
    return dist, seg, foot


def polyline_distance(Q, P):
    """Distance of each row of ``Q`` from the polyline through the rows of ``P`` (exact)."""
    return nearest_on_polyline(Q, P)[0]
