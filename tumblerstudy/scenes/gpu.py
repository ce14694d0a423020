"""Which outputs run on the GPU, and their chunk there (``[method] device = "cuda"``).

A light facade over :mod:`._cuda_outputs` (the accumulators and host functions, which import
``numba.cuda``): importing this module imports no CUDA, so the plan can refuse an output
without a GPU path on any machine, and the output registry's loader (which imports every
module of :mod:`tumblerstudy.scenes`) stays CPU-only.  Other names (``segregation_curves``,
``shell_exponents``, ``CHUNKS``, ...) are looked up in :mod:`._cuda_outputs` on first use.
"""

from __future__ import annotations

from ._gpu_names import GPU_OUTPUTS, no_gpu_path

__all__ = ["GPU_OUTPUTS", "no_gpu_path", "compute_chunk"]


def compute_chunk(name, params, knobs, method=None):
    """Output ``name``'s chunk on the GPU, with the contract of ``Output.run_chunk``."""
    if name not in GPU_OUTPUTS:
        raise ValueError(no_gpu_path(name))
    from . import _cuda_outputs

    return _cuda_outputs.compute_chunk(name, params, knobs, method)


def __getattr__(name):
    if name.startswith("__"):
        raise AttributeError(name)
    from . import _cuda_outputs

    try:
        return getattr(_cuda_outputs, name)
    except AttributeError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
