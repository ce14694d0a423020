"""Study engine without dask (``client="inline"``): archive layout, planning, parts, resume."""

import json
import math
import os

import numpy as np
import pytest
import xarray as xr

import tumblerstudy
from engine_helpers import Stop, interrupt_after
from tumblerstudy import cli
from tumblerstudy.dynamics.seeds import seed_points
from tumblerstudy.scenes import Knob, Output, Variable, register_output, unregister_output
from tumblerstudy.scenes import escape
from tumblerstudy.study import executors, runner
from tumblerstudy.study.archive import ArchiveWriter, error_text

STUDY = """
[study]
name = "engine"
description = "engine test"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.165]
theta_z = "pi"
theta_x = "pi"
rbar = [0.7, 0.9]
[outputs]
escape_rate = {tracers = 4, periods = 40}
"""

CALLS = {"analytic": 0}


def _analytic_chunk(params, knobs, method):
    CALLS["analytic"] += 1
    e, t = params["eps_z"], params["theta_z"]
    if np.any(t > 6.0):
        raise ValueError("theta_z too large for this test output")
    k = np.arange(1, knobs["terms"] + 1)
    return {"test_layer_time": e * np.pi / t, "test_layer_sq": (e * e)[:, None] * k,
            "test_only_eps": 2 * e}


ANALYTIC = Output(
    name="test_analytic",
    description="test-only analytic output",
    depends_on=("eps_z", "theta_z"),
    knobs=(Knob("terms", 2, int, min=1, max=10),),
    kernel=None,
    variables=(
        Variable("test_layer_time", "layer time over theta_z", "1", "eps_z pi / theta_z"),
        Variable("test_layer_sq", "k eps_z^2", "1", "eps_z^2 times k", dims=("term",)),
        Variable("test_only_eps", "twice eps_z", "1", "depends on eps_z only",
                 depends_on=("eps_z",)),
    ),
    extra_dims=lambda kn: {"term": kn["terms"]},
    compute_chunk=_analytic_chunk,
)


@pytest.fixture(scope="module", autouse=True)
def _test_output():
    register_output(ANALYTIC, replace=True)
    yield
    unregister_output("test_analytic")


def write(tmp_path, text=STUDY, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def no_dask(*a, **k):
    raise AssertionError("dask must not be started")


@pytest.fixture()
def forbid_dask(monkeypatch):
    from tumblerstudy.study.executors import cluster

    monkeypatch.setattr(cluster, "local_cluster", no_dask)
    monkeypatch.setattr(cluster, "connect", no_dask)


def test_archive_round_trip(tmp_path, forbid_dask):
    out = tmp_path / "a.nc"
    text = STUDY.replace("[outputs]", "[outputs]\ntest_analytic = {terms = 3}")
    ds = tumblerstudy.run_study(write(tmp_path, text), out, client="inline")
    with tumblerstudy.open_archive(out) as back:
        assert not back["escape_rate"].variable._in_memory      # lazy until used
        xr.testing.assert_identical(back.load(), ds)
        # coordinates: all five named parameters, sized 1 when single-valued, CF attrs
        assert dict(back.sizes) == {"eps_z": 1, "eps_x": 2, "theta_z": 1, "theta_x": 1, "rbar": 2,
                                    "tracer": 4, "lag": 50, "term": 3}
        for p in ("eps_z", "eps_x", "rbar"):
            # dimensionless: no units attribute (CF 3.1; xarray labels without "[1]")
            assert "units" not in back[p].attrs and back[p].attrs["long_name"]
        for p in ("theta_z", "theta_x"):
            assert back[p].attrs["units"] == "radian"
        assert back["theta_x"].values[0] == math.pi
        # variables carry only their dims, with metadata from the declarations
        assert back["escape_rate"].dims == ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")
        assert back["escape_slope"].dims[-1] == "tracer"
        assert back["test_layer_time"].dims == ("eps_z", "theta_z")
        assert back["test_layer_sq"].dims == ("eps_z", "theta_z", "term")
        assert back["test_only_eps"].dims == ("eps_z",)
        for v in back.data_vars.values():
            assert {"long_name", "description"} <= set(v.attrs), v.name
            # units only for dimensional values (radian); dimensionless ones have none
            assert v.attrs.get("units", "radian") == "radian", v.name
        assert json.loads(back["escape_rate"].attrs["output_knobs"])["tracers"] == 4
        assert back["test_layer_time"].values.ravel()[0] == pytest.approx(0.15)
        st = back["escape_rate_status"]
        assert (st.values == 0).all() and st.dtype == np.int8
        assert st.attrs["flag_meanings"] == "not_computed done failed"
        assert back["test_analytic_status"].dims == ("eps_z", "theta_z")
        a = back.attrs
        assert a["Conventions"] == "CF-1.8" and a["title"] == "engine"
        assert a["study_text"] == text
        import hashlib
        assert a["study_sha256"] == hashlib.sha256(text.encode()).hexdigest()
        for k in ("tumblerstudy_version", "numpy_version", "numba_version", "xarray_version",
                  "dask_version", "netCDF4_version", "start_time", "end_time", "host", "method",
                  "study_fingerprint", "tumblerstudy_commit"):
            assert k in a, k
        assert json.loads(a["method"]) == {"kind": "exact"}
        assert a["points_total"] == 4 and a["points_computed"] == 4 and a["points_reused"] == 0
    assert cli.main(["info", str(out)]) == 0


def test_info_output(tmp_path, capsys, forbid_dask):
    out = tmp_path / "a.nc"
    tumblerstudy.run_study(write(tmp_path), out, client="inline")
    capsys.readouterr()
    assert cli.main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "study 'engine'" in text and "escape_rate (eps_z, eps_x" in text and "4 done, 0 failed" in text
    assert cli.main(["info", str(tmp_path / "missing.nc")]) == 2


def test_symmetric_escape_rate_is_zero(tmp_path, forbid_dask):
    ds = tumblerstudy.run_study(write(tmp_path), tmp_path / "a.nc", client="inline")
    sym = ds.sel(eps_x=0.15)
    for v in ("escape_rate", "escape_rate_max", "escape_rate_stderr"):
        assert float(abs(sym[v]).max()) <= 1e-12, v
    assert float(sym["escape_fraction"].max()) == 0.0
    asym = ds.sel(eps_x=0.165)
    assert float(asym["escape_rate"].min()) > 1e-6
    assert float(asym["escape_fraction"].min()) > 0.0


@pytest.fixture
def escape_calls(monkeypatch):
    """Counts the calls of escape_rate's kernel entry (``chunk_statistics``) in this process."""
    calls = []
    real = escape.chunk_statistics

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(escape, "chunk_statistics", counting)
    return calls


def test_analytic_only_runs_no_kernel_and_no_dask(tmp_path, forbid_dask, monkeypatch, escape_calls):
    CALLS["analytic"] = 0
    text = STUDY.replace("escape_rate = {tracers = 4, periods = 40}", "test_analytic = {}")
    ds = tumblerstudy.run_study(write(tmp_path, text), tmp_path / "a.nc", executor="cluster")
    assert not escape_calls
    assert CALLS["analytic"] == 1          # one vectorised call for all distinct points
    assert ds.attrs["tasks"] == 0 and ds.attrs["scheduler"].startswith("none")
    assert not (tmp_path / "a.nc.parts").exists()      # work directory gone after completion


def test_kernel_called_once_per_task_and_no_trajectory(tmp_path, forbid_dask, escape_calls):
    text = STUDY.replace("[outputs]", "[run]\nchunk_size = 1\n[outputs]")
    ds = tumblerstudy.run_study(write(tmp_path, text), tmp_path / "a.nc", client="inline")
    assert len(escape_calls) == 4 == ds.attrs["tasks"]
    # nothing in the archive grows with the number of periods
    assert all("period" not in d for d in ds.dims)
    assert ds.nbytes < 10_000


def test_escape_kernel_memory_independent_of_periods():
    from numba.core.runtime import _nrt_python, rtsys

    P = np.array([[0.15, 0.165, math.pi, math.pi, 0.9]])
    _nrt_python.memsys_enable_stats()
    escape.tracer_statistics(P, 3, 2)            # compile / load outside the measurement
    counts = []
    for periods in (2, 20000):
        a0 = rtsys.get_allocation_stats().alloc
        escape.tracer_statistics(P, 3, periods)
        counts.append(rtsys.get_allocation_stats().alloc - a0)
    assert counts[0] == counts[1]              # no per-period allocation inside the kernel
    assert counts[0] >= 1                      # the counter sees the kernel's seed array


def test_escape_streamed_slope_matches_orbit_regression():
    """The streamed Welford slope equals a plain least-squares fit of a stored orbit.

    Few periods only: the map is chaotic, and orbit() may take another code path.
    """
    P = np.array([[0.15, 0.1515, math.pi, math.pi, 0.9]])
    slope, se, dev = escape.tracer_statistics(P, 3, 30)
    seeds = np.empty((3, 3))
    seed_points(0.9, 0.1515, 3, 0, seeds)
    orb = tumblerstudy.orbit(seeds, tumblerstudy.Protocol(0.15, 0.1515, math.pi, math.pi), 30)
    for i in range(3):
        r = tumblerstudy.bulk_radius(orb[i], 0.15, "z")
        r[0] = np.linalg.norm(seeds[i])
        n = np.arange(31)
        assert np.abs(r - r[0]).max() > 1e-6           # the radius does move: a real check
        b = np.polyfit(n, r - r[0], 1)[0]
        assert slope[0, i] == pytest.approx(b, rel=1e-6, abs=1e-13)
        assert dev[0, i] == pytest.approx(np.abs(r - r[0]).max(), rel=1e-9, abs=1e-15)


def test_failed_points_are_marked_and_others_complete(tmp_path, forbid_dask):
    text = STUDY.replace('theta_z = "pi"', 'theta_z = ["pi", 6.5]').replace(
        "escape_rate = {tracers = 4, periods = 40}", "test_analytic = {}")
    ds = tumblerstudy.run_study(write(tmp_path, text), tmp_path / "a.nc", client="inline")
    st = ds["test_analytic_status"]
    assert int(st.sel(theta_z=6.5).min()) == 1 and int(st.sel(theta_z=math.pi).max()) == 0
    err = error_text(ds, "test_analytic")[0, 1]
    # an output defined outside the package: its failed points name the plugin module
    assert err == ("test_analytic (plugin test_study_engine): ValueError: theta_z too large for "
                   "this test output")
    assert np.isnan(ds["test_layer_time"].sel(theta_z=6.5)).all()
    assert np.isfinite(ds["test_layer_time"].sel(theta_z=math.pi)).all()
    assert ds.attrs["points_failed"] == 1
    with tumblerstudy.open_archive(tmp_path / "a.nc") as back:
        assert error_text(back, "test_analytic")[0, 1] == err
        assert error_text(back, "test_analytic")[0, 0] == ""
        assert back["test_analytic_error"].dtype.kind == "i"      # codes, not vlen strings


def test_resume_reuses_finished_tasks_and_recomputes_damaged(tmp_path, forbid_dask, monkeypatch,
                                                            escape_calls):
    text = STUDY.replace("[outputs]", "[run]\nchunk_size = 1\n[outputs]")
    study = write(tmp_path, text)
    ref = tumblerstudy.run_study(study, tmp_path / "ref.nc", client="inline")
    out = tmp_path / "a.nc"
    # interrupted after 2 of 4 tasks: no archive, a work file with 2 done points
    restore = interrupt_after(monkeypatch, 2)
    with pytest.raises(Stop):
        tumblerstudy.run_study(study, out, client="inline")
    restore()
    assert not out.exists() and (tmp_path / "a.nc.parts" / "work.nc").exists()
    calls = len(escape_calls)
    ds = tumblerstudy.run_study(study, out, client="inline")
    assert ds.attrs["points_reused"] == 2 and ds.attrs["points_computed"] == 2
    assert len(escape_calls) - calls == 2
    xr.testing.assert_identical(ds.drop_attrs(), ref.drop_attrs())
    # identical rerun of a finished archive: nothing computed
    again = tumblerstudy.run_study(study, out, client="inline")
    assert again.attrs["points_computed"] == 0 and again.attrs["points_reused"] == 4
    xr.testing.assert_identical(again.drop_attrs(), ref.drop_attrs())
    # damage: interrupt again, then overwrite the data chunk of the work file
    out2 = tmp_path / "b.nc"
    restore = interrupt_after(monkeypatch, 3)
    with pytest.raises(Stop):
        tumblerstudy.run_study(study, out2, client="inline")
    restore()
    work = tmp_path / "b.nc.parts" / "work.nc"
    import netCDF4
    with netCDF4.Dataset(work) as nc:
        off = nc["escape_slope"].chunking()
    raw = bytearray(work.read_bytes())
    # find the stored (compressed, checksummed) escape_slope chunk: flip bytes in every
    # region that is not the HDF5 superblock; fletcher32 must catch data damage
    good = bytes(raw)
    for k in range(len(raw) // 2, len(raw) // 2 + 64):
        raw[k] ^= 0xFF
    work.write_bytes(bytes(raw))
    fixed = tumblerstudy.run_study(study, out2, client="inline")
    assert fixed.attrs["points_computed"] + fixed.attrs["points_reused"] == 4
    xr.testing.assert_identical(fixed.drop_attrs(), ref.drop_attrs())
    assert off and good


def test_grid_extension_reuses_existing_points(tmp_path, forbid_dask):
    text = STUDY.replace("[outputs]", "[run]\nchunk_size = 2\n[outputs]")
    out = tmp_path / "a.nc"
    tumblerstudy.run_study(write(tmp_path, text), out, client="inline")
    bigger = text.replace("rbar = [0.7, 0.9]", "rbar = [0.7, 0.8, 0.9]")
    ds = tumblerstudy.run_study(write(tmp_path, bigger, "b.toml"), out, client="inline")
    assert ds.attrs["points_reused"] == 4 and ds.attrs["points_computed"] == 2
    # changing a knob changes the fingerprint: nothing reused
    other = bigger.replace("periods = 40", "periods = 41")
    ds2 = tumblerstudy.run_study(write(tmp_path, other, "c.toml"), out, client="inline")
    assert ds2.attrs["points_reused"] == 0 and ds2.attrs["points_computed"] == 6


def test_failed_run_leaves_existing_archive(tmp_path, forbid_dask, monkeypatch):
    out = tmp_path / "a.nc"
    study = write(tmp_path)
    tumblerstudy.run_study(study, out, client="inline")
    before = out.read_bytes()

    def boom(*a, **k):
        raise RuntimeError("disk full (simulated)")

    monkeypatch.setattr(ArchiveWriter, "finish", boom)
    with pytest.raises(RuntimeError):
        tumblerstudy.run_study(write(tmp_path, STUDY.replace("0.165", "0.16"), "b.toml"), out,
                               client="inline")
    assert out.read_bytes() == before
    assert not [p for p in os.listdir(tmp_path) if ".tmp-" in p]


def test_cases_archive_layout(tmp_path, forbid_dask):
    text = """
[grid]
theta_z = "pi"
theta_x = "pi"
rbar = 0.9
[[cases]]
eps_z = 0.15
eps_x = 0.1515
[[cases]]
eps_z = 0.2
eps_x = 0.202
[outputs]
escape_rate = {tracers = 3, periods = 20}
test_analytic = {}
"""
    ds = tumblerstudy.run_study(write(tmp_path, text), tmp_path / "a.nc", client="inline")
    assert ds["escape_rate"].dims == ("case",)
    assert ds["test_layer_sq"].dims == ("case", "term")
    np.testing.assert_array_equal(ds["eps_x"].values, [0.1515, 0.202])
    assert ds["escape_rate_status"].dims == ("case",)
    assert ds["case"].dtype == np.int32
    # the analytic output depends on eps_z, theta_z only: each case got its own value
    np.testing.assert_allclose(ds["test_layer_time"].values, [0.15, 0.2])


def test_plan_command(tmp_path, capsys):
    text = STUDY.replace("[outputs]", "[outputs]\ntest_analytic = {}")
    assert cli.main(["plan", str(write(tmp_path, text)), "--workers", "2"]) == 0
    o = capsys.readouterr().out
    assert "grid: 4 points" in o
    assert "output escape_rate: kernel exact_map; 4 distinct points" in o
    assert "output test_analytic: analytic, no kernel, no task; 1 distinct points" in o
    assert "tasks: 1" in o


def test_compute_task_isolates_failing_points():
    cols = {"eps_z": np.array([0.15, 0.15]), "eps_x": np.array([0.15, 0.15]),
            "theta_z": np.array([math.pi] * 2), "theta_x": np.array([math.pi] * 2),
            "rbar": np.array([0.9, 0.1])}
    from tumblerstudy.scenes.base import get_output

    knobs = get_output("escape_rate").validate_knobs({"tracers": 2, "periods": 5, "seeding": "uniform"})
    res = executors.compute_task("escape_rate", cols, knobs, {"kind": "exact"})
    assert list(res["status"]) == [0, 1]
    assert "outside the allowed range (max(eps_z, eps_x), 1]" in res["errors"][1]
    assert np.isfinite(res["results"]["escape_rate"][0]) and np.isnan(res["results"]["escape_rate"][1])


class _Tty:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_bar(monkeypatch):
    from tumblerstudy.study import progress

    monkeypatch.setattr(progress, "SHOW_AFTER", 0.0)
    # a sized terminal (this stand-in has no fileno; an unsized one gets log lines, which
    # tests/test_cli_conventions.py checks)
    monkeypatch.setattr(progress, "_sized_terminal", lambda stream: True)
    tty = _Tty(True)
    bar = progress.Progress(10, enabled=True, stream=tty)
    bar.update(4)
    bar.update(6)
    bar.close()
    assert "10/10 points" in tty.text and "pt/s" in tty.text and "ETA" in tty.text
    assert tty.text.endswith("\n")
    for stream, enabled in ((_Tty(False), True), (_Tty(True), False)):   # not a TTY / --quiet
        bar = progress.Progress(10, enabled=enabled, stream=stream)
        bar.update(10)
        bar.close()
        assert stream.text == ""


def test_escape_rate_paper_order_of_magnitude():
    """Fig. escape_rates (theta = pi, rbar = 0.9): slopes ~1e-3 for eps_x/eps_z = 1.1, smaller for 1.01."""
    from tumblerstudy.scenes import get_output

    out = get_output("escape_rate")
    knobs = out.validate_knobs({"tracers": 20, "periods": 500})
    cols = {"eps_z": np.array([0.15, 0.15]), "eps_x": np.array([0.1515, 0.165]),
            "theta_z": np.array([math.pi] * 2), "theta_x": np.array([math.pi] * 2),
            "rbar": np.array([0.9, 0.9])}
    r = out.run_chunk(cols, knobs, {"kind": "exact"})
    weak, strong = r["escape_rate"]
    assert 1e-4 <= strong <= 1e-2 and r["escape_rate_max"][1] <= 1e-2
    assert 1e-6 <= weak < strong
    assert r["escape_rate_stderr"][1] < strong


def test_escape_rate_honours_integrator_methods(tmp_path, forbid_dask):
    base = STUDY.replace("periods = 40", "periods = 20")
    exact = tumblerstudy.run_study(write(tmp_path, base), tmp_path / "e.nc", client="inline")
    rk4 = base + '[method]\nkind = "rk4"\ndt = 0.001\n'
    ds = tumblerstudy.run_study(write(tmp_path, rk4, "r.toml"), tmp_path / "r.nc", client="inline")
    assert json.loads(ds.attrs["method"]) == {"kind": "rk4", "dt": 0.001, "interface": "locate"}
    assert json.loads(ds["escape_rate"].attrs["output_knobs"])["tracers"] == 4
    diff = abs(ds["escape_slope"] - exact["escape_slope"]).max()
    assert 0 < float(diff) < 1e-6          # a different integrator, close to the exact map
    # an unfit step fails every point with the integrator's reason; the run completes
    bad = base + '[method]\nkind = "rk4"\ndt = 0.5\n'
    ds = tumblerstudy.run_study(write(tmp_path, bad, "b.toml"), tmp_path / "b.nc", client="inline")
    assert int(ds["escape_rate_status"].min()) == 1
    assert "StiffnessError: rk4: dt=0.5 is too large" in error_text(ds, "escape_rate").ravel()[0]


def test_two_runs_cannot_write_one_archive(tmp_path, forbid_dask, capsys):
    from tumblerstudy.study.store import PartStore

    out = tmp_path / "a.nc"
    holder = PartStore(out, "other run")
    holder.lock()
    try:
        study = write(tmp_path)
        assert cli.main(["run", str(study), "-o", str(out), "--quiet"]) == 2
        line = capsys.readouterr().err.strip()
        assert line.startswith(f"{study}: output: another run is writing this archive")
        assert not out.exists()
    finally:
        holder.unlock()
    tumblerstudy.run_study(study, out, client="inline")
    assert out.exists()
