"""exact_fast / exact32_fast: the closed form with FMA and reciprocals, against exact (tolerances:
their last bits depend on the CPU), NaN/inf propagated as exact does, and the registry entries."""

import math

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy.model.integrators import get_method
from tumblerstudy.protocol import param_record

PROT = (0.15, 0.165, math.pi, 0.7 * math.pi)


def _ball(n, seed=3):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    p *= rng.random(n)[:, None] ** (1 / 3)
    p[:, 1] = -np.abs(p[:, 1])
    return p


@pytest.mark.parametrize("fast, ref, tol", [("exact_fast", "exact", 1e-12),
                                            ("exact32_fast", "exact32", 2e-5)])
def test_one_period_close_to_reference(fast, ref, tol):
    p = _ball(3000)
    a = np.asarray(ts.iterate(p, PROT, 1, method=ref), dtype=float)
    b = np.asarray(ts.iterate(p, PROT, 1, method=fast), dtype=float)
    assert np.abs(a - b).max() < tol
    # the inverse period undoes the period to round-off
    back = np.asarray(ts.iterate(b, PROT, -1, method=fast), dtype=float)
    assert np.abs(back - p).max() < 100 * tol


def test_nan_inf_propagate_like_exact():
    R = np.atleast_2d(param_record(*PROT))
    pts = np.array([[np.nan, -0.1, 0.1], [0.1, -np.inf, 0.0], [0.2, -0.3, 0.1]])
    ex, _ = get_method("exact").iterate_record(pts, R, 3)
    fa, _ = get_method("exact_fast").iterate_record(pts, R, 3)
    assert np.array_equal(np.isfinite(ex), np.isfinite(fa))
    assert np.abs(ex[2] - fa[2]).max() < 1e-12


def test_registry_entries():
    from tumblerstudy.model.integrators import available_methods

    av = available_methods()
    for name in ("exact_fast", "exact32_fast"):
        assert "CPU-dependent" in av[name]
    assert get_method("exact32_fast").dtype == np.float32
