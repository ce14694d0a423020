"""The exact map against an independent ODE integration and against its invariants."""

import math

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy.model import jacobian

from naive import ode_period_map, ode_rotate_section, random_half_ball

PROTOCOLS = [
    ts.Protocol(0.15, 0.15, math.pi, math.pi),             # paper's main case
    ts.Protocol(0.1, 0.2, 12 * math.pi / 11, math.pi),     # non-symmetric, unequal angles
    ts.Protocol(0.3, 0.3, 5 * math.pi / 12, 2.9),          # short rotations
    ts.Protocol(0.05, 0.08, 7.3 * math.pi, 4.5 * math.pi),  # several circuits per rotation
]


@pytest.mark.parametrize("k", range(len(PROTOCOLS)))
def test_period_map_matches_ode_integration(k):
    """>= 200 random points over 4 protocols: Phi agrees with DOP853 of Eq. vel_z to 1e-8."""
    p = PROTOCOLS[k]
    rng = np.random.default_rng(100 + k)
    pts = random_half_ball(rng, 60, rmax=0.995)
    got = ts.iterate(pts, p, 1)
    ref = np.array([ode_period_map(q, p.eps_z, p.eps_x, p.theta_z, p.theta_x) for q in pts])
    err = np.abs(got - ref).max(axis=1)
    assert err.max() <= 1e-8, (err.max(), pts[err.argmax()])


def test_single_rotation_matches_ode_near_wall_and_stagnation_point():
    eps, theta = 0.2, 2.4
    L = math.sqrt(1 - 0.3 ** 2)
    pts = np.array([
        [0.0, -eps * L - 1e-3, 0.3],          # just below the stagnation point
        [0.0, -eps * L + 1e-3, 0.3],          # just above it (in the layer)
        [0.2, -math.sqrt(L ** 2 - 0.04) * (1 - 1e-6), 0.3],  # hugging the wall
        [-0.5, -1e-7, 0.3],                   # just under the free surface
    ])
    got = ts.rotate(pts, eps, theta, "z")
    for q, g in zip(pts, got):
        a, y = ode_rotate_section(q[0], q[1], q[2], eps, theta)
        assert abs(g[0] - a) < 1e-8 and abs(g[1] - y) < 1e-8
        assert g[2] == q[2]


def test_x_rotation_is_the_formal_exchange():
    rng = np.random.default_rng(7)
    pts = random_half_ball(rng, 50)
    eps, theta = 0.17, 2.2
    swap = pts[:, ::-1].copy()
    via_z = ts.rotate(swap, eps, theta, "z")[:, ::-1]
    np.testing.assert_array_equal(ts.rotate(pts, eps, theta, "x"), via_z)
    # flow direction: material at the top of the x-layer moves towards +z
    top = np.array([[0.0, -1e-3, -0.2]])
    assert ts.rotate(top, eps, 1e-3, "x")[0, 2] > -0.2


def test_inverse_after_forward_is_identity_at_every_one_of_10_periods():
    """Phi^{-1}(Phi(X_k)) = X_k to 1e-12 along 10-period orbits, all protocols."""
    rng = np.random.default_rng(3)
    pts = random_half_ball(rng, 500)
    for p in PROTOCOLS:
        orb = ts.orbit(pts, p, 10)
        for k in range(10):
            err = np.abs(ts.iterate(orb[:, k + 1], p, -1) - orb[:, k]).max()
            assert err <= 1e-12, (p, k, err)


def test_ten_period_round_trip_error_is_roundoff_times_stretching():
    """Phi^{-10}(Phi^{10}(X)) = X up to round-off amplified by the chaotic stretching.

    The composite round trip is <= 1e-12 for most tracers, but in chaotic regions the
    ~1e-16 round-off of each step grows like ||D Phi^10|| (up to ~1e6 here), so the
    bound asserted is 1e-12 + 1e-13 ||D Phi^10(X)|| with the norm from finite
    differences.  (Protocols with many circuits per rotation are left to the per-period
    test: there the twist is singular at the wall and the FD norm is unreliable.)
    """
    rng = np.random.default_rng(3)
    pts = 0.999 * random_half_ball(rng, 500)
    for p in PROTOCOLS[:3]:
        err = np.abs(ts.iterate(ts.iterate(pts, p, 10), p, -10) - pts).max(axis=1)
        stretch = np.linalg.norm(jacobian(pts, p, h=1e-7, n_periods=10), 2, axis=(1, 2))
        assert np.median(err) <= 1e-13
        assert np.all(err <= 1e-12 + 1e-13 * stretch), (p, (err / stretch).max())


def test_orbit_stacks_iterates():
    p = PROTOCOLS[1]
    pts = random_half_ball(np.random.default_rng(4), 5)
    orb = ts.orbit(pts, p, 7)
    assert orb.shape == (5, 8, 3)
    np.testing.assert_array_equal(orb[:, 0], pts)
    np.testing.assert_array_equal(orb[:, 7], ts.iterate(pts, p, 7))
    back = ts.orbit(orb[:, 7], p, -7)
    np.testing.assert_allclose(back[:, 7], pts, atol=1e-12)


def _radius_in_bulk(points, eps):
    """Bulk radius written from the paper (section 3, Eq. z_rot_x1): for a layer point,
    find the streamline's entry point (x1, y1) from Eq. x1_from_fl and return |(x1, y1, z)|."""
    x, y, z = points.T
    L2 = 1 - z * z
    dlt = eps * np.sqrt(np.clip(L2 - x * x, 0, None))
    lay = y > -dlt
    x1sq = L2 + 2 / eps ** 2 * (dlt * y + 0.5 * y * y)       # Eq. x1_from_fl
    y1sq = eps ** 2 * np.clip(L2 - x1sq, 0, None)            # y1 = -delta(x1)
    r_layer = np.sqrt(x1sq + y1sq + z * z)
    return np.where(lay, r_layer, np.sqrt(x * x + y * y + z * z))


def test_bulk_radius_action_matches_paper_construction():
    rng = np.random.default_rng(11)
    pts = random_half_ball(rng, 2000)
    for eps in (0.05, 0.15, 0.45):
        np.testing.assert_allclose(ts.bulk_radius(pts, eps, "z"), _radius_in_bulk(pts, eps),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(ts.bulk_radius(pts, eps, "x"),
                                   _radius_in_bulk(pts[:, ::-1].copy(), eps), rtol=0, atol=1e-12)


def test_symmetric_case_conserves_bulk_radius_for_1e4_periods():
    rng = np.random.default_rng(5)
    pts = random_half_ball(rng, 200)
    for p in (ts.Protocol(0.15, 0.15, math.pi, math.pi), ts.Protocol(0.3, 0.3, 1.3, 2.9)):
        r0 = ts.bulk_radius(pts, p.eps_z, "z")
        orb = ts.orbit(pts, p, 10_000)
        r = ts.bulk_radius(orb.reshape(-1, 3), p.eps_z, "z").reshape(orb.shape[:2])
        drift = np.abs(r - r0[:, None]).max()
        assert drift <= 1e-10, drift


def test_non_symmetric_case_changes_bulk_radius():
    """Paper section 3 and Fig. escape_rates: eps_z != eps_x lets tracers leave their shell."""
    rng = np.random.default_rng(6)
    pts = random_half_ball(rng, 200)
    p = ts.Protocol(0.15, 0.165, math.pi, math.pi)
    r0 = ts.bulk_radius(pts, p.eps_z, "z")
    r = ts.bulk_radius(ts.iterate(pts, p, 50), p.eps_z, "z")
    assert np.abs(r - r0).max() > 1e-3


def test_radial_change_only_through_layer_switch():
    """A tracer that is in the bulk when the axes switch keeps its radius (paper section 3)."""
    rng = np.random.default_rng(8)
    pts = random_half_ball(rng, 3000)
    p = ts.Protocol(0.1, 0.25, 2.0, 2.0)
    mid = ts.rotate(pts, p.eps_z, p.theta_z, "z")
    end = ts.rotate(mid, p.eps_x, p.theta_x, "x")
    r_start = ts.bulk_radius(pts, p.eps_z, "z")
    r_end = ts.bulk_radius(end, p.eps_x, "x")
    switch_in_bulk = ~ts.in_layer(mid, p.eps_z, "z") & ~ts.in_layer(mid, p.eps_x, "x")
    assert switch_in_bulk.sum() > 100
    np.testing.assert_allclose(r_end[switch_in_bulk], r_start[switch_in_bulk], atol=1e-12)
    assert np.abs(r_end - r_start)[~switch_in_bulk].max() > 1e-3


def _delta(points, eps):
    return eps * np.sqrt(np.clip(1 - points[:, 0] ** 2 - points[:, 2] ** 2, 0, None))


def test_volume_factor_per_region_transition():
    """det D Phi measured by finite differences, by start/end region of a rotation.

    The model as written is NOT volume preserving pointwise (see
    ``tumblerstudy.model.volume_factor``): bulk->layer gives 1/(1-eps^2), layer->bulk
    (1-eps^2), bulk->bulk and layer->layer 1.  This is asserted as measured.
    """
    eps, theta, h = 0.2, 2.0, 1e-6
    rng = np.random.default_rng(9)
    pts = random_half_ball(rng, 4000, rmax=0.98)
    end = ts.rotate(pts, eps, theta, "z")
    J = np.empty((len(pts), 3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        J[:, :, j] = (ts.rotate(pts + e, eps, theta, "z") - ts.rotate(pts - e, eps, theta, "z")) / (2 * h)
    det = np.linalg.det(J)
    g0 = pts[:, 1] + _delta(pts, eps)
    g1 = end[:, 1] + _delta(end, eps)
    clear = (np.abs(g0) > 1e-4) & (np.abs(g1) > 1e-4)
    expected = {(False, False): 1.0, (False, True): 1 / (1 - eps ** 2),
                (True, False): 1 - eps ** 2, (True, True): 1.0}
    for (s_lay, e_lay), val in expected.items():
        m = clear & ((g0 > 0) == s_lay) & ((g1 > 0) == e_lay)
        assert m.sum() >= 10, (s_lay, e_lay, m.sum())
        # FD error of the central stencil (h = 1e-6) stays far below the 4% between cases
        np.testing.assert_allclose(det[m], val, rtol=1e-4)
        assert abs(np.median(det[m]) - val) < 1e-8
    # and for the full period map, against the documented product of factors
    p = ts.Protocol(0.2, 0.12, 2.0, 2.6)
    sel = pts[clear][:500]
    mid = ts.rotate(sel, p.eps_z, p.theta_z, "z")
    fin = ts.rotate(mid, p.eps_x, p.theta_x, "x")
    far = ((np.abs(mid[:, 1] + _delta(mid, p.eps_z)) > 1e-4)
           & (np.abs(mid[:, 1] + _delta(mid, p.eps_x)) > 1e-4)
           & (np.abs(fin[:, 1] + _delta(fin, p.eps_x)) > 1e-4))
    detphi = np.linalg.det(jacobian(sel[far], p))
    np.testing.assert_allclose(detphi, ts.model.volume_factor(sel[far], p), rtol=1e-4)
