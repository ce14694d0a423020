"""First contact (issue 22): the CLI's help, plan-free commands and ``import tumblerstudy`` load
no numba kernels they do not run, and ``info`` no xarray, pandas or dask.  Structural (what is in ``sys.modules`` in a fresh
interpreter), not a timing test."""

import subprocess
import sys
import textwrap

import pytest

CHECK = textwrap.dedent("""
    import sys
    sys.argv = ["tumblerstudy"] + sys.argv[1:]
    try:
        from tumblerstudy.cli import entry
        entry()
    except SystemExit:
        pass
    heavy = ("numba", "tumblerstudy.model", "tumblerstudy.model.stepper")
    if sys.argv[1:2] == ["info"]:            # info reads the archive with netCDF4 alone
        heavy += ("xarray", "dask", "pandas")
    bad = [m for m in heavy if m in sys.modules]
    print("LOADED", bad)
""")


def _loaded(*args, cwd=None):
    r = subprocess.run([sys.executable, "-c", CHECK, *args], capture_output=True, text=True,
                       cwd=cwd, timeout=300)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("LOADED")]
    assert line, r.stdout + r.stderr
    return line[-1]


def test_import_loads_no_numba():
    r = subprocess.run([sys.executable, "-c", "import sys, tumblerstudy; print('numba' in sys.modules)"],
                       capture_output=True, text=True, timeout=300)
    assert r.stdout.strip() == "False", r.stderr


def test_help_loads_no_numba():
    assert _loaded("--help") == "LOADED []"


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    d = tmp_path_factory.mktemp("fc")
    study = d / "tiny.toml"
    study.write_text('[study]\nname = "tiny"\n[grid]\neps_z = 0.15\neps_x = [0.15, 0.16]\n'
                     'theta_z = "pi"\ntheta_x = "pi"\nrbar = 0.8\n'
                     '[outputs]\nescape_rate = {tracers = 4, periods = 20}\n')
    out = d / "tiny.nc"
    subprocess.run([sys.executable, "-m", "tumblerstudy", "run", str(study), "-o", str(out)],
                   check=True, capture_output=True, timeout=900)
    return out


def test_small_exact_run_loads_no_numba(tmp_path):
    """The README's quickstart shape (a small exact escape_rate study, with and without a
    ``[method]`` table) runs the numpy lanes (scenes/escape_numpy) and loads no Numba at all;
    the same study as exact32 does (it runs compiled)."""
    base = ('[study]\nname = "q"\n[grid]\neps_z = 0.15\neps_x = [0.15, 0.165]\n'
            'theta_z = "pi"\ntheta_x = "pi"\nrbar = [0.7, 0.9]\n'
            '[outputs]\nescape_rate = {tracers = 4, periods = 30}\n')
    for i, (method, heavy) in enumerate([("", "[]"), ('[method]\nkind = "exact"\n', "[]"),
                                          ('[method]\nkind = "exact32"\n', None)]):
        study = tmp_path / f"q{i}.toml"
        study.write_text(base + method)
        got = _loaded("run", str(study), "-o", str(tmp_path / f"q{i}.nc"), "--quiet")
        assert (tmp_path / f"q{i}.nc").exists(), got
        if heavy is None:
            assert "'numba'" in got, got
        else:
            assert got == f"LOADED {heavy}", (method, got)


def test_info_loads_no_numba(archive):
    assert _loaded("info", str(archive)) == "LOADED []"


def test_info_loads_no_xarray(archive):
    """``info`` reads with netCDF4 alone (the ``heavy`` list of CHECK includes xarray/dask)."""
    assert _loaded("info", str(archive)) == "LOADED []"


def _tiny_fill_archive(path):
    """A small netCDF file with the encodings ``info`` must show as xarray does: integer and
    float variables with a non-NaN ``_FillValue`` (values equal to it masked)."""
    import netCDF4
    import numpy as np

    with netCDF4.Dataset(path, "w") as nc:
        nc.title = "fills"
        nc.createDimension("rbar", 3)
        nc.createDimension("eps_x", 2)
        c = nc.createVariable("rbar", "f8", ("rbar",))
        c[:] = [0.6, 0.7, 0.8]
        c.units = "1"
        nc.createVariable("eps_x", "f8", ("eps_x",))[:] = [0.15, 0.16]
        for name, typ, fill, vals in (("a_i1", "i1", -1, [[1, -1], [3, 4], [5, 6]]),
                                      ("a_i8", "i8", -7, [[1, 2], [-7, 4], [5, 6]]),
                                      ("a_f4", "f4", 9.0, [[1.5, 9.0], [3.25, 4], [5, 6]]),
                                      ("a_f8", "f8", np.nan, [[np.nan, 2], [3, 4], [5, 6]])):
            v = nc.createVariable(name, typ, ("rbar", "eps_x"), fill_value=fill)
            v.set_auto_maskandscale(False)
            v[:] = np.array(vals)
            v.long_name = name
        st = nc.createVariable("a_status", "i1", ("rbar", "eps_x"))
        st[:] = [[0, 1], [0, 0], [-1, 0]]
        er = nc.createVariable("a_error", "i4", ("rbar", "eps_x"))
        er[:] = [[0, 5], [0, 0], [0, 0]]
        er.error_table = '{"5": "a: failed here"}'


@pytest.mark.parametrize("which", ["study", "fills"])
def test_info_netcdf4_view_equals_xarray(archive, tmp_path, which):
    """The netCDF4 view that ``info`` reads shows what xarray shows (xarray as the
    reference): same dims, coordinates and variables in the same order, same dtypes and
    values (NaN where masked), same attributes, and the same printed summary."""
    import netCDF4
    import numpy as np
    import xarray as xr

    from tumblerstudy.scenes.base import PARAMS
    from tumblerstudy.study.archive.info import plain_view, summary
    from tumblerstudy.study.archive.reading import describe_archive

    path = archive if which == "study" else tmp_path / "fills.nc"
    if which == "fills":
        _tiny_fill_archive(path)
    with netCDF4.Dataset(path) as nc, xr.open_dataset(path, engine="netcdf4") as ds:
        view = plain_view(nc)
        assert view is not None
        assert list(view.sizes.items()) == list(ds.sizes.items())
        assert list(view.coords) == list(ds.coords)
        assert list(view.data_vars) == list(ds.data_vars)
        for name in list(ds.coords) + list(ds.data_vars):
            got, want = view[name].values, np.asarray(ds[name].values)
            assert got.dtype == want.dtype, name
            assert np.array_equal(got, want, equal_nan=True), name
            assert view[name].attrs.keys() == ds[name].attrs.keys(), name
            assert view[name].dims == ds[name].dims, name
        assert describe_archive(path) == summary(ds, path, PARAMS)
