"""Transport between the two bulk KAM islands, path by path (paper §5.1, symmetric case).

The paper (§5.1): "if there is a chaotic transport channel between the KAM islands, then it is
created by a lobe dynamics transport mechanism mediated by the hyperbolic points in the flowing
layer", and (§5.2) orbits change hemisphere only through the flowing layer.  A measurable
version, :func:`island_paths`:

* the islands: the components of the Lyapunov grid (:func:`.island_grid.sheet_regions`) that
  hold the two bulk elliptic points, ``A`` (``x > 0 > z``) and ``B`` (``x < 0 < z``), on opposite
  sides of the plane ``x = z``;
* their neighbourhoods: the sea cells of the bowl within ``near`` of an island;
* tracers: the cells of ``A``'s neighbourhood, weighted by the invariant measure, followed for
  ``periods`` periods; a tracer *arrives* when it first sits in ``B``'s neighbourhood.

Per tracer, up to its arrival: whether it ever sat on the cap (the flowing layer, at a period
boundary), how many periods took it straight from one side of the hemisphere boundary to the
other on the bowl (bowl -> bowl, the side changed; the boundary is the bulk heteroclinic curve
of :func:`.transport.barrier_curve` where it exists, else the plane ``x = z``), and for every
period that changed its side, the distance of its start from the layer manifolds (``W^u`` and
``W^s`` of both layer hyperbolic points, ``arc_length`` per branch: the layer tangle).
Returned: the measure that arrives, the share of it that never touched the cap ("layer
blocked": the flux that would remain if the cap were closed), the share with a direct crossing,
the share whose last side change involved the cap (started or ended there), and the share of
the side changes that start within ``tangle`` of the layer manifolds against
the share of the surface's measure that lies there (the tangle's own weight).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from . import surface as sf


@dataclass
class IslandPaths:
    """Result of :func:`island_paths` (measures are fractions of the seeds' measure)."""

    seeds: int
    arrived: float              # measure that reaches B's neighbourhood within the periods
    arrived_without_cap: float  # ... without ever sitting on the cap before ("layer blocked")
    arrived_direct: float       # ... with at least one direct bowl -> bowl side change
    last_via_cap: float         # ... whose last side change (onto B's side) involved the cap
    median_arrival: float       # periods, over the arrived measure
    switches: int               # side changes of the arriving tracers before arrival
    switch_from_cap: float      # share of those side changes that start on the cap
    switch_near_tangle: float   # share that start within `tangle` of the layer manifolds
    measure_near_tangle: float  # share of the surface's measure within `tangle` of them
    barrier: str                # "heteroclinic curve" or "plane x = z"


def _layer_manifolds(eps, theta_z, theta_x, rbar, arc_length):
    from ..protocol import Protocol
    from .fp_search import hyperbolic_points
    from .grow import GrowthStoppedWarning
    from .manifolds import manifold

    pts = hyperbolic_points(eps, theta_z, theta_x, rbar)
    prot = Protocol(eps, eps, theta_z, theta_x)
    curves = []
    for key, X in pts.items():
        if key[0] != 1:
            continue
        for kind in ("stable", "unstable"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", GrowthStoppedWarning)
                ds = manifold(X, prot, kind, arc_length=arc_length, alpha=1e-6)
            for br in ("+", "-"):
                n = int(ds.n_vertices.sel(branch=br))
                curves.append(ds.position.sel(branch=br).values[:n])
    return curves


def _near(P, curves):
    from .grow import polyline_distance

    d = np.full(P.shape[0], np.inf)
    for C in curves:
        d = np.minimum(d, polyline_distance(P, C))
    return d


def island_paths(eps, theta_z, theta_x, rbar, periods=300, spacing=0.01, near=0.03,
                 tangle=0.01, arc_length=3.0, grid_periods=1000):
    """See the module docstring.  Returns :class:`IslandPaths`."""
    from ..model.api import iterate
    from ..protocol import Protocol

    from .grid_ops import dilate
    from .island_grid import sheet_grid, sheet_regions
    from .islands import shell_points
    from .surface_islands import surface_area
    from .transport import _barrier_side, barrier_curve

    if not (1e-3 <= spacing <= 0.1) or not (0 < near < 0.5) or int(periods) < 1:
        raise ValueError(f"island_paths: need spacing in [0.001, 0.1], near in (0, 0.5), "
                         f"periods >= 1; got {spacing!r}, {near!r}, {periods!r}")
    eb, _ = shell_points(eps, theta_z, theta_x, rbar)
    eb = np.asarray(eb, float).reshape(-1, 3)
    A = [E for E in eb if E[0] > 0 > E[2]]
    B = [E for E in eb if E[0] < 0 < E[2]]
    if not A or not B:
        raise ValueError(f"island_paths: rbar = {rbar:g} has no bulk elliptic pair on both sides "
                         f"of x = z")
    reg = sheet_regions(eps, theta_z, theta_x, rbar, 0, eb, spacing, grid_periods,
                        surface_total=surface_area(rbar, eps)[0])
    m = reg.labels.shape[0] // 2

    def comp(E):
        return int(reg.labels[int(math.floor(E[0] / spacing)) + m,
                              int(math.floor(E[2] / spacing)) + m])
    ia, ib = comp(A[0]), comp(B[0])
    if ia == 0 or ib == 0 or ia == ib:
        raise ValueError(f"island_paths: the islands of rbar = {rbar:g} are not two separate "
                         f"regular components (ids {ia}, {ib})")
    k = max(1, int(round(near / spacing)))
    disk = np.hypot(*np.mgrid[-k:k + 1, -k:k + 1]) <= k
    sea = reg.labels == 0
    nA = dilate(reg.labels == ia, disk) & sea
    nB = dilate(reg.labels == ib, disk) & sea
    pts, area, ij, _shape = sheet_grid(rbar, eps, 0, spacing)
    grad = np.linalg.norm(np.array([sf._label_grad(*p, eps) for p in pts]), axis=1)
    wsurf = area / grad
    seed = nA[ij[:, 0], ij[:, 1]]
    X, w = pts[seed].copy(), wsurf[seed] / wsurf[seed].sum()
    try:
        ub, vb = barrier_curve(eps, theta_z, theta_x, rbar)
        kind = "heteroclinic curve"
    except ValueError:
        kind = "plane x = z"
        ub, vb = np.array([-2.0, -1.0]), np.zeros(2)        # never inside: the plane beyond

    def side(P):
        return np.array([_barrier_side(p[0], p[2], ub, vb) for p in P])

    def cap(P):
        return sf.region(P, eps) == sf.LAYER

    def inB(P):
        i = np.floor(P[:, 0] / spacing).astype(int) + m
        j = np.floor(P[:, 2] / spacing).astype(int) + m
        ok = (i >= 0) & (j >= 0) & (i < nB.shape[0]) & (j < nB.shape[1])
        out = np.zeros(P.shape[0], bool)
        out[ok] = nB[i[ok], j[ok]] & ~cap(P[ok])
        return out

    P = Protocol(eps, eps, theta_z, theta_x)
    n = X.shape[0]
    arrival = np.full(n, -1)
    touched = np.zeros(n, bool)
    direct = np.zeros(n, bool)
    last_cap = np.zeros(n, bool)
    starts = []                                   # (tracer, start point) of side changes
    s0, c0 = side(X), cap(X)
    for it in range(1, int(periods) + 1):
        Y = iterate(X, P, 1)
        s1, c1 = side(Y), cap(Y)
        live = arrival < 0
        ch = live & (s1 != s0)
        direct |= ch & ~c0 & ~c1
        last_cap[ch] = (c0 | c1)[ch]
        for t in np.flatnonzero(ch):
            starts.append((t, X[t], bool(c0[t])))
        touched |= live & c1
        hit = live & inB(Y)
        arrival[hit] = it
        X, s0, c0 = Y, s1, c1
    arr = arrival > 0
    curves = _layer_manifolds(eps, theta_z, theta_x, rbar, arc_length)
    sw = [(t, q, c) for t, q, c in starts if arrival[t] > 0]
    if sw:
        Q = np.array([q for _t, q, _c in sw])
        near_sw = float(np.mean(_near(Q, curves) < tangle))
        from_cap = float(np.mean([c for _t, _q, c in sw]))
    else:
        near_sw = from_cap = math.nan
    allp = np.concatenate([sheet_grid(rbar, eps, s, spacing)[0] for s in (0, 1)])
    wall = np.concatenate([sheet_grid(rbar, eps, s, spacing)[1] for s in (0, 1)])
    wall = wall / np.linalg.norm(np.array([sf._label_grad(*p, eps) for p in allp]), axis=1)
    meas_near = float(wall[_near(allp, curves) < tangle].sum() / wall.sum())
    order = np.argsort(arrival[arr])
    cum = np.cumsum(w[arr][order])
    med = float(arrival[arr][order][np.searchsorted(cum, 0.5 * cum[-1])]) if arr.any() else math.nan
    return IslandPaths(int(n), float(w[arr].sum()), float(w[arr & ~touched].sum()),
                       float(w[arr & direct].sum()), float(w[arr & last_cap].sum()), med,
                       len(sw), from_cap, near_sw, meas_near,
                       kind)
