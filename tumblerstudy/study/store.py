"""Durable storage: per-chunk part files, resume, and the atomic final archive.

Parts
    ``ARCHIVE.nc.parts/NAME-FP16-PTS16.npz``: one file per finished chunk of one
    output, written only by the client process (one writer; workers return
    results), to a temporary name in the same directory, flushed, fsync'ed,
    renamed over the final name, and the directory fsync'ed.  ``FP16`` is the start
    of the output fingerprint (:func:`tumblerstudy.study.plan.output_fingerprint`),
    ``PTS16`` a hash of the chunk's points.  Inside: ``__meta__`` (JSON: format,
    fingerprint, output, variable list), ``__points__`` (the parameter values of
    each row, bit-exact), ``__status__``/``__errors__`` and one array per
    variable.  The zip container checks its members' CRC32, so a truncated or
    damaged file fails to load.

Resume
    :meth:`PartStore.load` reads every part whose name carries the output's
    fingerprint; a part that does not open, whose metadata does not match, or whose
    arrays have the wrong shapes is rejected (deleted and counted) and its points
    recomputed.  Points are matched by their exact parameter values, so a grid that
    gained values reuses the old points.  Failed points are never reused: a rerun
    retries them.  The parts directory is kept after a successful run (it is the
    cache for extending the study); delete it when no longer needed.

Archive
    Written to a temporary file beside the target, fsync'ed and renamed over it:
    a failed or killed run never truncates an existing archive.  A lock file in the
    parts directory keeps two runs from writing the same study at once.
"""

from __future__ import annotations

import errno
import fcntl
import glob
import hashlib
import io
import json
import os
import tempfile
import uuid

import numpy as np

from .plan import PART_FORMAT, OutputPlan
from .spec import StudyError


def _fsync_dir(path):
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


def atomic_write_bytes(path, data: bytes):
    """Write ``data`` to ``path`` via a temporary file, fsync and rename."""
    d = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(d, f".{os.path.basename(path)}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    _fsync_dir(d)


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


def points_hash(points: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(points, dtype=np.float64).tobytes()).hexdigest()[:16]


class PartStore:
    """The part files of one archive (``ARCHIVE.parts/``)."""

    def __init__(self, archive_path, label="<study>"):
        self.archive = os.path.abspath(archive_path)
        self.dir = self.archive + ".parts"
        self.label = label
        self._lock_fh = None
        self.rejected = []       # file names of parts that failed validation
        self.written = 0

    # ---- locking
    def lock(self):
        try:
            os.makedirs(self.dir, exist_ok=True)
        except OSError as exc:
            raise StudyError(self.label, "output", f"cannot create {self.dir}: {exc.strerror}") from None
        fh = open(os.path.join(self.dir, ".lock"), "a")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            fh.close()
            if exc.errno in (errno.EAGAIN, errno.EACCES):
                raise StudyError(self.label, "output", "another run is writing this archive "
                                 f"({os.path.basename(self.dir)}/.lock is held)") from None
            raise
        self._lock_fh = fh

    def unlock(self):
        if self._lock_fh is not None:
            self._lock_fh.close()
            self._lock_fh = None

    # ---- writing
    def part_name(self, op: OutputPlan, points: np.ndarray) -> str:
        return f"{op.name}-{op.fingerprint[:16]}-{points_hash(points)}.npz"

    def write(self, op: OutputPlan, points: np.ndarray, results: dict, status: np.ndarray,
              errors: list, info: dict | None = None) -> str:
        """Store one finished chunk durably; returns the file name."""
        meta = {"format": PART_FORMAT, "fingerprint": op.fingerprint, "output": op.name,
                "variables": [v.name for v in op.output.variables], "n": int(points.shape[0]),
                "info": info or {}}
        arrays = {"__meta__": np.array(json.dumps(meta)),
                  "__points__": np.ascontiguousarray(points, dtype=np.float64),
                  "__status__": np.asarray(status, dtype=np.int8),
                  "__errors__": np.array([str(e) for e in errors], dtype=str)}
        for v in op.output.variables:
            arrays[f"v_{v.name}"] = np.asarray(results[v.name])
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        name = self.part_name(op, points)
        atomic_write_bytes(os.path.join(self.dir, name), buf.getvalue())
        self.written += 1
        return name

    # ---- reading
    def load(self, op: OutputPlan, extra_shape: dict) -> dict:
        """Valid stored results of ``op``: ``{points_row_bytes: {var: array}}`` (done points only)."""
        found = {}
        for path in sorted(glob.glob(os.path.join(self.dir, f"{op.name}-{op.fingerprint[:16]}-*.npz"))):
            rows = self._read(path, op, extra_shape)
            if rows is None:
                self.rejected.append(os.path.basename(path))
                try:
                    os.unlink(path)
                except OSError:
                    pass
                continue
            found.update(rows)
        return found

    def _read(self, path, op, extra_shape):
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}     # reading checks every member's CRC
            meta = json.loads(str(data["__meta__"]))
            if (meta.get("format") != PART_FORMAT or meta.get("fingerprint") != op.fingerprint
                    or meta.get("output") != op.name):
                return None
            pts = data["__points__"]
            n = pts.shape[0]
            if pts.ndim != 2 or pts.shape[1] != len(op.output.depends_on) or meta.get("n") != n:
                return None
            if os.path.basename(path) != self.part_name(op, pts):
                return None
            status = data["__status__"]
            if status.shape != (n,):
                return None
            out = {}
            arrays = {}
            for v in op.output.variables:
                a = data.get(f"v_{v.name}")
                want = (n, *[extra_shape[d] for d in v.dims])
                if a is None or a.shape != want:
                    return None
                arrays[v.name] = a
            for i in range(n):
                if status[i] == 0:
                    out[pts[i].tobytes()] = {k: a[i] for k, a in arrays.items()}
            return out
        except Exception:
            return None


def write_archive(ds, path):
    """Write ``ds`` as netCDF4 to ``path`` atomically (temporary file, fsync, rename)."""
    ap = os.path.abspath(path)
    d = os.path.dirname(ap)
    tmp = os.path.join(d, f".{os.path.basename(ap)}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")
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
    _fsync_dir(d)
