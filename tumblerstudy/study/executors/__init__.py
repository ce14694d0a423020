"""Executors: the ways of running a plan's tasks, behind one contract
(:class:`~.base.Executor`: start, stream results, close) and registered by name.

Built in: ``threads`` (:mod:`.threads`), ``cluster`` (:mod:`.cluster`, dask) and
``inline`` (:mod:`.inline`); :mod:`.task` is the task function they all run.  Adding one
is one module with an :class:`~.base.Executor` subclass decorated with
:func:`~.base.register_executor`: a module of this package is imported (and so
registered) with the package; one of your own is imported with ``--plugin MODULE``
(docs/extending.md, "Worked example 3: adding an executor").
"""

import importlib
import pkgutil

from .base import (AUTO, Executor, RunContext, executor_choices, executor_names, get_executor,
                   in_process_executors, part_kw, register_executor, task_args,
                   unregister_executor, window)
from .task import (cheap_knobs, compute_task, describe_exception, failed_task, warm_outputs,
                   warm_worker)
from .threads import THREADS_WINDOW_BYTES, ThreadsExecutor, thread_pool, thread_window
from .cluster import WORKER_ENV, ClusterExecutor, connect, local_cluster
from .inline import InlineExecutor


def _import_executor_modules():
    """Every other module of this package is an executor too (one file each; it must
    import what it needs, e.g. a GPU library, only when it starts)."""
    for info in pkgutil.iter_modules(__path__):
        if info.name not in ("base", "task") and not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")


_import_executor_modules()

__all__ = ["compute_task", "failed_task", "local_cluster", "thread_pool", "warm_worker",
           "warm_outputs", "cheap_knobs", "connect", "WORKER_ENV", "describe_exception",
           "Executor", "RunContext", "register_executor", "unregister_executor", "get_executor",
           "executor_names", "executor_choices", "in_process_executors", "AUTO", "task_args",
           "part_kw", "window",
           "InlineExecutor", "ThreadsExecutor", "ClusterExecutor", "THREADS_WINDOW_BYTES",
           "thread_window"]
