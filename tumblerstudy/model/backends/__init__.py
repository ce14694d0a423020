"""Where the period loop runs: ``device="cpu"`` (the numba lanes of :mod:`..driver`, the
default) or ``device="cuda"`` (:mod:`.cuda`, one GPU thread per tracer).

Nothing here imports ``numba.cuda``: the CUDA backend is imported only when a caller asks
for it (:func:`check_device`), so the package and every CPU path work without a CUDA
toolkit.  ``docs/gpu.md`` describes the backend.
"""

from __future__ import annotations

#: The devices a study or ``ts.iterate`` may name.
DEVICES = ("cpu", "cuda")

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


def check_device(device) -> str:
    """``device`` validated: ``"cpu"`` or ``"cuda"``; for ``"cuda"`` a usable GPU (or numba's
    simulator, ``NUMBA_ENABLE_CUDASIM=1``) is required, else :class:`DeviceUnavailable` (a
    one-line ``ValueError``).  Unknown names are a ``ValueError`` naming the allowed ones."""
    if device not in DEVICES:
        raise ValueError(f"device must be one of {', '.join(map(repr, DEVICES))}, got {device!r}")
    if device == "cuda":
        from . import cuda

        cuda.require()
    return device


def cuda_backend():
    """The CUDA backend module (after :func:`check_device`)."""
    check_device("cuda")
    from . import cuda

    return cuda
