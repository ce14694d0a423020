"""Intensity of segregation in the granular bed at any fill: ``mixing`` with ``domain = "bed"``.

The bed is the part of the unit ball below the free surface ``y = ys`` (``ys`` from the fill
fraction ``f``, docs/fill_fraction.md section 1.1).  The half-full ``"volume"`` domain of
:mod:`tumblerstudy.dynamics.mixing` bins the half-ball (radial shells times an angular
partition); below or above half full those cells are cut by the free surface and no longer of
equal volume, so the bed has bins of its own.

Bins (exact equal-volume partition of the bed, for every f)
------------------------------------------------------------
A point ``(x, y, z)`` of the bed is labelled by

* ``g = F(y) / f`` in ``[0, 1]``, the share of the bed below its height, with
  ``F(y) = (2 + 3 y - y^3) / 4`` the volume fraction of the ball below ``y``;
* ``u = (x^2 + z^2) / (1 - y^2)`` in ``[0, 1]``, the share of its horizontal disc inside its
  radius;
* ``phi = atan2(z, x)``, its azimuth about the vertical axis.

The volume element is ``(4 pi f / 3) dg du dphi / (2 pi)``: uniform in ``(g, u, phi)``.  So
``K`` equal slabs in ``g`` times ``J`` equal rings in ``u`` times ``M`` equal sectors in ``phi``
are cells of equal volume, exactly, at every fill.  ``M`` is a multiple of 4 and sector 0
starts at ``phi = 0``, so the planes ``x = 0`` and ``z = 0`` are unions of cell faces.

Initial condition
-----------------
Species 1 is the side ``x < 0`` (``split = "x"``) or ``z < 0`` (``"z"``) of a vertical plane
through the centre.  Both planes halve the bed at every fill (the bed is symmetric in ``x`` and
in ``z``), so the mean concentration is 1/2 and ``I(0) = 1`` exactly, as in the half-full
study; the plane ``x = 0`` is the one the flow of the first rotation (about z, along x) folds,
``z = 0`` the one of the second.  The tracers are stratified uniform in volume (the same number
in each cell, uniform inside it).  This is the half-full ``"volume"`` study's initial condition
on the bed, so the curves at different ``f`` differ by the flow, not by the set-up.

Lost tracers
------------
Below half full a tracer whose layer streamline crosses the wall (the corner set, lane status
``CORNER``) stops; it is not binned from then on (``mixing_counted`` drops).  The volume factor
of the thin-layer model is not uniform away from 1/2 (docs/fill_fraction.md section 1.4), so
occupations drift more than at 1/2; the sampling floor is computed from the actual occupations
every period, as in :mod:`~tumblerstudy.dynamics.mixing`.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numba
import numpy as np

from ..model.detmath import sincos_turn_array
from ..model.driver import accumulator
from ..model.fastmath import select
from .mixing import WINDOW_CELLS, _mix_finish, azimuth_sector, segregation_periods, species_of

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_INLINE = dict(_JIT, inline="always")


def bed_shape(bins: int, radial: int):
    """``(K, M, J)``: slabs, sectors (a multiple of 4) and rings of about ``bins`` cells per ring
    (cells of about square shape on average, as the half-full rings layout)."""
    if not 4 <= bins <= 10**7:
        raise ValueError(f"bins must be in [4, 1e7], got {bins}")
    if not 1 <= radial <= 1000:
        raise ValueError(f"radial must be in [1, 1000], got {radial}")
    K = max(1, int(round(math.sqrt(bins / 4.4))))
    M = 4 * max(1, int(round(bins / (4.0 * K))))
    return K, M, int(radial)


def bed_fraction(y):
    """``F(y) = (2 + 3 y - y^3) / 4``: the volume fraction of the unit ball below ``y``."""
    return (2.0 + 3.0 * y - y * y * y) * 0.25


@numba.njit(**_INLINE)
def _bed_cell(x, y, z, fill, K, M, J):
    """Cell index (as a float) of a bed point: ``(j K + k) M + sector``."""
    g = (2.0 + 3.0 * y - y * y * y) * 0.25 / fill
    k = np.floor(g * K)
    k = select(k < 0.0, 0.0, select(k > K - 1.0, K - 1.0, k))
    d = 1.0 - y * y
    u = (x * x + z * z) / select(d > 0.0, d, 1.0)
    j = np.floor(u * J)
    j = select(j < 0.0, 0.0, select(j > J - 1.0, J - 1.0, j))
    return (j * K + k) * M + azimuth_sector(x, z, 0.25 * M)


def bed_cell(pts, fill, K, M, J):
    """Cell of each point of ``pts`` (``(n, 3)``), as int64 (the kernel's function)."""
    out = np.empty(len(pts), dtype=np.int64)
    _bed_cells(np.ascontiguousarray(pts, dtype=np.float64), float(fill), float(K), float(M),
               float(J), out)
    return out


@numba.njit(**_JIT)
def _bed_cells(pts, fill, K, M, J, out):
    for i in range(pts.shape[0]):
        out[i] = int(_bed_cell(pts[i, 0], pts[i, 1], pts[i, 2], fill, K, M, J))


#: The bed-mixing accumulator: as :data:`~tumblerstudy.dynamics.mixing.Mix`, with ``tab`` =
#: ``(fill, K, M, J)``; a lane whose status is not 0 (lost to the corner set) is not binned.
MixBed = namedtuple("MixBed", ("S", "tab", "cnt", "cnt1", "pos", "status", "bc"))


@numba.njit(**_INLINE)
def _bin_bed(a, blk, start, m, n):
    fill, K, M, J = a.tab[0], a.tab[1], a.tab[2], a.tab[3]
    bc = a.bc
    for j in range(m):
        bc[j] = _bed_cell(np.float64(blk.x[j]), np.float64(blk.y[j]), np.float64(blk.z[j]),
                          fill, K, M, J)
    for j in range(m):
        if blk.status[j] == 0:
            c = int(bc[j])
            a.cnt[n, c] += 1
            a.cnt1[n, c] += a.S[start + j]


@numba.njit(**_JIT)
def _bed_init(a, blk, start, m):
    for j in range(m):
        blk.status[j] = a.status[start + j]
    _bin_bed(a, blk, start, m, 0)


@numba.njit(**_INLINE)
def _bed_update(a, blk, start, m, n):
    _bin_bed(a, blk, start, m, n)


accumulator(MixBed, _bed_init, _bed_update, _mix_finish, radius=False)  # the end positions as mixing's


def bed_periods(pts, S, record, kernel, n_periods, tab, n_cells, window_cells=WINDOW_CELLS):
    """:func:`~tumblerstudy.dynamics.mixing.segregation_periods` on the bed bins:
    ``(I, floor, count, status)``."""
    return segregation_periods(pts, S, record, kernel, n_periods, tab, n_cells, window_cells,
                               binning=MixBed)


def seed_bed(n, fill, K, M, J, rng):
    """``n`` tracers stratified uniform in the bed's volume: ``n // cells`` per cell (the rest in
    random cells), uniform in ``(g, u, phi)`` inside each (module docstring)."""
    C = K * M * J
    per = np.full(C, n // C, dtype=np.int64)
    per[rng.choice(C, size=n - per.sum(), replace=False)] += 1
    cell = np.repeat(np.arange(C), per)
    jk, sec = np.divmod(cell, M)
    j, k = np.divmod(jk, K)
    g = rng.uniform(k / K, (k + 1) / K)
    # the height whose ball fraction below is g f: the root of the volume cubic (section 1.1)
    y = 2.0 * np.sin(np.arcsin(np.clip(2.0 * g * fill - 1.0, -1.0, 1.0)) / 3.0)
    u = rng.uniform(j / J, (j + 1) / J)
    rho = np.sqrt(u * np.maximum(0.0, (1.0 - y) * (1.0 + y)))
    sin_phi, cos_phi = sincos_turn_array((sec + rng.uniform(0.0, 1.0, size=n)) / M)
    pts = np.column_stack([rho * cos_phi, y, rho * sin_phi])
    return pts[rng.permutation(n)]


def bed_curve(record, kernel, *, fill, tracers=20000, bins=200, radial=5, periods=100,
              split="x", seed=0, points=None, return_points=False):
    """``I(n)``, its floor and the tracers counted in the bed of fill ``fill`` under the
    one-row parameter record ``record`` (its fill must be ``fill``) and a stepper ``kernel``.
    Returns the dict of :func:`~tumblerstudy.dynamics.mixing.segregation_curve` (``layout`` is
    ``(K, M, J)``, ``lost`` the tracers stopped in the corner set)."""
    K, M, J = bed_shape(bins, radial)
    rng = np.random.default_rng(seed)
    pts = seed_bed(tracers, fill, K, M, J, rng) if points is None else points
    pts = np.asarray(pts, dtype=np.float64)
    S = species_of(pts, split)
    X = np.array(pts, dtype=np.float64, order="C")
    tab = np.array([float(fill), float(K), float(M), float(J)])
    I, fl, cnt, status = bed_periods(X, S, record, kernel, int(periods), tab, K * M * J)
    res = {"I": I, "floor": fl, "count": cnt, "layout": (K, M, J), "status": status,
           "n_cells": K * M * J}
    if return_points:
        res["points"] = X.copy()
    return res
