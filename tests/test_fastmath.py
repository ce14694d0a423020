"""The inline polynomial sin/cos/atan2 (model/fastmath.py) and the fast exact-map kernels.

* ulp error of ``sincos`` and ``atan2_xpos`` against mpmath (random and edge arguments)
  and against ``math.*`` on 1e6 dense arguments (mpmath decides wherever the two differ);
* the fast kernels against the C-library kernels (``*_libm``) they replace: one
  rotation, one period (forward and inverse) on 1e5 random points plus every seam, for
  theta in {0, 1e-12, eps pi, (1 + eps) pi, 2 pi, 50 pi}; no NaN, no point leaving
  the domain; blocked/vectorised kernels identical bit for bit to the scalar map;
* both against the 50-digit closed forms of tests/naive_mp.py: no loss of accuracy.

Tolerances.  One rotation differs from the libm one only through the last-ulp
differences of atan2/sin/cos; they move the phase by a few ulp of ``|theta| + T``
(the period T carries them once per circuit) and the point by that times its speed
(at most ``1/eps`` in the layer): :func:`tol_rotation`.  A period is two rotations,
and the second one can amplify a 1-ulp difference of its input without bound near its
seams (stagnation point: ``A = sqrt`` of a cancelling difference; wall: ``sqrt(D)``;
poles) - a property of the map, not of the arithmetic, present in the libm kernel
itself.  The period test therefore splits the difference exactly (triangle
inequality) into the fast-vs-libm difference of the second rotation on the same input
(bounded by :func:`tol_rotation`) and the libm map's own response to the difference
of the first rotation, which it measures with the libm kernel.
"""

from __future__ import annotations

import math

import mpmath as mp
import numba
import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy.model import exact
from tumblerstudy.model import fastmath as fm

import reference_libm as libm
from naive import random_half_ball
from naive_mp import mp_period_map
from naive_mp import seam_points as mp_seam_points
from test_model_extremes import seam_points

ULP_MAX = {"sin": 1.0, "cos": 1.0, "atan2_xpos": 1.0}  # asserted; measured values in fastmath


# --- vector wrappers ------------------------------------------------------------------

@numba.njit  # not cached: numba would not see edits of fastmath.py
def _sincos_vec(x, s, c):
    for i in range(x.size):
        s[i], c[i] = fm.sincos(x[i])


@numba.njit
def _atan2_vec(y, x, out):
    for i in range(x.size):
        out[i] = fm.atan2_xpos(y[i], x[i])


def sincos(x):
    x = np.ascontiguousarray(x, dtype=np.float64)
    s = np.empty_like(x)
    c = np.empty_like(x)
    _sincos_vec(x, s, c)
    return s, c


def atan2(y, x):
    y, x = np.broadcast_arrays(np.asarray(y, dtype=np.float64), np.asarray(x, dtype=np.float64))
    y = np.ascontiguousarray(y)
    x = np.ascontiguousarray(x)
    out = np.empty_like(x)
    _atan2_vec(y, x, out)
    return out


def ulp_errors(got, exact_fn, args):
    """``|got - exact| / ulp(exact)`` with the exact value from mpmath (30 digits)."""
    err = np.empty(len(got))
    with mp.workdps(30):
        for i, g in enumerate(got):
            r = exact_fn(*(mp.mpf(float(a[i])) for a in args))
            rf = float(r)
            u = math.ulp(rf) if rf != 0 else math.ulp(0.0)
            err[i] = float(abs(mp.mpf(float(g)) - r)) / u
    return err


def dense_ulp_max(got, libm, exact_fn, args):
    """Max ulp error of ``got`` on a dense set: where it equals the C library's value
    its error is the library's (checked on a sample), elsewhere mpmath decides."""
    diff = np.flatnonzero(got != libm)
    err = ulp_errors(got[diff], exact_fn, [a[diff] for a in args]) if diff.size else np.zeros(1)
    same = np.flatnonzero(got == libm)[:: max(1, (got == libm).sum() // 2000)]
    err_same = ulp_errors(got[same], exact_fn, [a[same] for a in args])
    return max(err.max(), err_same.max()), diff.size / got.size


# --- sin / cos ------------------------------------------------------------------------

SC_EDGES = np.array([
    0.0, -0.0, 5e-324, -5e-324, 1e-300, 1e-200, 1e-20, 1e-8, 1e-4,
    math.pi / 4, np.nextafter(math.pi / 4, 0), np.nextafter(math.pi / 4, 4),
    math.pi / 2, np.nextafter(math.pi / 2, 0), np.nextafter(math.pi / 2, 4),
    math.pi / 2 - 1e-8, math.pi / 2 - 1e-12, math.pi / 2 + 1e-12, 1.0, 2.0, 2.35,
    0.5 / fm.TWO_OVER_PI, np.nextafter(0.5 / fm.TWO_OVER_PI, 0), np.nextafter(0.5 / fm.TWO_OVER_PI, 4),
])
SC_EDGES = np.concatenate([SC_EDGES, -SC_EDGES])


def test_sincos_ulp_against_mpmath():
    rng = np.random.default_rng(11)
    x = np.concatenate([rng.uniform(-2.35, 2.35, 15000),
                        np.exp(rng.uniform(-40, 0.8, 3000)) * rng.choice([-1, 1], 3000),
                        SC_EDGES])
    s, c = sincos(x)
    es = ulp_errors(s, mp.sin, [x])
    ec = ulp_errors(c, mp.cos, [x])
    assert es.max() <= ULP_MAX["sin"], (es.max(), x[es.argmax()])
    assert ec.max() <= ULP_MAX["cos"], (ec.max(), x[ec.argmax()])


def test_sincos_dense_against_math():
    x = np.linspace(-2.35, 2.35, 1_000_001)
    s, c = sincos(x)
    s_ref = np.array([math.sin(v) for v in x])
    c_ref = np.array([math.cos(v) for v in x])
    es, fs = dense_ulp_max(s, s_ref, mp.sin, [x])
    ec, fc = dense_ulp_max(c, c_ref, mp.cos, [x])
    assert es <= ULP_MAX["sin"] and ec <= ULP_MAX["cos"], (es, ec)
    assert fs < 0.05 and fc < 0.05  # differs from the C library in < 5 % of the cases


def test_sincos_signs_and_range():
    s, c = sincos(SC_EDGES)
    assert (np.abs(s) <= 1).all() and (np.abs(c) <= 1).all()
    assert math.copysign(1, s[1]) == -1 and s[0] == 0 and c[0] == 1  # sin(-0) = -0
    x = np.linspace(-math.pi / 2, math.pi / 2, 100001)
    x[0], x[-1] = -math.pi / 2, math.pi / 2
    s, c = sincos(x)
    assert (c > 0).all()  # cos > 0 on the doubles of [-pi/2, pi/2]: the bulk y = -rho cos <= 0
    assert (np.sign(s) == np.sign(x)).all()
    assert np.isnan(sincos(np.array([np.nan]))[0]).all()


# --- atan2 ----------------------------------------------------------------------------

def _atan2_args(rng):
    n = 10000
    y = np.concatenate([rng.uniform(-1, 1, n), rng.standard_normal(n) * np.exp(rng.uniform(-40, 40, n))])
    x = np.concatenate([rng.uniform(0, 1, n), np.abs(rng.standard_normal(n)) * np.exp(rng.uniform(-40, 40, n))])
    # octant thresholds and their neighbours, exact diagonals, axes, signed zeros
    xs = rng.uniform(0.1, 10, 200)
    ey, ex = [], []
    for k in (fm.TAN_PI8, fm.TAN_3PI8, 1.0):
        for d in (-2, -1, 0, 1, 2):
            ey.append(xs * k * (1 + d * 2.0 ** -52))
            ex.append(xs)
    special = np.array([[0.0, 0.0], [-0.0, 0.0], [0.0, 1.0], [-0.0, 1.0], [1.0, 0.0], [-1.0, 0.0],
                        [5e-324, 1.0], [1.0, 5e-324], [1e-300, 1e300], [1e300, 1e-300], [1.0, 1.0],
                        [-1.0, 1.0], [1e-20, 1e-20], [3.0, 4.0], [-4.0, 3.0]])
    y = np.concatenate([y, *ey, special[:, 0]])
    x = np.concatenate([x, *ex, special[:, 1]])
    return y, x


def test_atan2_ulp_against_mpmath():
    y, x = _atan2_args(np.random.default_rng(12))
    got = atan2(y, x)
    err = ulp_errors(got, mp.atan2, [y, x])
    assert err.max() <= ULP_MAX["atan2_xpos"], (err.max(), y[err.argmax()], x[err.argmax()])


def test_atan2_dense_against_math():
    rng = np.random.default_rng(13)
    y = rng.uniform(-1, 1, 1_000_000)
    x = rng.uniform(0, 1, 1_000_000)
    got = atan2(y, x)
    ref = np.array([math.atan2(a, b) for a, b in zip(y, x)])
    e, frac = dense_ulp_max(got, ref, mp.atan2, [y, x])
    assert e <= ULP_MAX["atan2_xpos"] and frac < 0.02, (e, frac)


def test_atan2_special_values():
    def a2(y, x):
        return float(atan2(np.array([y]), np.array([x]))[0])

    assert a2(0.0, 0.0) == 0.0 and math.copysign(1, a2(0.0, 0.0)) == 1
    assert a2(-0.0, 1.0) == 0.0 and math.copysign(1, a2(-0.0, 1.0)) == -1
    assert a2(1.0, 0.0) == math.pi / 2 and a2(-1.0, 0.0) == -math.pi / 2
    assert a2(1.0, -0.0) == math.pi / 2
    assert a2(1.0, math.inf) == 0.0 and a2(math.inf, 1.0) == math.pi / 2
    assert a2(1.0, 1.0) == math.pi / 4 and a2(1e300, 1e300) == math.pi / 4
    assert math.isnan(a2(math.nan, 1.0)) and math.isnan(a2(1.0, math.nan))
    assert math.isnan(a2(math.nan, 0.0))
    v = atan2(np.linspace(-5, 5, 1001), np.ones(1001))
    assert (np.diff(v) >= 0).all() and (np.abs(v) <= math.pi / 2).all()  # monotone, in range


# --- kernels: fast against libm -------------------------------------------------------

EPS_PAIRS = [(0.15, 0.165), (1e-3, 0.5), (0.9, 0.9)]


def thetas(eps):
    return [0.0, 1e-12, eps * math.pi, (1 + eps) * math.pi, 2 * math.pi, 50 * math.pi]


def tol_rotation(theta, eps):
    """Fast-vs-libm bound of one rotation: a few ulp of phase of ``|theta| + 2 pi``
    (the period's last-ulp difference counted once per circuit) times the speed
    ``<= 1/eps``, and at least 1e-13."""
    return max(1e-13, 4 * 2.0 ** -52 * (abs(theta) + 2 * math.pi) / eps)


@pytest.fixture(scope="module")
def points():
    rng = np.random.default_rng(2026)
    sets = {"random": random_half_ball(rng, 100_000)}
    for eps in sorted({e for pair in EPS_PAIRS for e in pair}):
        sets[f"seams {eps}"] = seam_points(eps)
        for cat, p in mp_seam_points(eps, rng, n_random=0, n_seam=100).items():
            sets[f"{cat} {eps}"] = p
    return np.ascontiguousarray(np.vstack(list(sets.values())))


@numba.njit(cache=True)
def _single_axis_libm(pts, eps, theta, axis, out):
    for i in range(pts.shape[0]):
        x, y, z = pts[i, 0], pts[i, 1], pts[i, 2]
        if axis == 0:
            x, y = libm.advance_libm(x, y, z, eps, theta)
        else:
            z, y = libm.advance_libm(z, y, x, eps, theta)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


def _rot(pts, eps, theta, axis, libm=False):
    out = np.empty_like(pts)
    (_single_axis_libm if libm else exact.single_axis_kernel)(pts, eps, theta, axis, out)
    return out


def _check_domain(out):
    assert np.isfinite(out).all()
    assert (out[:, 1] <= 0).all()
    assert (np.einsum("ij,ij->i", out, out) <= (1 + 1e-12) ** 2).all()


@pytest.mark.parametrize("eps", [1e-6, 1e-3, 0.15, 0.5, 0.9])
def test_one_rotation_matches_libm(points, eps):
    for th in thetas(eps):
        for theta in (th, -th):
            for axis in (0, 1):
                f = _rot(points, eps, theta, axis)
                l_ = _rot(points, eps, theta, axis, libm=True)
                _check_domain(f)
                d = np.abs(f - l_).max()
                assert d <= tol_rotation(theta, eps), (eps, theta, axis, d)
                if theta == 0:
                    assert np.array_equal(f, points)


def theta_pairs(eps_z, eps_x):
    """(theta_z, theta_x): the six angles pairwise in order, and the cross pairs that
    mix a small, an eps-specific and a many-circuit angle."""
    tz, tx = thetas(eps_z), thetas(eps_x)
    pairs = list(zip(tz, tx))
    pairs += [(tz[0], tx[5]), (tz[5], tx[0]), (tz[2], tx[3]), (tz[3], tx[4]), (tz[1], tx[5]),
              (tz[5], tx[2])]
    return pairs


@pytest.mark.parametrize("eps_z, eps_x", EPS_PAIRS)
def test_one_period_matches_libm(points, eps_z, eps_x):
    for tz, tx in theta_pairs(eps_z, eps_x):
        for n in (1, -1):
            f = np.empty_like(points)
            l_ = np.empty_like(points)
            exact.iterate_kernel(points, eps_z, eps_x, tz, tx, n, f)
            libm.iterate_kernel_libm(points, eps_z, eps_x, tz, tx, n, l_)
            _check_domain(f)
            d = np.abs(f - l_).max(axis=1)
            if max(tz, tx) <= 2 * math.pi:
                # the bound of the brief holds for all but the seam-amplified few
                assert (d <= 1e-13).mean() >= 0.999, (tz, tx, n)
            # split into the two rotations (first: e1, t1 about a1; then e2, t2 about a2)
            (e1, t1, a1), (e2, t2, a2) = (((eps_z, tz, 0), (eps_x, tx, 1)) if n > 0 else
                                          ((eps_x, -tx, 1), (eps_z, -tz, 0)))
            mf = _rot(points, e1, t1, a1)
            ml = _rot(points, e1, t1, a1, libm=True)
            assert np.array_equal(_rot(mf, e2, t2, a2), f)  # the kernel is the two rotations
            assert np.abs(mf - ml).max() <= tol_rotation(t1, e1)
            # |f - l| <= |R2(mf) - R2_libm(mf)| + |R2_libm(mf) - R2_libm(ml)|: the first
            # is one rotation's last-ulp difference, the second the map's own response
            # (libm arithmetic) to the first rotation's difference
            cond = np.abs(_rot(mf, e2, t2, a2, libm=True) - l_).max(axis=1)
            excess = d - cond
            assert excess.max() <= tol_rotation(t2, e2), (tz, tx, n, excess.max())


def test_blocked_kernels_equal_the_scalar_map(points):
    p = (0.15, 0.165, math.pi, 2.0)
    sub = points[::37].copy()
    it = np.empty_like(sub)
    exact.iterate_kernel(sub, *p, 3, it)
    orb = ts.orbit(sub, p, 3)                        # the driver (every method's loop)
    par = ts.iterate(sub, p, 3, parallel=True)
    sc = sub.copy()
    for i in range(sc.shape[0]):
        x, y, z = sc[i]
        for _ in range(3):
            x, y, z = exact.period_map(x, y, z, *p)
        sc[i] = x, y, z
    assert np.array_equal(it, sc) and np.array_equal(orb[:, 3], sc) and np.array_equal(par, sc)
    back = np.empty_like(sub)
    exact.iterate_kernel(it, *p, -3, back)
    x, y, z = it[5]
    for _ in range(3):
        x, y, z = exact.inverse_period_map(x, y, z, *p)
    assert np.array_equal(back[5], [x, y, z])
    # streamline_state/position compose to advance, bit for bit
    for x, y, z in sub[:200]:
        A, D, L2, s, T, lay = exact.streamline_state(x, y, z, 0.15)
        s2 = (s + 1.3) - T * math.floor((s + 1.3) / T)
        s2 = 0.0 if s2 >= T else s2
        if L2 > 0:
            assert exact.position(A, D, 0.15, s2) == exact.advance(x, y, z, 0.15, 1.3)


def test_no_accuracy_lost_against_mpmath():
    """Both kernels against the 50-digit closed forms (naive_mp): the fast one's error
    is the libm one's, up to the last-ulp differences of one rotation."""
    rng = np.random.default_rng(7)
    for (ez, ex), (tz, tx) in [((0.15, 0.165), (math.pi, math.pi)),
                               ((0.15, 0.165), (0.15 * math.pi, 2 * math.pi)),
                               ((0.5, 0.9), (50 * math.pi, 1e-12))]:
        pts = np.vstack(list(mp_seam_points(ez, rng, n_random=60, n_seam=8).values()))
        ef, el = [], []
        for p in pts:
            ref = np.array([float(v) for v in mp_period_map(*p, ez, ex, tz, tx, dps=40)])
            ef.append(np.abs(np.array(exact.period_map(*p, ez, ex, tz, tx)) - ref).max())
            el.append(np.abs(np.array(libm.period_map_libm(*p, ez, ex, tz, tx)) - ref).max())
        ef, el = np.array(ef), np.array(el)
        tol = tol_rotation(max(tz, tx), min(ez, ex))
        assert ef.max() <= 2 * el.max() + tol
        assert np.median(ef) <= 2 * np.median(el) + 1e-15
