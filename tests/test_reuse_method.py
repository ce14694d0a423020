"""A changed ``[method]`` must never reuse the old method's values (issue: silently
reused results).  Every reuse path is exercised: the finished archive on the same ``-o``,
an interrupted work file, and a grown grid (values imported point by point).  The
reference is a fresh run of the second study into its own file: the reused-or-not
archive must equal it bit for bit, and differ from the first method's numbers."""

import numpy as np
import pytest
import xarray as xr

import tumblerstudy
from engine_helpers import Stop, interrupt_after

BASE = """
[study]
name = "reuse"
[grid]
eps_z = 0.15
eps_x = 0.16
theta_z = "pi"
theta_x = "pi"
rbar = {rbar}
[outputs]
escape_rate = {{tracers = 6, periods = 30}}
[method]
{method}
[run]
chunk_size = 1
"""

METHODS = [
    ('kind = "rk4"\ndt = 0.01', 'kind = "rk4"\ndt = 0.005'),
    ('kind = "exact"', 'kind = "exact32"'),
    ('kind = "exact"', 'kind = "rk4"\ndt = 0.01'),
]


def _study(tmp_path, name, method, rbar="[0.7, 0.8]"):
    p = tmp_path / f"{name}.toml"
    p.write_text(BASE.format(method=method, rbar=rbar))
    return p


@pytest.mark.parametrize("first,second", METHODS)
def test_changed_method_recomputes_a_finished_archive(tmp_path, first, second):
    s1, s2 = _study(tmp_path, "a", first), _study(tmp_path, "b", second)
    out = tmp_path / "r.nc"
    ds1 = tumblerstudy.run_study(s1, out, executor="inline", quiet=True)
    v1 = ds1["escape_msd"].values.copy()
    ds1.close()
    ds2 = tumblerstudy.run_study(s2, out, executor="inline", quiet=True)
    assert ds2.attrs["points_computed"] == 2 and ds2.attrs["points_reused"] == 0
    ref = tumblerstudy.run_study(s2, tmp_path / "ref.nc", executor="inline", quiet=True)
    xr.testing.assert_identical(ds2.drop_attrs(), ref.drop_attrs())
    # the mean-square displacement curve is continuous in the method (the rate estimate
    # of 6 tracers may round to the same value)
    assert not np.array_equal(ds2["escape_msd"].values, v1)
    # and the same method again is reused, not recomputed
    ds3 = tumblerstudy.run_study(s2, out, executor="inline", quiet=True)
    assert ds3.attrs["points_reused"] == 2 and ds3.attrs["points_computed"] == 0


def test_changed_method_does_not_resume_an_interrupted_work_file(tmp_path, monkeypatch):
    s1 = _study(tmp_path, "a", 'kind = "exact"', rbar="[0.6, 0.7, 0.8]")
    s2 = _study(tmp_path, "b", 'kind = "exact32"', rbar="[0.6, 0.7, 0.8]")
    out = tmp_path / "r.nc"
    restore = interrupt_after(monkeypatch, 2)
    with pytest.raises(Stop):
        tumblerstudy.run_study(s1, out, executor="inline", quiet=True)
    restore()
    assert (tmp_path / "r.nc.parts" / "work.nc").exists()
    ds = tumblerstudy.run_study(s2, out, executor="inline", quiet=True)
    assert ds.attrs["points_computed"] == 3 and ds.attrs["points_reused"] == 0
    ref = tumblerstudy.run_study(s2, tmp_path / "ref.nc", executor="inline", quiet=True)
    xr.testing.assert_identical(ds.drop_attrs(), ref.drop_attrs())


def test_changed_method_does_not_import_into_a_grown_grid(tmp_path):
    s1 = _study(tmp_path, "a", 'kind = "rk4"\ndt = 0.01')
    s2 = _study(tmp_path, "b", 'kind = "rk4"\ndt = 0.005', rbar="[0.6, 0.7, 0.8]")
    s3 = _study(tmp_path, "c", 'kind = "rk4"\ndt = 0.01', rbar="[0.6, 0.7, 0.8]")
    out = tmp_path / "r.nc"
    tumblerstudy.run_study(s1, out, executor="inline", quiet=True).close()
    ds = tumblerstudy.run_study(s2, out, executor="inline", quiet=True)
    assert ds.attrs["points_computed"] == 3 and ds.attrs["points_reused"] == 0
    ds.close()
    # positive control: the same method on a grown grid does import the old points
    out2 = tmp_path / "q.nc"
    tumblerstudy.run_study(s1, out2, executor="inline", quiet=True).close()
    ds = tumblerstudy.run_study(s3, out2, executor="inline", quiet=True)
    assert ds.attrs["points_reused"] == 2 and ds.attrs["points_computed"] == 1
