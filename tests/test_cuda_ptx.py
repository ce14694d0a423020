"""Every CUDA kernel compiles for a real GPU (PTX for sm_90), where NVVM is installed.

The simulator (``tests/test_cuda_sim.py``) executes the device source as Python and checks no
typing: this compiles it with numba's CUDA target and NVVM, without a GPU
(``tests/cuda_ptx_check.py``).  Skipped where no libnvvm is found (``CUDA_HOME``, or the
``nvidia-cuda-nvcc-cu12`` wheel in this environment).  Also checked: the float32 kernels of
the positions (iterate, orbit, poincare) hold no float64 instruction (exact32 is float32
state *and* arithmetic, as on the CPU), and the reductions are atomics on the device.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent


def _cuda_home():
    home = os.environ.get("CUDA_HOME")
    if home and list(Path(home).glob("nvvm/lib64/libnvvm.so*")):
        return home
    spec = importlib.util.find_spec("nvidia")
    for base in (spec.submodule_search_locations or []) if spec else []:
        cand = Path(base) / "cuda_nvcc"
        if list(cand.glob("nvvm/lib64/libnvvm.so*")):
            return str(cand)
    return None


@pytest.fixture(scope="module")
def ptx():
    home = _cuda_home()
    if home is None:
        pytest.skip("no libnvvm (CUDA_HOME or the nvidia-cuda-nvcc-cu12 wheel)")
    env = {**os.environ, "CUDA_HOME": home, "NUMBA_ENABLE_CUDASIM": "0"}
    r = subprocess.run([sys.executable, str(HERE / "cuda_ptx_check.py")], capture_output=True,
                       text=True, env=env, timeout=600, cwd=HERE.parent)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_every_kernel_compiles(ptx):
    names = {k.split()[0] for k in ptx}
    assert names == {"final", "path", "escape", "poincare", "mixing", "intensity", "lyapunov"}
    assert all(v["lines"] > 100 for v in ptx.values())


@pytest.mark.parametrize("name", ["final", "path", "poincare"])
def test_exact32_is_float32_on_the_device(name, ptx):
    assert ptx[f"{name} float32"]["f64"] == 0, ptx[f"{name} float32"]
    assert ptx[f"{name} float64"]["f64"] > 0


def test_reductions_are_atomics(ptx):
    for name in ("escape", "mixing"):
        for dt in ("float64", "float32"):
            assert ptx[f"{name} {dt}"]["atom"] >= 2, (name, dt, ptx[f"{name} {dt}"])
