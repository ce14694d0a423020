"""``ts.iterate``, ``ts.orbit`` and ``ts.bulk_radius`` of a small call run in numpy
(``tumblerstudy/api_numpy.py``, issue 22): the compiled kernels' numbers bit for bit, and the
compiled path wherever the numpy one does not apply or has spent its budget.

Every comparison is against :mod:`tumblerstudy.model.api` (the Numba kernels), never against
the numpy path itself: forward and inverse, at the seams of the closed form (theta = 0, eps
pi, 2 pi, a large angle; eps_x = eps_z; the wall, the free surface, the poles, the
interface).  A chaotic orbit turns a last-bit difference into a visible one within tens of
periods, so bit equality after 60 periods checks the order of operations.  (``conftest.py``
sets the budget to 0 for the other tests, which call the facade to test the compiled kernels;
the tests here set it themselves.)
"""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import tumblerstudy as ts
from conftest import fresh_native
from tumblerstudy import api_numpy, native
from tumblerstudy.model import api as compiled
from test_numpy_lanes import _ball, _seams   # the wall, the free surface, the poles, the interface

PROTOCOLS = [(0.15, 0.165, math.pi, math.pi), (0.1, 0.3, 0.0, 2.0),
             (0.2, 0.2, 2 * math.pi, 0.2 * math.pi), (0.05, 0.5, 1.0, 4.0),
             (0.15, 0.15, 0.15 * math.pi, math.pi), (0.3, 0.12, 7.5, 0.0)]


def _points():
    p = _ball(np.random.default_rng(11), 600)
    signed_zero = np.array([[-0.0, -0.0, -0.0], [0.0, -0.0, -0.0]])
    return np.vstack([p, _seams(), signed_zero])


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def _fresh(monkeypatch):
    monkeypatch.setattr(api_numpy, "BUDGET_S", 1.0)
    monkeypatch.setattr(api_numpy, "NATIVE", True)
    monkeypatch.setattr(api_numpy, "_state", {"spent": 0.0, "compiled": False})
    monkeypatch.setattr(api_numpy, "_loaded", lambda name: False)
    monkeypatch.delenv(api_numpy.ENV_SWITCH, raising=False)
    return api_numpy


@pytest.fixture
def budget(monkeypatch):
    """A fresh process's state of the numpy path (no shipped object: ``TUMBLERSTUDY_NATIVE=0``),
    with its default budget."""
    fresh_native(monkeypatch, "0")
    return _fresh(monkeypatch)


@pytest.fixture
def native_budget(monkeypatch):
    """A fresh process's state where the shipped object runs the map (no budget)."""
    fresh_native(monkeypatch)
    if not native.available():
        pytest.skip(f"no shipped object loads here: {native.status()['why']}")
    return _fresh(monkeypatch)


@pytest.mark.parametrize("prot", PROTOCOLS)
def test_iterate_and_orbit_are_the_compiled_kernels_bit_for_bit(prot, lanes_backend):
    pts, _ = compiled.as_points(_points())
    p = ts.Protocol(*prot)
    for n in (1, 7, 60, -1, -7, -60):
        np.testing.assert_array_equal(_bits(api_numpy.lanes(pts, p.record, n)),
                                      _bits(compiled.iterate(pts, p, n)), err_msg=f"n = {n}")
    for n in (25, -25):
        np.testing.assert_array_equal(_bits(api_numpy.lanes(pts, p.record, n, path=True)),
                                      _bits(compiled.orbit(pts, p, n)), err_msg=f"orbit {n}")


def test_bulk_radius_is_the_compiled_kernels_bit_for_bit(budget):
    pts = _points()
    for axis in ("z", "x"):
        for eps in (0.15, 0.01, 0.5, 0.99):
            got = ts.bulk_radius(pts, eps, axis)
            np.testing.assert_array_equal(_bits(got), _bits(compiled.bulk_radius(pts, eps, axis)),
                                          err_msg=f"{axis} {eps}")
    assert not budget._state["compiled"] and budget.spent() > 0
    one = ts.bulk_radius(pts[3], 0.15, "x")              # a single point keeps its shape
    assert one.shape == () and one == compiled.bulk_radius(pts[3], 0.15, "x")


def test_the_facade_takes_the_numpy_path_while_it_is_cheap(budget, monkeypatch):
    calls = []
    real = api_numpy._model
    monkeypatch.setattr(api_numpy, "_model", lambda *a: calls.append(1) or real(*a))
    p = ts.Protocol(0.15, 0.165, math.pi, math.pi)
    x0 = [-0.25, -0.5, -0.1]
    x = ts.iterate(x0, p, 100)
    orb = ts.orbit([x0], p, 50)
    assert calls == [] and x.shape == (3,) and orb.shape == (1, 51, 3)
    assert budget.spent() == pytest.approx(budget.estimate(1, 100) + budget.estimate(1, 50))
    np.testing.assert_array_equal(_bits(x), _bits(compiled.iterate(x0, p, 100)))
    np.testing.assert_array_equal(_bits(orb), _bits(compiled.orbit([x0], p, 50)))
    # not what the numpy lanes compute: the compiled kernels, and the budget is not touched
    s = budget.spent()
    ts.iterate(x0, p, 3, method="exact32")
    ts.iterate(x0, p, 3, method="rk4", dt=0.01)
    ts.iterate([x0], p, 3, parallel=True)
    ts.iterate(x0, ts.Protocol(0.15, 0.165, math.pi, math.pi, fill=0.4), 3)
    assert len(calls) == 4 and budget.spent() == s and not budget._state["compiled"]
    # a call too large for what is left goes compiled, and so does every later one
    big = np.tile(np.array([x0]), (2000, 1))
    assert budget.estimate(2000, 1000) > budget.BUDGET_S
    ts.iterate(big, p, 1000)
    assert len(calls) == 5 and budget._state["compiled"]
    ts.iterate(x0, p, 1)
    ts.bulk_radius([x0], 0.15)
    assert len(calls) == 7 and budget.spent() == s


def test_with_the_shipped_object_every_small_call_runs_it(native_budget, monkeypatch):
    """The map from ``tumblerstudy.native``: no budget runs out (the compiled kernel is no
    faster), the numpy budget is not touched, the numbers are the kernels'."""
    calls = []
    real = api_numpy._model
    monkeypatch.setattr(api_numpy, "_model", lambda *a: calls.append(1) or real(*a))
    p = ts.Protocol(0.15, 0.165, math.pi, math.pi)
    x0 = [-0.25, -0.5, -0.1]
    big = np.tile(np.array([x0]), (2000, 1))
    assert api_numpy.estimate(2000, 1000) > api_numpy.BUDGET_S
    got = ts.iterate(big, p, 1000)
    orb = ts.orbit([x0], p, -50)
    assert calls == [] and not native_budget._state["compiled"] and native_budget.spent() == 0.0
    np.testing.assert_array_equal(_bits(got[:1]), _bits(compiled.iterate([x0], p, 1000)))
    np.testing.assert_array_equal(_bits(orb), _bits(compiled.orbit([x0], p, -50)))


def test_the_switch_sends_every_call_to_the_kernels(budget, monkeypatch):
    monkeypatch.setenv(api_numpy.ENV_SWITCH, "0")
    calls = []
    real = api_numpy._model
    monkeypatch.setattr(api_numpy, "_model", lambda *a: calls.append(1) or real(*a))
    p = ts.Protocol(0.15, 0.165, math.pi, math.pi)
    ts.iterate([-0.25, -0.5, -0.1], p, 2)
    ts.orbit([-0.25, -0.5, -0.1], p, 2)
    ts.bulk_radius([-0.25, -0.5, -0.1], 0.15)
    assert len(calls) == 3 and budget.spent() == 0.0


@pytest.mark.parametrize("call, kind", [
    (lambda f: f.iterate([[0.0, 0.5, 0.0]], (0.15, 0.165, 3.0, 2.0), 2), ts.DomainError),
    (lambda f: f.iterate([[np.nan, -0.5, 0.0]], (0.15, 0.165, 3.0, 2.0), 2), ts.DomainError),
    (lambda f: f.iterate([[0.0, -0.5, 0.0]], (0.15, 0.165, 3.0, 2.0), 2.5), ValueError),
    (lambda f: f.iterate([[0.0, -0.5, 0.0]], (0.15, 2.0, 3.0, 2.0), 2), ValueError),
    (lambda f: f.orbit(np.zeros((2, 2)), (0.15, 0.165, 3.0, 2.0), 2), ValueError),
    (lambda f: f.iterate([[0.0, -0.5, 0.0]], "p", 2), TypeError),
    (lambda f: f.bulk_radius([[0.0, -0.5, 0.0]], 0.15, "y"), ValueError),
    (lambda f: f.bulk_radius([[0.0, -0.5, 0.0]], -1.0), ValueError),
])
def test_bad_input_gets_the_compiled_paths_error(budget, call, kind):
    with pytest.raises(kind) as ours:
        call(ts)
    with pytest.raises(kind) as theirs:
        call(compiled)
    assert str(ours.value) == str(theirs.value)
    assert not budget._state["compiled"]


def test_domain_error_is_one_class():
    assert ts.DomainError is compiled.DomainError and issubclass(ts.DomainError, ValueError)


_FIRST = r"""
import json, math, sys
import tumblerstudy as ts
p = ts.Protocol(eps_z=0.15, eps_x=0.165, theta_z=math.pi, theta_x=math.pi)
x = ts.iterate([[-0.25, -0.5, -0.1]], p, n_periods=100)
orb = ts.orbit([[-0.25, -0.5, -0.1]], p, 500)
r = ts.bulk_radius(x, p.eps_z, "z")
back = ts.iterate(x, p, -100)
print(json.dumps({"numba": "numba" in sys.modules, "x": x.tobytes().hex(),
                  "orb": orb.tobytes().hex(), "r": r.tobytes().hex(),
                  "back": back.tobytes().hex()}))
"""


def test_the_readmes_first_calls_compile_nothing(tmp_path):
    """The README's first lines of Python in a fresh process on an empty Numba cache: Numba
    is never imported, no index file is written, and the numbers are the kernels'."""
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env.pop(api_numpy.ENV_SWITCH, None)
    res = subprocess.run([sys.executable, "-c", _FIRST], env=env, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout)
    assert got["numba"] is False and not list(cache.rglob("*.nbi"))
    p = ts.Protocol(0.15, 0.165, math.pi, math.pi)
    x = compiled.iterate([[-0.25, -0.5, -0.1]], p, 100)
    assert got["x"] == x.tobytes().hex()
    assert got["orb"] == compiled.orbit([[-0.25, -0.5, -0.1]], p, 500).tobytes().hex()
    assert got["r"] == compiled.bulk_radius(x, 0.15, "z").tobytes().hex()
    assert got["back"] == compiled.iterate(x, p, -100).tobytes().hex()
