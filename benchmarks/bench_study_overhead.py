"""Overhead of the study engine over calling the escape-rate kernel directly.

Run:  python benchmarks/bench_study_overhead.py [--points 240] [--periods 5000] [--workers 2]

Method (like with like):

* The same ``points`` grid points of ``escape_rate`` work (20 tracers, ``periods``
  periods each) are computed two ways, in the same chunks (the planner's chunk
  size for this study):

  - **direct**: the output's vectorised chunk function (the numba kernel plus the
    median/stderr reductions) called in ``n`` plain processes (this process when
    ``n = 1``, else a ``ProcessPoolExecutor`` of ``n`` processes), chunks handed out
    in the same way; no dask, no files;
  - **engine**: ``run_study`` on an embedded ``LocalCluster`` of ``n`` worker
    processes (one thread each): spec parsing, planning, dask dispatch, result
    transfer, one durable part file per chunk (fsync), assembly of the labelled
    dataset and the atomic netCDF write of the archive -- everything but starting
    the cluster, which is timed and reported separately (it is paid once per run,
    not per point).

* Both sides are warmed first (worker imports, numba cache load); direct and
  engine runs alternate ``--repeat`` times and each side's minimum is kept (the
  machine may be shared: the load average is printed, and a loaded machine
  inflates both sides unevenly); parts are deleted before each engine run so
  every run computes every point.

* Printed: both CPU times (this process and every live descendant: pool or dask
  worker processes, from ``psutil``; see ``benchmarks/_clock.py``), the ratio, and
  ``overhead = engine / direct - 1``, for ``n = 1`` (the issue's "kernel directly in one
  process" against a one-worker cluster) and for ``n = --workers``.  Target: overhead
  <= 15 %.  Also the engine's CPU beyond the direct run's (dispatch, worker polling,
  archive, assembly), with the load average.  For the small-study path (thread pool, no
  cluster) and the scale targets see ``bench_study_scale.py``.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # time the compiled kernels, not scenes/escape_numpy
import tempfile
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _clock import load, tree_cpu  # noqa: E402


def study_text(points: int, periods: int) -> str:
    n_eps = 12
    n_rbar = max(1, math.ceil(points / n_eps))
    return f"""
[study]
name = "bench-overhead"
[grid]
eps_z = 0.15
eps_x = {{start = 0.15, stop = 0.1665, num = {n_eps}}}
theta_z = "pi"
theta_x = "pi"
rbar = {{start = 0.5, stop = 0.95, num = {n_rbar}}}
[outputs]
escape_rate = {{tracers = 20, periods = {periods}}}
"""


def _chunks(spec, workers):
    from tumblerstudy.study.plan import make_plan

    plan = make_plan(spec, workers)
    op = plan.outputs[0]
    return [(op.columns(t.index), op.knobs, op.method) for t in plan.tasks()]


def _direct_chunk(args):
    from tumblerstudy.scenes import get_output

    cols, knobs, method = args
    return get_output("escape_rate").run_chunk(cols, knobs, method)["escape_rate"]




def direct(chunks, pool):
    """CPU time (this process and its pool) of the chunks through the plain kernel: in this
    process, or a warm pool."""
    t0 = tree_cpu()
    if pool is None:
        res = [_direct_chunk(c) for c in chunks]
    else:
        res = list(pool.map(_direct_chunk, chunks))
    return tree_cpu() - t0, res


def engine(study, out, client):
    import tumblerstudy

    # a finished archive would be reused whole (same fingerprints): remove it and any work file
    shutil.rmtree(out + ".parts", ignore_errors=True)
    if os.path.exists(out):
        os.remove(out)
    t0 = tree_cpu()
    ds = tumblerstudy.run_study(study, out, client=client)      # forced onto the cluster
    return tree_cpu() - t0, ds


def _n_workers(client):
    return len(client.scheduler_info()["workers"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=240)
    ap.add_argument("--periods", type=int, default=5000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    from tumblerstudy.study.executors import local_cluster
    from tumblerstudy.study.spec import load_spec

    tmp = tempfile.mkdtemp(prefix="bench-study-")
    try:
        study = os.path.join(tmp, "bench.toml")
        with open(study, "w") as fh:
            fh.write(study_text(args.points, args.periods))
        spec = load_spec(study)
        print(f"{spec.n_points} grid points x 20 tracers x {args.periods} periods "
              f"({spec.n_points * 20 * args.periods:.3g} tracer-periods)")
        _direct_chunk(_chunks(spec, 1)[0])                  # JIT cache load in this process
        for n in sorted({1, args.workers}):
            chunks = _chunks(spec, n)
            pool = ProcessPoolExecutor(n) if n > 1 else None
            if pool is not None:
                list(pool.map(_direct_chunk, [chunks[0]] * n))   # warm every process
            t0 = tree_cpu()
            client, cluster = local_cluster(n)
            client.run(_direct_chunk, chunks[0])                 # warm the workers
            t_start = tree_cpu() - t0
            out = os.path.join(tmp, f"bench{n}.nc")
            t_direct = t_engine = float("inf")
            try:
                for _ in range(args.repeat):    # alternate, so both see the same machine load
                    td, res = direct(chunks, pool)
                    te, ds = engine(study, out, client)
                    t_direct, t_engine = min(t_direct, td), min(t_engine, te)
            finally:
                client.close()
                cluster.close()
                if pool is not None:
                    pool.shutdown()
            ref = np.concatenate(res)
            got = ds["escape_rate"].values.ravel()
            same = np.array_equal(np.sort(ref), np.sort(got))
            print(f"n={n}: {len(chunks)} tasks; CPU direct {t_direct:.3f} s, run_study "
                  f"{t_engine:.3f} s, ratio {t_engine / t_direct:.3f}, overhead "
                  f"{100 * (t_engine / t_direct - 1):+.1f} % (cluster start-up {t_start:.2f} s CPU, "
                  f"not included); identical results: {same}")
            print(f"      engine CPU beyond the kernels' (dispatch, polling, archive, assembly): "
                  f"{t_engine - t_direct:.3f} s; {load()}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
