"""The CUDA backend: the stepper and the driver of :mod:`..driver` on a GPU, one thread per tracer.

    run(acc, kernel, R, rows, seeds, n_periods, out)

is :func:`..driver.drive` on the device: thread ``t`` takes tracer ``t`` (start point
``seeds[t]``, protocol ``R[rows[t]]``), keeps its position in registers through the
``|n_periods|`` periods of the closed form (the period loop runs on the device) and calls
the accumulator ``acc`` -- a :class:`DeviceAccumulator` of three device functions::

    st = init(out, t, row, x, y, z, eps_z)              # the seed, before period 1
    for n in 1 .. N:
        x, y, z, rb = period(x, y, z, ...)              # forward: rb = r(X_{n-1})
        st = update(out, st, t, row, n, x, y, z, rb)
    finish(out, st, t, row, N, x, y, z, eps_z)

``out`` is the accumulator's tuple of device arrays and ``st`` its per-thread state (a tuple
of scalars in registers).  A reduction over tracers (histograms, sums) is an atomic add into
``out``.  The kernel is compiled once per accumulator and per dtype: ``exact`` (float64
lanes) and ``exact32`` (float32 lanes; the seeds and the record are rounded to float32 on
the host, as :func:`..stepper.load` rounds them into a float32 block).

The closed form, the shape and the polynomials are the CPU source (:mod:`.cuda_source`);
here are only the composition of the two rotations (the body of
:func:`..stepper._closed_forward` for one lane), the loop, and the accumulators of
``ts.iterate`` / ``ts.orbit``.  The outputs' accumulators are in
:mod:`tumblerstudy.scenes._cuda_outputs` (the outputs' layer).

Without a GPU (and without ``NUMBA_ENABLE_CUDASIM=1``) :func:`require` raises
:class:`~tumblerstudy.model.backends.DeviceUnavailable` with one sentence.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

try:                                   # numba.cuda needs no toolkit to import; a GPU to run
    from numba import cuda
except ImportError as exc:             # pragma: no cover - numba without its CUDA target
    cuda = None
    _IMPORT_ERROR = str(exc)
else:
    _IMPORT_ERROR = ""

from ...protocol import EPS_X, EPS_Z, THETA_X, THETA_Z
from ..closed_form import advance_rb
from ..stepper import ClosedForm, ClosedForm32
from .device import DeviceUnavailable
from .cuda_source import SIMULATOR, device

#: Threads per block (the simulator runs every thread as a Python thread: keep it small there).
THREADS = 32 if SIMULATOR else 128

#: An output's accumulator on the device: three device functions (module docstring).
DeviceAccumulator = namedtuple("DeviceAccumulator", ("name", "init", "update", "finish"))


def require():
    """Raise :class:`DeviceUnavailable` unless a CUDA device (or the simulator) can run kernels."""
    if cuda is None:
        raise DeviceUnavailable(f"device 'cuda' needs numba's CUDA target, which is not "
                                f"importable here ({_IMPORT_ERROR}); use device 'cpu'")
    if SIMULATOR:
        return
    try:
        ok = cuda.is_available()
    except Exception:                  # a broken driver install raises instead of answering
        ok = False
    if not ok:
        raise DeviceUnavailable("device 'cuda' needs an NVIDIA GPU with its CUDA driver, and "
                                "none is usable here; use device 'cpu' (or set "
                                "NUMBA_ENABLE_CUDASIM=1 to run numba's CUDA simulator)")


def device_name() -> str:
    """The GPU's name (``"simulator"`` under the simulator)."""
    require()
    if SIMULATOR:
        return "numba CUDA simulator"
    dev = cuda.get_current_device()
    name = dev.name.decode() if isinstance(dev.name, bytes) else str(dev.name)
    return f"{name} (compute capability {dev.compute_capability[0]}.{dev.compute_capability[1]})"


# --- the stepper: one period of one lane (stepper._closed_forward's loop body) ------------
def _period(x, y, z, ez, ex, tz, tx):
    x, y, r = advance_rb(x, y, z, ez, tz)       # about z: a = x, b = z
    z, y, r2 = advance_rb(z, y, x, ex, tx)      # about x: a = z, b = x
    return x, y, z, r


def _inverse(x, y, z, ez, ex, tz, tx):
    z, y, r = advance_rb(z, y, x, ex, -tx)      # undo the x rotation, then the z one
    x, y, r2 = advance_rb(x, y, z, ez, -tz)
    return x, y, z, r


def lane_dtype(kernel):
    """float64 for ``exact`` (:class:`ClosedForm`), float32 for ``exact32``; other methods
    are refused with one line (the Runge--Kutta integrators run on the CPU only)."""
    if isinstance(kernel, ClosedForm32):
        return np.float32
    if isinstance(kernel, ClosedForm):
        return np.float64
    raise ValueError("device 'cuda' runs the closed forms only (method 'exact' or 'exact32'); "
                     "the Runge-Kutta methods run on device 'cpu'")


# --- the driver --------------------------------------------------------------------------
_KERNELS = {}


def _make_kernel(acc):
    period = device(_period)
    inverse = device(_inverse)
    init, update, finish = acc.init, acc.update, acc.finish

    def drive_kernel(seeds, rows, R, n_periods, out):
        t = cuda.grid(1)
        if t < seeds.shape[0]:
            row = rows[t]
            x = seeds[t, 0]
            y = seeds[t, 1]
            z = seeds[t, 2]
            ez = R[row, EPS_Z]
            ex = R[row, EPS_X]
            tz = R[row, THETA_Z]
            tx = R[row, THETA_X]
            st = init(out, t, row, x, y, z, ez)
            forward = n_periods >= 0
            N = n_periods if forward else -n_periods
            for n in range(1, N + 1):
                if forward:
                    x, y, z, rb = period(x, y, z, ez, ex, tz, tx)
                else:
                    x, y, z, rb = inverse(x, y, z, ez, ex, tz, tx)
                st = update(out, st, t, row, n, x, y, z, rb)
            finish(out, st, t, row, N, x, y, z, ez)

    drive_kernel.__name__ = f"drive_{acc.name}"
    return cuda.jit(drive_kernel)


def kernel_for(acc):
    """The compiled driver of ``acc`` (one per accumulator; numba specialises it per dtype)."""
    if acc.name not in _KERNELS:
        _KERNELS[acc.name] = _make_kernel(acc)
    return _KERNELS[acc.name]


def launch(acc, kernel, R, rows, seeds, n_periods, out, copy_back=True):
    """Run the driver of ``acc`` under the method record ``kernel`` on host arrays: ``R`` the
    parameter record (float64), ``rows`` (int64), ``seeds`` (``(n, 3)`` float64); ``out`` a
    tuple of host arrays, copied to the device and back (filled in place).  Returns the
    device copies of ``out`` (``copy_back=False``: left there, for a second kernel)."""
    require()
    dt = lane_dtype(kernel)
    n = int(np.shape(seeds)[0])
    d_out = tuple(cuda.to_device(a) for a in out)
    if n > 0:
        d_seeds = cuda.to_device(np.ascontiguousarray(seeds, dtype=dt))
        d_rows = cuda.to_device(np.ascontiguousarray(rows, dtype=np.int64))
        d_R = cuda.to_device(np.ascontiguousarray(R, dtype=dt))
        kernel_for(acc)[blocks(n), THREADS](d_seeds, d_rows, d_R, np.int64(n_periods), d_out)
    if copy_back:
        for a, d in zip(out, d_out):
            d.copy_to_host(a)
    cuda.synchronize()
    return d_out


def blocks(n):
    """Blocks of :data:`THREADS` threads for ``n`` threads."""
    return max(1, (int(n) + THREADS - 1) // THREADS)


# --- ts.iterate / ts.orbit --------------------------------------------------------------
def _none(out, t, row, x, y, z, ez):
    return 0


def _keep(out, st, t, row, n, x, y, z, rb):
    return st


def _final_finish(out, st, t, row, N, x, y, z, ez):
    o = out[0]
    o[t, 0] = x
    o[t, 1] = y
    o[t, 2] = z


def _path_init(out, t, row, x, y, z, ez):
    o = out[0]
    o[t, 0, 0] = x
    o[t, 0, 1] = y
    o[t, 0, 2] = z
    return 0


def _path_update(out, st, t, row, n, x, y, z, rb):
    o = out[0]
    o[t, n, 0] = x
    o[t, n, 1] = y
    o[t, n, 2] = z
    return st


def _nothing(out, st, t, row, N, x, y, z, ez):
    pass


def _acc(name, init, update, finish):
    return DeviceAccumulator(name, device(init), device(update), device(finish))


_ACCS = {}


def accumulator(name):
    """The device accumulators of this module by name (``"final"``, ``"path"``), built once."""
    if not _ACCS:
        _ACCS["final"] = _acc("final", _none, _keep, _final_finish)
        _ACCS["path"] = _acc("path", _path_init, _path_update, _nothing)
    return _ACCS[name]


def _positions(method, pts, R, n, shape, acc):
    k = method.kernel
    dt = lane_dtype(k)
    method.check_record(R)
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    out = np.empty(shape, dtype=dt)
    launch(accumulator(acc), k, R, np.zeros(pts.shape[0], np.int64), pts, int(n), (out,))
    if dt == np.float32:
        from ..geometry import _into_domain32

        _into_domain32(out.reshape(-1, 3))
    return out, np.zeros(pts.shape[0], dtype=np.int8)


def iterate_record(method, pts, R, n):
    """:meth:`..integrators.Method.iterate_record` on the GPU: ``(Phi^n(pts), status)``."""
    return _positions(method, pts, R, n, (np.shape(pts)[0], 3), "final")


def orbit_record(method, pts, R, n):
    """:meth:`..integrators.Method.orbit_record` on the GPU: positions after ``0..|n|`` periods."""
    return _positions(method, pts, R, n, (np.shape(pts)[0], abs(int(n)) + 1, 3), "path")


def tracer_periods(n_tracers, n_periods) -> float:
    """Work of a launch in tracer-periods (the unit of ``benchmarks/bench_gpu.py``)."""
    return float(n_tracers) * float(abs(n_periods))


__all__ = ["DeviceAccumulator", "require", "device_name", "launch", "kernel_for",
           "iterate_record", "orbit_record", "lane_dtype"]
