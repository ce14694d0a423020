"""``inline``: the tasks one after another in the calling thread (no pool, no dask);
for debugging and for tests that count kernel calls."""

from __future__ import annotations

from .base import Executor, part_kw, register_executor, task_args


@register_executor
class InlineExecutor(Executor):
    name = "inline"
    order = 30
    help = "serial, in this thread"

    def start(self, tasks) -> str:
        return "inline (serial, in the client process)"

    def stream(self, tasks):
        plan, compute = self.ctx.plan, self.ctx.compute
        for t in tasks:
            yield t, compute(*task_args(plan, t), **part_kw(plan, t))
