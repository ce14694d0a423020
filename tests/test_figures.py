"""Figures: every command writes a non-blank PNG of the expected size, and plots the archive's data."""

import math
import os

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from PIL import Image

import tumblerstudy as ts
from tumblerstudy import figures
from tumblerstudy.figures import FIGURES, FigureError
from tumblerstudy.figures import bowls as bd
from tumblerstudy.figures import chaos as ch
from tumblerstudy.figures import escape as er
from tumblerstudy.figures import mixing as mxf
from tumblerstudy.figures import period_one as p1
from tumblerstudy.figures import radial as rc
from tumblerstudy.figures import sections as ps
from tumblerstudy.figures._common import DPI
from tumblerstudy.study.spec import spec_from_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIZES = {"radial_change": rc.FIGSIZE, "period_one_curves": p1.FIGSIZE,
         "poincare_sections": ps.FIGSIZE_WNS, "escape_rates": er.FIGSIZE,
         "saddle_node": ps.FIGSIZE_DSNBF, "bowl_depths": bd.FIGSIZE,
         "kam_tubes": ch.FIGSIZE_KAM, "spexplain": ch.FIGSIZE_SP, "chaos_map": ch.FIGSIZE_MAP,
         "tau_bias": mxf.FIGSIZE_TAU_BIAS, "mixing_map": mxf.FIGSIZE_MAP,
         "mixing_curves": mxf.FIGSIZE_CURVES,
         "manifolds": (10.0, 9.0), "barriers": (11.0, 5.5), "fibres": (11.0, 5.0),
         "homoclinic_critical": (10.5, 4.6), "fill_fraction": (11.0, 6.6)}


def _check_png(path, name):
    assert os.path.getsize(path) < 200_000
    with Image.open(path) as im:
        w, h = im.size
        a = np.asarray(im.convert("L"), dtype=float)
    fw, fh = SIZES[name]
    assert (w, h) == (round(fw * DPI), round(fh * DPI))
    assert a.std() > 10.0                      # not blank
    assert (a < 128).mean() > 0.005            # some ink


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_command_writes_png(name, tmp_path):
    from tumblerstudy.cli import main

    out = tmp_path / f"{name}.png"
    assert main(["figure", name, "-o", str(out)]) == 0
    _check_png(out, name)


def _archive(tmp_path, text, name):
    path = tmp_path / f"{name}.nc"
    ts.run_study(spec_from_text(text), output=path, client="inline")
    return str(path)


def test_poincare_sections_plot_the_archive(tmp_path):
    path = _archive(tmp_path, ps.wns_study(tracers=3, periods=20), "wns")
    ds = ts.open_archive(path)
    fig, data = figures.figure("poincare_sections", archive=path, output=tmp_path / "w.png")
    _check_png(tmp_path / "w.png", "poincare_sections")
    assert len(data) == 9
    assert sorted({k[0] for k in data}) == [0.45, 0.62, 0.9]      # row (b): the paper's 0.62
    want = ds.sel(rbar=0.62, eps_x=0.1515).poincare_position.squeeze().values
    np.testing.assert_array_equal(data[(0.62, 0.1515)], want)
    assert "20 periods" in fig._suptitle.get_text() and "default" not in fig._suptitle.get_text()


def test_saddle_node_plots_the_archive(tmp_path):
    path = _archive(tmp_path, ps.dsnbf_study(tracers=4, periods=20), "dsnbf")
    ds = ts.open_archive(path)
    fig, data = figures.saddle_node(path)
    np.testing.assert_array_equal(data[0.56], ds.sel(rbar=0.56).poincare_position.squeeze().values)
    assert data["sqrt_c1"] == pytest.approx(0.5449, abs=1e-4)       # the caption's value
    # the panels approach sqrt(c1) from above and end on it (panel (c): the tangent shell)
    rb = [k for k in data if k != "sqrt_c1"]
    assert min(rb) == data["sqrt_c1"] and all(r >= data["sqrt_c1"] for r in rb)


def test_escape_rates_plot_the_archive(tmp_path):
    path = _archive(tmp_path, er.escape_study(tracers=5, periods=40), "esc")
    ds = ts.open_archive(path)
    fig, data = figures.escape_rates(path)
    np.testing.assert_array_equal(data[0.165], ds.sel(eps_x=0.165).poincare_bulk_radius.squeeze().values)
    np.testing.assert_array_equal(data["period"], np.arange(41))
    # symmetric panel: radius conserved (paper §3)
    assert np.ptp(data[0.15]) < 1e-12


def test_period_one_curves_plot_the_archive(tmp_path):
    text = p1.DEFAULT_STUDY.replace("period_one_curves = {}",
                                    "period_one_curves = {resolution = 151, vertices = 30}")
    path = _archive(tmp_path, text, "p1")
    ds = ts.open_archive(path)
    fig, data = figures.period_one_curves(path)
    assert len(data["curves"]) == 3
    P = ds.p1_curve_position.isel(case=2).values
    reg = ds.p1_curve_region.isel(case=2).values
    want = [P[i][np.isfinite(P[i, :, 0])] for i in range(len(reg)) if reg[i] > 0]
    got = [c[0] for c in data["curves"][2]]
    assert len(got) == len(want)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
    assert data["protocols"][2] == pytest.approx((0.2, 0.1, 12 * math.pi / 11, math.pi))


def test_bowl_depths_plot_the_archive(tmp_path):
    text = bd.DEFAULT_STUDY.replace("num = 49", "num = 9").replace("num = 73", "num = 13")
    path = _archive(tmp_path, text, "bowl")
    ds = ts.open_archive(path)
    fig, data = figures.bowl_depths(path)
    np.testing.assert_array_equal(data["numeric_depth"],
                                  ds.bowl_depth_z.squeeze().transpose("eps_z", "theta_z").values)
    # where the bowl exists the numeric depth is the closed form sqrt(c)
    e, t = np.meshgrid(data["eps"], data["theta"], indexing="ij")
    ok = np.isfinite(data["numeric_depth"])
    np.testing.assert_allclose(data["numeric_depth"][ok], np.sqrt(ts.analytic.c(e, t))[ok], atol=1e-9)
    # above theta = (1 + eps) pi no streamline has period theta: the black lines are the
    # resonant bowls of period theta/2, whose depth is sqrt(c(eps, theta/2)), not Eq. c_bowls
    above = t > (1 + e) * math.pi * (1 + 1e-12)
    assert above.any() and not ok[above].any()
    deep = data["numeric_deepest"][above]
    np.testing.assert_allclose(deep, np.sqrt(ts.analytic.c(e, t / 2))[above], atol=1e-9)
    near_2pi = (t[above] >= 1.8 * math.pi) & (e[above] <= 0.3)   # Eq. c_bowls reads shallow there
    assert near_2pi.any()
    assert (deep[near_2pi] > np.sqrt(ts.analytic.c(e, t))[above][near_2pi]).all()
    assert (data["filled_k"][data["filled_k"] > 0] <= 2).all()


def test_bowl_depths_resonant_bowl_at_two_pi():
    """At theta = 2 pi, eps = 0.15 the deepest period-one bowl is the period-pi one:
    sqrt(c(0.15, pi)) - 0.15 = 0.395 below the layer (Eq. c_bowls at 2 pi reads 0.0)."""
    from tumblerstudy.scenes.bowl_depth import numeric_bowl_depths

    d = numeric_bowl_depths(0.15, 2 * math.pi, kmax=2)
    assert math.isnan(d[0]) and d[1] - 0.15 == pytest.approx(0.3949, abs=1e-4)
    fd, k = bd._deepest_closed_form(np.array([0.15]), np.array([2 * math.pi]), 2)
    assert k[0] == 2 and fd[0] == pytest.approx(d[1], abs=1e-12)
    assert float(ts.analytic.bowl_depth_below_layer(0.15, 2 * math.pi)) == pytest.approx(0.0042, abs=1e-4)


def test_radial_change_plots_the_trajectory():
    fig, data = figures.radial_change()
    p = ts.Protocol(0.15, 0.2, 5 * math.pi / 12, 5 * math.pi / 12)
    want = ts.trajectory((-0.25, -0.5, -0.1), p, 1, 400)
    np.testing.assert_array_equal(data[0.2].position.values, want.position.values)
    np.testing.assert_allclose(data[0.2].position.values[-1], ts.iterate((-0.25, -0.5, -0.1), p, 1),
                               rtol=0, atol=1e-14)
    with pytest.raises(FigureError):
        figures.radial_change("some.nc")


def test_errors_are_one_line_exit_2(tmp_path, capsys):
    from tumblerstudy.cli import main

    assert main(["figure", "bowl_depths", "--archive", str(tmp_path / "missing.nc")]) == 2
    path = _archive(tmp_path, er.escape_study(tracers=2, periods=3), "e")
    assert main(["figure", "bowl_depths", "--archive", path, "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "bowl_depth" in err[1]
    assert not (tmp_path / "x.png").exists()


def test_shipped_figure_studies_are_the_defaults():
    pairs = {"figure_p1_curv_exmpl.toml": p1.DEFAULT_STUDY,
             "figure_psecs_wns.toml": ps.wns_study(**ps.WNS_DEFAULT),
             "figure_psecs_dsnbf.toml": ps.dsnbf_study(**ps.DSNBF_DEFAULT),
             "figure_escape_rates.toml": er.escape_study(**er.DEFAULT),
             "figure_bowl_depths.toml": bd.DEFAULT_STUDY}
    for f, text in pairs.items():
        with open(os.path.join(ROOT, "studies", f)) as fh:
            a = spec_from_text(fh.read())
        b = spec_from_text(text)
        assert a.outputs == b.outputs and a.params == b.params
        for k in a.points:
            np.testing.assert_array_equal(a.points[k], b.points[k])


def test_cases_archive_is_refused_with_one_line(tmp_path, capsys):
    from tumblerstudy.cli import main

    text = """
[[cases]]
eps_z = 0.15
eps_x = 0.15
theta_z = "pi"
theta_x = "pi"
rbar = 0.9
[outputs]
poincare = {tracers = 2, periods = 3}
"""
    path = _archive(tmp_path, text, "cases")
    for name in ("poincare_sections", "saddle_node", "escape_rates"):
        assert main(["figure", name, "--archive", path, "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all("product grid" in e for e in err)
