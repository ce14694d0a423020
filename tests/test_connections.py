"""Connections between hyperbolic points (paper §5.2, Fig. barriers).

Independent checks: the splitting measures on curves with a closed-form answer (a sine
against a line: height, angle, lobe area), and the paper's statements at theta = pi,
rbar = 0.62 (the bulk heteroclinic connection coincides, the layer ones split), with the
coincidence shown to shrink with the grower's tolerances while the layer splitting does not.
"""

import math
import warnings

import numpy as np
import pytest

from tumblerstudy import Protocol
from tumblerstudy.dynamics.connections import (BROKEN, INTACT, NO_APPROACH, NO_DOMAIN,
                                                splitting)
from tumblerstudy.dynamics.grow import GrowthStoppedWarning
from tumblerstudy.dynamics.manifolds import _maps, manifold
from tumblerstudy.dynamics import surface as S
from tumblerstudy.scenes import get_output
from tumblerstudy.scenes.connections import hyperbolic_points

PI = math.pi
EPS = 0.15


def test_splitting_of_a_sine_against_a_line():
    a = 0.01
    x = np.linspace(0.0, 8 * PI, 8001)
    Wu = np.stack([x, a * np.sin(x), 0 * x], 1)
    Ws = np.stack([x[::-1], 0 * x, 0 * x], 1)
    su = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(Wu, axis=0), axis=1))])
    shift = np.array([2 * PI, 0, 0])
    r = splitting(Wu, su, Ws, np.array([-5.0, 0, 0]), np.array([50.0, 0, 0]),
                  lambda q: q + shift, lambda q: q - shift, lambda q: q,
                  lambda P: np.tile([0.0, 0.0, 1.0], (len(P), 1)), exclude=1.0, capture=0.05)
    assert r["status"] == BROKEN
    assert r["split_max"] == pytest.approx(a, rel=1e-6)
    assert r["split_min"] < 1e-6
    assert r["angle"] == pytest.approx(math.atan(a), rel=1e-3)
    assert r["lobe_area"] == pytest.approx(2 * a, rel=1e-3)
    # the same line against itself: coincide to the (zero) accuracy
    Wl = np.stack([x, 0 * x, 0 * x], 1)
    r = splitting(Wl, su, Ws, np.array([-5.0, 0, 0]), np.array([50.0, 0, 0]),
                  lambda q: q + shift, lambda q: q - shift, lambda q: q,
                  lambda P: np.tile([0.0, 0.0, 1.0], (len(P), 1)), exclude=1.0, capture=0.05)
    assert r["status"] == INTACT and r["split_max"] == 0.0


def test_approach_without_a_fundamental_domain_is_no_verdict():
    # W^u within capture of W^s, but shorter than one fundamental domain (the map shifts by
    # 2 pi, the curve is 3 long): status -3 (no verdict), not -1 (does not approach)
    x = np.linspace(0.0, 3.0, 301)
    Wu = np.stack([x, 0.001 * np.sin(x), 0 * x], 1)
    xs = np.linspace(20, -5, 2501)
    Ws = np.stack([xs, 0 * xs, 0 * xs], 1)
    su = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(Wu, axis=0), axis=1))])
    shift = np.array([2 * PI, 0, 0])
    args = (np.array([-5.0, 0, 0]), np.array([50.0, 0, 0]), lambda q: q + shift,
            lambda q: q - shift, lambda q: q, lambda P: np.tile([0.0, 0.0, 1.0], (len(P), 1)))
    r = splitting(Wu, su, Ws, *args, exclude=1.0, capture=0.05)
    assert r["status"] == NO_DOMAIN and r["approach"] < 0.05
    r = splitting(Wu + [0, 1.0, 0], su, Ws, *args, exclude=1.0, capture=0.05)
    assert r["status"] == NO_APPROACH and r["approach"] > 0.05


@pytest.fixture(scope="module")
def at_pi():
    out = get_output("connections")
    knobs = out.validate_knobs({"arc_length": 1.6})
    return out.run_point(dict(eps_z=EPS, eps_x=EPS, theta_z=PI, theta_x=PI, rbar=0.62), knobs,
                         {"kind": "exact"})


def test_paper_claim_at_theta_pi(at_pi):
    r = at_pi
    st = r["connection_status"]
    # bulk: the heteroclinic connection rear -> forward (Fig. 3d_manifolds c, d arrows)
    bulk = st[0]
    assert (bulk[1, 0] == 1).any(), "W^u(rear) and W^s(forward) coincide in the bulk"
    k = np.argwhere(bulk[1, 0] == 1)[0]
    assert r["connection_split_max"][0, 1, 0, k[0], k[1]] < 1e-5
    assert r["n_connections_intact_bulk"] >= 1
    # layer: no intact connection, at least one transverse one with a lobe
    assert r["n_connections_intact_layer"] == 0 and r["n_connections_broken_layer"] >= 1
    lay = np.argwhere(st[1] == 0)
    assert any(np.isfinite(r["connection_angle"][1][tuple(i)]) and
               r["connection_angle"][1][tuple(i)] > 0.01 for i in lay)
    # the points are the constructed hyperbolic ones (forward x + z > 0)
    P = r["connection_point"]
    assert P[0, 0, 0] > 0 > P[0, 1, 0] and P[1, 0, 0] > 0 > P[1, 1, 0]
    assert np.all(r["connection_lambda_u"] > 1)


def _pair(X_u, X_s, bu, bs, prot, chord_tol, dmax, alpha):
    kw = dict(periods=300, arc_length=1.6, alpha=alpha, chord_tol=chord_tol, dmax=dmax)
    with warnings.catch_warnings():
        # the branches of a connection crawl to the other saddle and stop at max_evaluations
        warnings.simplefilter("ignore", GrowthStoppedWarning)
        U = manifold(X_u, prot, "unstable", **kw)
        Sm = manifold(X_s, prot, "stable", **kw)
    fwd, inv = _maps(prot)
    nu, ns = int(U.n_vertices.sel(branch=bu)), int(Sm.n_vertices.sel(branch=bs))
    b, c = U.sel(branch=bu), Sm.sel(branch=bs)
    rbar = U.attrs["rbar"]

    def normal(P):
        g = np.array([S._label_grad(p[0], p[1], p[2], EPS) for p in P])
        return g / np.linalg.norm(g, axis=1)[:, None]

    return splitting(b.position.values[:nu], b.arc_length.values[:nu], c.position.values[:ns],
                     np.array(U.attrs["fixed_point"]), np.array(Sm.attrs["fixed_point"]),
                     lambda q: fwd(q, 1), lambda q: inv(q, 1),
                     lambda q: S.project(q, rbar, EPS), normal,
                     lev_u=b.period.values[:nu], lev_s=c.period.values[:ns])


def test_bulk_coincidence_shrinks_with_the_tolerances_layer_splitting_does_not(at_pi):
    prot = Protocol(EPS, EPS, PI, PI)
    pts = hyperbolic_points(EPS, PI, PI, 0.62)
    st = at_pi["connection_status"]
    bu, bs = ("+-"[i] for i in np.argwhere(st[0, 1, 0] == 1)[0])
    coarse = _pair(pts[0, 1], pts[0, 0], bu, bs, prot, 1e-4, 0.02, 1e-4)
    fine = _pair(pts[0, 1], pts[0, 0], bu, bs, prot, 1e-6, 0.005, 1e-4)
    assert fine["split_max"] < 0.05 * coarse["split_max"]  # measured 3.5e-6 -> 2.2e-8
    i = np.argwhere(st[1] == 0)[0]
    bu, bs = "+-"[i[2]], "+-"[i[3]]
    coarse = _pair(pts[1, i[0]], pts[1, i[1]], bu, bs, prot, 1e-4, 0.02, 1e-6)
    fine = _pair(pts[1, i[0]], pts[1, i[1]], bu, bs, prot, 1e-5, 0.01, 1e-6)
    assert fine["status"] == coarse["status"] == BROKEN
    assert fine["split_max"] == pytest.approx(coarse["split_max"], rel=0.2)
    assert fine["split_max"] > 1e-3


def test_non_symmetric_case_is_not_computed():
    out = get_output("connections")
    knobs = out.validate_knobs({})
    r = out.run_point(dict(eps_z=EPS, eps_x=0.16, theta_z=PI, theta_x=PI, rbar=0.62), knobs,
                      {"kind": "exact"})
    assert np.all(r["connection_status"] == -2) and math.isnan(r["n_connections_intact_bulk"])
    for v in out.variables:
        assert v.long_name and v.units
