"""Intensity of segregation of two species, streamed on the blocked lanes of the exact map.

Two species are split by a plane through the vertical (``y``) axis -- ``x = 0`` or
``z = 0`` (``split``) -- and advected by the period map; after every period the
tracers are binned and the intensity of segregation (Danckwerts)

    ``I(n) = var_b(c_b) / (m (1 - m))``,  ``m = mean_b(c_b)``,

is computed, where ``c_b`` is the share of species 1 among the tracers in bin ``b``
and the mean and variance run over the occupied bins with equal weights (the bins
have equal area / equal volume).  Since ``0 <= c_b <= 1``, ``0 <= I <= 1``, and
``I = 1`` exactly whenever every bin holds one species only (in particular at
``n = 0``: the split plane is a union of bin faces).

Bins (exact equal-area / equal-volume partitions)
-------------------------------------------------
A direction ``d = X/|X|`` of the lower half space is labelled by its depth
``h = -d_y`` in ``[0, 1]`` and its azimuth ``phi = atan2(z, x)``.  By Archimedes'
hat-box theorem the area of a zone ``h0 < h < h1`` of the unit hemisphere is
``2 pi (h1 - h0)``, whatever ``h0`` is, so:

* a *band* ``[h_k, h_{k+1})`` cut into ``M_k`` equal azimuthal sectors has cells of
  area ``2 pi (h_{k+1} - h_k) / M_k`` -- equal for every cell when the band heights
  are proportional to ``M_k``;
* ``layout = "rings"``: ``K`` bands of equal height, the same ``M`` sectors each;
  ``layout = "balanced"``: band ``k`` (counted from the pole) has ``M_k = 4 k``
  sectors and height proportional to it (cells of similar shape everywhere, as in
  HEALPix); both exact.
* every ``M_k`` is a multiple of 4 and sector 0 starts at ``phi = 0``, so the planes
  ``x = 0`` (``phi = +-pi/2``) and ``z = 0`` (``phi = 0, pi``) are unions of sector
  edges.
* volume (``domain = "volume"``): ``J`` radial shells with equal volume
  (``r^3`` edges ``j / J``), each cut by the same angular partition: the cell
  ``[r_j, r_{j+1}) x (band, sector)`` has volume
  ``(r_{j+1}^3 - r_j^3) / 3 * area = 2 pi / (3 J B_ang)`` -- equal.
* surface (``domain = "surface"``, symmetric case ``eps_z = eps_x = eps``): the
  invariant surface of bulk radius ``R`` is the bowl ``|X| = R`` below the layer
  plus a lid through the flowing layer (paper §3).  On the sphere ``|X| = R`` the
  interface ``y = -eps sqrt(1 - x^2 - z^2)`` is the horizontal circle
  ``y = -eps sqrt(Dbar)``, ``Dbar = (1 - R^2)/(1 - eps^2)``, so the bowl is the
  spherical cap ``h > h_int = eps sqrt(Dbar) / R`` and the bands span
  ``[h_int, 1]`` (again exact equal area).  Concentration is measured on the bowl:
  a tracer that is in the lid (the flowing layer) at the end of a period is in
  transit and is not counted that period.  The lid is not star-shaped about the
  origin (it passes between the origin and the bowl), so it has no bins of its own.

Seeding
-------
* surface: tracers distributed by the measure the flow preserves on the invariant
  surface.  In streamline coordinates of the z rotation the surface is
  ``D = Dbar`` and the preserved measure is ``dz ds`` (``s`` the phase; the
  cross-sectional flow is area-preserving with stream function ``-D/2`` in the
  layer and ``(1 - z^2 - (1 - eps^2) D)/2`` in the bulk, both linear in ``D`` with
  ``z``-independent slopes), so ``z`` is drawn with density proportional to the
  streamline period ``T(z)`` (rejection) and ``s`` uniformly in ``[0, T(z))``;
  positions from :func:`tumblerstudy.model.exact.position`.  On the bowl this
  measure is the area: the bowl's expected occupation is the same in every bin at
  every period.
* volume: stratified uniform in volume -- the same number of tracers in every cell,
  placed uniformly inside it (``r^3``, ``h``, ``phi`` uniform over the cell).  The
  layer model does not conserve volume across the interface (the normal velocity
  jumps by a factor ``1 - eps^2``), so bin occupations drift by ``O(eps^2)``; the
  sampling floor below is computed from the actual occupations every period.

Sampling floor
--------------
For ``N`` tracers, ``N_1`` of species 1 (``c = N_1/N``), in bins with occupations
``n_b`` (``B`` occupied bins), a state with the species labels shuffled at random
(perfectly mixed up to sampling) has hypergeometric counts:
``Var c_b = c(1-c)(N - n_b)/(n_b (N - 1))`` and ``Cov(c_b, c_b') = -c(1-c)/(N - 1)``.
Hence ``E[var_b c_b] = c(1-c) (B - 1)/B^2 * N/(N - 1) * sum_b 1/n_b`` and the floor
of ``I`` is

    ``I_floor = (B - 1)/B^2 * N/(N - 1) * sum_b 1/n_b``,

which is ``(B - 1)/(N - 1)`` for equal occupations (~ 1 / tracers per bin).  It is
computed every period from the occupations and reported; it is **not** subtracted
from ``I`` (so ``I`` stays a plain, bounded statistic); the fitted ``bias`` is to be
compared with it (``bias - floor`` is the unmixed part).

Fit
---
``I(n) ~ A exp(-n / tau) + bias`` by least squares over the window
``fit_start <= n <= fit_end`` (variable projection: for fixed ``tau`` the model is
linear in ``A, bias``; ``log tau`` is searched on a grid then refined by golden
section).  Standard errors from the Jacobian at the optimum (they assume independent
residuals, which a chaotic curve only roughly has: read them as a lower bound).
``STATUS`` codes say when a fit means little.

Performance
-----------
:func:`segregation_periods` runs the tracers on the driver of the kernel contract
(:mod:`tumblerstudy.model.driver`, any method's stepper) with the accumulator :class:`Mix`:
a block of :data:`~tumblerstudy.model.stepper.BLOCK` tracers stays in L1 while the periods
run over it and is binned after each period into that period's row of counts.  The periods
run in windows (:data:`WINDOW_CELLS` counts), so memory is ``O(tracers + bins + window)``
per grid point.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numba
import numpy as np

from ..model.driver import accumulator, drive
from ..model.integrators import Method, get_method
from ..model.stepper import BLOCK
from ..protocol import param_record
from .mixing_seeds import (SPLITS, _surface_positions, seed_surface,  # noqa: F401
                           seed_volume, species_of, streamline_period_at)
from .mixing_fit import (FAILED, FAST, NO_DECAY, OK, SLOW, STATUS, _vp,  # noqa: F401  (re-exported)
                         fit_curve, fit_decay)
from ..model.fastmath import atan2_xpos, select

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_INLINE = dict(_JIT, inline="always")
HALF_PI = 0.5 * math.pi
PI = math.pi

LAYOUTS = ("rings", "balanced")
DOMAINS = ("surface", "volume")



# ----------------------------------------------------------------------------- layouts


@dataclass(frozen=True)
class BinLayout:
    """An exact equal-area (``J = 1``) or equal-volume partition; see the module docstring.

    ``h_edges``: band edges in depth ``h = -y/|X|`` (ascending, ``K + 1``);
    ``band_m``: sectors per band (multiples of 4); ``band_off``: first cell of each
    band (``K + 1``, last = angular cells); ``r3_edges``: radial edges in ``|X|^3``
    (``J + 1``; ``[0, inf]`` on the surface).
    """

    h_edges: np.ndarray
    band_m: np.ndarray
    band_off: np.ndarray
    r3_edges: np.ndarray
    kind: str

    @property
    def angular(self) -> int:
        return int(self.band_off[-1])

    @property
    def radial(self) -> int:
        return len(self.r3_edges) - 1

    @property
    def n_cells(self) -> int:
        return self.angular * self.radial

    def cell_measure(self) -> np.ndarray:
        """Area (``J = 1``, on the unit sphere) or volume of every cell, from the edges."""
        dh = np.diff(self.h_edges)
        ang = np.repeat(2 * PI * dh / self.band_m, self.band_m)
        if self.radial == 1 and not np.isfinite(self.r3_edges[-1]):
            return ang
        dr3 = np.diff(np.minimum(self.r3_edges, 1.0)) / 3.0
        return (dr3[:, None] * ang[None, :]).ravel()


def make_layout(bins: int, layout: str = "rings", h_min: float = 0.0, radial: int = 0) -> BinLayout:
    """Angular partition of the zone ``h_min <= h <= 1`` into about ``bins`` equal cells.

    ``radial = 0``: a surface layout (one radial bin); ``radial = J >= 1``: ``J``
    equal-volume shells of the unit half-ball, each with the angular partition.
    """
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    if not 4 <= bins <= 10**7:
        raise ValueError(f"bins must be in [4, 1e7], got {bins}")
    if not 0.0 <= h_min < 1.0:
        raise ValueError(f"h_min must be in [0, 1), got {h_min}")
    if layout == "rings":
        # cells of about square shape on average: M ~ 4.4 K on the full hemisphere
        K = max(1, int(round(math.sqrt(bins / 4.4))))
        M = 4 * max(1, int(round(bins / (4.0 * K))))
        band_m = np.full(K, M, dtype=np.int64)
    else:
        K = max(1, int(round((-1.0 + math.sqrt(1.0 + 2.0 * bins)) / 2.0)))   # 2K(K+1) ~ bins
        m_pole_first = 4 * np.arange(1, K + 1, dtype=np.int64)            # band k from the pole
        band_m = m_pole_first[::-1].copy()                                # ascending h order
    # band edges: h_min + (1 - h_min) * (first cell of the band / cells) -- the kernel
    # recomputes them with the same operations
    w = np.concatenate([[0.0], np.cumsum(band_m)]).astype(np.float64) / float(band_m.sum())
    h_edges = h_min + (1.0 - h_min) * w
    h_edges[0] = h_min
    h_edges[-1] = 1.0
    band_off = np.concatenate([[0], np.cumsum(band_m)]).astype(np.int64)
    if radial <= 0:
        r3 = np.array([0.0, np.inf])
    else:
        r3 = np.linspace(0.0, 1.0, radial + 1)
        r3[-1] = np.inf            # |X| rounding past 1 stays in the outer shell
    return BinLayout(np.ascontiguousarray(h_edges), band_m, band_off, r3, layout)


def bowl_h_min(rbar: float, eps: float) -> float:
    """Depth ``h`` of the interface circle on the sphere ``|X| = rbar`` (symmetric case)."""
    dbar = (1.0 - rbar) * (1.0 + rbar) / ((1.0 - eps) * (1.0 + eps))
    return eps * math.sqrt(dbar) / rbar


# ----------------------------------------------------------------------------- binning


@numba.njit(**_JIT)
def intensity(cnt, cnt1):
    """``(I, floor, occupied, counted)`` from bin occupations and species-1 counts."""
    B = 0
    N = 0
    s = 0.0
    inv = 0.0
    for b in range(cnt.shape[0]):
        n = cnt[b]
        if n > 0:
            B += 1
            N += n
            s += cnt1[b] / n
            inv += 1.0 / n
    if B < 2 or N < 2:
        return np.nan, np.nan, B, N
    m = s / B
    v = 0.0
    for b in range(cnt.shape[0]):
        n = cnt[b]
        if n > 0:
            d = cnt1[b] / n - m
            v += d * d
    v /= B
    den = m * (1.0 - m)
    I = v / den if den > 0.0 else np.nan
    floor = (B - 1.0) / (B * B) * N / (N - 1.0) * inv
    return I, floor, B, N


@numba.njit(**_INLINE)
def azimuth_sector(x, z, q):
    """Sector of the azimuth ``phi = atan2(z, x)`` among ``4 q`` equal ones (a float), by
    quadrant (0: x>0,z>=0; 1: x<=0,z>0; 2: x<0,z<=0; 3: x>=0,z<0) and ``q`` sectors in each:
    selects and ``floor`` only, so a loop over a block vectorises."""
    ax = abs(x)
    az = abs(z)
    quad = select(z > 0.0, select(x > 0.0, 0.0, 1.0),
                  select(z < 0.0, select(x < 0.0, 2.0, 3.0), select(x > 0.0, 0.0, 2.0)))
    odd = (quad == 1.0) | (quad == 3.0)
    t = atan2_xpos(select(odd, ax, az), select(odd, az, ax))
    sec = np.floor(t * (q / HALF_PI))
    sec = select(sec > q - 1.0, q - 1.0, sec)
    sec = select(sec < 0.0, 0.0, sec)
    return quad * q + sec


@numba.njit(**_INLINE)
def _cell_bf(x, y, z, h0, K, ma, mb, total, J, nang, bowl_eps):
    """Cell index (as a float) of a point, ``-1`` when not counted (outside the zone
    ``h >= h0``, or in the flowing layer when ``bowl_eps > 0``).

    The band tables are arithmetic: band ``k`` (``k = 0`` at ``h0``) has
    ``M_k = ma - mb k`` sectors and starts at cell ``off_k = ma k - mb k (k - 1)/2``, its
    lower edge at ``h0 + (1 - h0) off_k / total`` (the same operations as
    :func:`make_layout`, so kernel and tables agree bit for bit).  ``mb = 0`` is the rings
    layout, ``ma = 4 K, mb = 4`` the balanced one.  Everything is float arithmetic with
    selects and ``floor`` (no table lookups, no integer conversions), so that the loop
    over a block vectorises.
    """
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    pos = r > 0.0
    h = select(pos, -y / select(pos, r, 1.0), 1.0)
    h = select(h > 1.0, 1.0, h)
    span = 1.0 - h0
    # band: rings -> a division; balanced (M_k = 4 (K - k)) -> the root of the quadratic
    # off_k / total = (h - h0) / span; then one correction step on the edges
    u = (h - h0) / span
    k_r = np.floor(u * K)
    f = 1.0 - u
    k_b = K - 1.0 - np.floor(0.5 * (math.sqrt(1.0 + 4.0 * f * K * (K + 1.0)) - 1.0))
    k = select(mb > 0.0, k_b, k_r)
    k = select(k < 0.0, 0.0, k)
    k = select(k > K - 1.0, K - 1.0, k)
    off = ma * k - mb * k * (k - 1.0) * 0.5
    lo = h0 + span * (off / total)
    down = (k > 0.0) & (h < lo)
    M = ma - mb * k
    off_up = off + M
    hi = h0 + span * (off_up / total)
    up = (k < K - 1.0) & (h >= hi)
    k = select(down, k - 1.0, select(up, k + 1.0, k))
    off = ma * k - mb * k * (k - 1.0) * 0.5
    j = np.floor(r2 * r * J)
    j = select(j > J - 1.0, J - 1.0, j)
    c = j * nang + off + azimuth_sector(x, z, 0.25 * (ma - mb * k))
    w = 1.0 - x * x - z * z
    w = select(w < 0.0, 0.0, w)
    skip = (h < h0) | ((bowl_eps > 0.0) & (y > -bowl_eps * math.sqrt(w)))
    return select(skip, -1.0, c)


#: The mixing accumulator of the driver: ``S`` species per tracer, ``tab`` the layout's
#: arithmetic tables (``h0, K, ma, mb, total, J, nang, bowl_eps``: :func:`_cell_bf`),
#: ``cnt[n, c]`` / ``cnt1[n, c]`` tracers / species-1 tracers in cell ``c`` after period ``n`` of
#: the window, ``pos`` and ``status`` the tracers' positions and failure codes (carried from
#: window to window), ``bc`` a block's cells (work).
Mix = namedtuple("Mix", ("S", "tab", "cnt", "cnt1", "pos", "status", "bc"))


@numba.njit(**_INLINE)
def _bin_block(a, blk, start, m, n):
    """Bin the block's lanes into row ``n`` of the counts (the loop of cells vectorises)."""
    t = a.tab
    h0, Kf, ma, mb, total, Jf, nangf, bowl = t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7]
    bc = a.bc
    for j in range(m):
        bc[j] = _cell_bf(np.float64(blk.x[j]), np.float64(blk.y[j]), np.float64(blk.z[j]),
                         h0, Kf, ma, mb, total, Jf, nangf, bowl)
    cnt = a.cnt
    cnt1 = a.cnt1
    S = a.S
    for j in range(m):
        c = int(bc[j])
        if c >= 0:
            cnt[n, c] += 1
            cnt1[n, c] += S[start + j]


@numba.njit(**_JIT)
def _mix_init(a, blk, start, m):
    for j in range(m):
        blk.status[j] = a.status[start + j]          # a lane failed in an earlier window stays put
    _bin_block(a, blk, start, m, 0)


@numba.njit(**_INLINE)
def _mix_update(a, blk, start, m, n):
    _bin_block(a, blk, start, m, n)


@numba.njit(**_JIT)
def _mix_finish(a, blk, start, m, n):
    for j in range(m):
        a.pos[start + j, 0] = blk.x[j]
        a.pos[start + j, 1] = blk.y[j]
        a.pos[start + j, 2] = blk.z[j]
        a.status[start + j] = blk.status[j]


accumulator(Mix, _mix_init, _mix_update, _mix_finish, radius=False)


@numba.njit(**_JIT)
def mixing_run(kernel, R, rows, n_periods, a):
    """``n_periods`` periods of every tracer of ``a.pos`` under ``kernel`` (the driver), binned
    after each into ``a.cnt[n], a.cnt1[n]`` (``n = 0``: the start); ``a.pos`` holds the end
    positions on return (seeds and results share it: a block reads its seeds before it writes)."""
    drive(kernel, R, rows, a.pos, n_periods, a)


@numba.njit(**_JIT)
def _intensities(cnt, cnt1, lo, hi, off, out_I, out_floor, out_count):
    for n in range(lo, hi + 1):
        I, fl, B, Nc = intensity(cnt[n], cnt1[n])
        out_I[off + n] = I
        out_floor[off + n] = fl
        out_count[off + n] = Nc


def layout_tables(lay: BinLayout, bowl_eps: float) -> np.ndarray:
    """The arithmetic tables :func:`_cell_bf` reads (``Mix.tab``); the band tables must be
    arithmetic (rings: constant ``M``; balanced: ``M_k = 4 (K - k)``)."""
    bm = lay.band_m
    K = bm.shape[0]
    mb = int(bm[0] - bm[1]) if K > 1 else 0
    if np.any(bm != bm[0] - mb * np.arange(K)):
        raise ValueError("band tables must be arithmetic (the rings or balanced layout)")
    if lay.radial > 1 and not np.allclose(np.diff(lay.r3_edges[:-1]), 1.0 / lay.radial):
        raise ValueError("radial edges must be equal in r^3 (as make_layout makes them)")
    return np.array([lay.h_edges[0], float(K), float(bm[0]), float(mb), float(lay.angular),
                     float(lay.radial), float(lay.angular), float(bowl_eps)])


#: cells x periods of one window of counts (two int64 arrays of this size: 32 MB)
WINDOW_CELLS = 2 ** 21


def segregation_periods(pts, S, record, kernel, n_periods, tab, n_cells, window_cells=WINDOW_CELLS,
                        binning=None):
    """Advance ``pts`` (``(n, 3)``, updated in place) ``n_periods`` periods of ``kernel`` under
    the parameter record row ``record`` and bin them after every period: ``(I, floor, count,
    status)``, the first three of ``n_periods + 1``.  The driver runs the periods in windows
    of about ``window_cells / n_cells`` periods, so the counts need ``O(window_cells)``
    memory whatever ``n_periods`` is.  ``binning``: the accumulator type (fields as
    :data:`Mix`, whose binning it replaces; :data:`Mix` by default)."""
    N = pts.shape[0]
    rows = np.zeros(N, dtype=np.int64)
    W = max(1, min(int(n_periods), window_cells // max(1, n_cells)))
    cnt = np.zeros((W + 1, n_cells), dtype=np.int64)
    cnt1 = np.zeros_like(cnt)
    status = np.zeros(N, dtype=np.int8)
    a = (binning or Mix)(np.ascontiguousarray(S, dtype=np.int64), tab, cnt, cnt1, pts, status,
                         np.empty(BLOCK))
    I = np.empty(n_periods + 1)
    fl = np.empty(n_periods + 1)
    count = np.empty(n_periods + 1, dtype=np.int64)
    done = 0
    first = True
    while first or done < n_periods:
        w = min(W, n_periods - done)
        cnt[:w + 1] = 0
        cnt1[:w + 1] = 0
        mixing_run(kernel, record, rows, w, a)
        # row 0 of a later window is the last row of the one before (the same state)
        _intensities(cnt, cnt1, 0 if first else 1, w, done, I, fl, count)
        done += w
        first = False
    return I, fl, count, status


# ----------------------------------------------------------------------------- driver


def segregation_curve(eps_z, eps_x, theta_z, theta_x, rbar=None, *, tracers=20000, bins=200,
                      periods=100, layout="rings", split="x", domain="surface", radial=5,
                      seed=0, points=None, return_points=False, method="exact"):
    """``I(n)``, its sampling floor and the tracers counted, for ``n = 0..periods``.

    ``domain = "surface"``: the invariant surface ``rbar`` (needs ``eps_z == eps_x``),
    bowl bins; ``"volume"``: the whole half-ball, ``radial`` equal-volume shells.
    ``points`` (``(n, 3)``) replaces the seeding (the layout is unchanged).
    ``method``: a method name or :class:`~tumblerstudy.model.integrators.Method` (any
    registered method: the driver runs its stepper).
    Returns a dict with ``I``, ``floor``, ``count`` (arrays of ``periods + 1``), ``layout``
    and ``status`` (per tracer, 0 ok; an ODE method's failed tracer stops where it failed),
    and ``points``, the final positions, if ``return_points``.
    """
    if domain not in DOMAINS:
        raise ValueError(f"domain must be one of {DOMAINS}, got {domain!r}")
    rng = np.random.default_rng(seed)
    if domain == "surface":
        if eps_z != eps_x:
            raise ValueError(f"domain='surface' needs the symmetric case eps_z == eps_x (invariant "
                             f"surfaces exist only there), got eps_z={eps_z:g}, eps_x={eps_x:g}; "
                             f"use domain='volume'")
        if rbar is None or not (eps_z < rbar <= 1.0):
            raise ValueError(f"domain='surface' needs eps < rbar <= 1 (a bowl below the layer), "
                             f"got rbar={rbar}, eps={eps_z:g}")
        lay = make_layout(bins, layout, h_min=bowl_h_min(rbar, eps_z))
        pts = seed_surface(tracers, rbar, eps_z, rng) if points is None else points
        bowl = float(eps_z)
    else:
        lay = make_layout(bins, layout, radial=radial)
        pts = seed_volume(tracers, lay, rng) if points is None else points
        bowl = 0.0
    pts = np.asarray(pts, dtype=np.float64)
    S = species_of(pts, split)
    X = np.array(pts, dtype=np.float64, order="C")      # advanced in place by the driver
    meth = get_method(method) if isinstance(method, (str, Method)) else method
    if meth.refusal("mixing"):
        raise ValueError(meth.refusal("mixing"))
    R = param_record(float(eps_z), float(eps_x), float(theta_z), float(theta_x))
    meth.check_record(R)                                  # e.g. rk4's dt against eps
    I, fl, cnt, status = segregation_periods(X, S, R, meth.kernel_for(R), int(periods),
                                             layout_tables(lay, bowl), lay.n_cells)
    res = {"I": I, "floor": fl, "count": cnt, "layout": lay, "status": status}
    if return_points:
        res["points"] = X.copy()
    return res
