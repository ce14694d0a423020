"""The run lock of one archive: ``ARCHIVE.nc.parts/.lock``, removable without a race.

A lock file that its holder deletes is safe only if every taker checks, once it holds
the lock, that the file it locked is still the one at the path.  :class:`ArchiveLock`
does exactly that (``flock`` on the open file, then ``fstat`` == ``lstat`` of the path;
otherwise it closes and tries again), so the holder may delete the lock file -- and the
then empty work directory -- *before* it unlocks: a process that opened the old file
meanwhile finds it gone once it gets the lock and starts over on a new one; no two
processes ever hold "the" lock at once.

The lock file is opened with ``O_NOFOLLOW``: a symbolic link planted as ``.lock`` is
refused, never followed.  Where ``fcntl`` is missing (Windows) :mod:`filelock` is used
and the lock file is left in place.
"""

from __future__ import annotations

import errno
import os
import stat

try:  # pragma: no cover - platform
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

#: Tries before giving up when the lock file keeps being replaced under us.
TRIES = 20


class LockHeld(Exception):
    """Another process holds the lock."""


class LockRefused(Exception):
    """The lock path is not a plain file we may lock (a link, a directory, ...)."""


class ArchiveLock:
    def __init__(self, path):
        self.path = path
        self._fd = None
        self._fl = None

    @property
    def held(self) -> bool:
        return self._fd is not None or self._fl is not None

    def acquire(self, make_dir=None):
        """Take the lock (never waits).  ``make_dir()`` (re)creates the directory that
        holds the lock file; it is called again when a holder removed it meanwhile."""
        if fcntl is None:  # pragma: no cover - Windows
            from filelock import FileLock, Timeout

            if make_dir:
                make_dir()
            fl = FileLock(self.path, timeout=0)
            try:
                fl.acquire()
            except Timeout:
                raise LockHeld() from None
            self._fl = fl
            return
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        for _ in range(TRIES):
            if make_dir:
                make_dir()
            try:
                fd = os.open(self.path, flags, 0o644)
            except FileNotFoundError:
                continue                    # the directory went away: make it again
            except OSError as exc:
                if exc.errno in (errno.ELOOP, errno.EISDIR, errno.ENXIO, errno.EMLINK):
                    raise LockRefused(f"{self.path} is not a plain lock file") from None
                raise
            try:
                st = os.fstat(fd)
                if not stat.S_ISREG(st.st_mode):
                    raise LockRefused(f"{self.path} is not a plain lock file")
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise LockHeld() from None
                try:
                    cur = os.lstat(self.path)
                except FileNotFoundError:
                    cur = None
                if cur is not None and (cur.st_dev, cur.st_ino) == (st.st_dev, st.st_ino):
                    self._fd, fd = fd, None
                    return
            finally:
                if fd is not None:
                    os.close(fd)
            # the holder removed (or replaced) the lock file after we opened it: retry
        raise LockHeld()

    def release(self, remove=False):
        """Unlock; with ``remove`` the lock file is unlinked first, while still held."""
        if self._fl is not None:  # pragma: no cover - Windows
            self._fl.release()
            self._fl = None
            return
        if self._fd is None:
            return
        try:
            if remove:
                try:
                    os.unlink(self.path)
                except OSError:
                    pass
        finally:
            fd, self._fd = self._fd, None
            try:
                fcntl.flock(fd, fcntl.LOCK_UN)
            finally:
                os.close(fd)
