"""Planning at every scale: executor choice, product grids never enumerated, cost model with the
method, memory refusal, and the executors agreeing bit for bit."""

import numpy as np
import pytest
import xarray as xr

import tumblerstudy
from tumblerstudy import cli
from tumblerstudy.study import load_spec, make_plan, runner
from tumblerstudy.study.plan import (AUTO_CLUSTER_SECONDS, TASK_OVERHEAD_SECONDS, check_budget,
                                     describe_plan, memory_report)
from tumblerstudy.study.spec import ProductPoints, StudyError, spec_from_text

SMALL = """
[study]
name = "small"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.155, 0.16, 0.165]
theta_z = "pi"
theta_x = ["pi", 3.0]
rbar = [0.7, 0.9]
[outputs]
escape_rate = {tracers = 5, periods = 300}
[run]
chunk_size = 3
"""


def test_small_study_runs_on_threads_and_says_why():
    plan = make_plan(spec_from_text(SMALL, "s.toml"), 2)
    kind, why = plan.choose_executor()
    assert kind == "threads" and "<=" in why
    text = describe_plan(plan)
    assert "executor: threads (estimated kernel time" in text
    assert "memory:" in text and "per task" in text and "client peak" in text and "archive <=" in text


def test_long_study_gets_the_cluster_and_forcing_works(tmp_path):
    big = SMALL.replace("periods = 300", "periods = 10000000")
    plan = make_plan(spec_from_text(big, "s.toml"), 2)
    assert plan.estimated_seconds() > AUTO_CLUSTER_SECONDS
    assert plan.choose_executor()[0] == "cluster"
    forced = spec_from_text(big.replace("[run]", '[run]\nexecutor = "threads"'), "s.toml")
    assert make_plan(forced, 2).choose_executor() == ("threads", "forced (threads)")
    assert make_plan(spec_from_text(SMALL, "s.toml"), 2, executor="cluster").choose_executor()[0] \
        == "cluster"
    with pytest.raises(StudyError, match=r"run.executor: got 'gpu'; allowed: auto, threads"):
        spec_from_text(SMALL.replace("[run]", '[run]\nexecutor = "gpu"'), "s.toml")


def test_threads_inline_and_cluster_flag_agree_bit_for_bit(tmp_path, monkeypatch):
    p = tmp_path / "s.toml"
    p.write_text(SMALL)
    a = tumblerstudy.run_study(p, tmp_path / "a.nc", executor="inline")
    b = tumblerstudy.run_study(p, tmp_path / "b.nc", executor="threads", workers=2)
    assert a.attrs["scheduler"].startswith("inline") and b.attrs["scheduler"].startswith("thread pool")
    assert b.attrs["tasks"] == 6
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


def test_product_grid_of_ten_million_points_is_never_enumerated():
    text = """
[grid]
eps_z = {start = 0.1, stop = 0.2, num = 100}
eps_x = {start = 0.1, stop = 0.2, num = 100}
theta_z = {start = 0.5, stop = 3, num = 10}
theta_x = 1.0
rbar = {start = 0.5, stop = 0.9, num = 100}
[run]
max_points = 10000000
[outputs]
escape_rate = {tracers = 2, periods = 10}
"""
    spec = spec_from_text(text, "big.toml")
    assert spec.n_points == 10_000_000 and isinstance(spec.points, ProductPoints)
    plan = make_plan(spec, 2)
    op = plan.outputs[0]
    assert op.points is None and op.n == 10_000_000          # decoded from flat indices
    # the decoding is the C-order product: compare with an explicit meshgrid on a few indices
    idx = np.array([0, 1, 99, 12345, 9_999_999])
    cols = op.columns(idx)
    mesh = np.unravel_index(idx, op.param_shape)
    for p, m in zip(op.output.depends_on, mesh):
        np.testing.assert_array_equal(cols[p], spec.axes[p][m])
    assert len(plan.tasks()) >= 2 and sum(t.size for t in plan.tasks()) == 10_000_000


def test_cost_model_sees_the_method_and_the_per_task_term():
    exact = make_plan(spec_from_text(SMALL.replace("chunk_size = 3", ""), "s.toml"), 2)
    rk4 = make_plan(spec_from_text(SMALL.replace("chunk_size = 3", "")
                                   + '[method]\nkind = "rk4"\ndt = 0.001\n', "s.toml"), 2)
    ratio = rk4.outputs[0].seconds_per_point / exact.outputs[0].seconds_per_point
    assert ratio > 100                       # rk4 at dt = 1e-3 is ~600x the exact map
    op = exact.outputs[0]
    cs = exact.chunk_size(op, 10**9, 1e-5)
    assert cs * 1e-5 >= 50 * TASK_OVERHEAD_SECONDS * 0.999   # the fixed term stays <= 2 %
    # ... unless memory caps the task: then the cap wins
    cap = exact.memory_cap_points(op)
    assert 0.99 * cap <= exact.chunk_size(op, 10**9, 1e-8) <= cap
    assert exact.memory_cap_points(op) * op.bytes_per_point() <= 256 * 2**20


def test_task_that_cannot_fit_a_worker_is_refused_in_one_line(tmp_path, capsys):
    text = """
[grid]
eps_z = 0.15
eps_x = 0.16
theta_z = "pi"
theta_x = "pi"
rbar = 0.8
[outputs]
poincare = {tracers = 100000, periods = 10000000}
[run]
max_task_seconds = 1e9     # past the time limit: the memory limit of one point refuses it
"""
    p = tmp_path / "huge.toml"
    # a point of 87.3 TiB is split along tracer into parts of one tracer (320 MB of
    # results, ~916 MiB with the transfer copy and scratch): refused only where such a
    # part cannot fit a worker
    p.write_text(text)
    plan = make_plan(load_spec(p), 2, worker_memory=4 * 2**30)
    assert plan.outputs[0].parts == 100000 and plan.outputs[0].part_len == 1
    assert "split along tracer into 100000 parts of <= 1" in describe_plan(plan)
    p.write_text(text + "max_memory_gb = 0.5\n")
    with pytest.raises(StudyError, match=r"outputs.poincare: one part of a point \(1 of its 100000 "
                                         r"tracer values\) needs ~916 MiB of memory, over 512 MiB"):
        check_budget(make_plan(load_spec(p), 2))
    assert cli.main(["plan", str(p), "--no-pilot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "916 MiB" in err
    assert cli.main(["run", str(p), "-o", str(tmp_path / "h.nc")]) == 2
    assert not (tmp_path / "h.nc").exists() and not (tmp_path / "h.nc.parts").exists()


def test_memory_report_scales_with_the_task_not_the_study():
    s1 = spec_from_text(SMALL.replace("chunk_size = 3", ""), "s.toml")
    big = SMALL.replace("chunk_size = 3", "max_points = 1000000").replace(
        'eps_x = [0.15, 0.155, 0.16, 0.165]', "eps_x = {start = 0.15, stop = 0.165, num = 1000}")
    m1 = memory_report(make_plan(s1, 2))
    m2 = memory_report(make_plan(spec_from_text(big, "b.toml"), 2))
    assert m2["archive"] == m1["archive"] * 250
    assert m2["client_peak"] < 2 * m1["client_peak"]


def test_runner_keeps_a_bounded_window_of_tasks_in_flight(tmp_path, monkeypatch):
    """The thread executor never holds more than its window of submitted tasks."""
    import threading

    live = {"now": 0, "max": 0}
    lock = threading.Lock()
    real = runner.compute_task

    def counting(*a, **k):
        with lock:
            live["now"] += 1
            live["max"] = max(live["max"], live["now"])
        try:
            return real(*a, **k)
        finally:
            with lock:
                live["now"] -= 1

    monkeypatch.setattr(runner, "compute_task", counting)
    p = tmp_path / "s.toml"
    p.write_text(SMALL.replace("chunk_size = 3", "chunk_size = 1"))
    ds = tumblerstudy.run_study(p, tmp_path / "w.nc", executor="threads", workers=2)
    assert ds.attrs["tasks"] == 16 and live["max"] <= 2
