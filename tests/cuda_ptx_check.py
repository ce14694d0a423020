"""Compile every CUDA kernel of the backend to PTX for a data-centre GPU, without a GPU.

Needs NVVM (libnvvm, from a CUDA toolkit or the ``nvidia-cuda-nvcc-cu12`` wheel, found through
``CUDA_HOME``) but no driver: numba asks the current device only for its compute capability,
answered here (9.0, an H100).  Prints one JSON object ``{kernel dtype: {"lines", "fma",
"f64", "atom"}}`` (PTX instruction counts).  Run by ``tests/test_cuda_ptx.py``.
"""

from __future__ import annotations

import json

import numba.cuda.dispatcher as _disp


class _H100:
    compute_capability = (9, 0)


_disp.get_current_device = lambda: _H100()     # noqa: E305 - the one question numba asks

from numba import cuda, types as T  # noqa: E402

from tumblerstudy.model.backends import cuda as cb  # noqa: E402
from tumblerstudy.scenes import _cuda_outputs as co  # noqa: E402

f8, i8, i4 = T.float64, T.int64, T.int32
OUTS = {
    "final": lambda dt: (dt[:, ::1],),
    "path": lambda dt: (dt[:, :, ::1],),
    "escape": lambda dt: (f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], i8[:, ::1], f8[:, ::1],
                          i8[::1], f8[::1]),
    "poincare": lambda dt: (i8[::1], dt[:, :, ::1], dt[:, ::1]),
    "mixing": lambda dt: (i4[::1], f8[:, ::1], i4[:, :, ::1], i4[:, :, ::1]),
    "lyapunov": lambda dt: (f8[:, ::1], i8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1]),
}
#: Outputs the GPU runs in float64 only (the CPU too: lyapunov's stencil h = 1e-7).
FLOAT64_ONLY = ("lyapunov",)


def _stats(ptx):
    L = [ln.strip() for ln in ptx.splitlines()]
    ins = [ln for ln in L if ln and not ln.startswith(("//", ".", "{", "}", "$"))]
    return {"lines": len(ins), "fma": sum(ln.startswith("fma.") for ln in ins),
            "f64": sum(".f64" in ln for ln in ins), "atom": sum(ln.startswith(("atom", "red."))
                                                             for ln in ins)}


def main():
    res = {}
    for name, outs in OUTS.items():
        acc = cb.accumulator(name) if name in ("final", "path") else co.accumulator(name)
        k = cb.kernel_for(acc)
        for dt in (f8,) if name in FLOAT64_ONLY else (f8, T.float32):
            sig = (dt[:, ::1], i8[::1], dt[:, ::1], i8, T.Tuple(outs(dt)))
            ptx, _ = cuda.compile_ptx(k.py_func, sig, cc=(9, 0))
            res[f"{name} {dt}"] = _stats(ptx)
    ptx, _ = cuda.compile_ptx(co._intensity_kernel().py_func,
                              (i4[:, :, ::1], i4[:, :, ::1], f8[:, ::1], f8[:, ::1], i8[:, ::1]),
                              cc=(9, 0))
    res["intensity"] = _stats(ptx)
    print(json.dumps(res))


if __name__ == "__main__":
    main()
