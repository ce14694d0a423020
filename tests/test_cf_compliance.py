"""Every built-in output's archive is CF-1.8 (compliance-checker, all priority levels),
reads back through xarray as it was computed (string labels, flags, ``.sel(coord="x")``),
and cf_xarray finds its coordinates with the shipped criteria.  One tiny archive per
output (a 1 x 2 grid, a few tracers and periods): the checker runs through its Python API
and the checks that need it are skipped, with the reason, where it is not installed."""

import io
import contextlib

import netCDF4
import numpy as np
import pytest
import xarray as xr

import tumblerstudy as ts
from tumblerstudy.scenes.base import _is_builtin, available_outputs, get_output
from tumblerstudy.study.archive import CF_CRITERIA
from tumblerstudy.study.archive import encoding as enc

#: knobs of the tiniest archive of each built-in output (every one must be listed here)
TINY = {
    "bowl_depth": "{kmax = 2}",
    "connections": "{arc_length = 0.5, periods = 5}",
    "escape_rate": "{tracers = 3, periods = 20}",
    "fixed_points": "{n_seeds = 4, n_seeds_other = 4, kmax = 1}",
    "homoclinic_critical": "{scan = 2, tol = 0.05, arc_length = 0.5, periods = 5}",
    "islands": "{rays = 3, seeds = 4, periods = 5, birkhoff_periods = 10, grid_periods = 10, "
               "grid_spacing = 0.1}",
    "lyapunov": "{tracers = 2, periods = 8}",
    "mixing": "{tracers = 64, bins = 4, periods = 5}",
    "period_one_curves": "{resolution = 21, vertices = 5, max_curves = 12}",
    "poincare": "{tracers = 2, periods = 3}",
    "transport": "{periods = 5, spacing = 0.1, residence_bins = 4}",
}
STUDY = """[study]
name = "cf_{name}"
[grid]
eps_z = 0.15
eps_x = 0.15
theta_z = "pi"
theta_x = ["0.95*pi", "pi"]
rbar = 0.6
[outputs]
{name} = {knobs}
"""
BUILTIN = sorted(n for n in available_outputs() if _is_builtin(get_output(n)))


def test_every_builtin_output_has_a_tiny_archive():
    assert sorted(TINY) == BUILTIN


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    d = tmp_path_factory.mktemp("cf")
    paths = {}
    for name in BUILTIN:
        p = d / f"{name}.toml"
        p.write_text(STUDY.format(name=name, knobs=TINY[name]))
        paths[name] = d / f"{name}.nc"
        ts.run_study(p, paths[name], executor="inline")
    return paths


def _checker():
    try:
        from compliance_checker.runner import CheckSuite, ComplianceChecker
    except ImportError as exc:          # the test extra installs it
        pytest.skip(f"compliance-checker is not importable ({exc})")
    with contextlib.redirect_stdout(io.StringIO()):
        CheckSuite.load_all_available_checkers()
    return ComplianceChecker


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
@pytest.mark.parametrize("name", BUILTIN)
def test_checker_passes_at_every_level(archives, name, tmp_path):
    checker = _checker()
    report = tmp_path / "report.txt"
    # "lenient" counts every finding, low priority included; errors: a check crashed
    ok, errors = checker.run_checker(str(archives[name]), ["cf:1.8"], 0, "lenient",
                                     output_filename=str(report))
    assert ok and not errors, report.read_text()
    assert "All tests passed!" in report.read_text()


@pytest.mark.parametrize("name", BUILTIN)
def test_file_holds_only_cf_types_and_reads_back(archives, name):
    out = get_output(name)
    with netCDF4.Dataset(archives[name]) as nc:
        for vname, var in nc.variables.items():
            assert isinstance(var.datatype, np.dtype), vname          # no vlen strings
            assert var.dtype.str[1:] in enc.ALLOWED, (vname, var.dtype)
            assert "units" not in var.ncattrs() or var.units not in ("1", ""), vname
            if var.dtype.kind == "i" and var.dtype.itemsize == 1:
                assert {"flag_values", "flag_meanings"} <= set(var.ncattrs()), vname
                assert len(var.flag_values) == len(var.flag_meanings.split()), vname
    ds = ts.open_archive(archives[name])
    with ds:
        assert int(ds[f"{name}_status"].max()) == 0
        for v in out.variables:
            da = ds[v.name]
            declared = np.dtype(v.dtype)
            # ints stay ints, floats floats; an int with a fill value reads as float (NaN
            # where its point failed), as it always has
            kind = "f" if v.fill_value is not None else declared.kind
            assert da.dtype.kind == kind, v.name
            assert da.attrs["long_name"] and da.attrs["description"], v.name
            if v.flags:
                assert list(da.attrs["flag_values"]) == [k for k, _ in sorted(v.flags)]
        if "coord" in ds.dims:
            assert list(ds.coord.values) == ["x", "y", "z"]
            for da in ds.data_vars.values():
                if "coord" in da.dims:
                    assert da.sel(coord="y").dims == tuple(d for d in da.dims if d != "coord")
        for c in ds.coords:
            assert ds[c].dtype.kind in "ifO", c
            if ds[c].dtype.kind == "O":
                assert all(isinstance(s, str) for s in ds[c].values), c


def test_cf_xarray_finds_parameters_time_axis_and_flags(archives):
    cfx = pytest.importorskip("cf_xarray")
    with ts.open_archive(archives["poincare"]) as ds:
        with cfx.set_options(custom_criteria=CF_CRITERIA):
            assert ds.cf.axes == {"T": ["period"]}
            for p in ("eps_z", "eps_x", "theta_z", "theta_x", "rbar"):
                assert ds.cf[p].name == p
            assert ds.cf["T"].name == "period"
        assert bool((ds["poincare_status"].cf == "done").all())
    with ts.open_archive(archives["fixed_points"]) as ds:
        kind = ds["fixed_point_kind"]
        assert set(kind.attrs["flag_meanings"].split()) >= {"hyperbolic", "elliptic"}
        assert ((kind.cf == "hyperbolic") == (kind == 1)).all()


def test_labels_are_short_and_plot_without_unit_one(archives):
    with ts.open_archive(archives["escape_rate"]) as ds:
        from xarray.plot.utils import label_from_attrs

        # the label is the long_name alone (xarray wraps it at 30 characters)
        label = label_from_attrs(ds["escape_rate"])
        assert label.replace("\n", " ") == ds["escape_rate"].attrs["long_name"]
        assert label_from_attrs(ds["theta_x"]).endswith("[radian]")
        assert "[1]" not in label_from_attrs(ds["eps_x"])
    for name in BUILTIN:
        for v in get_output(name).variables:
            assert len(v.long_name) <= enc.LONG_NAME_MAX, (v.name, v.long_name)


# ---- the policy itself (no archive needed)

def test_wide_integers_are_int32_or_an_error_naming_the_variable():
    dt, attrs, fill = enc.declare("n", "i8", {"long_name": "n", "units": "1"}, fill=-1)
    assert dt == np.int32 and "units" not in attrs and fill == -1 and fill.dtype == np.int32
    assert enc.encode("n", np.array([1, -2], dtype=np.int64), dt).dtype == np.int32
    with pytest.raises(enc.EncodingError, match=r"archive variable n: value 4294967296 does not "
                                                r"fit int32 \(allowed range"):
        enc.encode("n", np.array([2**32], dtype=np.int64), dt)


def test_category_codes_must_declare_flags_and_bool_round_trips(tmp_path):
    with pytest.raises(enc.EncodingError, match="must declare its flags"):
        enc.declare("kind", "i1", {"long_name": "kind"})
    dt, attrs, _ = enc.declare("ok", "bool", {"long_name": "ok"})
    assert dt == np.int8 and attrs["flag_meanings"] == "false true"
    path = tmp_path / "b.nc"
    with netCDF4.Dataset(path, "w") as nc:
        nc.createDimension("n", 3)
        enc.create_coordinate(nc, "n", ("n",), *enc.coordinate("n", ["a", "bb", "c"], {}))
        var = nc.createVariable("ok", dt, ("n",))
        var.setncatts(attrs)
        var[:] = enc.encode("ok", np.array([True, False, True]), dt)
    with xr.open_dataset(path) as ds:
        assert ds["ok"].dtype == bool and list(ds["ok"].values) == [True, False, True]
        assert list(ds["n"].values) == ["a", "bb", "c"] and ds.sel(n="bb")["ok"].item() is False


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
@pytest.mark.parametrize("name", ["fixed_points", "connections"])
def test_compare_copy_keeps_the_policy(archives, name, tmp_path):
    """``compare -o`` rewrites an archive through xarray: the same policy applies there."""
    from tumblerstudy.study.compare import compare

    out = tmp_path / f"c_{name}.nc"
    compare(archives[name], out=out)
    checker = _checker()
    ok, errors = checker.run_checker(str(out), ["cf:1.8"], 0, "lenient",
                                     output_filename=str(tmp_path / "r.txt"))
    assert ok and not errors, (tmp_path / "r.txt").read_text()
    with ts.open_archive(archives[name]) as a, ts.open_archive(out) as b:
        for v in a.data_vars:
            assert a[v].dtype == b[v].dtype, v
            np.testing.assert_array_equal(a[v].values, b[v].values)


def _wide(params, knobs, method):
    eps = np.asarray(params["eps_z"])
    return {"cf_wide_count": np.where(eps > 0.2, 2**40, 7).astype(np.int64)}


def test_a_value_outside_int32_fails_its_point_not_the_run(tmp_path):
    from tumblerstudy.scenes.base import Output, Variable, register_output, unregister_output

    register_output(Output(name="cf_wide", description="int64 results", depends_on=("eps_z",),
                           variables=(Variable("cf_wide_count", "a count", "1", "", dtype="i8"),),
                           compute_chunk=_wide), replace=True)
    try:
        p = tmp_path / "w.toml"
        p.write_text('[study]\nname = "w"\n[grid]\neps_z = [0.1, 0.3]\neps_x = 0.1\n'
                     'theta_z = "pi"\ntheta_x = "pi"\n[outputs]\ncf_wide = {}\n')
        ts.run_study(p, tmp_path / "w.nc", executor="inline")
        with ts.open_archive(tmp_path / "w.nc") as ds:
            assert ds["cf_wide_count"].dtype == np.int32
            assert list(ds["cf_wide_status"].values) == [0, 1]
            assert int(ds["cf_wide_count"].values[0]) == 7
            from tumblerstudy.study.archive import error_text
            assert "does not fit int32" in error_text(ds, "cf_wide")[1]
    finally:
        unregister_output("cf_wide")
