"""The task function and what runs on a worker.

* :func:`compute_task` computes one task: it looks the output up by name (a dask worker
  imports :mod:`tumblerstudy.scenes`), runs the vectorised chunk and, if that raises,
  retries point by point so that only the failing points are marked failed; a task of
  ``device = "cuda"`` runs the output's GPU path (:mod:`tumblerstudy.scenes.gpu`).  It
  returns plain numpy arrays; the client writes them into the work file.
* :func:`failed_task` is the result of a task that could not run at all.
* :func:`warm_outputs` / :func:`warm_worker` load an output's kernels on a worker before
  its first task.
"""

from __future__ import annotations

import os
import socket
import time

import numpy as np


def _one_line(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def _chunk(out, columns, knobs, method, kw):
    """The output's chunk where ``method`` says: ``device = "cuda"`` runs its GPU path
    (:func:`tumblerstudy.scenes.gpu.compute_chunk`, the same contract), else the CPU."""
    if method.get("device", "cpu") == "cuda":
        if kw:
            raise ValueError(f"output {out.name}: the GPU computes whole points, not parts")
        from ...scenes import gpu

        return gpu.compute_chunk(out.name, columns, knobs, method)
    return out.run_chunk(columns, knobs, method, **kw)


def _point(out, row, knobs, method, kw):
    if method.get("device", "cpu") == "cuda":
        res = _chunk(out, {k: np.array([v], dtype=float) for k, v in row.items()}, knobs, method, kw)
        return {k: np.asarray(v)[0] for k, v in res.items()}
    return out.run_point(row, knobs, method, **kw)


def device_status(device: str) -> str:
    """Run on a worker: ``""`` if ``device`` is usable there, else the one-line reason."""
    from ...model.backends import check_device

    try:
        check_device(device)
    except ValueError as exc:
        return " ".join(str(exc).split())
    return ""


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
    from ..plugins import ensure_on_worker

    from .isolate import caught, check_result, quiet_stdout

    out = ensure_on_worker(name, plugins)
    m = len(next(iter(columns.values()))) if columns else 1
    t0 = time.perf_counter()
    status = np.zeros(m, dtype=np.int8)
    errors = [""] * m
    kw = {} if part is None else {"part": part}     # plain-contract outputs: the old call
    plugin = _plugin_of(out)
    who = name if plugin is None else f"{name} (plugin {plugin})"
    strict = plugin is not None
    extra = None
    with quiet_stdout(plugin is not None):
        try:
            res = _chunk(out, columns, knobs, method, kw)
            if strict:          # a plugin's results: the declared shape and a storable dtype
                extra = out.part_dims(knobs, part)
                results = {v.name: check_result(out, v, res[v.name],
                                                (m,) + tuple(extra[d] for d in v.dims))
                           for v in out.variables}
            else:               # built-in outputs: the leading dimension, as before
                results = {v.name: check_result(out, v, res[v.name], (m,), strict=False)
                           for v in out.variables}
        except BaseException as exc:
            if not caught(exc):
                raise
            rows = []
            for i in range(m):
                try:
                    r = _point(out, {k: float(c[i]) for k, c in columns.items()}, knobs, method, kw)
                    if extra is None:
                        extra = out.part_dims(knobs, part)
                    rows.append({v.name: np.asarray(r[v.name]) if not strict else
                                 check_result(out, v, r[v.name], tuple(extra[d] for d in v.dims))
                                 for v in out.variables})
                except BaseException as exc:
                    if not caught(exc):
                        raise
                    rows.append(None)
                    status[i] = 1
                    errors[i] = f"{who}: {_one_line(exc)}"
            # shapes come from the declaration, not from a successful row: a chunk whose
            # points all fail must still give arrays of the declared shape
            if extra is None:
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


def _plugin_of(out):
    """The module of a user's output, ``None`` for a built-in one."""
    from ..plugins import output_module

    mod = output_module(out)
    return None if mod.startswith("tumblerstudy.") else mod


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
    from ..plugins import OutputUnavailable, ensure_on_worker

    t0 = time.perf_counter()
    missing = []
    for name, columns, knobs, method, payload in items:
        try:
            out = ensure_on_worker(name, payload)     # imports a user's plugin module here
        except OutputUnavailable as exc:
            missing.append((name, str(exc)))
            continue
        if _plugin_of(out) is not None:
            # a plugin's kernel never runs here (in the worker's event loop, where a
            # sys.exit, an endless loop or a print would take the worker down): its
            # import above is the warm-up
            continue
        small = cheap_knobs(out, knobs)
        if small is None:
            continue
        try:
            _chunk(out, columns, small, method, {})    # a GPU task's kernels compile here
        except Exception:
            pass                      # a failing point is the task's business, not the warm-up's
    return {"worker": f"{socket.gethostname()}:{os.getpid()}", "seconds": time.perf_counter() - t0,
            "missing": missing}


def warm_worker(outputs=()) -> str:
    """Import the outputs (and the numba kernels they use, from the shared on-disk cache)
    in a worker before its first task; returns ``host:pid``.  Run once per worker by
    :func:`local_cluster` and by the runner on an external scheduler."""
    from ...scenes import load_builtin_outputs
    from ...scenes.base import get_output

    load_builtin_outputs()
    for name in outputs:
        try:
            get_output(name)
        except KeyError:
            pass
    return f"{socket.gethostname()}:{os.getpid()}"


def describe_exception(exc: BaseException) -> str:
    return _one_line(exc)

