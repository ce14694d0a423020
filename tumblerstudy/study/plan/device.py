"""The plan of a GPU study (``[method] device = "cuda"``, docs/gpu.md): the checks at plan
time, the GPU cost of a point and the size of a GPU task.

* :func:`check_plan_device` -- every kernel output must have a GPU path
  (:data:`tumblerstudy.scenes.gpu.GPU_OUTPUTS`), checked on any machine; and, unless the
  tasks run on dask workers (then :mod:`..executors.cluster` asks the workers), this
  machine must have a usable GPU.  Both are one-line :class:`~..errors.StudyError` s naming
  the file and ``method.device``.
* :func:`gpu_seconds_per_point` -- ``tracer-periods / rate + host work``, ``rate`` from
  :data:`tumblerstudy.model.backends.GPU_RATES` (one place; provisional until
  ``benchmarks/bench_gpu.py`` has run on a device).
* :func:`gpu_task_size` -- many points per task, so that one launch holds about
  :data:`GPU_TASK_THREADS` tracers (one thread each), capped by the device memory.
"""

from __future__ import annotations

# the GPU rates and checks of tumblerstudy.model.backends are imported where used: importing
# tumblerstudy.model loads Numba, which a CPU study whose outputs run uncompiled does not need
import math

import numpy as np

from ...protocol import FILL_HALF
from ...scenes.gpu import GPU_OUTPUTS, no_gpu_path
from ..errors import StudyError

#: Tracers (GPU threads) one task should launch: an H100 keeps 132 SMs x 2048 = 2.7e5
#: threads resident, so ~1e6 fills it a few times over and hides the launch and transfers.
GPU_TASK_THREADS = 1_000_000
#: Device memory assumed where it cannot be asked (the client of a cluster has no GPU):
#: the smallest data-centre card in use; a task's results take at most a quarter of it.
GPU_MEMORY_BYTES = 16 * 2**30
#: Largest result of one GPU task (bytes): the client holds a couple of them at a time.
GPU_MAX_TASK_BYTES = 256 * 2**20
#: A GPU task aims at no less than this much device time (seconds) ...
GPU_MIN_TASK_SECONDS = 0.5
#: ... and at no more than this (a lost task costs little).
GPU_MAX_TASK_SECONDS = 20.0
KEY = "method.device"


def device_of(method) -> str:
    return (method or {}).get("device", "cpu")


def is_gpu(spec_or_plan) -> bool:
    spec = getattr(spec_or_plan, "spec", spec_or_plan)
    return device_of(getattr(spec, "method", None)) == "cuda"


def check_plan_device(spec, here: bool = True) -> None:
    """Refuse a GPU study that cannot run: an output without a GPU path (any machine), no
    usable GPU on this machine (``here``; with a scheduler the workers are asked instead)."""
    if not is_gpu(spec):
        return
    from ...scenes.base import get_output

    for name in spec.outputs:
        if get_output(name).needs_kernel and name not in GPU_OUTPUTS:
            raise StudyError(spec.label, KEY, no_gpu_path(name))
    other = _fill_other_than_half(spec)
    if other is not None:
        raise StudyError(spec.label, KEY, f"the GPU kernels are written for a half-full tumbler "
                         f"(fill = 0.5), got fill = {other:g}: run this study on the CPU "
                         f"(device = \"cpu\")")
    if here:
        from ...model.backends import DeviceUnavailable, check_device

        try:
            check_device("cuda")
        except DeviceUnavailable as exc:
            raise StudyError(spec.label, KEY, " ".join(str(exc).split())) from None


def _fill_other_than_half(spec):
    """The first fill of the study's grid or cases other than 1/2 (None if there is none)."""
    if "fill" not in spec.params:
        return None
    axes = spec.axes
    vals = axes["fill"] if axes is not None and "fill" in axes else spec.points["fill"]
    other = [float(v) for v in np.ravel(vals) if float(v) != FILL_HALF]
    return other[0] if other else None


def gpu_seconds_per_point(out, knobs: dict, method: dict) -> float:
    """Device plus host seconds of one point of ``out`` on the GPU."""
    from ...model.backends import GPU_HOST_SECONDS_PER_POINT, GPU_RATES

    if not out.needs_kernel:
        return 0.0
    rate = GPU_RATES.get(method.get("kind", "exact"), GPU_RATES["exact"])
    units = float(out.cost(knobs, method))
    if out.cost_unit != "tracer-periods":        # the GPU outputs price work in tracer-periods;
        return units * out.seconds_per_unit      # any other: its CPU cost (conservative)
    return units / rate + GPU_HOST_SECONDS_PER_POINT


def gpu_rate_note() -> str:
    """How the GPU rates were obtained (``plan`` prints it)."""
    from ...model.backends import GPU_RATES, GPU_RATES_MEASURED

    rates = ", ".join(f"{k} {v:.3g}" for k, v in GPU_RATES.items())
    if GPU_RATES_MEASURED:
        return f"GPU rates {rates} tracer-periods/s, measured on {GPU_RATES_MEASURED}"
    return (f"GPU rates {rates} tracer-periods/s: provisional, not measured "
            "(benchmarks/bench_gpu.py calibrates them)")


def device_memory() -> int:
    """Bytes of the GPU of this process where numba already knows it, else :data:`GPU_MEMORY_BYTES`."""
    import sys

    if "numba.cuda" in sys.modules:
        try:
            from numba import cuda

            if not cuda.is_available() or getattr(cuda, "simulator_enabled", False):
                return GPU_MEMORY_BYTES
            return int(cuda.current_context().get_memory_info()[1])
        except Exception:
            pass
    return GPU_MEMORY_BYTES


def gpu_memory_cap_points(op, worker_memory: int) -> int:
    """Most points of ``op`` in one GPU task: results within a quarter of the device's
    memory, :data:`GPU_MAX_TASK_BYTES` and a quarter of the worker's host memory."""
    cap = min(device_memory() // 4, GPU_MAX_TASK_BYTES, max(worker_memory // 4, 1))
    return max(1, cap // max(1, op.bytes_per_point()))


def gpu_task_size(op, n_todo: int, spp: float, mem_cap: int) -> int:
    """Points per GPU task: enough tracers to fill the device (:data:`GPU_TASK_THREADS`) and
    at least :data:`GPU_MIN_TASK_SECONDS` of work, at most :data:`GPU_MAX_TASK_SECONDS`
    and ``mem_cap`` points; then equal over the same number of tasks."""
    from ...model.backends import GPU_TASK_SECONDS

    spp = max(spp, 1e-9)
    tracers = op.knobs.get("tracers")
    fill = math.ceil(GPU_TASK_THREADS / tracers) if isinstance(tracers, int) and tracers > 0 else 1
    size = max(fill, math.ceil((GPU_MIN_TASK_SECONDS - GPU_TASK_SECONDS) / spp))
    size = min(size, max(1, math.floor(GPU_MAX_TASK_SECONDS / spp)), mem_cap)
    size = int(max(1, min(size, max(n_todo, 1))))
    if n_todo:
        size = math.ceil(n_todo / math.ceil(n_todo / size))
    return int(size)
