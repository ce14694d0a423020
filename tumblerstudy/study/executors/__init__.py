"""Executors: the ways of running a plan's tasks, behind one contract
(:class:`~.base.Executor`: start, stream results, close) and registered by name.

Built in: ``inline`` (:mod:`.inline`), ``threads`` (:mod:`.threads`) and ``cluster``
(:mod:`.cluster`, dask); :mod:`.task` is the task function they all run.  Adding one
is one module with an :class:`~.base.Executor` subclass decorated with
:func:`~.base.register_executor` (docs/extending.md, "Adding an executor").
"""

from .base import (AUTO, Executor, RunContext, executor_choices, executor_names, get_executor,
                   part_kw, register_executor, task_args, unregister_executor, window)
from .task import (cheap_knobs, compute_task, describe_exception, failed_task, warm_outputs,
                   warm_worker)
# registration order is the order of the choices: auto, threads, cluster, inline
from .threads import THREADS_WINDOW_BYTES, ThreadsExecutor, thread_pool, thread_window
from .cluster import WORKER_ENV, ClusterExecutor, connect, local_cluster
from .inline import InlineExecutor

__all__ = ["compute_task", "failed_task", "local_cluster", "thread_pool", "warm_worker",
           "warm_outputs", "cheap_knobs", "connect", "WORKER_ENV", "describe_exception",
           "Executor", "RunContext", "register_executor", "unregister_executor", "get_executor",
           "executor_names", "executor_choices", "AUTO", "task_args", "part_kw", "window",
           "InlineExecutor", "ThreadsExecutor", "ClusterExecutor", "THREADS_WINDOW_BYTES",
           "thread_window"]
