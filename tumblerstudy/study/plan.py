"""Planning: which outputs need which kernels, on which points, in which tasks.

* Each output is computed once per *distinct* combination of the parameters it
  depends on (its projection of the grid), not once per grid point.
* Outputs with ``kernel=None`` (analytic) become no task at all: the runner
  evaluates them vectorised in the calling process.
* Kernel outputs are cut into tasks (chunks of projected points).  The chunk size
  comes from the output's cost model (``cost(knobs) * seconds_per_unit`` seconds
  per point, optionally refined by a pilot): a task aims at
  :data:`TARGET_TASK_SECONDS` of work, so dask's per-task overhead (~1-5 ms) and
  the part-file write (~1 ms) stay well under 1 %; it is shrunk to give each
  worker at least :data:`TASKS_PER_WORKER` tasks (load balance, and resume
  granularity after a crash) but never below :data:`MIN_TASK_SECONDS`; and capped
  at :data:`MAX_TASK_SECONDS` so a lost task costs little.  ``[run] chunk_size``
  overrides all of this.
* The fingerprint of an output (:func:`output_fingerprint`) is the sha256 of its
  name, its ``version``, its validated knobs, the method settings it honours, the
  parameters it depends on, the package version and the part format.  Part files
  carry it; a part is reused only when it matches.  The grid is deliberately not
  in it: results are cached per point, so growing a grid reuses every point that
  still exists.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from .. import __version__
from ..scenes.base import Output, get_output
from .spec import StudySpec, canonical

PART_FORMAT = "tumblerstudy-part-1"
TARGET_TASK_SECONDS = 2.0
MIN_TASK_SECONDS = 0.25
MAX_TASK_SECONDS = 20.0
TASKS_PER_WORKER = 4


def default_workers() -> int:
    """Worker processes for the embedded cluster: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def output_method(out: Output, method: dict) -> dict:
    """The method settings ``out`` honours (kind plus its ``method_keys``)."""
    return {"kind": method["kind"], **{k: method[k] for k in out.method_keys if k in method}}


def output_fingerprint(out: Output, knobs: dict, method: dict) -> str:
    blob = json.dumps(canonical({
        "format": PART_FORMAT, "tumblerstudy": __version__, "output": out.name,
        "output_version": out.version, "knobs": knobs, "method": output_method(out, method),
        "depends_on": list(out.depends_on),
    }), sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def study_fingerprint(spec: StudySpec) -> str:
    """sha256 over the outputs' fingerprints and the grid points (identifies a complete result)."""
    h = hashlib.sha256()
    for name, knobs in spec.outputs.items():
        h.update(output_fingerprint(get_output(name), knobs, spec.method).encode())
    for p in spec.params:
        h.update(p.encode())
        h.update(np.ascontiguousarray(spec.points[p], dtype=np.float64).tobytes())
    return h.hexdigest()


@dataclass
class OutputPlan:
    """One requested output: its distinct points and how the full grid maps onto them."""

    output: Output
    knobs: dict
    method: dict
    fingerprint: str
    points: np.ndarray          # (n_unique, len(depends_on)) float64
    inverse: np.ndarray         # (n_grid,) index into points for every grid point
    seconds_per_point: float
    todo: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def name(self):
        return self.output.name

    @property
    def n(self):
        return self.points.shape[0]

    def columns(self, idx) -> dict:
        return {p: np.ascontiguousarray(self.points[idx, k]) for k, p in enumerate(self.output.depends_on)}


@dataclass
class Task:
    output: str
    index: np.ndarray           # indices into OutputPlan.points

    @property
    def size(self):
        return int(self.index.size)


@dataclass
class Plan:
    spec: StudySpec
    outputs: list
    workers: int
    pilot: bool = False

    def output_plan(self, name) -> OutputPlan:
        return next(o for o in self.outputs if o.name == name)

    def chunk_size(self, op: OutputPlan, n_todo: int) -> int:
        if self.spec.chunk_size:
            return self.spec.chunk_size
        spp = max(op.seconds_per_point, 1e-9)
        balance = math.ceil(n_todo / (TASKS_PER_WORKER * self.workers)) if n_todo else 1
        size = min(math.ceil(TARGET_TASK_SECONDS / spp), balance)
        size = max(size, math.ceil(MIN_TASK_SECONDS / spp))
        size = min(size, max(1, math.floor(MAX_TASK_SECONDS / spp)))
        return int(max(1, min(size, max(n_todo, 1))))

    def tasks(self) -> list:
        """Tasks for the kernel outputs' ``todo`` points (set by the runner after loading parts)."""
        out = []
        for op in self.outputs:
            if not op.output.needs_kernel or op.todo.size == 0:
                continue
            cs = self.chunk_size(op, op.todo.size)
            for start in range(0, op.todo.size, cs):
                out.append(Task(op.name, op.todo[start:start + cs]))
        return out

    def estimated_seconds(self, todo_only=False) -> float:
        tot = 0.0
        for op in self.outputs:
            if op.output.needs_kernel:
                n = op.todo.size if todo_only else op.n
                tot += n * op.seconds_per_point
        return tot


def make_plan(spec: StudySpec, workers: int | None = None, *, pilot: bool = False) -> Plan:
    """Plan ``spec``; ``pilot=True`` times a few points of each kernel output in this process."""
    workers = workers or default_workers()
    outputs = []
    for name, knobs in spec.outputs.items():
        out = get_output(name)
        cols = np.column_stack([spec.points[p] for p in out.depends_on]) if out.depends_on \
            else np.zeros((spec.n_points, 0))
        if out.depends_on:
            uniq, inv = np.unique(cols, axis=0, return_inverse=True)
        else:
            uniq, inv = np.zeros((1, 0)), np.zeros(spec.n_points, dtype=np.int64)
        spp = float(out.cost(knobs, spec.method)) * out.seconds_per_unit if out.needs_kernel else 0.0
        op = OutputPlan(out, knobs, output_method(out, spec.method),
                        output_fingerprint(out, knobs, spec.method),
                        np.ascontiguousarray(uniq, dtype=np.float64), np.asarray(inv).ravel(), spp,
                        todo=np.arange(uniq.shape[0]))
        outputs.append(op)
    plan = Plan(spec, outputs, workers, pilot)
    if pilot:
        for op in outputs:
            if op.output.needs_kernel:
                op.seconds_per_point = _pilot(op)
    return plan


def _pilot(op: OutputPlan, max_points: int = 5, budget: float = 2.0) -> float:
    """Mean seconds per point over up to ``max_points`` points spread across the grid.

    The cost of a point can vary by orders of magnitude across a grid (a fixed-point
    search on an empty shell is trivial), so one point is not enough.  One warm-up call
    loads the JIT cache first; timing stops once ``budget`` seconds have been spent.
    """
    n = len(op.points)
    idx = np.unique(np.linspace(0, n - 1, min(max_points, n)).round().astype(np.int64))
    try:
        op.output.run_chunk(op.columns(idx[:1]), op.knobs, op.method)
        times = []
        spent = 0.0
        for i in idx:
            t0 = time.perf_counter()
            op.output.run_chunk(op.columns(np.array([i])), op.knobs, op.method)
            times.append(time.perf_counter() - t0)
            spent += times[-1]
            if spent > budget:
                break
        return float(np.mean(times))
    except Exception:
        return op.seconds_per_point


def describe_plan(plan: Plan) -> str:
    """The text of ``tumblerstudy plan``."""
    spec = plan.spec
    lines = [f"study {spec.name!r} ({spec.label})"]
    if spec.is_product:
        shape = " x ".join(f"{p}[{len(spec.axes[p])}]" for p in spec.params)
        lines.append(f"grid: {spec.n_points} points = {shape}")
    else:
        lines.append(f"grid: {spec.n_points} cases over {', '.join(spec.params)}")
    lines.append(f"method: {json.dumps(spec.method)}")
    lines.append(f"workers: {plan.workers}")
    ntasks = 0
    for op in plan.outputs:
        o = op.output
        cost = o.cost(op.knobs, spec.method)
        if o.needs_kernel:
            cs = plan.chunk_size(op, op.n)
            nt = math.ceil(op.n / cs)
            ntasks += nt
            lines.append(f"output {o.name}: kernel {o.kernel}; {op.n} distinct points over "
                         f"({', '.join(o.depends_on)}); {cost:g} {o.cost_unit}/point; "
                         f"{nt} tasks of <= {cs} points; ~{op.seconds_per_point * 1e3:.3g} ms/point")
        else:
            lines.append(f"output {o.name}: analytic, no kernel, no task; {op.n} distinct points")
    est = plan.estimated_seconds()
    how = "pilot" if plan.pilot else "calibrated model"
    lines.append(f"tasks: {ntasks}; estimated kernel time {est:.3g} s on one core, "
                 f"~{est / plan.workers:.3g} s on {plan.workers} workers ({how})")
    return "\n".join(lines)
