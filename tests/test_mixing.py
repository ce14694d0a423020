"""The ``mixing`` output: intensity of segregation, its sampling floor and the tau/bias fit.

References used here, none of them the kernel itself: numpy binning written from the
definitions (arctan2, searchsorted), ``ts.iterate`` for the positions, a Monte-Carlo
shuffle of the species labels for the sampling floor, exact invariances of the map
(theta = 0 returns every point; a single rotation about z keeps z), the near-rigid
limit eps -> 0 and synthetic exponentials for the fit.
"""

import math

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy.model.integrators import get_method
from tumblerstudy.dynamics import mixing as mx

PI = math.pi


# ------------------------------------------------------------------ independent reference


def naive_cells(pts, lay):
    """Cell of every point from the definitions (numpy; -1 below the zone)."""
    r = np.linalg.norm(pts, axis=1)
    h = np.clip(-pts[:, 1] / r, None, 1.0)
    k = np.clip(np.searchsorted(lay.h_edges, h, side="right") - 1, 0, len(lay.band_m) - 1)
    phi = np.mod(np.arctan2(pts[:, 2], pts[:, 0]), 2 * PI)
    M = lay.band_m[k]
    sec = np.minimum((phi / (2 * PI) * M).astype(np.int64), M - 1)
    r3e = lay.r3_edges.copy()
    j = np.clip(np.searchsorted(r3e, r ** 3, side="right") - 1, 0, lay.radial - 1)
    cell = j * lay.angular + lay.band_off[k] + sec
    return np.where(h < lay.h_edges[0], -1, cell)


def naive_intensity(cells, species, ncell):
    ok = cells >= 0
    n = np.bincount(cells[ok], minlength=ncell)
    n1 = np.bincount(cells[ok], weights=species[ok], minlength=ncell)
    occ = n > 0
    c = n1[occ] / n[occ]
    m = c.mean()
    return c.var() / (m * (1 - m)), n


# ------------------------------------------------------------------ layouts and binning


@pytest.mark.parametrize("layout", mx.LAYOUTS)
@pytest.mark.parametrize("h_min,radial", [(0.0, 0), (0.3, 0), (0.0, 4)])
def test_partition_is_equal_area_or_volume(layout, h_min, radial):
    lay = mx.make_layout(150, layout, h_min=h_min, radial=radial)
    assert (lay.band_m % 4 == 0).all()
    meas = lay.cell_measure()
    assert meas.size == lay.n_cells
    np.testing.assert_allclose(meas, meas.mean(), rtol=1e-12)
    total = 2 * PI * (1 - h_min) * (1 / 3 if radial else 1)
    np.testing.assert_allclose(meas.sum(), total, rtol=1e-12)
    # Monte Carlo: uniform points fall evenly into the cells (chi-square, 5 sigma)
    rng = np.random.default_rng(1)
    v = rng.normal(size=(200000, 3))
    v[:, 1] = -np.abs(v[:, 1])
    v /= np.linalg.norm(v, axis=1)[:, None]
    if radial:
        v *= np.cbrt(rng.uniform(size=len(v)))[:, None]
    cells = naive_cells(v, lay)
    n = np.bincount(cells[cells >= 0], minlength=lay.n_cells)
    e = n.sum() / lay.n_cells
    chi2 = ((n - e) ** 2 / e).sum()
    dof = lay.n_cells - 1
    assert abs(chi2 - dof) < 5 * math.sqrt(2 * dof)


@pytest.mark.parametrize("domain,layout", [("surface", "rings"), ("surface", "balanced"),
                                           ("volume", "rings"), ("volume", "balanced")])
def test_streamed_binning_matches_numpy_reference(domain, layout):
    """I(n) of the kernel = numpy binning of ts.iterate's positions, to round-off."""
    eps, ez, tz, tx, rbar = 0.15, 0.15 if domain == "surface" else 0.18, 1.3, 2.1, 0.7
    res0 = mx.segregation_curve(eps, ez, tz, tx, rbar, tracers=3000, bins=120, periods=0,
                                layout=layout, domain=domain, radial=3, return_points=True)
    seeds = res0["points"]
    lay = res0["layout"]
    species = (seeds[:, 0] < 0).astype(float)
    res = mx.segregation_curve(eps, ez, tz, tx, rbar, points=seeds, bins=120, periods=7,
                               layout=layout, domain=domain, radial=3)
    for n in (0, 1, 7):
        pos = ts.iterate(seeds, ts.Protocol(eps, ez, tz, tx), n)
        cells = naive_cells(pos, lay)
        if domain == "surface":
            layer = pos[:, 1] > -eps * np.sqrt(np.maximum(0, 1 - pos[:, 0] ** 2 - pos[:, 2] ** 2))
            cells = np.where(layer, -1, cells)
        I, counts = naive_intensity(cells, species, lay.n_cells)
        assert res["count"][n] == counts.sum()
        assert res["I"][n] == pytest.approx(I, rel=1e-12, abs=1e-14)
        occ = counts[counts > 0]
        B, N = occ.size, occ.sum()
        assert res["floor"][n] == pytest.approx((B - 1) / B**2 * N / (N - 1) * (1 / occ).sum(),
                                                rel=1e-12)


def test_sampling_floor_against_random_relabelling():
    """The floor formula is the mean I of the same occupations with shuffled labels."""
    rng = np.random.default_rng(5)
    lay = mx.make_layout(60, "balanced", radial=2)
    pts = mx.seed_volume(3000, lay, rng)
    pts = pts[rng.uniform(size=len(pts)) < np.where(pts[:, 0] > 0, 1.0, 0.5)]  # unequal occupations
    cells = naive_cells(pts, lay)
    species = (rng.uniform(size=len(pts)) < 0.3).astype(float)
    Is = [naive_intensity(cells, rng.permutation(species), lay.n_cells)[0] for _ in range(400)]
    res = mx.segregation_curve(0.15, 0.15, 0.0, 0.0, None, points=pts, bins=60, layout="balanced",
                               domain="volume", radial=2, periods=0)
    mc, se = np.mean(Is), np.std(Is) / math.sqrt(len(Is))
    assert abs(res["floor"][0] - mc) < 4 * se + 0.01 * mc


# ------------------------------------------------------------------ invariances


@pytest.mark.parametrize("domain", mx.DOMAINS)
@pytest.mark.parametrize("split", mx.SPLITS)
def test_initial_intensity_is_one(domain, split):
    for layout in mx.LAYOUTS:
        r = mx.segregation_curve(0.2, 0.2, 1.0, 1.0, 0.5, tracers=2000, bins=80, periods=0,
                                 layout=layout, split=split, domain=domain)
        assert abs(r["I"][0] - 1.0) < 1e-12


def test_identity_protocol_keeps_one():
    r = mx.segregation_curve(0.15, 0.15, 0.0, 0.0, 0.6, tracers=2000, bins=80, periods=30)
    assert np.abs(r["I"] - 1.0).max() < 1e-12
    assert mx.fit_curve(r["I"])["status"] == mx.NO_DECAY


@pytest.mark.parametrize("tz,tx,split", [(2.0, 0.0, "z"), (0.0, 2.0, "x")])
def test_single_rotation_never_cuts_the_split_plane(tz, tx, split):
    """A rotation about z keeps z (Eq. vel_z), about x keeps x: the plane z = 0 (x = 0) is
    never crossed, every bin stays pure, I = 1 for ever and the fit reports no decay."""
    for domain in mx.DOMAINS:
        r = mx.segregation_curve(0.15, 0.15, tz, tx, 0.6, tracers=2000, bins=80, periods=40,
                                 split=split, domain=domain)
        assert np.abs(r["I"] - 1.0).max() < 1e-12
        f = mx.fit_curve(r["I"])
        assert f["status"] == mx.NO_DECAY and math.isnan(f["tau"]) and math.isnan(f["bias"])


def test_near_rigid_half_turns_keep_one():
    """eps -> 0: a streamline's period T = eps pi + 2 atan2(A, eps sqrt D) -> pi, so a
    rotation by pi brings every point back to within O(eps) (a rigid half turn of the
    bulk followed by the return through a vanishing layer): with eps = 1e-6 no tracer
    moves by more than ~100 * 2 pi eps in 100 periods and the bins stay pure, while
    the same angles at eps = 0.15 mix."""
    r = mx.segregation_curve(1e-6, 1e-6, PI, PI, 0.6, tracers=4000, bins=100, periods=100)
    assert r["I"].min() > 0.995
    r = mx.segregation_curve(0.15, 0.15, PI, PI, 0.6, tracers=4000, bins=100, periods=100)
    assert r["I"][-1] < 0.5


def test_chaotic_protocol_reaches_the_sampling_floor():
    r = mx.segregation_curve(0.15, 0.15, PI / 2, PI / 2, 0.3, tracers=10000, bins=100,
                             periods=100)
    tail, floor = r["I"][-20:].mean(), r["floor"][-20:].mean()
    assert 0.8 * floor < tail < 1.25 * floor
    f = mx.fit_curve(r["I"])
    assert f["status"] == mx.OK and abs(f["bias"] - floor) < 0.5 * floor


def test_result_independent_of_bin_layout():
    """rings vs balanced (144 cells each) differ by no more than the spread
    over seeds (the sampling error), for I at selected periods and for the fit."""
    args = (0.15, 0.15, 2.0, 2.5, 0.5)
    kw = dict(tracers=8000, periods=60)
    rings = [mx.segregation_curve(*args, bins=144, layout="rings", seed=s, **kw) for s in range(4)]
    bal = [mx.segregation_curve(*args, bins=144, layout="balanced", seed=s, **kw) for s in range(4)]
    assert rings[0]["layout"].n_cells == bal[0]["layout"].n_cells == 144
    for n in (3, 10, 30, 60):
        a = np.array([r["I"][n] for r in rings])
        b = np.array([r["I"][n] for r in bal])
        spread = math.sqrt(a.var(ddof=1) / 4 + b.var(ddof=1) / 4)
        assert abs(a.mean() - b.mean()) < 4 * spread + 0.1 * rings[0]["floor"][n], n
    ta = np.array([mx.fit_curve(r["I"])["tau"] for r in rings])
    tb = np.array([mx.fit_curve(r["I"])["tau"] for r in bal])
    assert abs(ta.mean() - tb.mean()) < 4 * math.sqrt(ta.var(ddof=1) / 4 + tb.var(ddof=1) / 4) + 0.05 * ta.mean()


# ------------------------------------------------------------------ 3D vs surface


def test_volume_variant_reduces_to_the_surface_in_the_symmetric_case():
    """eps_z = eps_x: every tracer of the volume run keeps its bulk-radius action (never
    leaves its shell), and the volume code path fed surface seeds and the surface
    partition gives the surface curve."""
    eps = 0.15
    r = mx.segregation_curve(eps, eps, 2.0, 2.5, None, tracers=3000, bins=80, periods=60,
                             domain="volume", return_points=True)
    r0 = mx.segregation_curve(eps, eps, 2.0, 2.5, None, tracers=3000, bins=80, periods=0,
                              domain="volume", return_points=True)
    a0 = ts.bulk_radius(r0["points"], eps)
    a1 = ts.bulk_radius(r["points"], eps)
    assert np.max(np.abs(a1 - a0)) < 1e-9
    # non-symmetric: tracers do leave (paper §3), so the check above can fail
    rn = mx.segregation_curve(eps, 1.1 * eps, 2.0, 2.5, None, points=r0["points"], bins=80,
                              periods=60, domain="volume", return_points=True)
    assert np.max(np.abs(ts.bulk_radius(rn["points"], eps) - a0)) > 1e-3
    surf = mx.segregation_curve(eps, eps, 2.0, 2.5, 0.6, tracers=3000, bins=80, periods=40)
    seeds = mx.seed_surface(3000, 0.6, eps, np.random.default_rng(0))
    lay = surf["layout"]
    X = seeds.copy()
    I, fl, cnt, status = mx.segregation_periods(
        X, (seeds[:, 0] < 0).astype(np.int64), ts.Protocol(eps, eps, 2.0, 2.5).record,
        get_method("exact").kernel, 40, mx.layout_tables(lay, eps), lay.n_cells)
    np.testing.assert_array_equal(I, surf["I"])
    assert not status.any()
    assert np.max(np.abs(ts.bulk_radius(X, eps) - 0.6)) < 1e-9


def test_surface_seeds_lie_on_the_invariant_surface():
    pts = mx.seed_surface(2000, 0.55, 0.2, np.random.default_rng(3))
    np.testing.assert_allclose(ts.bulk_radius(pts, 0.2), 0.55, atol=1e-12)
    assert (pts[:, 1] <= 0).all()


# ------------------------------------------------------------------ fit


@pytest.mark.parametrize("tau,bias,noise", [(7.0, 0.05, 0.005), (20.0, 0.2, 0.01),
                                            (2.5, 0.01, 0.002)])
def test_fit_recovers_a_noisy_exponential(tau, bias, noise):
    rng = np.random.default_rng(11)
    n = np.arange(101)
    I = bias + (1 - bias) * np.exp(-n / tau) + rng.normal(0, noise, n.size)
    I[0] = 1.0
    f = mx.fit_curve(I)
    assert f["status"] == mx.OK
    assert abs(f["tau"] - tau) < 4 * f["tau_stderr"] + 0.02 * tau
    assert abs(f["bias"] - bias) < 4 * f["bias_stderr"] + 1e-3
    assert f["residual"] == pytest.approx(noise, rel=0.3)


def test_fit_status_flags():
    n = np.arange(101)
    assert mx.fit_curve(np.ones(101))["status"] == mx.NO_DECAY
    assert mx.fit_curve(0.3 + 0.7 * np.exp(-n / 0.2))["status"] == mx.FAST
    assert mx.fit_curve(0.1 + 0.9 * np.exp(-n / 80.0))["status"] == mx.SLOW
    assert mx.fit_curve(np.full(101, np.nan))["status"] == mx.FAILED
    assert mx.fit_curve(np.ones(4))["status"] == mx.FAILED
    f = mx.fit_curve(0.1 + 0.9 * np.exp(-n / 5.0), fit_start=10, fit_end=60)
    assert f["tau"] == pytest.approx(5.0, rel=1e-6) and f["bias"] == pytest.approx(0.1, abs=1e-8)


# ------------------------------------------------------------------ the output


def test_output_reports_failure_and_status(tmp_path):
    from tumblerstudy.study.spec import spec_from_text

    text = """
[grid]
eps_z = 0.15
eps_x = [0.15, 0.165]
theta_z = [0.0, 2.0]
theta_x = 2.5
rbar = 0.6
[outputs]
mixing = {tracers = 1500, bins = 60, periods = 30, curve = true}
"""
    ds = ts.run_study(spec_from_text(text, label="t.toml"), output=str(tmp_path / "m.nc"),
                      client="inline")
    ds = ts.open_archive(str(tmp_path / "m.nc")).load()
    sym = ds.sel(eps_x=0.15).isel(eps_z=0, theta_x=0, rbar=0)
    assert (sym.segregation.isel(period=0) == 1.0).all()
    assert int(sym.mixing_fit_status.sel(theta_z=0.0)) == mx.NO_DECAY     # x kept by the x rotation
    assert np.isnan(float(sym.tau.sel(theta_z=0.0)))
    assert int(sym.mixing_fit_status.sel(theta_z=2.0)) in (mx.OK, mx.SLOW)
    bad = ds.sel(eps_x=0.165)
    from tumblerstudy.study.archive import error_text

    assert (bad.mixing_status == 1).all() and "eps_z == eps_x" in str(error_text(bad, "mixing").ravel()[0])


def test_bad_knob_is_one_line_error():
    from tumblerstudy.study.spec import StudyError, spec_from_text

    with pytest.raises(StudyError, match="outputs.mixing.layout"):
        spec_from_text("[grid]\neps_z=0.1\neps_x=0.1\ntheta_z=1\ntheta_x=1\nrbar=0.5\n"
                       "[outputs]\nmixing = {layout = 'hex'}\n", label="t.toml")
