"""The lookup grids of the barrier and tangle labellings change no label.

For the real curves (bulk heteroclinic curve and layer pseudo-separatrix polygon, theta = pi,
rbar = 0.62) and for synthetic ones far wilder than any manifold (a curve of amplitude 0.3
with 2048 random knots; a star polygon with 3000 random radii), on random points of the plane
and on points on the curve, at its knots / vertices and within 1e-16 .. 1e-4 of it:

* the lanes' labelling through the grid (the arrays packed as ``transport`` packs them) equals
  the exact test (the banded ray casting, the
  interpolated curve) on every point, with both labels and the fallback all exercised;
* both equal an independent reference (``np.interp`` for the curve, matplotlib's ``Path`` for
  the polygon) on every point farther than 1e-9 from the curve (where rounding and
  matplotlib's own boundary convention may differ);
* ``transport`` with and without the grids gives the same result, bit for bit, every field.
"""

import math

import numba
import numpy as np
import pytest

from tumblerstudy.dynamics.transport import (_barrier_side, _inside, _label_barrier,
                                             _label_tangle, barrier_curve, layer_polygon,
                                             polygon_bands, transport)
from tumblerstudy.dynamics.transport_lookup import (barrier_lookup, no_lookup, pack,
                                                    polygon_lookup)

EPS = 0.15
SQ2 = math.sqrt(2.0)


@numba.njit
def _bar_labels(X, Z, L, o, n, c0, ih):
    out = np.empty(X.size, np.int64)
    for i in range(X.size):            # y = -1: in the bowl
        out[i] = _label_barrier(X[i], -1.0, Z[i], EPS, True, L, o, n, c0, ih)
    return out


def _bar_fast(X, Z, ub, vb, g, c0, ih):
    """The driver's labelling: grid and curve packed as ``transport`` packs them."""
    L, o = pack(g, ub, vb)
    return _bar_labels(X, Z, L, o, g.shape[0], c0, ih)


@numba.njit
def _bar_exact(X, Z, ub, vb):
    out = np.empty(X.size, np.int64)
    for i in range(X.size):
        out[i] = _barrier_side(X[i], Z[i], ub, vb)
    return out


@numba.njit
def _cap_labels(X, Z, L, o, n, c0, ih, v0, dv):
    out = np.empty(X.size, np.int64)
    for i in range(X.size):            # y = 1: on the cap, the polygon's side
        out[i] = _label_tangle(X[i], 1.0, Z[i], EPS, False, L, o, n, c0, ih, v0, dv)
    return out


def _cap_fast(X, Z, pu, pv, pb, pe, v0, dv, lc, c0, ih):
    L, o = pack(np.full_like(lc, -1), lc, np.zeros(1), np.zeros(1), pu, pv, pb, pe)
    return _cap_labels(X, Z, L, o, lc.shape[0], c0, ih, v0, dv)


@numba.njit
def _cap_exact(X, Z, pu, pv, pb, pe, v0, dv):
    out = np.empty(X.size, np.int64)
    for i in range(X.size):
        out[i] = 1 if _inside((X[i] + Z[i]) / 1.4142135623730951,
                              (X[i] - Z[i]) / 1.4142135623730951, pu, pv, pb, pe, v0, dv) else 0
    return out


@pytest.fixture(scope="module")
def real():
    ub, vb = barrier_curve(EPS, math.pi, math.pi, 0.62)
    pu, pv = layer_polygon(EPS, math.pi, math.pi, 0.62)
    return ub, vb, pu, pv


def _synthetic_curve(rng):
    ub = np.linspace(-0.9, 0.8, 2048)
    return ub, 0.3 * np.sin(7 * ub) + 0.05 * rng.standard_normal(ub.size)


def _synthetic_polygon(rng):
    t = np.linspace(0, 2 * np.pi, 3000, endpoint=False)
    r = 0.6 + 0.2 * np.sin(9 * t) + 0.03 * rng.standard_normal(t.size)
    return np.ascontiguousarray(r * np.cos(t)), np.ascontiguousarray(r * np.sin(t))


def _near(rng, U, V, n):
    """Points on the polyline (vertices, along chords) and off it by 1e-16 .. 1e-4, in (u, v)."""
    k = rng.integers(0, U.size - 1, n)
    t = rng.uniform(0, 1, n)
    t[: n // 4] = 0.0                                    # the vertices themselves
    u, v = U[k] + t * (U[k + 1] - U[k]), V[k] + t * (V[k + 1] - V[k])
    off = 10.0 ** rng.uniform(-16, -4, (2, n)) * rng.choice([-1, 0, 1], (2, n))
    return np.concatenate([u, u + off[0]]), np.concatenate([v, v + off[1]])


def _xz(rng, U, V, n_random=300_000, n_near=200_000):
    u, v = _near(rng, U, V, n_near)
    r = rng.uniform(-1.1, 1.1, (2, n_random))
    u, v = np.concatenate([u, r[0]]), np.concatenate([v, r[1]])
    return np.ascontiguousarray((u + v) / SQ2), np.ascontiguousarray((u - v) / SQ2)


def _check_curve(ub, vb, rng):
    g, c0, ih = barrier_lookup(ub, vb)
    assert (g == 0).mean() > 0.3 and (g == 1).mean() > 0.3 and (g == -1).mean() < 0.1
    X, Z = _xz(rng, ub, vb)
    fast = _bar_fast(X, Z, ub, vb, g, c0, ih)
    exact = _bar_exact(X, Z, ub, vb)
    np.testing.assert_array_equal(fast, exact)
    np.testing.assert_array_equal(_bar_fast(X, Z, ub, vb, *no_lookup()), exact)
    fs, fd = ((X + Z - c0) * ih).astype(int), ((X - Z - c0) * ih).astype(int)
    hit = g[np.clip(fs, 0, g.shape[0] - 1), np.clip(fd, 0, g.shape[0] - 1)]
    assert {-1, 0, 1} <= set(np.unique(hit))             # both labels and the fallback used
    u, v = (X + Z) / SQ2, (X - Z) / SQ2
    ref = np.where((u >= ub[0]) & (u <= ub[-1]), np.interp(u, ub, vb), 0.0)
    indep = np.where(v > ref, 0, 1)
    far = np.abs(v - ref) > 1e-9
    assert far.mean() > 0.4
    np.testing.assert_array_equal(fast[far], indep[far])


def _check_polygon(pu, pv, rng):
    from matplotlib.path import Path

    pb, pe, v0, dv = polygon_bands(pu, pv)
    lc, c0, ih = polygon_lookup(pu, pv, pb, pe, v0, dv)
    assert (lc == -1).mean() < 0.2 and (lc == 0).mean() > 0.1 and (lc == 1).mean() > 0.05
    U, V = np.r_[pu, pu[0]], np.r_[pv, pv[0]]
    X, Z = _xz(rng, U, V)
    fast = _cap_fast(X, Z, pu, pv, pb, pe, v0, dv, lc, c0, ih)
    exact = _cap_exact(X, Z, pu, pv, pb, pe, v0, dv)
    np.testing.assert_array_equal(fast, exact)
    g0, c00, ih0 = no_lookup()
    np.testing.assert_array_equal(_cap_fast(X, Z, pu, pv, pb, pe, v0, dv, g0, c00, ih0), exact)
    u, v = (X + Z) / SQ2, (X - Z) / SQ2
    ref = Path(np.stack([pu, pv], 1)).contains_points(np.stack([u, v], 1)).astype(int)
    bad = np.flatnonzero(fast != ref)
    # every disagreement with matplotlib lies within 1e-9 of an edge
    P, Q = np.stack([U[:-1], V[:-1]], 1), np.stack([U[1:], V[1:]], 1)
    for i in bad:
        x = np.array([u[i], v[i]])
        d = Q - P
        t = np.clip(((x - P) * d).sum(1) / (d * d).sum(1), 0, 1)
        assert np.min(np.hypot(*(P + t[:, None] * d - x).T)) < 1e-9
    assert bad.size < 0.05 * fast.size


def test_the_barrier_lookup_changes_no_label(real):
    rng = np.random.default_rng(26)
    _check_curve(real[0], real[1], rng)
    _check_curve(*_synthetic_curve(rng), rng)


def test_the_polygon_lookup_changes_no_label(real):
    rng = np.random.default_rng(27)
    _check_polygon(real[2], real[3], rng)
    _check_polygon(*_synthetic_polygon(rng), rng)


@pytest.mark.parametrize("partition,layer", [("barrier", True), ("tangle", True),
                                             ("tangle", False)])
def test_transport_with_and_without_the_grids_bit_for_bit(partition, layer):
    kw = dict(periods=30, spacing=0.02, layer=layer, bins=16)
    a = transport(EPS, math.pi, math.pi, 0.62, partition, **kw)
    b = transport(EPS, math.pi, math.pi, 0.62, partition, lookup_grid=False, **kw)
    for f in ("area", "exchange", "flux", "residence", "mean_residence", "escaped", "same"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert a.failed == b.failed == 0
