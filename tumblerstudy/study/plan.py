"""Planning: which outputs need which kernels, on which points, in which tasks, how run.

* **Points.**  Each output is computed once per *distinct* combination of the
  parameters it depends on (its projection of the grid).  For a product grid that
  projection is itself a product of the output's axes, so nothing is enumerated:
  the point with flat index ``i`` is decoded from its index when its task runs
  (:meth:`OutputPlan.columns`), and planning is O(number of axis values), not
  O(grid points).  Only ``[[cases]]`` studies (explicit, small lists) use
  ``np.unique``.
* **Sweeps.**  A knob given as a list (``periods = [100, 200]``) or a ``[method]``
  setting given as a list (``dt = [0.01, 0.02]``) is a *sweep dimension* of the
  output: leading dimensions of its variables, stored as coordinates.  Each task
  lies inside one sweep combination, so the kernel sees scalar knobs.
* **Tasks** are runs of consecutive flat indices.  Their size comes from a cost
  model with a fixed per-task term: a task of ``m`` points costs
  ``TASK_OVERHEAD_SECONDS + m * seconds_per_point`` (dask dispatch, result
  transfer, the client's region write).  A task aims at :data:`TARGET_TASK_SECONDS`,
  is shrunk to give each worker :data:`TASKS_PER_WORKER` tasks but not below the
  size where the fixed term is 2 % of the work (nor below :data:`MIN_TASK_SECONDS`),
  is capped at :data:`MAX_TASK_SECONDS` (a lost task costs little), and is capped by
  memory: the results of a task must fit :data:`MAX_TASK_BYTES` and a quarter of a
  worker's memory.  ``[run] chunk_size`` overrides the time-based size (never the
  memory cap).  ``seconds_per_point`` is the output's calibrated cost model
  (``cost(knobs, method) * seconds_per_unit``); where an output's cost ignores the
  method, the engine applies the method registry's cost factor
  (:data:`tumblerstudy.model.integrators.METHODS`, via :func:`method_factor`).  ``plan``'s pilot refines it.
* **Split points.**  An output that declares ``split_dim`` (Poincare: ``tracer``) and
  whose results of one point exceed :data:`SPLIT_TASK_BYTES` is computed in *parts*:
  equal slices along that dim (:func:`part_layout`; deterministic from the knobs, so
  a resumed run sees the same layout), one task per (point, part).  The archive's
  chunks along the dim divide the part length, so each part writes whole chunks.
* **Executor.**  ``auto`` runs a study whose estimated kernel time is at most
  :data:`AUTO_CLUSTER_SECONDS` on a thread pool in this process (the kernels are
  ``nogil``; no cluster start, no worker import, no per-worker numba cache load)
  and a longer one on an embedded ``LocalCluster``.  ``threads``, ``cluster`` and
  ``inline`` force a choice (``[run] executor`` or ``--executor``).
* **Memory.**  :func:`memory_report` gives the bytes per task, the client's peak
  and the archive size; :func:`check_budget` (the one budget check, run by
  :func:`make_plan` before any pilot) refuses a study whose single point is estimated
  over ``[run] max_task_seconds`` or cannot fit a worker's memory (``[run]
  max_memory_gb``), and, when ``run`` knows the output directory, an archive larger
  than the free disk space.
* The fingerprint of an output (:func:`output_fingerprint`) is the sha256 of its
  name, its ``version``, its validated knobs (with the sweep lists), the method
  settings it honours, the parameters it depends on, the package version and the
  archive format.  The archive records it per output; stored results are reused
  only when it matches.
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
from .spec import DEFAULT_MAX_TASK_SECONDS, StudyError, StudySpec, canonical, tied_dims

ARCHIVE_FORMAT = "tumblerstudy-archive-2"
PART_FORMAT = ARCHIVE_FORMAT        # older name, kept for importers
TARGET_TASK_SECONDS = 2.0
MIN_TASK_SECONDS = 0.25
MAX_TASK_SECONDS = 20.0
TASKS_PER_WORKER = 4
#: Fixed cost of one task (dask dispatch + transfer + the client's region write + sync).
TASK_OVERHEAD_SECONDS = 0.01
#: The same for a task on the thread pool (no dispatch, no transfer: write + fsync).
THREAD_TASK_OVERHEAD_SECONDS = 0.002
#: Largest result of one task (bytes); bounds worker and client memory per task (the
#: client holds the results of a few tasks at a time: 256 MiB let 10^6 small escape_rate
#: points run as 8 tasks of 70 MB and the client peak at ~0.5 GB).  A single point may
#: be bigger; a split output's parts are sized by SPLIT_TASK_BYTES.
MAX_TASK_BYTES = 32 * 2**20
#: Studies estimated at most this many seconds of kernel time (one core) run on threads.
AUTO_CLUSTER_SECONDS = 10.0
#: Memory of the client process that is not study data (interpreter, numpy, xarray, dask).
CLIENT_BASE_BYTES = 250 * 2**20
EXECUTORS = ("auto", "threads", "cluster", "inline")
#: A point of an output with ``split_dim`` whose results exceed this is split into parts
#: of at most about this size (one task each); tests patch it to split tiny points.
SPLIT_TASK_BYTES = 32 * 2**20
#: ``auto`` uses threads only if the results of one task per worker stay below this.
THREADS_MAX_INFLIGHT_BYTES = 128 * 2**20


def default_workers() -> int:
    """Worker processes for the embedded cluster: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def machine_memory() -> int:
    try:
        import psutil

        return int(psutil.virtual_memory().total)
    except Exception:  # pragma: no cover
        return 8 * 2**30


def output_method(out: Output, method: dict) -> dict:
    """The method settings ``out`` honours (kind plus its ``method_keys``)."""
    return {"kind": method["kind"], **{k: method[k] for k in out.method_keys if k in method}}


def method_factor(method: dict, theta: float = math.pi) -> float:
    """Cost of one period under ``method`` relative to the exact map: the method
    registry's ``cost_factor`` (:data:`tumblerstudy.model.integrators.METHODS`, measured
    at eps = 0.15, theta = pi), times ``theta / pi`` for a method that integrates the
    flow in time (no lane kernel: its steps per period grow with the rotation angle)."""
    from ..model.integrators import METHODS as REGISTRY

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
    from .plugins import output_module

    builtin = output_module(out).startswith("tumblerstudy.")
    if (not builtin and method.get("kind", "exact") != "exact"
            and c == float(out.cost(knobs, {"kind": "exact"}))):
        c *= method_factor(method, theta)      # the output's cost model ignores the method
    return c * out.seconds_per_unit


def output_fingerprint(out: Output, knobs: dict, method: dict, sweeps: dict | None = None,
                       ties: dict | None = None) -> str:
    doc = {"format": ARCHIVE_FORMAT, "tumblerstudy": __version__, "output": out.name,
           "output_version": out.version, "knobs": knobs, "method": output_method(out, method),
           "depends_on": list(out.depends_on), "sweeps": sweeps or {}}
    ties = {f: lead for f, lead in (ties or {}).items() if f in out.depends_on}
    if ties:
        doc["ties"] = ties                 # absent when untied: older fingerprints unchanged
    blob = json.dumps(canonical(doc), sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def study_fingerprint(spec: StudySpec) -> str:
    """sha256 over the outputs' fingerprints and the grid (identifies a complete result)."""
    h = hashlib.sha256()
    for name, knobs in spec.outputs.items():
        out = get_output(name)
        h.update(output_fingerprint(out, knobs, spec.method, _sweeps_of(spec, out),
                                    _ties(spec)).encode())
    if spec.is_product:
        for p in spec.axes:
            h.update(p.encode())
            h.update(np.ascontiguousarray(spec.axes[p], dtype=np.float64).tobytes())
        for f, lead in sorted(_ties(spec).items()):
            h.update(f"{f}={lead}".encode())
    else:
        for p in spec.params:
            h.update(p.encode())
            h.update(np.ascontiguousarray(spec.points[p], dtype=np.float64).tobytes())
    return h.hexdigest()


def _ties(spec) -> dict:
    """``{follower: leader}`` of the study's ``[grid]`` ties (see :func:`.spec.grid_ties`)."""
    return dict(spec.extra.get("ties") or {})


def _sweeps_of(spec, out) -> dict:
    """``{dim: (where, values)}`` for ``out``: its swept knobs, then the swept method settings."""
    sw = {}
    for k, vals in (spec.extra.get("knob_sweeps", {}).get(out.name, {}) or {}).items():
        sw[k] = ("knob", list(vals))
    for k, vals in (spec.extra.get("method_sweeps", {}) or {}).items():
        if k in out.method_keys:
            sw[k] = ("method", list(vals))
    return sw


@dataclass
class OutputPlan:
    """One requested output: its point set (sweep dims x parameter projection)."""

    output: Output
    knobs: dict
    method: dict
    fingerprint: str
    sweeps: dict                # {dim: (where, values)}, in order
    param_dims: tuple           # archive dims of the parameter part: depends_on (product) or ("case",)
    param_shape: tuple          # sizes over the projected parameters (product) or (n_unique,)
    axes: dict | None           # product: {param: values}
    points: np.ndarray | None   # cases: (n_unique, len(depends_on))
    inverse: np.ndarray | None  # cases: (n_cases,) index into points
    spp: list                   # seconds per point of each sweep combination
    todo: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    ties: dict = field(default_factory=dict)   # {follower: leader} (product grids)
    parts: int = 1              # parts per point along output.split_dim (1: not split)
    part_len: int = 0           # elements of the split dim per part (the last may be shorter)
    split_chunk: int = 0        # archive chunk length along the split dim (divides part_len)
    part_todo: np.ndarray | None = None    # (n, parts) bool: parts to compute (runner)

    @property
    def split(self) -> bool:
        return self.parts > 1

    @property
    def split_size(self) -> int:
        """Length of the split dim (0 when the output is not split)."""
        return int(self.output.extra_dims(self.knobs)[self.output.split_dim]) if self.split else 0

    def part_bounds(self, k: int) -> tuple:
        """``(a, b)``: the range of the split dim that part ``k`` covers."""
        a = int(k) * self.part_len
        return a, min(a + self.part_len, self.split_size)

    def bytes_per_task(self, knobs=None) -> int:
        """Result bytes of the largest task of one point: the whole point, or one part."""
        if not self.split:
            return self.bytes_per_point(knobs)
        return _part_bytes(self.output, knobs or self.knobs, self.part_len)

    @property
    def name(self):
        return self.output.name

    @property
    def sweep_dims(self) -> tuple:
        return tuple(self.sweeps)

    @property
    def sweep_shape(self) -> tuple:
        return tuple(len(v) for _, v in self.sweeps.values())

    @property
    def shape(self) -> tuple:
        return self.sweep_shape + self.param_shape

    @property
    def n_param(self) -> int:
        return int(math.prod(self.param_shape))

    @property
    def n(self) -> int:
        return int(math.prod(self.shape))

    @property
    def seconds_per_point(self) -> float:
        return float(np.mean(self.spp)) if self.spp else 0.0

    def combo(self, block: int):
        """Knobs and method of sweep block ``block`` (flat index // n_param)."""
        knobs, method = dict(self.knobs), dict(self.method)
        if self.sweeps:
            idx = np.unravel_index(block, self.sweep_shape)
            for (dim, (where, vals)), i in zip(self.sweeps.items(), idx):
                (knobs if where == "knob" else method)[dim] = vals[int(i)]
        return knobs, method

    def combos(self):
        return [self.combo(b) for b in range(int(math.prod(self.sweep_shape)))]

    def columns(self, idx) -> dict:
        """Parameter columns of flat indices ``idx`` (all in one sweep block)."""
        idx = np.asarray(idx, dtype=np.int64) % self.n_param
        deps = self.output.depends_on
        if self.points is not None:
            return {p: np.ascontiguousarray(self.points[idx, k]) for k, p in enumerate(deps)}
        if not deps:
            return {}
        sub = np.unravel_index(idx, self.param_shape)
        cols = {p: np.ascontiguousarray(self.axes[p][s]) for p, s in zip(self.param_dims, sub)}
        return {p: cols[self.ties.get(p, p)] for p in deps}

    def bytes_per_point(self, knobs=None) -> int:
        extra = self.output.extra_dims(knobs or self.knobs)
        return int(sum(np.dtype(v.dtype).itemsize * math.prod(extra[d] for d in v.dims)
                       for v in self.output.variables)) + 16


def _part_bytes(out: Output, knobs: dict, length: int) -> int:
    """Result bytes of a slice of ``length`` elements of ``out.split_dim`` of one point
    (the variables without the dim counted whole: they travel with part 0)."""
    extra = out.extra_dims(knobs)
    tot = 16
    for v in out.variables:
        n = math.prod(length if d == out.split_dim else extra[d] for d in v.dims)
        tot += np.dtype(v.dtype).itemsize * n
    return int(tot)


def part_layout(out: Output, knobs_list) -> tuple:
    """``(parts, part_len, chunk_len)`` of an output over its sweep combinations' knobs.

    ``(1, 0, 0)`` unless ``out`` declares ``split_dim`` and one point's results exceed
    :data:`SPLIT_TASK_BYTES`.  Else the split dim (length ``T``) is cut into ``parts``
    equal slices of ``part_len`` elements (the last may be shorter), each at most about
    :data:`SPLIT_TASK_BYTES`, and ``part_len`` is a multiple of ``chunk_len``, the archive
    chunk length along the dim.  ``chunk_len`` balances the two reading patterns of a
    chunk of :data:`~.archive.CHUNK_BYTES` (``C`` values) over an element's record of
    ``R`` values: one element's record (e.g. a tracer's orbit: ``R / (C / chunk_len)``
    chunks) and one record entry across all elements (e.g. a period of every tracer:
    ``T / chunk_len`` chunks) cost about the same, ``chunk_len ~ sqrt(C T / R)``.
    Depends on the knobs only, so a resumed run finds the same layout."""
    from .archive import CHUNK_BYTES

    if out.split_dim is None or not out.needs_kernel:
        return 1, 0, 0
    T = per = other = 0
    big = (1, 8)                 # (R, itemsize) of the variable with the largest record
    bpp = 0
    for knobs in knobs_list:
        extra = out.extra_dims(knobs)
        T = int(extra[out.split_dim])
        if T <= 1:
            return 1, 0, 0
        p_k = o_k = 0
        for v in out.variables:
            isz = np.dtype(v.dtype).itemsize
            n = math.prod(extra[d] for d in v.dims)
            if out.split_dim in v.dims:
                r = n // T
                p_k += isz * r
                if isz * r > big[0] * big[1]:
                    big = (r, isz)
            else:
                o_k += isz * n
        per, other = max(per, p_k), max(other, o_k)
        bpp = max(bpp, p_k * T + o_k + 16)
    if bpp <= SPLIT_TASK_BYTES or per == 0:
        return 1, 0, 0
    ideal = max(1, (SPLIT_TASK_BYTES - other) // per)
    nparts = math.ceil(T / ideal)
    part_len = math.ceil(T / nparts)
    R, isz = big
    C = max(1, CHUNK_BYTES // isz)
    ct0 = min(max(math.sqrt(C * T / R), C / R), C)
    k = max(1, round(part_len / max(ct0, 1.0)))
    ct = math.ceil(part_len / k)
    part_len = ct * k
    nparts = math.ceil(T / part_len)
    if nparts <= 1:
        return 1, 0, 0
    return int(nparts), int(part_len), int(ct)


@dataclass
class Task:
    output: str
    index: np.ndarray           # flat indices into OutputPlan.shape (one sweep block)
    part: int | None = None     # split outputs: the part of the (single) point

    @property
    def size(self):
        return int(self.index.size)


@dataclass
class Plan:
    spec: StudySpec
    outputs: list
    workers: int
    pilot: bool = False
    executor: str = "auto"
    worker_memory: int = 0

    def output_plan(self, name) -> OutputPlan:
        return next(o for o in self.outputs if o.name == name)

    def memory_cap_points(self, op: OutputPlan) -> int:
        if op.split:
            return 1                  # a task of a split output is one part of one point
        cap = min(MAX_TASK_BYTES, max(self.worker_memory // 4, 1))
        return max(1, cap // max(1, op.bytes_per_point()))

    def task_overhead(self) -> float:
        """The fixed cost of a task under the executor this plan will use."""
        return TASK_OVERHEAD_SECONDS if self.choose_executor(False)[0] == "cluster" \
            else THREAD_TASK_OVERHEAD_SECONDS

    def chunk_size(self, op: OutputPlan, n_todo: int, spp: float | None = None) -> int:
        spp = max(op.seconds_per_point if spp is None else spp, 1e-9)
        mem = self.memory_cap_points(op)
        if self.spec.chunk_size:
            return int(max(1, min(self.spec.chunk_size, mem)))
        balance = math.ceil(n_todo / (TASKS_PER_WORKER * self.workers)) if n_todo else 1
        size = min(math.ceil(TARGET_TASK_SECONDS / spp), balance)
        ov = self.task_overhead()
        floor_ = max(MIN_TASK_SECONDS if ov >= TASK_OVERHEAD_SECONDS else 0.0, 50 * ov) / spp
        size = max(size, math.ceil(floor_))
        size = min(size, max(1, math.floor(MAX_TASK_SECONDS / spp)), mem)
        size = int(max(1, min(size, max(n_todo, 1))))
        if n_todo:
            size = math.ceil(n_todo / math.ceil(n_todo / size))     # equal tasks, same count
        return int(size)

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
        inflight = self.workers * memory_report_task(self)
        if inflight > THREADS_MAX_INFLIGHT_BYTES:
            return "cluster", (f"{self.workers} tasks in flight would hold ~{_fmt_bytes(inflight)} "
                               "in this process: an embedded LocalCluster keeps results on the "
                               "workers until the client writes them")
        if est <= AUTO_CLUSTER_SECONDS:
            return "threads", (f"estimated kernel time {est:.3g} s <= {AUTO_CLUSTER_SECONDS:g} s: a "
                               f"thread pool of {self.workers} in this process costs less than "
                               "starting a cluster (~3-5 s)")
        return "cluster", (f"estimated kernel time {est:.3g} s > {AUTO_CLUSTER_SECONDS:g} s: an "
                           f"embedded LocalCluster of {self.workers} processes")


def make_plan(spec: StudySpec, workers: int | None = None, *, pilot: bool = False,
              executor: str | None = None, worker_memory: int | None = None,
              probe: bool = False) -> Plan:
    """Plan ``spec``; ``pilot=True`` times a few points of each kernel output in this process;
    ``probe=True`` (``run`` uses it) measures the per-point cost of studies of many cheap
    points (:func:`_probe`), where the kernel-work model misses the per-point overhead."""
    workers = workers or default_workers()
    executor = executor or spec.extra.get("executor") or "auto"
    if executor not in EXECUTORS:
        raise StudyError(spec.label, "executor", f"got {executor!r}; allowed: {', '.join(EXECUTORS)}")
    outputs = []
    ties = _ties(spec) if spec.is_product else {}
    theta = max_theta(spec)
    for name, knobs in spec.outputs.items():
        out = get_output(name)
        sweeps = _sweeps_of(spec, out)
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
        op.spp = [seconds_per_point(out, k, {**spec.method, **m}, theta) for k, m in op.combos()]
        op.parts, op.part_len, op.split_chunk = part_layout(out, [k for k, _ in op.combos()])
        op.todo = np.arange(op.n, dtype=np.int64)
        outputs.append(op)
    wm = worker_memory or machine_memory() // max(1, workers)
    plan = Plan(spec, outputs, workers, pilot, executor, wm)
    check_budget(plan)              # before the pilot: a point too big is never started
    if pilot:
        for op in outputs:
            if op.output.needs_kernel:
                op.spp = _pilot(op)
    elif probe:
        for op in outputs:
            if op.output.needs_kernel:
                op.spp = _probe(op)
    return plan


#: A study of at least this many points per sweep block whose model says < PROBE_BELOW_SECONDS
#: per point gets its per-point cost measured on a block of points (see :func:`_probe`).
PROBE_MIN_POINTS = 10_000
PROBE_BELOW_SECONDS = 1e-3
PROBE_BLOCK = 64


def _probe(op: OutputPlan) -> list:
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


def _pilot(op: OutputPlan, max_points: int = 5, budget: float = 2.0) -> list:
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


def memory_report_task(plan: Plan) -> int:
    """Bytes of the largest task result (time-based chunking, before the executor is known)."""
    task = 0
    for op in plan.outputs:
        if op.output.needs_kernel and op.split:
            task = max(task, op.bytes_per_task())
        elif op.output.needs_kernel:
            bpp = op.bytes_per_point()
            cap = plan.memory_cap_points(op)
            for spp in op.spp:
                size = min(cap, max(1, math.ceil(TARGET_TASK_SECONDS / max(spp, 1e-9))), op.n_param)
                task = max(task, bpp * size)
    return task


def memory_report(plan: Plan) -> dict:
    """Bytes: ``task`` (largest task result: a part of a point for a split output),
    ``client_peak`` (estimate), ``archive`` (uncompressed size of the data variables),
    ``point`` (largest single point), ``cache`` (the HDF5 chunk caches of the work file)."""
    from .archive import CHUNK_CACHE_BYTES

    task = point = archive = cache = 0
    for op in plan.outputs:
        bpp = op.bytes_per_point()
        point = max(point, bpp)
        if op.output.needs_kernel and op.split:
            task = max(task, max(op.bytes_per_task(k) for k, _ in op.combos()))
        elif op.output.needs_kernel:
            for spp in op.spp:
                task = max(task, bpp * plan.chunk_size(op, op.n, spp))
        archive += bpp * op.n
        extra = op.output.extra_dims(op.knobs)
        for v in op.output.variables:       # each variable's cache fills up to its limit
            size = np.dtype(v.dtype).itemsize * op.n * math.prod(extra[d] for d in v.dims)
            cache += min(size, CHUNK_CACHE_BYTES)
    spec = plan.spec
    coords = (sum(len(a) for a in spec.axes.values()) if spec.is_product else spec.n_points) * 8
    points = 0 if spec.is_product else spec.n_points * len(spec.params) * 8   # [[cases]] columns
    status = sum(op.n * 2 for op in plan.outputs)      # status + error code per point, read once
    client = CLIENT_BASE_BYTES + coords + points + status + 3 * task + cache
    return {"task": int(task), "client_peak": int(client), "archive": int(archive),
            "point": int(point), "cache": int(cache), "worker_memory": int(plan.worker_memory)}


def check_budget(plan: Plan, output_dir=None):
    """The one validation-time budget check (one-line :class:`StudyError`, exit 2):

    * **time**: the smallest task (one grid point, or one part of a point of a split
      output) of every output x sweep combination must be estimated at most ``[run]
      max_task_seconds`` (default
      :data:`~.spec.DEFAULT_MAX_TASK_SECONDS`); the estimate is the output's cost model
      times the method registry's cost factor (:func:`method_factor`);
    * **memory**: one task of one point (result + transfer copy + kernel scratch, ``3 x``
      its result bytes; a split output's part, which is at most about
      :data:`SPLIT_TASK_BYTES` or one element of the split dim) must fit a worker: this machine's memory over the workers, or ``[run]
      max_memory_gb`` where given (workers of a cluster may have more);
    * **disk** (``output_dir`` given, i.e. by ``run``): the archive, at its uncompressed
      size, must fit the free space of the disk it is written to (else ``OSError``
      ENOSPC: an environment fault, exit 1, with the estimate in the message).  (Results stream to
      the archive as tasks finish, so the client never holds them all: there is no
      total-memory limit any more.)
    """
    spec = plan.spec
    label = spec.label
    max_s = float(spec.extra.get("max_task_seconds") or DEFAULT_MAX_TASK_SECONDS)
    gb = spec.extra.get("max_memory_gb")
    mem = float(gb) * 2**30 if gb else float(plan.worker_memory)
    where = ("the limit set by [run] max_memory_gb" if gb else
             f"a worker's share of this machine ({plan.workers} workers); raise [run] max_memory_gb "
             "for bigger workers")
    for op in plan.outputs:
        for b, (knobs, method) in enumerate(op.combos()):
            spp = op.spp[b] if b < len(op.spp) else 0.0
            what = "one grid point"
            if op.split:
                spp *= op.part_len / float(op.split_size)
                what = (f"one part of a grid point ({op.part_len} of its {op.split_size} "
                        f"{op.output.split_dim} values)")
            if spp > max_s:
                m = {**spec.method, **method}
                cost = float(op.output.cost(knobs, m))
                how = f"{cost:.3g} {op.output.cost_unit}"
                if m.get("kind", "exact") != "exact" and cost == float(op.output.cost(knobs, {"kind": "exact"})):
                    how += f" x method factor {method_factor(m, max_theta(spec)):.3g}"
                if op.split:
                    how += f" x {op.part_len}/{op.split_size}"
                raise StudyError(label, f"outputs.{op.name}",
                                 f"{what} is estimated at {spp:.3g} s ({how}), "
                                 f"over the limit of {max_s:g} s per task; reduce the knobs or "
                                 "raise [run] max_task_seconds")
            need = 3 * op.bytes_per_task(knobs)      # result + transfer copy + kernel scratch
            if need > mem:
                what = (f"one part of a point ({op.part_len} of its {op.split_size} "
                        f"{op.output.split_dim} values)" if op.split else "one point")
                raise StudyError(label, f"outputs.{op.name}",
                                 f"{what} needs ~{_fmt_bytes(need)} of memory, over "
                                 f"{_fmt_bytes(mem)} ({where}); reduce the knobs "
                                 "(e.g. tracers, periods or every)")
    if output_dir is not None:
        import shutil

        size = memory_report(plan)["archive"]
        try:
            free = shutil.disk_usage(output_dir).free
        except OSError:
            return
        if size > free:              # an environment fault (exit 1), like a disk full later
            import errno

            raise OSError(errno.ENOSPC, f"the archive of {os.path.basename(label)} needs up to "
                          f"~{_fmt_bytes(size)} before compression but only {_fmt_bytes(free)} "
                          "are free there (write elsewhere with -o or shrink the grid or knobs)",
                          output_dir)


#: older name of :func:`check_budget`
check_fits = check_budget


def _fmt_bytes(n) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024.0
    return f"{n:.3g} PiB"  # pragma: no cover


def describe_plan(plan: Plan) -> str:
    """The text of ``tumblerstudy plan``."""
    spec = plan.spec
    lines = [f"study {spec.name!r} ({spec.label})"]
    if spec.is_product:
        shape = " x ".join(f"{p}[{len(spec.axes[p])}]" for p in spec.axes)
        ties = "".join(f"; {f} follows {lead}" for f, lead in _ties(spec).items())
        lines.append(f"grid: {spec.n_points} points = {shape}{ties}")
    else:
        lines.append(f"grid: {spec.n_points} cases over {', '.join(spec.params)}")
    lines.append(f"method: {json.dumps(spec.method)}")
    sw = [f"method.{k} = {v}" for k, v in spec.extra.get("method_sweeps", {}).items()]
    sw += [f"outputs.{o}.{k} = {v}" for o, d in spec.extra.get("knob_sweeps", {}).items()
           for k, v in d.items()]
    if sw:
        lines.append("sweeps (dimensions of the archive): " + "; ".join(sw))
    lines.append(f"workers: {plan.workers}")
    for op in plan.outputs:
        o = op.output
        cost = o.cost(op.knobs, spec.method)
        sw = "".join(f" x {d}[{len(v)}]" for d, (_, v) in op.sweeps.items())
        if o.needs_kernel and op.split:
            lines.append(f"output {o.name}: kernel {o.kernel}; {op.n_param} distinct points over "
                         f"({', '.join(o.depends_on)}){sw}; {cost:g} {o.cost_unit}/point; "
                         f"each point split along {o.split_dim} into {op.parts} parts of <= "
                         f"{op.part_len} ({_fmt_bytes(op.bytes_per_task())} of results each, point "
                         f"{_fmt_bytes(op.bytes_per_point())}); tasks of one part; "
                         f"~{op.seconds_per_point * 1e3:.3g} ms/point")
        elif o.needs_kernel:
            cs = plan.chunk_size(op, op.n)
            lines.append(f"output {o.name}: kernel {o.kernel}; {op.n_param} distinct points over "
                         f"({', '.join(o.depends_on)}){sw}; {cost:g} {o.cost_unit}/point; "
                         f"tasks of <= {cs} points; ~{op.seconds_per_point * 1e3:.3g} ms/point")
        else:
            lines.append(f"output {o.name}: analytic, no kernel, no task; {op.n} distinct points")
    est = plan.estimated_seconds()
    how = "pilot" if plan.pilot else "calibrated model"
    lines.append(f"tasks: {plan.n_tasks()}; estimated kernel time {est:.3g} s on one core, "
                 f"~{est / plan.workers:.3g} s on {plan.workers} workers ({how})")
    ex, why = plan.choose_executor(todo_only=False)
    lines.append(f"executor: {ex} ({why})")
    m = memory_report(plan)
    lines.append(f"memory: {_fmt_bytes(m['task'])} per task (worker has {_fmt_bytes(m['worker_memory'])}); "
                 f"client peak ~{_fmt_bytes(m['client_peak'])} (of which HDF5 chunk caches "
                 f"{_fmt_bytes(m['cache'])}); archive <= {_fmt_bytes(m['archive'])} "
                 "before compression")
    return "\n".join(lines)


__all__ = ["make_plan", "describe_plan", "memory_report", "check_budget", "check_fits", "Plan", "OutputPlan", "Task",
           "part_layout", "SPLIT_TASK_BYTES",
           "output_fingerprint", "study_fingerprint", "default_workers", "EXECUTORS"]
