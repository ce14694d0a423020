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

import errno
import glob
import json
import os
import shutil
import stat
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
    def _make_dir(self):
        try:
            os.makedirs(self.dir, exist_ok=True)
        except OSError as exc:
            raise StudyError(self.label, "output", f"cannot create {self.dir}: {exc.strerror}") from None
        st = os.lstat(self.dir)
        if not stat.S_ISDIR(st.st_mode):
            raise StudyError(self.label, "output", f"{self.dir} exists and is not a directory of part "
                             "files")

    def lock(self):
        """Take the run lock (:mod:`.lock`); refuse in one line if it is held or is not a
        plain file, or if a file of the work directory is a link (never followed)."""
        from .lock import ArchiveLock, LockHeld, LockRefused

        lk = ArchiveLock(os.path.join(self.dir, ".lock"))
        try:
            lk.acquire(self._make_dir)
        except LockHeld:
            raise StudyError(self.label, "output", "another run is writing this archive "
                             f"({os.path.basename(self.dir)}/.lock is held)") from None
        except LockRefused:
            raise StudyError(self.label, "output", f"{os.path.basename(self.dir)}/.lock is not a "
                             "plain file (a link?); remove it") from None
        self._lock = lk
        try:
            self.check_entries()
        except BaseException:
            self.unlock()
            raise
        self.clean_leftovers()

    def check_entries(self):
        """Refuse (one line) a work directory whose work file or progress record is a
        symbolic link, a hard link or not a regular file: it is never followed, read or
        replaced (the file it points to stays untouched)."""
        for name in ("work.nc", "progress.json"):
            p = os.path.join(self.dir, name)
            try:
                st = os.lstat(p)
            except FileNotFoundError:
                continue
            bad = ("a symbolic link" if stat.S_ISLNK(st.st_mode) else
                   "not a regular file" if not stat.S_ISREG(st.st_mode) else
                   "a hard link to another file" if st.st_nlink > 1 else None)
            if bad:
                raise StudyError(self.label, "output", f"{os.path.basename(self.dir)}/{name} is {bad}; "
                                 "it is not followed or replaced: remove it to run")

    def unlock(self):
        """Unlock.  The lock file, and the work directory if nothing else is left in it,
        are removed while the lock is still held (:mod:`.lock` makes that safe for any
        other taker), so no lock is left behind."""
        if self._lock is None:
            return
        lk, self._lock = self._lock, None
        try:
            os.unlink(lk.path)
            if not os.listdir(self.dir):
                os.rmdir(self.dir)
        except OSError:
            pass
        finally:
            lk.release()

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
    def complete(self, check=None):
        """fsync the finished work file and rename it over the archive (after ``check()``,
        the last look at the target, under the lock)."""
        self.check_entries()
        if not os.path.lexists(self.work):
            # someone removed the work directory during the run: an environment fault
            raise OSError(errno.EIO, f"the work file was removed during the run ({self.dir}); "
                          "nothing was replaced, rerun to compute the study again")
        fd = os.open(self.work, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        if check is not None:
            check()
        os.replace(self.work, self.archive)
        fsync_path(os.path.dirname(self.archive))

    def remove(self):
        """Remove the work directory's files (never following a link), then unlock: the
        lock file and the directory go last, while the lock is still held."""
        if self._lock is not None:
            for name in os.listdir(self.dir):
                p = os.path.join(self.dir, name)
                if name == ".lock":
                    continue
                try:
                    if stat.S_ISDIR(os.lstat(p).st_mode):
                        shutil.rmtree(p, ignore_errors=True)
                    else:
                        os.unlink(p)
                except OSError:
                    pass
        self.unlock()


def write_archive(ds, path, check=None):
    """Write ``ds`` as netCDF4 to ``path`` atomically (temporary file, fsync, rename);
    ``check()``, the last look at the target, runs just before the rename."""
    ap = os.path.abspath(path)
    tmp = _tmp_name(ap)
    try:
        from .archive.encoding import xarray_encoding     # the archive's one encoding policy

        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=xarray_encoding(ds))
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        if check is not None:
            check()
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
