"""The numba closed form at any fill (model/closed_form_fill.py, on the stepper) against the
plain-Python reference (model/fill_closed_form.py) and DOP853 on the stated field
(tests/naive_fill.py); bit for bit today's half-full kernel at fill = 1/2."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

import naive_fill as nf
from tumblerstudy.model import fill_closed_form as fc
from tumblerstudy.model.closed_form import advance_rb
from tumblerstudy.model.closed_form_fill import CORNER, advance_fill
from tumblerstudy.model.integrators import get_method
from tumblerstudy.protocol import YS, Protocol, param_record

FILLS = (0.2, 0.35, 0.5, 0.65, 0.8)


@numba.njit(cache=True, error_model="numpy")
def _both(a, y, b, eps, theta, ys):
    n = a.shape[0]
    out = np.empty((n, 6), a.dtype)
    st = np.empty(n, np.int8)
    for i in range(n):
        p, q, r = advance_rb(a[i], y[i], b[i], eps[i], theta[i])
        u, v, w, s = advance_fill(a[i], y[i], b[i], eps[i], theta[i], ys[i])
        out[i, 0] = p
        out[i, 1] = q
        out[i, 2] = r
        out[i, 3] = u
        out[i, 4] = v
        out[i, 5] = w
        st[i] = s
    return out, st


def _half_full_points(rng, n):
    """Random half-ball points plus the edges: surface (y = 0, -0.0), wall, axis, poles."""
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    p *= rng.uniform(0, 1, n)[:, None] ** (1 / 3)
    p[:, 1] = -np.abs(p[:, 1])
    k = n // 8
    p[:k, 1] = 0.0
    p[k:2 * k, 1] = -0.0
    w = p[2 * k:3 * k]
    p[2 * k:3 * k] = w / np.linalg.norm(w, axis=1)[:, None]
    p[3 * k:3 * k + 5] = [[0, 0, 0], [0, -1, 0], [0, 0, 1], [1, 0, 0], [0, -0.0, -1]]
    return p


@pytest.mark.parametrize("dt", [np.float64, np.float32])
def test_fill_kernel_at_half_full_is_bit_identical(dt):
    rng = np.random.default_rng(5)
    n = 20000
    p = _half_full_points(rng, n).astype(dt)
    eps = rng.uniform(0.02, 0.6, n).astype(dt)
    th = rng.choice([0.0, math.pi, 2.1, -3.3, 17.0, 1e3], n).astype(dt)
    out, st = _both(p[:, 0], p[:, 1], p[:, 2], eps, th, np.zeros(n, dt))
    assert not st.any()
    assert out[:, :3].tobytes() == out[:, 3:].tobytes()     # sign of zero included


def _kernel_rotation(p, eps, theta, ys, axis):
    a, b = (p[:, 0], p[:, 2]) if axis == "z" else (p[:, 2], p[:, 0])
    n = p.shape[0]
    out, st = _both(a.copy(), p[:, 1].copy(), b.copy(), np.full(n, eps), np.full(n, theta),
                    np.full(n, ys))
    return out[:, 3:5], st


@pytest.mark.parametrize("f", FILLS)
def test_single_rotation_matches_the_reference(f):
    ys = fc.surface_height(f)
    rng = np.random.default_rng(int(100 * f))
    pts = np.array(nf.random_filled(rng, 800, ys))
    worst = 0.0
    for eps, th in ((0.1, math.pi), (0.2, 2.0), (0.15, -4.0), (0.3, 9.5)):
        for axis in ("z", "x"):
            got, st = _kernel_rotation(pts, eps, th, ys, axis)
            for i, p in enumerate(pts):
                q, s = fc.rotate_point(p, eps, ys, th, axis)
                s = 0 if s == fc.CORE else s
                ref_st = {fc.OK: 0, fc.CORNER: CORNER}[s]
                assert st[i] == ref_st, (p, eps, th, axis, st[i], s)
                if s == fc.OK:
                    a_ref, y_ref = (q[0], q[1]) if axis == "z" else (q[2], q[1])
                    worst = max(worst, abs(got[i, 0] - a_ref), abs(got[i, 1] - y_ref))
    assert worst < 1e-12, worst


@pytest.mark.parametrize("f", FILLS)
def test_period_map_matches_dop853_and_inverse(f):
    ys = fc.surface_height(f)
    rng = np.random.default_rng(7 + int(100 * f))
    pts = np.array(nf.random_filled(rng, 12, ys))
    prot = Protocol(0.1, 0.2, 2.2, math.pi, fill=f)
    m = get_method("exact")
    out, st = m.iterate_record(pts, prot.record, 1)
    n_ok = 0
    for i, p in enumerate(pts):
        q, s = fc.period_map(p, 0.1, 0.2, 2.2, math.pi, ys)
        assert (st[i] != 0) == (s == fc.CORNER)
        if st[i] == 0:
            r = nf.period_map(p, 0.1, 0.2, 2.2, math.pi, ys)
            assert np.max(np.abs(out[i] - r)) < 1e-8
            assert np.max(np.abs(out[i] - np.array(q))) < 1e-12
            n_ok += 1
    assert n_ok >= 8
    # the inverse on the driver: one period forward and back (as the reference's 1e-11)
    many = np.array(nf.random_filled(rng, 500, ys))
    fw, s1 = m.iterate_record(many, prot.record, 1)
    ok = s1 == 0
    back, s2 = m.iterate_record(fw[ok], prot.record, -1)
    assert not s2.any()
    assert np.max(np.abs(back - many[ok])) < 1e-11
    assert ok.mean() > (0.9 if f < 0.5 else 1.0 - 1e-12)


@pytest.mark.parametrize("f", FILLS)
def test_exact32_at_any_fill(f):
    ys = fc.surface_height(f)
    rng = np.random.default_rng(11)
    pts = np.array(nf.random_filled(rng, 2000, ys, margin=1e-3))
    R = param_record(0.15, 0.15, 2.5, 2.5, f)
    assert R[0, YS] == ys
    o64, s64 = get_method("exact").iterate_record(pts, R, 1)
    o32, s32 = get_method("exact32").iterate_record(pts, R, 1)
    ok = (s64 == 0) & (s32 == 0)
    assert ok.mean() > 0.97
    err = np.max(np.abs(o32[ok].astype(np.float64) - o64[ok]))
    assert err < 2e-4, err            # float32: ~1e-6 typical, larger near the chord ends


def test_corner_lanes_stop_and_are_refused():
    import tumblerstudy as ts

    ys = fc.surface_height(0.3)
    # on the free surface at f < 1/2: every point is CORNER (docs/fill_fraction.md, 1.3)
    p = np.array([[0.1, ys, 0.2]])
    out, st = get_method("exact").iterate_record(p, param_record(0.1, 0.1, 2.0, 2.0, 0.3), 3)
    assert st[0] == CORNER and np.array_equal(out[0], p[0])
    with pytest.raises(RuntimeError, match="corner"):
        ts.iterate(p, Protocol(0.1, 0.1, 2.0, 2.0, fill=0.3), 3)


def test_ode_methods_refuse_fill():
    with pytest.raises(ValueError, match="fill = 0.4"):
        get_method("rk4", dt=1e-3).iterate_record(np.zeros((1, 3)) - [0, 0.5, 0],
                                                  param_record(0.1, 0.1, 2.0, 2.0, 0.4), 1)


def test_for_record_picks_the_half_full_type_only_for_all_half_full_records():
    """``for_record``: the half-full kernel type (no fill lanes compiled) exactly when every
    row has ``ys == 0``; any fill row, or another method, keeps the kernel as given."""
    from tumblerstudy.model import stepper as st
    from tumblerstudy.protocol import param_record

    half = param_record([0.15, 0.15], [0.15, 0.165], [np.pi] * 2, [np.pi] * 2)
    mixed = param_record([0.15, 0.15], [0.15, 0.165], [np.pi] * 2, [np.pi] * 2, fill=[0.5, 0.4])
    assert type(st.for_record(st.ClosedForm(0), half)) is st.ClosedFormHalf
    assert type(st.for_record(st.ClosedForm32(0), half)) is st.ClosedFormHalf32
    assert st.lane_dtype(st.for_record(st.ClosedForm32(0), half)) == np.float32
    for k in (st.ClosedForm(0), st.ClosedForm32(0)):
        assert st.for_record(k, mixed) is k
    fast = st.ClosedFormFast(0)
    assert st.for_record(fast, half) is fast
