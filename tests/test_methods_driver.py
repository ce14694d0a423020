"""mixing and lyapunov on the driver against plain Python loops over each method's scalar map,
and every registered output x every registered method: it runs, or it refuses with the one-line
reason the method registry states (``MethodEntry.refuses``).

The references advance each tracer period by period with the method's scalar map
(``exact.period_map``, ``exact32.period_map32`` on float32 scalars, the ODE method's
``Method.period_map``) and redo the statistic in Python with the accumulator's operations in
their order, so the comparisons are exact.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy.dynamics import lyapunov as ly
from tumblerstudy.dynamics import mixing as mx
from tumblerstudy.dynamics.seeds import seed_points
from tumblerstudy.model import exact32
from tumblerstudy.model.detmath import log as dm_log
from tumblerstudy.model.integrators import METHODS, get_method
from tumblerstudy.scenes.base import all_methods, available_outputs, get_output, refusal

SETTINGS = {"exact": {}, "exact32": {}, "rk4": {"dt": 0.01}}


def scalar_map(name):
    m = get_method(name, **SETTINGS[name])
    if name == "exact32":
        f = np.float32
        return (lambda x, y, z, row: tuple(float(v) for v in exact32.period_map32(
            f(x), f(y), f(z), *map(f, row))), f)
    pm = m.period_map
    return (lambda x, y, z, row: pm(x, y, z, *row)), float


def plain_mixing(name, pts, split, lay, bowl, row, nper):
    step, f = scalar_map(name)
    bm = lay.band_m
    tab = (lay.h_edges[0], float(len(bm)), float(bm[0]), float(bm[0] - bm[1]) if len(bm) > 1
           else 0.0, float(lay.angular), float(lay.radial), float(lay.angular), bowl)
    cnt = np.zeros((nper + 1, lay.n_cells), dtype=np.int64)
    cnt1 = np.zeros_like(cnt)
    S = (pts[:, 0 if split == "x" else 2] < 0.0).astype(np.int64)
    for t, s in enumerate(pts):
        x, y, z = (float(f(c)) for c in s)
        for n in range(nper + 1):
            if n:
                x, y, z = step(x, y, z, row)
            c = int(mx._cell_bf(x, y, z, *tab))
            if c >= 0:
                cnt[n, c] += 1
                cnt1[n, c] += S[t]
    return np.array([mx.intensity(cnt[n], cnt1[n])[0] for n in range(nper + 1)])


@pytest.mark.parametrize("name", ["exact", "exact32", "rk4"])
@pytest.mark.parametrize("domain", ["surface", "volume"])
def test_mixing_driver_equals_a_plain_loop(name, domain):
    row = (0.15, 0.15, 2.0, 2.5)
    nper, tracers = 6, 300                      # 300 > BLOCK: a block boundary inside
    kw = dict(tracers=tracers, bins=40, periods=nper, domain=domain, radial=2, split="z")
    res = mx.segregation_curve(*row, 0.6, method=get_method(name, **SETTINGS[name]), **kw)
    rng = np.random.default_rng(0)
    lay = res["layout"]
    pts = mx.seed_surface(tracers, 0.6, 0.15, rng) if domain == "surface" else \
        mx.seed_volume(tracers, lay, rng)
    ref = plain_mixing(name, pts, "z", lay, 0.15 if domain == "surface" else 0.0, row, nper)
    np.testing.assert_array_equal(res["I"], ref)
    assert not res["status"].any()


def test_mixing_windows_give_the_same_curve():
    lay = mx.make_layout(60, radial=3)
    pts = mx.seed_volume(700, lay, np.random.default_rng(2))
    S = mx.species_of(pts, "x")
    R = ts.Protocol(0.1, 0.14, 2.0, 2.5).record
    k = get_method("exact").kernel
    a, b = pts.copy(), pts.copy()
    ra = mx.segregation_periods(a, S, R, k, 17, mx.layout_tables(lay, 0.0), lay.n_cells)
    rb = mx.segregation_periods(b, S, R, k, 17, mx.layout_tables(lay, 0.0), lay.n_cells,
                                window_cells=3 * lay.n_cells)       # windows of 3 periods
    for x, y in zip(ra, rb):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a, b)


def plain_lyapunov(name, pts, row, ck, h):
    step, f = scalar_map(name)
    out = np.empty((pts.shape[0], len(ck)))
    v0 = ly._start_vectors(pts.shape[0], None)
    for t, s in enumerate(pts):
        X = [float(c) for c in s]
        v = [float(c) for c in v0[t]]
        ls, k = 0.0, 0
        for n in range(1, ck[-1] + 1):
            P = [X[i] + h * v[i] for i in range(3)]
            Q = [X[i] - h * v[i] for i in range(3)]
            X, P, Q = (list(step(*A, row)) for A in (X, P, Q))
            inv = 0.5 / h
            w = [(P[i] - Q[i]) * inv for i in range(3)]
            nrm = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
            ls += dm_log(nrm)
            v = [w[i] / nrm for i in range(3)]
            while k < len(ck) and ck[k] == n:
                out[t, k] = ls / n
                k += 1
    return out


@pytest.mark.parametrize("name", ["exact", "rk4"])
def test_lyapunov_driver_equals_a_plain_loop(name):
    pts = np.empty((90, 3))                     # 90 > 85 tracers per block: two blocks
    seed_points(0.7, 0.15, 90, 1, pts)
    row = (0.15, 0.165, math.pi, math.pi)
    res = ly.lyapunov(pts, ts.Protocol(*row), periods=5, checkpoints=[2, 3],
                      method=get_method(name, **SETTINGS[name]))
    np.testing.assert_array_equal(res.history, plain_lyapunov(name, pts, row, res.checkpoints,
                                                              ly.H_DEFAULT))


def test_lyapunov_rk4_agrees_with_exact_on_a_few_periods():
    pts = np.empty((20, 3))
    seed_points(0.7, 0.15, 20, 1, pts)
    p = ts.Protocol(0.15, 0.165, math.pi, math.pi)
    a = ly.lyapunov(pts, p, periods=4).exponent
    b = ly.lyapunov(pts, p, periods=4, method=get_method("rk4", dt=1e-3)).exponent
    assert np.max(np.abs(a - b)) < 1e-5


# ------------------------------------------------- every output x every method
TINY = {
    "escape_rate": {"tracers": 4, "periods": 20},
    "poincare": {"tracers": 2, "periods": 10},
    "mixing": {"tracers": 64, "bins": 16, "periods": 5},
    "lyapunov": {"tracers": 3, "periods": 8},
    "transport": {"periods": 3, "spacing": 0.1, "lobes": False},
}
PARAMS = {"eps_z": 0.15, "eps_x": 0.15, "theta_z": math.pi, "theta_x": math.pi, "rbar": 0.8}
METHOD_SETTINGS = {"rk4": {"dt": 0.01}}


def _pairs():
    return [(o, k) for o in available_outputs() for k in METHODS]


@pytest.mark.parametrize("output,kind", _pairs())
def test_every_output_runs_or_refuses_every_method_with_the_registry_reason(output, kind):
    out = get_output(output)
    reason = refusal(output, kind)
    assert (kind in out.methods) == (reason is None), \
        f"{output} x {kind}: the output's methods and the registry's refusals disagree"
    method = {"kind": kind, **METHOD_SETTINGS.get(kind, {})}
    if reason is not None:
        assert "\n" not in reason and reason
        with pytest.raises(ValueError) as err:
            out.run_point(PARAMS, out.validate_knobs(TINY.get(output, {})), method)
        assert str(err.value) == reason
        return
    if output not in TINY:
        pytest.skip(f"{output}: accepts {kind}; no tiny configuration here (its own tests run it)")
    res = out.run_point(PARAMS, out.validate_knobs(TINY[output]), method)
    assert set(res) >= {v.name for v in out.variables}


def test_all_methods_of_an_output_leave_out_its_refusals():
    assert "exact32" not in all_methods("lyapunov") and "rk4" in all_methods("lyapunov")
    assert set(all_methods("mixing")) == set(METHODS)
