"""``[run] compression``: which variables HDF5 compresses, and the same numbers either way."""

import netCDF4
import numpy as np
import pytest

import tumblerstudy
from tumblerstudy.study.spec import StudyError, load_spec

STUDY = """
[study]
name = "comp"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.16]
theta_z = "pi"
theta_x = "pi"
rbar = 0.9
[outputs]
poincare = {{tracers = 3, periods = 30}}
escape_rate = {{tracers = 3, periods = 40}}
{run}
"""


def _filters(path):
    with netCDF4.Dataset(path) as nc:
        return {name: bool(v.filters().get("zlib")) for name, v in nc.variables.items()
                if v.chunking() != "contiguous"}


@pytest.mark.parametrize("mode", [None, "fast", "zlib", "none"])
def test_compression_chooses_the_filters_and_keeps_the_numbers(tmp_path, mode):
    run = f'[run]\ncompression = "{mode}"' if mode else ""
    study = tmp_path / "s.toml"
    study.write_text(STUDY.format(run=run))
    ds = tumblerstudy.run_study(study, tmp_path / "a.nc", client="inline", quiet=True)
    f = _filters(tmp_path / "a.nc")
    floats = ["poincare_position", "poincare_bulk_radius", "escape_msd", "escape_rate"]
    ints = ["poincare_status", "escape_rate_error"]
    mode = mode or "fast"
    # a per-point record of >= 16 values (positions, msd) is compressed only under "zlib";
    # a scalar float never; flags and codes always except under "none"
    assert f["poincare_position"] == f["escape_msd"] == (mode == "zlib")
    assert f["escape_rate"] is False
    assert all(f[v] == (mode != "none") for v in ints), f
    # the stored numbers do not depend on the filters: compare with an uncompressed run
    plain = tmp_path / "p.toml"
    plain.write_text(STUDY.format(run='[run]\ncompression = "none"'))
    other = tumblerstudy.run_study(plain, tmp_path / "p.nc", client="inline", quiet=True)
    for v in floats:
        np.testing.assert_array_equal(ds[v].values, other[v].values)
    assert ds["escape_rate_status"].values.max() == 0


def test_bad_compression_is_one_line_naming_the_key(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(STUDY.format(run='[run]\ncompression = "gzip"'))
    with pytest.raises(StudyError) as e:
        load_spec(study)
    msg = str(e.value)
    assert "run.compression" in msg and "fast, zlib, none" in msg and "\n" not in msg
