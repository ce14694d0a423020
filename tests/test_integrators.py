"""Alternative integrators (issue 5): orders, precision, stiffness, seams, registry.

Every accuracy claim is checked against the exact map (float64) or fitted from a
ladder of settings; the ODE tests use few points and few periods to stay fast.
"""

from __future__ import annotations

import math
import re

import numba
import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy.model import exact
from tumblerstudy.model import integrators as I

from naive_mp import seam_points

PI = math.pi
U32 = float(np.finfo(np.float32).eps)


def ball(rng, n):
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    p *= rng.random(n)[:, None] ** (1 / 3)
    p[:, 1] = -np.abs(p[:, 1])
    return p


def interior(rng, n, eps):
    """Points away from the wall (|X| < 0.9) and from the free surface."""
    p = ball(rng, 4 * n)
    keep = (np.linalg.norm(p, axis=1) < 0.9) & (p[:, 1] < -0.01)
    return np.ascontiguousarray(p[keep][:n])


def single_axis(m, pts, eps, theta, axis=0):
    """One rotation with Method ``m`` (ODE methods); returns (out, status, nsteps)."""
    out = np.empty_like(pts)
    st = np.zeros(pts.shape[0], np.int8)
    ns = np.zeros(pts.shape[0], np.int64)
    c, dt, rtol, atol, loc, ms = m.params
    I.ode_single_axis_kernel(pts, eps, theta, axis, c, dt, rtol, atol, loc, ms, out, st, ns)
    return out, st, ns


def exact_single(pts, eps, theta, axis=0):
    out = np.empty_like(pts)
    exact.single_axis_kernel(pts, eps, theta, axis, out)
    return out


def assert_in_domain(out, tol=1e-12):
    out = np.asarray(out, dtype=np.float64)
    assert np.isfinite(out).all(), "NaN/inf escaped"
    r = np.linalg.norm(out.reshape(-1, 3), axis=1)
    assert r.max() <= 1.0 + tol, f"|X| = {r.max()!r} > 1"
    assert out.reshape(-1, 3)[:, 1].max() <= 0.0, "y > 0"


# ---------------------------------------------------------------------------
# registry and API
def test_unknown_method_lists_available():
    with pytest.raises(ValueError, match=r"unknown method 'rk5'.*exact.*exact32.*rk4.*dopri5"):
        I.get_method("rk5")


@pytest.mark.parametrize("name, kw, pat", [
    ("rk4", {"dt": 0.0}, r"rk4: setting 'dt' must be in \(0, 1\]"),
    ("rk4", {"dt": "a"}, r"'dt' must be a number"),
    ("rk4", {"interface": "jump"}, r"'interface' must be one of \['locate', 'step'\]"),
    ("rk4", {"rtol": 1e-6}, r"rk4: unknown setting\(s\) 'rtol'; allowed: dt, interface"),
    ("dopri5", {"rtol": 1.0}, r"dopri5: setting 'rtol' must be in \[1e-14, 0.1\]"),
    ("dopri5", {"atol": -1.0}, r"'atol' must be in"),
    ("dopri5", {"max_steps": 2.5}, r"'max_steps' must be an integer"),
    ("exact", {"dt": 1e-3}, r"exact: unknown setting\(s\) 'dt'; allowed: none"),
])
def test_settings_validated_with_names(name, kw, pat):
    with pytest.raises(ValueError, match=pat):
        I.get_method(name, **kw)


def test_api_dispatch_and_defaults():
    p = ts.Protocol(0.15, 0.15, PI, PI)
    pts = ball(np.random.default_rng(0), 5)
    np.testing.assert_array_equal(ts.iterate(pts, p, 3), ts.iterate(pts, p, 3, method="exact"))
    a = ts.iterate(pts, p, 2, method="rk4", dt=2e-3)
    b = I.get_method("rk4", dt=2e-3).iterate(pts, 0.15, 0.15, PI, PI, 2)
    np.testing.assert_array_equal(a, b)
    assert ts.iterate(pts, p, 1, method="exact32").dtype == np.float32
    o = ts.orbit(pts[0], p, 3, method="dopri5", rtol=1e-9)
    assert o.shape == (4, 3)
    np.testing.assert_allclose(o, ts.orbit(pts[0], p, 3), atol=1e-7)
    assert I.method_settings("dopri5")["rtol"] == 1e-8
    with pytest.raises(ValueError, match="unknown method"):
        ts.iterate(pts, p, 1, method="euler")


@pytest.mark.parametrize("name, kw", [("exact", {}), ("exact32", {}), ("rk4", {"dt": 2e-3}),
                                      ("dopri5", {"rtol": 1e-9})])
def test_generic_period_map_matches_chunk_interface(name, kw):
    """The numba-level extension point gives what the chunk-level one gives."""
    m = I.get_method(name, **kw)
    pts = ball(np.random.default_rng(1), 6)

    @numba.njit
    def kern(pts, params, out):
        for i in range(pts.shape[0]):
            x, y, z = pts[i, 0], pts[i, 1], pts[i, 2]
            for _ in range(2):
                x, y, z, st = I.generic_period_map(x, y, z, 0.1, 0.2, 1.1 * PI, 0.8 * PI, params)
            out[i, 0], out[i, 1], out[i, 2] = x, y, z

    out = np.empty_like(pts)
    kern(pts, m.params, out)
    ref = m.iterate(pts, 0.1, 0.2, 1.1 * PI, 0.8 * PI, 2).astype(np.float64)
    tol = 1e-6 if name == "exact32" else 0.0  # chunk-level exact32 rounds into the domain
    np.testing.assert_allclose(out, ref, atol=tol, rtol=0)
    pm = m.period_map
    x, y, z = pm(*pts[0], 0.1, 0.2, 1.1 * PI, 0.8 * PI) if name != "exact32" else \
        pm(*[np.float32(v) for v in (*pts[0], 0.1, 0.2, 1.1 * PI, 0.8 * PI)])
    assert np.allclose((x, y, z), m.iterate(pts[:1], 0.1, 0.2, 1.1 * PI, 0.8 * PI, 1)[0],
                       atol=1e-6)


# ---------------------------------------------------------------------------
# exact32
def _core_ir(dispatcher):
    ir = "\n".join(dispatcher.inspect_llvm().values())
    bodies = re.findall(r'(define [^\n]*@"?([^\s"(]+)"?\(.*?\n\})', ir, re.S)
    core = [b for b, name in bodies if name.startswith("_ZN") and "cpython" not in name]
    assert core, "no compiled function bodies found"
    return "\n".join(core)


def test_exact32_has_no_float64_promotion():
    """Compile a fresh (uncached) float32 period of the one closed form and read its LLVM IR
    (``advance_rb`` and everything below it is inlined at numba-IR level, so it is all there)."""
    from tumblerstudy.model.closed_form import advance_rb

    @numba.njit(nogil=True, error_model="numpy")
    def period32(x, y, z, eps_z, eps_x, theta_z, theta_x):
        x, y, r = advance_rb(x, y, z, eps_z, theta_z)
        z, y, r = advance_rb(z, y, x, eps_x, theta_x)
        return x, y, z

    f = np.float32
    args = [f(v) for v in (0.3, -0.2, 0.1, 0.15, 0.2, 3.0, 2.0)]
    assert period32(*args) == I.period_map32(*args)
    ir = _core_ir(period32)
    assert "llvm.sqrt.f32" in ir and "fdiv float" in ir  # the inlined bodies are in it
    assert "double" not in ir and "fpext" not in ir
    # the detector does see a promotion (negative control)
    ctrl = numba.njit(lambda x: x * 0.5)
    ctrl(f(1.0))
    assert "double" in _core_ir(ctrl)


@pytest.mark.parametrize("prot", [(0.15, 0.15, PI, PI), (0.1, 0.2, 1.3 * PI, 0.7 * PI)])
def test_exact32_agrees_with_exact_to_float32_precision(prot):
    pts = ball(np.random.default_rng(2), 400)
    pts = pts[np.linalg.norm(pts, axis=1) < 0.99]  # the wall is ill-conditioned (see ULP table)
    p32 = pts.astype(np.float32)
    out = I.get_method("exact32").iterate(pts, *prot, 1)
    assert out.dtype == np.float32
    ref = ts.iterate(p32.astype(np.float64), prot, 1)  # exact map of the same float32 input
    err = np.abs(out.astype(np.float64) - ref).max(axis=1) / U32
    assert np.median(err) < 4.0
    assert np.percentile(err, 95) < 30.0
    assert err.max() < 300.0


def test_exact32_wall_and_free_surface_points():
    """Rounding a wall point to float32 leaves 1 - |X|^2 ~ 1e-7; without the float32 wall
    snap it would move on a streamline ~eps*sqrt(1e-7) off the wall (errors ~3e-4)."""
    cats = seam_points(0.15, np.random.default_rng(14), n_random=1, n_seam=100)
    for cat in ("wall", "free_surface"):
        pts = cats[cat]
        out = I.get_method("exact32").iterate(pts, 0.15, 0.15, PI, PI, 1).astype(np.float64)
        err = np.linalg.norm(out - ts.iterate(pts, (0.15, 0.15, PI, PI), 1), axis=1)
        assert np.median(err) < 1e-6 and err.max() < 2e-5, (cat, np.median(err), err.max())


def test_exact32_outputs_stay_in_domain_and_feed_back():
    rng = np.random.default_rng(3)
    pts = np.vstack(list(seam_points(0.15, rng, 50, 20).values()))
    m = I.get_method("exact32")
    out = m.iterate(pts, 0.15, 0.15, PI, PI, 3)
    assert_in_domain(out, tol=0.0)
    ts.iterate(out, (0.15, 0.15, PI, PI), 1)  # accepted by the float64 validation


# ---------------------------------------------------------------------------
# orders of convergence
def _fit_order(hs, errs):
    return np.polyfit(np.log(hs), np.log(errs), 1)[0]


@pytest.mark.parametrize("segment", ["bulk", "layer"])
def test_rk4_order_on_smooth_segments(segment):
    """Within one region the field is smooth: RK4 error ~ dt^4."""
    eps = 0.15
    rng = np.random.default_rng(4)
    if segment == "bulk":  # deep bulk points, rotated for less than their bulk time
        pts = interior(rng, 40, eps)
        pts = pts[pts[:, 1] < -0.5][:10]
        theta = 0.2
    else:  # layer points near their entry, rotated for a fraction of eps*pi
        x = rng.uniform(-0.6, -0.3, 10)
        z = rng.uniform(-0.3, 0.3, 10)
        d = eps * np.sqrt(1 - x * x - z * z)
        pts = np.column_stack([x, -d * rng.uniform(0.2, 0.8, 10), z])
        theta = 0.3 * eps * PI
    st_ex = exact_single(pts, eps, theta)
    lay0 = ts.in_layer(pts, eps)
    assert (lay0 == (segment == "layer")).all()
    assert (ts.in_layer(st_ex, eps) == lay0).all(), "segment must stay in one region"
    dts = np.array([theta / 4, theta / 8, theta / 16, theta / 32])
    errs = []
    for dt in dts:
        out, st, _ = single_axis(I.get_method("rk4", dt=dt, interface="step"), pts, eps, theta)
        assert (st == 0).all()
        errs.append(np.median(np.abs(out - st_ex).max(axis=1)))
    order = _fit_order(dts, errs)
    assert 3.7 < order < 4.3, (order, errs)


def test_rk4_locate_keeps_order_4_across_the_interface_and_step_drops_to_1():
    eps = 0.15
    pts = interior(np.random.default_rng(5), 12, eps)
    ref = exact_single(pts, eps, PI)  # a full rotation: every point crosses the interface
    dts = np.array([eps / 8, eps / 16, eps / 32, eps / 64])
    orders = {}
    for iface in ("locate", "step"):
        errs = []
        for dt in dts:
            out, st, _ = single_axis(I.get_method("rk4", dt=dt, interface=iface), pts, eps, PI)
            assert (st == 0).all()
            errs.append(np.median(np.abs(out - ref).max(axis=1)))
        orders[iface] = _fit_order(dts, errs)
    assert 3.6 < orders["locate"] < 4.4, orders
    assert 0.6 < orders["step"] < 1.6, orders


def test_dopri5_error_tracks_rtol():
    pts = interior(np.random.default_rng(6), 10, 0.15)
    ref = ts.iterate(pts, (0.15, 0.15, PI, PI), 1)
    rtols = np.array([1e-5, 1e-7, 1e-9])
    errs = []
    for rt in rtols:
        out = I.get_method("dopri5", rtol=rt, atol=rt * 1e-2).iterate(pts, 0.15, 0.15, PI, PI, 1)
        errs.append(np.median(np.abs(out - ref).max(axis=1)))
    slope = _fit_order(rtols, errs)
    assert 0.75 < slope < 1.25, (slope, errs)
    assert (np.array(errs) < 30 * rtols).all(), errs


# ---------------------------------------------------------------------------
# stiffness at small eps
@pytest.mark.parametrize("eps", [1e-3, 1e-2, 0.1, 0.5])
def test_rk4_refuses_too_large_dt(eps):
    pts = interior(np.random.default_rng(7), 3, eps)
    big = min(0.9, 0.6 * eps)  # just above the limit 0.5*eps
    with pytest.raises(I.StiffnessError, match=r"dt=.* too large for eps_z=.*dt <= 0.5\*eps"):
        ts.iterate(pts, (eps, eps, PI, PI), 1, method="rk4", dt=big)
    assert issubclass(I.StiffnessError, ValueError)
    # at the limit it runs: finite, in the domain, and not garbage
    dt = 0.5 * eps
    out = ts.iterate(pts, (eps, eps, PI / 3, PI / 3), 1, method="rk4", dt=dt)
    assert_in_domain(out)
    ref = ts.iterate(pts, (eps, eps, PI / 3, PI / 3), 1)
    assert np.abs(out - ref).max() < 0.1


def test_rk4_error_scales_with_dt_over_eps_not_eps_squared():
    """The documented limit: at fixed dt/eps the error is eps-independent (the layer
    turns at rate 1/eps); at fixed dt/eps^2 it would shrink strongly with eps."""
    med = []
    for eps in (0.02, 0.2):
        pts = interior(np.random.default_rng(8), 12, eps)
        ref = exact_single(pts, eps, PI / 2)
        out, _, _ = single_axis(I.get_method("rk4", dt=0.1 * eps), pts, eps, PI / 2)
        med.append(np.median(np.abs(out - ref).max(axis=1)))
    assert 0.1 < med[0] / med[1] < 10, med


@pytest.mark.parametrize("eps", [1e-3, 1e-2, 0.1, 0.5])
def test_dopri5_finishes_or_flags(eps):
    pts = interior(np.random.default_rng(9), 3, eps)
    prot = (eps, eps, PI / 2, PI / 2)
    out = ts.iterate(pts, prot, 1, method="dopri5", rtol=1e-7)
    assert_in_domain(out)
    assert np.abs(out - ts.iterate(pts, prot, 1)).max() < 1e-3
    with pytest.raises(I.NonConvergenceError, match=r"did not converge for 3 of 3 points"
                                                    r" \(3 max_steps exhausted\)") as ei:
        ts.iterate(pts, prot, 1, method="dopri5", max_steps=5)
    assert (ei.value.status == I.MAX_STEPS).all()
    assert_in_domain(ei.value.out)  # flagged points are frozen, finite, in the domain


def test_dopri5_step_underflow_is_flagged_not_nan():
    m = I.get_method("dopri5", rtol=1e-14, atol=1e-16)
    pts = np.array([[0.5, -0.1, 0.2]])
    out, st, _ = single_axis(m, pts, 1e-3, 2 * PI)
    assert np.isfinite(out).all()
    assert st[0] in (I.OK, I.STEP_UNDERFLOW, I.MAX_STEPS)


# ---------------------------------------------------------------------------
# extreme angles and seam points
METHODS = [("exact32", {}), ("rk4", {"dt": 5e-4}), ("rk4", {"dt": 5e-4, "interface": "step"}),
           ("dopri5", {"rtol": 1e-8})]


@pytest.mark.parametrize("name, kw", METHODS)
@pytest.mark.parametrize("theta", [0.0, 1e-12, 2 * PI, 50 * PI])
def test_extreme_angles(name, kw, theta):
    eps = 0.15 if theta < 10 else 0.5
    rng = np.random.default_rng(10)
    pts = np.vstack([interior(rng, 3, eps), [[0.0, -eps, 0.0], [0.3, 0.0, -0.2]]])
    m = I.get_method(name, **kw)
    out = m.iterate(pts, eps, eps, theta, theta, 1).astype(np.float64)
    assert_in_domain(out)
    ref = ts.iterate(pts, (eps, eps, theta, theta), 1)
    err = np.abs(out - ref).max(axis=1)
    if theta == 0.0:
        np.testing.assert_array_equal(out, pts.astype(m.dtype).astype(np.float64))
    tol = {"exact32": 1e-5, "rk4": 1e-6 if kw.get("interface") != "step" else 3e-2,
           "dopri5": 1e-5}[name]
    if theta > 10:  # 50 pi: ~50 circuits, error accumulates along the streamline
        tol *= 50
    assert np.median(err[:3]) < tol, err


@pytest.mark.parametrize("name, kw", METHODS + [("exact", {})])
def test_seam_points_no_nan_in_domain(name, kw):
    rng = np.random.default_rng(11)
    eps = 0.15
    cats = seam_points(eps, rng, n_random=10, n_seam=6)
    pts = np.vstack(list(cats.values()) + [np.array([[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0],
                                                     [-1.0, 0, 0], [0, -1.0, 0]])])
    m = I.get_method(name, **kw)
    for prot in [(eps, eps, PI, PI), (0.01, 0.3, 0.7 * PI, 1.2 * PI)]:
        if name == "rk4" and kw["dt"] > 0.5 * min(prot[:2]):
            continue
        out, st = m.iterate_status(pts, *prot, 2)
        assert (st == 0).all()
        assert_in_domain(out, tol=1e-12 if name != "exact32" else 0.0)
        ref = ts.iterate(pts, prot, 2)
        # seams are where the ODE field is non-Lipschitz (corner, wall): loose bound
        assert np.median(np.abs(out - ref).max(axis=1)) < 1e-2


@pytest.mark.parametrize("name, kw", [("rk4", {"dt": 1e-3}), ("dopri5", {})])
def test_stagnation_point_stays_fixed(name, kw):
    eps = 0.15
    z = np.array([0.0, 0.4, -0.8])
    pts = np.column_stack([np.zeros(3), -eps * np.sqrt(1 - z * z), z])
    out, st, _ = single_axis(I.get_method(name, **kw), pts, eps, 3.0)
    assert (st == 0).all()
    np.testing.assert_allclose(out, pts, atol=1e-7)


def test_inverse_ode_map_undoes_forward():
    pts = interior(np.random.default_rng(12), 5, 0.1)
    m = I.get_method("dopri5", rtol=1e-10, atol=1e-12)
    fwd = m.iterate(pts, 0.1, 0.15, PI, 0.8 * PI, 2)
    back = m.iterate(fwd, 0.1, 0.15, PI, 0.8 * PI, -2)
    np.testing.assert_allclose(back, pts, atol=1e-7)


# ---------------------------------------------------------------------------
# the trade-off measurement (tiny run: structure, not numbers)
def test_tradeoff_tiny_run_writes_archive_and_plot(tmp_path):
    import xarray as xr

    from tumblerstudy import tradeoff

    rows = [r for r in tradeoff.ladder(True) if r[2] in ("float64", "float32", "dt=0.01",
                                                          "rtol=1e-06")]
    ds = tradeoff.measure(quick=True, log=lambda s: None, rows=rows,
                          size_overrides=dict(tracers=12, drift_tracers=2, drift_periods=40,
                                              escape_tracers=3, escape_periods=20, repeats=1,
                                              time_target=0.005))
    assert set(ds.dims) >= {"method", "setting", "protocol"}
    ex = ds.sel({"method": "exact", "setting": 0})
    assert float(ex.err1_max.max()) == 0.0 and float(ex.err100_max.max()) == 0.0
    r4 = ds.sel({"method": "rk4", "setting": 0}).sel(protocol="nonsymmetric")
    assert 0 < float(r4.err1_median) < 1e-5
    assert float(ds.sel({"method": "dopri5", "setting": 0}).time_per_tracer_period) > 0
    out = tmp_path / "t.nc"
    ds.to_netcdf(out, engine="netcdf4")
    back = xr.open_dataset(out)
    assert str(back.setting_label.sel({"method": "rk4", "setting": 0}).values) == "dt=0.01"
    tradeoff.pareto_plot(ds, tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 1000
    assert "| rk4 | dt=0.01 |" in tradeoff.table(ds)


# ---------------------------------------------------------------------------
# the mpmath reference (tests/naive_mp.py) against the exact kernels
@pytest.mark.parametrize("eps, theta", [(0.15, PI), (0.05, 7.3), (0.4, 0.15 * PI)])
def test_exact_agrees_with_independent_mpmath_reference(eps, theta):
    from naive_mp import mp_advance, mp_period_map

    cats = seam_points(eps, np.random.default_rng(13), n_random=40, n_seam=8)
    # well-conditioned seams: a few ULPs; wall, corner, stagnation and poles are
    # non-Lipschitz points of the map (see benchmarks/TRADEOFF.md): ~sqrt(ulp)
    tol = {"random": 1e-13, "interface": 1e-13, "free_surface": 1e-13}
    for cat, P in cats.items():
        for x, y, z in P:
            c = exact.advance(x, y, z, eps, theta)
            r = mp_advance(x, y, z, eps, theta)
            err = max(abs(c[0] - float(r[0])), abs(c[1] - float(r[1])))
            assert err < tol.get(cat, 1e-6), (cat, (x, y, z), err)
    for x, y, z in cats["random"][:10]:
        c = exact.period_map(x, y, z, 0.1, 0.2, 1.3 * PI, 0.7 * PI)
        r = mp_period_map(x, y, z, 0.1, 0.2, 1.3 * PI, 0.7 * PI)
        assert max(abs(a - float(b)) for a, b in zip(c, r)) < 1e-13
