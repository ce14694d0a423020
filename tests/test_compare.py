"""``tumblerstudy compare``: end to end through the CLI, and the categories on crafted archives."""

import hashlib
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from tumblerstudy import cli
from tumblerstudy.study import compare as cmp
from tumblerstudy.study.archive import open_archive
from tumblerstudy.study.archive import combined_error, combined_status

PI = math.pi

STUDY = """
[study]
name = "all_three"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.165]
theta_z = ["pi", "1.9*pi"]
theta_x = "pi"
rbar = [0.6, 0.9]
[outputs]
escape_rate = {tracers = 4, periods = 40}
fixed_points = {n_seeds = 16, n_seeds_other = 16, kmax = 2}
bowl_depth = {kmax = 3}
"""


def sha(path):
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    study = d / "all_three.toml"
    study.write_text(STUDY)
    out = d / "all_three.nc"
    r = subprocess.run([sys.executable, "-m", "tumblerstudy.cli", "run", str(study), "-o", str(out),
                        "--workers", "1", "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return out


def test_archive_dims_and_attributes(archive):
    P5 = ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")
    with open_archive(archive) as ds:
        assert ds["escape_rate"].dims == P5
        assert ds["n_fixed_points"].dims == P5
        assert ds["n_fixed_points_analytic"].dims == P5
        assert ds["fixed_point_x"].dims == P5 + ("fixed_point",)
        assert ds["fixed_point_x_analytic"].dims == P5 + ("analytic_fixed_point",)
        assert ds["other_fixed_point_x"].dims == P5 + ("other_fixed_point",)
        for ax in "zx":
            assert ds[f"bowl_depth_{ax}"].dims == (f"eps_{ax}", f"theta_{ax}")
            assert ds[f"bowl_depth_{ax}_analytic"].dims == (f"eps_{ax}", f"theta_{ax}")
            assert ds[f"bowl_depth_{ax}_resonant"].dims == (f"eps_{ax}", f"theta_{ax}", "resonance")
        assert ds["resonance"].values.tolist() == [2, 3]
        assert ds["fixed_point"].size == 8
        for name, v in ds.data_vars.items():
            if name in ("status", "error"):
                continue
            for a in ("long_name", "description"):
                assert v.attrs.get(a), (name, a)
            # units only where dimensional (radian); dimensionless values carry none (CF 3.1)
            assert v.attrs.get("units", "radian") == "radian", name
        assert ds["fixed_point_kind"].dtype == np.int8
        assert int(combined_status(ds).max()) == 0
        sym = ds.sel(eps_x=0.15, theta_z=PI, rbar=0.6).squeeze()
        assert float(sym["n_fixed_points"]) == 4 == float(sym["n_fixed_points_analytic"])
        assert float(sym["escape_rate"]) <= 1e-12


def test_compare_cli_writes_beside_and_in_place(archive, tmp_path, capsys):
    before = sha(archive)
    beside = tmp_path / "beside.nc"
    assert cli.main(["compare", str(archive), "-o", str(beside)]) == 0
    table = capsys.readouterr().out
    assert sha(archive) == before  # -o leaves the original untouched
    with xr.open_dataset(beside) as ds:
        agree = ds["fixed_points_count_agree"]
        # symmetric grid points: compared; non-symmetric: not comparable (-1)
        assert (agree.sel(eps_x=0.165) == -1).all()
        assert (agree.sel(eps_x=0.15, theta_z=PI) == 1).all()
        err = ds["bowl_depth_z_abs_error"]
        assert err.dims == ("eps_z", "theta_z")
        assert float(err.sel(theta_z=PI).squeeze()) < 1e-12
        assert np.isnan(float(err.sel(theta_z=1.9 * PI, method="nearest").squeeze()))
        assert int(ds["bowl_z_agree"].sel(theta_z=1.9 * PI, method="nearest").squeeze()) == 0
        assert (ds["escape_rate_agree"].sel(eps_x=0.15) == 1).all()
        assert ds.attrs["compare_disagreements"] > 0
        assert "escape_slope" in ds  # everything else kept
    # the table names the regions where they disagree
    assert "theta > (1+eps)*pi" in table
    assert "non-symmetric" in table
    assert "resonant bowls" in table
    # --strict: exit 1 on disagreement; in place: the archive gains the variables
    assert cli.main(["compare", str(archive), "--strict", "--in-place"]) == 1
    with xr.open_dataset(archive) as ds:
        assert "fixed_points_count_agree" in ds and "n_fixed_points" in ds


def test_compare_failure_leaves_the_archive_intact(archive, tmp_path, monkeypatch):
    before = sha(archive)
    files = set(os.listdir(archive.parent))

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", boom)
    with pytest.raises(OSError):
        cmp.compare(archive)
    assert sha(archive) == before
    assert set(os.listdir(archive.parent)) == files  # no temporary file left behind


def test_bad_input_exits_2(tmp_path, capsys):
    assert cli.main(["compare", str(tmp_path / "missing.nc")]) == 2
    bad = tmp_path / "bad.nc"
    bad.write_text("not netcdf")
    assert cli.main(["compare", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "missing.nc" in err


# --------------------------------------------------------------------------- crafted archives

def crafted(**over):
    """A small product-grid dataset with the variables compare reads (values set by hand)."""
    eps = np.array([0.15])
    th = np.array([0.1, PI, 1.9 * PI])
    rb = np.array([0.6, 0.9])
    ds = xr.Dataset(coords={"eps_z": eps, "eps_x": eps, "theta_z": th, "theta_x": [PI],
                            "rbar": rb})
    shape = (1, 1, 3, 1, 2)
    dims = ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")
    ds["bowl_depth_z"] = (("eps_z", "theta_z"), [[np.nan, 0.5449303627002884, np.nan]])
    ds["bowl_depth_z_analytic"] = (("eps_z", "theta_z"), [[0.16, 0.5449303627002884, 0.17]])
    ds["bowl_depth_z_resonant"] = (("eps_z", "theta_z", "resonance"),
                                   [[[np.nan], [0.175], [0.9]]])
    n = np.full(shape, 4.0)
    n[0, 0, 0, 0, :] = 0
    ds["n_fixed_points"] = (dims, n)
    an = np.full(shape, 4.0)
    ds["n_fixed_points_analytic"] = (dims, an)
    proven = np.zeros(shape, np.int8)
    proven[0, 0, 1, 0, :] = 1
    ds["fixed_points_analytic_proven"] = (dims, proven)
    ds["n_fixed_points_resonant"] = (dims, np.zeros(shape))
    ds["escape_rate"] = (dims, np.zeros(shape))
    for k, v in over.items():
        ds[k] = v
    return ds


def rows_by(rows, comparison):
    return {r.category: r for r in rows if r.comparison == comparison}


def test_categories_on_a_crafted_archive():
    ds = crafted()
    rows = cmp.compare_dataset(ds)
    b = rows_by(rows, "bowl_z")
    assert b["agree"].n == 1
    assert b["no streamline of period theta (theta < eps*pi)"].n == 1
    assert b["no streamline of period theta (theta > (1+eps)*pi)"].n == 1
    assert rows_by(rows, "resonant_bowls_z")["resonant bowls the analytic result misses"].n == 2
    f = rows_by(rows, "fixed_points")
    assert f["agree, symmetric, bowls valid (proven)"].n == 2
    assert f["disagree, bowls invalid (formula outside its domain)"].n == 2
    assert f["agree, bowls invalid"].n == 2
    assert ds["fixed_points_count_agree"].sel(theta_z=0.1).values.ravel().tolist() == [0, 0]
    assert rows_by(rows, "escape_rate")["symmetric, zero to round-off (section 3)"].n == 6
    # bowls 1 + 1, resonant 2, fixed_points 2 and fixed_points_all 2
    assert ds.attrs["compare_disagreements"] == 1 + 1 + 2 + 2 + 2
    text = cmp.format_table(rows)
    assert "DIFFER" in text and "theta_z=0.1" in text


def test_a_disagreement_in_the_proven_region_is_reported():
    ds = crafted()
    ds["n_fixed_points"][0, 0, 1, 0, 0] = 3.0
    ds["escape_rate"][0, 0, 1, 0, 0] = 1e-6
    rows = cmp.compare_dataset(ds)
    assert rows_by(rows, "fixed_points")["DISAGREE, symmetric, bowls valid (proven)"].n == 1
    assert rows_by(rows, "escape_rate")["DISAGREE: symmetric but nonzero"].n == 1


def test_strict_exit_status(tmp_path):
    good = crafted(bowl_depth_z=(("eps_z", "theta_z"), [[0.16, 0.5449303627002884, 0.17]]),
                   bowl_depth_z_resonant=(("eps_z", "theta_z", "resonance"),
                                          [[[np.nan], [np.nan], [np.nan]]]))
    good["n_fixed_points"][:] = 4.0
    p = tmp_path / "good.nc"
    good.to_netcdf(p)
    assert cli.main(["compare", str(p), "--strict"]) == 0
    p2 = tmp_path / "bad.nc"
    crafted().to_netcdf(p2)
    assert cli.main(["compare", str(p2)]) == 0
    assert cli.main(["compare", str(p2), "--strict"]) == 1


def test_cases_layout():
    # [[cases]] archives: one 'case' dim, parameters as coordinates along it
    ds = xr.Dataset(coords={"case": np.arange(3),
                            "eps_z": ("case", [0.15, 0.15, 0.2]),
                            "theta_z": ("case", [PI, 2.0 * PI, PI])})
    ds["bowl_depth_z"] = ("case", [0.5449303627002884, np.nan, 0.6])
    ds["bowl_depth_z_analytic"] = ("case", [0.5449303627002884, 0.3, 0.6 + 1e-6])
    rows = cmp.compare_dataset(ds)
    b = rows_by(rows, "bowl_z")
    assert b["agree"].n == 1
    assert b["depth differs"].n == 1 and b["depth differs"].ranges["eps_z"][0] == 0.2
    assert b["no streamline of period theta (theta > (1+eps)*pi)"].n == 1
