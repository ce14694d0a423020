"""``threads``: a pool of threads in the client process.  The kernels are ``nogil``, so
the threads compute in parallel; no cluster start, no worker imports.  Finished results
wait in this process until the client writes them, so the window of tasks in flight is
bounded by :data:`THREADS_WINDOW_BYTES`.

A GPU study (``device = "cuda"``) runs on one thread: the process has one GPU (numba's current
device), each task is one launch sized to fill it, and a second thread would only queue its
launch behind the first while doubling the device memory in use."""

from __future__ import annotations

from .base import Executor, part_kw, register_executor, task_args, window

#: The thread executor's finished-but-unwritten results live in this process: its window
#: is cut so that they stay below this (at least one task per thread plus one).
THREADS_WINDOW_BYTES = 64 * 2**20


def thread_pool(workers: int):
    """A pool of ``workers`` threads in this process (for callers outside the executor,
    which runs on :class:`~.timeout.DaemonPool`)."""
    from concurrent.futures import ThreadPoolExecutor

    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="tumblerstudy")


def thread_window(task_bytes: int, workers: int) -> int:
    """Tasks in flight on the pool: :func:`~.base.window`, cut to the memory bound."""
    per = max(1, int(task_bytes))
    return int(max(workers + 1, min(window(workers), THREADS_WINDOW_BYTES // per)))


@register_executor
class ThreadsExecutor(Executor):
    name = "threads"
    order = 10
    help = "a thread pool in this process"

    def _workers(self) -> int:
        from ..plan.device import is_gpu

        return 1 if is_gpu(self.ctx.plan) else self.ctx.workers

    def start(self, tasks) -> str:
        if self._workers() == 1 and self.ctx.workers != 1:
            return "thread pool (1 thread in the client process: device cuda, one task at a time)"
        return f"thread pool ({self.ctx.workers} threads in the client process)"

    def stream(self, tasks):
        import time
        from concurrent.futures import FIRST_COMPLETED, wait

        from .timeout import DaemonPool, timeout_message

        plan, compute, workers = self.ctx.plan, self.ctx.compute, self._workers()
        limit = self.ctx.task_timeout
        pool = DaemonPool(workers)
        live = workers
        pending = {}
        it = iter(tasks)
        nwin = thread_window(self.ctx.task_bytes, workers)

        def submit(t):
            pending[pool.submit(lambda: compute(*task_args(plan, t), **part_kw(plan, t)))] = t

        try:
            for t in it:
                submit(t)
                if len(pending) >= nwin:
                    break
            while pending:
                done = list(wait(list(pending), timeout=None if limit is None else
                                 min(1.0, limit), return_when=FIRST_COMPLETED)[0])
                if limit is not None:
                    now = time.monotonic()
                    for f, t0 in list(pool.started.items()):
                        if f in pending and not f.done() and now - t0 > limit:
                            t = pending.pop(f)          # abandoned: its thread is replaced
                            pool.started.pop(f, None)
                            pool.add_worker()
                            live += 1
                            nxt = next(it, None)
                            if nxt is not None:
                                submit(nxt)
                            from .cluster import _failed

                            yield t, _failed(plan, t, timeout_message(limit))
                while done:
                    f = done.pop()
                    if f not in pending:
                        continue
                    t = pending.pop(f)
                    nxt = next(it, None)
                    if nxt is not None:
                        submit(nxt)
                    res = f.result()
                    del f                     # the future would keep its result alive
                    yield t, res
                    del res
        finally:
            for f in pending:
                f.cancel()
            pool.shutdown(live)
