"""``[run] task_timeout``: a task running longer than this has its points marked failed.

What can and cannot be stopped
    A numba kernel (or any plugin code) cannot be interrupted from outside its thread.
    ``threads``: the points of a task over the limit are marked failed at once and the
    run goes on; its thread is abandoned (the pool's threads are daemon threads, so the
    command still ends; the abandoned thread keeps a CPU busy until then).
    ``cluster``: the task's future is cancelled and its points are marked failed; dask
    cannot stop a task already running on a worker either, so that worker thread stays
    busy until the cluster is closed (an embedded cluster is, at the end of the run).
    The cluster's clock for a task starts when it is among the oldest ``workers``
    tasks in flight (dask runs them in order), so a task waiting for a free worker is
    not counted as running.  ``inline``: no limit (the task runs in this thread).
"""

from __future__ import annotations

import queue
import threading
from concurrent.futures import Future


def timeout_message(seconds: float) -> str:
    return (f"the task ran over [run] task_timeout = {seconds:g} s and was abandoned (a kernel "
            "cannot be interrupted); raise task_timeout or make the task smaller")


class DaemonPool:
    """A minimal thread pool of daemon threads: an abandoned task never blocks the
    interpreter's exit (``concurrent.futures.ThreadPoolExecutor`` joins its threads)."""

    def __init__(self, workers: int, name="tumblerstudy"):
        self._q = queue.SimpleQueue()
        self._name = name
        self._n = 0
        self.started = {}            # future -> time.monotonic() when it began running
        for _ in range(workers):
            self.add_worker()

    def add_worker(self):
        self._n += 1
        threading.Thread(target=self._work, name=f"{self._name}_{self._n}", daemon=True).start()

    def _work(self):
        import time

        while True:
            item = self._q.get()
            if item is None:
                return
            fut, fn = item
            if not fut.set_running_or_notify_cancel():
                continue
            self.started[fut] = time.monotonic()
            try:
                res = fn()
            except BaseException as exc:  # noqa: BLE001 - handed to the future
                fut.set_exception(exc)
            else:
                fut.set_result(res)
            finally:
                self.started.pop(fut, None)

    def submit(self, fn) -> Future:
        fut = Future()
        self._q.put((fut, fn))
        return fut

    def shutdown(self, workers: int):
        for _ in range(workers):
            self._q.put(None)
