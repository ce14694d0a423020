"""``[run]``: the run options of a study (:class:`~.records.RunOptions`): point limit,
task size, executor, budget limits and the archive's compression."""

from __future__ import annotations

import math

import numpy as np

from ..errors import StudyError, did_you_mean, short
from ..executors import executor_choices
from .records import DEFAULT_MAX_TASK_SECONDS, RunOptions
from .values import DEFAULT_MAX_POINTS

RUN_KEYS = ("max_points", "chunk_size", "executor", "max_task_seconds", "max_memory_gb",
            "compression", "task_timeout")
#: ``[run] compression``: ``"fast"`` (default) compresses the integer and flag variables
#: (zlib level 1 + shuffle) and stores floating-point data uncompressed; ``"zlib"`` also
#: compresses floating-point records of at least ``archive.ZLIB_MIN_RECORD`` values per
#: point (on a Poincare study: 0.67x the archive of ``"fast"`` for 3.1x the client's CPU,
#: ``benchmarks/bench_study_scale.py compression``); ``"none"`` compresses nothing.
COMPRESSION_CHOICES = ("fast", "zlib", "none")


def run_limits(doc, label, max_points=None) -> dict:
    """The limits of ``[run]`` (checked before the grid is read): ``max_points`` (or the
    ``--max-points`` override), ``chunk_size``, ``max_task_seconds``, ``max_memory_gb``."""
    run = doc.get("run", {})
    for k in run:
        if k not in RUN_KEYS:
            raise StudyError(label, f"run.{k}", f"unknown key ({did_you_mean(k, RUN_KEYS)}allowed: "
                             f"{', '.join(RUN_KEYS)})")
    mp = run.get("max_points", DEFAULT_MAX_POINTS)
    if isinstance(mp, bool) or not isinstance(mp, int) or mp < 1:
        raise StudyError(label, "run.max_points", f"got {short(mp)}; expected an integer >= 1")
    if max_points is not None:
        if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 1:
            raise StudyError(label, "--max-points", f"got {max_points!r}; expected an integer >= 1")
        mp = int(max_points)
    cs = run.get("chunk_size")
    if cs is not None and (isinstance(cs, bool) or not isinstance(cs, int) or cs < 1):
        raise StudyError(label, "run.chunk_size", f"got {short(cs)}; expected an integer >= 1")
    max_task_s = _positive(run, "max_task_seconds", DEFAULT_MAX_TASK_SECONDS, label)
    max_mem_gb = _positive(run, "max_memory_gb", None, label) if "max_memory_gb" in run else None
    return dict(max_points=mp, chunk_size=cs, max_task_seconds=max_task_s, max_memory_gb=max_mem_gb)


def run_options(doc, label, limits: dict) -> RunOptions:
    """:class:`~.records.RunOptions` of ``[run]``: ``limits`` (:func:`run_limits`) with the
    executor and the compression (checked after the outputs, as they always were)."""
    run = doc.get("run", {})
    timeout = _positive(run, "task_timeout", None, label) if "task_timeout" in run else None
    return RunOptions(executor=run_executor(run, label), compression=run_compression(run, label),
                      task_timeout=timeout, **limits)


def run_executor(run, label):
    """``[run] executor``: how the study runs (``auto`` lets the plan decide; the others
    are the names of the executor registry, :mod:`tumblerstudy.study.executors`)."""
    ex = run.get("executor", "auto")
    choices = executor_choices()
    if ex not in choices:
        raise StudyError(label, "run.executor", f"got {ex!r}; allowed: {', '.join(choices)}")
    return ex


def run_compression(run, label):
    """``[run] compression``: how the archive's variables are compressed."""
    c = run.get("compression", "fast")
    if c not in COMPRESSION_CHOICES:
        raise StudyError(label, "run.compression",
                         f"got {short(c)}; allowed: {', '.join(COMPRESSION_CHOICES)}")
    return c


def _positive(run, key, default, label):
    v = run.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise StudyError(label, f"run.{key}", f"got {short(v)}; expected a positive number")
    try:
        f = float(v)
    except OverflowError:
        raise StudyError(label, f"run.{key}", "number too large; expected a positive finite number") from None
    if not (math.isfinite(f) and f > 0):
        raise StudyError(label, f"run.{key}", f"got {short(v)}; expected a positive finite number")
    return f

