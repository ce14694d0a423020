"""Output poincare: stored periods only, paper's seeds, equals the exact map."""

import math

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy.scenes import get_output
from tumblerstudy.scenes.escape import tracer_statistics
from tumblerstudy.study.spec import StudyError, spec_from_text

STUDY = """
[study]
name = "poincare_test"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.165]
theta_z = "pi"
theta_x = "pi"
rbar = 0.9
[outputs]
poincare = {{tracers = 6, periods = 60, every = {every}}}
"""


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    path = tmp_path_factory.mktemp("poincare") / "p.nc"
    ts.run_study(spec_from_text(STUDY.format(every=10)), output=path, client="inline")
    return ts.open_archive(path)


def test_dims_and_stored_periods(archive):
    v = archive.poincare_position
    assert v.dims[-3:] == ("tracer", "period", "coord")
    assert list(archive.period.values) == [0, 10, 20, 30, 40, 50, 60]
    assert archive.sizes["tracer"] == 6
    assert list(archive.coord.values) == ["x", "y", "z"]      # the same labels in every output
    assert v.sel(coord="x").dims == v.dims[:-1]
    assert "units" not in v.attrs and "long_name" in v.attrs     # dimensionless (CF 3.1)


def test_positions_equal_orbit_of_the_paper_seeds(archive):
    for ex in archive.eps_x.values:
        ds = archive.sel(eps_x=ex).squeeze()
        seeds = ds.poincare_position.sel(period=0).values
        # transect z = -x on the shell rbar, in the bulk of both rotations
        np.testing.assert_allclose(seeds[:, 2], -seeds[:, 0], rtol=0, atol=0)
        np.testing.assert_allclose(np.linalg.norm(seeds, axis=1), 0.9, atol=1e-14)
        e = max(0.15, ex)
        assert np.all(seeds[:, 1] < -e * np.sqrt(1 - seeds[:, 0] ** 2 - seeds[:, 2] ** 2))
        p = ts.Protocol(0.15, float(ex), math.pi, math.pi)
        orb = ts.orbit(seeds, p, 60)[:, ::10]
        got = ds.poincare_position.values
        # same map; compare where round-off differences between kernels are not yet amplified
        # by the chaotic map (the first 20 periods), and the stored radius with its definition
        np.testing.assert_allclose(got[:, :3], orb[:, :3], rtol=0, atol=1e-10)
        r = ds.poincare_bulk_radius.values
        np.testing.assert_allclose(r, ts.bulk_radius(got.reshape(-1, 3), 0.15, "z").reshape(r.shape),
                                   rtol=0, atol=1e-15)


def test_symmetric_case_conserves_the_shell(archive):
    r = archive.sel(eps_x=0.15).poincare_bulk_radius.values
    assert np.ptp(r) < 1e-12
    r2 = archive.sel(eps_x=0.165).poincare_bulk_radius.values
    assert np.ptp(r2) > 1e-4


def test_same_tracers_as_escape_rate():
    P = np.array([[0.15, 0.165, math.pi, math.pi, 0.9]])
    out = get_output("poincare")
    knobs = out.validate_knobs({"tracers": 4, "periods": 50})
    res = out.run_chunk({k: P[:, i] for i, k in enumerate(("eps_z", "eps_x", "theta_z", "theta_x", "rbar"))},
                        knobs, {"kind": "exact"})
    r = res["poincare_bulk_radius"][0]                      # (tracer, period)
    n = np.arange(51)
    slopes = np.array([np.polyfit(n, ri - ri[0], 1)[0] for ri in r])
    slope, _, _ = tracer_statistics(P, 4, 50)
    np.testing.assert_allclose(slopes, slope[0], rtol=1e-6, atol=1e-12)


def test_user_points_and_knob_errors():
    out = get_output("poincare")
    pts = [[-0.25, -0.5, -0.1], [0.0, -0.7, 0.1]]
    knobs = out.validate_knobs({"seeding": "points", "points": pts, "periods": 5})
    assert out.extra_dims(knobs) == {"tracer": 2, "period": 6, "coord": 3}
    res = out.run_point({"eps_z": 0.15, "eps_x": 0.2, "theta_z": 1.0, "theta_x": 2.0, "rbar": 0.5},
                        knobs, {"kind": "exact"})
    np.testing.assert_allclose(res["poincare_position"],
                               ts.orbit(np.array(pts), ts.Protocol(0.15, 0.2, 1.0, 2.0), 5),
                               rtol=0, atol=1e-12)
    for bad, key in (({"seeding": "points"}, "points"), ({"first": 10, "periods": 5}, "first"),
                     ({"points": [[0, 0.5, 0]]}, "points"), ({"every": 0}, "every")):
        with pytest.raises(Exception) as ei:
            out.validate_knobs(bad)
        assert getattr(ei.value, "key", None) == key


def test_study_file_rejects_bad_knob():
    with pytest.raises(StudyError, match="outputs.poincare.every"):
        spec_from_text(STUDY.format(every=0))
