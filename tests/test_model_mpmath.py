"""The float64 exact advance against a 50-digit mpmath evaluation of Appendix A, at every seam.

Away from the seams the kernel must agree to ~1e-13 absolute.  At three seams the map
itself is not Lipschitz, so no float64 algorithm can be accurate there in the forward
sense:

* the wall (streamline label D = L^2 - A^2 -> 0): the period has dT/dD ~ 1/sqrt(D);
* the stagnation line (0, -eps L, z): the bulk circle is tangent to the interface there,
  so a point at distance d from it lies on a streamline of size ~ sqrt(d);
* the poles |z| -> 1: L = sqrt(1 - z^2).

There the test is one of backward stability: the kernel's result must be within the
spread of the exact results for inputs perturbed by a few ulps (plus 1e-13), i.e. the
kernel is exact for a nearby input.  That bound is computed in mpmath, independently of
the kernel.
"""

import math

import mpmath as mp
import numpy as np
import pytest

import tumblerstudy as ts

from naive_mp import mp_advance

EPS = 0.15


def _near_seams(rng, eps, n=6):
    z = rng.uniform(-0.9, 0.9, n)
    x = rng.uniform(-0.8, 0.8, n) * np.sqrt(1 - z * z)
    L = np.sqrt(1 - z * z)
    dl = eps * np.sqrt(L * L - x * x)
    d = 10.0 ** -rng.uniform(3, 12, n)
    wall = -np.sqrt(L * L - x * x)
    return {
        "interface_below": np.column_stack([x, -dl - d, z]),
        "interface_above": np.column_stack([x, -dl + d * dl, z]),
        "free_surface": np.column_stack([x, -d * dl, z]),
        "wall": np.column_stack([x, wall * (1 - d), z]),
        "stagnation": np.column_stack([d * L, -eps * L * (1 + d), z]),
        "pole": np.column_stack([0.3 * np.sqrt(d * (2 - d)), -0.5 * np.sqrt(d * (2 - d)), 1 - d]),
    }


LIPSCHITZ = {"interface_below", "interface_above", "free_surface"}


def _mp(a, y, b, theta):
    r = mp_advance(a, y, b, EPS, theta, dps=50)
    return np.array([float(r[0]), float(r[1])])


@pytest.mark.parametrize("theta", [EPS * math.pi, math.pi, (1 + EPS) * math.pi, 7.7 * math.pi])
def test_exact_advance_against_mpmath_at_seams(theta):
    rng = np.random.default_rng(int(theta * 1000))
    for name, pts in _near_seams(rng, EPS).items():
        got = ts.rotate(pts, EPS, theta, "z")
        for p, g in zip(pts, got):
            ref = _mp(p[0], p[1], p[2], theta)
            err = np.abs(g[:2] - ref).max()
            if name in LIPSCHITZ:
                assert err <= 1e-13, (name, p, err)
                continue
            # backward stability: spread of exact results over 4-ulp input perturbations
            spread = 0.0
            for j in range(3):
                for sgn in (-1, 1):
                    q = p.copy()
                    q[j] = q[j] + sgn * 4 * np.spacing(abs(q[j]) + 1e-300)
                    if q @ q > 1 or q[1] > 0:
                        continue
                    spread = max(spread, np.abs(_mp(q[0], q[1], q[2], theta) - ref).max())
            assert err <= 1e-13 + spread, (name, p, err, spread)


def test_mpmath_reference_agrees_with_paper_period_formula():
    """Sanity of the reference itself: a bulk point returns after its Eq. period time."""
    x, y, z = 0.2, -0.6, 0.3
    L2 = 1 - z * z
    x1 = -math.sqrt(((x * x + y * y) - EPS ** 2 * L2) / (1 - EPS ** 2))   # Eq. x1_from_sbr
    y1 = -EPS * math.sqrt(L2 - x1 * x1)
    with mp.workdps(50):
        T = -2 * mp.asin(x1 / mp.sqrt(x1 * x1 + y1 * y1)) + EPS * mp.pi   # Eq. period
        back = mp_advance(x, y, z, EPS, T)
    assert abs(float(back[0]) - x) < 1e-14 and abs(float(back[1]) - y) < 1e-14
