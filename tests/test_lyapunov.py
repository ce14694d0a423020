"""Finite-time Lyapunov exponents (tumblerstudy.dynamics.lyapunov, output ``lyapunov``).

References: an independent two-trajectory (Benettin) estimate in plain numpy on
``ts.iterate``; a linear hyperbolic map with a known exponent through the same tangent
code; the regular protocol theta_x = 0 (a single-axis rotation is a twist map of each
streamline: no chaos); the elliptic point of the shell rbar = 0.62 (analytic, §4.2).
"""

import math

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy import analytic
from tumblerstudy.dynamics.lyapunov import linear_map_lyapunov, lyapunov
from tumblerstudy.dynamics.seeds import seed_points

SYM = ts.Protocol(eps_z=0.15, eps_x=0.15, theta_z=math.pi, theta_x=math.pi)


def _seeds(rbar, n, eps=0.15):
    out = np.empty((n, 3))
    seed_points(rbar, eps, n, 1, out)
    return out


def _benettin(points, protocol, n, d0=1e-8, v=(0.6, -0.48, 0.64)):
    """Two nearby trajectories of the exact map, the companion pulled back to d0 each period."""
    v = np.asarray(v, float) / np.linalg.norm(v)
    x = np.array(points, float)
    y = x + d0 * v
    s = np.zeros(len(x))
    for _ in range(n):
        x = ts.iterate(x, protocol, 1)
        y = ts.iterate(y, protocol, 1)
        dv = y - x
        d = np.linalg.norm(dv, axis=1)
        s += np.log(d / d0)
        y = x + dv * (d0 / d)[:, None]
    return s / n


def test_against_two_trajectory_estimate():
    pts = _seeds(0.62, 8)
    n = 300
    ref = _benettin(pts, SYM, n)
    got = lyapunov(pts, SYM, n).exponent
    # same orbit, tangent (central, h = 1e-7) vs secant (forward, d0 = 1e-8):
    # the finite-time exponents agree far below their spread over tracers
    assert np.all(np.abs(got - ref) < 1e-5), np.abs(got - ref).max()
    assert ref.max() > 0.1  # the comparison includes chaotic tracers


@pytest.mark.parametrize("M", [
    [[2, 1, 0], [1, 1, 0], [0, 0, 1]],                  # Arnold's cat map x a neutral direction
    [[3, 2, 1], [1, 2, 1], [1, 1, 1]],                  # a 3D integer matrix, det = 2
])
def test_linear_map_known_exponent(M):
    mu = np.abs(np.linalg.eigvals(np.asarray(M, float))).max()
    pts = np.random.default_rng(1).random((16, 3))
    lam, hist, ck = linear_map_lyapunov(pts, M, periods=4000, checkpoints=[100, 1000])
    # lambda_n = log(mu) + log|projection of v0 on the unstable direction| / n  (+ O(mu2/mu)^n)
    err = np.abs(hist - math.log(mu))
    assert np.all(err[:, -1] < 5.0 / 4000)
    assert np.all(err[:, -1] < err[:, 0] + 1e-12)  # converges with n


def test_theta_x_zero_has_no_chaotic_seeds():
    p = ts.Protocol(eps_z=0.15, eps_x=0.15, theta_z=math.pi, theta_x=0.0)
    res = lyapunov(_seeds(0.7, 48), p, 1000)
    n = res.checkpoints[-1]
    assert res.exponent.max() < 2.0 * math.log(n) / n     # the log(n)/n of a twist map
    assert not res.chaotic(0.05).any()


def test_elliptic_point_decays_and_sea_converges():
    sf = analytic.shell_fixed_points(0.15, math.pi, math.pi, 0.62)
    ell = sf.positions[np.asarray(sf.types) == "elliptic"]
    assert ell.shape == (2, 3)
    # a tracer close to (inside the island of) the elliptic point: an invariant circle
    near = ell[0] + np.array([0.01, 0.0, 0.0])
    near *= 0.62 / np.linalg.norm(near)
    res = lyapunov(np.vstack([ell, near]), SYM, 4000, checkpoints=[250, 1000])
    lam = res.history
    ck = res.checkpoints
    assert np.all(lam[:, -1] < 2.0 * math.log(ck[-1]) / ck[-1])
    assert np.all(np.diff(lam[2]) < 0)  # decreasing with n
    assert np.all(lam[2] * ck / np.log(ck) < 2.0)   # bounded by ~log(n)/n
    # chaotic sea of the same shell: positive and levels off between n = 2000 and 4000
    sea = lyapunov(_seeds(0.62, 64), SYM, 4000, checkpoints=[2000])
    chaotic = sea.exponent > 0.05
    assert chaotic.mean() > 0.5
    assert np.median(sea.exponent[chaotic]) > 0.1
    ratio = sea.history[chaotic, -1] / sea.history[chaotic, 0]
    assert abs(np.median(ratio) - 1.0) < 0.15       # not the 0.5 of log(n)/n decay


def test_bad_input():
    with pytest.raises(ValueError, match="periods"):
        lyapunov([[0.0, -0.5, 0.0]], SYM, 0)
    with pytest.raises(ValueError, match="h must"):
        lyapunov([[0.0, -0.5, 0.0]], SYM, 10, h=0.1)
    with pytest.raises(ValueError, match="outside"):
        lyapunov([[0.0, 0.5, 0.0]], SYM, 10)


def test_lyapunov_output():
    from tumblerstudy.scenes.base import get_output

    out = get_output("lyapunov")
    knobs = out.validate_knobs({"tracers": 24, "periods": 400, "store_tracers": True})
    # third point non-symmetric: seeds start on the shell and may leave it
    params = {"eps_z": np.array([0.15, 0.15, 0.15]), "eps_x": np.array([0.15, 0.15, 0.165]),
              "theta_z": np.array([math.pi, math.pi, math.pi]),
              "theta_x": np.array([math.pi, 0.0, math.pi]), "rbar": np.array([0.62, 0.62, 0.62])}
    r = out.run_chunk(params, knobs, {"kind": "exact"})
    assert r["chaotic_fraction"][0] > 0.4 and r["chaotic_fraction"][1] == 0.0
    assert np.isnan(r["lyapunov_median"][1])
    assert r["lyapunov_exponent"].shape == (3, 24)
    assert r["lyapunov_convergence"].shape == (3, 4)
    assert 0.0 < r["chaotic_fraction"][2] <= 1.0 and np.isfinite(r["lyapunov_exponent"][2]).all()
    lam = r["lyapunov_exponent"][0]
    assert r["lyapunov_median"][0] == pytest.approx(np.median(lam[lam > 0.05]))
    with pytest.raises(ValueError, match="rbar"):
        out.run_chunk({**params, "rbar": np.array([0.1, 0.1, 0.1])}, knobs, {"kind": "exact"})
