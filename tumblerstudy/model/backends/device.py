"""The names every backend shares (no CUDA import): the devices, the error of a device that
cannot run here, and the GPU cost model's rates (the plan reads them, the CUDA backend raises
:class:`DeviceUnavailable`).  Re-exported by :mod:`tumblerstudy.model.backends`."""

from __future__ import annotations

#: The devices a study or ``ts.iterate`` may name.
from ...method_names import DEVICES  # noqa: E402  (one place: read without Numba)

#: GPU cost model of the plan (``tumblerstudy.study.plan.device``): tracer-periods per second
#: of one task's launch, per method kind, on one data-centre GPU.
#:
#: PROVISIONAL -- NOT MEASURED.  No GPU has run this backend yet; these are issue 21's
#: targets for one H100 (``iterate``: 2e9 exact, 1e10 exact32), not measurements.  Replace
#: them with the line ``benchmarks/bench_gpu.py`` prints on a device (``GPU_RATES = {...}``)
#: and set :data:`GPU_RATES_MEASURED` to the device name and date of that run.
GPU_RATES = {"exact": 2.0e9, "exact32": 1.0e10}
#: ``None`` while :data:`GPU_RATES` is the provisional estimate above; else ``"DEVICE, DATE"``.
GPU_RATES_MEASURED = None
#: Fixed cost of one GPU task (launch, transfers, the host's per-task work): provisional too.
GPU_TASK_SECONDS = 5e-3
#: Host work per grid point of a GPU task (seeding, the per-point finish of escape_rate and
#: mixing run on the host, as on the CPU): provisional, from the CPU's per-point overhead.
GPU_HOST_SECONDS_PER_POINT = 2e-4


class DeviceUnavailable(ValueError):
    """The device asked for cannot run here (no GPU, no CUDA driver, no ``numba.cuda``)."""
