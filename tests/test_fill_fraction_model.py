"""The fill-fraction model (docs/fill_fraction.md): closed form against DOP853 on the
stated field (tests/naive_fill.py), against the present half-full map, and each
analytic consequence of f (periods, bowls, caps, radial transport, shell points, the
never-sheared core, the corner set of f < 1/2) against the map.

Fixed seeds; CPU-light (a few dozen DOP853 integrations per test).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import naive_fill as nf
from tumblerstudy.model import exact
from tumblerstudy.model import fill_closed_form as fc

FILLS = (0.2, 0.35, 0.5, 0.65, 0.8)
PROTOCOLS = ((0.1, math.pi), (0.25, 2.0), (0.15, -4.0))  # (eps, theta) of one rotation
ODE_TOL = 1e-8  # closed form vs DOP853 at rtol = atol = 1e-10 (measured worst ~5e-9)


def _paper_c(eps, theta):
    """Eq. c_bowls, written from the paper."""
    t2 = math.tan(0.5 * (theta - eps * math.pi)) ** 2
    return eps ** 2 * (1 + t2) / (1 + eps ** 2 * t2)


def _paper_d(eps, theta):
    t2 = math.tan(0.5 * (theta - eps * math.pi)) ** 2
    return 1 - math.sqrt(eps ** 2 * t2 / (1 + eps ** 2 * t2))


# --------------------------------------------------------------------------- fill level
def test_surface_height_solves_the_volume_cubic():
    assert fc.surface_height(0.5) == 0.0
    for f in np.linspace(0.01, 0.99, 41):
        ys = fc.surface_height(f)
        # volume below the plane by the segment formula pi (1 + ys)^2 (2 - ys) / 3
        vol = math.pi * (1 + ys) ** 2 * (2 - ys) / 3
        assert vol / (4 * math.pi / 3) == pytest.approx(f, abs=1e-14)
        assert fc.fill_of_surface(ys) == pytest.approx(f, abs=1e-14)
    with pytest.raises(ValueError, match=r"fill: must be in \(0, 1\)"):
        fc.surface_height(1.0)


# --------------------------------------------------------------------------- f = 1/2
def test_half_full_is_the_present_map():
    rng = np.random.default_rng(10)
    pts = nf.random_filled(rng, 1500, 0.0)
    worst = 0.0
    same = 0
    for eps, th in ((0.1, math.pi), (0.3, -4.0), (0.05, 7.5)):
        for x, y, z in pts:
            a1, y1 = fc.advance(x, y, z, eps, 0.0, th)
            a2, y2 = exact.advance(x, y, z, eps, th)
            worst = max(worst, abs(a1 - a2), abs(y1 - y2))
            same += (a1 == a2) and (y1 == y2)
    # the only differences: math.atan2/sin/cos against the kernel's inline polynomials
    assert worst < 1e-14
    assert same > 0.8 * 3 * len(pts)
    for p in pts[:200]:
        q, st = fc.period_map(p, 0.12, 0.2, 2.0, 3.5, 0.0)
        r = exact.period_map(p[0], p[1], p[2], 0.12, 0.2, 2.0, 3.5)
        assert st == fc.OK
        assert np.max(np.abs(np.array(q) - np.array(r))) < 1e-13


def test_half_full_dop853():
    rng = np.random.default_rng(11)
    for p in nf.random_filled(rng, 12, 0.0):
        q, _ = fc.period_map(p, 0.1, 0.15, math.pi, 2.5, 0.0)
        r = nf.period_map(p, 0.1, 0.15, math.pi, 2.5, 0.0)
        assert np.max(np.abs(np.array(q) - r)) < ODE_TOL
        r = nf.period_map(p, 0.1, 0.15, math.pi, 2.5, 0.0, rtol=1e-12, atol=1e-12)
        assert np.max(np.abs(np.array(q) - r)) < 1e-9


# --------------------------------------------------------------------------- any f
@pytest.mark.parametrize("f", FILLS)
def test_closed_form_matches_dop853(f):
    ys = fc.surface_height(f)
    rng = np.random.default_rng(int(f * 100))
    n_ok = 0
    for eps, th in PROTOCOLS:
        for p in nf.random_filled(rng, 10, ys):
            for axis in ("z", "x"):
                q, st = fc.rotate_point(p, eps, ys, th, axis)
                if st == fc.CORNER:  # f < 1/2 only: no closed circuit (docs, section 1.3)
                    assert f < 0.5
                    continue
                r = nf.rotate(p, eps, ys, th, axis)
                assert np.max(np.abs(np.array(q) - r)) < ODE_TOL, (p, eps, th, axis)
                n_ok += 1
    assert n_ok >= 50
    # the period map (both axes, non-symmetric)
    for p in nf.random_filled(rng, 4, ys):
        q, st = fc.period_map(p, 0.1, 0.2, 2.2, math.pi, ys)
        if st == fc.OK:
            r = nf.period_map(p, 0.1, 0.2, 2.2, math.pi, ys)
            assert np.max(np.abs(np.array(q) - r)) < ODE_TOL


@pytest.mark.parametrize("f", FILLS)
def test_inverse_composes_to_identity(f):
    ys = fc.surface_height(f)
    rng = np.random.default_rng(20)
    worst = 0.0
    for p in nf.random_filled(rng, 400, ys):
        q, st = fc.period_map(p, 0.12, 0.18, 2.3, 4.1, ys)
        if st != fc.OK:
            continue
        back, st2 = fc.inverse_period_map(q, 0.12, 0.18, 2.3, 4.1, ys)
        worst = max(worst, float(np.max(np.abs(np.array(back) - p))))
    assert worst < 1e-11


def _fd_det(fun, p, h):
    J = np.empty((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        J[:, j] = (np.asarray(fun(p + e)) - np.asarray(fun(p - e))) / (2 * h)
    return np.linalg.det(J)


@pytest.mark.parametrize("f", (0.2, 0.5, 0.8))
def test_volume_factor_across_the_interface(f):
    """det of one rotation: 1 within a region, 1/(1 - eps^2 + eps ys/w) bulk -> layer
    (w = sqrt(D) of the streamline), the inverse layer -> bulk.  At f = 1/2 the
    project's 1/(1 - eps^2); elsewhere it depends on the streamline."""
    ys = fc.surface_height(f)
    eps, th = 0.2, 2.0
    rng = np.random.default_rng(30)
    kinds = {}
    for p in nf.random_filled(rng, 200, ys, margin=1e-3):
        if fc.rotate_point(p, eps, ys, th, "z")[1] != fc.OK:
            continue
        d = _fd_det(lambda q: fc.rotate_point(q, eps, ys, th, "z")[0], p, 1e-6)
        pred = fc.volume_factor_rotation(p, eps, ys, th, "z")
        assert d == pytest.approx(pred, rel=1e-6)
        kinds.setdefault(pred == 1.0, []).append(pred)
    changed = np.array(kinds[False])
    if f == 0.5:
        assert set(np.round(changed, 12)) == {round(1 / (1 - eps ** 2), 12), round(1 - eps ** 2, 12)}
    else:
        assert np.ptp(changed[changed > 1]) > 0.05 or np.ptp(changed[changed < 1]) > 0.05
    # the stated field itself (DOP853), one bulk -> layer point
    for p in nf.random_filled(rng, 50, ys, margin=1e-2):
        if fc.in_layer(p, eps, ys) or not fc.in_layer(fc.rotate_point(p, eps, ys, th, "z")[0], eps, ys):
            continue
        if fc.rotate_point(p, eps, ys, th, "z")[1] != fc.OK:
            continue
        d = _fd_det(lambda q: nf.rotate(q, eps, ys, th, "z", rtol=1e-13, atol=1e-13), p, 1e-5)
        assert d == pytest.approx(fc.volume_factor_rotation(p, eps, ys, th, "z"), rel=1e-5)
        break


# --------------------------------------------------------------------------- periods
@pytest.mark.parametrize("f", (0.3, 0.5, 0.8))
def test_period_is_the_return_time_and_its_range(f):
    ys = fc.surface_height(f)
    eps = 0.15
    rng = np.random.default_rng(40)
    # T is the return time of the stated field (DOP853)
    for p in nf.random_filled(rng, 5, ys, margin=1e-2):
        A, D, L2, s, T, lay, st = fc.streamline_state(p[0], p[1], p[2], eps, ys)
        if st != fc.OK:
            continue
        r = nf.rotate(p, eps, ys, T, "z")
        assert np.max(np.abs(r - p)) < ODE_TOL
    # the range in the section b = 0 (docs, section 4.1), by a scan of labels at x = 0
    L = math.sqrt(1 - ys * ys)
    Ts = []
    for u in np.linspace(1e-6, 1 - 1e-9, 4001) * eps * L:  # layer points (0, ys - eps L + u)
        st = fc.streamline_state(0.0, ys - eps * L + u, 0.0, eps, ys)
        if st[6] == fc.OK:  # (f < 1/2: not the corner streamlines, which have no circuit)
            Ts.append(st[4])
    tmin, tsup = fc.period_range(eps, ys, 0.0)
    Ts = np.array(Ts)
    assert Ts.min() >= tmin - 1e-9 and Ts.max() <= tsup + 1e-9
    assert Ts.min() == pytest.approx(tmin, abs=1e-4)
    if ys <= eps * L:
        assert np.all(np.diff(Ts) >= -1e-12)  # increasing in A = u/eps: a twist map
        assert Ts.max() == pytest.approx(tsup, abs=1e-3)
    else:  # non-twist: an interior minimum at w = eps L^2 / ys
        k = int(np.argmin(Ts))
        assert 10 < k < len(Ts) - 10
        assert Ts.max() == pytest.approx(tsup, abs=1e-2)
    if f == 0.5:
        assert (tmin, tsup) == pytest.approx((eps * math.pi, (1 + eps) * math.pi), abs=1e-15)


# --------------------------------------------------------------------------- bowls, caps
@pytest.mark.parametrize("f", (0.35, 0.5, 0.65, 0.8))
@pytest.mark.parametrize("theta", (math.pi, 12 * math.pi / 11, 5.5))
def test_bowls_and_caps_are_period_one(f, theta):
    ys = fc.surface_height(f)
    eps = 0.15
    n = 0
    ratios = []
    for z in (0.0, 0.3, -0.55, 0.7):
        L2 = 1 - z * z - ys * ys
        for rho in fc.bowl_radius(z, eps, theta, ys):
            ratios.append(rho * rho / (1 - z * z))
            p = np.array([0.0, -rho, z])  # the bottom of the circle: in the bulk
            assert not fc.in_layer(p, eps, ys)
            q, _ = fc.rotate_point(p, eps, ys, theta, "z")
            assert np.max(np.abs(np.array(q) - p)) < 1e-12
            assert np.max(np.abs(nf.rotate(p, eps, ys, theta, "z") - p)) < ODE_TOL
            # the cap: the layer part of the same streamline, A = rho sin(phi)
            phi = 0.5 * (theta - eps * math.pi)
            A = rho * math.sin(phi)
            c = np.array([0.0, ys - eps * (math.sqrt(L2) - A), z])  # its point at x = 0
            if A < math.sqrt(L2) - 1e-9:
                assert fc.in_layer(c, eps, ys)
                q, _ = fc.rotate_point(c, eps, ys, theta, "z")
                assert np.max(np.abs(np.array(q) - c)) < 1e-12
                assert np.max(np.abs(nf.rotate(c, eps, ys, theta, "z") - c)) < ODE_TOL
                if f == 0.5:  # the paper's cap constant d
                    assert 1 - A / math.sqrt(L2) == pytest.approx(_paper_d(eps, theta), abs=1e-12)
            n += 1
    if f == 0.5 and theta <= (1 + eps) * math.pi:
        assert n == 4
        assert ratios == pytest.approx([_paper_c(eps, theta)] * 4, abs=1e-14)  # Eq. c_bowls
    elif f != 0.5 and len(ratios) > 1:
        assert np.ptp(ratios) > 1e-3  # not the quadric x^2 + y^2 + c z^2 = c of Eq. c_bowls
    if f == 0.8 and theta == 5.5:
        # non-twist: between the period minimum and the wall's period, two nested bowls
        L = math.sqrt(1 - ys * ys)
        tmin = fc.period_range(eps, ys, 0.0)[0]
        twall = eps * math.pi + 2 * math.atan2(L, -ys)
        assert tmin < twall
        th2 = 0.5 * (tmin + twall)
        two = fc.bowl_radius(0.0, eps, th2, ys)
        assert len(two) == 2
        for rho in two:
            p = np.array([0.0, -rho, 0.0])
            assert np.max(np.abs(nf.rotate(p, eps, ys, th2, "z") - p)) < ODE_TOL


# --------------------------------------------------------------------------- 3: radial transport
@pytest.mark.parametrize("f", (0.3, 0.7))
def test_symmetric_case_keeps_the_bulk_radius(f):
    ys = fc.surface_height(f)
    eps = 0.15
    rng = np.random.default_rng(50)
    for p in nf.random_filled(rng, 60, ys):
        r0 = fc.bulk_radius(p, eps, ys, "z")
        q = p
        for _ in range(5):
            q, st = fc.period_map(q, eps, eps, 2.0, math.pi, ys)
            if st != fc.OK:
                break
            assert fc.bulk_radius(q, eps, ys, "z") == pytest.approx(r0, abs=1e-11)
    p = nf.random_filled(rng, 1, ys)[0]
    r = nf.period_map(p, eps, eps, 2.0, math.pi, ys)
    if fc.period_map(p, eps, eps, 2.0, math.pi, ys)[1] == fc.OK:
        assert fc.bulk_radius(r, eps, ys, "z") == pytest.approx(fc.bulk_radius(p, eps, ys, "z"), abs=1e-8)


@pytest.mark.parametrize("f", (0.3, 0.7))
def test_exit_radius_formula(f):
    """Generalised Eq. r_final: a layer point of the x rotation leaves it at
    |X|^2 = 1 - (1 - eps_x^2) D_x - 2 eps_x ys sqrt(D_x) (DOP853 on the field)."""
    ys = fc.surface_height(f)
    ez, ex = 0.1, 0.2
    rng = np.random.default_rng(60)
    n = 0
    for p in nf.random_filled(rng, 400, ys):
        if not (fc.in_layer(p, ez, ys, "z") and fc.in_layer(p, ex, ys, "x")):
            continue
        A, D, L2, s, T, lay, st = fc.streamline_state(p[2], p[1], p[0], ex, ys)
        if st != fc.OK:
            continue
        th = ex * math.pi + 0.5 * (T - ex * math.pi) - s  # to the middle of the bulk arc
        r = nf.rotate(p, ex, ys, th, "x")
        assert not fc.in_layer(r, ex, ys, "x")
        assert np.linalg.norm(r) == pytest.approx(fc.bulk_radius(p, ex, ys, "x"), abs=1e-8)
        # and it differs from the radius the z rotation assigns (radial transport)
        assert abs(fc.bulk_radius(p, ez, ys, "z") - fc.bulk_radius(p, ex, ys, "x")) > 1e-6
        n += 1
        if n == 3:
            break
    assert n == 3


# --------------------------------------------------------------------------- 4.2: shells
def _scan_shells(eps, tz, tx, ys):
    return [rb for rb in np.linspace(0.05, 0.999, 400)
            if len(fc.shell_period_one_points(rb, eps, tz, tx, ys)) == 4]


def test_shell_points_half_full_reproduce_the_paper():
    eps, th = 0.15, math.pi
    c1 = _paper_c(eps, th)
    lo, hi = c1, (eps ** 2 * (1 + c1) - 2 * c1) / (2 * eps ** 2 - (1 + c1))  # Eq. case1_rb2_ineq
    found = _scan_shells(eps, th, th, 0.0)
    assert min(found) ** 2 == pytest.approx(lo, abs=6e-3) and max(found) ** 2 == pytest.approx(hi, abs=6e-3)
    rb = 0.5 * (math.sqrt(lo) + math.sqrt(hi))
    pts = fc.shell_period_one_points(rb, eps, th, th, 0.0)
    xs = math.sqrt((rb * rb - c1) / (1 - c1))  # Eq. xyz_soln_case1
    assert sorted(abs(p[0]) for p in pts) == pytest.approx([xs] * 4, abs=1e-13)


@pytest.mark.parametrize("f,tz,tx", ((0.35, 2.5, 2.5), (0.35, 2.7, 2.5), (0.65, 4.6, 4.6),
                                     (0.65, 4.8, 4.6), (0.8, 5.5, 5.5)))
def test_shell_points_are_fixed_points(f, tz, tx):
    """(The angles are inside each f's period range: at f = 0.65, eps = 0.15 every
    period exceeds 3.89, so theta = pi has no period-one structure at all.)"""
    ys = fc.surface_height(f)
    eps = 0.15
    found = _scan_shells(eps, tz, tx, ys)
    assert found, "no shell with four bulk period-one points"
    rb = found[len(found) // 2]
    for p in fc.shell_period_one_points(rb, eps, tz, tx, ys):
        p = np.array(p)
        assert np.linalg.norm(p) == pytest.approx(rb, abs=1e-14)
        q, _ = fc.period_map(p, eps, eps, tz, tx, ys)
        assert np.max(np.abs(np.array(q) - p)) < 1e-11
    assert np.max(np.abs(nf.period_map(p, eps, eps, tz, tx, ys) - p)) < ODE_TOL


# --------------------------------------------------------------------------- cores
def _core_volume_z(eps, ys, n=4000):
    """Vol(Core_z) by quadrature: the discs x^2 + y^2 < (ys - eps L(z))^2 where positive,
    and the whole sections |z| > sqrt(1 - ys^2)."""
    zl = math.sqrt(1 - ys * ys)
    z = (np.arange(n) + 0.5) / n * zl
    L = np.sqrt(1 - ys * ys - z * z)
    rc = np.clip(ys - eps * L, 0, None)
    disc = 2 * np.sum(math.pi * rc ** 2) * zl / n
    caps = 2 * math.pi * ((1 - zl) - (1 - zl ** 3) / 3)
    return disc + caps


def test_never_sheared_core():
    f, eps = 0.8, 0.1
    ys = fc.surface_height(f)
    vfill = f * 4 * math.pi / 3
    rng = np.random.default_rng(70)
    pts = nf.random_filled(rng, 4000, ys)
    inz = np.array([fc.in_core(p, eps, ys, "z") for p in pts])
    inx = np.array([fc.in_core(p, eps, ys, "x") for p in pts])
    se = lambda k: math.sqrt(k * (1 - k / len(pts))) / len(pts) * vfill  # noqa: E731
    assert inz.mean() * vfill == pytest.approx(_core_volume_z(eps, ys), abs=4 * se(inz.sum()))
    rc = fc.core_ball_radius(eps, ys)
    ball = np.linalg.norm(pts, axis=1) < rc
    assert np.all(inz[ball] & inx[ball])
    # Monte Carlo with the map: never in a layer over 30 periods
    never = np.ones(len(pts), bool)
    for i, p in enumerate(pts):
        q = p
        for _ in range(30):
            if fc.touches_layer(q, eps, ys, math.pi, "z"):
                never[i] = False
                break
            q, _ = fc.rotate_point(q, eps, ys, math.pi, "z")
            if fc.touches_layer(q, eps, ys, math.pi, "x"):
                never[i] = False
                break
            q, _ = fc.rotate_point(q, eps, ys, math.pi, "x")
    assert np.all(never[ball])
    assert not np.any(never & ~(inz & inx))  # never sheared => in both cores
    lo, hi = ball.mean(), (inz & inx).mean()
    assert lo <= never.mean() <= hi
    print(f"f={f} eps={eps}: r_c={rc:.4f}; volume fractions: ball {lo:.4f}, "
          f"never sheared (theta=pi,pi; 30 periods) {never.mean():.4f}, Core_z {inz.mean():.4f}, "
          f"Core_z & Core_x {hi:.4f}")


def test_no_period_one_structure_at_pi_when_more_than_half_full():
    f, eps = 0.65, 0.15
    ys = fc.surface_height(f)
    assert all(fc.period_range(eps, ys, b)[0] > math.pi for b in np.linspace(0, 0.97, 50))
    assert all(fc.bowl_radius(z, eps, math.pi, ys) == [] for z in np.linspace(-0.97, 0.97, 50))
    assert _scan_shells(eps, math.pi, math.pi, ys) == []


def test_no_core_at_or_below_half_full():
    rng = np.random.default_rng(71)
    for f in (0.3, 0.5):
        ys = fc.surface_height(f)
        assert fc.core_ball_radius(0.1, ys) == 0.0
        assert not any(fc.in_core(p, 0.1, ys, "z") for p in nf.random_filled(rng, 500, ys))


# --------------------------------------------------------------------------- f < 1/2 corner
@pytest.mark.parametrize("eps", (0.1, 0.3))
def test_corner_set_of_less_than_half_full(eps):
    """f < 1/2: the lens leaves the ball near the chord ends; the layer streamlines with
    D < w*^2 have no closed circuit.  Their volume is below the lens bound
    int eps pi min(w*^2, L^2) / 2 dz, and the field there crosses the wall."""
    f = 0.3
    ys = fc.surface_height(f)
    ws = fc.corner_width(eps, ys)
    zl = math.sqrt(1 - ys * ys)
    z = np.linspace(-zl, zl, 4001)
    L2 = np.clip(1 - ys * ys - z * z, 0, None)
    bound = np.trapezoid(eps * math.pi * np.minimum(ws * ws, L2) / 2, z)
    rng = np.random.default_rng(80)
    pts = nf.random_filled(rng, 20000, ys)
    corner = np.array([fc.streamline_state(p[0], p[1], p[2], eps, ys)[6] == fc.CORNER for p in pts])
    vol = corner.mean() * f * 4 * math.pi / 3
    assert 0 < vol < bound
    print(f"f={f} eps={eps}: w*={ws:.4f}; corner volume fraction {corner.mean():.5f} "
          f"(lens bound {bound / (f * 4 * math.pi / 3):.5f})")
    # the layer field is not tangent to the wall there: its normal component at a wall
    # point of the corner, (a, y).v != 0
    L = math.sqrt(1 - ys * ys)
    xw = math.sqrt(L * L - (0.5 * ws) ** 2)  # lens boundary point outside the wall ...
    yw = -math.sqrt(1 - xw * xw)  # ... and the wall below the surface at that x
    d = eps * math.sqrt(L * L - xw * xw)
    assert yw > ys - d  # the wall point is inside the lens: a layer point
    va, vy = (d + yw - ys) / eps ** 2, xw * (yw - ys) / d
    assert abs(xw * va + yw * vy) > 1e-3
    # the free surface is a corner streamline too (D = 0)
    assert fc.streamline_state(0.1, ys, 0.0, eps, ys)[6] == fc.CORNER
    # the "balanced lens" of option 2, delta = eps (eps ys + sqrt(eps^2 ys^2 + L^2 - x^2)),
    # stays inside the ball (it touches the wall only at the chord's ends)
    x = np.linspace(-L, L, 2001)[1:-1]
    db = eps * (eps * ys + np.sqrt(eps ** 2 * ys ** 2 + L * L - x * x))
    assert np.all(x * x + (ys - db) ** 2 < 1.0)
    assert np.any(x * x + (ys - eps * np.sqrt(L * L - x * x)) ** 2 > 1.0)  # the lens does not


@pytest.mark.parametrize("f", (0.3, 0.7))
def test_total_volume_is_conserved_but_not_pointwise(f):
    """The map is a bijection of the filled domain (less the corner set at f < 1/2), so
    the mean of det D Phi over uniform points is 1; pointwise it spreads far wider than
    the 1 +- eps^2 of f = 1/2 (docs, section 1.4)."""
    ys = fc.surface_height(f)
    eps = 0.2
    rng = np.random.default_rng(90)
    dets = []
    for p in nf.random_filled(rng, 4000, ys):
        q, st = fc.rotate_point(p, eps, ys, 2.0, "z")
        q2, st2 = fc.rotate_point(q, eps, ys, 2.5, "x")
        if fc.CORNER in (st, st2):
            continue
        dets.append(fc.volume_factor_rotation(p, eps, ys, 2.0, "z")
                    * fc.volume_factor_rotation(q, eps, ys, 2.5, "x"))
    d = np.array(dets)
    assert d.mean() == pytest.approx(1.0, abs=4 * d.std() / math.sqrt(len(d)))
    assert d.min() < 0.6 and d.max() > 1.8  # f = 1/2: [1 - eps^2, 1/(1 - eps^2)] = [0.96, 1.04]


@pytest.mark.parametrize("tz,tx", ((math.pi, math.pi), (12 * math.pi / 11, math.pi), (2.5, 3.0)))
def test_shell_bounds_half_full_are_the_papers(tz, tx):
    """At f = 1/2 ``shell_bounds`` is Eq. case1_rb2_ineq / case2_inequality_final, with
    the lower bound sqrt(max(c1, c3)) (slip S8)."""
    eps = 0.15
    c1, c3 = _paper_c(eps, tz), _paper_c(eps, tx)
    num = (eps ** 2 - c1) * (1 - c3) + (eps ** 2 - 1) * (1 - c1) * c3
    den = (eps ** 2 - c1) * (1 - c3) + (eps ** 2 - 1) * (1 - c1)
    lo, hi = fc.shell_bounds(eps, tz, tx, 0.0)
    assert lo == pytest.approx(math.sqrt(max(c1, c3)), abs=1e-13)
    assert hi == pytest.approx(math.sqrt(num / den), abs=1e-12)


@pytest.mark.parametrize("f,tz,tx", ((0.35, 2.5, 2.5), (0.65, 4.8, 4.6), (0.8, 5.5, 5.5)))
def test_shell_bounds_any_fill(f, tz, tx):
    """The lower bound is the deeper bowl bottom; just inside both bounds there are four
    bulk period-one points (fixed by the map), just outside none."""
    ys = fc.surface_height(f)
    eps = 0.15
    lo, hi = fc.shell_bounds(eps, tz, tx, ys)
    assert lo < hi
    for r, n in ((lo - 1e-6, 0), (lo + 1e-6, 4), (hi - 1e-9, 4), (hi + 1e-6, 0)):
        pts = fc.shell_period_one_points(r, eps, tz, tx, ys)
        assert len(pts) == n
        for p in pts:
            q, _ = fc.period_map(np.array(p), eps, eps, tz, tx, ys)
            assert np.max(np.abs(np.array(q) - np.array(p))) < 1e-10


@pytest.mark.parametrize("f", (0.5, 0.65, 0.8))
def test_boundary_is_invariant_at_or_above_half_full(f):
    """For f >= 1/2 the wall and the free surface are one streamline (the wall circle
    meets the lens only at the chord's ends, docs 1.3): points on them stay on them."""
    ys = fc.surface_height(f)
    rng = np.random.default_rng(95)
    worst = 0.0
    for _ in range(600):
        v = rng.normal(size=3)
        v /= np.linalg.norm(v)
        x, z = rng.uniform(-1, 1, 2)
        starts = [v] if v[1] < ys else []
        if x * x + z * z + ys * ys < 1:
            starts.append(np.array([x, ys, z]))
        for p in starts:
            for th in (0.7, 2.3, 5.1, -3.3):
                for axis in ("z", "x"):
                    q, _ = fc.rotate_point(p, 0.15, ys, th, axis)
                    worst = max(worst, min(abs(np.linalg.norm(q) - 1), abs(q[1] - ys)))
    assert worst < 1e-14
