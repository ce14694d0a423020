"""The study engine at both ends of the scale, each figure against a baseline measured beside it.

Run:  python benchmarks/bench_study_scale.py CASE [...]      CASE in
      quickstart | small | poincare | workers | planning | compression | all

Every engine run happens in a fresh Python process (``python -m tumblerstudy run``
or a short script); its time is CPU time (``RUSAGE_CHILDREN``: the process and the dask
workers it started and joined), so it includes interpreter start and imports and does
not depend on the load of the machine; its memory figure is the *client process's own*
peak RSS (``VmHWM`` of that process: ``ru_maxrss`` would include the forked benchmark
process's image; dask worker processes are not included).  The targets below, written
for wall time on an idle machine, are compared with CPU time (never smaller than the
wall time of a run on one core).  The exception is **workers**, a speed-up: wall time
of the run inside the child (``run``), meaningful only on idle cores.

* **quickstart** -- ``studies/quickstart.toml`` end to end (warm numba cache): the
  command line ``tumblerstudy run`` (the target) and ``run_study`` from Python (which
  also imports xarray and loads the archive), against (a) a process doing nothing but
  ``import tumblerstudy`` and (b) the kernel time of its points called directly.
  Targets: wall <= 1.5 s; wall <= kernel x 1.2 + 1 s.  Run it with the interpreter of
  the README's main-job install (no test extras): with scipy installed numba imports
  ``scipy.linalg`` on its first dispatch.
* **small** -- 10^6 small grid points (escape_rate, 2 tracers x 4 periods; other sizes
  with ``--small-tracers``/``--small-periods``) on 2
  workers, against the kernel time of the same chunks called directly in one
  process (halved: the ideal on 2 workers).  Targets: client peak < 400 MB;
  wall <= 1.3 x kernel/2.
* **poincare** -- 4 points x 10^4 tracers x 1001 stored periods (1.28 GB of
  float64 results), on 2 workers.  Targets: client peak < 0.5 GB; each byte
  written once: the client's ``wchar`` (bytes handed to ``write``, from
  ``/proc/self/io``) against the archive size and the uncompressed data size.
  Each point (320 MB) is split into parts along ``tracer`` (``plan.tasks.SPLIT_TASK_BYTES``);
  the baseline beside it is the same study with splitting switched off (one task per
  point), run first (``--no-baseline`` skips it).
* **workers** -- one escape_rate study of >= 60 s of kernel time (``--seconds``),
  on a 1-worker and a 2-worker cluster; the speed-up.  Only meaningful on a
  machine with 2 idle cores (the load average is printed).
* **compression** -- one Poincare study (4 points x ``--compression-tracers`` x 1001) under
  ``[run] compression = "zlib"`` and ``"fast"``: wall, the client's CPU and the archive's
  size, side by side.
* **planning** -- a 10^7-point product grid: ``load_spec`` + ``make_plan`` +
  ``describe_plan`` wall and peak memory, against ``import tumblerstudy`` alone.

The machine may be shared: every case prints the load average before it runs.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # time the compiled kernels, not scenes/escape_numpy
import tempfile
import textwrap
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

PROBE = textwrap.dedent("""
    import json, resource, sys, time
    t0 = time.perf_counter()
    import tumblerstudy
    from tumblerstudy.study import run_study
    t1 = time.perf_counter()
    kw = json.loads(sys.argv[3])
    split = kw.pop("split_task_bytes", None)
    if split is not None:                  # the poincare case's unsplit baseline
        from tumblerstudy.study.plan import tasks as plan_tasks
        plan_tasks.SPLIT_TASK_BYTES = int(split)
    ds = run_study(sys.argv[1], sys.argv[2], **kw)
    t2 = time.perf_counter()
    io = {}
    try:
        for line in open("/proc/self/io"):
            k, v = line.split(":")
            io[k] = int(v)
    except OSError:
        pass
    # VmHWM, not ru_maxrss: on Linux ru_maxrss keeps the high-water mark of the process
    # image before exec, i.e. of the forked benchmark process (which ran the kernel baseline)
    hwm = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                hwm = int(line.split()[1]) * 1024
    except OSError:
        pass
    ru = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"import": t1 - t0, "run": t2 - t1, "maxrss": hwm, "wchar": io.get("wchar", -1),
        "cpu": ru.ru_utime + ru.ru_stime,
        "task_seconds": float(ds.attrs["task_seconds"]), "scheduler": ds.attrs["scheduler"],
        "tasks": int(ds.attrs["tasks"]), "failed": int(ds.attrs["points_failed"])}))
""")


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    return env


def engine(study, out, **kw):
    """Run a study in a fresh process; returns (CPU seconds of that process and the workers
    it joined, record)."""
    shutil.rmtree(out + ".parts", ignore_errors=True)
    if os.path.exists(out):
        os.unlink(out)
    t0 = cpu()
    r = subprocess.run([sys.executable, "-c", PROBE, study, out, json.dumps(kw)], env=_env(),
                       capture_output=True, text=True)
    wall = cpu() - t0
    if r.returncode != 0:
        raise SystemExit(r.stderr[-2000:])
    return wall, json.loads(r.stdout.strip().splitlines()[-1])


def bare_import():
    t0 = cpu()
    subprocess.run([sys.executable, "-c", "import tumblerstudy, tumblerstudy.study.runner, "
                    "tumblerstudy.scenes.escape"], env=_env(), check=True)
    return cpu() - t0


def kernel_seconds(study, workers=1):
    """Seconds to compute every task of ``study`` by calling the output directly (one thread)."""
    sys.path.insert(0, ROOT)
    from tumblerstudy.study import load_spec, make_plan

    spec = load_spec(study)
    plan = make_plan(spec, workers)
    tasks = plan.tasks()
    op = plan.outputs[0]
    t = tasks[0]
    op.output.run_chunk(op.columns(t.index[:1]), op.knobs, op.method)      # cache load
    t0 = cpu()
    for t in tasks:
        knobs, method = op.combo(int(t.index[0] // op.n_param))
        op.output.run_chunk(op.columns(t.index), knobs, method)
    return cpu() - t0


def write(tmp, name, text):
    p = os.path.join(tmp, name)
    with open(p, "w") as fh:
        fh.write(text)
    return p


def cpu():
    """CPU seconds of this process and its finished children (each engine run is one: the
    fresh process and the workers it started and joined)."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def load():
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f} on {os.cpu_count()} CPUs"


def case_quickstart(tmp, args):
    study = os.path.join(ROOT, "studies", "quickstart.toml")
    out = os.path.join(tmp, "q.nc")
    engine(study, out)                                    # warm the numba cache
    best = None
    for _ in range(args.repeat):
        imp = bare_import()
        wall, rec = engine(study, out)
        if best is None or wall < best[0]:
            best = (wall, rec, imp)
    wall, rec, imp = best
    cli = float("inf")                  # the target is the command line itself
    for _ in range(args.repeat):
        if os.path.exists(out):
            os.unlink(out)              # an existing archive of this study would be reused
        t0 = cpu()
        subprocess.run([sys.executable, "-m", "tumblerstudy", "run", study, "-o", out, "--quiet"],
                       env=_env(), check=True)
        cli = min(cli, cpu() - t0)
    if os.environ.get("PYTHONDONTWRITEBYTECODE"):
        print("note: PYTHONDONTWRITEBYTECODE is set: every module is compiled from source on "
              "import (not a warm machine); unset it for the target figures")
    has_scipy = subprocess.run([sys.executable, "-c", "import scipy"], env=_env(),
                               capture_output=True).returncode == 0
    if has_scipy:
        print("note: scipy is installed (test extras): numba imports scipy.linalg on its first "
              "dispatch (~0.14 s); the README's main-job install has no scipy")
    k = kernel_seconds(study)
    bound = k * 1.2 + 1
    print(f"quickstart command line ({load()}; tumblerstudy run, no xarray import): CPU "
          f"{cli:.2f} s (target <= 1.5 s) [{'met' if cli <= 1.5 else 'NOT met'}]; kernel {k:.3f} s "
          f"-> bound kernel x 1.2 + 1 = {bound:.2f} s [{'met' if cli <= bound else 'NOT met'}]")
    print(f"quickstart from Python (run_study, returns an xarray Dataset): CPU {wall:.2f} s "
          f"[bound {'met' if wall <= bound else 'NOT met'}]; bare import {imp:.2f} s; executor: "
          f"{rec['scheduler']}; in-process import {rec['import']:.2f} s, run_study "
          f"{rec['run']:.2f} s (xarray's import and the archive's load included)")


SMALL = """
[study]
name = "bench-small"
[grid]
eps_z = {{start = 0.10, stop = 0.15, num = 100}}
eps_x = {{start = 0.10, stop = 0.15, num = 100}}
theta_z = "pi"
theta_x = "pi"
rbar = {{start = 0.8, stop = 0.95, num = {nr}}}
[run]
max_points = 10000000
executor = "{executor}"
[outputs]
escape_rate = {{tracers = {st}, periods = {sp}}}
"""


def case_small(tmp, args):
    nr = max(1, args.points // 10_000)
    for executor in ("threads", "cluster"):
        study = write(tmp, "small.toml", SMALL.format(nr=nr, executor=executor,
                                                      st=args.small_tracers, sp=args.small_periods))
        out = os.path.join(tmp, "small.nc")
        k = kernel_seconds(study)
        wall, rec = engine(study, out, workers=2)
        run = rec["run"]
        print(f"small {nr * 10_000} points of {args.small_tracers} tracers x {args.small_periods} "
              f"periods, {executor} ({load()}): CPU {wall:.2f} s "
              f"(run_study {run:.2f} s); kernel {k:.2f} s on one core -> run_study / (kernel/2) = "
              f"{run / (k / 2):.2f} (target <= 1.3); client peak {rec['maxrss'] / 2**20:.0f} MB "
              f"(target < 400); {rec['tasks']} tasks")


POINCARE = """
[study]
name = "bench-poincare"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.155, 0.16, 0.165]
theta_z = "pi"
theta_x = "pi"
rbar = 0.9
[run]
executor = "cluster"
compression = "{compression}"
[outputs]
poincare = {{tracers = {tracers}, periods = 1000}}
"""


def case_poincare(tmp, args):
    study = write(tmp, "poincare.toml", POINCARE.format(tracers=args.tracers, compression="fast"))
    out = os.path.join(tmp, "p.nc")
    data = 4 * args.tracers * 1001 * 4 * 8
    runs = [("unsplit baseline", {"split_task_bytes": 2**62})] if args.baseline else []
    runs.append(("split", {}))
    seen = {}
    for label, extra in runs:
        wall, rec = engine(study, out, workers=2, **extra)
        size = os.path.getsize(out)
        seen[label] = (wall, rec)
        print(f"poincare 4 x {args.tracers} x 1001, {label} ({load()}): CPU {wall:.1f} s; "
              f"{rec['tasks']} tasks, kernel {rec['task_seconds']:.1f} s; client peak "
              f"{rec['maxrss'] / 2**30:.2f} GiB (target < 0.5); results {data / 2**30:.2f} GiB "
              f"uncompressed, archive {size / 2**30:.2f} GiB; client wrote "
              f"{rec['wchar'] / 2**30:.2f} GiB = {rec['wchar'] / size:.2f} x the archive "
              "(1.0 = each byte once)")
    if len(seen) == 2:
        (w0, r0), (w1, r1) = seen["unsplit baseline"], seen["split"]
        print(f"poincare split / unsplit: client peak {r1['maxrss'] / r0['maxrss']:.2f}, "
              f"CPU {w1 / w0:.2f}")


def case_compression(tmp, args):
    """The same Poincare study under ``[run] compression = "fast"`` and ``"zlib"``: the
    client is the only writer, so its write speed bounds a study of big records."""
    tracers = args.compression_tracers
    data = 4 * tracers * 1001 * 4 * 8
    seen = {}
    for comp in ("zlib", "fast"):
        study = write(tmp, f"c_{comp}.toml", POINCARE.format(tracers=tracers, compression=comp))
        out = os.path.join(tmp, f"c_{comp}.nc")
        wall, rec = engine(study, out, workers=2)
        seen[comp] = (wall, rec, os.path.getsize(out))
        print(f"compression {comp!r}, poincare 4 x {tracers} x 1001 ({load()}): CPU {wall:.1f} s; "
              f"kernel {rec['task_seconds']:.1f} s on the workers; client CPU {rec['cpu']:.1f} s; "
              f"archive {seen[comp][2] / data:.3f} x the uncompressed results")
    (wz, rz, sz), (wf, rf, sf) = seen["zlib"], seen["fast"]
    print(f"compression fast / zlib: CPU {wf / wz:.2f}, client CPU {rf['cpu'] / rz['cpu']:.2f}, "
          f"archive size {sf / sz:.2f}")


ESCAPE = """
[study]
name = "bench-workers"
[grid]
eps_z = 0.15
eps_x = {{start = 0.15, stop = 0.1665, num = 12}}
theta_z = "pi"
theta_x = "pi"
rbar = {{start = 0.5, stop = 0.95, num = 10}}
[run]
executor = "cluster"
[outputs]
escape_rate = {{tracers = 20, periods = {periods}}}
"""


def _seconds_per_tracer_period():
    """escape_rate's cost here and now: one point of 20 tracers x 20000 periods, in this process."""
    import numpy as np

    sys.path.insert(0, ROOT)
    from tumblerstudy.scenes.escape import ESCAPE_RATE

    P = {"eps_z": np.array([0.15]), "eps_x": np.array([0.16]), "theta_z": np.array([np.pi]),
         "theta_x": np.array([np.pi]), "rbar": np.array([0.8])}
    ESCAPE_RATE.compute_chunk(P, {"tracers": 20, "periods": 10}, None)        # cache load
    t0 = cpu()
    ESCAPE_RATE.compute_chunk(P, {"tracers": 20, "periods": 20000}, None)
    return (cpu() - t0) / (20 * 20000)


def case_workers(tmp, args):
    # the periods that give --seconds of kernel time at the cost measured just now on one
    # point (x 1.4: the study's points are cheaper on average than the calibration point;
    # the kernel time actually spent is printed)
    periods = max(100, int(1.4 * args.seconds / (120 * 20 * _seconds_per_tracer_period())))
    study = write(tmp, "workers.toml", ESCAPE.format(periods=periods))
    out = os.path.join(tmp, "w.nc")
    w1, r1 = engine(study, out, workers=1)
    w2, r2 = engine(study, out, workers=2)
    print(f"workers ({load()}): 120 points x 20 tracers x {periods} periods; kernel "
          f"{r1['task_seconds']:.1f} s on 1 worker, {r2['task_seconds']:.1f} s summed over 2 "
          f"(a kernel slower when both cores compute shows here); 1 worker {r1['run']:.1f} s, "
          f"2 workers {r2['run']:.1f} s -> speed-up {r1['run'] / r2['run']:.2f} (target >= 1.8); "
          f"ideal with the 2-worker kernel time: {r1['run'] / (r2['task_seconds'] / 2 + r1['run'] - r1['task_seconds']):.2f}")


def case_planning(tmp, args):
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
    study = write(tmp, "plan.toml", text)
    code = textwrap.dedent("""
        import resource, sys, time
        import tumblerstudy
        from tumblerstudy.study import describe_plan, load_spec, make_plan
        r0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        t0 = cpu()
        plan = make_plan(load_spec(sys.argv[1]), 2)
        text = describe_plan(plan)
        n = sum(t.size for t in plan.tasks())
        t1 = cpu()
        print(t1 - t0, r0 * 1024, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, n)
    """)
    r = subprocess.run([sys.executable, "-c", code, study], env=_env(), capture_output=True,
                       text=True, check=True)
    dt, r0, r1, n = r.stdout.split()
    imp = bare_import()
    print(f"planning 10^7 points ({load()}): spec + plan + tasks + describe {float(dt):.2f} s "
          f"(target < 2 s); {int(n)} points in tasks; peak RSS {int(r1) / 2**20:.0f} MB, of which "
          f"{int(r0) / 2**20:.0f} MB before planning; bare import {imp:.2f} s (not included)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="+", choices=("quickstart", "small", "poincare", "workers",
                                                 "planning", "compression", "all"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--tracers", type=int, default=10_000)
    ap.add_argument("--compression-tracers", type=int, default=2_000,
                    help="tracers per point of the compression case")
    ap.add_argument("--small-tracers", type=int, default=2, help="escape_rate tracers per point "
                    "of the small case")
    ap.add_argument("--small-periods", type=int, default=4, help="escape_rate periods of the "
                    "small case")
    ap.add_argument("--seconds", type=float, default=60.0, help="kernel time of the workers case")
    ap.add_argument("--no-baseline", dest="baseline", action="store_false",
                    help="poincare: skip the unsplit baseline run")
    args = ap.parse_args(argv)
    cases = ["quickstart", "small", "poincare", "workers", "planning", "compression"] if "all" in args.cases \
        else args.cases
    tmp = tempfile.mkdtemp(prefix="bench-scale-")
    try:
        for c in cases:
            globals()[f"case_{c}"](tmp, args)
            sys.stdout.flush()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
