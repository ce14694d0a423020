"""The budget: the memory of a task, the client and the archive
(:func:`memory_report`), and the one validation-time check of a study's time, memory
and disk (:func:`check_budget`)."""

from __future__ import annotations

import math
import os

import numpy as np

from ..archive.regions import CHUNK_CACHE_BYTES
from ..errors import StudyError
from ..spec.records import DEFAULT_MAX_TASK_SECONDS
from .cost import TARGET_TASK_SECONDS, max_theta, method_factor

#: Largest result of one task (bytes); bounds worker and client memory per task (the
#: client holds the results of a few tasks at a time: 256 MiB let 10^6 small escape_rate
#: points run as 8 tasks of 70 MB and the client peak at ~0.5 GB).  A single point may
#: be bigger; a split output's parts are sized by SPLIT_TASK_BYTES.
MAX_TASK_BYTES = 32 * 2**20
#: Memory of the client process that is not study data (interpreter, numpy, xarray, dask).
CLIENT_BASE_BYTES = 250 * 2**20


def machine_memory() -> int:
    """Physical memory of this machine (bytes): POSIX ``sysconf`` (what psutil reports as
    ``virtual_memory().total``, without importing psutil: ~0.01 s of a small study's start),
    else psutil."""
    try:
        pages, size = os.sysconf("SC_PHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
        if pages > 0 and size > 0:
            return int(pages) * int(size)
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        pass
    try:
        import psutil

        return int(psutil.virtual_memory().total)
    except Exception:  # pragma: no cover
        return 8 * 2**30


def memory_cap_points(op, worker_memory: int) -> int:
    """Most points of ``op`` in one task: its results fit :data:`MAX_TASK_BYTES` and a
    quarter of a worker's memory (one point: a task of a split output is one part)."""
    if op.split:
        return 1
    cap = min(MAX_TASK_BYTES, max(worker_memory // 4, 1))
    return max(1, cap // max(1, op.bytes_per_point()))


def memory_report_task(plan) -> int:
    """Bytes of the largest task result (time-based chunking, before the executor is known)."""
    task = 0
    for op in plan.outputs:
        if op.output.needs_kernel and op.split:
            task = max(task, op.bytes_per_task())
        elif op.output.needs_kernel:
            bpp = op.bytes_per_point()
            cap = plan.memory_cap_points(op)
            for spp in op.spp:
                size = min(cap, max(1, math.ceil(TARGET_TASK_SECONDS / max(spp, 1e-9))), op.n_param)
                task = max(task, bpp * size)
    return task


def memory_report(plan) -> dict:
    """Bytes: ``task`` (largest task result: a part of a point for a split output),
    ``client_peak`` (estimate), ``archive`` (uncompressed size of the data variables),
    ``point`` (largest single point), ``cache`` (the HDF5 chunk caches of the work file)."""
    task = point = archive = cache = 0
    for op in plan.outputs:
        bpp = op.bytes_per_point()
        point = max(point, bpp)
        if op.output.needs_kernel and op.split:
            task = max(task, max(op.bytes_per_task(k) for k, _ in op.combos()))
        elif op.output.needs_kernel:
            for spp in op.spp:
                task = max(task, bpp * plan.chunk_size(op, op.n, spp))
        archive += bpp * op.n
        extra = op.output.extra_dims(op.knobs)
        for v in op.output.variables:       # each variable's cache fills up to its limit
            size = np.dtype(v.dtype).itemsize * op.n * math.prod(extra[d] for d in v.dims)
            cache += min(size, CHUNK_CACHE_BYTES)
    spec = plan.spec
    coords = (sum(len(a) for a in spec.axes.values()) if spec.is_product else spec.n_points) * 8
    points = 0 if spec.is_product else spec.n_points * len(spec.params) * 8   # [[cases]] columns
    status = sum(op.n * 2 for op in plan.outputs)      # status + error code per point, read once
    client = CLIENT_BASE_BYTES + coords + points + status + 3 * task + cache
    return {"task": int(task), "client_peak": int(client), "archive": int(archive),
            "point": int(point), "cache": int(cache), "worker_memory": int(plan.worker_memory)}


def check_budget(plan, output_dir=None):
    """The one validation-time budget check (one-line :class:`StudyError`, exit 2):

    * **time**: the smallest task (one grid point, or one part of a point of a split
      output) of every output x sweep combination must be estimated at most ``[run]
      max_task_seconds`` (default
      :data:`~.spec.DEFAULT_MAX_TASK_SECONDS`); the estimate is the output's cost model
      times the method registry's cost factor (:func:`method_factor`);
    * **memory**: one task of one point (result + transfer copy + kernel scratch, ``3 x``
      its result bytes; a split output's part, which is at most about
      :data:`SPLIT_TASK_BYTES` or one element of the split dim) must fit a worker: this machine's memory over the workers, or ``[run]
      max_memory_gb`` where given (workers of a cluster may have more);
    * **disk** (``output_dir`` given, i.e. by ``run``): the archive, at its uncompressed
      size, must fit the free space of the disk it is written to (else ``OSError``
      ENOSPC: an environment fault, exit 1, with the estimate in the message).  (Results stream to
      the archive as tasks finish, so the client never holds them all: there is no
      total-memory limit any more.)
    """
    spec = plan.spec
    label = spec.label
    max_s = float(spec.run.max_task_seconds or DEFAULT_MAX_TASK_SECONDS)
    gb = spec.run.max_memory_gb
    mem = float(gb) * 2**30 if gb else float(plan.worker_memory)
    where = ("the limit set by [run] max_memory_gb" if gb else
             f"a worker's share of this machine ({plan.workers} workers); raise [run] max_memory_gb "
             "for bigger workers")
    for op in plan.outputs:
        for b, (knobs, method) in enumerate(op.combos()):
            spp = op.spp[b] if b < len(op.spp) else 0.0
            what = "one grid point"
            if op.split:
                spp *= op.part_len / float(op.split_size)
                what = (f"one part of a grid point ({op.part_len} of its {op.split_size} "
                        f"{op.output.split_dim} values)")
            if spp > max_s:
                m = {**spec.method, **method}
                cost = float(op.output.cost(knobs, m))
                how = f"{cost:.3g} {op.output.cost_unit}"
                if m.get("kind", "exact") != "exact" and cost == float(op.output.cost(knobs, {"kind": "exact"})):
                    how += f" x method factor {method_factor(m, max_theta(spec)):.3g}"
                if op.split:
                    how += f" x {op.part_len}/{op.split_size}"
                raise StudyError(label, f"outputs.{op.name}",
                                 f"{what} is estimated at {spp:.3g} s ({how}), "
                                 f"over the limit of {max_s:g} s per task; reduce the knobs or "
                                 "raise [run] max_task_seconds")
            need = 3 * op.bytes_per_task(knobs)      # result + transfer copy + kernel scratch
            if need > mem:
                what = (f"one part of a point ({op.part_len} of its {op.split_size} "
                        f"{op.output.split_dim} values)" if op.split else "one point")
                raise StudyError(label, f"outputs.{op.name}",
                                 f"{what} needs ~{fmt_bytes(need)} of memory, over "
                                 f"{fmt_bytes(mem)} ({where}); reduce the knobs "
                                 "(e.g. tracers, periods or every)")
    if output_dir is not None:
        import shutil

        size = memory_report(plan)["archive"]
        try:
            free = shutil.disk_usage(output_dir).free
        except OSError:
            return
        if size > free:              # an environment fault (exit 1), like a disk full later
            import errno

            raise OSError(errno.ENOSPC, f"the archive of {os.path.basename(label)} needs up to "
                          f"~{fmt_bytes(size)} before compression but only {fmt_bytes(free)} "
                          "are free there (write elsewhere with -o or shrink the grid or knobs)",
                          output_dir)


def fmt_bytes(n) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024.0
    return f"{n:.3g} PiB"  # pragma: no cover

