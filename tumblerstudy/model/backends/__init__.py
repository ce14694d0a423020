"""Where the period loop runs: ``device="cpu"`` (the numba lanes of :mod:`..driver`, the
default) or ``device="cuda"`` (:mod:`.cuda`, one GPU thread per tracer).

Nothing here imports ``numba.cuda``: the CUDA backend is imported only when a caller asks
for it (:func:`check_device`), so the package and every CPU path work without a CUDA
toolkit.  ``docs/gpu.md`` describes the backend.
"""

from __future__ import annotations

from .device import (DEVICES, GPU_HOST_SECONDS_PER_POINT, GPU_RATES, GPU_RATES_MEASURED,
                     GPU_TASK_SECONDS, DeviceUnavailable)

__all__ = ["DEVICES", "DeviceUnavailable", "check_device", "cuda_backend", "GPU_RATES",
           "GPU_RATES_MEASURED", "GPU_TASK_SECONDS", "GPU_HOST_SECONDS_PER_POINT"]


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
