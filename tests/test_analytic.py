"""Tests of tumblerstudy.analytic against the paper and against the exact map.

References used (never the implementation checked against itself):

* numbers printed in the paper (sqrt(c) = 0.5449... in Fig. psecs_dsnbf's caption,
  c = eps^2 and c = 1 at the extrema of section 4.4 / Appendix B);
* the paper's formulas written literally here (the tan form of Eq. c_bowls, Eq.
  y0_p1_fl), compared with the well-conditioned forms of the implementation;
* the exact map of ``tumblerstudy.model`` (streamline periods, single rotations,
  the period map, FD Jacobians, bulk-radius actions), which shares no code with
  ``tumblerstudy.analytic``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy import analytic as an
from tumblerstudy.model import in_layer, jacobian, layer_depth, streamline_phase

PI = math.pi
RNG_SEED = 20140101


def tan_form_c(eps, theta):
    """Eq. c_bowls exactly as printed: eps^2 (1 + tan^2 phi) / (1 + eps^2 tan^2 phi)."""
    t2 = np.tan(0.5 * (theta - eps * PI)) ** 2
    return eps ** 2 * (1 + t2) / (1 + eps ** 2 * t2)


def tan_form_d(eps, theta):
    t2 = np.tan(0.5 * (theta - eps * PI)) ** 2
    return 1 - np.sqrt(eps ** 2 * t2 / (1 + eps ** 2 * t2))


def paper_y0(eps, theta, z):
    """Eq. y0_p1_fl with the minus sign, literally."""
    t2 = np.tan(0.5 * (theta - eps * PI)) ** 2
    L = np.sqrt(1 - z ** 2)
    return -eps * L * (1 - np.sqrt(eps ** 2 * t2 / (1 + eps ** 2 * t2)))


def proto(eps, tz, tx, eps_x=None):
    return ts.Protocol(eps, eps if eps_x is None else eps_x, tz, tx)


# ============================================================================ bowls
def test_bowl_depth_fig_psecs_dsnbf():
    # Fig. psecs_dsnbf caption: sqrt(c1) = 0.5449... for theta = pi, eps = 0.15
    v = an.bowl_depth(0.15, PI)
    assert math.floor(v * 1e4) == 5449
    assert an.bowl_valid(0.15, PI)


@pytest.mark.parametrize("eps", [1e-3, 0.05, 0.15, 0.3, 0.5, 0.9])
def test_c_at_extrema_section_4_4(eps):
    assert an.c(eps, eps * PI) == pytest.approx(eps ** 2, rel=1e-15)
    assert an.c(eps, (1 + eps) * PI) == pytest.approx(1.0, rel=1e-15)
    assert an.optimal_theta(eps) == pytest.approx(eps * PI)
    assert an.worst_theta(eps) == pytest.approx((1 + eps) * PI)
    assert an.c(eps, an.optimal_theta(eps, n=2)) == pytest.approx(eps ** 2, rel=1e-12)
    assert an.c(eps, an.worst_theta(eps, m=1)) == pytest.approx(1.0, rel=1e-12)
    assert an.bowl_depth_below_layer(eps, eps * PI) == pytest.approx(0.0, abs=1e-15)
    # d = 1 at the optimum: y0 = -eps L, the stagnation point (0, -eps L) on the interface
    assert an.d(eps, eps * PI) == pytest.approx(1.0)
    assert an.cap_y0(eps, eps * PI, 0.3) == pytest.approx(-eps * math.sqrt(1 - 0.09))
    assert an.d(eps, (1 + eps) * PI) == pytest.approx(0.0, abs=1e-15)  # y0 = 0: free surface
    assert an.one_minus_c(eps, (1 + eps) * PI) == pytest.approx(0.0, abs=1e-20)


def test_tan_form_agrees_where_finite():
    eps = np.array([0.01, 0.1, 0.15, 0.3, 0.5, 0.8])[:, None]
    theta = np.linspace(0.0, 6 * PI, 2001)[None, :]
    tanphi = np.abs(np.tan(0.5 * (theta - eps * PI)))
    ok = tanphi < 1e4
    np.testing.assert_allclose(an.c(eps, theta)[ok], tan_form_c(eps, theta)[ok], rtol=1e-10)
    np.testing.assert_allclose(an.d(eps, theta)[ok], tan_form_d(eps, theta)[ok], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(an.phi(eps, theta), 0.5 * (theta - eps * PI), rtol=1e-15)
    # 1 - c without cancellation
    np.testing.assert_allclose(an.one_minus_c(eps, theta)[ok], 1 - tan_form_c(eps, theta)[ok],
                               rtol=1e-6, atol=1e-12)
    # range eps^2 <= c <= 1, 0 <= d <= 1 for all theta, and 2 pi periodicity
    cc = an.c(eps, theta)
    assert np.all(cc >= eps ** 2 * (1 - 1e-15)) and np.all(cc <= 1 + 1e-15)
    dd = an.d(eps, theta)
    assert np.all(dd >= -1e-15) and np.all(dd <= 1 + 1e-15)
    np.testing.assert_allclose(an.c(eps, theta + 2 * PI), cc, rtol=1e-12)


def test_appendix_b_extrema_by_scan():
    # Appendix B: c decreases on [0, eps pi), increases on (eps pi, (1+eps) pi),
    # decreases on ((1+eps) pi, 2 pi]; min eps^2 at eps pi, max 1 at (1+eps) pi.
    for eps in (0.05, 0.15, 0.3, 0.5):
        th = np.linspace(0.0, 2 * PI, 20001)
        cc = an.c(eps, th)
        h = th[1] - th[0]
        assert abs(th[np.argmin(cc)] - eps * PI) <= h
        assert abs(th[np.argmax(cc)] - (1 + eps) * PI) <= h
        assert cc.min() >= eps ** 2 and an.c(eps, eps * PI) <= cc.min()
        assert cc.max() <= 1.0 and an.c(eps, (1 + eps) * PI) >= cc.max()
        dc = np.diff(cc)
        mid = 0.5 * (th[1:] + th[:-1])
        assert np.all(dc[mid < eps * PI] < 0)
        assert np.all(dc[(mid > eps * PI) & (mid < (1 + eps) * PI)] > 0)
        assert np.all(dc[mid > (1 + eps) * PI] < 0)


def test_appendix_b_verdicts_match_direct_comparison():
    rng = np.random.default_rng(RNG_SEED)
    eps = rng.uniform(0.02, 0.5, 20000)
    tz, tx = rng.uniform(0, 2 * PI, (2, 20000))
    r = an.c1_less_than_c3_case(eps, tz, tx)
    c1, c3 = tan_form_c(eps, tz), tan_form_c(eps, tx)
    clear = np.abs(c1 - c3) > 1e-9
    det = r.determined & clear
    assert det.sum() > 5000
    np.testing.assert_array_equal(r.verdict[det], (c1 <= c3)[det])
    np.testing.assert_array_equal(r.direct[clear], (c1 <= c3)[clear])
    # straddling cases are undetermined by the paper and really go both ways
    und = ~r.determined & clear
    assert (c1 < c3)[und].any() and (c1 > c3)[und].any()
    # smow08 Appendix D's "theta_z > theta_x => c1 > c3" fails (section 4.2, App. B)
    r = an.c1_less_than_c3_case(0.15, 1.9 * PI, PI)
    assert r.direct and not r.determined and r.c1 < r.c3
    # equal angles: c1 = c3, "c1 <= c3" verdict
    r = an.c1_less_than_c3_case(0.15, 0.7 * PI, 0.7 * PI)
    assert r.determined and r.verdict and r.direct


# --------------------------------------------------------------- bowls vs the map
def _bowl_points(eps, cc, n, rng, margin=1e-6):
    """Bulk points of the bowl x^2 + y^2 + c z^2 = c (Eq. sigma_1) for the z rotation."""
    z = rng.uniform(-0.95, 0.95, n)
    L = np.sqrt(1 - z ** 2)
    rho = np.sqrt(cc) * L
    ang = rng.uniform(-PI / 2, PI / 2, n)
    x, y = rho * np.sin(ang), -rho * np.cos(ang)
    pts = np.column_stack([x, y, z])
    bulk = y < -eps * np.sqrt(np.clip(L ** 2 - x ** 2, 0, None)) - margin
    return pts[bulk]


@pytest.mark.parametrize("eps,theta", [(0.15, PI), (0.15, 0.3 * PI), (0.15, 1.1 * PI),
                                       (0.1, 0.5 * PI), (0.3, 0.9 * PI), (0.45, 1.3 * PI)])
def test_bowl_is_period_theta_and_fixed_by_rotation(eps, theta):
    assert an.bowl_valid(eps, theta)
    rng = np.random.default_rng(RNG_SEED)
    pts = _bowl_points(eps, an.c(eps, theta), 400, rng)
    assert len(pts) > 50
    T = ts.streamline_period(pts, eps, "z")
    np.testing.assert_allclose(T, theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ts.rotate(pts, eps, theta, "z"), pts, rtol=0, atol=1e-12)
    # the x-rotation bowl c x^2 + y^2 + z^2 = c (Eq. sigma_2): exchange x and z
    ptx = pts[:, [2, 1, 0]]
    np.testing.assert_allclose(ts.streamline_period(ptx, eps, "x"), theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ts.rotate(ptx, eps, theta, "x"), ptx, rtol=0, atol=1e-12)
    # lowest point of the bowl: (0, -sqrt(c), 0)
    low = np.array([0.0, -an.bowl_depth(eps, theta), 0.0])
    np.testing.assert_allclose(ts.rotate(low, eps, theta, "z"), low, atol=1e-12)


@pytest.mark.parametrize("eps,theta", [(0.15, PI), (0.15, 0.3 * PI), (0.3, 0.9 * PI),
                                       (0.15, 1.15 * PI - 1e-3)])
def test_cap_points_fixed_by_rotation(eps, theta):
    z = np.linspace(-0.9, 0.9, 13)
    y0 = an.cap_y0(eps, theta, z)
    np.testing.assert_allclose(y0, paper_y0(eps, theta, z), rtol=1e-12, atol=1e-15)
    pts = np.column_stack([np.zeros_like(z), y0, z])
    assert in_layer(pts, eps, "z").all()
    np.testing.assert_allclose(ts.streamline_period(pts, eps, "z"), theta, atol=1e-12)
    np.testing.assert_allclose(ts.rotate(pts, eps, theta, "z"), pts, rtol=0, atol=1e-12)
    # the whole cap: the layer arc of the same streamlines (Eq. surf_fl_z), sampled at x != 0
    rng = np.random.default_rng(1)
    zz = rng.uniform(-0.9, 0.9, 50)
    L = np.sqrt(1 - zz ** 2)
    A = L * (1 - an.d(eps, theta))           # d = 1 - A/L
    x = A * rng.uniform(-0.95, 0.95, 50)
    y0z = an.cap_y0(eps, theta, zz)
    rhs = y0z * (eps * L + 0.5 * y0z)        # right-hand side of Eq. surf_fl_z
    dl = eps * np.sqrt(L ** 2 - x ** 2)
    y = -dl + np.sqrt(dl ** 2 + 2 * rhs)     # root in the layer of y (delta + y/2) = rhs
    cap = np.column_stack([x, y, zz])
    np.testing.assert_allclose(ts.rotate(cap, eps, theta, "z"), cap, rtol=0, atol=1e-11)


@pytest.mark.parametrize("eps,theta", [(0.15, 0.05 * PI), (0.15, 1.5 * PI), (0.3, 1.8 * PI)])
def test_invalid_bowl_is_not_fixed(eps, theta):
    # outside [eps pi, (1+eps) pi] the formula gives a bowl of some other period
    assert not an.bowl_valid(eps, theta)
    rng = np.random.default_rng(RNG_SEED)
    pts = _bowl_points(eps, an.c(eps, theta), 300, rng)
    T = ts.streamline_period(pts, eps, "z")
    assert np.all(np.abs(T - theta) > 1e-3)
    # periods are all equal (it is a bowl), but the rotation does not fix it
    assert np.ptp(T) < 1e-12
    moved = np.linalg.norm(ts.rotate(pts, eps, theta, "z") - pts, axis=1)
    assert np.all(moved > 1e-4)


def test_bowl_valid_edges():
    eps = 0.2
    assert an.bowl_valid(eps, eps * PI) and an.bowl_valid(eps, (1 + eps) * PI)
    assert not an.bowl_valid(eps, eps * PI - 1e-9)
    assert not an.bowl_valid(eps, (1 + eps) * PI + 1e-9)
    assert not an.bowl_valid(eps, (1 + eps) * PI + 2 * PI)


def test_resonant_bowls():
    eps, theta = 0.15, 3 * PI
    depths = an.resonant_bowl_depths(eps, theta, kmax=25)
    assert depths.shape == (25,)
    for k in range(1, 26):
        tk = theta / k
        inside = eps * PI <= tk <= (1 + eps) * PI
        assert np.isnan(depths[k - 1]) != inside
    rng = np.random.default_rng(3)
    for k in (3, 4, 7):
        cc = depths[k - 1] ** 2
        pts = _bowl_points(eps, cc, 200, rng)
        np.testing.assert_allclose(ts.streamline_period(pts, eps, "z"), theta / k, atol=1e-12)
        # k circuits: fixed after theta (round-off grows with the k circuits)
        np.testing.assert_allclose(ts.rotate(pts, eps, theta, "z"), pts, atol=1e-11)
    # the primary (k = 1) entry is the ordinary bowl where that is valid
    d1 = an.resonant_bowl_depths(0.15, PI, kmax=8)   # pi/7 < 0.15 pi: no bowl from k = 7
    assert d1[0] == pytest.approx(an.bowl_depth(0.15, PI))
    assert np.isfinite(d1[:6]).all() and np.isnan(d1[6:]).all()


# ============================================================================ shells
def _map_fixed(pts, p, tol=1e-12):
    return np.linalg.norm(ts.iterate(pts, p) - pts, axis=1) <= tol


CASES = [  # eps, theta_z, theta_x
    (0.15, PI, PI),
    (0.1, 0.6 * PI, 0.6 * PI),
    (0.3, 1.1 * PI, 1.1 * PI),
    (0.15, 12 * PI / 11, PI),          # Fig. p1_curv_exmpl(b): c1 > c3
    (0.15, PI, 12 * PI / 11),          # c3 > c1
    (0.2, 0.5 * PI, 1.1 * PI),
    (0.4, 1.3 * PI, 0.8 * PI),
]


@pytest.mark.parametrize("eps,tz,tx", CASES)
def test_shell_points_are_fixed_points_with_types(eps, tz, tx):
    lo, up = an.shell_bounds(eps, tz, tx)
    assert lo < up
    p = proto(eps, tz, tx)
    for frac in (0.2, 0.5, 0.8):
        R2 = lo + frac * (up - lo)
        r = an.shell_fixed_points(eps, tz, tx, math.sqrt(R2))
        assert r.valid and r.count == 4 and r.exists.all()
        P = r.positions
        np.testing.assert_allclose(np.linalg.norm(P, axis=1), math.sqrt(R2), rtol=1e-13)
        assert not in_layer(P, eps, "z").any() and not in_layer(P, eps, "x").any()
        np.testing.assert_allclose(ts.iterate(P, p), P, rtol=0, atol=1e-12)
        xz = P[:, 0] * P[:, 2]
        np.testing.assert_array_equal(r.types == an.HYPERBOLIC, xz > 0)
        np.testing.assert_array_equal(r.types == an.ELLIPTIC, xz < 0)
        J = jacobian(P, p, h=1e-6)
        for j, kind in zip(J, r.types):
            lam = np.linalg.eigvals(j)
            assert np.linalg.det(j) == pytest.approx(1.0, abs=1e-6)  # bulk -> bulk
            i1 = np.argmin(np.abs(lam - 1))
            assert abs(lam[i1] - 1) < 1e-6
            pair = np.delete(lam, i1)
            assert abs(pair[0] * pair[1] - 1) < 1e-6
            if kind == an.HYPERBOLIC:
                assert np.all(np.abs(pair.imag) < 1e-9)
                assert np.all(np.abs(pair.real - 1) > 1e-3)      # a genuine saddle
            else:
                assert np.all(np.abs(np.abs(pair) - 1) < 1e-6)
                assert np.all(np.abs(pair.imag) > 1e-3)          # a genuine rotation


@pytest.mark.parametrize("eps,tz,tx", CASES)
def test_upper_bound_is_the_interface(eps, tz, tx):
    # at rbar^2 = upper the candidate points lie on the interface y = -delta; just
    # above they are in the layer and not fixed; just below in the bulk and fixed.
    lo, up = an.shell_bounds(eps, tz, tx)
    p = proto(eps, tz, tx)
    P = an.shell_fixed_points(eps, tz, tx, math.sqrt(up)).positions
    np.testing.assert_allclose(P[:, 1], -layer_depth(P, eps), atol=1e-12)
    above = an.shell_fixed_points(eps, tz, tx, math.sqrt(up + 1e-4))
    assert above.count == 0 and not above.exists.any()
    Pa = above.positions
    assert np.isfinite(Pa).all()      # real, but in the layer
    assert in_layer(Pa, eps, "z").all()
    assert not _map_fixed(Pa, p, 1e-8).any()
    below = an.shell_fixed_points(eps, tz, tx, math.sqrt(up - 1e-4))
    assert below.count == 4
    assert _map_fixed(below.positions, p).all()


@pytest.mark.parametrize("eps,tz,tx", CASES)
def test_count_matches_map(eps, tz, tx):
    lo, up = an.shell_bounds(eps, tz, tx)
    p = proto(eps, tz, tx)
    equal = tz == tx
    grid = [lo - 1e-3, lo - 1e-9, lo, lo + 1e-6, 0.5 * (lo + up), up - 1e-6, up + 1e-6, up + 1e-2]
    expect = [0, 0, 1 if equal else 2, 4, 4, 4, 0, 0]
    for R2, n in zip(grid, expect):
        if R2 > 1:
            continue
        r = an.shell_fixed_points(eps, tz, tx, math.sqrt(R2))
        assert r.count == n == an.shell_fixed_point_count(eps, tz, tx, math.sqrt(R2))
        # independent count: distinct real candidates that the map fixes in the bulk
        P = r.positions[np.isfinite(r.positions).all(axis=1)]
        if len(P):
            P = P[_map_fixed(P, p, 1e-10) & ~in_layer(P, eps, "z")]
        assert len(np.unique(np.round(P, 12), axis=0)) == n


def test_degenerate_case1_single_parabolic_point():
    # section 4.2.1: rbar = sqrt(c1) -> the single parabolic point (0, -sqrt(c1), 0)
    eps, th = 0.15, PI
    c1 = an.c(eps, th)
    r = an.shell_fixed_points(eps, th, th, math.sqrt(c1))
    assert r.count == 1
    assert list(r.types) == [an.PARABOLIC, "", "", ""]
    np.testing.assert_allclose(r.positions[0], [0, -math.sqrt(c1), 0], atol=1e-15)
    assert np.isnan(r.positions[1:]).all()
    p = proto(eps, th, th)
    np.testing.assert_allclose(ts.iterate(r.positions[0], p), r.positions[0], atol=1e-12)
    lam = np.linalg.eigvals(jacobian(r.positions[0], p))
    np.testing.assert_allclose(lam, 1.0, atol=1e-4)      # parabolic: all eigenvalues 1


@pytest.mark.parametrize("tz,tx", [(12 * PI / 11, PI), (PI, 12 * PI / 11)])
def test_degenerate_case2_two_parabolic_points_at_max_c(tz, tx):
    # The tangent shell is rbar^2 = max(c1, c3); at min(c1, c3) the paper's formulas
    # give an imaginary coordinate (the paper states the condition the wrong way round).
    eps = 0.15
    c1, c3 = an.c(eps, tz), an.c(eps, tx)
    p = proto(eps, tz, tx)
    r = an.shell_fixed_points(eps, tz, tx, math.sqrt(max(c1, c3)))
    assert r.count == 2 and list(r.types) == [an.PARABOLIC] * 2 + [""] * 2
    P = r.positions[:2]
    if c1 > c3:   # rbar^2 = c1: (+-x, y, 0), x^2 = (c1 - c3)/(1 - c3)
        np.testing.assert_allclose(np.abs(P[:, 0]), math.sqrt((c1 - c3) / (1 - c3)), rtol=1e-12)
        assert np.all(P[:, 2] == 0) and P[0, 0] == -P[1, 0]
    else:         # rbar^2 = c3: (0, y, +-z), z^2 = (c3 - c1)/(1 - c1)
        np.testing.assert_allclose(np.abs(P[:, 2]), math.sqrt((c3 - c1) / (1 - c1)), rtol=1e-12)
        assert np.all(P[:, 0] == 0) and P[0, 2] == -P[1, 2]
    np.testing.assert_allclose(ts.iterate(P, p), P, atol=1e-12)
    for j in jacobian(P, p):
        np.testing.assert_allclose(np.linalg.eigvals(j), 1.0, atol=1e-4)
    # the other "degenerate" radius: the paper's own formula is imaginary there
    small = min(c1, c3)
    if c1 > c3:
        assert (small - c1) / (1 - c1) < 0       # z^2 of Eq. xyz_soln_case2 at rbar^2 = c3
    else:
        assert (small - c3) / (1 - c3) < 0       # x^2 at rbar^2 = c1
    r0 = an.shell_fixed_points(eps, tz, tx, math.sqrt(small))
    assert r0.count == 0 and np.isnan(r0.positions).all() and not r0.exists.any()
    # and the map agrees: no bulk point of that shell has the deeper bowl's period
    rng = np.random.default_rng(5)
    v = rng.normal(size=(4000, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    v[:, 1] = -np.abs(v[:, 1])
    S = v * math.sqrt(small)
    S = S[~in_layer(S, eps, "z") & ~in_layer(S, eps, "x")]
    axis, th = ("z", tz) if c1 > c3 else ("x", tx)
    assert np.min(np.abs(ts.streamline_period(S, eps, axis) - th)) > 1e-3


def test_degenerate_tol():
    eps, th = 0.15, PI
    c1 = an.c(eps, th)
    assert an.shell_fixed_point_count(eps, th, th, math.sqrt(c1 + 5e-13)) == 1
    assert an.shell_fixed_point_count(eps, th, th, math.sqrt(c1 + 5e-9)) == 4
    assert an.shell_fixed_point_count(eps, th, th, math.sqrt(c1 + 5e-9), degenerate_tol=1e-8) == 1


def test_case1_y_real_bound_is_implied():
    # section 4.2.1: rbar < sqrt(2 c1/(1 + c1)) (y* real) follows from Eq. case1_rb2_ineq
    eps = np.linspace(0.02, 0.9, 45)[:, None]
    th = eps * PI + np.linspace(0.0, 1.0, 101)[None, :] * PI
    c1 = tan_form_c(eps, th)
    lo, up = an.shell_bounds_case1(eps, th)
    assert np.all(up <= 2 * c1 / (1 + c1) + 1e-15)
    assert np.all(up <= 1 + 1e-15) and np.all(up >= lo)


def test_case2_bound_reduces_to_case1():
    eps = np.array([0.05, 0.15, 0.3, 0.5])[:, None]
    th = np.linspace(0.2, 1.0, 9)[None, :] * (1 + eps) * PI
    lo1, up1 = an.shell_bounds_case1(eps, th)
    lo2, up2 = an.shell_bounds_case2(eps, th, th)
    np.testing.assert_allclose(lo2, lo1, rtol=1e-15)
    np.testing.assert_allclose(up2, up1, rtol=1e-12)
    # case-1 bound literally as printed (Eq. case1_rb2_ineq)
    c1 = tan_form_c(eps, th)
    np.testing.assert_allclose(up1, (eps ** 2 * (1 + c1) - 2 * c1) / (2 * eps ** 2 - (1 + c1)),
                               rtol=1e-10)


def test_case2_bound_literal_and_empty_at_optimum():
    eps, tz, tx = 0.15, 12 * PI / 11, PI
    c1, c3 = tan_form_c(eps, tz), tan_form_c(eps, tx)
    e2 = eps ** 2
    U = ((e2 - c1) * (1 - c3) + (e2 - 1) * (1 - c1) * c3) / ((e2 - c1) * (1 - c3) + (e2 - 1) * (1 - c1))
    lo, up = an.shell_bounds_case2(eps, tz, tx)
    assert lo == pytest.approx(max(c1, c3), rel=1e-12) and up == pytest.approx(U, rel=1e-10)
    # theta_x = eps pi (the optimum): Sigma_2 is the stagnation line on the interface,
    # the interval is empty and no shell has points of this type
    lo, up = an.shell_bounds(0.2, 0.9 * PI, 0.2 * PI)
    assert up == pytest.approx(lo, abs=1e-14)
    assert an.shell_fixed_point_count(0.2, 0.9 * PI, 0.2 * PI, math.sqrt(lo + 1e-6)) == 0


def test_case2_bound_literal_over_a_grid():
    rng = np.random.default_rng(7)
    eps = rng.uniform(0.02, 0.5, 3000)
    tz = eps * PI + rng.uniform(0.01, 0.99, 3000) * PI
    tx = eps * PI + rng.uniform(0.01, 0.99, 3000) * PI
    c1, c3 = tan_form_c(eps, tz), tan_form_c(eps, tx)
    e2 = eps ** 2
    U = ((e2 - c1) * (1 - c3) + (e2 - 1) * (1 - c1) * c3) / ((e2 - c1) * (1 - c3) + (e2 - 1) * (1 - c1))
    lo, up = an.shell_bounds_case2(eps, tz, tx)
    np.testing.assert_allclose(lo, np.maximum(c1, c3), rtol=1e-12)
    np.testing.assert_allclose(up, U, rtol=1e-9)
    assert np.all(up > lo)


def test_empty_interval_at_the_extreme_angles():
    eps = 0.15
    # both at the optimum: the only candidate is the stagnation point on the interface
    r = an.shell_fixed_points(eps, eps * PI, eps * PI, eps)
    assert r.count == 0 and r.lower == r.upper == pytest.approx(eps ** 2)
    # theta = (1 + eps) pi: the bowl is the hemisphere, the interval is empty
    lo, up = an.shell_bounds(eps, (1 + eps) * PI, PI)
    assert lo == 1.0 and up == 1.0
    assert an.shell_fixed_point_count(eps, (1 + eps) * PI, PI, 1.0) == 0


def test_shell_points_where_bowls_invalid_are_flagged_and_not_fixed():
    eps, tz, tx = 0.15, 1.5 * PI, 1.5 * PI     # outside [eps pi, (1+eps) pi]
    lo, up = an.shell_bounds(eps, tz, tx)
    r = an.shell_fixed_points(eps, tz, tx, math.sqrt(0.5 * (lo + up)))
    assert not r.valid and r.count == 4 and r.exists.all()   # formula-only count
    assert not _map_fixed(r.positions, proto(eps, tz, tx), 1e-6).any()


# ============================================================================ radial
def _switch_in_layer(p0, ez, ex):
    """Rotate about z until the tracer is mid-way through the z-layer (x = 0)."""
    T = ts.streamline_period(p0, ez, "z")
    s = streamline_phase(p0, ez, "z")
    out = np.array([ts.rotate(q, ez, t, "z") for q, t in zip(p0, T - s + 0.5 * ez * PI)])
    return out


@pytest.mark.parametrize("ez,ex", [(0.15, 0.2), (0.15, 0.165), (0.2, 0.3), (0.15, 0.15)])
def test_r_final_against_the_map(ez, ex):
    rng = np.random.default_rng(11)
    v = rng.normal(size=(200, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    v[:, 1] = -np.abs(v[:, 1])
    p0 = v * rng.uniform(0.4, 0.95, (200, 1))
    p0 = p0[~in_layer(p0, ez, "z")]
    r_i = np.linalg.norm(p0, axis=1)
    p2 = _switch_in_layer(p0, ez, ex)
    ok = an.kappa_valid(p2[:, 0], p2[:, 1], p2[:, 2], ez, ex)
    assert ok.sum() > 50
    np.testing.assert_array_equal(ok, in_layer(p2, ez, "z") & in_layer(p2, ex, "x"))
    p0, p2, r_i = p0[ok], p2[ok], r_i[ok]
    k = an.kappa(p2[:, 0], p2[:, 1], p2[:, 2], r_i, ez, ex)
    np.testing.assert_allclose(k, an.kappa_from_point(p2[:, 0], p2[:, 1], p2[:, 2], ex),
                               rtol=1e-10, atol=1e-13)
    assert an.r_final_valid(k, p2[:, 0]).all()
    rf = an.r_final(k, ex)
    np.testing.assert_allclose(rf, ts.bulk_radius(p2, ex, "x"), rtol=1e-11)
    # Eqs. exit: y3 = -sqrt(-2 eps_x^2 kappa), |z3| = sqrt(1 - x2^2 + 2 kappa); the map
    # leaves the x-layer at z3 > 0 (layer material moves towards +z); the paper's
    # z3 = -sqrt(...) is the x-streamline's entry point (layer_entry_point)
    t_exit = ex * PI - streamline_phase(p2, ex, "x")
    p_exit = np.array([ts.rotate(q, ex, t, "x") for q, t in zip(p2, t_exit)])
    z3 = np.sqrt(1 - p2[:, 0] ** 2 + 2 * k)
    np.testing.assert_allclose(p_exit[:, 2], z3, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p_exit[:, 1], -np.sqrt(-2 * ex ** 2 * k), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p_exit[:, 0], p2[:, 0], atol=0)
    np.testing.assert_allclose(ts.layer_entry_point(p2, ex, "x")[:, 2], -z3, rtol=1e-9, atol=1e-12)
    # follow the x rotation until it is back in the bulk: |X| = r_f there
    Tx = ts.streamline_period(p2, ex, "x")
    sx = streamline_phase(p2, ex, "x")
    tx = Tx - sx + ex * PI + 0.5 * (Tx - ex * PI)
    p3 = np.array([ts.rotate(q, ex, t, "x") for q, t in zip(p2, tx)])
    assert not in_layer(p3, ex, "x").any()
    np.testing.assert_allclose(np.linalg.norm(p3, axis=1), rf, rtol=1e-11)
    if ez == ex:   # symmetric case: r_f = r_i (section 3)
        np.testing.assert_allclose(rf, r_i, rtol=1e-11)
    else:          # radial transport happens
        assert np.max(np.abs(rf - r_i)) > 1e-3


def test_r_final_symmetric_identity():
    r_i = np.linspace(0.2, 1.0, 17)
    for eps in (0.05, 0.15, 0.45):
        k = an.kappa(0.1, -0.01, 0.2, r_i, eps, eps)   # y2 terms vanish when eps_z = eps_x
        np.testing.assert_allclose(k, (r_i ** 2 - 1) / (2 * (1 - eps ** 2)), rtol=1e-14)
        np.testing.assert_allclose(an.r_final(k, eps), r_i, rtol=1e-14)


# ============================================================================ broadcasting
def test_numpy_broadcasting_shapes():
    eps = np.array([0.1, 0.15, 0.2])[:, None]
    th = np.linspace(0.5, 1.0, 5) * PI
    assert an.c(eps, th).shape == (3, 5)
    assert an.bowl_valid(eps, th).dtype == bool
    assert an.resonant_bowl_depths(eps, th, kmax=4).shape == (3, 5, 4)
    assert an.cap_y0(eps, th, np.zeros((2, 1, 1))).shape == (2, 3, 5)
    r = an.shell_fixed_points(eps[..., None], th[:, None], th, np.full((3, 1, 1), 0.6))
    assert r.positions.shape == (3, 5, 5, 4, 3) and r.types.shape == (3, 5, 5, 4)
    assert r.count.shape == (3, 5, 5) and r.valid.shape == (3, 5, 5)
    # elementwise equal to the scalar calls
    i, j, k = 1, 2, 3
    rs = an.shell_fixed_points(float(eps[i, 0]), th[j], th[k], 0.6)
    np.testing.assert_array_equal(r.positions[i, j, k], rs.positions)
    np.testing.assert_array_equal(r.types[i, j, k], rs.types)
    assert r.count[i, j, k] == rs.count
    assert np.isscalar(an.c(0.15, PI))


def test_xarray_in_xarray_out():
    xr = pytest.importorskip("xarray")
    eps = xr.DataArray([0.1, 0.15, 0.2], dims="eps_z", coords={"eps_z": [0.1, 0.15, 0.2]})
    th = xr.DataArray(np.linspace(0.5, 1.0, 4) * PI, dims="theta_z")
    cc = an.c(eps, th)
    assert isinstance(cc, xr.DataArray) and cc.dims == ("eps_z", "theta_z")
    np.testing.assert_allclose(cc.values, an.c(eps.values[:, None], th.values[None, :]))
    np.testing.assert_allclose(cc.sel(eps_z=0.15).values, an.c(0.15, th.values))
    assert isinstance(an.bowl_valid(eps, th), xr.DataArray)
    rb = an.resonant_bowl_depths(eps, th, kmax=3)
    assert rb.dims == ("eps_z", "theta_z", "k") and list(rb.k.values) == [1, 2, 3]
    rb = an.resonant_bowl_depths(0.15, th, kmax=3)
    assert rb.dims == ("theta_z", "k")
    np.testing.assert_array_equal(rb.values, an.resonant_bowl_depths(0.15, th.values, kmax=3))
    rbar = xr.DataArray([0.5, 0.6, 0.65], dims="rbar")
    r = an.shell_fixed_points(0.15, PI, PI, rbar)
    assert r.positions.dims == ("rbar", "point", "component")
    assert list(r.positions.component.values) == ["x", "y", "z"]
    assert r.types.dims == ("rbar", "point") and r.count.dims == ("rbar",)
    np.testing.assert_array_equal(r.count.values, an.shell_fixed_point_count(0.15, PI, PI, rbar.values))
    lo, up = an.shell_bounds(eps, th, th)
    assert isinstance(lo, xr.DataArray) and lo.dims == ("eps_z", "theta_z")
    k = an.kappa(rbar * 0, -0.01, 0.1, rbar, 0.15, 0.2)
    assert isinstance(an.r_final(k, 0.2), xr.DataArray)
    b = an.c1_less_than_c3_case(eps, th, PI)
    assert isinstance(b.direct, xr.DataArray) and b.direct.dims == ("eps_z", "theta_z")
