"""The plan of a study: its outputs' point sets and tasks, the executor it will run on,
and :func:`make_plan`, which builds it (and checks the budget before any pilot)."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass

import numpy as np

from ...scenes.base import get_output
from ..errors import StudyError
from ..executors import AUTO, executor_choices, get_executor
from ..fingerprint import output_at_fill, output_fingerprint, output_method
from ..spec.grid import tied_dims
from ..spec.records import StudySpec
from .budget import (check_budget, fmt_bytes, machine_memory, memory_cap_points, memory_report,
                     memory_report_task)
from .cost import max_theta, pilot_seconds, probe_seconds, seconds_per_point, task_size
from .device import (check_plan_device, gpu_memory_cap_points, gpu_rate_note,
                     gpu_seconds_per_point, gpu_task_size, is_gpu)
from .tasks import OutputPlan, Task, part_layout
from .units import fmt_count, fmt_duration

#: Studies estimated at most this many seconds of kernel time (one core) run on threads.
AUTO_CLUSTER_SECONDS = 10.0
#: ``auto`` uses threads only if the results of one task per worker stay below this.
THREADS_MAX_INFLIGHT_BYTES = 128 * 2**20


def default_workers() -> int:
    """Worker processes for the embedded cluster: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


@dataclass
class Plan:
    spec: StudySpec
    outputs: list
    workers: int
    pilot: bool = False
    executor: str = AUTO
    worker_memory: int = 0

    def output_plan(self, name) -> OutputPlan:
        return next(o for o in self.outputs if o.name == name)

    def memory_cap_points(self, op: OutputPlan) -> int:
        if is_gpu(self):
            return gpu_memory_cap_points(op, self.worker_memory)
        return memory_cap_points(op, self.worker_memory)

    def task_overhead(self) -> float:
        """The fixed cost of a task under the executor this plan will use."""
        return get_executor(self.choose_executor(False)[0]).task_overhead_seconds

    def chunk_size(self, op: OutputPlan, n_todo: int, spp: float | None = None) -> int:
        spp = max(op.seconds_per_point if spp is None else spp, 1e-9)
        mem = self.memory_cap_points(op)
        if self.spec.chunk_size:
            return int(max(1, min(self.spec.chunk_size, mem)))
        if op.method.get("lanes") == "numpy":
            # numpy lanes cost per period whatever their number, under the GIL: one task
            return int(max(1, min(n_todo, mem)))
        if is_gpu(self):
            return gpu_task_size(op, n_todo, spp, mem)
        return task_size(n_todo, spp, self.workers, self.task_overhead(), mem)


    def tasks(self) -> list:
        """Tasks for the kernel outputs' ``todo`` flat indices (set by the runner)."""
        out = []
        for op in self.outputs:
            if not op.output.needs_kernel or op.todo.size == 0:
                continue
            if op.split:
                for i in op.todo:
                    ks = (range(op.parts) if op.part_todo is None
                          else np.flatnonzero(op.part_todo[int(i)]))
                    out.extend(Task(op.name, np.array([i], dtype=np.int64), int(k)) for k in ks)
                continue
            blocks = op.todo // op.n_param
            cuts = np.flatnonzero(np.diff(blocks)) + 1
            for seg in np.split(op.todo, cuts):
                cs = self.chunk_size(op, op.todo.size, op.spp[int(seg[0] // op.n_param)])
                for start in range(0, seg.size, cs):
                    out.append(Task(op.name, seg[start:start + cs]))
        return out

    def n_tasks(self) -> int:
        tot = 0
        for op in self.outputs:
            if op.output.needs_kernel and op.split:
                tot += op.n * op.parts
            elif op.output.needs_kernel:
                for spp in op.spp:
                    tot += math.ceil(op.n_param / self.chunk_size(op, op.n, spp))
        return tot

    def estimated_seconds(self, todo_only=False) -> float:
        tot = 0.0
        for op in self.outputs:
            if not op.output.needs_kernel:
                continue
            if todo_only:
                w = None
                if op.split and op.part_todo is not None and op.todo.size:
                    w = op.part_todo[op.todo].mean(axis=1)    # share of each point left
                blocks = np.bincount(op.todo // op.n_param, weights=w, minlength=len(op.spp))
                tot += float(np.dot(blocks, op.spp))
            else:
                tot += op.n_param * float(np.sum(op.spp))
        return tot

    def choose_executor(self, todo_only=True) -> tuple[str, str]:
        """``(executor, reason)`` for this plan."""
        est = self.estimated_seconds(todo_only)
        if self.executor != "auto":
            return self.executor, f"forced ({self.executor})"
        if is_gpu(self):
            return "threads", ("device cuda: the GPU of this process, one task at a time "
                               "(several GPUs: a dask cluster, docs/gpu.md)")
        inflight = self.workers * memory_report_task(self)
        if inflight > THREADS_MAX_INFLIGHT_BYTES:
            return "cluster", (f"{self.workers} tasks in flight would hold ~{fmt_bytes(inflight)} "
                               "in this process: an embedded LocalCluster keeps results on the "
                               "workers until the client writes them")
        if est <= AUTO_CLUSTER_SECONDS:
            return "threads", (f"estimated kernel time {fmt_duration(est)} <= "
                               f"{fmt_duration(AUTO_CLUSTER_SECONDS)}: a thread pool of {self.workers} in "
                               "this process costs less than starting a cluster (~3-5 s)")
        return "cluster", (f"estimated kernel time {fmt_duration(est)} > "
                           f"{fmt_duration(AUTO_CLUSTER_SECONDS)}: an embedded LocalCluster of "
                           f"{self.workers} processes")


def make_plan(spec: StudySpec, workers: int | None = None, *, pilot: bool = False,
              executor: str | None = None, worker_memory: int | None = None,
              probe: bool = False, check_device: bool = True) -> Plan:
    """Plan ``spec``; ``pilot=True`` times a few points of each kernel output in this process;
    ``probe=True`` (``run`` uses it) measures the per-point cost of studies of many cheap
    points (:func:`~.cost.probe_seconds`), where the kernel-work model misses the per-point overhead.
    A GPU study (``[method] device = "cuda"``) is checked first (:func:`~.device.check_plan_device`;
    ``check_device=False`` leaves the GPU check to the dask workers) and priced by the GPU
    cost model: the pilot and the probe time the CPU, so they are skipped."""
    workers = workers or default_workers()
    executor = executor or spec.run.executor or AUTO
    choices = executor_choices()
    if executor not in choices:
        raise StudyError(spec.label, "executor", f"got {executor!r}; allowed: {', '.join(choices)}")
    check_plan_device(spec, here=check_device)
    if is_gpu(spec):
        pilot = probe = False
    ties = dict(spec.ties) if spec.is_product else {}
    theta = max_theta(spec)
    outputs = [_output_plan(spec, name, knobs, ties, theta) for name, knobs in spec.outputs.items()]
    wm = worker_memory or machine_memory() // max(1, workers)
    plan = Plan(spec, outputs, workers, pilot, executor, wm)
    check_budget(plan)              # before the pilot: a point too big is never started
    if pilot:
        for op in outputs:
            if op.output.needs_kernel:
                op.spp = pilot_seconds(op)
    elif probe:
        for op in outputs:
            if op.output.needs_kernel:
                op.spp = probe_seconds(op)
    return plan


def _output_plan(spec, name, knobs, ties, theta) -> OutputPlan:
    """The point set of output ``name``: its projection of the grid (a product of its axes,
    or the unique rows of ``[[cases]]``) times its sweep dimensions."""
    out = output_at_fill(get_output(name), spec)
    sweeps = spec.sweeps.of(out)
    if spec.is_product:
        pdims = tied_dims(out.depends_on, ties)      # a tied parameter adds no dimension
        axes = {p: np.asarray(spec.axes[p], dtype=np.float64) for p in pdims}
        pshape = tuple(len(axes[p]) for p in pdims)
        pts = inv = None
    else:
        axes = None
        cols = (np.column_stack([spec.points[p] for p in out.depends_on]) if out.depends_on
                else np.zeros((spec.n_points, 0)))
        if out.depends_on:
            pts, inv = np.unique(cols, axis=0, return_inverse=True)
        else:
            pts, inv = np.zeros((1, 0)), np.zeros(spec.n_points, dtype=np.int64)
        pts = np.ascontiguousarray(pts, dtype=np.float64)
        inv = np.asarray(inv).ravel()
        pshape = (pts.shape[0],)
        pdims = ("case",)
    meth = output_method(out, spec.method)
    op = OutputPlan(out, knobs, meth, output_fingerprint(out, knobs, spec.method, sweeps, ties),
                    sweeps, pdims, pshape, axes, pts, inv, [],
                    ties={f: lead for f, lead in ties.items() if f in out.depends_on})
    if is_gpu(spec):            # whole points: the GPU chunk computes no parts
        op.spp = [gpu_seconds_per_point(out, k, {**spec.method, **m}) for k, m in op.combos()]
    else:
        op.spp = [seconds_per_point(out, k, {**spec.method, **m}, theta) for k, m in op.combos()]
        op.parts, op.part_len, op.split_chunk = part_layout(out, [k for k, _ in op.combos()])
    if out.compiles is not None and not is_gpu(spec):
        # whether the tasks run compiled or (a small output) without compiling: a choice for
        # the whole output, so that a large study of small tasks never runs uncompiled
        op.method = {**op.method, "lanes": "numba" if out.compiles(op) else "numpy"}
    op.todo = np.arange(op.n, dtype=np.int64)
    return op


def describe_plan(plan: Plan) -> str:
    """The text of ``tumblerstudy plan``."""
    spec = plan.spec
    lines = [f"study {spec.name!r} ({spec.label})"]
    if spec.is_product:
        shape = " x ".join(f"{p}[{len(spec.axes[p])}]" for p in spec.axes)
        ties = "".join(f"; {f} follows {lead}" for f, lead in spec.ties.items())
        lines.append(f"grid: {fmt_count(spec.n_points)} points = {shape}{ties}")
    else:
        lines.append(f"grid: {fmt_count(spec.n_points)} cases over {', '.join(spec.params)}")
    lines.append(f"method: {json.dumps(spec.method)}")
    sw = [f"method.{k} = {v}" for k, v in spec.sweeps.method.items()]
    sw += [f"outputs.{o}.{k} = {v}" for o, d in spec.sweeps.knobs.items()
           for k, v in d.items()]
    if sw:
        lines.append("sweeps (dimensions of the archive): " + "; ".join(sw))
    lines.append(f"workers: {plan.workers}")
    for op in plan.outputs:
        o = op.output
        cost = o.cost(op.knobs, spec.method)
        sw = "".join(f" x {d}[{len(v)}]" for d, (_, v) in op.sweeps.items())
        if o.needs_kernel and op.split:
            lines.append(f"output {o.name}: kernel {o.kernel}; {fmt_count(op.n_param)} distinct "
                         f"points over ({', '.join(o.depends_on)}){sw}; {fmt_count(cost)} "
                         f"{o.cost_unit}/point; each point split along {o.split_dim} into {op.parts} parts of <= "
                         f"{op.part_len} ({fmt_bytes(op.bytes_per_task())} of results each, point "
                         f"{fmt_bytes(op.bytes_per_point())}); tasks of one part; "
                         f"~{fmt_duration(op.seconds_per_point)}/point")
        elif o.needs_kernel:
            cs = plan.chunk_size(op, op.n)
            lines.append(f"output {o.name}: kernel {o.kernel}; {fmt_count(op.n_param)} distinct "
                         f"points over ({', '.join(o.depends_on)}){sw}; {fmt_count(cost)} "
                         f"{o.cost_unit}/point; tasks of <= {fmt_count(cs)} points; "
                         f"~{fmt_duration(op.seconds_per_point)}/point")
            if op.method.get("lanes") == "numpy":
                lines.append(f"  small enough to run uncompiled: the exact map in numpy, the "
                             f"compiled kernel's numbers bit for bit, nothing to compile")
        else:
            lines.append(f"output {o.name}: analytic, no kernel, no task; {fmt_count(op.n)} distinct points")
    est = plan.estimated_seconds()
    how = "pilot" if plan.pilot else "calibrated model"
    if is_gpu(plan):
        lines.append(f"tasks: {fmt_count(plan.n_tasks())}; estimated GPU time {fmt_duration(est)} "
                     "on one GPU "
                     f"({gpu_rate_note()})")
    else:
        par = max(1, min(plan.workers, plan.n_tasks()))      # one task runs on one worker
        lines.append(f"tasks: {fmt_count(plan.n_tasks())}; estimated kernel time "
                     f"{fmt_duration(est)} on one core, ~{fmt_duration(est / par)} on "
                     f"{plan.workers} workers ({how})")
    ex, why = plan.choose_executor(todo_only=False)
    lines.append(f"executor: {ex} ({why})")
    m = memory_report(plan)
    lines.append(f"memory: {fmt_bytes(m['task'])} per task (worker has {fmt_bytes(m['worker_memory'])}); "
                 f"client peak ~{fmt_bytes(m['client_peak'])} (of which HDF5 chunk caches "
                 f"{fmt_bytes(m['cache'])}); archive <= {fmt_bytes(m['archive'])} "
                 "before compression")
    return "\n".join(lines)


