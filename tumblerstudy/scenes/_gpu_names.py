"""The outputs with a GPU path and the refusal of the others (shared by :mod:`.gpu` and
:mod:`._cuda_outputs`, so that neither imports the other at module level)."""

from __future__ import annotations

#: The outputs with a GPU path (the keys of ``_cuda_outputs.CHUNKS``; a test keeps them equal).
GPU_OUTPUTS = ("escape_rate", "poincare", "mixing")


def no_gpu_path(name: str) -> str:
    """The one-line reason output ``name`` cannot run with ``device = "cuda"``."""
    return (f"output {name!r} has no GPU path (device 'cuda' runs {', '.join(GPU_OUTPUTS)}); "
            "use device 'cpu' for it")
