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

Modules: :mod:`.tasks` (point sets, parts, tasks), :mod:`.cost` (the cost model, task
size, pilot and probe), :mod:`.budget` (memory and the budget check), :mod:`.planner`
(:class:`Plan`, :func:`make_plan`, :func:`describe_plan`); the fingerprints are in
:mod:`tumblerstudy.study.fingerprint`.
"""

from ..fingerprint import ARCHIVE_FORMAT, output_fingerprint, output_method, study_fingerprint
from .budget import (CLIENT_BASE_BYTES, MAX_TASK_BYTES, check_budget, fmt_bytes, machine_memory,
                     memory_cap_points, memory_report, memory_report_task)
from .cost import (MAX_TASK_SECONDS, MIN_TASK_SECONDS, TARGET_TASK_SECONDS, TASK_OVERHEAD_SECONDS,
                   TASKS_PER_WORKER, THREAD_TASK_OVERHEAD_SECONDS, max_theta, method_factor,
                   pilot_seconds, probe_seconds, seconds_per_point, task_size)
from .planner import (AUTO_CLUSTER_SECONDS, THREADS_MAX_INFLIGHT_BYTES, Plan, default_workers,
                      describe_plan, make_plan)
from .tasks import SPLIT_TASK_BYTES, OutputPlan, Task, part_bytes, part_layout

__all__ = ["make_plan", "describe_plan", "memory_report", "check_budget", "Plan", "OutputPlan",
           "Task", "part_layout", "SPLIT_TASK_BYTES", "output_fingerprint", "study_fingerprint",
           "default_workers", "ARCHIVE_FORMAT", "output_method", "method_factor",
           "seconds_per_point", "max_theta", "memory_report_task", "AUTO_CLUSTER_SECONDS"]
