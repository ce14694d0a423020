"""Island areas as intervals (tumblerstudy.dynamics.island_grid, output `islands` v3).

The check: an independent estimate of the regular area -- a grid of seeds on each sheet
built here from the surface's closed forms, each classified by a plain two-trajectory
(Benettin) exponent on ``ts.iterate``, regions grown from the elliptic points by a
breadth-first search written here -- falls inside the output's interval
``[island_region_area_lower, island_region_area_upper]`` at rbar = 0.565, 0.58, 0.62 on
the bowl (bulk sheet) and on the cap (theta_z = theta_x = pi, eps = 0.15).  The grid here
(spacing 0.0125) is offset from the output's (0.01); the fine one is tools/island_areas.py.
"""

import math
from collections import deque

import numpy as np
import pytest

import tumblerstudy as ts

EPS = 0.15
P = ts.Protocol(EPS, EPS, math.pi, math.pi)
H = 0.0125          # grid spacing of the independent estimate
N, EVERY = 1000, 10  # periods, renormalisation interval
THRESH = 0.02
D0 = 1e-8


def _sheet(rbar, sheet):
    """Seeds (x, y, z) on one sheet at the centres of an H grid, with the area of each cell."""
    Dlab = (1 - rbar ** 2) / (1 - EPS ** 2)
    rim2 = 1 - Dlab
    m = int(math.ceil(math.sqrt(rim2) / H))
    c = (np.arange(-m, m) + 0.5) * H
    X, Z = np.meshgrid(c, c, indexing="ij")

    def y_of(x, z):
        rho2 = x * x + z * z
        if sheet == 0:
            return -np.sqrt(np.clip(rbar ** 2 - rho2, 0, None))
        delta = EPS * np.sqrt(np.clip(1 - rho2, 0, None))
        # the layer root of y^2 + 2 delta y + eps^2 D = 0 nearer the free surface
        return -delta + np.sqrt(np.clip(delta ** 2 - EPS ** 2 * Dlab, 0, None))

    inside = X ** 2 + Z ** 2 < rim2
    Y = y_of(X, Z)
    e = 1e-6
    yx = (y_of(X + e, Z) - y_of(X - e, Z)) / (2 * e)
    yz = (y_of(X, Z + e) - y_of(X, Z - e)) / (2 * e)
    w = np.sqrt(1 + yx ** 2 + yz ** 2) * H * H
    w = np.where(inside & np.isfinite(w), w, 0.0)
    inside &= w > 0
    return np.stack([X, Y, Z], axis=-1), w, inside


def _benettin(pts):
    rng = np.random.default_rng(1)
    v = rng.normal(size=pts.shape)
    v /= np.linalg.norm(v, axis=1)[:, None]
    a, b = pts.copy(), pts + D0 * v
    s = np.zeros(len(pts))
    for _ in range(N // EVERY):
        a = ts.iterate(a, P, EVERY)
        b = ts.iterate(b, P, EVERY)
        d = np.linalg.norm(b - a, axis=1)
        s += np.log(d / D0)
        b = a + (b - a) * (D0 / d)[:, None]
    return s / N


def _region_area(grid, w, inside, regular, centers):
    n = grid.shape[0]
    m = n // 2
    seen = np.zeros_like(inside)
    q = deque()
    for E in centers:
        i, j = int(math.floor(E[0] / H)) + m, int(math.floor(E[2] / H)) + m
        if regular[i, j] and not seen[i, j]:
            seen[i, j] = True
            q.append((i, j))
    while q:
        i, j = q.popleft()
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            a, b = i + di, j + dj
            if 0 <= a < n and 0 <= b < n and regular[a, b] and not seen[a, b]:
                seen[a, b] = True
                q.append((a, b))
    return float(w[seen].sum())


def independent(rbar, centers_by_sheet):
    areas, total = [], 0.0
    for sheet in (0, 1):
        grid, w, inside = _sheet(rbar, sheet)
        lam = np.full(inside.shape, np.inf)
        lam[inside] = _benettin(grid[inside])
        areas.append(_region_area(grid, w, inside, lam <= THRESH, centers_by_sheet[sheet]))
        total += float(w.sum())
    return np.array(areas) / total


@pytest.mark.parametrize("rbar", [0.565, 0.58, 0.62])
def test_independent_area_inside_interval(rbar):
    from tumblerstudy.scenes.base import get_output

    out = get_output("islands")
    knobs = out.validate_knobs({"rays": 24, "seeds": 32})
    r = out.run_point({"eps_z": EPS, "eps_x": EPS, "theta_z": math.pi, "theta_x": math.pi,
                       "rbar": rbar}, knobs, {"kind": "exact"})
    lo, hi = r["island_region_area_lower"], r["island_region_area_upper"]
    centers = [r["island_center"][np.isfinite(r["island_center"][:, 0])],
               r["island_layer_center"][np.isfinite(r["island_layer_center"][:, 0])]]
    ind = independent(rbar, centers)
    for g in (0, 1):
        assert lo[g] <= ind[g] <= hi[g], (rbar, g, lo[g], ind[g], hi[g])
        # the interval holds the ray criteria and the grid estimate
        assert lo[g] <= min(r["island_region_area"][g], r["island_region_area_birkhoff"][g])
        assert hi[g] >= r["island_region_area_lyapunov"][g] > 0
    # at 0.565 and 0.58 the two bulk islands are one connected regular region
    if rbar < 0.6:
        assert r["island_region_count_connected"][0] == 1
        assert r["island_region_count"][0] == 2


def test_interval_api_and_errors():
    with pytest.raises(ValueError, match="spacing"):
        ts.island_intervals(EPS, math.pi, math.pi, 0.62, spacing=0.5)
    iv = ts.island_intervals(EPS, math.pi, math.pi, 0.62, spacing=0.02, periods=300,
                             rays=12, seeds=16, birkhoff_periods=100, birkhoff_turns=0.0)
    assert np.all(iv.lower <= iv.upper)
    # the grid's cells add up to the surface area (cap rim cells dropped: within 2 %)
    g0, g1 = iv.grid
    assert (g0.sheet_area + g1.sheet_area) == pytest.approx(iv.surface_area, rel=0.02)


def test_grid_off_and_bad_spacing():
    from tumblerstudy.scenes.base import get_output

    out = get_output("islands")
    prm = {"eps_z": EPS, "eps_x": EPS, "theta_z": math.pi, "theta_x": math.pi, "rbar": 0.62}
    base = {"rays": 12, "seeds": 16, "birkhoff_periods": 100, "digits": 4.0, "birkhoff_turns": 0.0}
    r = out.run_point(prm, out.validate_knobs({**base, "grid_spacing": 0.0}), {"kind": "exact"})
    assert np.all(np.isnan(r["island_region_area_lyapunov"]))
    assert np.all(r["island_region_count_connected"] == -1)
    assert np.allclose(r["island_region_area_lower"],
                       np.minimum(r["island_region_area"], r["island_region_area_birkhoff"]))
    with pytest.raises(ValueError, match="grid_spacing"):
        out.run_point(prm, out.validate_knobs({**base, "grid_spacing": 1e-4}), {"kind": "exact"})
