"""A tiny escape_rate study end to end on the CPU and with ``device = "cuda"`` (plan, tasks,
archive), for ``tests/test_gpu_study.py``.  Run with ``NUMBA_ENABLE_CUDASIM=1`` (numba's CUDA
simulator) or on a GPU; prints one JSON line comparing the two archives.

Usage: python tests/gpu_study_check.py DIR
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

STUDY = """
[study]
name = "gpu_escape"
[grid]
eps_z = [0.1, 0.15]
eps_x = [0.15, 0.165]
theta_z = 1.0
theta_x = 1.2
rbar = 0.9
[method]
kind = "{kind}"
{device}
[outputs.escape_rate]
tracers = 8
periods = 14
window = 3
[run]
executor = "{executor}"
"""


def main(d):
    import netCDF4

    import tumblerstudy as ts
    from tumblerstudy.study import make_plan
    from tumblerstudy.study.spec import load_spec

    d = Path(d)
    res = {}
    for kind in ("exact", "exact32"):
        cpu = d / f"cpu_{kind}.toml"
        gpu = d / f"gpu_{kind}.toml"
        cpu.write_text(STUDY.format(kind=kind, device="", executor="inline"))
        gpu.write_text(STUDY.format(kind=kind, device='device = "cuda"', executor="threads"))
        plan = make_plan(load_spec(str(gpu)), 2)
        tasks = plan.tasks()
        a = ts.run_study(str(cpu), output=str(d / f"cpu_{kind}.nc"), quiet=True, result="attrs")
        b = ts.run_study(str(gpu), output=str(d / f"gpu_{kind}.nc"), quiet=True, result="attrs")
        # the GPU study over the CPU archive's path: a changed device must not reuse it
        c = ts.run_study(str(gpu), output=str(d / f"cpu_{kind}.nc"), quiet=True, result="attrs",
                         overwrite=True)
        r = {"tasks": len(tasks), "points": int(plan.outputs[0].n),
             "device_attr": [a["method_device"], b["method_device"]],
             "scheduler": b["scheduler"], "reused_after_device_change": int(c["points_reused"]),
             "failed": [int(a["points_failed"]), int(b["points_failed"])], "vars": {}}
        with netCDF4.Dataset(str(d / f"gpu_{kind}.nc")) as g:
            gv = {k: np.asarray(g[k][...].filled(np.nan) if np.ma.isMaskedArray(g[k][...])
                                else g[k][...]) for k in g.variables if k.startswith("escape")}
        # the CPU archive's path now holds the GPU rerun: compare with a fresh CPU run
        a2 = ts.run_study(str(cpu), output=str(d / f"cpu2_{kind}.nc"), quiet=True, result="attrs")
        r["cpu_points_computed"] = int(a2["points_computed"])
        with netCDF4.Dataset(str(d / f"cpu2_{kind}.nc")) as c_:
            for k, v in gv.items():
                x = c_[k][...]
                x = np.asarray(x.filled(np.nan) if np.ma.isMaskedArray(x) else x)
                if v.dtype.kind in "fc":
                    same_nan = bool(np.array_equal(np.isnan(x), np.isnan(v)))
                    diff = np.abs(np.where(np.isnan(x), 0, x) - np.where(np.isnan(v), 0, v))
                    r["vars"][k] = {"equal": bool(np.array_equal(x, v, equal_nan=True)),
                                    "nan_same": same_nan, "max": float(diff.max(initial=0.0))}
                else:
                    r["vars"][k] = {"equal": bool(np.array_equal(x, v)), "nan_same": True,
                                    "max": float(np.abs(x.astype(float) - v.astype(float)).max(initial=0.0))}
        res[kind] = r
    print(json.dumps(res))


if __name__ == "__main__":
    main(sys.argv[1])
