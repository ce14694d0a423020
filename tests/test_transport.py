"""The transport output against a plain loop on ts.iterate, and its invariants.

* the exchange matrix, memory and escape fractions of ``dynamics.transport`` equal those of a
  plain loop over ``ts.iterate`` (one period at a time, labels in numpy) on the same tracers;
* the invariant measure is conserved: the flux into each region equals the flux out of it
  (columns and rows of the flux matrix have the same sums) up to the tracer sampling;
* a partition that Phi preserves gives no flux: with theta_x = 0 (one rotation about z) the
  sides of the plane z = 0 never exchange;
* on the driver, every method: exchange sums, memory and escape fractions equal, bit for bit,
  a plain Python loop over the method's scalar map (``exact.period_map``, ``exact32.period_map32``
  on float32 scalars, the ODE method's ``Method.period_map``), the sums taken in the driver's
  order (block of 256 tracers, period, lane).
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
    assert r["transport_exchange"].shape == (4, 4) and r["transport_regions"] == 3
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


# ------------------------------------------------ the driver against the scalar maps, exactly
def _scalar_step(name, settings):
    from tumblerstudy.model import exact32
    from tumblerstudy.model.integrators import get_method

    if name == "exact32":
        f = np.float32
        return (lambda x, y, z, P: tuple(float(v) for v in exact32.period_map32(
            f(x), f(y), f(z), *map(f, P)))), f
    pm = get_method(name, **settings).period_map
    return (lambda x, y, z, P: pm(x, y, z, *P)), float


def _label_py(x, y, z, partition, layer):
    a, b = {"x=z": (1.0, -1.0), "x=-z": (1.0, 1.0), "x=0": (1.0, 0.0)}[partition]
    if layer and y > -EPS * math.sqrt(max(1.0 - x * x - z * z, 0.0)):
        return 2
    return 0 if a * x + b * z > 0.0 else 1


@pytest.mark.parametrize("name,settings,periods", [("exact", {}, 25), ("exact32", {}, 25),
                                                    ("rk4", {"dt": 0.02}, 3)])
def test_the_driver_equals_a_plain_loop_over_the_scalar_map_exactly(name, settings, periods):
    from tumblerstudy.model.integrators import get_method

    theta_x, rbar, part, layer, spacing = 0.95 * math.pi, 0.62, "x=z", True, 0.05
    r = transport(EPS, math.pi, theta_x, rbar, part, periods=periods, spacing=spacing,
                  layer=layer, bins=8, method=get_method(name, **settings))
    step, f = _scalar_step(name, settings)
    grids = [sheet_grid(rbar, EPS, s, spacing) for s in (0, 1)]
    pts = np.concatenate([g[0] for g in grids])
    w = np.concatenate([g[1] for g in grids])
    w = w / np.array([math.sqrt(sum(c * c for c in sf._label_grad(*p, EPS))) for p in pts])
    w = w / w.sum()
    assert pts.shape[0] > 256                      # a block boundary inside the tracers
    P = (EPS, EPS, math.pi, theta_x)
    T = np.zeros((3, 3))
    same = np.zeros(periods)
    left = np.zeros(pts.shape[0], bool)
    lab0 = np.empty(pts.shape[0], np.int64)
    for start in range(0, pts.shape[0], 256):      # the driver's order of the sums
        block = range(start, min(start + 256, pts.shape[0]))
        X = [tuple(float(f(c)) for c in pts[t]) for t in block]
        cur = [_label_py(*x, part, layer) for x in X]
        lab0[start:start + len(X)] = cur
        first = list(cur)
        for n in range(periods):
            X = [step(*x, P) for x in X]
            for j, t in enumerate(block):
                new = _label_py(*X[j], part, layer)
                T[cur[j], new] += w[t]
                if new == first[j]:
                    same[n] += w[t]
                left[t] |= new != first[j]
                cur[j] = new
    np.testing.assert_array_equal(r.flux, T / periods)
    np.testing.assert_array_equal(r.same, same)
    area = np.array([w[lab0 == k].sum() for k in range(3)])
    np.testing.assert_array_equal(r.area, area)
    esc = np.array([w[(lab0 == k) & left].sum() for k in range(3)]) / area
    np.testing.assert_array_equal(r.escaped, esc)
    assert r.failed == 0


def test_every_method_runs_or_refuses_with_the_registry_reason():
    from tumblerstudy.model.integrators import METHODS, get_method
    from tumblerstudy.scenes.base import get_output

    out = get_output("transport")
    assert set(out.methods) == {k for k, e in METHODS.items() if "transport" not in e.refuses}
    r = transport(EPS, math.pi, math.pi, 0.62, "barrier", periods=3, spacing=0.05, layer=True,
                  method=get_method("exact32"))
    assert np.allclose(r.exchange.sum(axis=1), 1.0)


def test_the_layer_pseudo_separatrix_against_its_lobe():
    """theta = pi, rbar = 0.62, partition "tangle" (bowl: the heteroclinic curve; cap: the layer
    pseudo-separatrix).  Lobe dynamics: across the manifold part of the boundary one lobe of
    measure per period; the rest of the boundary (the line beyond the layer points, the crease)
    adds to it, so the measured cap-to-cap crossing is at least the lobe measure.  The sides
    exchange less than the sides of the plane x = z."""
    from tumblerstudy.dynamics.transport import layer_polygon
    from tumblerstudy.scenes.transport import _lobes

    pu, pv = layer_polygon(EPS, math.pi, math.pi, 0.62)
    assert pu.size > 2048 and np.all(np.isfinite(pu))
    kw = dict(periods=60, spacing=0.02)
    tg = transport(EPS, math.pi, math.pi, 0.62, "tangle", layer=True, **kw)
    assert tg.names[2:] == ("cap x > z side", "cap x < z side") and tg.flux.shape == (4, 4)
    _lob, meas = _lobes({"eps_z": EPS, "eps_x": EPS, "theta_z": math.pi, "theta_x": math.pi,
                         "rbar": 0.62}, measure=True)
    assert meas[0] == 0.0 and 0 < meas[1] < 1e-3
    assert tg.flux[2, 3] >= meas[1] and tg.flux[3, 2] >= meas[1]
    two = transport(EPS, math.pi, math.pi, 0.62, "tangle", layer=False, **kw).flux
    plane = transport(EPS, math.pi, math.pi, 0.62, "x=z", layer=False, **kw).flux
    assert two[0, 1] + two[1, 0] < plane[0, 1] + plane[1, 0]


def test_the_lanes_point_in_polygon_test_against_matplotlib():
    """The banded even-odd test of the tangle partition agrees with matplotlib's Path on random
    points around the layer pseudo-separatrix polygon of rbar = 0.62."""
    from matplotlib.path import Path

    from tumblerstudy.dynamics.transport import _inside, layer_polygon, polygon_bands

    pu, pv = layer_polygon(EPS, math.pi, math.pi, 0.62)
    pb, pe, v0, dv = polygon_bands(pu, pv)
    rng = np.random.default_rng(1)
    Q = np.concatenate([rng.uniform(-1.6, 1.6, (20000, 2)),
                        np.stack([pu, pv], 1)[rng.integers(0, pu.size, 20000)]
                        + rng.normal(0, 2e-3, (20000, 2))])
    ours = np.array([_inside(u, v, pu, pv, pb, pe, v0, dv) for u, v in Q])
    ref = Path(np.stack([pu, pv], 1)).contains_points(Q)
    assert np.mean(ours != ref) < 1e-3           # matplotlib's own edge convention differs
