"""The numpy twin of the exact map and of escape_rate (issue 22: a small study compiles nothing)
gives the compiled kernels' numbers bit for bit.

Independent of the twin's own code: every comparison is against the Numba kernels
(``ts.iterate``, the detmath array loops, ``escape.chunk_statistics`` on the driver), at the
seams of the closed form (theta = 0, eps pi, 2 pi; eps_x = eps_z; the wall, the free surface,
the interface, the poles) and of the statistics (one or two tracers, a window longer than the
run, more dispersion lags than periods, both seedings).  A chaotic orbit turns any last-bit
difference into a visible one within tens of periods, so bit equality after 60 periods is a
strong check of the operation order.
"""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy import closed_form_numpy as cfn
from tumblerstudy.model import detmath, fastmath, precision
from tumblerstudy.scenes import escape, escape_estimators, escape_finish, escape_numpy


def _ball(rng, n):
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    p *= rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    p[:, 1] = -np.abs(p[:, 1])
    return p


def _seams():
    """Points on the wall, the free surface, near the poles and on the interface of eps 0.15."""
    t = np.linspace(-1, 1, 41)
    wall = np.column_stack([np.sin(2 * t), -np.abs(np.cos(2 * t)) * np.cos(t),
                            -np.abs(np.cos(2 * t)) * np.sin(t)])
    wall /= np.linalg.norm(wall, axis=1)[:, None]
    surface = np.column_stack([0.9 * t, np.zeros_like(t), 0.4 * t[::-1]])
    poles = np.array([[0, -1e-9, 1.0 - 1e-12], [1.0 - 1e-12, -1e-9, 0], [0, 0, 1.0],
                      [1.0, 0, 0], [0, -1.0, 0], [0, 0, 0]])
    a = 0.8 * t
    iface = np.column_stack([a, -0.15 * np.sqrt(np.maximum(0.81 - a * a, 0)), 0.3 * t])
    return np.vstack([wall, surface, poles, iface])


def test_constants_are_the_kernels():
    assert cfn.PI == precision.PI and cfn.WALL_SNAP == precision.WALL_SNAP
    for name in ("PIO2_HI", "PIO2_LO", "PIO4_HI", "PIO4_LO", "TAN_PI8", "TAN_3PI8", "TWO_OVER_PI",
                 "SPLITTER", "SPLIT_MAX"):
        assert getattr(cfn, name) == getattr(fastmath, name), name
    assert cfn.S == tuple(getattr(fastmath, f"S{i}") for i in range(1, 7))
    assert cfn.C == tuple(getattr(fastmath, f"C{i}") for i in range(1, 7))
    assert cfn.P == tuple(getattr(fastmath, f"P{i}") for i in range(1, 12))
    assert cfn.TWO_PI == detmath.TWO_PI
    from tumblerstudy.dynamics import seeds
    assert escape_numpy._GOLDEN_TURN == seeds._GOLDEN_TURN


def test_polynomials_are_the_kernels_bit_for_bit():
    rng = np.random.default_rng(3)
    x = np.concatenate([np.linspace(-2.3, 2.3, 20001), rng.uniform(-2.35, 2.35, 5000),
                        [0.0, -0.0, math.pi / 4, -math.pi / 4, math.pi / 2, 1e-300]])
    u = np.concatenate([rng.uniform(-50, 50, 5000), np.arange(-8, 9) / 8.0, [1e-17, 0.5, -0.5]])
    s, c = detmath.sincos_turn_array(u)
    s2, c2 = cfn.sincos_turn(u)
    np.testing.assert_array_equal(s, s2)
    np.testing.assert_array_equal(c, c2)
    y = np.concatenate([x, 10.0 ** rng.uniform(-300, 300, 3000) * rng.choice([-1, 1], 3000)])
    xs = np.abs(np.concatenate([x[::-1], 10.0 ** rng.uniform(-300, 300, 3000)]))
    np.testing.assert_array_equal(detmath.atan2_xpos_array(y, xs), cfn.atan2_xpos(y, xs))
    np.testing.assert_array_equal(detmath.atan2_xpos_array(y, 0 * xs), cfn.atan2_xpos(y, 0 * xs))
    # sincos alone, through the kernels' sin of sincos_turn's reduced argument
    w = x / (2 * math.pi * 8)
    s, c = detmath.sincos_turn_array(w)
    np.testing.assert_array_equal((s, c), cfn.sincos_turn(w))


PROTOCOLS = [  # eps_z, eps_x, theta_z, theta_x: generic, the seams of theta, symmetric, thick
    (0.15, 0.165, math.pi, math.pi), (0.1, 0.3, 0.7, 2.9), (0.5, 0.5, 0.0, 1.0),
    (0.2, 0.2, 0.2 * math.pi, 2 * math.pi), (0.05, 0.45, (1 + 0.05) * math.pi, 0.0),
    (0.3, 0.12, 6.0, 0.01)]


@pytest.mark.parametrize("prot", PROTOCOLS)
def test_map_is_ts_iterate_bit_for_bit(prot, lanes_backend):
    from tumblerstudy.model.api import as_points

    # ts.iterate first rounds points a few ulps off the ball onto it (as_points): both start there
    pts = as_points(np.vstack([_ball(np.random.default_rng(7), 1500), _seams()]))[0]
    e = [np.full(len(pts), v) for v in prot]
    for n in (1, 3, 60):
        ref = ts.iterate(pts, dict(zip(("eps_z", "eps_x", "theta_z", "theta_x"), prot)), n)
        np.testing.assert_array_equal(cfn.iterate(pts, *e, n), ref, err_msg=f"{prot} n={n}")


def test_bulk_radius_is_the_kernels():
    pts = np.vstack([_ball(np.random.default_rng(8), 3000), _seams()])
    from tumblerstudy.model.closed_form import bulk_radius_bf

    for eps in (0.05, 0.15, 0.5):
        ref = np.array([bulk_radius_bf(x, y, z, eps) for x, y, z in pts])
        got = cfn.bulk_radius(pts[:, 0], pts[:, 1], pts[:, 2], np.full(len(pts), eps))
        np.testing.assert_array_equal(got, ref)


def _grid(ez, ratios, rbars, tz=math.pi, tx=math.pi):
    ex, rb = np.meshgrid(ez * np.asarray(ratios), rbars, indexing="ij")
    n = ex.size
    return np.column_stack([np.full(n, ez), ex.ravel(), np.full(n, tz), np.full(n, tx),
                            rb.ravel()])


CASES = [  # (rows, tracers, periods, seeding, window, band, lags, tolerance)
    (_grid(0.15, np.linspace(1, 1.1, 6), [0.6, 0.7, 0.8, 0.9]), 20, 300, "transect", 10, 0.01,
     50, 1e-6),                                                    # the quickstart, shorter
    (_grid(0.15, [1.0, 1.05], [0.5, 0.95]), 3, 40, "uniform", 7, 0.01, 50, 1e-6),
    (_grid(0.15, [1.0], [0.9]), 2, 25, "transect", 10, 1e-4, 50, 1e-9),   # symmetric: round-off
    (_grid(0.2, [1.2], [0.7], tz=0.0, tx=2 * math.pi), 1, 12, "transect", 100, 0.01, 50, 1e-6),
    (_grid(0.1, [0.9, 1.5], [0.3, 0.99], tz=0.31, tx=5.0), 5, 80, "uniform", 1, 0.001, 4, 1e-6),
    (_grid(0.3, [1.1], [0.8]), 33, 9, "transect", 3, 0.01, 3, 1e-6),
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_escape_rate_is_the_kernels_bit_for_bit(case, lanes_backend):
    P, nt, periods, seeding, window, band, lags, tol = CASES[case]
    got = escape_numpy.chunk_statistics(P, nt, periods, seeding, min(window, periods), band, lags,
                                        tol)
    ref = escape.chunk_statistics(P, nt, periods, seeding, min(window, periods), band, lags, tol,
                                  method={"kind": "exact"}, lanes="numba")
    assert set(got) == set(ref)
    for k in ref:
        np.testing.assert_array_equal(got[k], ref[k], err_msg=k)
        assert got[k].dtype == ref[k].dtype, k


def test_dispersion_fit_is_the_kernels():
    rng = np.random.default_rng(11)
    rows = [rng.uniform(0, 1, 50) * 1e-4, np.zeros(50), rng.uniform(0, 1e-32, 20),
            np.where(np.arange(30) > 5, 1e-6 * np.arange(30) ** 1.5, 0.0), rng.uniform(0, 1, 3),
            np.array([1e-3, np.nan, 2e-3, 3e-3]), rng.uniform(0, 1, 2)]
    for r in rows:
        ref = escape_finish._dispersion_row(r * 7.0, 7)
        got = escape_numpy.dispersion_row(r * 7.0 / 7, escape_estimators.MSD_ROUNDOFF)
        np.testing.assert_array_equal(np.array(got), np.array(ref))


def test_eligible():
    P = np.zeros((24, 5))
    assert escape_numpy.eligible(P, None, 20, 1000, {"kind": "exact"})
    assert escape_numpy.eligible(P, np.full(24, 0.5), 20, 1000, None)
    assert not escape_numpy.eligible(P, np.full(24, 0.4), 20, 1000, None)
    assert not escape_numpy.eligible(P, None, 20, 1000, {"kind": "exact32"})
    assert not escape_numpy.eligible(P, None, 20, 1000, {"kind": "exact", "device": "cuda"})
    assert not escape_numpy.eligible(np.zeros((10_000, 5)), None, 20, 1000, None)


def test_small_study_compiles_nothing(tmp_path):
    """The quickstart's shape from a cold Numba cache: no notice, no kernel compiled (no index
    file written), and the archive's numbers those of the compiled kernel."""
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "s"\n[grid]\neps_z = 0.15\neps_x = [0.15, 0.165]\n'
                     'theta_z = "pi"\ntheta_x = "pi"\nrbar = [0.7, 0.9]\n'
                     '[outputs]\nescape_rate = {tracers = 6, periods = 200}\n')
    cache = tmp_path / "cache"
    cache.mkdir()
    env = {"NUMBA_CACHE_DIR": str(cache), "PATH": "/usr/bin:/bin"}
    res = subprocess.run([sys.executable, "-m", "tumblerstudy", "run", str(study), "-o",
                          str(tmp_path / "s.nc"), "--executor", "inline"], capture_output=True,
                         text=True, env=env, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "compiling" not in res.stderr
    assert not list(cache.rglob("*.nbi")), sorted(p.name for p in cache.rglob("*.nbi"))
    import xarray as xr
    with xr.open_dataset(tmp_path / "s.nc") as ds:
        v = ds["escape_slope"].squeeze(["eps_z", "theta_z", "theta_x"])
        got = v.transpose("eps_x", "rbar", "tracer").values.reshape(4, 6)
        P = np.array([[0.15, ex, math.pi, math.pi, rb] for ex in ds.eps_x.values
                      for rb in ds.rbar.values])
    ref = escape.chunk_statistics(P, 6, 200, "transect", 10, 0.01, 50, 1e-6,
                                  method={"kind": "exact"}, lanes="numba")
    np.testing.assert_array_equal(got, ref["escape_slope"])


def test_tables_read_without_numba_agree_with_their_sources():
    """What the uncompiled path knows without importing the kernels: the output -> module
    table of the registry, the seedings, the method names and devices."""
    from tumblerstudy import method_names
    from tumblerstudy.dynamics import seeds
    from tumblerstudy.model import integrators
    from tumblerstudy.model.backends import device
    from tumblerstudy.scenes import BUILTIN_OUTPUTS, load_builtin_outputs
    from tumblerstudy.scenes.base import _REGISTRY, _is_builtin

    load_builtin_outputs()
    where = {}
    for name, out in _REGISTRY.items():
        if _is_builtin(out):
            fn = out.compute_chunk if out.compute_chunk is not None else out.compute
            where[name] = fn.__module__.rsplit(".", 1)[1]
    assert where == BUILTIN_OUTPUTS
    assert escape_numpy.SEEDINGS == seeds.SEEDINGS
    assert method_names.METHOD_KINDS == tuple(integrators.METHODS)
    assert method_names.DEVICES == device.DEVICES
    assert method_names.is_plain_exact({"kind": "exact"}) and method_names.is_plain_exact(None)
    assert not method_names.is_plain_exact({"kind": "exact", "device": "cuda"})
    assert not method_names.is_plain_exact({"kind": "rk4", "dt": 0.01})


# --- poincare ---------------------------------------------------------------------------

from tumblerstudy.scenes import poincare, poincare_numpy  # noqa: E402

_PKN = dict(tracers=5, periods=60, every=1, first=0, seeding="transect", points=[])
POINCARE_CASES = [
    # (rows (eps_z, eps_x, theta_z, theta_x, rbar), knobs, part)
    ([[0.15, 0.165, math.pi, math.pi, 0.9], [0.15, 0.15, math.pi, math.pi, 0.6]], _PKN, None),
    ([[0.15, 0.1515, math.pi, math.pi / 2, 0.62]], dict(_PKN, seeding="uniform", tracers=7,
                                                         every=7, first=3), None),
    ([[0.1, 0.2, 0.0, 2 * math.pi, 0.8], [0.2, 0.1, math.pi / 3, 0.0, 0.5]],
     dict(_PKN, seeding="points", points=[[0.1, -0.5, 0.2], [0.0, -0.999, 0.0],
                                          [0.3, -1e-9, -0.4], [0.0, 0.0, 0.0]]), None),
    ([[0.15, 0.165, math.pi, math.pi, 0.9]], dict(_PKN, periods=0), None),
    ([[0.15, 0.165, math.pi, math.pi, 0.9]], dict(_PKN, periods=40, every=40), None),
    ([[0.15, 0.165, math.pi, math.pi, 0.9], [0.15, 0.16, math.pi, 2.0, 0.7]],
     dict(_PKN, tracers=9), (2, 6)),
]


@pytest.mark.parametrize("case", range(len(POINCARE_CASES)))
def test_poincare_is_the_kernels_bit_for_bit(case, lanes_backend):
    """Positions and bulk radii of every stored period, numpy lanes against the Numba driver
    (seedings transect, uniform and points -- a pole and the centre among them --, every and
    first, zero periods, a single stored period, a part of a split point, theta = 0 and 2 pi)."""
    rows, knobs, part = POINCARE_CASES[case]
    P = np.array(rows)
    pos, rad = poincare.poincare_points(P, knobs, {"kind": "exact"}, part, lanes="auto")
    ref_pos, ref_rad = poincare.poincare_points(P, knobs, {"kind": "exact"}, part, lanes="numba")
    assert pos.shape == ref_pos.shape and rad.shape == ref_rad.shape
    np.testing.assert_array_equal(pos, ref_pos)
    np.testing.assert_array_equal(rad, ref_rad)


def test_poincare_eligible():
    assert poincare_numpy.eligible(9, 20, 500, None)
    assert poincare_numpy.eligible(9, 20, 500, {"kind": "exact", "lanes": "numpy"})
    assert not poincare_numpy.eligible(9, 20, 500, {"kind": "exact", "lanes": "numba"})
    assert not poincare_numpy.eligible(9, 20, 500, {"kind": "exact32"})
    assert not poincare_numpy.eligible(9, 20, 500, None, np.full(9, 0.4))
    assert not poincare_numpy.eligible(1000, 20, 500, None)


def test_small_poincare_study_compiles_nothing(tmp_path):
    """Notebook 05's first study (Fig. psecs_wns) from a cold Numba cache and without Numba in
    the process: no kernel compiled, no notice, the archive's numbers the compiled kernel's."""
    study = tmp_path / "p.toml"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, "studies", "figure_psecs_wns.toml")) as fh:
        text = fh.read()
    assert "tracers = 20, periods = 500" in text
    study.write_text(text.replace("tracers = 20, periods = 500", "tracers = 6, periods = 120"))
    cache = tmp_path / "cache"
    cache.mkdir()
    code = ("import sys; from tumblerstudy.cli import main; rc = main(sys.argv[1:]); "
            "print('NUMBA', 'numba' in sys.modules); sys.exit(rc)")
    res = subprocess.run([sys.executable, "-c", code, "run", str(study), "-o",
                          str(tmp_path / "p.nc")], capture_output=True, text=True,
                         env={"NUMBA_CACHE_DIR": str(cache), "PATH": "/usr/bin:/bin"},
                         cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "NUMBA False" in res.stdout and "compiling" not in res.stderr
    assert not list(cache.rglob("*.nbi"))
    import xarray as xr
    with xr.open_dataset(tmp_path / "p.nc") as ds:
        sq = ds.squeeze(["eps_z", "theta_z", "theta_x"])
        got = sq["poincare_position"].transpose("eps_x", "rbar", "tracer", "period",
                                                "coord").values
        rad = sq["poincare_bulk_radius"].transpose("eps_x", "rbar", "tracer", "period").values
        P = np.array([[0.15, ex, math.pi, math.pi, rb] for ex in sq.eps_x.values
                      for rb in sq.rbar.values])
        shape = (sq.eps_x.size, sq.rbar.size)
    kn = dict(_PKN, tracers=6, periods=120)
    ref_pos, ref_rad = poincare.poincare_points(P, kn, {"kind": "exact"}, lanes="numba")
    np.testing.assert_array_equal(got, ref_pos.reshape(shape + ref_pos.shape[1:]))
    np.testing.assert_array_equal(rad, ref_rad.reshape(shape + ref_rad.shape[1:]))
