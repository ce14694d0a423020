"""lyapunov, poincare and mixing at a fill other than 1/2 (docs/fill_fraction.md section 11),
each against the Python reference map (``model/fill_closed_form.py``) run in a plain loop for a
few tracers; the half-full results are the existing tests' (unchanged code paths)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tumblerstudy.dynamics.seeds import seed_row
from tumblerstudy.model import fill_closed_form as fc
from tumblerstudy.model.geometry import surface_height
from tumblerstudy.scenes import lyapunov as ly

PI = math.pi


def _ref_map(p, row, ys):
    q, st = fc.period_map(p, row[0], row[1], row[2], row[3], ys)
    return np.array(q), st


def _ref_lyapunov(p, v, row, ys, checkpoints, h=1e-7):
    """The central-difference tangent of dynamics/lyapunov.py, written out on the reference map:
    w = (Phi(X + h v) - Phi(X - h v)) / 2h, log|w| summed, v = w / |w|, X = Phi(X)."""
    X = np.array(p, dtype=float)
    v = np.array(v, dtype=float) / np.linalg.norm(v)
    ls, out = 0.0, []
    for n in range(1, checkpoints[-1] + 1):
        a, _ = _ref_map(X + h * v, row, ys)
        b, _ = _ref_map(X - h * v, row, ys)
        w = (a - b) / (2 * h)
        nw = np.linalg.norm(w)
        ls += math.log(nw)
        v = w / nw
        X, st = _ref_map(X, row, ys)
        if st not in (fc.OK, fc.CORE):
            return None
        if n in checkpoints:
            out.append(ls / n)
    return np.array(out)


@pytest.mark.parametrize("fill", [0.35, 0.65])
@pytest.mark.parametrize("eps_x, theta", [(0.15, PI), (0.165, 0.7 * PI)])
def test_lyapunov_any_fill_against_the_reference(fill, eps_x, theta):
    """Exponents of 6 seeds over 40 periods equal the reference loop's to 2e-5 (the stencil's
    round-off ~1e-9 / h per period, and the two maps' 1e-12 difference amplified by the orbit)."""
    ys = surface_height(fill)
    row = (0.15, eps_x, theta, theta, 0.8)
    nt, periods = 6, 40
    hist, ck = ly.shell_exponents(np.array([row]), nt, periods, "uniform", method=None, fill=fill)
    seeds = np.empty((nt, 3))
    seed_row(0.8, max(0.15, eps_x), fill, ys, nt, 1, seeds)
    for p in seeds:             # the seeds: on the shell, in the bulk of both rotations
        assert abs(np.linalg.norm(p) - 0.8) < 1e-12
        assert not fc.in_layer(p, 0.15, ys, "z") and not fc.in_layer(p, eps_x, ys, "x")
    v0 = ly._start_vectors(nt, None)
    compared = 0
    for i in range(nt):
        ref = _ref_lyapunov(seeds[i], v0[i], row, ys, list(ck))
        if ref is None:
            assert np.isnan(hist[0, i]).all()
            continue
        assert np.allclose(hist[0, i], ref, rtol=0, atol=2e-5), (i, hist[0, i], ref)
        compared += 1
    assert compared >= 4


def test_lyapunov_rbar_rule_at_any_fill():
    with pytest.raises(ValueError, match=r"lyapunov: rbar = 0.3 .* fill = 0.3 is outside"):
        ly.shell_exponents(np.array([[0.15, 0.15, PI, PI, 0.3]]), 4, 8, fill=0.3)


from tumblerstudy.scenes import poincare as pc  # noqa: E402


@pytest.mark.parametrize("fill", [0.35, 0.65])
@pytest.mark.parametrize("seeding", ["transect", "uniform"])
def test_poincare_any_fill_against_the_reference(fill, seeding):
    """Stored positions and bulk radii of the shell seeds at fill != 1/2 equal the reference
    map's orbit in a plain loop (positions 1e-9 over 20 periods; radius: fc.bulk_radius)."""
    ys = surface_height(fill)
    P = np.array([[0.15, 0.165, PI, PI, 0.8], [0.15, 0.15, 0.7 * PI, 0.7 * PI, 0.9]])
    knobs = pc.POINCARE.validate_knobs({"tracers": 5, "periods": 20, "seeding": seeding})
    pos, rad = pc.poincare_points(P, knobs, None, fill=fill)
    mode = ["transect", "uniform"].index(seeding)
    for j, row in enumerate(P):
        seeds = np.empty((5, 3))
        seed_row(row[4], max(row[0], row[1]), fill, ys, 5, mode, seeds)
        for i in range(5):
            X = seeds[i]
            for n in range(21):
                assert np.allclose(pos[j, i, n], X, rtol=0, atol=1e-9), (j, i, n)
                assert abs(rad[j, i, n] - fc.bulk_radius(X, row[0], ys, "z")) < 1e-9
                X, st = _ref_map(X, row, ys)
                assert st in (fc.OK, fc.CORE)


def test_poincare_corner_tracer_is_nan_not_a_failure():
    """At fill 0.3 a tracer on the free surface is in the corner set (docs/fill_fraction.md
    1.3): NaN from period 1, no error; the other tracer runs."""
    ys = surface_height(0.3)
    knobs = pc.POINCARE.validate_knobs({"seeding": "points", "periods": 3,
                                       "points": [[0.1, ys, 0.2], [0.1, -0.7, 0.2]]})
    pos, rad = pc.poincare_points(np.array([[0.15, 0.15, PI, PI, 0.8]]), knobs, None, fill=0.3)
    assert np.isfinite(pos[0, 0, 0]).all() and np.isnan(pos[0, 0, 1:]).all()
    assert np.isnan(rad[0, 0, 1:]).all()
    assert np.isfinite(pos[0, 1]).all()


from tumblerstudy.dynamics import mixing_bed as mb  # noqa: E402
from tumblerstudy.protocol import param_record  # noqa: E402


def _bed_cell_ref(p, fill, K, M, J):
    """The bed cell of docs/fill_fraction.md section 11 written with numpy's arctan2."""
    x, y, z = p
    g = (2 + 3 * y - y ** 3) / 4 / fill
    k = min(max(int(math.floor(g * K)), 0), K - 1)
    j = min(int(math.floor((x * x + z * z) / (1 - y * y) * J)), J - 1)
    phi = math.atan2(z, x) % (2 * PI)
    s = min(int(math.floor(phi / (2 * PI) * M)), M - 1)
    return (j * K + k) * M + s


@pytest.mark.parametrize("fill", [0.3, 0.5, 0.7])
def test_bed_cells_have_equal_volume(fill):
    """Uniform points in the bed (rejection from the cube) fill the cells equally within 5
    sigma; the reference cell function agrees with the kernel's on every point."""
    ys = surface_height(fill)
    rng = np.random.default_rng(5)
    p = rng.uniform(-1, 1, size=(400_000, 3))
    p = p[(np.einsum("ij,ij->i", p, p) < 1) & (p[:, 1] < ys)][:150_000]
    K, M, J = mb.bed_shape(40, 2)
    c = mb.bed_cell(p, fill, K, M, J)
    assert all(c[i] == _bed_cell_ref(p[i], fill, K, M, J) for i in range(0, len(p), 97))
    n = np.bincount(c, minlength=K * M * J)
    mean = len(p) / (K * M * J)
    assert n.size == K * M * J and np.abs(n - mean).max() < 5 * math.sqrt(mean)
    s = mb.seed_bed(K * M * J * 3, fill, K, M, J, rng)      # stratified: 3 in every cell
    assert np.all(np.einsum("ij,ij->i", s, s) <= 1 + 1e-12) and np.all(s[:, 1] <= ys + 1e-12)
    assert np.all(np.bincount(mb.bed_cell(s, fill, K, M, J)) == 3)


@pytest.mark.parametrize("fill", [0.35, 0.65])
def test_bed_mixing_against_the_reference(fill):
    """I(n) of 240 tracers over 6 periods equals the one computed from the reference map's
    orbits in a plain loop, binned by the reference cell function (1e-12)."""
    ys = surface_height(fill)
    row = (0.15, 0.165, 0.7 * PI, 0.7 * PI)
    K, M, J = mb.bed_shape(24, 2)
    R = param_record(*row, fill)
    from tumblerstudy.model.integrators import get_method
    res = mb.bed_curve(R, get_method("exact").kernel, fill=fill, tracers=240, bins=24, radial=2,
                       periods=6, seed=3, return_points=True)
    pts = mb.seed_bed(240, fill, K, M, J, np.random.default_rng(3))
    S = (pts[:, 0] < 0).astype(int)
    X = [np.array(q) for q in pts]
    alive = np.ones(len(X), dtype=bool)
    for n in range(7):
        cnt = np.zeros(K * M * J)
        c1 = np.zeros(K * M * J)
        for i, q in enumerate(X):
            if alive[i]:
                c = _bed_cell_ref(q, fill, K, M, J)
                cnt[c] += 1
                c1[c] += S[i]
        occ = cnt > 0
        conc = c1[occ] / cnt[occ]
        m = conc.mean()
        I = conc.var() / (m * (1 - m))
        assert abs(res["I"][n] - I) < 1e-12, (n, res["I"][n], I)
        assert res["count"][n] == alive.sum()
        for i in range(len(X)):
            if alive[i]:
                q, st = fc.period_map(X[i], *row, ys)
                alive[i] = st in (fc.OK, fc.CORE)
                X[i] = np.array(q)
    assert res["I"][0] == 1.0


def test_mixing_half_full_domains_refuse_other_fills(tmp_path):
    import tumblerstudy
    from tumblerstudy.study.errors import StudyError
    p = tmp_path / "m.toml"
    p.write_text('[study]\nname = "m"\n[grid]\neps_z = 0.15\neps_x = 0.15\ntheta_z = "pi"\n'
                 'theta_x = "pi"\nrbar = 0.8\nfill = [0.4, 0.5]\n[outputs]\n'
                 'mixing = {tracers = 200, bins = 20, periods = 5, domain = "volume"}\n')
    with pytest.raises(StudyError, match="use domain = 'bed'"):
        tumblerstudy.run_study(p, tmp_path / "m.nc", client="inline")


def test_every_half_full_output_names_its_reason():
    """Each output that is not computed at any fill has a one-line reason in the refusal."""
    from tumblerstudy.scenes.base import available_outputs, get_output
    from tumblerstudy.scenes.fill_support import HALF_FULL_ONLY
    for o in available_outputs():
        if not get_output(o).any_fill:
            assert o in HALF_FULL_ONLY and "\n" not in HALF_FULL_ONLY[o]


from tumblerstudy.dynamics import never_sheared as ns  # noqa: E402


@pytest.mark.parametrize("fill, eps_x, angles", [(0.7, 0.1, (2.0, 2.7)), (0.8, 0.12, (PI, PI)),
                                                 (0.75, 0.1, (4.6, 5.1))])
def test_never_sheared_against_the_reference(fill, eps_x, angles):
    """Pointwise: the driver's rigid-motion test says 'never sheared' exactly where the
    reference map's touches_layer never fires in a plain loop (400 points, 12 periods), and the
    set contains the analytic ball |X| < r_c (docs/fill_fraction.md section 5).  It is *not*
    always inside Core_z & Core_x: a rotation by theta < 2 pi sweeps only an arc of a circle, so a
    point whose circle meets the layer may still avoid it for ever (found at fill 0.7, angles
    (2.0, 2.7): 3 of 4000 points over 200 periods; docs section 11)."""
    ys = surface_height(fill)
    eps_z = 0.1
    rng = np.random.default_rng(11)
    pts = ns.bed_points(400, fill, rng)
    # enrich the sample near the core so that the set is not empty by chance
    pts[:150] *= 0.5
    got = ns.never_sheared(pts, eps_z, eps_x, *angles, fill, periods=12)
    rc = max(0.0, ys - max(eps_z, eps_x) * math.sqrt(1 - ys * ys))
    for p, g in zip(pts, got):
        q, ok = p, True
        for _ in range(12):
            if fc.touches_layer(q, eps_z, ys, angles[0], "z"):
                ok = False
                break
            q, _ = fc.rotate_point(q, eps_z, ys, angles[0], "z")
            if fc.touches_layer(q, eps_x, ys, angles[1], "x"):
                ok = False
                break
            q, _ = fc.rotate_point(q, eps_x, ys, angles[1], "x")
        assert g == ok, p
        if np.linalg.norm(p) < rc:
            assert g
    assert 5 < got.sum() < 400


def test_never_sheared_is_empty_at_or_below_half_full():
    for fill in (0.45, 0.5):
        pts = ns.bed_points(300, fill, np.random.default_rng(1))
        assert not ns.never_sheared(pts, 0.15, 0.15, PI, PI, fill, periods=10).any()


def test_half_full_named_equals_unnamed(tmp_path):
    """A study naming fill = 0.5 gives lyapunov, poincare and mixing (volume) byte for byte what
    the study without fill gives (the half-full code paths are unchanged; docs section 11 also
    compares them with the commit before this work: identical archives)."""
    import tumblerstudy
    text = ('[study]\nname = "b"\n[grid]\neps_z = 0.15\neps_x = [0.15, 0.165]\ntheta_z = "pi"\n'
            'theta_x = "0.7*pi"\nrbar = 0.8\n{fill}\n[outputs]\n'
            'lyapunov = {{tracers = 6, periods = 40}}\npoincare = {{tracers = 3, periods = 20}}\n'
            'mixing = {{tracers = 300, bins = 20, periods = 20, domain = "volume", curve = true}}\n')
    ds = []
    for k, fill in enumerate(("", "fill = 0.5")):
        p = tmp_path / f"s{k}.toml"
        p.write_text(text.format(fill=fill))
        ds.append(tumblerstudy.run_study(p, tmp_path / f"s{k}.nc", client="inline"))
    import xarray as xr
    a, b = (xr.open_dataset(tmp_path / f"s{k}.nc") for k in range(2))
    assert list(a.data_vars) == list(b.data_vars)
    for v in a.data_vars:
        assert a[v].values.tobytes() == b[v].values.tobytes(), v
