"""The manifold grower's honesty: the invariance error it reports, the crease, and its limits.

Independent checks: the chord midpoints of the returned polyline mapped by the public
``iterate`` (exact map) and their brute-force distance from the polyline; the layer
interface written out here; the heteroclinic connection of the bulk points (the stable
branch that cannot reach its length ends at the other hyperbolic point, Eq.
xyz_soln_case1).
"""

import math
import warnings

import numpy as np
import pytest

from tumblerstudy import Protocol, iterate
from tumblerstudy.dynamics.fibers import fiber
from tumblerstudy.dynamics.grow import GrowthStoppedWarning
from tumblerstudy.dynamics.manifolds import manifold

PI = math.pi
EPS = 0.15
PROT = Protocol(EPS, EPS, PI, PI)
README_POINT = [0.35269, -0.07773, 0.35269]       # the README example (layer, rbar = 0.62)


def bulk_point(R, sign=1.0):
    """Eq. xyz_soln_case1, hyperbolic (xz > 0 for sign = 1) point."""
    t2 = math.tan(0.5 * (PI - EPS * PI)) ** 2
    c = EPS ** 2 * (1 + t2) / (1 + EPS ** 2 * t2)
    x = math.sqrt((R * R - c) / (1 - c))
    y = -math.sqrt(c - (1 + c) / (1 - c) * (R * R - c))
    return np.array([sign * x, y, sign * x])


def brute_distance(Q, P):
    a, b = P[:-1], P[1:]
    ab = b - a
    out = []
    for q in np.atleast_2d(Q):
        t = np.clip(((q - a) * ab).sum(1) / (ab * ab).sum(1), 0, 1)
        out.append(np.sqrt(((q - a - t[:, None] * ab) ** 2).sum(1)).min())
    return np.array(out)


def branch(ds, b):
    n = int(ds.n_vertices.sel(branch=b))
    return ds.position.sel(branch=b).values[:n]


def in_layer(P, eps=EPS):
    return P[:, 1] > -eps * np.sqrt(np.clip(1 - P[:, 0] ** 2 - P[:, 2] ** 2, 0, None))


def grown(*args, **kw):
    """``manifold(...)`` and the warnings it raised."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ds = manifold(*args, **kw)
    return ds, [x for x in w if issubclass(x.category, GrowthStoppedWarning)]


@pytest.fixture(scope="module")
def readme():
    return grown(README_POINT, PROT, kind="unstable", arc_length=2)


def test_the_defaults_reach_the_requested_length(readme):
    # the README example and the bulk point of the same surface (lambda_u = 1.27: 40 periods
    # from alpha = 1e-6 gave arc length 0.02) reach arc length 2, and say so
    ds, warned = readme
    assert not warned
    assert list(ds.stopped_by.values) == ["arc_length", "arc_length"]
    assert all(float(ds.arc_length.sel(branch=b).max()) >= 2.0 for b in "+-")
    ds, warned = grown(bulk_point(0.62), PROT, "unstable", arc_length=2)
    assert not warned and list(ds.stopped_by.values) == ["arc_length", "arc_length"]
    assert all(float(ds.arc_length.sel(branch=b).max()) >= 2.0 for b in "+-")


def test_a_branch_along_the_connection_says_why_it_stops():
    # W^s of the forward bulk point: one branch is the heteroclinic connection from the rear
    # point (theta_z = theta_x = pi), it crawls to that saddle and cannot reach arc length 2
    ds, warned = grown(bulk_point(0.62), PROT, "stable", arc_length=2)
    stopped = dict(zip(("+", "-"), ds.stopped_by.values))
    short = [b for b in "+-" if stopped[b] != "arc_length"]
    assert len(short) == 1 and stopped[short[0]] == "max_evaluations"
    assert len(warned) == 1 and f"branch {short[0]} stopped" in str(warned[0].message)
    assert "max_evaluations" in str(warned[0].message)
    end = branch(ds, short[0])[-1]
    assert np.linalg.norm(end - bulk_point(0.62, -1.0)) < 1e-4
    assert float(ds.arc_length.sel(branch=short[0]).max()) < 2.0


@pytest.mark.parametrize("limit, value", [("periods", 12), ("max_evaluations", 3000),
                                          ("max_vertices", 400)])
def test_a_limited_branch_warns_and_sets_stopped_by(limit, value):
    ds, warned = grown(bulk_point(0.62), PROT, "unstable", arc_length=2, **{limit: value})
    assert list(ds.stopped_by.values) == [limit, limit]
    assert len(warned) == 2
    for b, w in zip("+-", warned):
        msg = str(w.message)
        assert f"branch {b} stopped" in msg and f"{limit} = {value:g}" in msg
        assert float(ds.arc_length.sel(branch=b).max()) < 2.0


def test_a_limited_fibre_warns_too():
    with pytest.warns(GrowthStoppedWarning, match="fiber: branch [+-] stopped .* periods = 5"):
        ds = fiber(bulk_point(0.6), Protocol(EPS, 0.1515, PI, PI), "unstable", periods=5,
                   arc_length=1.0, alpha=1e-5)
    assert list(ds.stopped_by.values) == ["periods", "periods"]


@pytest.mark.parametrize("where", ["layer", "bulk"])
def test_chords_across_the_crease_are_refined(readme, where):
    # the invariant surface is creased where the bulk sheet meets the cap (the interface):
    # a chord with its ends on both sides is split like a kink, down to dmin
    if where == "layer":
        ds, _ = readme
    else:
        ds, _ = grown(bulk_point(0.62), PROT, "unstable", arc_length=2)
    dmin = float(ds.attrs["dmin"])
    n = 0
    for b in "+-":
        P = branch(ds, b)
        lay = in_layer(P)
        cross = np.flatnonzero(lay[:-1] != lay[1:])
        n += cross.size
        seg = np.linalg.norm(P[cross + 1] - P[cross], axis=1)
        assert np.all(seg <= dmin)
    assert n >= 1


@pytest.mark.parametrize("kind", ["unstable", "stable"])
def test_reported_invariance_error_is_the_chord_midpoint_maximum(readme, kind):
    # map every chord midpoint of the polyline (as it is, not put on the surface) with the
    # exact map; chords well inside the grown part do not exceed the stored maximum, and the
    # stored maximum is the error of one chord (the true maximum, not a projected stand-in)
    if kind == "unstable":
        ds, _ = readme
    else:
        ds, _ = grown(README_POINT, PROT, kind="stable", arc_length=1.5)
    X0 = np.array(ds.attrs["fixed_point"])
    W = np.vstack([branch(ds, "-")[::-1], X0[None], branch(ds, "+")])
    forward = 1 if kind == "unstable" else -1
    for b in "+-":
        P = branch(ds, b)
        Q = np.vstack([X0[None], P])
        d = brute_distance(iterate(0.5 * (Q[1:] + Q[:-1]), PROT, forward), W)
        lev = ds.period.sel(branch=b).values[:len(P)]
        err = float(ds.invariance_error.sel(branch=b))
        below = lev <= lev[-1] - 2
        assert below.sum() > 100
        assert d[below].max() <= err * (1 + 1e-9)
        assert np.abs(d - err).min() <= 1e-9 * err
        assert int(ds.invariance_chords.sel(branch=b)) >= below.sum()
        assert err < 2e-5


def test_level_joins_and_unresolved_intervals_are_reported():
    # a linear saddle: the seed alpha lam^tau v on the eigenline is exact, so level n's end
    # (tau = 1) is level n + 1's start to round-off; intervals that need a split below
    # tau_min are counted, not silently left
    from tumblerstudy.dynamics.grow import grow_branch
    lam, v = 2.5, np.array([0.6, 0.8])              # g = lam * identity on the plane

    def g(P, n):
        return P * lam ** n

    def seed(tau):
        return (1e-3 * lam ** np.asarray(tau))[:, None] * v

    b = grow_branch(g, seed, levels=6, arc_length=10.0, dmax=0.05)
    assert 0 <= b.join_gap < 1e-15 and b.n_unresolved == 0
    b = grow_branch(g, seed, levels=3, dmax=1e-4, tau_min=0.2, n_initial=9)
    assert b.n_unresolved > 0
    assert len(b.points) == 4 * 8 + 1                 # nothing inserted: tau gaps are 1/8
    ds, _ = grown(README_POINT, PROT, kind="unstable", arc_length=0.5)
    assert np.all(ds.join_gap.values >= 0) and np.all(ds.n_unresolved.values == 0)
