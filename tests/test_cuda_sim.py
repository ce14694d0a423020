"""The CUDA backend (issue 21) under numba's CUDA simulator, against the CPU lanes.

``NUMBA_ENABLE_CUDASIM`` must be set before ``numba.cuda`` is imported, so the device side runs
in one subprocess (``tests/cuda_checks.py``, small blocks: the simulator runs every thread in
Python) and the tests here read its JSON.  Bounds (``docs/gpu.md``):

* under the simulator the device code is the CPU source executed on numpy scalars (IEEE, no
  FMA), so positions (``exact`` float64 and ``exact32`` float32), per-tracer escape numbers,
  histograms, Poincare sections, mixing counts and curves and Lyapunov exponents are **bit
  for bit** the CPU lanes'; the one exception allowed is the MSD sums over tracers, whose atomic adds may run in
  another order (relative 1e-12, and 1e-9 on the variables fitted from them);
* one period against the independent scalar ODE reference (``tests/naive.py``): 1e-9.

On a real GPU the same script runs with the looser bounds of :data:`DEVICE_BOUNDS` (NVVM
contracts ``a*b + c`` into FMA, so the last bits differ and grow with the periods).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent
#: Variables computed from the MSD sums (atomic float adds: order not fixed).
MSD_VARS = ("escape_msd", "escape_diffusion", "escape_diffusion_r2", "escape_msd_exponent")
#: Absolute bounds on a real device, the first check name containing the key wins
#: (provisional: not yet run on a device).  FMA moves a position by ~1 ulp per period, grown
#: by the map's stretching over the few periods here; integer-valued numbers (first passage,
#: counts) may move by a step where a tracer sits on a threshold.
DEVICE_BOUNDS = (("first_passage", 2.0), ("never_left", 0.2), ("escape_fraction", 0.2),
                 ("count", 5.0), ("mixing", 0.05), ("exact32", 1e-3), ("naive", 1e-9),
                 ("", 1e-7))


def _run(env_extra):
    env = {**os.environ, **env_extra}
    r = subprocess.run([sys.executable, str(HERE / "cuda_checks.py")], capture_output=True,
                       text=True, env=env, timeout=600, cwd=HERE.parent)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def sim():
    return _run({"NUMBA_ENABLE_CUDASIM": "1"})


def _checks(res, prefix):
    items = {k: v for k, v in res.items() if k.startswith(prefix)}
    assert items, f"no check named {prefix}*"
    return items


@pytest.mark.parametrize("prefix", ["iterate exact ", "iterate exact32", "orbit-inverse exact ",
                                    "orbit-inverse exact32"])
def test_positions_bit_identical(sim, prefix):
    assert sim["device"] == "numba CUDA simulator"
    for k, v in _checks(sim, prefix).items():
        assert v["equal"], (k, v)


def test_one_period_against_the_scalar_reference(sim):
    v = sim["naive one period exact"]
    assert v["max"] < 1e-9, v


@pytest.mark.parametrize("method", ["exact", "exact32"])
def test_escape_statistics(sim, method):
    for k, v in _checks(sim, f"escape {method} ").items():
        assert v["nan_same"], (k, v)
        if k.rsplit(" ", 1)[1] in MSD_VARS:
            assert v["max"] <= 1e-9, (k, v)          # atomic order of the MSD sums
        else:
            assert v["equal"], (k, v)


def test_poincare_sections(sim):
    for k, v in _checks(sim, "poincare").items():
        assert v["equal"], (k, v)


def test_mixing_counts_and_curves(sim):
    for k, v in _checks(sim, "mixing").items():
        assert v["equal"], (k, v)


def test_lyapunov_exponents(sim):
    for k, v in _checks(sim, "lyapunov").items():
        assert v["equal"], (k, v)


@pytest.mark.parametrize("name", ["escape_rate", "poincare", "mixing"])
def test_output_chunks_equal_the_cpu_outputs(sim, name):
    """The engine's unit: ``Output.run_chunk`` on the CPU and the GPU chunk of the hook."""
    for k, v in _checks(sim, f"chunk {name} ").items():
        assert v["nan_same"], (k, v)
        if k.rsplit(" ", 1)[1] in MSD_VARS:
            assert v["max"] <= 1e-9, (k, v)
        else:
            assert v["equal"], (k, v)


def test_output_without_a_gpu_path():
    from tumblerstudy.scenes import _cuda_outputs as co
    from tumblerstudy.scenes import gpu

    assert tuple(co.CHUNKS) == gpu.GPU_OUTPUTS      # the light facade names the same outputs
    for f in (gpu.compute_chunk, co.compute_chunk):
        with pytest.raises(ValueError, match="output 'islands' has no GPU path"):
            f("islands", {}, {}, {"kind": "exact", "device": "cuda"})


def _no_gpu():
    r = subprocess.run([sys.executable, "-c", "from numba import cuda; print(cuda.is_available())"],
                       capture_output=True, text=True, env={**os.environ, "NUMBA_ENABLE_CUDASIM": "0"})
    return r.stdout.strip() != "True"


def test_missing_gpu_is_one_line_error():
    if not _no_gpu():
        pytest.skip("a CUDA device is present")
    code = ("import tumblerstudy as ts\n"
            "from tumblerstudy.model.backends import DeviceUnavailable\n"
            "try:\n    ts.iterate([0.1, -0.5, 0.2], (0.15, 0.15, 1, 1), 2, device='cuda')\n"
            "except DeviceUnavailable as e:\n    assert isinstance(e, ValueError); print(e)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "NUMBA_ENABLE_CUDASIM": "0"})
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1 and "device 'cuda'" in lines[0] and "device 'cpu'" in lines[0]


def test_cpu_paths_do_not_import_numba_cuda():
    code = ("import sys, tumblerstudy as ts\n"
            "from tumblerstudy.model import backends\n"
            "ts.iterate([0.1, -0.5, 0.2], (0.15, 0.15, 1, 1), 2)\n"
            "assert backends.check_device('cpu') == 'cpu'\n"
            "print('numba.cuda' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"


def test_unknown_device_and_unfit_method():
    import tumblerstudy as ts

    with pytest.raises(ValueError, match="device must be one of 'cpu', 'cuda'"):
        ts.iterate([0.1, -0.5, 0.2], (0.15, 0.15, 1, 1), 2, device="gpu")
    from tumblerstudy.model.backends.cuda import lane_dtype
    from tumblerstudy.model.integrators import get_method

    with pytest.raises(ValueError, match="closed forms only"):
        lane_dtype(get_method("rk4").kernel)


def test_on_a_real_device():
    """The same checks on a GPU, when there is one (never on CI), with :data:`DEVICE_BOUNDS`."""
    if _no_gpu():
        pytest.skip("no CUDA device")
    res = _run({"NUMBA_ENABLE_CUDASIM": "0"})
    for k, v in res.items():
        if k == "device":
            continue
        bound = next(b for p, b in DEVICE_BOUNDS if p in k)
        assert v["nan_same"] and v["max"] <= bound, (k, v, res["device"])
