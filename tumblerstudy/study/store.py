"""Durable storage: the work file, resume, damage detection, locking, atomic completion.

Work directory ``ARCHIVE.nc.parts/`` (beside the archive, same filesystem)
    ``work.nc``
        the archive being filled: every variable created up front
        (:class:`~tumblerstudy.study.archive.ArchiveWriter`); the client -- the only
        writer -- writes each finished task into its region: the data and the error
        codes, ``sync`` + ``fsync``, then the task's status values, ``sync`` +
        ``fsync``.  A point counts as done only when its status says so, and its data
        were durable before its status was written, so a SIGKILL anywhere loses at
        most the tasks not yet written.
    ``progress.json``
        ``{"done": points with a status, "total": ...}``, rewritten after each task (for
        monitors and tests; never read by the engine).
    ``.lock``
        held (:mod:`filelock`, every platform) for the whole run: a second run on the
        same archive is refused with one line.

Resume
    A rerun reopens ``work.nc`` if its layout fingerprint (grid, outputs, knobs, method,
    format) matches; every done point is kept after its data pass the fletcher32
    checksums of their HDF5 chunks (a chunk that fails -- a damaged file -- has its points
    recomputed).  A work file that does not open or has another layout is discarded.
    Failed points are retried.  A point of a split output (computed in parts,
    :func:`~tumblerstudy.study.plan.part_layout`) resumes part by part:
    ``NAME_part_status`` says which parts are durable, and only the others are computed.
    Without a work file, a finished archive at the target
    path is the cache: its done points whose output fingerprint and coordinates match
    are copied into the new work file (so growing a grid reuses every point that still
    exists), and only the rest is computed.

Completion
    When every point has a status, the run attributes and error tables are written,
    the work file is closed, fsync'ed and renamed over the archive (``os.replace``):
    the archive at the target path is always a complete one (the old one or the new
    one), never half written.  The work directory is then removed.  Leftovers of
    killed writes (``.ARCHIVE.tmp-*`` temporary files of this archive) are removed
    under the lock.
"""

from __future__ import annotations

import glob
import json
import os
import shutil
import tempfile
import uuid

from .errors import StudyError


def fsync_path(path):
    """fsync a file or a directory by path (errors ignored: some filesystems refuse)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some filesystems refuse directory fsync
        pass
    finally:
        os.close(fd)


def _tmp_name(path):
    d = os.path.dirname(os.path.abspath(path))
    return os.path.join(d, f".{os.path.basename(path)}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")


def atomic_write_bytes(path, data: bytes, durable: bool = True):
    """Write ``data`` to ``path`` via a temporary file, (fsync) and rename."""
    tmp = _tmp_name(path)
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            if durable:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    if durable:
        fsync_path(os.path.dirname(os.path.abspath(path)))


def check_writable(path, label):
    """Raise :class:`StudyError` (key ``output``) unless an archive can be written at ``path``."""
    ap = os.path.abspath(path)
    d = os.path.dirname(ap)
    if os.path.isdir(ap):
        raise StudyError(label, "output", f"{path} is a directory")
    if not os.path.isdir(d):
        raise StudyError(label, "output", f"cannot write {path}: directory {os.path.dirname(path) or '.'} "
                         "does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(ap)}.probe-", dir=d)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise StudyError(label, "output", f"cannot write {path}: {exc.strerror or exc}") from None
    if os.path.exists(ap) and not os.access(ap, os.W_OK):
        raise StudyError(label, "output", f"cannot write {path}: existing file is read-only")


class WorkDir:
    """The work directory of one archive (``ARCHIVE.parts/``): lock, work file, progress."""

    def __init__(self, archive_path, label="<study>"):
        self.archive = os.path.abspath(archive_path)
        self.dir = self.archive + ".parts"
        self.work = os.path.join(self.dir, "work.nc")
        self.label = label
        self._lock = None
        self.rejected = []       # what damage detection threw away (for the log and attrs)

    # ---- locking
    def lock(self):
        from filelock import FileLock, Timeout

        try:
            os.makedirs(self.dir, exist_ok=True)
        except OSError as exc:
            raise StudyError(self.label, "output", f"cannot create {self.dir}: {exc.strerror}") from None
        lk = FileLock(os.path.join(self.dir, ".lock"), timeout=0)
        try:
            lk.acquire()
        except Timeout:
            raise StudyError(self.label, "output", "another run is writing this archive "
                             f"({os.path.basename(self.dir)}/.lock is held)") from None
        self._lock = lk
        self.clean_leftovers()

    def unlock(self):
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def clean_leftovers(self):
        """Remove temporary files of killed writes of this archive (we hold the lock)."""
        base = os.path.basename(self.archive)
        d = os.path.dirname(self.archive)
        for pat in (os.path.join(d, f".{glob.escape(base)}.tmp-*"),
                    os.path.join(glob.escape(self.dir), ".*.tmp-*"),
                    os.path.join(glob.escape(self.dir), "*.npz")):      # parts of format 1
            for f in glob.glob(pat):
                try:
                    os.unlink(f)
                except OSError:
                    pass

    # ---- progress
    def progress(self, done, total):
        try:
            atomic_write_bytes(os.path.join(self.dir, "progress.json"),
                               json.dumps({"done": int(done), "total": int(total)}).encode(),
                               durable=False)
        except OSError:  # pragma: no cover - monitoring only
            pass

    # ---- completion
    def complete(self):
        """fsync the finished work file and rename it over the archive; remove the directory."""
        with open(self.work, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(self.work, self.archive)
        fsync_path(os.path.dirname(self.archive))

    def remove(self):
        """Remove the work directory (after completion; the lock file goes last)."""
        self.unlock()
        shutil.rmtree(self.dir, ignore_errors=True)


def write_archive(ds, path):
    """Write ``ds`` as netCDF4 to ``path`` atomically (temporary file, fsync, rename)."""
    ap = os.path.abspath(path)
    tmp = _tmp_name(ap)
    try:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4")
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, ap)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    fsync_path(os.path.dirname(ap))


# older name, kept for importers
PartStore = WorkDir
