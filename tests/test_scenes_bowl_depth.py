"""Output ``bowl_depth``: numeric bowl depths on the column x = z = 0 vs Eq. c_bowls.

Independent checks: the paper's formula written out here (tan form of Eq. c_bowls),
the paper's number sqrt(c) = 0.5449... (Fig. psecs_dsnbf), scipy's brentq on the
public ``streamline_period``, and the exact rotation returning the point.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from tumblerstudy import rotate, streamline_period
from tumblerstudy.scenes import get_output
from tumblerstudy.scenes.bowl_depth import column_depth, numeric_bowl_depths

PI = math.pi


def c_paper(eps, theta):
    """Eq. c_bowls exactly as printed: eps^2 (1 + tan^2 phi) / (1 + eps^2 tan^2 phi)."""
    t2 = math.tan(0.5 * (theta - eps * PI)) ** 2
    return eps ** 2 * (1 + t2) / (1 + eps ** 2 * t2)


def test_paper_number():
    # Fig. psecs_dsnbf: sqrt(c1) = 0.5449... for theta = pi, eps = 0.15
    d = column_depth(0.15, PI)
    assert d == pytest.approx(math.sqrt(c_paper(0.15, PI)), abs=1e-14)
    assert 0.5449 < d < 0.5450


@pytest.mark.parametrize("eps", [0.01, 0.05, 0.15, 0.3, 0.5])
def test_numeric_equals_sqrt_c_inside_the_period_range(eps):
    # avoid phi = pi/2 exactly, where the printed tan form is 0*inf
    thetas = np.linspace(eps * PI, (1 + eps) * PI, 41)[:-1]
    d = numeric_bowl_depths(eps, thetas, 1)[:, 0]
    assert np.isfinite(d).all()
    ref = np.array([math.sqrt(c_paper(eps, t)) for t in thetas])
    assert np.max(np.abs(d - ref)) < 1e-12
    # monotone in theta (the period grows with depth)
    assert np.all(np.diff(d) > 0)


def test_brentq_on_public_period_agrees():
    eps, theta = 0.2, 0.9 * PI
    f = lambda d: float(streamline_period([0.0, -d, 0.0], eps, "z")) - theta  # noqa: E731
    ref = brentq(f, eps, 1.0, xtol=1e-15, rtol=1e-15)
    assert column_depth(eps, theta) == pytest.approx(ref, abs=1e-13)


def test_the_rotation_fixes_the_bowl_point():
    eps, theta = 0.15, 0.8 * PI
    d = column_depth(eps, theta)
    x = np.array([0.0, -d, 0.0])
    assert np.max(np.abs(rotate(x, eps, theta, "z") - x)) < 1e-12
    # a slightly deeper point is not fixed (the rotation is a twist)
    x2 = np.array([0.0, -d - 1e-3, 0.0])
    assert np.max(np.abs(rotate(x2, eps, theta, "z") - x2)) > 1e-5


@pytest.mark.parametrize("eps", [0.05, 0.15, 0.4])
def test_nan_outside_the_period_range(eps):
    below = [0.0, 0.5 * eps * PI, eps * PI * (1 - 1e-9)]
    above = [(1 + eps) * PI * (1 + 1e-9), 1.9 * PI, 2 * PI]
    for t in below + above:
        assert math.isnan(column_depth(eps, t)), t
        # the formula still gives a finite depth there: the comparison must show it
        assert 0.0 < c_paper(eps, t) <= 1.0


def test_end_points_of_the_period_range():
    eps = 0.15
    assert column_depth(eps, eps * PI) == eps             # stagnation point (0, -eps, 0)
    assert column_depth(eps, (1 + eps) * PI) == 1.0        # wall


def test_resonant_depths_have_period_theta_over_k():
    eps, theta = 0.15, PI
    d = numeric_bowl_depths(eps, theta, 8)
    ks = np.arange(1, 9)
    finite = np.isfinite(d)
    # k <= 6 exist (pi/6 >= 0.15 pi), k = 7, 8 do not (pi/7 < eps pi)
    assert finite.tolist() == [True] * 6 + [False] * 2
    for k, dk in zip(ks[finite], d[finite]):
        T = float(streamline_period([0.0, -dk, 0.0], eps, "z"))
        assert T == pytest.approx(theta / k, abs=1e-12)
        x = np.array([0.0, -dk, 0.0])
        assert np.max(np.abs(rotate(x, eps, theta, "z") - x)) < 1e-10
    assert np.all(np.diff(d[finite]) < 0)


def test_resonant_bowls_exist_beyond_the_k1_range():
    # theta in ((1+eps) pi, 2 pi]: no k = 1 bowl, but the k = 2 bowl exists
    eps, theta = 0.15, 1.8 * PI
    d = numeric_bowl_depths(eps, theta, 2)
    assert math.isnan(d[0]) and np.isfinite(d[1])
    assert d[1] == pytest.approx(math.sqrt(c_paper(eps, theta / 2)), abs=1e-12)


def test_output_variables_and_dependencies():
    out = get_output("bowl_depth")
    knobs = out.validate_knobs({"kmax": 4})
    assert out.extra_dims(knobs) == {"resonance": 3}
    for v in out.variables:
        deps = out.variable_dims(v)
        assert deps in (("eps_z", "theta_z"), ("eps_x", "theta_x")), v.name
        assert v.long_name and v.units and v.description
    names = {v.name for v in out.variables}
    for n in ("bowl_depth_z", "bowl_depth_x", "bowl_depth_z_analytic", "bowl_depth_x_analytic",
              "bowl_depth_z_resonant", "bowl_depth_x_resonant"):
        assert n in names
    p = {"eps_z": np.array([0.15, 0.3, 0.2]), "theta_z": np.array([PI, 0.1, 1.9 * PI]),
         "eps_x": np.array([0.15, 0.3, 0.2]), "theta_x": np.array([PI, 0.1, 1.9 * PI])}
    r = out.run_chunk(p, knobs, {"kind": "exact"})
    assert r["bowl_depth_z_resonant"].shape == (3, 3)
    np.testing.assert_array_equal(r["bowl_depth_z"], r["bowl_depth_x"])
    assert r["bowl_depth_z"][0] == pytest.approx(math.sqrt(c_paper(0.15, PI)), abs=1e-13)
    assert math.isnan(r["bowl_depth_z"][1]) and math.isnan(r["bowl_depth_z"][2])
    assert np.isfinite(r["bowl_depth_z_analytic"]).all()  # the analytic value stays
    assert r["bowl_z_analytic_valid"].tolist() == [1, 0, 0]
    np.testing.assert_allclose(r["bowl_depth_z_resonant"], r["bowl_depth_z_resonant_analytic"],
                               atol=1e-12, equal_nan=True)
    assert r["bowl_depth_z_period_residual"][0] < 1e-13
