"""Dispatch: the dask task function, the embedded cluster, and connecting to one.

* :func:`compute_task` is what runs on a worker: it looks the output up by name
  (the worker imports :mod:`tumblerstudy.scenes`), runs the vectorised chunk and,
  if that raises, retries point by point so that only the failing points are
  marked failed.  It returns plain numpy arrays; the client writes the part files.
* :func:`local_cluster` starts an embedded ``LocalCluster`` of worker *processes*,
  one thread each, with ``NUMBA_NUM_THREADS=1`` (serial kernels; one level of
  parallelism at a time -- see DESIGN.md).
* :func:`connect` reaches an existing scheduler (``--scheduler ADDRESS``).
* ``"inline"`` (``run_study(..., client="inline")``) runs tasks one after another
  in the calling process: no dask, used for debugging and by tests that count
  kernel calls.
"""

from __future__ import annotations

import os
import socket
import time

import numpy as np

from .spec import StudyError

WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1"}


def _one_line(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def compute_task(name: str, columns: dict, knobs: dict, method: dict, plugins=None,
                 part=None) -> dict:
    """Compute one chunk of output ``name``; never raises for a failing point.

    ``part=(a, b)``: only that slice of the output's ``split_dim`` (a part of a split
    point); the results then have that dim of length ``b - a``.

    ``plugins``: :func:`tumblerstudy.study.plugins.worker_payload` of a user output
    (modules to import, or the output itself); an output that still cannot be found
    raises :class:`~tumblerstudy.study.plugins.OutputUnavailable` (the run fails).

    Returns ``{"results": {var: (m, ...) array}, "status": (m,) int8 (0 done, 1 failed),
    "errors": [str] * m, "seconds": float, "worker": "host:pid"}``.
    """
    from .plugins import ensure_on_worker

    out = ensure_on_worker(name, plugins)
    m = len(next(iter(columns.values()))) if columns else 1
    t0 = time.perf_counter()
    status = np.zeros(m, dtype=np.int8)
    errors = [""] * m
    kw = {} if part is None else {"part": part}     # plain-contract outputs: the old call
    try:
        res = out.run_chunk(columns, knobs, method, **kw)
        results = {v.name: np.asarray(res[v.name]) for v in out.variables}
        for v in out.variables:
            if results[v.name].shape[:1] != (m,):
                raise ValueError(f"{name}.{v.name}: expected leading dimension {m}, "
                                 f"got shape {results[v.name].shape}")
    except Exception:
        rows = []
        for i in range(m):
            try:
                r = out.run_point({k: float(c[i]) for k, c in columns.items()}, knobs, method, **kw)
                rows.append({v.name: np.asarray(r[v.name]) for v in out.variables})
            except Exception as exc:
                rows.append(None)
                status[i] = 1
                errors[i] = f"{name}: {_one_line(exc)}"
        # shapes come from the declaration, not from a successful row: a chunk whose
        # points all fail must still give arrays of the declared shape
        extra = out.part_dims(knobs, part)
        results = {}
        for v in out.variables:
            shape = tuple(extra[d] for d in v.dims)
            arr = np.full((m, *shape), v.missing(), dtype=v.dtype)
            for i, r in enumerate(rows):
                if r is not None:
                    arr[i] = r[v.name]
            results[v.name] = arr
    return {"results": results, "status": status, "errors": errors,
            "seconds": time.perf_counter() - t0, "worker": f"{socket.gethostname()}:{os.getpid()}"}


def failed_task(name, m, variables, shapes, message):
    """A task result marking all ``m`` points failed (the task itself could not run)."""
    results = {v.name: np.full((m, *shapes[v.name]), v.missing(), dtype=v.dtype) for v in variables}
    return {"results": results, "status": np.ones(m, dtype=np.int8),
            "errors": [f"{name}: {message}"] * m, "seconds": 0.0, "worker": ""}


def cheap_knobs(out, knobs: dict) -> dict | None:
    """``knobs`` with every integer size knob at its smallest allowed value (the numba
    signatures do not depend on knob values), or ``None`` if that does not validate."""
    small = dict(knobs)
    for k in out.knobs:
        v = small.get(k.name)
        if k.type is int and k.min is not None and isinstance(v, int) and not isinstance(v, bool):
            lo = int(k.min) + (1 if k.min_open else 0)
            small[k.name] = min(v, max(lo, 1))
    try:
        return out.validate_knobs(small)
    except Exception:
        return None


def warm_outputs(items) -> dict:
    """Run on each worker before its first task: for each ``(name, columns, knobs, method, payload)``
    compute one point with :func:`cheap_knobs`, so the kernels load from the shared numba
    cache now (``payload``: :func:`~tumblerstudy.study.plugins.worker_payload`, the plugin
    modules to import).  Returns ``{"worker", "seconds", "missing": [(output, reason)]}``."""
    from .plugins import OutputUnavailable, ensure_on_worker

    t0 = time.perf_counter()
    missing = []
    for name, columns, knobs, method, payload in items:
        try:
            out = ensure_on_worker(name, payload)     # imports a user's plugin module here
        except OutputUnavailable as exc:
            missing.append((name, str(exc)))
            continue
        small = cheap_knobs(out, knobs)
        if small is None:
            continue
        try:
            out.run_chunk(columns, small, method)
        except Exception:
            pass                      # a failing point is the task's business, not the warm-up's
    return {"worker": f"{socket.gethostname()}:{os.getpid()}", "seconds": time.perf_counter() - t0,
            "missing": missing}


def warm_worker(outputs=()) -> str:
    """Import the outputs (and the numba kernels they use, from the shared on-disk cache)
    in a worker before its first task; returns ``host:pid``.  Run once per worker by
    :func:`local_cluster` and by the runner on an external scheduler."""
    from ..scenes import load_builtin_outputs
    from ..scenes.base import get_output

    load_builtin_outputs()
    for name in outputs:
        try:
            get_output(name)
        except KeyError:
            pass
    return f"{socket.gethostname()}:{os.getpid()}"


def local_cluster(workers: int):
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

    try:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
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


def thread_pool(workers: int):
    """A pool of ``workers`` threads in this process: the kernels are ``nogil``, so the
    threads compute in parallel; no cluster start, no worker imports."""
    from concurrent.futures import ThreadPoolExecutor

    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="tumblerstudy")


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
               else _one_line(box.get("error", "")) + "; is a dask scheduler listening there?")
        raise StudyError(label, "--scheduler", f"cannot connect to {address!r} within {timeout:g} s "
                         f"({why})")
    return box["client"]


def describe_exception(exc: BaseException) -> str:
    return _one_line(exc)


__all__ = ["compute_task", "failed_task", "local_cluster", "thread_pool", "warm_worker",
           "warm_outputs", "cheap_knobs", "connect", "WORKER_ENV",
           "describe_exception"]
