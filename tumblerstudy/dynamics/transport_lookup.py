"""Exact lookup grids for the ``barrier`` and ``tangle`` labellings of the ``transport`` lanes.

A square grid of cells in ``(s, d) = (x + z, x - z)`` (``s, d`` in ``[-1.5, 1.5)``, ``n`` cells a
side) over the plane of the curve ``v = vb(u)`` (:func:`barrier_lookup`) or of the closed polygon
``pu, pv`` (:func:`polygon_lookup`), ``(u, v) = (s, d) / sqrt 2``.  A cell holds 0 or 1 where
the exact test gives that label to **every** point that :func:`lookup_packed` places in it, -1
where the curve may pass through it; the lanes read one cell and run the exact test
(:func:`barrier_side_packed`, :func:`inside_packed`) only for -1 or outside the grid, so every
label is the exact test's.

Why a known cell's label is the exact one, whatever the rounding: a point that the lookup places
in a cell lies in it up to ~1e-15 (the index uses ``x + z`` and ``x - z``, the exact tests
``(x +- z) / sqrt 2``); the cells are classified on their bounds widened by ``MARGIN`` (1e-9,
>> the rounding of either side).  Barrier: ``v > vb(u)`` holds (label 0) or fails (label 1) for
the whole widened cell against the lowest / highest knot of every segment of ``vb`` that the
widened ``u`` range can select (one more on each side), and 0 where it reaches beyond the
curve's ends (the exact test's ``ref = 0`` there).  Polygon: a cell is known when no edge's
bounding box, widened by one cell, meets it; the even-odd parity is then constant on the cell
and every point of it is a cell width from every edge, where the rounding of the exact test
(~1e-16 in ``u``) cannot change a crossing, so the exact test at the cell's centre gives it.
"""

from __future__ import annotations

import math

import numba
import numpy as np

SQ2 = math.sqrt(2.0)
LOOKUP_N = 256
C0, WIDTH = -1.5, 3.0
MARGIN = 1e-9
_INLINE = dict(cache=True, nogil=True, error_model="numpy", inline="always")


@numba.njit(**_INLINE)
def _inside(u, v, pu, pv, pb, pe, v0, dv):
    """Whether ``(u, v)`` lies inside the closed polygon ``pu, pv`` (even-odd ray casting).
    Only the edges listed for the band of ``v`` are tested: ``pe[pb[k]:pb[k + 1]]`` are the
    edges ``(i - 1, i)`` whose ``v`` range meets band ``k = floor((v - v0) / dv)``
    (:func:`polygon_bands`); an edge the ray can cross spans ``v``, so it is listed there."""
    k = int(math.floor((v - v0) / dv))
    if k < 0 or k >= pb.size - 1:
        return False
    c = False
    n = pu.size
    for q in range(pb[k], pb[k + 1]):
        i = pe[q]
        j = i - 1 if i > 0 else n - 1
        if (pv[i] > v) != (pv[j] > v):
            if u < pu[i] + (v - pv[i]) * (pu[j] - pu[i]) / (pv[j] - pv[i]):
                c = not c
    return c


def _edges(n):
    """The cells' bounds in ``u`` (and ``v``): ``n + 1`` values."""
    return (C0 + np.arange(n + 1) * (WIDTH / n)) / SQ2


def no_lookup():
    """``(grid, c0, ih)`` that sends every point to the exact test."""
    return np.full((1, 1), -1, np.int8), C0, 1.0 / WIDTH


def barrier_lookup(ub, vb, n=LOOKUP_N):
    """``(grid, c0, ih)`` for :func:`.transport._barrier_side` (``ub`` uniform, sorted)."""
    e = _edges(n)
    ua, uz = e[:-1] - MARGIN, e[1:] + MARGIN
    N = ub.size
    du = (ub[N - 1] - ub[0]) / (N - 1)
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    for i in range(n):
        if ua[i] < ub[0] or uz[i] > ub[N - 1]:          # beyond an end: ref = 0
            lo[i], hi[i] = min(lo[i], 0.0), max(hi[i], 0.0)
        if uz[i] < ub[0] or ua[i] > ub[N - 1]:
            continue
        k0 = int(math.floor((max(ua[i], ub[0]) - ub[0]) / du)) - 1
        k1 = int(math.floor((min(uz[i], ub[N - 1]) - ub[0]) / du)) + 2
        seg = vb[max(k0, 0):min(k1, N - 1) + 1]
        lo[i], hi[i] = min(lo[i], seg.min()), max(hi[i], seg.max())
    va, vz = e[:-1] - MARGIN, e[1:] + MARGIN
    g = np.full((n, n), -1, np.int8)
    g[va[None, :] > hi[:, None] + MARGIN] = 0           # v > ref everywhere in the cell
    g[vz[None, :] < lo[:, None] - MARGIN] = 1           # v < ref everywhere
    return g, C0, n / WIDTH


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _centres_inside(g, c, pu, pv, pb, pe, v0, dv):
    n = g.shape[0]
    for i in range(n):
        for j in range(n):
            if g[i, j] >= 0:
                g[i, j] = 1 if _inside(c[i], c[j], pu, pv, pb, pe, v0, dv) else 0


def polygon_lookup(pu, pv, pb, pe, v0, dv, n=LOOKUP_N):
    """``(grid, c0, ih)`` for :func:`.transport._inside` on the closed polygon ``pu, pv``
    (banded by :func:`.transport_regions.polygon_bands`): 1 inside, 0 outside, -1 near an edge."""
    ih = n / WIDTH
    amb = np.zeros((n, n), bool)
    j = np.r_[pu.size - 1, np.arange(pu.size - 1)]

    def cells(a, b):                                    # cell range of [a, b] in u, one more
        lo = np.floor((np.minimum(a, b) * SQ2 - C0) * ih).astype(np.int64) - 1
        hi = np.floor((np.maximum(a, b) * SQ2 - C0) * ih).astype(np.int64) + 1
        return np.clip(lo, 0, n - 1), np.clip(hi, -1, n - 1)
    il, iz = cells(pu, pu[j])
    jl, jz = cells(pv, pv[j])
    for a, b, c, d in zip(il, iz, jl, jz):
        amb[a:b + 1, c:d + 1] = True
    g = np.where(amb, -1, 0).astype(np.int8)
    centre = (C0 + (np.arange(n) + 0.5) * (WIDTH / n)) / SQ2
    _centres_inside(g, centre, pu, pv, pb, pe, float(v0), float(dv))
    return g, C0, ih


# --- packed: every array of a labelling in one float64 array -------------------------------
# Lanes that pass the curves' arrays to an inlined labelling pay their reference counting
# (an atomic increment and decrement per array per lane, not pruned across the branches): the
# barrier 1.8 x and the tangle 2.9 x ts.iterate, with or without the grid.  Packed, one array.
def pack(*parts):
    """``(L, offsets)``: the arrays ``parts`` (grids flattened) one after the other, as float64
    (the grids' -1 / 0 / 1 and the polygon bands' indices are exact in float64)."""
    offs, acc = [], 0
    for p in parts:
        offs.append(acc)
        acc += p.size
    L = np.concatenate([np.asarray(p, np.float64).ravel() for p in parts]) if parts else \
        np.zeros(1)
    return np.ascontiguousarray(L), tuple(int(o) for o in offs + [acc])


@numba.njit(**_INLINE)
def lookup_packed(x, z, L, o, n, c0, ih):
    """The label of ``(x, z)``'s cell (0 / 1) in the ``n x n`` grid stored at ``L[o:o + n * n]``,
    or -1: test exactly (the curve may pass through the cell, the point is outside the grid, or
    a coordinate is NaN)."""
    fs = (x + z - c0) * ih
    fd = (x - z - c0) * ih
    if fs >= 0.0 and fs < n and fd >= 0.0 and fd < n:
        return np.int64(L[o + int(fs) * n + int(fd)])
    return np.int64(-1)


@numba.njit(**_INLINE)
def barrier_side_packed(x, z, L, o, N):
    """``transport._barrier_side`` with ``ub = L[o:o + N]``, ``vb = L[o + N:o + 2 N]``: the same
    operations in the same order."""
    u = (x + z) / 1.4142135623730951
    v = (x - z) / 1.4142135623730951
    ref = 0.0
    if L[o] <= u <= L[o + N - 1]:
        s = (u - L[o]) / (L[o + 1] - L[o])
        k = min(int(s), N - 2)
        t = s - k
        ref = L[o + N + k] + t * (L[o + N + k + 1] - L[o + N + k])
    return 0 if v > ref else 1


@numba.njit(**_INLINE)
def inside_packed(u, v, L, opu, opv, opb, ope, npu, nb, v0, dv):
    """:func:`_inside` with ``pu, pv, pb, pe`` at ``L[opu:], L[opv:], L[opb:], L[ope:]`` (``npu``
    vertices, ``nb + 1`` band bounds): the same operations in the same order."""
    k = int(math.floor((v - v0) / dv))
    if k < 0 or k >= nb:
        return False
    c = False
    n = npu
    for q in range(int(L[opb + k]), int(L[opb + k + 1])):
        i = int(L[ope + q])
        j = i - 1 if i > 0 else n - 1
        if (L[opv + i] > v) != (L[opv + j] > v):
            if u < L[opu + i] + (v - L[opv + i]) * (L[opu + j] - L[opu + i]) / (
                    L[opv + j] - L[opv + i]):
                c = not c
    return c
