"""``cluster``: the tasks on dask -- an embedded ``LocalCluster`` of worker processes,
an existing scheduler (``--scheduler ADDRESS``) or a ``distributed.Client`` the caller
gives.  The workers need not share the client's filesystem: tasks return plain arrays.

* :func:`local_cluster` starts worker *processes*, one thread each, with
  ``NUMBA_NUM_THREADS=1`` (serial kernels; one level of parallelism at a time -- see
  DESIGN.md).
* :func:`connect` reaches an existing scheduler.
* Dask is imported only when this executor starts.
* A GPU study (``device = "cuda"``): every task is submitted with ``resources={"GPU": 1}``,
  so it runs only on workers started with ``--resources GPU=1`` (one per GPU: ``dask
  worker ... --nthreads 1 --resources GPU=1`` or dask-cuda's ``LocalCUDACluster(...,
  resources={"GPU": 1})``, docs/gpu.md); before the first task the workers are asked whether
  their GPU is usable (the client may have none).  The embedded cluster of a GPU study is one
  worker holding this machine's GPU.
"""

from __future__ import annotations

import logging

from ..errors import StudyError
from .base import Executor, part_kw, register_executor, task_args, window
from .task import describe_exception, failed_task, warm_outputs

log = logging.getLogger("tumblerstudy.study")

WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1"}


def local_cluster(workers: int, gpu: bool = False):
    """Start an embedded ``LocalCluster`` (processes, one thread each) and a client for it.

    The workers import the package while the client plans (``preload``); their numba
    kernels load from the shared ``__pycache__`` (``cache=True``), never compiled per
    worker once any process has compiled them.
    """
    from distributed import Client, LocalCluster

    import signal
    import threading

    # WORKER_ENV reaches the workers through LocalCluster(env=...).  The client's own
    # environment is left alone: setting NUMBA_NUM_THREADS here made numba's next compile
    # in this process fail ("cannot set NUMBA_NUM_THREADS ... once the threads have been
    # launched") once distributed restored the environment after spawning.
    # Ctrl-C in a terminal reaches the whole process group; only the client should react
    # to it (one line, parts kept), not every worker with its own traceback.  Workers
    # start with SIGINT ignored (a disposition that survives exec), so SIGINT is ignored
    # here while the cluster starts (a Ctrl-C in those seconds is lost; press it again).
    # SIGTERM during start-up is deferred and acted on once the start has finished or
    # failed, instead of tearing distributed apart halfway (which prints tracebacks).
    main = threading.current_thread() is threading.main_thread()
    pending = []
    old_int = old_term = None
    if main:
        old_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
        old_term = signal.signal(signal.SIGTERM, lambda signum, frame: pending.append(signum))

    def _restore():
        if main:
            signal.signal(signal.SIGTERM, old_term)
            signal.signal(signal.SIGINT, old_int)

    extra = {"resources": {"GPU": 1}} if gpu else {}
    if gpu:
        workers = 1           # this machine's GPU; several GPUs: LocalCUDACluster (docs/gpu.md)
    try:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, **extra,
                               dashboard_address="127.0.0.1:0", host="127.0.0.1", env=dict(WORKER_ENV),
                               silence_logs=40, worker_class="distributed.Nanny",
                               preload=["tumblerstudy.study._preload"])
        client = Client(cluster)
    except BaseException:
        _restore()
        if pending:
            signal.raise_signal(signal.SIGTERM)  # the caller's handler decides (CLI: exit 143)
        raise
    _restore()
    if pending:
        try:
            signal.raise_signal(signal.SIGTERM)
        except BaseException:
            client.close()
            cluster.close()
            raise
    return client, cluster


def connect(address: str, label: str, timeout: float = 10.0):
    """A client of the scheduler at ``address``; :class:`StudyError` (key ``--scheduler``) if unreachable."""
    import threading

    from distributed import Client

    # The handshake runs in a thread with a hard bound: a TCP listener that is not a
    # dask scheduler (an HTTP server, a black hole) accepts and then never answers,
    # and the client's own timeout does not cover that wait.
    box = {}

    def _try():
        try:
            box["client"] = Client(address, timeout=timeout)
        except BaseException as exc:  # noqa: BLE001 - reported below
            box["error"] = exc

    th = threading.Thread(target=_try, name="tumblerstudy-connect", daemon=True)
    th.start()
    th.join(timeout + 2.0)
    if th.is_alive() or "client" not in box:
        why = ("no dask scheduler answered" if th.is_alive()
               else describe_exception(box.get("error", "")) + "; is a dask scheduler listening there?")
        raise StudyError(label, "--scheduler", f"cannot connect to {address!r} within {timeout:g} s "
                         f"({why})")
    return box["client"]


@register_executor
class ClusterExecutor(Executor):
    name = "cluster"
    order = 20
    help = "dask: an embedded LocalCluster, or --scheduler"
    task_overhead_seconds = 0.01        # dask dispatch + transfer + the client's write + sync
    in_process = False

    def __init__(self, ctx):
        super().__init__(ctx)
        self.client = ctx.client
        self._own_client = self._own_cluster = None

    def start(self, tasks) -> str:
        """Connect (or start the embedded cluster) and warm every worker's kernels."""
        from .. import guard

        ctx = self.ctx
        if self.client is None:
            if ctx.scheduler:
                self._own_client = self.client = connect(ctx.scheduler, ctx.label,
                                                         ctx.connect_timeout)
                desc = f"dask scheduler {ctx.scheduler}"
            else:
                self._own_client, self._own_cluster = local_cluster(ctx.workers, gpu=self._gpu)
                self.client = self._own_client
                n = 1 if self._gpu else ctx.workers
                desc = f"embedded LocalCluster ({n} worker processes, 1 thread each)"
                guard.announce_dashboard(self.client, ctx.quiet)
        else:
            desc = f"dask client {getattr(self.client, 'scheduler', None) and self.client.scheduler.address}"
        if self._gpu:
            self._check_gpu_workers()
        self._warm(tasks)
        return desc

    @property
    def _gpu(self) -> bool:
        from ..plan.device import is_gpu

        return is_gpu(self.ctx.plan)

    def _gpu_workers(self) -> list:
        info = self.client.scheduler_info().get("workers", {})
        return [a for a, w in info.items() if (w.get("resources") or {}).get("GPU", 0) >= 1]

    def _check_gpu_workers(self):
        """A GPU study needs a worker that advertises ``GPU`` and can use it: else the tasks
        would wait for ever (one line naming ``method.device``)."""
        from .task import device_status

        label, key = self.ctx.label, "method.device"
        gpus = self._gpu_workers()
        if not gpus:
            raise StudyError(label, key, "no dask worker advertises a GPU; start one per GPU with "
                             "'dask worker ADDRESS --nthreads 1 --resources GPU=1' (or dask-cuda's "
                             "LocalCUDACluster(resources={'GPU': 1}))")
        res = self.client.run(device_status, "cuda", workers=gpus)
        bad = {a: why for a, why in res.items() if why}
        if len(bad) == len(res):
            a, why = next(iter(bad.items()))
            raise StudyError(label, key, f"no GPU worker can use its GPU (worker {a}: {why})")
        for a, why in bad.items():
            log.warning("worker %s advertises a GPU it cannot use: %s", a, why)

    def close(self):
        if self._own_client is not None:
            self._own_client.close()
        if self._own_cluster is not None:
            self._own_cluster.close()

    def _warm(self, tasks):
        """Warm every worker's kernels (one cheap point per output) before the tasks; an
        output that a worker cannot find fails the run here, loudly, with its name."""
        from ..plugins import worker_payload

        plan = self.ctx.plan
        items, seen = [], set()
        for t in tasks:
            if t.output in seen:
                continue
            seen.add(t.output)
            name, cols, knobs, method = task_args(plan, type(t)(t.output, t.index[:1]))
            items.append((name, cols, knobs, method, worker_payload([name])))
        try:
            res = self.client.run(warm_outputs, items, **({"workers": self._gpu_workers()}
                                                          if self._gpu else {}))
        except Exception as exc:  # a worker died while warming: the tasks will be retried anyway
            log.warning("warming the workers failed: %s", describe_exception(exc))
            return
        for addr, r in res.items():
            if r["missing"]:
                name, why = r["missing"][0]
                raise StudyError(self.ctx.label, f"outputs.{name}", why)
            log.info("worker %s warmed in %.2f s", addr, r["seconds"])

    def stream(self, tasks):
        """Tasks on dask, at most a window in flight; a task that cannot run at all (its
        workers keep dying) is stored as failed.  A worker lost mid-task is handled by
        dask: the task is recomputed on another worker."""
        from distributed import as_completed

        from ..plugins import OutputUnavailable, worker_payload

        client, plan, compute = self.client, self.ctx.plan, self.ctx.compute
        nwin = window(max(self.ctx.workers, len(client.scheduler_info().get("workers", {})) or 1))
        futs = {}
        it = iter(tasks)
        payloads = {}
        resources = {"resources": {"GPU": 1}} if self._gpu else {}

        def submit(t):
            f = client.submit(compute, *task_args(plan, t),
                              payloads.setdefault(t.output, worker_payload([t.output])), pure=False,
                              **resources, **part_kw(plan, t))
            futs[f] = t
            return f

        first = [submit(t) for _, t in zip(range(nwin), it)]   # range first: zip must not eat a task
        limit = self.ctx.task_timeout
        ac = as_completed(first) if limit is None else _Deadlines(futs, limit, self.ctx.workers)
        try:
            for f in ac:
                t = futs.pop(f)
                nxt = next(it, None)
                if nxt is not None:
                    ac.add(submit(nxt))
                if getattr(f, "overdue", False):
                    f.cancel()
                    from .timeout import timeout_message

                    yield t, _failed(plan, t, timeout_message(limit))
                    continue
                try:
                    res = f.result()
                except OutputUnavailable as exc:
                    raise StudyError(plan.spec.label, f"outputs.{t.output}", str(exc)) from None
                except Exception as exc:
                    res = _failed(plan, t, describe_exception(exc))
                f.release()
                yield t, res
                del res
        finally:
            for f in list(futs):
                f.cancel()


class _Overdue:
    """A future past ``[run] task_timeout`` (see :mod:`.timeout`), as yielded by
    :class:`_Deadlines`; hashes like the future it wraps."""

    overdue = True

    def __init__(self, f):
        self.f = f

    def __hash__(self):
        return hash(self.f)

    def __eq__(self, other):
        return other is self.f or (isinstance(other, _Overdue) and other.f is self.f)

    def cancel(self):
        self.f.cancel()


class _Deadlines:
    """``as_completed`` with a per-task time limit: yields finished futures, and an
    :class:`_Overdue` for a task running longer than ``limit``.  A task's clock starts
    when it is among the oldest ``workers`` unfinished tasks (dask runs them in order)."""

    def __init__(self, futs, limit, workers):
        self.futs, self.limit, self.workers = futs, float(limit), max(1, int(workers))
        self.order = list(futs)
        self.clock = {}

    def add(self, f):
        self.order.append(f)

    def __iter__(self):
        import time

        while self.order:
            now = time.monotonic()
            for f in self.order[:self.workers]:
                self.clock.setdefault(f, now)
            for f in list(self.order):
                if f.done():
                    self.order.remove(f)
                    self.clock.pop(f, None)
                    yield f
                    break
            else:
                for f in self.order[:self.workers]:
                    if now - self.clock[f] > self.limit:
                        self.order.remove(f)
                        self.clock.pop(f, None)
                        o = _Overdue(f)
                        self.futs[o] = self.futs.pop(f)
                        yield o
                        break
                else:
                    time.sleep(0.05)


def _failed(plan, t, message):
    """The result of task ``t`` that could not run at all: every point failed."""
    op = plan.output_plan(t.output)
    extra = op.output.part_dims(op.combo(int(t.index[0] // max(op.n_param, 1)))[0],
                                part_kw(plan, t).get("part"))
    shapes = {v.name: tuple(extra[d] for d in v.dims) for v in op.output.variables}
    return failed_task(op.name, t.size, op.output.variables, shapes, message)
