"""Invariant manifolds: the grower on maps with known manifolds, and the tumbler's (paper §5).

Independent checks: exact manifolds of a linear hyperbolic map and of a nonlinear map
conjugate to it (closed form), the conserved surface label of the symmetric case (paper §3,
written out here), the eigenvectors of the plain Appendix-C Jacobian
(``tumblerstudy.model.jacobian``), and a brute-force point-to-polyline distance.
"""

import math

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy import Protocol, iterate
from tumblerstudy.dynamics.grow import grow_branch, polyline_distance
from tumblerstudy.dynamics.manifolds import NotHyperbolicError, manifold
from tumblerstudy.model import jacobian

PI = math.pi
EPS = 0.15
PROT = Protocol(EPS, EPS, PI, PI)


def brute_distance(Q, P):
    a, b = P[:-1], P[1:]
    ab = b - a
    out = []
    for q in np.atleast_2d(Q):
        t = np.clip(((q - a) * ab).sum(1) / (ab * ab).sum(1), 0, 1)
        out.append(np.sqrt(((q - a - t[:, None] * ab) ** 2).sum(1)).min())
    return np.array(out)


def layer_point(R, sign=1.0):
    """The hyperbolic layer point x = z of the surface R for theta = pi (closed form, as in
    tests/test_scenes_fixed_points.py)."""
    D0 = (1 - R * R) / (1 - EPS ** 2)
    A = EPS * math.sqrt(D0) * math.tan(0.5 * (PI - EPS * PI))
    s = math.sqrt(1 - D0 - A * A)
    delta = EPS * math.sqrt(1 - 2 * s * s)
    return np.array([sign * s, -delta + math.sqrt(delta ** 2 - EPS ** 2 * D0), sign * s])


def bulk_point(R, sign=1.0):
    """Eq. xyz_soln_case1, hyperbolic (xz > 0) point."""
    t2 = math.tan(0.5 * (PI - EPS * PI)) ** 2
    c = EPS ** 2 * (1 + t2) / (1 + EPS ** 2 * t2)
    x = math.sqrt((R * R - c) / (1 - c))
    y = -math.sqrt(c - (1 + c) / (1 - c) * (R * R - c))
    return np.array([sign * x, y, sign * x])


def label(P):
    """Streamline label D of the symmetric case (bulk: (1 - r^2)/(1 - eps^2); layer:
    (-y)(y + 2 delta)/eps^2), written out from Eqs. x1_from_sbr / x1_from_fl."""
    P = np.atleast_2d(P)
    delta = EPS * np.sqrt(np.clip(1 - P[:, 0] ** 2 - P[:, 2] ** 2, 0, None))
    lay = P[:, 1] + delta > 0
    return np.where(lay, -P[:, 1] * (P[:, 1] + 2 * delta) / EPS ** 2,
                    (1 - (P ** 2).sum(1)) / (1 - EPS ** 2))


# --------------------------------------------------------------------- maps with known manifolds

LAM = 2.5
B, C = 0.7, -1.3


def h(U):
    u, v = U[:, 0], U[:, 1]
    X = u + B * v * v
    return np.stack([X, v + C * X * X], axis=1)


def h_inv(X):
    v = X[:, 1] - C * X[:, 0] ** 2
    return np.stack([X[:, 0] - B * v * v, v], axis=1)


def conj_map(sign):
    """F = h A h^-1 with A = diag(LAM, 1/LAM); W^u = h(u-axis), W^s = h(v-axis)."""
    def g(P, n):
        U = h_inv(np.asarray(P, float))
        f = LAM ** (sign * n)
        return h(np.stack([U[:, 0] * f, U[:, 1] / f], axis=1))
    return g


def test_linear_map_grows_the_exact_eigenline():
    M = np.array([[1.0, 0.6], [0.0, 1.0]])  # non-orthogonal eigenvectors
    A = M @ np.diag([LAM, 1 / LAM]) @ np.linalg.inv(M)
    v = M[:, 0] / np.linalg.norm(M[:, 0])

    def g(P, n):
        return P @ np.linalg.matrix_power(A, n).T

    def seed(tau):
        return (1e-3 * LAM ** np.asarray(tau))[:, None] * v

    b = grow_branch(g, seed, levels=40, arc_length=3.0, dmax=0.05)
    cross = b.points[:, 0] * v[1] - b.points[:, 1] * v[0]
    assert np.abs(cross).max() < 1e-13
    assert b.arc_length[-1] == pytest.approx(3.0, abs=0.05)
    assert np.diff(b.arc_length).max() <= 0.05 + 1e-12
    assert b.stopped_by == "arc_length"


@pytest.mark.parametrize("kind", ["unstable", "stable"])
def test_nonlinear_map_manifolds_against_the_closed_form(kind):
    sign = 1 if kind == "unstable" else -1
    e = np.array([1.0, 0.0]) if kind == "unstable" else np.array([0.0, 1.0])
    coord = 1 if kind == "unstable" else 0  # h^-1 coordinate that vanishes on the manifold
    alpha = 1e-5

    def seed(tau):  # the eigenvector of DF(0) = A is e (h is the identity to first order)
        return (alpha * LAM ** np.asarray(tau))[:, None] * e

    errs = []
    for dmax, tol in [(0.05, 1e-4), (0.02, 1e-5), (0.01, 1e-6)]:
        b = grow_branch(conj_map(sign), seed, levels=30, arc_length=2.0, dmax=dmax, chord_tol=tol)
        # every vertex on the exact manifold, up to the seed's O(alpha^2) error
        assert np.abs(h_inv(b.points)[:, coord]).max() < 20 * alpha ** 2
        # the polyline between vertices converges to it as the tolerances shrink
        mids = 0.5 * (b.points[1:] + b.points[:-1])
        s = np.linspace(0, 1.5, 3000)
        exact = h(np.stack([s, 0 * s], 1) if kind == "unstable" else np.stack([0 * s, s], 1))
        errs.append(brute_distance(mids, exact).max())
        assert errs[-1] < tol
    assert errs[0] > errs[1] > errs[2]


def test_polyline_distance_matches_brute_force():
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, 6, 400))
    P = np.stack([np.cos(t), np.sin(2 * t), 0.1 * t], 1)
    Q = P[rng.integers(0, 400, 50)] + rng.normal(scale=0.01, size=(50, 3))
    np.testing.assert_allclose(polyline_distance(Q, P), brute_distance(Q, P), atol=1e-14)
    np.testing.assert_allclose(polyline_distance(Q[::-1], P), brute_distance(Q[::-1], P),
                               atol=1e-14)


# --------------------------------------------------------------------- the tumbler

SURFACES = [0.58, 0.62, 0.66]


@pytest.mark.filterwarnings("ignore::tumblerstudy.dynamics.grow.GrowthStoppedWarning")
@pytest.mark.parametrize("R", SURFACES)
@pytest.mark.parametrize("where", ["layer", "bulk"])
@pytest.mark.parametrize("kind", ["unstable", "stable"])
def test_invariance_on_every_branch(R, where, kind):
    X = layer_point(R) if where == "layer" else bulk_point(R)
    alpha = 1e-4 if where == "bulk" else 1e-6
    ds = manifold(X, PROT, kind, periods=40, arc_length=0.6, alpha=alpha)
    assert ds.attrs["region"] == where
    assert float(ds.attrs["rbar"]) == pytest.approx(R, abs=1e-9)
    D0 = (1 - R * R) / (1 - EPS ** 2)
    forward = 1 if kind == "unstable" else -1
    X0 = np.array(ds.attrs["fixed_point"])
    W = np.vstack([ds.position.sel(branch="-").values[:int(ds.n_vertices.sel(branch="-"))][::-1],
                   X0[None], ds.position.sel(branch="+").values[:int(ds.n_vertices.sel(branch="+"))]])
    assert ds.attrs["map_step"] == 1
    for br in ("+", "-"):
        b = ds.sel(branch=br)
        n = int(b.n_vertices)
        P = b.position.values[:n]
        # the surface is invariant: every vertex keeps the label of the fixed point
        assert np.abs(label(P) - D0).max() < 1e-12
        err = float(b.invariance_error)
        assert 0 <= err < 1e-4
        # independent re-measurement: the midpoint of every chord of the polyline (from the
        # fixed point on), as it is, mapped by the public iterate; distance by brute force
        Q = np.vstack([X0[None], P])
        d = brute_distance(iterate(0.5 * (Q[1:] + Q[:-1]), PROT, forward), W)
        lev = b.period.values[:n]
        below = lev <= lev[-1] - 2               # chord ends two levels below the last
        assert below.sum() > 50
        # the stored error is the true maximum: no chord well inside exceeds it, and it is
        # the error of one of the chords (not a bound, not a projected stand-in)
        assert d[below].max() <= err * (1 + 1e-9)
        assert np.abs(d - err).min() <= 1e-9 * err


@pytest.mark.filterwarnings("ignore::tumblerstudy.dynamics.grow.GrowthStoppedWarning")
@pytest.mark.parametrize("where", ["layer", "bulk"])
def test_first_segment_is_tangent_to_the_appendix_c_eigenvector(where):
    R = 0.62
    X = layer_point(R) if where == "layer" else bulk_point(R)
    J = jacobian(X, PROT, h=1e-6)
    w, V = np.linalg.eig(J)
    for kind, pick in (("unstable", np.argmax), ("stable", np.argmin)):
        v = np.real(V[:, pick(np.abs(w))])
        ds = manifold(X, PROT, kind, periods=3, arc_length=1e-3, alpha=1e-6)
        for br in ("+", "-"):
            P = ds.position.sel(branch=br).values
            d = P[1] - P[0]
            c = abs(d @ v) / np.linalg.norm(d)
            assert math.acos(min(c, 1.0)) < 1e-4
            # and the first vertex is alpha away from the fixed point
            assert np.linalg.norm(P[0] - ds.attrs["fixed_point"]) == pytest.approx(1e-6, rel=1e-3)


def test_tumbler_manifold_converges_as_the_tolerances_shrink():
    X = layer_point(0.62)
    curves, errs = [], []
    for dmax, tol in [(0.02, 1e-4), (0.01, 1e-5), (0.005, 1e-6)]:
        ds = manifold(X, PROT, "unstable", periods=27, arc_length=1.5, dmax=dmax, chord_tol=tol)
        b = ds.sel(branch="+")
        curves.append(b.position.values[:int(b.n_vertices)])
        errs.append(float(ds.invariance_error.max()))
    assert errs[0] > errs[1] > errs[2]
    # vertices are exact images of seed points (the coarse ones are among the fine ones):
    # what converges is the curve between them, the coarse polylines' midpoints
    ref = curves[-1]
    d = [brute_distance(0.5 * (c[1:] + c[:-1]), ref).max() for c in curves[:-1]]
    assert d[0] > d[1] and d[1] < 1e-5


def test_manifold_crosses_the_layer_interface_and_orientation_reversing_points():
    ds = manifold(layer_point(0.62), PROT, "unstable", periods=27, arc_length=1.5)
    P = ds.position.sel(branch="+").values[:int(ds.n_vertices.sel(branch="+"))]
    delta = EPS * np.sqrt(1 - P[:, 0] ** 2 - P[:, 2] ** 2)
    assert (P[:, 1] > -delta).any() and (P[:, 1] < -delta).any()
    # a point with lambda_u < 0 near the rim of the surface (found by fixed_points'
    # surface search): grown with Phi^2, both branches invariant under Phi as a pair
    from tumblerstudy.scenes.fixed_points import surface_fixed_points
    r = surface_fixed_points(EPS, PI, PI, 0.62, n_seeds_other=24)
    neg = np.flatnonzero((r["kind"] == 1) & (r["eigenvalues"][:, 1].real < -1))
    assert neg.size
    ds = manifold(r["points"][neg[0]], PROT, "unstable", periods=10, arc_length=0.5)
    assert ds.attrs["map_step"] == 2 and ds.attrs["lambda_u"] < -1
    assert np.all(ds.period.values[ds.period.values >= 0] % 2 == 0)
    assert float(ds.invariance_error.max()) < 1e-4


def test_refusals():
    # an elliptic point (xz < 0) of the bulk
    X = bulk_point(0.62) * np.array([1, 1, -1])
    with pytest.raises(NotHyperbolicError, match="not hyperbolic"):
        manifold(X, PROT)
    with pytest.raises(NotHyperbolicError, match="not a fixed point"):
        manifold([0.1, -0.5, 0.2], PROT)
    with pytest.raises(ValueError, match="symmetric case"):
        manifold(bulk_point(0.62), Protocol(EPS, 0.16, PI, PI))
    with pytest.raises(ValueError, match="kind"):
        manifold(bulk_point(0.62), PROT, kind="both")
    assert ts.manifold.__wrapped__ is manifold     # the facade: it, saying once that it compiles
