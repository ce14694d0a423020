"""The engine's GPU wiring (``[method] device``, ``--device``; docs/gpu.md): plan-time checks,
the fingerprint, GPU task sizes, the executors' dispatch, and a tiny escape_rate study end to
end under numba's CUDA simulator against the CPU run of the same study.

The simulator runs the device code as the CPU source on numpy scalars (IEEE, no FMA), so the
archives must be equal bit for bit (docs/gpu.md, "Test bounds"; the MSD sums' atomic adds
may reorder, 1e-9 absolute is allowed on the variables fitted from them).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent
MSD_VARS = ("escape_msd", "escape_diffusion", "escape_diffusion_r2", "escape_msd_exponent")

STUDY = """
[study]
name = "gpu_plan"
[grid]
eps_z = [0.1, 0.15]
eps_x = 0.15
theta_z = 1.0
theta_x = 1.2
rbar = 0.9
[method]
kind = "exact"
{device}
[outputs.{output}]
tracers = {tracers}
periods = 12
"""


def _no_gpu():
    r = subprocess.run([sys.executable, "-c", "from numba import cuda; print(cuda.is_available())"],
                       capture_output=True, text=True, env={**os.environ, "NUMBA_ENABLE_CUDASIM": "0"})
    return r.stdout.strip() != "True"


def _cli(args, cwd):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_ENABLE_CUDASIM"}
    return subprocess.run([sys.executable, "-m", "tumblerstudy", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=300)


def _write(tmp_path, name="s.toml", device='device = "cuda"', output="escape_rate", tracers=6):
    p = tmp_path / name
    p.write_text(STUDY.format(device=device, output=output, tracers=tracers))
    return p


@pytest.mark.parametrize("how", ["file-plan", "file-run", "flag-plan", "flag-run"])
def test_no_gpu_is_one_line_exit_2(tmp_path, how):
    if not _no_gpu():
        pytest.skip("a CUDA device is present")
    src, cmd = how.split("-")
    p = _write(tmp_path, device='device = "cuda"' if src == "file" else "")
    args = [cmd, p.name] + (["--device", "cuda"] if src == "flag" else [])
    if cmd == "plan":
        args.append("--no-pilot")
    r = _cli(args, tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("s.toml: method.device: ") and "device 'cuda'" in lines[0]
    assert "Traceback" not in r.stderr and not list(tmp_path.glob("*.nc"))


def test_output_without_gpu_path_is_refused(tmp_path):
    """Refused on any machine, before the GPU is looked for: one line naming the output."""
    p = _write(tmp_path, output="lyapunov", tracers=4)
    r = _cli(["plan", p.name, "--no-pilot"], tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("s.toml: method.device: output 'lyapunov' has "
                                                   "no GPU path"), r.stderr


def test_fill_other_than_half_is_refused_on_the_gpu(tmp_path):
    """The GPU kernels are the half-full map: a fill study is refused at plan time, on any
    machine, in one line (it used to fail at compute time, point by point)."""
    p = tmp_path / "s.toml"
    p.write_text(STUDY.format(device='device = "cuda"', output="escape_rate", tracers=6)
                 .replace("rbar = 0.9", "rbar = 0.6\nfill = [0.4, 0.5]"))
    r = _cli(["plan", p.name, "--no-pilot"], tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("s.toml: method.device: the GPU kernels are "
                                                   "written for a half-full tumbler"), r.stderr
    assert "fill = 0.4" in lines[0] and not list(tmp_path.glob("*.nc"))


def test_bad_device_value(tmp_path):
    p = _write(tmp_path, device='device = "gpu"')
    r = _cli(["plan", p.name, "--no-pilot"], tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip() == "s.toml: method.device: got 'gpu'; allowed: cpu, cuda"
    r = _cli(["plan", p.name, "--device", "tpu"], tmp_path)
    assert r.returncode == 2 and "--device" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_fingerprint_covers_the_device(tmp_path):
    """A GPU result is never reused as a CPU one or back; an explicit "cpu" changes nothing."""
    from tumblerstudy.study.fingerprint import study_fingerprint
    from tumblerstudy.study.spec import load_spec

    cpu = load_spec(str(_write(tmp_path, "a.toml", device="")))
    cpu2 = load_spec(str(_write(tmp_path, "b.toml", device='device = "cpu"')))
    gpu = load_spec(str(_write(tmp_path, "c.toml")))
    assert "device" not in cpu.method and cpu2.method == cpu.method
    assert gpu.method == {**cpu.method, "device": "cuda"}
    assert study_fingerprint(cpu) == study_fingerprint(cpu2) != study_fingerprint(gpu)


def test_gpu_tasks_fill_the_device(tmp_path):
    """Many points per GPU task (~1e6 tracers), within the device-memory result cap; the
    GPU rate comes from the one table in model.backends."""
    from tumblerstudy.model.backends import GPU_HOST_SECONDS_PER_POINT, GPU_RATES
    from tumblerstudy.study import make_plan
    from tumblerstudy.study.plan import device as dv
    from tumblerstudy.study.spec import load_spec

    text = STUDY.format(device='device = "cuda"', output="escape_rate", tracers=20000)
    text = text.replace("eps_z = [0.1, 0.15]", 'eps_z = {start = 0.05, stop = 0.2, num = 400}')
    (tmp_path / "big.toml").write_text(text.replace("periods = 12", "periods = 100"))
    spec = load_spec(str(tmp_path / "big.toml"))
    plan = make_plan(spec, 2, check_device=False)     # the GPU check left to the workers
    op = plan.outputs[0]
    cs = plan.chunk_size(op, op.n)
    assert cs * 20000 >= dv.GPU_TASK_THREADS and cs <= plan.memory_cap_points(op)
    assert op.seconds_per_point == pytest.approx(20000 * 100 / GPU_RATES["exact"]
                                                 + GPU_HOST_SECONDS_PER_POINT, rel=0.05)
    assert plan.choose_executor()[0] == "threads"
    assert op.method["device"] == "cuda"              # the tasks carry the device


def test_threads_run_gpu_tasks_one_at_a_time(tmp_path):
    from tumblerstudy.study import make_plan
    from tumblerstudy.study.executors import RunContext, ThreadsExecutor
    from tumblerstudy.study.spec import load_spec

    for dev, n in (('device = "cuda"', 1), ("", 2)):
        plan = make_plan(load_spec(str(_write(tmp_path, device=dev))), 2, check_device=False)
        assert ThreadsExecutor(RunContext(plan, 2, None))._workers() == n


def test_cluster_needs_a_gpu_worker(tmp_path):
    """With a scheduler the workers are asked; none advertising GPU=1 is one line."""
    from tumblerstudy.study import make_plan
    from tumblerstudy.study.errors import StudyError
    from tumblerstudy.study.executors import ClusterExecutor, RunContext
    from tumblerstudy.study.spec import load_spec

    class FakeClient:
        def __init__(self, resources, status):
            self.res, self.status = resources, status

        def scheduler_info(self):
            return {"workers": {"tcp://w:1": {"resources": self.res}}}

        def run(self, f, *args, workers=None):
            return {w: self.status for w in workers}

    plan = make_plan(load_spec(str(_write(tmp_path))), 2, check_device=False)
    for res, status, match in (({}, "", "no dask worker advertises a GPU"),
                               ({"GPU": 1}, "no driver", "no GPU worker can use its GPU")):
        ex = ClusterExecutor(RunContext(plan, 2, None, label="s.toml", client=FakeClient(res, status)))
        with pytest.raises(StudyError, match=f"s.toml: method.device: {match}"):
            ex._check_gpu_workers()
    ok = ClusterExecutor(RunContext(plan, 2, None, label="s.toml", client=FakeClient({"GPU": 1}, "")))
    ok._check_gpu_workers()


def test_compute_task_dispatches_on_the_device(monkeypatch):
    from tumblerstudy.scenes import get_output, gpu
    from tumblerstudy.study.executors import compute_task

    seen = []

    def fake(name, params, knobs, method):
        seen.append((name, method))
        raise RuntimeError("on the GPU")

    monkeypatch.setattr(gpu, "compute_chunk", fake)
    res = compute_task("escape_rate", {"eps_z": [0.1], "eps_x": [0.15], "theta_z": [1.0],
                                       "theta_x": [1.2], "rbar": [0.9]},
                       get_output("escape_rate").validate_knobs({"tracers": 2, "periods": 4}),
                       {"kind": "exact", "device": "cuda"})
    assert seen and all(n == "escape_rate" and m["device"] == "cuda" for n, m in seen)
    assert res["status"].tolist() == [1] and "on the GPU" in res["errors"][0]


def test_escape_study_end_to_end_under_the_simulator(tmp_path):
    r = subprocess.run([sys.executable, str(HERE / "gpu_study_check.py"), str(tmp_path)],
                       capture_output=True, text=True, timeout=900, cwd=HERE.parent,
                       env={**os.environ, "NUMBA_ENABLE_CUDASIM": "1"})
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    for kind in ("exact", "exact32"):
        k = res[kind]
        assert k["tasks"] == 1 and k["points"] == 4 and k["failed"] == [0, 0]
        assert k["device_attr"] == ["cpu", "cuda"] and "1 thread" in k["scheduler"]
        assert k["reused_after_device_change"] == 0 and k["cpu_points_computed"] == 4
        assert len(k["vars"]) >= 15
        for name, v in k["vars"].items():
            assert v["nan_same"], (kind, name, v)
            if name in MSD_VARS:
                assert v["max"] <= 1e-9, (kind, name, v)
            else:
                assert v["equal"], (kind, name, v)


def test_embedded_cluster_gpu_worker_under_the_simulator(tmp_path):
    """``--executor cluster`` with device cuda: one embedded worker advertising GPU=1 gets the
    tasks (submitted with ``resources={"GPU": 1}``; they would wait for ever elsewhere)."""
    p = _write(tmp_path)
    env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    r = subprocess.run([sys.executable, "-m", "tumblerstudy", "run", p.name, "-o", "c.nc",
                        "--executor", "cluster", "--workers", "2"], capture_output=True,
                       text=True, env=env, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "2 computed, 0 reused, 0 failed" in r.stdout
    import netCDF4

    with netCDF4.Dataset(str(tmp_path / "c.nc")) as nc:
        assert nc.getncattr("method_device") == "cuda"
        assert "1 worker processes" in nc.getncattr("scheduler")
