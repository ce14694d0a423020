"""Tracer-periods per second on the GPU (issue 21) beside the CPU lanes, in one run.

    python benchmarks/bench_gpu.py [--scale 1.0] [--repeats 3]
    python benchmarks/bench_gpu.py --smoke        # the script itself, on numba's simulator

Workloads (``exact`` and ``exact32`` each; the same per-tracer work on both sides, the GPU's
``--scale`` times larger so that it is not launch-bound):

* ``iterate``: ``ts.iterate`` of random points of the half-ball, theta = pi, eps = 0.15/0.2;
  on the GPU also the kernel alone (device-resident arrays, CUDA events);
* ``escape_rate``: every estimator (``chunk_statistics``: the lanes plus ``finish_rows``),
  rbar = 0.9, window 10, 50 lags; on the GPU with the histograms and MSD reduced on the device;
* ``poincare``: every 10th period stored with its bulk radius;
* ``mixing``: ``segregation_curve`` (surface domain, 200 bins); the CPU runs exact only.

Timing: the CPU columns are CPU time (``time.process_time``, one thread: ``NUMBA_NUM_THREADS=1``;
the machine's load average is printed beside them); the GPU columns are wall time
(``time.perf_counter`` around the call, which copies to the device and back and ends with
``cuda.synchronize()``), the best of ``--repeats`` after one warm-up call (compilation) on both sides.  The
mixing GPU column includes the host-side seeding (numpy, as on the CPU); ``cost vs iterate``
is the workload's time per tracer-period over ``iterate``'s on the same side (GPU).
Without a GPU the script prints one line saying so and exits 0.

Whole study end to end (plan, tasks, archive): an ``escape_rate`` study of ``--study-points``
grid points (default 10^4; 20 tracers x 500 periods) run twice by ``run_study`` -- on the CPU
(thread pool of 2, CPU time of the process, i.e. both threads, and wall time) and with
``device = "cuda"`` (wall time) -- and the largest difference between the two archives.

Calibration: the last line is ``GPU_RATES = {...}`` from the ``iterate`` rows (GPU wall time,
transfers included), to paste into ``tumblerstudy/model/backends/device.py`` with
``GPU_RATES_MEASURED = "DEVICE, DATE"`` (not under ``--smoke``: the simulator's numbers mean
nothing).
"""

from __future__ import annotations

import argparse
import os
import sys
os.environ.setdefault("TUMBLERSTUDY_NUMPY_LANES", "0")  # time the compiled kernels, not scenes/escape_numpy
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def _args():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0, help="multiply every size by this")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--study-points", type=int, default=10_000,
                    help="grid points of the end-to-end escape_rate study")
    ap.add_argument("--smoke", action="store_true",
                    help="run tiny sizes on numba's CUDA simulator (numbers mean nothing)")
    return ap.parse_args()


ARGS = _args() if __name__ == "__main__" else None
if ARGS is not None and ARGS.smoke:
    os.environ["NUMBA_ENABLE_CUDASIM"] = "1"

import numpy as np  # noqa: E402

from tumblerstudy.model.backends import DeviceUnavailable, check_device  # noqa: E402


def _cpu(f, repeats):
    f()                                    # compile (or load numba's cache)
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        f()
        best = min(best, time.process_time() - t0)
    return best


def _gpu(f, repeats):
    from numba import cuda

    f()                                    # compile
    best = np.inf
    for _ in range(repeats):
        cuda.synchronize()
        t0 = time.perf_counter()
        f()
        cuda.synchronize()
        best = min(best, time.perf_counter() - t0)
    return best


def _points(n, seed=0):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v *= (rng.uniform(0.0, 1.0, size=(n, 1)) ** (1 / 3)) / np.linalg.norm(v, axis=1)[:, None]
    v[:, 1] = -np.abs(v[:, 1])
    return v


def _kernel_only(method, pts, n, repeats):
    """The iterate kernel alone on device-resident arrays, timed with CUDA events."""
    from numba import cuda

    from tumblerstudy.model.backends import cuda as cb
    from tumblerstudy.model.integrators import get_method
    from tumblerstudy.protocol import param_record

    k = get_method(method).kernel
    dt = cb.lane_dtype(k)
    args = (cuda.to_device(pts.astype(dt)), cuda.to_device(np.zeros(len(pts), np.int64)),
            cuda.to_device(param_record(0.15, 0.2, np.pi, np.pi).astype(dt)), np.int64(n),
            (cuda.device_array((len(pts), 3), dtype=dt),))
    kern = cb.kernel_for(cb.accumulator("final"))[cb.blocks(len(pts)), cb.THREADS]
    kern(*args)
    best = np.inf
    for _ in range(repeats):
        e0, e1 = cuda.event(), cuda.event()
        e0.record()
        kern(*args)
        e1.record()
        e1.synchronize()
        best = min(best, e0.elapsed_time(e1) / 1e3)      # ms
    return best


def workloads(method, gpu_scale, smoke):
    """``{name: (cpu_fn, gpu_fn, tracer_periods_cpu, tracer_periods_gpu)}``."""
    import tumblerstudy as ts
    from tumblerstudy.dynamics import mixing as mx
    from tumblerstudy.scenes import _cuda_outputs as co
    from tumblerstudy.scenes import escape as es
    from tumblerstudy.scenes import poincare as po

    s = 0.002 if smoke else 1.0
    proto = (0.15, 0.2, np.pi, np.pi)
    per = max(2, int(200 * s ** 0.5))
    nit = max(8, int(2 ** 16 * s))
    p_c, p_g = _points(nit), _points(int(nit * gpu_scale))
    out = {"iterate": (lambda: ts.iterate(p_c, proto, per, method=method),
                       lambda: ts.iterate(p_g, proto, per, method=method, device="cuda"),
                       nit * per, len(p_g) * per)}
    rows = max(1, int(64 * s))
    grow = max(1, int(rows * gpu_scale))
    P = lambda m: np.column_stack([np.full(m, 0.15), 0.15 * np.linspace(1.01, 1.2, m),  # noqa: E731
                                   np.full(m, np.pi), np.full(m, np.pi), np.full(m, 0.9)])
    Pc, Pg = P(rows), P(grow)
    nt = 256 if not smoke else 4
    meth = {"kind": method}
    esc = (nt, per, "transect", 10, 0.01, 50, 1e-6, meth)
    out["escape_rate"] = (lambda: es.chunk_statistics(Pc, *esc),
                          lambda: co.escape_chunk_statistics(Pg, *esc),
                          rows * nt * per, grow * nt * per)
    kn = {"tracers": nt, "periods": per, "every": 10, "first": 0, "seeding": "transect",
          "points": []}
    out["poincare"] = (lambda: po.poincare_points(Pc, kn, meth),
                       lambda: co.poincare_points(Pg, kn, meth),
                       rows * nt * per, grow * nt * per)
    mt, mp, mrows = (20000, 100, max(1, int(4 * gpu_scale))) if not smoke else (64, 5, 1)
    row = [0.15, 0.15, np.pi, np.pi, 0.9]
    cpu_mix = ((lambda: mx.segregation_curve(*row, tracers=mt, periods=mp))
               if method == "exact" else None)           # the CPU's mixing runs exact only
    out["mixing"] = (cpu_mix,
                     lambda: co.segregation_curves(np.array([row] * mrows), tracers=mt,
                                                   periods=mp, method=method),
                     mt * (mp + 1), mrows * mt * (mp + 1))
    return out, (p_g, per)


def main(args):
    try:
        check_device("cuda")
    except DeviceUnavailable as exc:
        print(f"no CUDA device: {exc}")
        return 0
    from tumblerstudy.model.backends import cuda as cb

    scale = args.scale * (1 if args.smoke else 64)
    print(f"device: {cb.device_name()}" + ("  (SIMULATOR: the numbers mean nothing)"
                                           if args.smoke else ""))
    print(f"CPU: 1 thread, CPU time; load average {os.getloadavg()[0]:.2f}; GPU: wall time incl. "
          f"transfers, best of {args.repeats}")
    print(f"{'workload':<16}{'method':<9}{'CPU tp/s':>12}{'GPU tp/s':>12}{'GPU/CPU':>9}"
          f"{'cost vs iterate':>17}")
    rates = {}
    for method in ("exact", "exact32"):
        w, (p_g, per) = workloads(method, scale, args.smoke)
        base = None
        for name, (fc, fg, nc, ng) in w.items():
            rc = nc / _cpu(fc, args.repeats) if fc is not None else np.nan
            rg = ng / _gpu(fg, args.repeats)
            base = rg if base is None else base
            print(f"{name:<16}{method:<9}{rc:>12.3g}{rg:>12.3g}{rg / rc:>9.1f}"
                  f"{base / rg:>16.2f}x")
        tk = _kernel_only(method, p_g, per, args.repeats)
        rk = len(p_g) * per / tk if tk > 0 else np.nan        # the simulator answers 0
        print(f"{'iterate kernel':<16}{method:<9}{'':>12}{rk:>12.3g}   (CUDA events, no transfers)")
        rates[method] = base
    study_end_to_end(args)
    if not args.smoke:
        print("GPU_RATES = {" + ", ".join(f'"{k}": {v:.3g}' for k, v in rates.items()) + "}"
              f"  # paste into model/backends/device.py; GPU_RATES_MEASURED = "
              f'"{cb.device_name()}, {time.strftime("%Y-%m-%d")}"')
    return 0


STUDY = """
[study]
name = "bench_gpu_{dev}"
[grid]
eps_z = 0.15
eps_x = {{start = 0.15, stop = 0.18, num = {n}}}
theta_z = "pi"
theta_x = "pi"
rbar = 0.9
[method]
kind = "exact"
device = "{dev}"
[outputs.escape_rate]
tracers = {tracers}
periods = {periods}
[run]
executor = "threads"
"""


def study_end_to_end(args):
    """The whole escape_rate study on the CPU (2 threads) and on the GPU, archives compared."""
    import tempfile

    import netCDF4

    import tumblerstudy as ts

    n, tracers, periods = ((4, 4, 10) if args.smoke else (max(1, args.study_points), 20, 500))
    res = {}
    with tempfile.TemporaryDirectory() as d:
        for dev in ("cpu", "cuda"):
            f = os.path.join(d, f"{dev}.toml")
            with open(f, "w") as fh:
                fh.write(STUDY.format(dev=dev, n=n, tracers=tracers, periods=periods))
            c0, w0 = time.process_time(), time.perf_counter()
            a = ts.run_study(f, output=os.path.join(d, f"{dev}.nc"), workers=2, quiet=True,
                             result="attrs")
            res[dev] = (time.process_time() - c0, time.perf_counter() - w0, a)
        diff = 0.0
        with netCDF4.Dataset(os.path.join(d, "cpu.nc")) as c, netCDF4.Dataset(os.path.join(d, "cuda.nc")) as g:
            for k in c.variables:
                if k.startswith("escape") and c[k].dtype.kind == "f":
                    x, y = np.ma.filled(c[k][...], np.nan), np.ma.filled(g[k][...], np.nan)
                    dd = np.abs(x - y)
                    diff = max(diff, float(np.nanmax(dd)) if np.isfinite(dd).any() else 0.0)
    (cc, cw, ca), (gc, gw, ga) = res["cpu"], res["cuda"]
    tp = n * tracers * (periods + 1)
    print(f"study end to end: escape_rate, {n} points x {tracers} tracers x {periods} periods "
          f"({ga['tasks']} GPU tasks, {ca['tasks']} CPU tasks)")
    print(f"  CPU (2 threads): {cc:.3g} s CPU time, {cw:.3g} s wall, {tp / cw:.3g} tp/s wall")
    print(f"  GPU:             {gw:.3g} s wall, {tp / gw:.3g} tp/s; CPU wall / GPU wall = "
          f"{cw / gw:.1f}x; max |CPU - GPU| over the archives' float variables {diff:.3g}")


if __name__ == "__main__":
    sys.exit(main(ARGS))
