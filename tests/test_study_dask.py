"""The engine on real dask clusters: embedded LocalCluster, external scheduler, killed workers, SIGKILL + resume.

Only 127.0.0.1.  Every subprocess has a timeout and every wait loop a deadline.
"""

import json
import os
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest
import xarray as xr

import tumblerstudy
from engine_helpers import dask_processes, wait_for
from tumblerstudy.study import runner

pytestmark = pytest.mark.timeout(180)

# 16 points, one per task, ~0.15-0.3 s of kernel each: long enough to interrupt mid-run.
STUDY = """
[study]
name = "dask-test"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.155, 0.16, 0.165]
theta_z = "pi"
theta_x = ["pi", "5*pi/6"]
rbar = [0.75, 0.9]
[outputs]
escape_rate = {tracers = 10, periods = 80000}
[run]
chunk_size = 1
"""
N = 16


def n_parts(out):
    """Points the run has written durably (its work directory's progress record)."""
    f = out.parent / (out.name + ".parts") / "progress.json"
    try:
        return json.loads(f.read_text())["done"]
    except (OSError, ValueError, KeyError):
        return 0


def data_of(ds):
    """The results without run bookkeeping (times, host, counts)."""
    return ds.drop_attrs()


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    p = tmp_path_factory.mktemp("study") / "s.toml"
    p.write_text(STUDY)
    return p


@pytest.fixture(scope="module")
def local_client():
    from tumblerstudy.study.executors import local_cluster

    client, cluster = local_cluster(2)
    yield client
    client.close()
    cluster.close()


@pytest.fixture(scope="module")
def reference(study, local_client, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.nc"
    ds = tumblerstudy.run_study(study, out, client=local_client)
    return ds


def test_local_cluster_two_workers(reference, local_client, study, tmp_path):
    assert len(local_client.scheduler_info()["workers"]) == 2
    pids = set(local_client.run(os.getpid).values())
    assert os.getpid() not in pids and len(pids) == 2          # worker *processes*
    threads = {w["nthreads"] for w in local_client.scheduler_info()["workers"].values()}
    assert threads == {1}
    env = local_client.run(lambda: os.environ.get("NUMBA_NUM_THREADS"))
    assert set(env.values()) == {"1"}
    assert reference.attrs["points_computed"] == N and reference.attrs["tasks"] == N
    assert int(reference["escape_rate_status"].max()) == 0
    # a point computed in this process without dask is bit-identical to the worker's
    one = reference.isel(eps_x=[2], theta_x=[1], rbar=[0])
    from tumblerstudy.study.executors import compute_task
    cols = {p: one[p].values.ravel() for p in ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")}
    res = compute_task("escape_rate", cols, {"tracers": 10, "periods": 80000, "seeding": "transect",
                                             "tolerance": 1e-6}, {"kind": "exact"})
    assert res["results"]["escape_rate"][0] == float(one["escape_rate"].values.ravel()[0])
    np.testing.assert_array_equal(res["results"]["escape_slope"][0], one["escape_slope"].values.ravel())


def test_embedded_cluster_default(study, tmp_path, reference):
    """run_study with no client starts (and stops) its own LocalCluster."""
    text = STUDY.replace("periods = 80000", "periods = 200")
    p = tmp_path / "small.toml"
    p.write_text(text)
    ds = tumblerstudy.run_study(p, tmp_path / "e.nc", workers=2, executor="cluster")
    assert ds.attrs["scheduler"].startswith("embedded LocalCluster (2 worker processes")
    inline = tumblerstudy.run_study(p, tmp_path / "i.nc", client="inline")
    xr.testing.assert_identical(data_of(ds), data_of(inline))


@pytest.fixture(scope="module")
def external(tmp_path_factory):
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1."""
    with dask_processes(tmp_path_factory.mktemp("cluster")) as (addr, workers):
        yield addr, workers


def test_external_scheduler_via_cli(external, study, reference, tmp_path):
    addr, _ = external
    out = tmp_path / "ext.nc"
    r = subprocess.run([sys.executable, "-m", "tumblerstudy.cli", "run", str(study), "-o", str(out),
                        "--scheduler", addr, "--quiet"], capture_output=True, text=True, timeout=150)
    assert r.returncode == 0, r.stderr
    with tumblerstudy.open_archive(out) as ds:
        assert ds.attrs["scheduler"] == f"dask scheduler {addr}"
        assert ds.attrs["points_computed"] == N
        xr.testing.assert_identical(data_of(ds.load()), data_of(reference))


def test_kill_one_worker_mid_run(external, study, reference, tmp_path):
    addr, workers = external
    out = tmp_path / "kill.nc"
    result = {}

    def go():
        try:
            result["ds"] = tumblerstudy.run_study(study, out, scheduler=addr)
        except BaseException as exc:  # reported by the assertion below
            result["exc"] = exc

    t = threading.Thread(target=go, daemon=True)
    t.start()
    wait_for(lambda: n_parts(out) >= 2 or not t.is_alive(), 120, "the first parts")
    assert t.is_alive(), "run finished before a worker could be killed"
    victim = workers[0]
    os.killpg(victim.pid, signal.SIGKILL)
    victim.wait(timeout=20)
    t.join(timeout=150)
    assert not t.is_alive() and "exc" not in result, result.get("exc")
    ds = result["ds"]
    assert ds.attrs["points_failed"] == 0 and ds.attrs["points_computed"] == N
    xr.testing.assert_identical(data_of(ds), data_of(reference))


def test_sigkill_whole_run_then_resume(study, reference, local_client, tmp_path):
    out = tmp_path / "crash.nc"
    p = subprocess.Popen([sys.executable, "-m", "tumblerstudy.cli", "run", str(study), "-o", str(out),
                          "--workers", "2", "--quiet"], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_for(lambda: n_parts(out) >= 3 or p.poll() is not None, 120, "3 parts of the run")
        assert p.poll() is None, "run finished before it could be killed"
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    assert p.returncode == -signal.SIGKILL
    assert not out.exists()                                   # no archive from a killed run
    done = n_parts(out)
    assert 3 <= done < N
    ds = tumblerstudy.run_study(study, out, client=local_client)
    # every point recorded before the kill is reused (one more may have landed between
    # its status write and the progress record)
    reused = ds.attrs["points_reused"]
    assert done <= reused <= done + 2
    assert ds.attrs["points_computed"] == N - reused          # only what was missing
    assert ds.attrs["tasks"] == N - reused
    xr.testing.assert_identical(data_of(ds), data_of(reference))
    with tumblerstudy.open_archive(out) as back:
        xr.testing.assert_identical(data_of(back.load()), data_of(reference))


def test_sigkill_never_truncates_existing_archive(study, reference, tmp_path):
    """An archive from an earlier run survives a run of a changed study killed mid-way."""
    out = tmp_path / "keep.nc"
    reference.to_netcdf(out)
    before = out.read_bytes()
    changed = tmp_path / "changed.toml"
    changed.write_text(STUDY.replace("periods = 80000", "periods = 80001"))
    p = subprocess.Popen([sys.executable, "-m", "tumblerstudy.cli", "run", str(changed), "-o", str(out),
                          "--workers", "2", "--quiet"], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_for(lambda: n_parts(out) >= 1 or p.poll() is not None, 120, "a part of the run")
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    assert out.read_bytes() == before
    assert not [f for f in os.listdir(tmp_path) if ".tmp-" in f]


def test_runner_does_not_start_dask_when_everything_is_cached(study, reference, tmp_path, monkeypatch,
                                                              local_client):
    out = tmp_path / "c.nc"
    tumblerstudy.run_study(study, out, client=local_client)

    def no(*a, **k):
        raise AssertionError("dask started although nothing was left to compute")

    from tumblerstudy.study.executors import cluster

    monkeypatch.setattr(cluster, "local_cluster", no)
    ds = tumblerstudy.run_study(study, out)
    assert ds.attrs["points_computed"] == 0 and ds.attrs["points_reused"] == N
    np.testing.assert_array_equal(ds["escape_rate"].values, reference["escape_rate"].values)


def test_workers_are_warmed_and_an_output_missing_on_them_fails_loudly(local_client, tmp_path):
    """An output registered only in the client (e.g. defined in a notebook) is not on the
    process workers: the run stops with one line naming it, before any task runs."""
    from tumblerstudy.scenes import Output, Variable, register_output, unregister_output
    from tumblerstudy.study.executors import warm_outputs
    from tumblerstudy.study.spec import StudyError

    def chunk(params, knobs, method):
        return {"client_only_value": params["eps_z"] * 2}

    register_output(Output(name="client_only", description="test", depends_on=("eps_z",),
                           variables=(Variable("client_only_value", "x", "1", "x"),),
                           kernel="test", compute_chunk=chunk), replace=True)
    try:
        p = tmp_path / "c.toml"
        p.write_text('[grid]\neps_z = [0.1, 0.2]\n[outputs]\nclient_only = {}\n')
        with pytest.raises(StudyError, match="output 'client_only' is not registered on worker"):
            tumblerstudy.run_study(p, tmp_path / "c.nc", client=local_client)
        assert not (tmp_path / "c.nc").exists()
        # the same study on threads (same process) works
        ds = tumblerstudy.run_study(p, tmp_path / "t.nc", executor="threads")
        np.testing.assert_array_equal(ds["client_only_value"].values, [0.2, 0.4])
    finally:
        unregister_output("client_only")
    # warming a known output reports the worker and nothing missing
    res = local_client.run(warm_outputs, [("escape_rate", {p: np.array([v]) for p, v in zip(
        ("eps_z", "eps_x", "theta_z", "theta_x", "rbar"), (0.15, 0.16, np.pi, np.pi, 0.8))},
        {"tracers": 10, "periods": 80000, "seeding": "transect", "tolerance": 1e-6},
        {"kind": "exact"}, None)])
    assert len(res) == 2 and all(r["missing"] == [] for r in res.values())


def test_split_points_on_the_cluster_match_the_unsplit_run(local_client, tmp_path, monkeypatch):
    """Parts of split points (plan.SPLIT_TASK_BYTES patched in the client, which plans)
    computed on worker processes give the unsplit archive bit for bit."""
    from tumblerstudy.study import plan

    p = tmp_path / "p.toml"
    p.write_text('[grid]\neps_z = 0.15\neps_x = [0.15, 0.16]\ntheta_z = "pi"\ntheta_x = "pi"\n'
                 'rbar = 0.9\n[outputs]\npoincare = {tracers = 17, periods = 5}\n')
    ref = tumblerstudy.run_study(p, tmp_path / "ref.nc", executor="inline")
    monkeypatch.setattr(plan.tasks, "SPLIT_TASK_BYTES", 1000)
    ds = tumblerstudy.run_study(p, tmp_path / "d.nc", client=local_client)
    assert ds.sizes["poincare_part"] > 1 and ds.attrs["tasks"] == 2 * ds.sizes["poincare_part"]
    assert (ds["poincare_part_status"].values == 0).all()
    xr.testing.assert_identical(ds.drop_attrs().drop_vars(["poincare_part_status", "poincare_part"]),
                                ref.drop_attrs())
