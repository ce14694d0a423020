"""``run_study``: spec -> plan -> (reused points | tasks) streamed into the work file -> archive.

The run in named steps: :func:`_prepare` (the study, the output path, the executor),
:func:`_open_or_resume` (the work file: reopened, copied from the finished archive, or
created), :func:`_todo` (what is left), :func:`_analytic_outputs`, :func:`_stream` (the
tasks on an executor of the registry, :mod:`.executors`) and :func:`_finish`.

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
import sys
import re
import shutil
import time

import numpy as np

from dataclasses import dataclass

from .archive import ArchiveWriter, Layout, global_attrs, open_archive, package_version, same_layout
from .errors import StudyError
from .executors import (RunContext, compute_task, executor_choices, get_executor,
                        in_process_executors)
from .fingerprint import study_fingerprint
from .plan import Task, check_budget, default_workers, make_plan, memory_report_task
from .progress import Progress
from .spec import StudySpec, load_spec
from .spec.method import spec_with_device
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
              overwrite=False, result="dataset", device=None):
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
    ``device``: ``"cpu"`` or ``"cuda"``, overriding ``[method] device`` (docs/gpu.md); a GPU
    is checked for at plan time in this process, or on the workers with ``client`` or
    ``scheduler``.

    Raises :class:`~tumblerstudy.study.spec.StudyError` for invalid input before
    anything is computed or written.  Finished tasks are durable in the work file as
    they arrive; a rerun of the same study resumes from it.  Archives up to
    :data:`LOAD_RESULT_BYTES` come back loaded, larger ones opened lazily.
    """
    start = _now()
    explicit = output is not None
    spec, output, executor, client = _prepare(study, output, client, scheduler, workers,
                                              max_points, executor, plugins, overwrite, device)
    n_workers = int(workers) if workers else default_workers()
    on_dask = bool(scheduler) or (client is not None and not isinstance(client, str))
    plan = make_plan(spec, n_workers, pilot=pilot, executor=executor, probe=True,
                     check_device=not on_dask)
    wd = WorkDir(output, spec.label)
    # the disk check only for a fresh archive (a resumed work file holds its space already)
    check_budget(plan, None if os.path.exists(wd.work) else os.path.dirname(wd.archive))
    wd.lock()
    run = _Run()
    writer = None
    study_fp = study_fingerprint(spec)
    try:
        # the ownership checks again, now under the lock (nothing can change them until
        # the final rename, where the archive's is checked once more)
        owner = _Owner(output, spec, overwrite, explicit)
        owner.check(wd)
        writer = _open_or_resume(wd, plan, output, study_fp, spec.name)
        _todo(writer, plan, run)
        wd.progress(run.finished, run.total)
        run.failed += _analytic_outputs(writer, plan)
        ctx = RunContext(plan, n_workers, compute_task, label=spec.label, client=client,
                         scheduler=scheduler, connect_timeout=connect_timeout, quiet=quiet,
                         task_bytes=memory_report_task(plan), task_timeout=spec.run.task_timeout)
        if not quiet and run.total > run.finished:
            from .compile_notice import notice      # one line, once, if a kernel is cold
            line = notice(plan)
            if line:
                print(line, file=sys.stderr, flush=True)
        _stream(run, writer, plan, wd, ctx, output)
        _finish(run, writer, spec, wd, start, study_fp, output, owner)
        writer = None
    finally:
        if writer is not None:
            writer.close()
        wd.unlock()
        if run.executor is not None:
            run.executor.close()
    return _result(output, result)


@dataclass
class _Run:
    """The counts of a run (recorded in the archive) and its executor."""

    reused: int = 0             # kernel points found done (reused)
    computed: int = 0           # points completed by this run's tasks
    failed: int = 0
    total: int = 0              # points of all outputs
    finished: int = 0           # of which done before the tasks (reused and analytic)
    tasks: int = 0
    written: int = 0            # tasks written
    task_seconds: float = 0.0
    scheduler: str = "none (nothing to compute)"
    executor: object = None


@dataclass
class _Owner:
    """Whose archive and work file may this run reuse, replace or discard."""

    output: str
    spec: StudySpec
    overwrite: bool
    explicit: bool

    def check(self, wd=None):
        from . import guard

        guard.check_run_output(self.output, self.spec, overwrite=self.overwrite,
                               explicit=self.explicit)
        if wd is not None:
            guard.check_work_file(wd.work, self.spec, overwrite=self.overwrite)


def _prepare(study, output, client, scheduler, workers, max_points, executor, plugins, overwrite,
             device=None):
    """Plugins, the validated study, the checked output path and the executor choice:
    ``(spec, output, executor, client)``."""
    from . import guard
    from .plugins import load_plugin

    for mod in plugins or ():
        load_plugin(mod)
    spec = load_spec(study, max_points=max_points)
    if output is not None and not isinstance(output, (str, bytes, os.PathLike)):
        raise TypeError(f"output must be a path (str or os.PathLike), got {type(output).__name__}")
    if client is not None and not isinstance(client, str) and not hasattr(client, "submit"):
        raise TypeError(f"client must be a dask distributed.Client or one of "
                        f"{', '.join(repr(n) for n in sorted(in_process_executors()))}, got "
                        f"{type(client).__name__}")
    if device is not None:
        spec = spec_with_device(spec, device)
    explicit = output is not None
    output = os.fspath(output) if output is not None else default_output(spec)
    guard.check_run_output(output, spec, overwrite=overwrite, explicit=explicit)
    check_writable(output, spec.label)
    guard.check_workers(workers, spec.label)
    choices = executor_choices()
    if executor is not None and executor not in choices:
        raise StudyError(spec.label, "--executor", f"got {executor!r}; allowed: {', '.join(choices)}")
    if isinstance(client, str):
        local = sorted(in_process_executors())
        if client not in local:
            raise StudyError(spec.label, "client", f"got {client!r}; expected a dask Client, "
                             + " or ".join(repr(n) for n in local))
        return spec, output, client, None
    if client is not None or scheduler:
        return spec, output, "cluster", client
    if executor in (None, "auto", "cluster") and guard.unguarded_script_call():
        # dask's spawned workers would re-run a script without a __main__ guard
        if executor == "cluster":
            raise StudyError(spec.label, "executor", 'executor="cluster" starts worker processes '
                             "that would re-run this script (it has no main guard): put the call "
                             'under if __name__ == "__main__":, or use executor="threads", or '
                             "give scheduler= a running dask scheduler")
        return spec, output, "threads", client
    return spec, output, executor, client


def _open_or_resume(wd, plan, output, study_fp, owner_name) -> ArchiveWriter:
    """The work file: the unfinished one reopened if it has this layout and reads back
    intact, else a copy of the finished archive of this layout (the archive is the cache),
    else a new one (into which the done points of an older archive are copied)."""
    layout = Layout(plan)
    writer = None
    if os.path.exists(wd.work):
        writer = _reopen(wd.work, plan, layout)
        if writer is None:
            wd.rejected.append("work.nc")
            log.warning("discarded a damaged, unreadable or outdated work file %s", wd.work)
            os.unlink(wd.work)
    if writer is None and os.path.exists(output) and same_layout(output, layout):
        shutil.copyfile(output, wd.work)          # the finished archive is the cache
        writer = _reopen(wd.work, plan, layout)
        if writer is None:
            wd.rejected.append(os.path.basename(output))
    if writer is None:
        writer = ArchiveWriter.create(wd.work, plan, layout, study_fp, owner=owner_name)
        if os.path.exists(output):
            writer.import_from(output)
    return writer


def _reopen(path, plan, layout):
    """The work file at ``path`` reopened, or ``None`` when it does not open, has another
    layout, or is damaged (bit rot, a foreign write: its chunks cannot be trusted for
    read-modify-write)."""
    writer = ArchiveWriter.open(path, plan, layout)
    if writer is not None and not writer.verify():
        writer.close()
        writer = None
    return writer


def _todo(writer, plan, run):
    """Set each output's ``todo`` (and a split output's ``part_todo``) from what the work
    file holds; count the reused kernel points, the total and the finished points."""
    for op in plan.outputs:
        done = writer.done_mask(op)
        if op.split:              # points computed in parts: which parts are left
            done, op.part_todo = writer.prepare_parts(op, done)
        op.todo = np.flatnonzero(~done).astype(np.int64)
        if op.output.needs_kernel:        # the counts are of kernel work (as before)
            run.reused += int(done.sum())
    run.total = sum(op.n for op in plan.outputs)
    run.finished = run.total - sum(op.todo.size for op in plan.outputs)


def _analytic_outputs(writer, plan) -> int:
    """The analytic outputs: vectorised, in this process, in bounded chunks; returns the
    number of failed points."""
    failed = 0
    for op in plan.outputs:
        if op.output.needs_kernel or op.todo.size == 0:
            continue
        for t in _analytic_tasks(op):
            knobs, method = op.combo(int(t.index[0] // op.n_param))
            res = compute_task(op.name, op.columns(t.index), knobs, method)
            failed += writer.write_task(op, t.index, res)[1]
    return failed


def _stream(run, writer, plan, wd, ctx, output):
    """The kernel tasks on the executor the plan chooses, written as they finish.  On
    Ctrl-C or an error the finished tasks are kept for the resume."""
    tasks = plan.tasks()
    run.tasks = len(tasks)
    if not tasks:
        return
    kind, why = plan.choose_executor()
    run.executor = get_executor(kind)(ctx)
    run.scheduler = run.executor.start(tasks)
    log.info("executor: %s (%s)", kind, why)
    progress = Progress(sum(op.todo.size for op in plan.outputs if op.output.needs_kernel),
                        enabled=not ctx.quiet, auto=ctx.quiet is None)
    stream = run.executor.stream(tasks)
    try:
        _write_results(run, writer, plan, wd, stream, progress)
    except BaseException as exc:
        # Ctrl-C, or an error in this process: the tasks whose data are written are
        # kept for the resume (their statuses after a sync); a second error while
        # doing so (e.g. the disk is full) must not hide the first
        try:
            writer.commit()
        except Exception:
            log.warning("could not save the last %d tasks' statuses", writer.pending)
        if isinstance(exc, KeyboardInterrupt):
            raise StudyInterrupted(output, run.written, run.computed) from None
        raise
    finally:
        progress.close()
        stream.close()


def _write_results(run, writer, plan, wd, stream, progress):
    """Write each finished task into the work file; statuses are committed at most every
    :data:`COMMIT_SECONDS` (and at the end)."""
    def commit():
        # the deferred tasks' statuses, after one sync of their data; only then do
        # they count as finished in the progress record
        writer.commit()
        wd.progress(run.finished + run.computed, run.total)
        return time.monotonic()

    last_commit = time.monotonic()
    for task, res in stream:
        op = plan.output_plan(task.output)
        # a part of a split point completes the point only with its last part
        n_done, n_failed = writer.write_task(op, task.index, res, task.part, defer=True)
        run.computed += n_done
        run.failed += n_failed
        run.task_seconds += float(res["seconds"])
        progress.update(n_done)
        del res                   # one task's results in the client at a time
        run.written += 1
        if time.monotonic() - last_commit >= COMMIT_SECONDS:
            last_commit = commit()
    commit()


def _finish(run, writer, spec, wd, start, study_fp, output, owner):
    """The run attributes and error tables; the work file becomes the archive."""
    end = _now()
    attrs = global_attrs(spec, study_fp)
    desc = run.scheduler
    attrs.update(start_time=start, end_time=end, scheduler=desc,
                 history=f"{end} tumblerstudy {package_version()} run "
                         f"{os.path.basename(spec.label)} ({desc})",
                 points_total=int(spec.n_points), points_computed=int(run.computed),
                 points_reused=int(run.reused), points_failed=int(run.failed), tasks=run.tasks,
                 parts_rejected=len(wd.rejected), task_seconds=round(run.task_seconds, 6))
    writer.finish(attrs)
    writer.close()
    wd.complete(check=owner.check)
    wd.remove()
    log.info("wrote %s: %d grid points, %d computed, %d reused, %d failed", output,
             spec.n_points, run.computed, run.reused, run.failed)


def _result(output, result):
    """What ``run_study`` returns: the attributes, or the dataset (loaded when small)."""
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


def _analytic_tasks(op):
    blocks = op.todo // max(op.n_param, 1)
    cuts = np.flatnonzero(np.diff(blocks)) + 1
    for seg in np.split(op.todo, cuts):
        for s in range(0, seg.size, ANALYTIC_CHUNK):
            yield Task(op.name, seg[s:s + ANALYTIC_CHUNK])
