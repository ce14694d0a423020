"""The transport output against a plain loop on ts.iterate, and its invariants.

* the exchange matrix, memory and escape fractions of ``dynamics.transport`` equal those of a
  plain loop over ``ts.iterate`` (one period at a time, labels in numpy) on the same tracers;
* the invariant measure is conserved: the flux into each region equals the flux out of it
  (columns and rows of the flux matrix have the same sums) up to the tracer sampling;
* a partition that Phi preserves gives no flux: with theta_x = 0 (one rotation about z) the
  sides of the plane z = 0 never exchange.
"""

import math

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy.dynamics import surface as sf
from tumblerstudy.dynamics.island_grid import sheet_grid
from tumblerstudy.dynamics.transport import transport

EPS = 0.15


def _plain(theta_x, rbar, partition, periods, spacing, layer):
    P = ts.Protocol(EPS, EPS, math.pi, theta_x)
    pts = np.concatenate([sheet_grid(rbar, EPS, s, spacing)[0] for s in (0, 1)])
    w = np.concatenate([sheet_grid(rbar, EPS, s, spacing)[1] for s in (0, 1)])
    g = np.linalg.norm(np.array([sf._label_grad(*p, EPS) for p in pts]), axis=1)
    w = w / g
    w /= w.sum()
    a, b = {"x=z": (1, -1), "x=-z": (1, 1), "x=0": (1, 0), "z=0": (0, 1)}[partition]

    def lab(X):
        s = np.where(a * X[:, 0] + b * X[:, 2] > 0, 0, 1)
        if layer:
            delta = EPS * np.sqrt(np.clip(1 - X[:, 0] ** 2 - X[:, 2] ** 2, 0, None))
            s = np.where(X[:, 1] > -delta, 2, s)
        return s

    k = 3 if layer else 2
    T = np.zeros((k, k))
    X = pts.copy()
    l0 = lab(X)
    cur = l0.copy()
    same = []
    for _ in range(periods):
        X = ts.iterate(X, P, 1)
        new = lab(X)
        np.add.at(T, (cur, new), w)
        same.append(w[new == l0].sum())
        cur = new
    return T / periods, np.array(same)


@pytest.mark.parametrize("partition,layer,theta_x", [("x=z", True, math.pi),
                                                     ("x=0", False, math.pi),
                                                     ("x=-z", True, 0.95 * math.pi)])
def test_against_a_plain_loop(partition, layer, theta_x):
    r = transport(EPS, math.pi, theta_x, 0.62, partition, periods=40, spacing=0.03, layer=layer)
    T, same = _plain(theta_x, 0.62, partition, 40, 0.03, layer)
    assert np.allclose(r.flux, T, atol=1e-13)
    assert np.allclose(r.same, same, atol=1e-13)
    # the invariant measure is conserved: in = out per region up to the tracers' sampling
    # (in - out over the run is the change of the region's tracer weight, ~ the tracer spacing)
    assert np.abs(r.flux.sum(axis=0) - r.flux.sum(axis=1)).max() * 40 < 0.05
    assert np.allclose(r.exchange.sum(axis=1), 1.0)


def test_an_invariant_partition_has_no_flux():
    r = transport(EPS, math.pi, 0.0, 0.62, "z=0", periods=30, spacing=0.03)
    assert r.flux[0, 1] == 0 and r.flux[1, 0] == 0
    assert np.allclose(r.same, 1.0, rtol=0, atol=1e-12)


def test_output_and_errors():
    from tumblerstudy.scenes.base import get_output

    out = get_output("transport")
    knobs = out.validate_knobs({"periods": 20, "spacing": 0.04, "lobes": False})
    r = out.run_point({"eps_z": EPS, "eps_x": EPS, "theta_z": math.pi, "theta_x": math.pi,
                       "rbar": 0.62}, knobs, {"kind": "exact"})
    assert r["transport_exchange"].shape == (3, 3) and r["transport_regions"] == 3
    assert r["transport_memory"].shape == (20,)
    with pytest.raises(ValueError, match="symmetric"):
        out.run_point({"eps_z": 0.15, "eps_x": 0.1, "theta_z": math.pi, "theta_x": math.pi,
                       "rbar": 0.62}, knobs, {"kind": "exact"})
    with pytest.raises(ValueError, match="partition"):
        transport(EPS, math.pi, math.pi, 0.62, "y=0")


def test_lobe_areas_from_connections():
    """theta = pi, rbar = 0.62: the bulk heteroclinic connection is intact (no turnstile: lobe
    area 0), the layer one is broken (a lobe of positive area)."""
    from tumblerstudy.scenes.transport import _lobes

    lob = _lobes({"eps_z": EPS, "eps_x": EPS, "theta_z": math.pi, "theta_x": math.pi,
                  "rbar": 0.62})
    assert lob[0] == 0.0 and lob[1] > 0


def test_the_heteroclinic_barrier_stops_direct_exchange():
    """theta = pi, rbar = 0.62: the sides of the bulk heteroclinic curve exchange straight
    across the bowl far less than the sides of the plane x = z, and far less than they send into
    the layer (the paper: orbits change hemisphere only through the flowing layer)."""
    kw = dict(periods=100, spacing=0.02, layer=True)
    bar = transport(EPS, math.pi, math.pi, 0.62, "barrier", **kw).flux
    pla = transport(EPS, math.pi, math.pi, 0.62, "x=z", **kw).flux
    direct_bar, direct_pla = bar[0, 1] + bar[1, 0], pla[0, 1] + pla[1, 0]
    assert direct_bar < 0.5 * direct_pla
    assert direct_bar < 0.01 * (bar[0, 2] + bar[1, 2])
    with pytest.raises(ValueError, match="barrier"):
        transport(EPS, math.pi, 0.95 * math.pi, 0.62, "barrier", periods=2, spacing=0.05)
