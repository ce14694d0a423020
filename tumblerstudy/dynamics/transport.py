"""Transport between regions of an invariant surface, measured by tracers (symmetric case).

Tracers sit at the cells of the grid of :mod:`.island_grid` on both sheets of the surface
``rbar`` (bowl and cap); each carries its cell's area over ``|grad D|`` as weight: the measure
that ``Phi`` preserves on the surface (the volume between neighbouring surfaces; the
``mixing`` output's ``dz ds``), so areas and fluxes below are fractions of it.  Every period
each tracer is labelled with its region of a **partition**:

* ``"x=z"``, ``"x=-z"``, ``"x=0"``, ``"z=0"``: the two sides of the plane (region 0: ``x - z``,
  ``x + z``, ``x``, ``z`` > 0; region 1 the rest).  ``x = z`` is the symmetry plane of the
  hyperbolic points, and the bulk heteroclinic connection at ``theta_z = theta_x`` runs across the
  bowl close to it: its two sides (paper §5.2, "hemispheres").  ``x = 0`` and ``z = 0`` are the
  species splits of the ``mixing`` output.
* ``"islands"``: 0 the sea, 1 the regular regions of the Lyapunov grid (:mod:`.island_grid`)
  around the elliptic points, bulk and cap.

With ``layer = True`` every tracer in the flowing layer (on the cap) is region 2 whatever its
side, so that "switches side only through the layer" can be read off the exchange matrix: the
direct bowl-to-bowl exchange ``0 <-> 1`` against ``0 -> 2 -> 1``.

Per period the kernel adds each tracer's weight to ``T[from, to]`` (the exchange matrix: its
off-diagonal over the total is the flux per period as a fraction of the surface), and when a
tracer leaves a region it adds its weight to the residence-time histogram of that region at
the length of the stay (``residence[region, min(n, bins - 1)]``; stays still running at the
end: ``censored``).  The tracers run on the driver of the kernel contract
(:mod:`tumblerstudy.model.driver`, any method's stepper) with the accumulator :class:`Flux`
(plane and island labels) or :class:`FluxBarrier` (the barrier curve): one update, the
labelling picked by the accumulator's class at compile time (:func:`region_of`).
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numba
import numpy as np
from numba.extending import overload

from ..model.driver import accumulator, drive
from . import surface as sf
from .transport_lookup import (_inside, barrier_lookup, barrier_side_packed,  # noqa: F401
                               inside_packed, lookup_packed, no_lookup, pack, polygon_lookup)
from .transport_regions import layer_polygon, lobe_measure, polygon_bands  # noqa: F401

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_INLINE = dict(_JIT, inline="always")
PLANES = {"x=z": (1.0, -1.0), "x=-z": (1.0, 1.0), "x=0": (1.0, 0.0), "z=0": (0.0, 1.0)}
PARTITIONS = tuple(PLANES) + ("islands", "barrier", "tangle")
SQ2 = math.sqrt(2.0)
RESAMPLE = 2048


@numba.njit(**_INLINE)
def _barrier_side(x, z, ub, vb):
    """0 / 1: the side of the barrier curve ``v = vb(u)`` (``u = (x + z)/sqrt 2``,
    ``v = (x - z)/sqrt 2``) between the hyperbolic points, of the plane ``x = z`` beyond."""
    u = (x + z) / 1.4142135623730951
    v = (x - z) / 1.4142135623730951
    ref = 0.0
    n = ub.size
    if ub[0] <= u <= ub[n - 1]:
        # ub is uniform (barrier_curve resamples the polyline)
        s = (u - ub[0]) / (ub[1] - ub[0])
        k = min(int(s), n - 2)
        t = s - k
        ref = vb[k] + t * (vb[k + 1] - vb[k])
    return 0 if v > ref else 1


@numba.njit(**_JIT)
def _label(x, y, z, eps, a, b, use_grid, grid0, grid1, h, m, layer):
    w = 1.0 - x * x - z * z
    if w < 0.0:
        w = 0.0
    in_layer = y > -eps * math.sqrt(w)
    if use_grid:
        i = int(math.floor(x / h)) + m
        j = int(math.floor(z / h)) + m
        n = grid0.shape[0]
        if i < 0 or j < 0 or i >= n or j >= n:
            lab = 0
        elif in_layer:
            lab = 1 if grid1[i, j] > 0 else 0
        else:
            lab = 1 if grid0[i, j] > 0 else 0
    else:
        lab = 0 if a * x + b * z > 0.0 else 1
    if layer and in_layer:
        lab = 2
    return lab


@numba.njit(**_INLINE)
def _label_barrier(x, y, z, eps, layer, L, o, n, c0, ih):
    """The ``barrier`` labelling from the packed array ``L`` (offsets ``o``: the lookup grid,
    ``ub``, ``vb``; :func:`.transport_lookup.pack`): 2 on the cap with ``layer``, else the
    cell's side, the exact side of the curve where the cell does not decide."""
    w = 1.0 - x * x - z * z
    if w < 0.0:
        w = 0.0
    if layer and y > -eps * math.sqrt(w):
        return 2
    k = lookup_packed(x, z, L, o[0], n, c0, ih)
    if k >= 0:
        return k
    return barrier_side_packed(x, z, L, o[1], o[2] - o[1])


@numba.njit(**_INLINE)
def _label_tangle(x, y, z, eps, layer, L, o, n, c0, ih, v0, dv):
    """Bowl: the side of the barrier curve (0: x > z); cap: the side of the layer
    pseudo-separatrix polygon (inside: the x < z side), regions 2 / 3 with ``layer``; from the
    packed array ``L`` (offsets ``o``: grids bowl, cap, ``ub, vb, pu, pv, pb, pe``), the exact
    tests where a cell does not decide."""
    w = 1.0 - x * x - z * z
    if w < 0.0:
        w = 0.0
    if y > -eps * math.sqrt(w):
        k = lookup_packed(x, z, L, o[1], n, c0, ih)
        if k < 0:
            k = 1 if inside_packed((x + z) / 1.4142135623730951, (x - z) / 1.4142135623730951,
                                   L, o[4], o[5], o[6], o[7], o[5] - o[4], o[7] - o[6] - 1,
                                   v0, dv) else 0
        return k + 2 if layer else k
    k = lookup_packed(x, z, L, o[0], n, c0, ih)
    if k >= 0:
        return k
    return barrier_side_packed(x, z, L, o[2], o[3] - o[2])


# --- the accumulator of the driver (docs/contract.md) ------------------------------------
#: per tracer ``t``: ``wts[t]`` its weight, ``lab[t]`` its present region, ``lab0[t]`` its start
#: region, ``run[t]`` the length of its present stay, ``first_exit[t]`` the period it first left
#: its start region (-1: never), ``status[t]`` its failure code; sums: ``T[from, to]``, the
#: residence histogram, the censored stays, ``same[n - 1]`` (weight in the start region after
#: period ``n``).  The labelling's constants: ``eps``, the plane ``a x + b z > 0`` or the grids
#: ``grid0/grid1`` (cell ``h``, offset ``m``; ``use_grid``), ``layer``; barrier and tangle: the
#: lookup grids (``Ln`` cells a side, origin ``lc0``, ``lih`` cells per unit), the barrier curve
#: ``ub, vb`` and the polygon ``pu, pv, pb, pe`` (bands ``pv0``, ``pdv``) packed into ``L`` at the
#: offsets ``Lo`` (:func:`.transport_lookup.pack`): one array, one reference count per lane.
_FIELDS = ("wts", "lab", "lab0", "run", "first_exit", "status", "T", "residence", "censored",
           "same", "eps", "a", "b", "use_grid", "grid0", "grid1", "h", "m", "layer", "pv0", "pdv",
           "lc0", "lih", "L", "Lo", "Ln")
#: regions by a plane or the island grids (:func:`_label`)
Flux = namedtuple("Flux", _FIELDS)
#: regions by the barrier curve (:func:`_label_barrier`); the same update, another labelling
FluxBarrier = namedtuple("FluxBarrier", _FIELDS)
#: bowl by the barrier curve, cap by the layer pseudo-separatrix polygon (:func:`_label_tangle`)
FluxTangle = namedtuple("FluxTangle", _FIELDS)


def region_of(a, x, y, z):
    """The region of ``(x, y, z)`` under the labelling of the accumulator ``a``'s class (njit)."""
    raise NotImplementedError("region_of is for numba-compiled code")


# The barrier and tangle labellings receive one array, ``a.L`` (grids and curves packed): every
# array passed to an inlined labelling costs an atomic reference-count increment and decrement
# per lane, not pruned across its branches (1.8 x ts.iterate for the barrier and 2.9 x for the
# tangle with the grids but the arrays passed apart; reading them from ``a`` only on the exact
# branch, or passing ``a`` itself, was slower still: 5.6 x).
@overload(region_of, inline="always", jit_options=dict(nogil=True, error_model="numpy"))
def _ov_region_of(a, x, y, z):
    cls = getattr(a, "instance_class", None)
    if cls is Flux:
        return lambda a, x, y, z: _label(x, y, z, a.eps, a.a, a.b, a.use_grid, a.grid0,
                                         a.grid1, a.h, a.m, a.layer)
    if cls is FluxBarrier:
        return lambda a, x, y, z: _label_barrier(x, y, z, a.eps, a.layer, a.L, a.Lo, a.Ln,
                                                 a.lc0, a.lih)
    if cls is FluxTangle:
        return lambda a, x, y, z: _label_tangle(x, y, z, a.eps, a.layer, a.L, a.Lo, a.Ln,
                                                a.lc0, a.lih, a.pv0, a.pdv)
    return None


@numba.njit(**_JIT)
def _flux_init(a, blk, start, m):
    for j in range(m):
        t = start + j
        k = region_of(a, np.float64(blk.x[j]), np.float64(blk.y[j]), np.float64(blk.z[j]))
        a.lab[t] = k
        a.lab0[t] = k
        a.run[t] = 0
        a.first_exit[t] = -1


@numba.njit(**_INLINE)
def _flux_update(a, blk, start, m, n):
    nb = a.residence.shape[1]
    T = a.T
    for j in range(m):
        t = start + j
        new = region_of(a, np.float64(blk.x[j]), np.float64(blk.y[j]), np.float64(blk.z[j]))
        w = a.wts[t]
        old = a.lab[t]
        T[old, new] += w
        if new == a.lab0[t]:
            a.same[n - 1] += w
        a.run[t] += 1
        if new != old:
            a.residence[old, min(a.run[t], nb - 1)] += w
            a.run[t] = 0
            if a.first_exit[t] < 0:
                a.first_exit[t] = n
            a.lab[t] = new


@numba.njit(**_JIT)
def _flux_finish(a, blk, start, m, n):
    for j in range(m):
        a.censored[a.lab[start + j]] += a.wts[start + j]
        a.status[start + j] = blk.status[j]


accumulator(Flux, _flux_init, _flux_update, _flux_finish, radius=False)
accumulator(FluxBarrier, _flux_init, _flux_update, _flux_finish, radius=False)
accumulator(FluxTangle, _flux_init, _flux_update, _flux_finish, radius=False)


@numba.njit(**_JIT)
def flux_run(kernel, R, rows, seeds, n_periods, acc):
    """``n_periods`` periods of the tracers ``seeds`` under ``kernel`` (the driver), labelled
    and summed into ``acc`` (:class:`Flux` or :class:`FluxBarrier`) after each."""
    drive(kernel, R, rows, seeds, n_periods, acc)


@dataclass
class Transport:
    """Result of :func:`transport`.  ``area[k]``: fraction of the surface in region ``k`` at the
    start; ``exchange[i, j]``: probability per period that a tracer in ``i`` is in ``j`` one
    period later (rows sum to 1); ``flux[i, j]``: surface fraction going ``i -> j`` per period;
    ``residence[k, n]``: weight of the stays of length ``n`` in ``k`` (normalised per region);
    ``mean_residence[k]``: mean stay (periods) of the completed stays; ``escaped[k]``: fraction
    of ``k``'s tracers that ever left it; ``same[n]``: fraction of the tracers in their start
    region after ``n + 1`` periods (a partition that mixes tends to ``sum_k area_k^2``);
    ``names``: region names; ``failed``: tracers whose integration failed (an ODE method's
    step limit; such a tracer stays where it failed)."""

    partition: str
    names: tuple
    area: np.ndarray
    exchange: np.ndarray
    flux: np.ndarray
    residence: np.ndarray
    mean_residence: np.ndarray
    escaped: np.ndarray
    same: np.ndarray
    periods: int
    tracers: int
    failed: int = 0


def barrier_curve(eps, theta_z, theta_x, rbar, arc_length=1.6, capture=0.02):
    """The bulk heteroclinic barrier as ``v = vb(u)`` (``u = (x + z)/sqrt 2``, ``v = (x - z)/
    sqrt 2``, sorted by ``u``): the branch of ``W^s`` of a bulk hyperbolic point that reaches
    the other one within ``capture`` (grown as in the ``barriers`` figure) and stays in the
    bulk.  Raises ``ValueError`` where there is none (e.g. ``theta_z != theta_x``)."""
    import warnings

    from ..protocol import Protocol
    from .fp_search import hyperbolic_points
    from .grow import GrowthStoppedWarning
    from .manifolds import manifold

    pts = hyperbolic_points(eps, theta_z, theta_x, rbar)
    bulk = [pts[(0, r)] for r in (0, 1) if (0, r) in pts]
    prot = Protocol(eps, eps, theta_z, theta_x)
    best = None
    for ip, X in enumerate(bulk):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GrowthStoppedWarning)
            ds = manifold(X, prot, "stable", periods=400, arc_length=arc_length, alpha=1e-3,
                          max_evaluations=1_000_000)
        for br in ("+", "-"):
            n = int(ds.n_vertices.sel(branch=br))
            P = ds.sel(branch=br).position.values[:n]
            far = np.linalg.norm(P - P[0], axis=1) > 0.05
            for other in range(len(bulk)):
                if other == ip:
                    continue
                hit = np.flatnonzero(far & (np.linalg.norm(P - bulk[other], axis=1) < capture))
                if hit.size == 0:
                    continue
                piece = np.vstack([P[: hit[0] + 1], bulk[other][None]])
                if np.any(sf.region(piece, eps) == sf.LAYER):
                    continue
                u = (piece[:, 0] + piece[:, 2]) / SQ2
                v = (piece[:, 0] - piece[:, 2]) / SQ2
                # the straightest of the candidates (the heteroclinic one hugs x = z)
                score = float(np.abs(v).max())
                if best is None or score < best[0]:
                    o = np.argsort(u)
                    # on a uniform grid in u (the kernel's lookup is arithmetic)
                    uu = np.linspace(u[o][0], u[o][-1], RESAMPLE)
                    best = (score, uu, np.interp(uu, u[o], v[o]))
    if best is None:
        raise ValueError(f"barrier: no bulk heteroclinic branch between the hyperbolic points of "
                         f"rbar = {rbar:g} (theta_z = {theta_z:g}, theta_x = {theta_x:g})")
    return best[1], best[2]


def _names(partition, layer):
    if partition == "islands":
        base = ("sea", "islands")
    elif partition == "barrier":
        base = ("x > z side", "x < z side")
    elif partition == "tangle":
        return (("bowl x > z side", "bowl x < z side", "cap x > z side", "cap x < z side")
                if layer else ("x > z side", "x < z side"))
    else:
        p = partition.split("=")
        base = (f"{p[0]} > {p[1]}", f"{p[0]} < {p[1]}")
    return base + (("layer",) if layer else ())


def transport(eps, theta_z, theta_x, rbar, partition="x=z", periods=200, spacing=0.02,
              layer=False, bins=64, grid=None, grid_periods=1000, method="exact",
              lookup_grid=True):
    """Measure the transport between the regions of ``partition`` on the surface ``rbar``.

    ``spacing``: the tracer grid (:func:`.island_grid.sheet_grid`, both sheets); ``bins``: the
    residence histogram length (the last bin collects longer stays); ``grid``: for
    ``"islands"``, a pair of :class:`.island_grid.SheetRegions` (bowl, cap) or None to compute
    them (``grid_periods``); ``method``: a method name or
    :class:`~tumblerstudy.model.integrators.Method` (any registered method: the tracers run on
    the driver with its stepper; the barrier curve and the island grids are the exact map's).
    ``lookup_grid``: label the ``barrier`` / ``tangle`` lanes through the exact lookup grids of
    :mod:`.transport_lookup` (False: the exact tests for every lane; the same labels, slower).
    Returns :class:`Transport`.
    """
    from ..model.integrators import Method, get_method
    from ..model.stepper import for_record
    from ..protocol import param_record
    from .island_grid import sheet_grid, sheet_regions
    from .surface_islands import cap_points, surface_area
    from .islands import shell_points

    if partition not in PARTITIONS:
        raise ValueError(f"partition must be one of {PARTITIONS}, got {partition!r}")
    if not (1e-3 <= spacing <= 0.1):
        raise ValueError(f"spacing must lie in [0.001, 0.1], got {spacing!r}")
    if int(periods) < 1 or int(bins) < 2:
        raise ValueError(f"need periods >= 1 and bins >= 2, got {periods!r}, {bins!r}")
    meth = get_method(method) if isinstance(method, str) else method
    if not isinstance(meth, Method):
        raise ValueError(f"method must be a method name or a Method, got {method!r}")
    pts, wts = [], []
    for sheet in (0, 1):
        p, w, _ij, _shape = sheet_grid(rbar, eps, sheet, spacing)
        pts.append(p)
        wts.append(w)
    pts = np.ascontiguousarray(np.concatenate(pts))
    wts = np.concatenate(wts)
    # the invariant measure of Phi on the surface is dA / |grad D| (volume between two
    # neighbouring surfaces), not the area: weight each cell by it
    g = np.array([math.sqrt(sum(c * c for c in sf._label_grad(p[0], p[1], p[2], eps)))
                  for p in pts])
    wts = wts / g
    wts = np.ascontiguousarray(wts / wts.sum())
    nreg = (4 if partition == "tangle" else 3) if layer else 2
    a, b = PLANES.get(partition, (0.0, 0.0))
    use_grid = partition == "islands"
    g0 = g1 = np.zeros((1, 1), np.int64)
    h, m = 1.0, 0
    if use_grid:
        if grid is None:
            tot = surface_area(rbar, eps)[0]
            eb, _ = shell_points(eps, theta_z, theta_x, rbar)
            ec, _ = cap_points(eps, theta_z, theta_x, rbar)
            grid = [sheet_regions(eps, theta_z, theta_x, rbar, s, E, spacing, grid_periods,
                                  surface_total=tot) for s, E in ((0, eb), (1, ec))]
        g0 = np.ascontiguousarray(grid[0].labels.astype(np.int64))
        g1 = np.ascontiguousarray(grid[1].labels.astype(np.int64))
        h, m = float(spacing), g0.shape[0] // 2
    ub = vb = np.zeros(1)
    pu = pv = np.zeros(1)
    pb, pe, pv0, pdv = np.zeros(2, np.int64), np.zeros(1, np.int64), 0.0, 1.0
    lb, lc0, lih = no_lookup()                            # every lane tested exactly
    lc = lb
    if partition in ("barrier", "tangle"):
        ub, vb = barrier_curve(eps, theta_z, theta_x, rbar)
        if lookup_grid:
            lb, lc0, lih = barrier_lookup(ub, vb)
    if partition == "tangle":
        pu, pv = layer_polygon(eps, theta_z, theta_x, rbar)
        pb, pe, pv0, pdv = polygon_bands(pu, pv)
        if lookup_grid:
            lc, lc0, lih = polygon_lookup(pu, pv, pb, pe, pv0, pdv)
    # the tangle's and the barrier's arrays packed into one (one reference count per lane)
    if partition == "tangle":
        L, Lo = pack(lb, lc, ub, vb, pu, pv, pb, pe)
    else:
        L, Lo = pack(lb, ub, vb)
    n = pts.shape[0]
    i64 = lambda: np.empty(n, np.int64)  # noqa: E731
    acc = {"barrier": FluxBarrier, "tangle": FluxTangle}.get(partition, Flux)(
        wts, i64(), i64(), i64(), i64(), np.zeros(n, np.int8), np.zeros((nreg, nreg)),
        np.zeros((nreg, int(bins))), np.zeros(nreg), np.zeros(int(periods)), float(eps),
        float(a), float(b), bool(use_grid), g0, g1, float(h), int(m), bool(layer), float(pv0),
        float(pdv), float(lc0), float(lih), L, Lo, int(lb.shape[0]))
    R = param_record(float(eps), float(eps), float(theta_z), float(theta_x))
    meth.check_record(R)                                  # e.g. rk4's dt against eps
    flux_run(for_record(meth.kernel, R), R, np.zeros(n, np.int64), pts, int(periods), acc)
    T, res, fe, same, lab0 = acc.T, acc.residence, acc.first_exit, acc.same, acc.lab0
    area = np.array([wts[lab0 == k].sum() for k in range(nreg)])
    rows = T.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ex = T / rows[:, None]
        done = res.sum(axis=1)
        mean_res = (res * np.arange(int(bins))[None, :]).sum(axis=1) / done
        resn = res / done[:, None]
        esc = np.array([wts[(lab0 == k) & (fe > 0)].sum() for k in range(nreg)]) / area
    return Transport(partition, _names(partition, layer), area, ex, T / int(periods), resn,
                     mean_res, esc, same, int(periods), int(pts.shape[0]),
                     int(np.count_nonzero(acc.status)))
