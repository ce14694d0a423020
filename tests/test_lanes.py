"""The lane driver against a plain Python loop over the scalar map (independent slow reference).

Every tracer output's numbers through :mod:`tumblerstudy.model.driver` must be those of
``period_map`` applied tracer by tracer, period by period, from Python, with the
statistics computed here by numpy from the stored radii (not by the streamed updates).
The grids mix rows in one block (3 rows x 90 tracers = 270 > BLOCK = 256 lanes) so a
block boundary falls inside a row.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tumblerstudy.model.exact import BLOCK, period_map, streamline_state
from tumblerstudy.scenes import escape, poincare

P = np.array([[0.15, 0.165, math.pi, math.pi, 0.9],
              [0.10, 0.12, 2.0, 2.5, 0.8],
              [0.20, 0.18, 1.0, 1.3, 0.7]])
NT, NP = 90, 40
assert P.shape[0] * NT > BLOCK


def bulk_radius_ref(x, y, z, ez):
    """Bulk radius of the z streamline through (x, y, z), from the paper's definitions:
    |X| in the bulk; in the layer the radius the streamline has in the bulk,
    sqrt(1 - (1 - eps^2) D) with D = L^2 - A^2 (Appendix A)."""
    A, D, L2, s, T, lay = streamline_state(x, y, z, ez)
    if lay:
        return math.sqrt(max(0.0, 1.0 - (1.0 - ez * ez) * D))
    return math.sqrt(x * x + y * y + z * z)


def plain_orbits(P, seeds_of_row, nper):
    """positions (rows, tracers, nper + 1, 3) and bulk radii (rows, tracers, nper + 1)."""
    pos, rad = [], []
    for j, row in enumerate(P):
        ez, ex, tz, tx = row[:4]
        pj, rj = [], []
        for s in seeds_of_row(j):
            x, y, z = (float(c) for c in s)
            tp, tr = [(x, y, z)], [bulk_radius_ref(x, y, z, ez)]
            for _ in range(nper):
                x, y, z = period_map(x, y, z, ez, ex, tz, tx)
                tp.append((x, y, z))
                tr.append(bulk_radius_ref(x, y, z, ez))
            pj.append(tp)
            rj.append(tr)
        pos.append(pj)
        rad.append(rj)
    return np.array(pos), np.array(rad)


def transect(j, n=NT):
    out = np.empty((n, 3))
    escape.seed_points(P[j, 4], max(P[j, 0], P[j, 1]), n, 0, out)
    return out


@pytest.fixture(scope="module")
def reference():
    return plain_orbits(P, transect, NP)


def test_poincare_lanes_equal_plain_loop(reference):
    pos, rad = reference
    knobs = dict(tracers=NT, periods=NP, every=3, first=1, seeding="transect", points=[])
    store = poincare.stored_periods(knobs)
    out, r = poincare.poincare_points(P, knobs)
    np.testing.assert_array_equal(out, pos[:, :, store])
    np.testing.assert_array_equal(r, rad[:, :, store])


def test_poincare_lanes_points_and_degenerate_section():
    pts = [[0.1, -0.2, 0.3], [0.0, 0.0, 1.0], [0.5, -0.1, 0.0], [0.0, -1.0, 0.0]]
    knobs = dict(tracers=1, periods=7, every=1, first=0, seeding="points", points=pts)
    out, r = poincare.poincare_points(P, knobs)
    pos, rad = plain_orbits(P, lambda j: np.array(pts), 7)
    np.testing.assert_array_equal(out, pos)
    np.testing.assert_array_equal(r, rad)


def test_escape_lanes_equal_plain_loop(reference):
    pos, rad = reference
    w, band, lags = 7, 0.004, 12
    res = escape._raw_statistics(P, NT, NP, "transect", w, band, lags, None)
    d = rad - rad[:, :, :1]                                   # r_n - r_0, (rows, tracers, n)
    n = np.arange(NP + 1, dtype=float)
    for j in range(P.shape[0]):
        slope = np.polyfit(n, d[j].T, 1)[0]
        np.testing.assert_allclose(res["slope"][j], slope, rtol=1e-8, atol=1e-15)
        np.testing.assert_array_equal(res["maxdev"][j], np.abs(d[j]).max(axis=1))
        # mean squared change at lags 1..lags
        np.testing.assert_allclose(res["msd"][j], (d[j, :, 1:lags + 1] ** 2).mean(axis=0),
                                   rtol=1e-12, atol=0)
        # first passage out of |r - rbar| <= band
        out = np.abs(rad[j] - P[j, 4]) > band
        fpt = np.where(out.any(axis=1), out.argmax(axis=1), -1)
        np.testing.assert_array_equal(res["fpt"][j], fpt)
        # window changes: the histogram's median against the exact median
        win = np.abs(np.diff(rad[j][:, ::w], axis=1)).ravel()
        assert res["hist"][j].sum() == win.size
        med, _ = escape.window_rate(res["hist"][j], w)
        assert med == pytest.approx(np.median(win) / w, rel=0.025)


def test_escape_method_lanes():
    """Every method on the one driver loop: with the exact method's record the numbers of the
    default path bit for bit; with dopri5 at tight tolerances the same tracers within the
    integration error."""
    from tumblerstudy.model.integrators import get_method
    from tumblerstudy.protocol import param_record

    a = escape._raw_statistics(P, 9, 25, "uniform", 5, 0.01, 10, None)
    m = P.shape[0] * 9
    flat = [np.empty(m) for _ in range(4)]
    hist = np.zeros((3, escape.NBINS), dtype=np.int64)
    msd = np.zeros((3, 10))
    status = np.zeros(m, dtype=np.int8)
    R = param_record(*P[:, :4].T)
    escape.escape_run(get_method("exact").kernel, R, P, 9, 25, 1, 5, 0.01, *flat, hist, msd,
                      status)
    for k, v in zip(("slope", "stderr", "maxdev", "fpt"), flat):
        np.testing.assert_array_equal(a[k].ravel(), v)
    np.testing.assert_array_equal(a["hist"], hist)
    np.testing.assert_array_equal(a["msd"], msd / 9)
    assert not status.any()
    ex = escape._raw_statistics(P[:1], 3, 4, "transect", 2, 0.01, 3, None)
    dp = escape._raw_statistics(P[:1], 3, 4, "transect", 2, 0.01, 3,
                                {"kind": "dopri5", "rtol": 1e-10, "atol": 1e-12})
    np.testing.assert_allclose(dp["maxdev"], ex["maxdev"], atol=1e-6)
    np.testing.assert_allclose(dp["msd"], ex["msd"], atol=1e-8)


def test_lane_bulk_radius_equals_the_advance_radius_bit_for_bit():
    """bulk_radius_bf (stepper.block_radius) computes the radius without the advance (cold
    compile); it must be the rb of advance_rb exactly, in float64 and in float32 (exact32's
    lanes took it from the advance before), including the seams: the layer interface, the
    wall, the free surface and the poles |b| = 1."""
    from tumblerstudy.model import exact
    from tumblerstudy.model.closed_form import bulk_radius_bf

    rng = np.random.default_rng(11)
    n = 4000
    b = rng.uniform(-1, 1, n)
    b[:8] = [1.0, -1.0, 0.0, 0.5, 1 - 1e-16, -1 + 1e-16, 0.3, 0.9]
    L = np.sqrt((1 - b) * (1 + b))
    a = L * rng.uniform(-1, 1, n)
    eps = rng.choice([0.05, 0.15, 0.3], n)
    y = -L * rng.uniform(0, 1, n)
    k = n // 4                                   # on the layer interface y = -delta
    y[k:2 * k] = -eps[k:2 * k] * np.sqrt(np.maximum(L[k:2 * k] ** 2 - a[k:2 * k] ** 2, 0))
    y[2 * k:2 * k + 50] = 0.0                    # free surface
    a[2 * k + 50:2 * k + 100] = L[2 * k + 50:2 * k + 100]   # wall of the section
    for f in (np.float64, np.float32):
        args = [f(v) for v in (a, y, b, eps)]
        br = np.array([bulk_radius_bf(*(v[i] for v in args)) for i in range(n)])
        ref = np.array([exact._advance_rb(*(v[i] for v in args), f(0.0))[2] for i in range(n)])
        assert np.array_equal(br, br.astype(f))         # a float32 result (numba returns floats)
        np.testing.assert_array_equal(br, ref)
