"""Shared pieces of the engine tests: an interrupted run, and a real dask cluster of
processes started by the test itself (only 127.0.0.1; every wait has a deadline)."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time


def wait_for(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class Stop(BaseException):
    """Raised by :func:`interrupt_after` (a BaseException, like Ctrl-C)."""


def interrupt_after(monkeypatch, n):
    """Make the runner's compute_task raise :class:`Stop` after ``n`` tasks; returns a
    function that restores the real one."""
    from tumblerstudy.study import runner

    real = runner.compute_task
    count = {"n": 0}

    def fake(*a, **k):
        if count["n"] >= n:
            raise Stop()
        count["n"] += 1
        return real(*a, **k)

    monkeypatch.setattr(runner, "compute_task", fake)
    return lambda: monkeypatch.setattr(runner, "compute_task", real)


@contextlib.contextmanager
def dask_processes(d, workers=2, env=None, worker_args=(), cwd=None):
    """``dask scheduler`` and ``workers`` ``dask worker`` processes (logs in ``d``);
    yields ``(address, worker Popen objects)`` and stops them all afterwards."""
    sfile = d / "scheduler.json"
    env = dict(os.environ if env is None else env, NUMBA_NUM_THREADS="1",
               DASK_DISTRIBUTED__WORKER__DAEMON="False")
    procs = []

    def start(args, log):
        fh = open(d / log, "w")
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=fh, stderr=fh,
                                      env=env, cwd=cwd, start_new_session=True))
        return procs[-1]

    try:
        start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
               "--scheduler-file", str(sfile)], "scheduler.log")
        wait_for(lambda: sfile.exists() and "address" in sfile.read_text(), 60,
                 "the scheduler address")
        addr = json.loads(sfile.read_text())["address"]
        ws = [start(["worker", addr, "--host", "127.0.0.1", "--nthreads", "1", "--nworkers", "1",
                     "--no-dashboard", *worker_args], f"worker{i}.log") for i in range(workers)]
        from distributed import Client

        with Client(addr, timeout=30) as c:
            c.wait_for_workers(workers, timeout=60)
        yield addr, ws
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
