"""Regular regions of an invariant surface from a Lyapunov-classified grid of seeds.

A third island criterion, independent of the ray criteria of :mod:`.islands` (which follow
each ray from an elliptic point to its first failing seed): seeds on a square grid of
spacing ``spacing`` in ``(x, z)`` over the disk of the surface ``rbar`` (symmetric case),
on each sheet (0: the bulk shell, the "bowl"; 1: the flowing-layer cap), are classified by
their finite-time largest Lyapunov exponent (:func:`.lyapunov.lyapunov`, tangent map by
central differences, ``periods`` periods): regular when ``lambda_n <= threshold``.

The regular region of an elliptic point is the 4-connected component of regular cells
(per sheet) that contains the cell of the point.  Components that hold several elliptic
points are **one** region (at rbar = 0.565-0.58, theta = pi, eps = 0.15 the two bulk
islands are one connected regular region), so ``count`` is the number of distinct
components.  Each cell carries its area ``|grad D| / |dD/dy| dx dz`` (the surface as a
graph over the disk); cells whose centre is outside the disk are dropped, so the sum over
all cells approximates the sheet's area (``sheet_area``).

Two areas per sheet bracket the grid's resolution: ``inner`` (the cells of the components)
and ``outer`` (``inner`` plus the chaotic cells 8-adjacent to a component: the boundary is
known to one cell).  Areas are fractions of the whole surface
(:func:`.surface_islands.surface_area`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from . import surface as sf

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: Defaults: at n = 1000 regular seeds have at most ~0.008 (docs/chaos.md), chaotic ones
#: 0.1-0.45 at rbar = 0.58-0.62; 0.02 leaves sticky orbits near the edge on the chaotic side.
THRESHOLD = 0.02
PERIODS = 1000
SPACING = 0.01


@numba.njit(**_JIT)
def _weights_kernel(xs, zs, rbar, eps, sheet, rho2m, out_y, out_w):
    for i in range(xs.size):
        x, z = xs[i], zs[i]
        if x * x + z * z >= rho2m:
            out_y[i] = np.nan
            out_w[i] = 0.0
            continue
        y = sf._surf_y(x, z, rbar, eps, sheet)
        gx, gy, gz = sf._label_grad(x, y, z, eps)
        out_y[i] = y
        out_w[i] = math.sqrt(gx * gx + gy * gy + gz * gz) / abs(gy) if gy != 0.0 else 0.0


def sheet_grid(rbar, eps, sheet, spacing):
    """``(points (n, 3), cell areas (n,), ij (n, 2), shape)`` of the grid on one sheet."""
    rho = math.sqrt(max(sf.rim_radius2(rbar, eps), 0.0))
    m = int(math.ceil(rho / spacing))
    c = (np.arange(-m, m) + 0.5) * spacing
    X, Z = np.meshgrid(c, c, indexing="ij")
    xs, zs = np.ascontiguousarray(X.ravel()), np.ascontiguousarray(Z.ravel())
    y = np.empty_like(xs)
    w = np.empty_like(xs)
    rho2m = float(sf.rim_radius2(rbar, eps))
    _weights_kernel(xs, zs, float(rbar), float(eps), int(sheet), rho2m, y, w)
    keep = np.isfinite(y) & (w > 0)
    # a cell whose centre is inside the disk: its area element at the centre (integrable
    # singularity of the cap at the rim: the cells there are dropped with it)
    pts = np.stack([xs, y, zs], axis=1)[keep]
    idx = np.flatnonzero(keep)
    ij = np.stack([idx // (2 * m), idx % (2 * m)], axis=1)
    return pts, w[keep] * spacing * spacing, ij, (2 * m, 2 * m)


@dataclass
class SheetRegions:
    """Regular regions of one sheet: ``inner``/``outer`` areas (fractions of the surface),
    ``count`` (components holding an elliptic point), ``regular_fraction`` (of the sheet's
    grid area), ``sheet_area`` (grid sum, absolute), ``labels`` (grid of component ids,
    0 chaotic or outside), ``exponent`` per grid seed, ``points``."""

    inner: float
    outer: float
    count: int
    regular_fraction: float
    sheet_area: float
    labels: np.ndarray
    exponent: np.ndarray
    points: np.ndarray


def _components(regular_grid):
    from .grid_ops import label

    return label(regular_grid)[0]  # 4-connectivity


def sheet_regions(eps, theta_z, theta_x, rbar, sheet, elliptic, spacing=SPACING,
                  periods=PERIODS, threshold=THRESHOLD, surface_total=None):
    """Classify one sheet's grid and measure the regions of the ``elliptic`` points (those of
    the sheet; points not on it are ignored)."""
    from ..protocol import Protocol
    from .grid_ops import dilate
    from .lyapunov import lyapunov
    from .surface_islands import surface_area

    if surface_total is None:
        surface_total = surface_area(rbar, eps)[0]
    pts, area, ij, shape = sheet_grid(rbar, eps, sheet, spacing)
    if pts.shape[0] == 0:
        return SheetRegions(0.0, 0.0, 0, 0.0, 0.0, np.zeros(shape, np.int64), np.empty(0), pts)
    lam = lyapunov(pts, Protocol(eps, eps, theta_z, theta_x), periods).exponent
    reg = np.zeros(shape, bool)
    reg[ij[:, 0], ij[:, 1]] = lam <= threshold
    cell = np.zeros(shape)
    cell[ij[:, 0], ij[:, 1]] = area
    lab = _components(reg)
    m = shape[0] // 2
    ids = set()
    for E in np.asarray(elliptic, float).reshape(-1, 3):
        i, j = int(math.floor(E[0] / spacing)) + m, int(math.floor(E[2] / spacing)) + m
        if 0 <= i < shape[0] and 0 <= j < shape[1] and lab[i, j] > 0:
            ids.add(int(lab[i, j]))
    mask = np.isin(lab, sorted(ids)) if ids else np.zeros(shape, bool)
    ring = dilate(mask, np.ones((3, 3), bool)) & ~mask
    inner = float(cell[mask].sum())
    outer = inner + float(cell[ring].sum())
    labels = np.where(mask, lab, 0)
    total = float(area.sum())
    return SheetRegions(inner / surface_total, outer / surface_total, len(ids),
                        float(area[lam <= threshold].sum()) / total, total, labels, lam, pts)


def bracket(ray_areas, grid):
    """``(lower, upper)`` of one region from the ray criteria's areas (divergence, Birkhoff)
    and a :class:`SheetRegions`: the smallest and the largest of the independent estimates
    (the grid contributes its ``inner`` and ``outer`` areas)."""
    vals = [float(a) for a in ray_areas if np.isfinite(a)] + [grid.inner, grid.outer]
    return min(vals), max(vals)


@dataclass
class IslandIntervals:
    """Result of :func:`island_intervals`, per region ``g`` (0 bulk, 1 layer: the sheet and
    the region of the elliptic points): ``lower[g]``, ``upper[g]`` (fractions of the
    surface), ``divergence[g]``, ``birkhoff[g]`` (ray criteria, :func:`.surface_islands.
    surface_islands`), ``grid[g]`` (:class:`SheetRegions`), ``count[g]`` (connected regular
    regions holding the elliptic points: merged islands count once), ``surface_area``."""

    rbar: float
    lower: np.ndarray
    upper: np.ndarray
    divergence: np.ndarray
    birkhoff: np.ndarray
    grid: list
    count: np.ndarray
    surface_area: float
    rays: object = None


def intervals_of(res, spacing=SPACING, periods=PERIODS, threshold=THRESHOLD):
    """Brackets for the :class:`.surface_islands.SurfaceIslands` result ``res`` (``spacing``
    0: no grid, the intervals of the ray criteria alone and ``count`` -1 where unknown)."""
    ell = np.asarray(res.elliptic).reshape(-1, 3)
    reg = np.asarray(res.region, dtype=np.int64)
    lo, hi, dv, bk, cnt, grids = (np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2),
                                  np.zeros(2, np.int64), [])
    for g in (sf.BULK, sf.LAYER):
        dv[g] = res.total_area_fraction("divergence", g)
        bk[g] = res.total_area_fraction("birkhoff", g)
        E = ell[reg == g] if reg.size else np.empty((0, 3))
        if E.shape[0] == 0 or spacing <= 0:
            # no point, or no grid (spacing 0): the ray criteria alone
            grids.append(None)
            lo[g], hi[g] = min(dv[g], bk[g]), max(dv[g], bk[g])
            cnt[g] = -1 if E.shape[0] and spacing <= 0 else 0
            continue
        sr = sheet_regions(res.eps, res.theta_z, res.theta_x, res.rbar, g, E, spacing, periods,
                           threshold, surface_total=res.area)
        grids.append(sr)
        cnt[g] = sr.count
        lo[g], hi[g] = bracket((dv[g], bk[g]), sr)
    return IslandIntervals(res.rbar, lo, hi, dv, bk, grids, cnt, res.area, res)


def island_intervals(eps, theta_z, theta_x, rbar, spacing=SPACING, periods=PERIODS,
                     threshold=THRESHOLD, **ray_knobs):
    """Island areas of the invariant surface ``rbar`` as intervals (symmetric case).

    Lower and upper estimate per region from three independent criteria: the ray criteria
    (divergence, Birkhoff; ``ray_knobs`` go to :func:`.surface_islands.surface_islands`) and
    this module's Lyapunov grid (``spacing``, ``periods``, ``threshold``; its inner and
    outer area).  Returns :class:`IslandIntervals`.
    """
    from .surface_islands import surface_islands

    spacing, periods, threshold = float(spacing), int(periods), float(threshold)
    if not (1e-3 <= spacing <= 0.1):
        raise ValueError(f"spacing must lie in [0.001, 0.1], got {spacing!r}")
    if periods < 10:
        raise ValueError(f"periods must be >= 10, got {periods!r}")
    if not (0.0 < threshold < 1.0):
        raise ValueError(f"threshold must lie in (0, 1), got {threshold!r}")
    res = surface_islands(eps, theta_z, theta_x, rbar, **ray_knobs)
    return intervals_of(res, spacing, periods, threshold)
