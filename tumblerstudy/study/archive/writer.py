"""The work file of a run (:class:`ArchiveWriter`): created with every variable up
front, filled by region as tasks finish (data, sync, then status), finished with the
error tables and the run attributes.  Reopening a work file or an old archive and
finding what it already holds is :mod:`.resume`; the store (:mod:`..store`) does the
locking and the atomic rename."""

from __future__ import annotations

import json
import os

import numpy as np

from ..fingerprint import ARCHIVE_FORMAT
from ..spec.grid import tied_dims
from ..store import fsync_path
from .encoding import ALLOWED, EncodingError, cf_attr, create_coordinate, encode, out_of_range
from .layout import Layout, chunk_shape
from .regions import chunk_cache, fill_var, runs, slabs
from .resume import ResumeMixin

MAX_MESSAGES = 200
MAX_MESSAGE_CHARS = 400


def error_code(text: str) -> int:
    """A stable positive int32 code of an error text (0 means no error)."""
    import zlib

    return int(zlib.crc32(text.encode("utf-8")) % 2147483646) + 1


def _disk_full_or(exc: OSError, path) -> OSError:
    """``exc``, or an ENOSPC error when the filesystem of ``path`` has (almost) no space left."""
    import errno

    try:
        st = os.statvfs(os.path.dirname(os.path.abspath(path)) or ".")
        if st.f_bavail * st.f_frsize < 1 << 20:
            return OSError(errno.ENOSPC, "No space left on device", path)
    except (OSError, AttributeError):        # no statvfs (Windows): keep the original error
        pass
    return exc


#: Global attribute that marks a file written by ``compare -o`` (a copy with the
#: comparison), the only kind of existing file ``compare -o`` may replace.
COMPARE_OUTPUT_ATTR = "compare_output_of"


class ArchiveWriter(ResumeMixin):
    """The work file of a run: created with every variable up front, filled by region."""

    def __init__(self, path, plan, layout: Layout, nc):
        self.path = path
        self.plan = plan
        self.layout = layout
        self.nc = nc
        self.messages = {op.name: {} for op in plan.outputs}
        self._pending = []
        self.damaged = False
        self._part_ok = {}      # split outputs: (n, parts) bool, parts intact on disk
        self._pst = {}          # split outputs: (n, parts) int8 part status of this run
        self._perr = {}         # split outputs: {point: {part: error text}} until complete

    # ---- create / open
    @classmethod
    def create(cls, path, plan, layout: Layout, study_fp: str, owner: str | None = None):
        import netCDF4

        try:
            nc = netCDF4.Dataset(path, "w", format="NETCDF4")
        except PermissionError as exc:
            # HDF5 reports a full disk at file creation as EACCES; we made this directory
            # ourselves, so tell the user what is really wrong
            raise _disk_full_or(exc, path) from None
        nc.set_auto_maskandscale(False)       # raw values in and out: no masked-array copies
        try:
            for d, n in layout.dims.items():
                nc.createDimension(d, n)
            for name, (dims, vals, attrs) in layout.coords.items():
                create_coordinate(nc, name, dims, vals, attrs)
            for name, v in layout.vars.items():
                shape = tuple(layout.dims[d] for d in v["dims"])
                chunks = chunk_shape(shape, v["dtype"].itemsize, 0, v.get("split"))
                kw = dict(zlib=v["zlib"], complevel=1, shuffle=v["zlib"], fletcher32=True)
                if chunks:
                    kw["chunksizes"] = chunks
                else:
                    kw = {}
                fill = v["fill"]
                if v["dtype"].str[1:] not in ALLOWED:    # the policy decided every type
                    raise EncodingError(f"archive variable {name}: type {v['dtype']} is not CF-1.8")
                var = nc.createVariable(name, v["dtype"], v["dims"],
                                        fill_value=(fill if fill is not None else None), **kw)
                var.setncatts({k: cf_attr(a) for k, a in v["attrs"].items()})
                chunk_cache(var)
                if "init" in v:
                    fill_var(var, shape, v["init"], v["dtype"])
            nc.setncatts({"tumblerstudy_layout": layout.fingerprint(),
                          "tumblerstudy_archive_format": ARCHIVE_FORMAT,
                          "study_fingerprint": study_fp, "tumblerstudy_complete": np.int8(0)})
            if owner is not None:       # whose work file this is (see guard.check_work_file)
                nc.setncattr("title", owner)
            nc.sync()
        except BaseException:
            nc.close()
            raise
        return cls(path, plan, layout, nc)

    @classmethod
    def open(cls, path, plan, layout: Layout):
        """Reopen an unfinished work file (or a copy of a finished archive); ``None`` if it
        does not open or does not have this layout."""
        import netCDF4

        try:
            nc = netCDF4.Dataset(path, "a")
            nc.set_auto_maskandscale(False)
        except Exception:
            return None
        try:
            if getattr(nc, "tumblerstudy_layout", None) != layout.fingerprint():
                nc.close()
                return None
            for name in layout.vars:
                chunk_cache(nc[name])
            return cls(path, plan, layout, nc)
        except Exception:
            nc.close()
            return None

    def _sync(self):
        self.nc.sync()
        fsync_path(self.path)

    def write_task(self, op, idx, res, part=None, defer=False):
        """Write one finished task (``res`` from ``compute_task``); data, sync, then status.

        Returns ``(points completed, of which failed)``.  ``part``: the part ``k`` of the
        single point ``idx`` of a split output (:meth:`_write_part`).  ``defer``: write the
        data and error codes now but the status only at the next :meth:`commit` (one sync
        for several tasks: a sync compresses and checksums every chunk the tasks touched,
        so syncing after each of many small tasks rewrites shared chunks again and again).
        Until then the task is not finished: a kill before the commit recomputes it."""
        if part is not None:
            return self._write_part(op, int(idx[0]), int(part), res)
        codes = np.zeros(len(idx), dtype=np.int32)
        table = self.messages[op.name]
        res = self._unstorable(op, res)
        errors = res["errors"]
        for j in np.flatnonzero(np.asarray(res["status"])):      # O(failed), not O(task)
            e = errors[int(j)]
            if True:
                codes[j] = error_code(e)
                if len(table) < MAX_MESSAGES:
                    table.setdefault(int(codes[j]), e[:MAX_MESSAGE_CHARS])
        for v in op.output.variables:
            self._write(op, v.name, idx, np.asarray(res["results"][v.name]), v)
        self._write(op, f"{op.name}_error", idx, codes, None)
        self._pending.append((op, np.asarray(idx), np.asarray(res["status"], dtype=np.int8)))
        if not defer:
            self.commit()
        return len(idx), int(np.count_nonzero(res["status"]))

    def _unstorable(self, op, res):
        """``res`` with the points whose integer results do not fit the stored type (int32
        for int64) failed, their values missing: the policy's range check fails points, as
        an unstorable result does, instead of stopping the run."""
        bad = np.zeros(len(res["status"]), dtype=bool)
        why = {}
        for v in op.output.variables:
            data = np.asarray(res["results"][v.name])
            over = out_of_range(data, self.nc[v.name].dtype)
            if over is not None and over.any():
                for j in np.flatnonzero(over & ~bad):
                    why[int(j)] = (f"{op.name}: EncodingError: archive variable {v.name}: a value "
                                   f"does not fit {self.nc[v.name].dtype} (the archive stores "
                                   f"CF-1.8 types)")
                bad |= over
        if not bad.any():
            return res
        status = np.asarray(res["status"], dtype=np.int8).copy()
        errors = list(res["errors"])
        results = {}
        for v in op.output.variables:
            data = np.array(res["results"][v.name])
            data[bad] = v.missing()
            results[v.name] = data
        for j, text in why.items():
            if not status[j]:
                status[j], errors[j] = 1, text
        return {**res, "status": status, "errors": errors, "results": results}

    @property
    def pending(self) -> int:
        """Tasks written by ``write_task(..., defer=True)`` whose status is not yet on disk."""
        return len(self._pending)

    def commit(self):
        """Make the deferred tasks finished: sync + fsync their data, then write their
        statuses, sync + fsync (status strictly after data, as for every task)."""
        if not self._pending:
            return
        self._sync()
        for op, idx, st in self._pending:
            self._write(op, f"{op.name}_status", idx, st, None)
        self._pending = []
        self._sync()

    def _part_tail(self, op, v, k):
        """Keys of the extra dims of ``v`` for part ``k`` (``None``: not written by part ``k``)."""
        sd = op.output.split_dim
        if sd not in v.dims:
            return () if k == 0 else None
        a, b = op.part_bounds(k)
        return tuple(slice(a, b) if d == sd else slice(None) for d in v.dims)

    def _write_part(self, op, i, k, res):
        """Part ``k`` of point ``i``: its data, sync; its part status, sync; when it is the
        point's last part, the point's error code and status (after a failed part: every
        part marked failed, then the point's data set missing, as an unsplit failure)."""
        idx = np.array([i], dtype=np.int64)
        psname = f"{op.name}_part_status"
        for v in op.output.variables:
            tail = self._part_tail(op, v, k)
            if tail is not None:
                self._write(op, v.name, idx, np.asarray(res["results"][v.name]), v, tail)
        self._sync()
        st = np.int8(1 if int(res["status"][0]) else 0)
        if st:
            self._perr[op.name].setdefault(i, {})[k] = res["errors"][0]
        self._write(op, psname, idx, np.array([[st]], dtype=np.int8), None, (slice(k, k + 1),))
        self._sync()
        pst = self._pst[op.name]
        pst[i, k] = st
        if (pst[i] < 0).any():
            return 0, 0
        failed = bool((pst[i] == 1).any())
        code = 0
        if failed:
            pst[i] = 1
            self._write(op, psname, idx, np.ones((1, op.parts), dtype=np.int8), None)
            self._sync()
            extra = op.output.extra_dims(op.combo(i // max(op.n_param, 1))[0])
            for kk in range(op.parts):
                a, b = op.part_bounds(kk)
                for v in op.output.variables:
                    tail = self._part_tail(op, v, kk)
                    if tail is not None:
                        shape = tuple(b - a if d == op.output.split_dim else extra[d] for d in v.dims)
                        self._write(op, v.name, idx, np.full((1,) + shape, v.missing(), dtype=v.dtype),
                                    v, tail)
            self._sync()
            errs = self._perr[op.name].pop(i, {}) or {0: f"{op.name}: a part failed"}
            text = errs[min(errs)]
            code = error_code(text)
            if len(self.messages[op.name]) < MAX_MESSAGES:
                self.messages[op.name].setdefault(code, text[:MAX_MESSAGE_CHARS])
        self._write(op, f"{op.name}_error", idx, np.array([code], dtype=np.int32), None)
        self._sync()
        self._write(op, f"{op.name}_status", idx, np.array([int(failed)], dtype=np.int8), None)
        self._sync()
        return 1, int(failed)

    def _write(self, op, name, idx, data, var_decl, tail=()):
        var = self.nc[name]
        data = encode(name, data, var.dtype)       # the policy: every value written goes here
        spec = self.plan.spec
        nsw = len(op.sweep_shape)
        for a, b, off in runs(idx):
            if spec.is_product:
                dropped = ()
                if var_decl is not None:
                    keep = set(tied_dims(op.output.variable_dims(var_decl), op.ties))
                    dropped = tuple(nsw + k for k, p in enumerate(op.param_dims) if p not in keep)
                for sl, n in slabs(a, b, op.shape):
                    piece = data[off:off + n].reshape(tuple(s.stop - s.start for s in sl) + data.shape[1:])
                    off += n
                    skip = False
                    for ax in sorted(dropped, reverse=True):
                        if sl[ax].start > 0:
                            skip = True
                            break
                        piece = np.take(piece, 0, axis=ax)
                    if skip:
                        continue
                    key = tuple(s for k, s in enumerate(sl) if k not in dropped)
                    var[key + tail] = piece
            else:
                for sl, n in slabs(a, b, op.shape):
                    piece = data[off:off + n]
                    off += n
                    u = sl[-1]
                    cases = np.flatnonzero((op.inverse >= u.start) & (op.inverse < u.stop))
                    if cases.size == 0:
                        continue
                    rows = piece.reshape(tuple(s.stop - s.start for s in sl) + data.shape[1:])
                    rows = np.take(rows, op.inverse[cases] - u.start, axis=nsw)
                    var[tuple(sl[:-1]) + (cases,) + tail] = rows

    # ---- finish
    def finish(self, attrs: dict):
        """Write the error tables and the run attributes; the file is then complete."""
        self.commit()
        for op in self.plan.outputs:
            self.nc[f"{op.name}_error"].setncattr(
                "error_table", json.dumps({str(k): v for k, v in sorted(self.messages[op.name].items())}))
        self.nc.setncatts({k: cf_attr(v) for k, v in attrs.items()})
        if COMPARE_OUTPUT_ATTR in self.nc.ncattrs():   # a run's archive is never a compare copy
            self.nc.delncattr(COMPARE_OUTPUT_ATTR)
        self.nc.setncatts({"tumblerstudy_complete": np.int8(1)})
        self.nc.sync()

    def close(self):
        try:
            self.nc.close()
        except Exception:
            pass
