"""``run_study``: spec -> plan -> (reused points | tasks) streamed into the work file -> archive.

The client is the only writer: tasks (inline, on a thread pool, or on dask workers
that need not share its filesystem) return plain arrays, and the client writes each
finished task into its region of the work file (:mod:`.store`, :mod:`.archive`).  At
most a bounded window of tasks is in flight, so the client holds O(window x task)
results and never the whole study.
"""

from __future__ import annotations

import datetime as _dt
import logging
import os
import re
import shutil
import time

import numpy as np

from .archive import ArchiveWriter, Layout, global_attrs, open_archive, package_version, same_layout
from .executors import (compute_task, connect, describe_exception, failed_task, local_cluster,
                        thread_pool, warm_outputs)
from .plan import EXECUTORS, Task, check_budget, default_workers, make_plan, study_fingerprint
from .progress import Progress
from .spec import StudyError, StudySpec, load_spec
from .store import WorkDir, check_writable

log = logging.getLogger("tumblerstudy.study")

#: Points per in-process chunk of an analytic (kernel-free) output.
ANALYTIC_CHUNK = 1 << 16
#: Longest time finished tasks wait for their status to be committed to the work file
#: (a kill loses at most this much finished work; see ``ArchiveWriter.commit``).
COMMIT_SECONDS = 0.5
#: Archives up to this size are returned loaded in memory (else lazily opened).
LOAD_RESULT_BYTES = 256 * 2**20


def _now():
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def default_output(spec: StudySpec) -> str:
    """``NAME.nc`` in the current directory (``NAME`` from ``[study] name``)."""
    return re.sub(r"[^\w.+-]+", "_", spec.name) + ".nc"


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) during a run; says what was saved for the resume."""

    def __init__(self, output, chunks, points):
        self.output, self.chunks, self.points = output, chunks, points
        super().__init__(f"{chunks} chunks ({points} points) saved")


def run_study(study, output=None, client=None, *, scheduler=None, workers=None, quiet=None,
              max_points=None, connect_timeout=10.0, pilot=False, executor=None, plugins=None,
              overwrite=False, result="dataset"):
    """Run a study and write its archive; returns the dataset (an ``xarray.Dataset``).

    ``result="attrs"`` returns only the archive's global attributes as a ``dict`` (read
    with netCDF4: the command line uses it and never imports xarray, ~0.5-1 s).

    ``study``: a path to a TOML study file or a :class:`~tumblerstudy.study.spec.StudySpec`.
    ``output``: archive path (default ``NAME.nc``, see :func:`default_output`).
    ``executor``: ``"auto"`` (default, or ``[run] executor``): a study estimated at
    most :data:`~tumblerstudy.study.plan.AUTO_CLUSTER_SECONDS` of kernel time runs on a
    thread pool of ``workers`` threads in this process, a longer one on an embedded
    ``LocalCluster``; ``"threads"``, ``"cluster"`` or ``"inline"`` (serial, this thread)
    force one.  ``client``: an existing ``distributed.Client`` to use (not closed), or
    ``"inline"``; ``scheduler``: the address of a dask scheduler to connect to.  Dask
    is started only if the executor is ``cluster`` and points are left to compute.

    ``study`` may also be a :class:`~tumblerstudy.study.spec.Study` or a plain dict shaped
    like a study file.  ``client="threads"`` runs tasks on a thread pool in this process
    (the kernels release the GIL); it is the default when ``run_study`` is called from the
    top level of a script without an ``if __name__ == "__main__":`` guard, where dask's
    spawned worker processes would re-run the script.  ``plugins``: modules defining
    outputs of your own (docs/plugins.md), imported here and on every worker.
    ``quiet=None`` shows progress on a terminal, in a notebook, or as periodic log lines.
    ``overwrite``: replace an existing file at ``output`` that is not this study's archive.

    Raises :class:`~tumblerstudy.study.spec.StudyError` for invalid input before
    anything is computed or written.  Finished tasks are durable in the work file as
    they arrive; a rerun of the same study resumes from it.  Archives up to
    :data:`LOAD_RESULT_BYTES` come back loaded, larger ones opened lazily.
    """
    start = _now()
    from . import guard

    for mod in plugins or ():
        from .plugins import load_plugin

        load_plugin(mod)
    spec = load_spec(study, max_points=max_points)
    explicit = output is not None
    output = os.fspath(output) if output is not None else default_output(spec)
    guard.check_run_output(output, spec, overwrite=overwrite, explicit=explicit)
    check_writable(output, spec.label)
    guard.check_workers(workers, spec.label)
    if executor is not None and executor not in EXECUTORS:
        raise StudyError(spec.label, "--executor", f"got {executor!r}; allowed: {', '.join(EXECUTORS)}")
    if isinstance(client, str):
        if client not in ("inline", "threads"):
            raise StudyError(spec.label, "client", f"got {client!r}; expected a dask Client, "
                             "'inline' or 'threads'")
        executor, client = client, None
    elif client is not None or scheduler:
        executor = "cluster"
    elif executor in (None, "auto") and guard.unguarded_script_call():
        # dask's spawned workers would re-run a script without a __main__ guard
        executor = "threads"
    n_workers = int(workers) if workers else default_workers()
    plan = make_plan(spec, n_workers, pilot=pilot, executor=executor, probe=True)
    wd = WorkDir(output, spec.label)
    # the disk check only for a fresh archive (a resumed work file holds its space already)
    check_budget(plan, None if os.path.exists(wd.work) else os.path.dirname(wd.archive))
    wd.lock()
    writer = None
    own_client = own_cluster = None
    study_fp = study_fingerprint(spec)
    try:
        layout = Layout(plan)
        if os.path.exists(wd.work):
            writer = ArchiveWriter.open(wd.work, plan, layout)
            if writer is not None and not writer.verify():
                # a damaged work file (bit rot, a foreign write): its chunks cannot be
                # trusted for read-modify-write; start it again
                writer.close()
                writer = None
            if writer is None:
                wd.rejected.append("work.nc")
                log.warning("discarded a damaged, unreadable or outdated work file %s", wd.work)
                os.unlink(wd.work)
        if writer is None and os.path.exists(output) and same_layout(output, layout):
            shutil.copyfile(output, wd.work)          # the finished archive is the cache
            writer = ArchiveWriter.open(wd.work, plan, layout)
            if writer is not None and not writer.verify():
                writer.close()
                writer = None
                wd.rejected.append(os.path.basename(output))
        if writer is None:
            writer = ArchiveWriter.create(wd.work, plan, layout, study_fp)
            if os.path.exists(output):
                writer.import_from(output)
        reused = computed = failed = 0
        for op in plan.outputs:
            done = writer.done_mask(op)
            if op.split:              # points computed in parts: which parts are left
                done, op.part_todo = writer.prepare_parts(op, done)
            op.todo = np.flatnonzero(~done).astype(np.int64)
            if op.output.needs_kernel:        # the counts are of kernel work (as before)
                reused += int(done.sum())
        total = sum(op.n for op in plan.outputs)
        finished = total - sum(op.todo.size for op in plan.outputs)
        wd.progress(finished, total)

        # analytic outputs: vectorised, in this process, in bounded chunks
        for op in plan.outputs:
            if op.output.needs_kernel or op.todo.size == 0:
                continue
            for t in _analytic_tasks(op):
                knobs, method = op.combo(int(t.index[0] // op.n_param))
                res = compute_task(op.name, op.columns(t.index), knobs, method)
                failed += writer.write_task(op, t.index, res)[1]
        tasks = plan.tasks()
        sched_desc = "none (nothing to compute)"
        task_seconds = 0.0
        written = 0
        if tasks:
            kind, why = plan.choose_executor()
            if kind == "cluster":
                if client is None:
                    if scheduler:
                        own_client = client = connect(scheduler, spec.label, connect_timeout)
                        sched_desc = f"dask scheduler {scheduler}"
                    else:
                        own_client, own_cluster = local_cluster(n_workers)
                        client = own_client
                        sched_desc = f"embedded LocalCluster ({n_workers} worker processes, 1 thread each)"
                        guard.announce_dashboard(client, quiet)
                else:
                    sched_desc = f"dask client {getattr(client, 'scheduler', None) and client.scheduler.address}"
                _warm(client, plan, tasks, spec.label)
                stream = _run_dask(client, plan, tasks, n_workers)
            elif kind == "threads":
                sched_desc = f"thread pool ({n_workers} threads in the client process)"
                stream = _run_threads(plan, tasks, n_workers)
            else:
                sched_desc = "inline (serial, in the client process)"
                stream = _run_inline(plan, tasks)
            log.info("executor: %s (%s)", kind, why)
            progress = Progress(sum(op.todo.size for op in plan.outputs if op.output.needs_kernel),
                                enabled=not quiet, auto=quiet is None)
            def commit():
                # the deferred tasks' statuses, after one sync of their data; only then do
                # they count as finished in the progress record
                writer.commit()
                wd.progress(finished + computed, total)
                return time.monotonic()

            last_commit = time.monotonic()
            try:
                for task, res in stream:
                    op = plan.output_plan(task.output)
                    # a part of a split point completes the point only with its last part;
                    # statuses are committed at most every COMMIT_SECONDS
                    n_done, n_failed = writer.write_task(op, task.index, res, task.part,
                                                         defer=True)
                    computed += n_done
                    failed += n_failed
                    task_seconds += float(res["seconds"])
                    progress.update(n_done)
                    del res                   # one task's results in the client at a time
                    written += 1
                    if time.monotonic() - last_commit >= COMMIT_SECONDS:
                        last_commit = commit()
                commit()
            except BaseException as exc:
                # Ctrl-C, or an error in this process: the tasks whose data are written are
                # kept for the resume (their statuses after a sync); a second error while
                # doing so (e.g. the disk is full) must not hide the first
                try:
                    writer.commit()
                except Exception:
                    log.warning("could not save the last %d tasks' statuses", writer.pending)
                if isinstance(exc, KeyboardInterrupt):
                    raise StudyInterrupted(output, written, computed) from None
                raise
            finally:
                progress.close()
                stream.close()
        end = _now()
        attrs = global_attrs(spec, study_fp)
        attrs.update(start_time=start, end_time=end, scheduler=sched_desc,
                     history=f"{end} tumblerstudy {package_version()} run "
                             f"{os.path.basename(spec.label)} ({sched_desc})",
                     points_total=int(spec.n_points), points_computed=int(computed),
                     points_reused=int(reused), points_failed=int(failed), tasks=len(tasks),
                     parts_rejected=len(wd.rejected), task_seconds=round(task_seconds, 6))
        writer.finish(attrs)
        writer.close()
        writer = None
        wd.complete()
        wd.remove()
        log.info("wrote %s: %d grid points, %d computed, %d reused, %d failed", output,
                 spec.n_points, computed, reused, failed)
    finally:
        if writer is not None:
            writer.close()
        wd.unlock()
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
    if result == "attrs":
        import netCDF4

        with netCDF4.Dataset(output, "r") as nc:
            return {k: nc.getncattr(k) for k in nc.ncattrs()}
    ds = open_archive(output)
    if os.path.getsize(output) <= LOAD_RESULT_BYTES:
        loaded = ds.load()
        ds.close()
        return loaded
    return ds


def _warm(client, plan, tasks, label):
    """Warm every worker's kernels (one cheap point per output) before the tasks; an
    output that a worker cannot find fails the run here, loudly, with its name."""
    items, seen = [], set()
    for t in tasks:
        if t.output in seen:
            continue
        seen.add(t.output)
        from .plugins import worker_payload

        name, cols, knobs, method = _args(plan, Task(t.output, t.index[:1]))
        items.append((name, cols, knobs, method, worker_payload([name])))
    try:
        res = client.run(warm_outputs, items)
    except Exception as exc:  # a worker died while warming: the tasks will be retried anyway
        log.warning("warming the workers failed: %s", describe_exception(exc))
        return
    for addr, r in res.items():
        if r["missing"]:
            name, why = r["missing"][0]
            raise StudyError(label, f"outputs.{name}", why)
        log.info("worker %s warmed in %.2f s", addr, r["seconds"])


def _analytic_tasks(op):
    blocks = op.todo // max(op.n_param, 1)
    cuts = np.flatnonzero(np.diff(blocks)) + 1
    for seg in np.split(op.todo, cuts):
        for s in range(0, seg.size, ANALYTIC_CHUNK):
            yield Task(op.name, seg[s:s + ANALYTIC_CHUNK])


def _args(plan, t):
    op = plan.output_plan(t.output)
    knobs, method = op.combo(int(t.index[0] // max(op.n_param, 1)))
    return op.name, op.columns(t.index), knobs, method


def _part(plan, t) -> dict:
    """``compute_task``'s keyword for a part of a split point (``{}`` otherwise: plugin
    outputs of the plain contract see the call they always saw)."""
    if t.part is None:
        return {}
    return {"part": plan.output_plan(t.output).part_bounds(t.part)}


def _run_inline(plan, tasks):
    for t in tasks:
        yield t, compute_task(*_args(plan, t), **_part(plan, t))


def _window(workers):
    return max(8, 3 * workers)


#: The thread executor's finished-but-unwritten results live in this process: its window
#: is cut so that they stay below this (at least one task per thread plus one).
THREADS_WINDOW_BYTES = 64 * 2**20


def _thread_window(plan, workers):
    from .plan import memory_report_task

    per = max(1, memory_report_task(plan))
    return int(max(workers + 1, min(_window(workers), THREADS_WINDOW_BYTES // per)))


def _run_threads(plan, tasks, workers):
    from concurrent.futures import FIRST_COMPLETED, wait

    pool = thread_pool(workers)
    pending = {}
    it = iter(tasks)
    nwin = _thread_window(plan, workers)
    try:
        for t in it:
            pending[pool.submit(lambda t=t: compute_task(*_args(plan, t), **_part(plan, t)))] = t
            if len(pending) >= nwin:
                break
        while pending:
            done = list(wait(list(pending), return_when=FIRST_COMPLETED)[0])
            while done:
                f = done.pop()
                t = pending.pop(f)
                nxt = next(it, None)
                if nxt is not None:
                    pending[pool.submit(lambda t=nxt: compute_task(*_args(plan, t), **_part(plan, t)))] = nxt
                res = f.result()
                del f                     # the future would keep its result alive
                yield t, res
                del res
    finally:
        for f in pending:
            f.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def _run_dask(client, plan, tasks, workers):
    """Tasks on dask, at most a window in flight; a task that cannot run at all (its
    workers keep dying) is stored as failed.  A worker lost mid-task is handled by dask:
    the task is recomputed on another worker."""
    from distributed import as_completed

    nwin = _window(max(workers, len(client.scheduler_info().get("workers", {})) or 1))
    futs = {}
    it = iter(tasks)

    from .plugins import OutputUnavailable, worker_payload

    payloads = {}

    def submit(t):
        f = client.submit(compute_task, *_args(plan, t),
                          payloads.setdefault(t.output, worker_payload([t.output])), pure=False,
                          **_part(plan, t))
        futs[f] = t
        return f

    first = [submit(t) for _, t in zip(range(nwin), it)]   # range first: zip must not eat a task
    ac = as_completed(first)
    try:
        for f in ac:
            t = futs.pop(f)
            nxt = next(it, None)
            if nxt is not None:
                ac.add(submit(nxt))
            try:
                res = f.result()
            except OutputUnavailable as exc:
                raise StudyError(plan.spec.label, f"outputs.{t.output}", str(exc)) from None
            except Exception as exc:
                op = plan.output_plan(t.output)
                extra = op.output.part_dims(op.combo(int(t.index[0] // max(op.n_param, 1)))[0],
                                            _part(plan, t).get("part"))
                shapes = {v.name: tuple(extra[d] for d in v.dims) for v in op.output.variables}
                res = failed_task(op.name, t.size, op.output.variables, shapes, describe_exception(exc))
            f.release()
            yield t, res
            del res
    finally:
        for f in list(futs):
            f.cancel()
