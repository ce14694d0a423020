"""The cost model: seconds per point of an output (its calibrated model, times the
method registry's cost factor where the model ignores the method), the task size that
keeps each task's fixed cost small, and the measurements that refine the model (the
pilot of ``tumblerstudy plan`` and the probe of many cheap points)."""

from __future__ import annotations

import math
import time

import numpy as np

from ...method_names import is_plain_exact
from ...scenes.base import Output
from ..executors import get_executor

TARGET_TASK_SECONDS = 2.0
MIN_TASK_SECONDS = 0.25
MAX_TASK_SECONDS = 20.0
TASKS_PER_WORKER = 4
#: Fixed cost of one task (dask dispatch + transfer + the client's region write + sync).
TASK_OVERHEAD_SECONDS = get_executor("cluster").task_overhead_seconds
#: The same for a task on the thread pool (no dispatch, no transfer: write + fsync).
THREAD_TASK_OVERHEAD_SECONDS = get_executor("threads").task_overhead_seconds


def task_size(n_todo: int, spp: float, workers: int, overhead: float, mem_cap: int) -> int:
    """Points per task for ``n_todo`` points of ``spp`` seconds each: about
    :data:`TARGET_TASK_SECONDS`, shrunk to give each worker :data:`TASKS_PER_WORKER` tasks
    but not below the size where the fixed ``overhead`` is 2 % of the work (nor below
    :data:`MIN_TASK_SECONDS` on a cluster), capped at :data:`MAX_TASK_SECONDS` and at
    ``mem_cap`` points; then made equal over the same number of tasks."""
    spp = max(spp, 1e-9)
    balance = math.ceil(n_todo / (TASKS_PER_WORKER * workers)) if n_todo else 1
    size = min(math.ceil(TARGET_TASK_SECONDS / spp), balance)
    floor_ = max(MIN_TASK_SECONDS if overhead >= TASK_OVERHEAD_SECONDS else 0.0, 50 * overhead) / spp
    size = max(size, math.ceil(floor_))
    size = min(size, max(1, math.floor(MAX_TASK_SECONDS / spp)), mem_cap)
    size = int(max(1, min(size, max(n_todo, 1))))
    if n_todo:
        size = math.ceil(n_todo / math.ceil(n_todo / size))     # equal tasks, same count
    return int(size)


def method_factor(method: dict, theta: float = math.pi) -> float:
    """Cost of one period under ``method`` relative to the exact map: the method
    registry's ``cost_factor`` (:data:`tumblerstudy.model.integrators.METHODS`, measured
    at eps = 0.15, theta = pi), times ``theta / pi`` for a method that integrates the
    flow in time (no lane kernel: its steps per period grow with the rotation angle)."""
    if is_plain_exact(method):
        return 1.0                         # the unit (no registry needed: no Numba)
    from ...model.integrators import METHODS as REGISTRY

    method = method or {}
    entry = REGISTRY.get(method.get("kind", "exact"))
    if entry is None or entry.cost_factor is None:
        return 1.0
    settings = {k: d for k, (d, _) in entry.settings.items()}
    settings.update({k: v for k, v in method.items() if k in entry.settings})
    f = float(entry.cost_factor(settings))
    if entry.lane_dtype is None:
        f *= max(1.0, float(theta) / math.pi)
    return f


def max_theta(spec) -> float:
    """Largest rotation angle of the study (pi where no angle is given)."""
    th = [math.pi]
    for p in ("theta_z", "theta_x"):
        if spec.is_product and p in spec.axes:
            th.append(float(np.max(np.abs(spec.axes[p]))))
        elif not spec.is_product and p in spec.points:
            th.append(float(np.max(np.abs(spec.points[p]))))
    return max(th)


def seconds_per_point(out: Output, knobs: dict, method: dict, theta: float = math.pi) -> float:
    if not out.needs_kernel:
        return 0.0
    c = float(out.cost(knobs, method))
    # The built-in outputs price the method in their own cost models (checked against
    # measurement by benchmarks/bench_plan.py); some of them (bowl_depth,
    # period_one_curves) accept every method but run none, so an unchanged cost means
    # exactly that.  A plugin output whose cost ignores the method is scaled by the
    # method registry's cost factor.
    from ..plugins import output_module

    builtin = output_module(out).startswith("tumblerstudy.")
    if (not builtin and method.get("kind", "exact") != "exact"
            and c == float(out.cost(knobs, {"kind": "exact"}))):
        c *= method_factor(method, theta)      # the output's cost model ignores the method
    elif builtin:
        c *= ode_theta_factor(method, theta)   # their models are priced at theta = pi
    return c * out.seconds_per_unit


def ode_theta_factor(method: dict, theta: float) -> float:
    """``max(1, theta / pi)`` for a method that integrates the flow in time (its steps per
    period grow with the rotation angle; rk4 ``escape_rate``, dt = 1e-3, CPU per
    tracer-period: 0.22 ms at pi, 50 ms at 1e3, 505 ms at 1e4, i.e. 0.22, 0.16, 0.16 ms
    x theta/pi: linear in theta, and this factor over-estimates by at most ~1.4x), else 1
    (the exact maps cost the same at any angle).  The study's largest angle prices every
    point (conservative for the per-task limit)."""
    if is_plain_exact(method):
        return 1.0                         # a lane method (no registry needed: no Numba)
    from ...model.integrators import METHODS as REGISTRY

    entry = REGISTRY.get((method or {}).get("kind", "exact"))
    if entry is None or entry.lane_dtype is not None:
        return 1.0
    return max(1.0, float(theta) / math.pi)


#: A study of at least this many points per sweep block whose model says < PROBE_BELOW_SECONDS
#: per point gets its per-point cost measured on a block of points (see :func:`probe_seconds`).
PROBE_MIN_POINTS = 10_000
PROBE_BELOW_SECONDS = 1e-3
PROBE_BLOCK = 64


def probe_seconds(op) -> list:
    """Seconds per point for many cheap points: the cost models count kernel work only
    (e.g. tracer-periods), but an output's per-point post-processing (fits, quantiles in
    Python) can cost ~1 ms a point, 1000x the kernel of a tiny point.  Sizing tasks on the
    model alone then makes one task of 10^5 points (no parallelism) and picks threads for
    what is really minutes of work.  A block of :data:`PROBE_BLOCK` consecutive points
    (after one warm-up point, which loads the JIT cache the run needs anyway) is timed in
    this process; the larger of model and measurement is kept.  Bounded: the block is
    shrunk where the model prices it over 0.5 s; any failure keeps the model."""
    out = list(op.spp)
    for b, (knobs, method) in enumerate(op.combos()):
        n = op.n_param
        if n < PROBE_MIN_POINTS or op.spp[b] >= PROBE_BELOW_SECONDS or op.split:
            continue
        m = int(max(1, min(PROBE_BLOCK, n - 1, 0.5 / max(op.spp[b], 1e-12))))
        idx = b * n + np.arange(1, m + 1, dtype=np.int64)
        try:
            op.output.run_chunk(op.columns(idx[:1] - 1), knobs, method)
            t0 = time.perf_counter()
            op.output.run_chunk(op.columns(idx), knobs, method)
            out[b] = max(op.spp[b], (time.perf_counter() - t0) / m)
        except Exception:
            pass
    return out


def pilot_seconds(op, max_points: int = 5, budget: float = 2.0) -> list:
    """Seconds per point of each sweep combination, from up to ``max_points`` points spread
    over the grid (one warm-up call loads the JIT cache; a combination's timing stops
    once ``budget`` seconds are spent).  A split output is timed on its first part of each
    point (one task), scaled to the whole point."""
    out = []
    part, scale = None, 1.0
    if op.split:
        part = op.part_bounds(0)
        scale = op.split_size / float(part[1] - part[0])
    for b, (knobs, method) in enumerate(op.combos()):
        n = op.n_param
        idx = b * n + np.unique(np.linspace(0, n - 1, min(max_points, n)).round().astype(np.int64))
        try:
            kw = {} if part is None else {"part": part}
            if method.get("lanes") == "numpy":
                # the numpy lanes cost per period whatever the lanes (scenes/escape_numpy): one
                # point alone would price each at the whole chunk's cost; the output is small,
                # so time it whole
                t0 = time.perf_counter()
                op.output.run_chunk(op.columns(b * n + np.arange(n)), knobs, method, **kw)
                out.append((time.perf_counter() - t0) * scale / n)
                continue
            op.output.run_chunk(op.columns(idx[:1]), knobs, method, **kw)
            times, spent = [], 0.0
            for i in idx:
                t0 = time.perf_counter()
                op.output.run_chunk(op.columns(np.array([i])), knobs, method, **kw)
                times.append((time.perf_counter() - t0) * scale)
                spent += times[-1]
                if spent > budget:
                    break
            out.append(float(np.mean(times)))
        except Exception:
            out.append(op.spp[b])
    return out


