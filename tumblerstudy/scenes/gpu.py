"""Which outputs run on the GPU, and their chunk there (``[method] device = "cuda"``).

A light facade over :mod:`._cuda_outputs` (the accumulators and host functions, which import
``numba.cuda``): importing this module imports no CUDA, so the plan can refuse an output
without a GPU path on any machine, and the output registry's loader (which imports every
module of :mod:`tumblerstudy.scenes`) stays CPU-only.  Other names (``segregation_curves``,
``shell_exponents``, ``CHUNKS``, ...) are looked up in :mod:`._cuda_outputs` on first use.
"""

from __future__ import annotations

#: The outputs with a GPU path (the keys of ``_cuda_outputs.CHUNKS``; a test keeps them equal).
GPU_OUTPUTS = ("escape_rate", "poincare", "mixing")


def no_gpu_path(name: str) -> str:
    """The one-line reason output ``name`` cannot run with ``device = "cuda"``."""
    return (f"output {name!r} has no GPU path (device 'cuda' runs {', '.join(GPU_OUTPUTS)}); "
            "use device 'cpu' for it")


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
