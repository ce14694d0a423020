"""The executor contract and its registry.

An executor runs a plan's tasks and hands their results back as they finish; the
runner writes each one into the work file.  One class per way of running, registered by
name (:func:`register_executor`); ``plan``, the study file's ``[run] executor``, the
``--executor`` option and ``run_study`` all read the names from here.

Contract (:class:`Executor`): ``Executor(ctx)`` with a :class:`RunContext`;
:meth:`~Executor.start` prepares (a pool, a cluster, warmed workers) and returns the text
the archive records as ``scheduler``; :meth:`~Executor.stream` yields ``(task, result)``
as tasks finish, ``result`` the dict of :func:`~.task.compute_task` (a task that cannot
run at all is a :func:`~.task.failed_task`, never an exception); :meth:`~Executor.close`
frees what ``start`` made.  The runner closes the stream and calls ``close`` on every
exit (Ctrl-C included).  Each executor calls ``ctx.compute`` for a task, with
:func:`task_args` and :func:`part_kw`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

#: The choice that lets the plan pick an executor (``Plan.choose_executor``).
AUTO = "auto"


@dataclass
class RunContext:
    """What an executor gets: the plan, the worker count, the task function and the
    caller's dask settings."""

    plan: object
    workers: int
    #: the task function (:func:`~.task.compute_task`; the runner passes its own name, so
    #: a test that replaces ``runner.compute_task`` reaches every executor)
    compute: Callable
    label: str = ""
    client: object = None           # a distributed.Client given by the caller (not closed)
    scheduler: str | None = None    # the address of a dask scheduler to connect to
    connect_timeout: float = 10.0
    quiet: bool | None = None
    task_bytes: int = 0             # result bytes of the largest task (bounds in-process windows)
    task_timeout: float | None = None   # [run] task_timeout (seconds), see .timeout


class Executor:
    """One way of running tasks; see the module docstring for the contract."""

    #: the registry name (``[run] executor``, ``--executor``)
    name: str = ""
    #: one line for ``--help`` and the docs
    help: str = ""
    #: fixed cost of one task under this executor (dispatch, transfer, the client's region
    #: write and sync): the plan's cost model sizes tasks so it stays small
    task_overhead_seconds: float = 0.002
    #: position among the choices (``auto`` first, then by ``order``, then by name)
    order: int = 100
    #: whether it computes in the client process (then it is also a ``client=NAME`` of
    #: ``run_study``, and refuses ``--scheduler``)
    in_process: bool = True

    def __init__(self, ctx: RunContext):
        self.ctx = ctx

    def start(self, tasks) -> str:
        """Prepare to run ``tasks``; returns the description recorded as ``scheduler``."""
        return self.name

    def stream(self, tasks):
        """Yield ``(task, result)`` for every task in ``tasks``, as they finish."""
        raise NotImplementedError

    def close(self):
        """Free what :meth:`start` made (called once, also after a failure)."""


_REGISTRY: dict[str, type] = {}


def register_executor(cls: type, *, replace: bool = False) -> type:
    """Register an :class:`Executor` subclass under ``cls.name`` (usable as a decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Executor)):
        raise TypeError(f"{cls!r} is not an Executor subclass")
    if not cls.name or not cls.name.isidentifier() or cls.name == AUTO:
        raise ValueError(f"executor name {cls.name!r} must be an identifier other than {AUTO!r}")
    if cls.name in _REGISTRY and not replace and _REGISTRY[cls.name] is not cls:
        raise ValueError(f"an executor named {cls.name!r} is already registered")
    _REGISTRY[cls.name] = cls
    return cls


def unregister_executor(name: str) -> None:
    _REGISTRY.pop(name, None)


def get_executor(name: str) -> type:
    """The executor class registered as ``name`` (``KeyError`` if none)."""
    return _REGISTRY[name]


def executor_names() -> tuple:
    """The registered executors, by ``order`` then name."""
    return tuple(sorted(_REGISTRY, key=lambda n: (_REGISTRY[n].order, n)))


def executor_choices() -> tuple:
    """What ``[run] executor`` and ``--executor`` accept: ``auto`` and every executor."""
    return (AUTO,) + executor_names()


def in_process_executors() -> tuple:
    """The registered executors that compute in the client process."""
    return tuple(n for n in executor_names() if _REGISTRY[n].in_process)


def window(workers: int) -> int:
    """Tasks in flight at once for ``workers`` workers (the client holds their results)."""
    return max(8, 3 * workers)


def task_args(plan, t) -> tuple:
    """``(output, columns, knobs, method)``: the positional arguments of the task function."""
    op = plan.output_plan(t.output)
    knobs, method = op.combo(int(t.index[0] // max(op.n_param, 1)))
    return op.name, op.columns(t.index), knobs, method


def part_kw(plan, t) -> dict:
    """The task function's keyword for a part of a split point (``{}`` otherwise: plugin
    outputs of the plain contract see the call they always saw)."""
    if t.part is None:
        return {}
    return {"part": plan.output_plan(t.output).part_bounds(t.part)}
