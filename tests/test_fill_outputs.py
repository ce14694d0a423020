"""escape_rate at a fill other than 1/2 (docs/fill_fraction.md section 9): seeds below the free
surface, the symmetric case's invariant shells at every fill, corner-set tracers excluded, and a
study naming fill = 0.5 identical to one that does not name fill."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import tumblerstudy
from tumblerstudy.dynamics.seeds import seed_points_fill
from tumblerstudy.model.integrators import get_method
from tumblerstudy.model.geometry import surface_height
from tumblerstudy.protocol import param_record
from tumblerstudy.scenes import escape as es

STUDY = """
[study]
name = "fillout"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.165]
theta_z = "pi"
theta_x = [3.14159265358979, 2.2]
rbar = [0.6, 0.85]
{fill}
[outputs]
escape_rate = {{tracers = 6, periods = 60}}
"""


def _run(tmp_path, fill, name):
    p = tmp_path / f"{name}.toml"
    p.write_text(STUDY.format(fill=fill))
    return tumblerstudy.run_study(p, tmp_path / f"{name}.nc", client="inline")


@pytest.mark.parametrize("ys", [surface_height(0.3), surface_height(0.4), surface_height(0.6),
                                surface_height(0.7)])
def test_seeds_lie_below_the_surface_outside_the_layer(ys):
    """Every seed is on the shell and in the bulk of both rotations; the cap's edge is where the
    shell meets the interface y = ys - e sqrt(1 - ys^2 - q), found here by brentq."""
    e, rbar, n = 0.165, 0.8, 400
    out = np.empty((n, 3))
    seed_points_fill(rbar, e, ys, n, 1, out)
    x, y, z = out.T
    q = x * x + z * z
    assert np.allclose(x * x + y * y + z * z, rbar * rbar, atol=1e-12)
    assert np.all(y < ys - e * np.sqrt(1.0 - ys * ys - q))
    # the interface crossing on the lower half-shell (or the whole half if it lies above y = 0)
    g = lambda s: -math.sqrt(rbar * rbar - s) - (ys - e * math.sqrt(1.0 - ys * ys - s))
    qedge = brentq(g, 0.0, rbar * rbar) if g(rbar * rbar) > 0 else rbar * rbar
    assert q.max() <= qedge and q.max() > 0.98 * qedge


def test_rbar_bound_at_any_fill():
    P = np.array([[0.15, 0.15, math.pi, math.pi, 0.2]])
    with pytest.raises(ValueError, match=r"fill = 0.3 is outside the allowed range \(0\.4"):
        es.chunk_statistics(P, 4, 10, "transect", 10, 0.01, 5, 1e-6, None, fill=0.3)


def test_escape_rate_at_fill_through_run_study(tmp_path):
    ds = _run(tmp_path, "fill = [0.4, 0.6]", "f")
    assert ds["escape_rate"].sizes["fill"] == 2
    rate = ds["escape_rate"]
    assert np.isfinite(rate).all()
    # symmetric case: both rotations keep |X| (the invariant shells of §3 hold at every fill);
    # the rate is round-off, ~1e-17 per period
    sym = rate.sel(eps_x=0.15)
    assert float(sym.max()) < 1e-12
    non = rate.sel(eps_x=0.165)
    assert float(non.min()) > 1e-5


def test_half_full_named_equals_unnamed(tmp_path):
    a = _run(tmp_path, "", "a")
    b = _run(tmp_path, "fill = 0.5", "b")
    # the named grid value is a coordinate of size 1 (and in the study's fingerprint, which
    # covers the grid); no variable depends on it and every byte of every variable is the same
    assert set(a.data_vars) == set(b.data_vars) and b.sizes["fill"] == 1
    for v in a.data_vars:
        assert a[v].dims == b[v].dims and "fill" not in b[v].dims
        assert a[v].values.tobytes() == b[v].values.tobytes(), v
        sa, sb = ({k: str(x) for k, x in d[v].attrs.items()} for d in (a, b))
        assert sa == sb, v


def test_corner_tracers_are_excluded():
    """Below half full tracers whose layer streamline crosses the wall stop; the point's
    statistics are over the survivors, whose values equal those of the full run."""
    P = np.array([[0.3, 0.33, 2.0, 2.5, 0.9]])
    nt, n = 40, 300
    r = es.chunk_statistics(P, nt, n, "uniform", 10, 0.01, 50, 1e-6, None, fill=0.3)
    lost = np.isnan(r["escape_slope"][0])
    assert 0 < lost.sum() < nt
    R = param_record(0.3, 0.33, 2.0, 2.5, 0.3)
    flat = [np.empty(nt) for _ in range(4)]
    status = np.zeros(nt, dtype=np.int8)
    es.escape_run(get_method("exact").kernel, R, P, nt, n, 1, 10, 0.01, *flat,
                  np.zeros((1, es.NBINS), dtype=np.int64), np.zeros((1, 50)), status)
    assert np.array_equal(np.isin(status, es.LOST), lost)
    assert np.array_equal(flat[0][~lost], r["escape_slope"][0][~lost])


def test_all_lost_fails_in_one_line():
    P = np.array([[0.3, 0.33, 2.0, 2.5, 0.9]])
    with pytest.raises(RuntimeError, match="all 2 tracers of a point at fill = 0.3 were lost"):
        es.chunk_statistics(P, 2, 2000, "transect", 10, 0.01, 5, 1e-6, None, fill=0.3)
