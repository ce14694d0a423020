"""The archive as other tools see it: CF details at the netCDF level, combining archives of
one study family, sweeps of knobs and method settings as coordinates, region writes."""

import json
import math

import netCDF4
import numpy as np
import pytest
import xarray as xr

import tumblerstudy
from tumblerstudy.study import archive
from tumblerstudy.study.archive import error_text, open_family
from tumblerstudy.study.archive import slabs as _slabs

BASE = """
[study]
name = "family"
[grid]
eps_z = 0.15
eps_x = {eps_x}
theta_z = "pi"
theta_x = "pi"
rbar = [0.7, 0.9]
[outputs]
escape_rate = {{tracers = 3, periods = 30}}
"""


def run(tmp_path, text, name, **kw):
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return tumblerstudy.run_study(p, tmp_path / f"{name}.nc", executor="inline", **kw), tmp_path / f"{name}.nc"


def test_slabs_cover_a_flat_range_exactly():
    rng = np.random.default_rng(1)
    for shape in [(5,), (3, 4), (2, 3, 4), (1, 5, 1, 3), (4, 1, 2, 3, 2)]:
        n = math.prod(shape)
        for _ in range(30):
            a, b = sorted(rng.integers(0, n + 1, 2))
            mark = np.zeros(shape, dtype=int)
            seen = 0
            for sl, cnt in _slabs(int(a), int(b), shape):
                block = mark[sl]
                assert block.size == cnt
                mark[sl] += 1
                seen += cnt
            flat = mark.ravel()
            assert seen == b - a and (flat[a:b] == 1).all() and flat[:a].sum() + flat[b:].sum() == 0


def test_cf_details_at_the_netcdf_level(tmp_path):
    text = BASE.format(eps_x="[0.15, 0.165]") + '[method]\nkind = "rk4"\ndt = [0.001, 0.5]\n'
    ds, path = run(tmp_path, text, "cf")
    with netCDF4.Dataset(path) as nc:
        assert nc.Conventions == "CF-1.8" and "tumblerstudy" in nc.history
        for name in nc.ncattrs():
            v = nc.getncattr(name)
            assert not (isinstance(v, np.ndarray) and v.dtype == np.int64), name
            assert not isinstance(v, np.int64), name
        for name, var in nc.variables.items():
            assert var.dtype != np.int64, name
            assert var.datatype != str and not isinstance(var.datatype, netCDF4.VLType), name
            for a in var.ncattrs():
                val = var.getncattr(a)
                assert not (isinstance(val, np.ndarray) and val.dtype == np.int64), (name, a)
            if name in nc.dimensions:                      # coordinate variables
                assert "_FillValue" not in var.ncattrs(), name
        st = nc["escape_rate_status"]
        assert list(st.flag_values) == [-1, 0, 1] and st.flag_meanings == "not_computed done failed"
        for name in ("escape_rate", "escape_slope", "escape_rate_status", "escape_rate_error"):
            assert nc[name].filters()["fletcher32"], name          # damage is detected on read
        assert nc["escape_rate_status"].filters()["zlib"]
        assert "escape_rate_status" in nc["escape_rate"].ancillary_variables
    # dt = 0.5 is unfit for rk4 (StiffnessError): failed there, done at dt = 0.001
    st = ds["escape_rate_status"]
    assert int(st.sel(dt=0.001).max()) == 0 and int(st.sel(dt=0.5).min()) == 1
    msgs = error_text(ds, "escape_rate")
    assert msgs.shape == st.shape
    assert set(np.asarray(msgs)[0].ravel()) == {""}
    assert all("StiffnessError" in m for m in np.asarray(msgs)[1].ravel())


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_compliance_checker_if_installed(tmp_path):
    cc = pytest.importorskip("compliance_checker.runner")
    _, path = run(tmp_path, BASE.format(eps_x="[0.15, 0.165]"), "cc")
    from compliance_checker.runner import CheckSuite, ComplianceChecker

    CheckSuite.load_all_available_checkers()
    ok, errors = ComplianceChecker.run_checker(str(path), ["cf:1.8"], 0, "normal",
                                               output_filename=str(tmp_path / "r.txt"))
    assert ok and not errors, (tmp_path / "r.txt").read_text()
    assert cc


def test_two_archives_of_one_family_combine_with_provenance(tmp_path):
    whole, _ = run(tmp_path, BASE.format(eps_x="[0.15, 0.155, 0.16, 0.165]"), "whole")
    _, a = run(tmp_path, BASE.format(eps_x="[0.15, 0.155]"), "a")
    _, b = run(tmp_path, BASE.format(eps_x="[0.16, 0.165]"), "b")
    with open_family([b, a]) as ds:
        ds = ds.load()
    assert list(ds.eps_x.values) == [0.15, 0.155, 0.16, 0.165]
    for v in ("escape_rate", "escape_slope", "escape_rate_status", "escape_rate_error"):
        np.testing.assert_array_equal(ds[v].values, whole[v].values)
    # provenance: both study texts kept, the shared attributes once
    texts = sorted(json.loads(ds.attrs["study_text"]))
    assert len(texts) == 2 and "0.15, 0.155" in texts[0] and "0.16, 0.165" in texts[1]
    assert ds.attrs["title"] == "family" and ds.attrs["combined_archives"] == 2
    assert len(ds.attrs["history"].splitlines()) == 2
    # the run counts are the family's: 4 + 4 points (not the 4 both archives share)
    assert ds.attrs["points_total"] == 8 == ds.attrs["points_computed"]
    assert ds.attrs["points_failed"] == 0 and ds.attrs["tasks"] >= 2
    assert "study_text" in ds.attrs["combined_lists"].split()
    # exported at the top level, with chunks= for dask
    assert tumblerstudy.open_family is open_family
    with tumblerstudy.open_family([a, b], chunks={}) as dk:      # the files' own chunks
        assert dk["escape_rate"].chunks[1] == (2, 2)             # eps_x: one chunk per file
        np.testing.assert_array_equal(dk["escape_rate"].values, whole["escape_rate"].values)
    with tumblerstudy.open_archive(a, chunks={}) as one:
        assert hasattr(one["escape_rate"].data, "dask")
    # plain xarray works too (and archives of different outputs merge: distinct names):
    # combine_by_coords' default combine_attrs ("no_conflicts") refuses the differing
    # provenance, so the docs name "drop_conflicts" (or open_family); open_mfdataset's
    # default ("override") keeps the first archive's attributes
    c = xr.combine_by_coords([xr.open_dataset(a), xr.open_dataset(b)], combine_attrs="drop_conflicts")
    np.testing.assert_array_equal(c["escape_rate"].values, whole["escape_rate"].values)
    with xr.open_mfdataset([a, b]) as m:
        np.testing.assert_array_equal(m["escape_rate"].values, whole["escape_rate"].values)


def test_combined_provenance_nests(tmp_path):
    """xarray may combine in steps; a combined input counts as its archives."""
    from tumblerstudy.study.archive import combine_attrs

    def one(i):
        return {"study_fingerprint": f"f{i}", "title": "t", "points_total": np.int32(3),
                "study_text": f"text {i}", "history": f"run {i}"}
    ab = combine_attrs([one(0), one(1)])
    cd = combine_attrs([one(2), one(3)])
    nested = combine_attrs([ab, cd])
    flat = combine_attrs([one(i) for i in range(4)])
    assert nested["points_total"] == 12 == flat["points_total"]
    assert nested["combined_archives"] == 4 == flat["combined_archives"]
    assert json.loads(nested["study_text"]) == [f"text {i}" for i in range(4)]
    assert nested["study_text"] == flat["study_text"] and nested["title"] == "t"
    assert nested["history"].splitlines() == [f"run {i}" for i in range(4)]


def test_knob_and_method_sweeps_are_coordinates(tmp_path):
    text = BASE.format(eps_x="[0.15, 0.165]").replace("periods = 30", "periods = [20, 30]")
    text += '[method]\nkind = "rk4"\ndt = [0.002, 0.001]\n'
    ds, _ = run(tmp_path, text, "sweep")
    assert ds["escape_rate"].dims == ("periods", "dt", "eps_z", "eps_x", "theta_z", "theta_x", "rbar")
    assert ds["escape_slope"].dims[-1] == "tracer"
    assert list(ds.periods.values) == [20, 30] and list(ds.dt.values) == [0.001, 0.002]
    assert ds.periods.dtype == np.int32
    # every combination equals a plain study of that combination alone
    for periods in (20, 30):
        for dt in (0.001, 0.002):
            one = BASE.format(eps_x="[0.15, 0.165]").replace("periods = 30", f"periods = {periods}")
            one += f'[method]\nkind = "rk4"\ndt = {dt}\n'
            ref, _ = run(tmp_path, one, f"one_{periods}_{dt}")
            np.testing.assert_array_equal(ds["escape_slope"].sel(periods=periods, dt=dt).values,
                                          ref["escape_slope"].values)
    # more periods: a longer regression of the same orbit, so the slopes differ
    assert not np.array_equal(ds["escape_slope"].sel(periods=20).values,
                              ds["escape_slope"].sel(periods=30).values)


def test_sweep_errors_are_one_line(tmp_path):
    from tumblerstudy.study.spec import StudyError, spec_from_text

    bad = BASE.format(eps_x="0.15").replace("tracers = 3", "tracers = [3, 4]")
    with pytest.raises(StudyError, match="outputs.escape_rate.tracers: sets the size of dimension .tracer., so it cannot be swept"):
        spec_from_text(bad, "s.toml")
    bad = BASE.format(eps_x="0.15").replace("periods = 30", "periods = [30, 30]")
    with pytest.raises(StudyError, match="duplicate value"):
        spec_from_text(bad, "s.toml")
    bad = BASE.format(eps_x="0.15").replace("periods = 30", "periods = [30, 1]")
    with pytest.raises(StudyError, match=r"outputs.escape_rate.periods\[1\]"):
        spec_from_text(bad, "s.toml")
    bad = BASE.format(eps_x="0.15") + '[method]\nkind = "rk4"\ndt = [0.001, -1]\n'
    with pytest.raises(StudyError, match="method.dt"):
        spec_from_text(bad, "s.toml")


def test_cf_xarray_finds_parameters_and_flags(tmp_path):
    cfx = pytest.importorskip("cf_xarray")
    ds, _ = run(tmp_path, BASE.format(eps_x="[0.15, 0.165]"), "cfx")
    with cfx.set_options(custom_criteria=archive.CF_CRITERIA):
        for p in ("eps_z", "eps_x", "theta_z", "theta_x", "rbar"):
            assert ds.cf[p].name == p
    st = ds["escape_rate_status"]
    assert bool((st.cf == "done").all())
