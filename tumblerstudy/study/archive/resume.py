"""Resume: what a reopened work file (or a copy of a finished archive) already holds --
the points whose status is *done* and whose data read back intact (every chunk passes
its fletcher32 check), the parts of split points, and the points of an old archive of
another grid that can be copied in (:meth:`ResumeMixin.import_from`)."""

from __future__ import annotations

import math

import numpy as np

from . import regions
from .regions import as_slice, bad_chunks, copy_region, index_len, read_blocks


class ResumeMixin:
    """The resume half of :class:`~.writer.ArchiveWriter` (it provides ``nc``, ``plan``,
    ``layout``, ``damaged``, ``_part_ok``, ``_pst``, ``_perr``, ``_write`` and ``_sync``)."""

    # ---- status and damage
    def done_mask(self, op) -> np.ndarray:
        """``(op.n,)`` bool: points whose status is *done* and whose data read back intact.

        Reads every chunk once, in blocks of at most :data:`READ_BLOCK_BYTES` (memory stays
        bounded however big a variable is); a block that fails is re-read chunk by chunk
        and only the points (and, for a split output, the parts) of the damaged chunks
        lose their done state.  For a split output :meth:`prepare_parts` then gives the
        parts left to compute."""
        self._part_ok.pop(op.name, None)
        try:
            st = np.asarray(self.nc[f"{op.name}_status"][:]).astype(np.int8)
        except Exception:
            self.damaged = True
            return np.zeros(op.n, dtype=bool)
        if not self.plan.spec.is_product:
            st = self._case_to_unique(op, st)
        done = st.reshape(-1) == 0
        names = [v.name for v in op.output.variables] + [f"{op.name}_error"]
        part_ok = None
        if op.split:
            psname = f"{op.name}_part_status"
            names.append(psname)
            try:
                ps = np.asarray(self.nc[psname][:]).astype(np.int8)
            except Exception:
                self.damaged = True
                ps = np.full(self.nc[psname].shape, -1, dtype=np.int8)
            if not self.plan.spec.is_product:
                ps = self._case_to_unique(op, ps)
            part_ok = (ps.reshape(op.n, op.parts) == 0) | done[:, None]
            self._part_ok[op.name] = part_ok
        if not (done.any() or (part_ok is not None and part_ok.any())):
            return done
        # damage detection: every chunk of every variable must pass its fletcher32 check
        sd = op.output.split_dim
        for name in names:
            var = self.nc[name]
            vdims = self.layout.vars[name]["dims"]
            for key in bad_chunks(var):
                self.damaged = True
                pts = self._points_of(op, name, key)
                done[pts] = False
                if part_ok is None:
                    continue
                if name == f"{op.name}_part_status":
                    ks = np.arange(key[-1].start, key[-1].stop)
                elif sd in vdims:
                    s = key[vdims.index(sd)]
                    ks = np.arange(s.start // op.part_len, (s.stop - 1) // op.part_len + 1)
                elif name == f"{op.name}_error":
                    ks = np.arange(op.parts)
                else:
                    ks = np.array([0])            # variables without the dim come with part 0
                part_ok[np.ix_(pts, ks)] = False
        return done

    def prepare_parts(self, op, done):
        """For a split output after :meth:`done_mask`: ``(done, part_todo)``.

        A point whose parts are all written (and intact) but whose status is missing (a
        run killed between its last part and its status) gets its status now, without
        computing anything.  The points left to compute get status ``-1`` and their parts
        to compute part status ``-1`` (synced) before any of them is rewritten, so a status
        never says *done* over data being rewritten.  ``part_todo``: ``(n, parts)`` bool."""
        ok = self._part_ok.get(op.name)
        if ok is None:
            ok = np.broadcast_to(done[:, None], (op.n, op.parts)).copy()
        done = done.copy()
        fin = ~done & ok.all(axis=1)
        if fin.any():
            idx = np.flatnonzero(fin)
            self._write(op, f"{op.name}_error", idx, np.zeros(idx.size, dtype=np.int32), None)
            self._sync()
            self._write(op, f"{op.name}_status", idx, np.zeros(idx.size, dtype=np.int8), None)
            self._sync()
            done[fin] = True
        redo = np.flatnonzero(~done)
        if redo.size:
            self._write(op, f"{op.name}_status", redo, np.full(redo.size, -1, dtype=np.int8), None)
            self._sync()
            self._write(op, f"{op.name}_part_status", redo,
                        np.where(ok[redo], 0, -1).astype(np.int8), None)
            self._sync()
        self._pst[op.name] = np.where(ok, 0, -1).astype(np.int8)
        self._pst[op.name][done] = 0
        self._perr[op.name] = {}
        return done, ~ok & ~done[:, None]

    def verify(self) -> bool:
        """Read every chunk of every variable and attribute once; ``False`` on any failure
        (a damaged HDF5 chunk fails its fletcher32 check).  Memory: one read block."""
        try:
            for name, (dims, vals, _) in self.layout.coords.items():
                if not np.array_equal(np.asarray(self.nc[name][:]), vals):
                    self.damaged = True
            for name, var in self.nc.variables.items():
                var.ncattrs()
                for key in read_blocks(var):
                    var[key] if key else var[...]
        except Exception:
            self.damaged = True
        return not self.damaged

    def _points_of(self, op, name, key):
        """Flat point indices of ``op`` that the chunk ``key`` (slices) of ``name`` covers."""
        vdims = self.layout.vars[name]["dims"]
        gdims = op.sweep_dims + tuple(op.param_dims)
        if not gdims or tuple(vdims[:len(gdims)]) != gdims or len(key) < len(gdims):
            return np.arange(op.n)          # narrowed variables: recompute the output
        ranges = [np.arange(s.start, s.stop) for s in key[:len(gdims)]]
        if self.plan.spec.is_product:
            grid = np.meshgrid(*ranges, indexing="ij")
            return np.ravel_multi_index([g.ravel() for g in grid], op.shape)
        nsw = len(op.sweep_shape)
        if nsw:
            grid = np.meshgrid(*ranges[:nsw], indexing="ij")
            blocks = np.ravel_multi_index([g.ravel() for g in grid], op.sweep_shape)
        else:
            blocks = np.zeros(1, dtype=np.int64)
        uniq = np.unique(op.inverse[ranges[-1]])
        return (blocks[:, None] * op.n_param + uniq[None, :]).ravel()

    def _case_to_unique(self, op, st):
        """Case-indexed status -> unique-point status (done only if all its cases are);
        a trailing dim (the parts of a split output) is kept."""
        nb = int(math.prod(op.sweep_shape))
        ncase = op.inverse.size
        st = st.reshape(nb, ncase, -1)
        out = np.zeros((nb, op.n_param, st.shape[-1]), dtype=np.int8)
        for b in range(nb):
            bad = (st[b] != 0).astype(np.int8)
            np.maximum.at(out[b], op.inverse, bad)
        return out.reshape(-1) if st.shape[-1] == 1 else out.reshape(nb * op.n_param, -1)

    # ---- reuse of a previous archive (same outputs, grid possibly changed)
    def import_from(self, old_path) -> int:
        """Copy the done points of a finished archive at ``old_path`` whose output
        fingerprint matches and whose coordinates exist here; returns how many points."""
        import netCDF4

        if not self.plan.spec.is_product:
            return 0                        # cases: reuse only via an identical layout
        try:
            old = netCDF4.Dataset(old_path, "r")
        except Exception:
            return 0
        try:
            old.set_auto_mask(False)
            return sum(self._import_output(old, op) for op in self.plan.outputs)
        finally:
            old.close()

    def _import_output(self, old, op) -> int:
        """The done points of output ``op`` in the old archive ``old`` (same fingerprint,
        same dims) at coordinates this layout has: data and error codes, then statuses."""
        sname = f"{op.name}_status"
        if sname not in old.variables or \
                getattr(old[sname], "output_fingerprint", None) != op.fingerprint:
            return 0
        gdims = op.sweep_dims + tuple(op.param_dims)
        if tuple(old[sname].dimensions) != gdims:
            return 0
        maps = _coordinate_maps(self.nc, old, gdims)
        if not maps:
            return 0
        ost = np.asarray(old[sname][tuple(maps[d][1] for d in gdims)])
        ost = ost.reshape(tuple(index_len(maps[d][1], old[sname].shape[k])
                                for k, d in enumerate(gdims)))
        ok = ost == 0
        if not ok.any():
            return 0
        names = [v.name for v in op.output.variables] + [f"{op.name}_error"]
        if any(name not in old.variables
               or tuple(old[name].dimensions) != self.layout.vars[name]["dims"] for name in names):
            return 0
        for name in names:
            self._copy_variable(old, name, maps)
        self._sync()
        st = np.where(ok, np.int8(0), np.int8(-1))
        psname = f"{op.name}_part_status"
        if psname in self.layout.vars:       # a split output: its parts are done too
            self.nc[psname][tuple(maps[d][0] for d in gdims)] = np.repeat(
                st[..., None], self.nc[psname].shape[-1], axis=-1)
            self._sync()
        self.nc[sname][tuple(maps[d][0] for d in gdims)] = st
        self._sync()
        return int(ok.sum())

    def _copy_variable(self, old, name, maps):
        """Variable ``name`` of ``old`` at the mapped coordinates (bounded blocks when big)."""
        vdims = self.layout.vars[name]["dims"]
        kn = tuple(maps[d][0] if d in maps else slice(None) for d in vdims)
        ko = tuple(maps[d][1] if d in maps else slice(None) for d in vdims)
        var_old = old[name]
        nbytes = var_old.dtype.itemsize * math.prod(index_len(k, n) for k, n in zip(ko, var_old.shape))
        if nbytes <= regions.READ_BLOCK_BYTES or not var_old.shape:
            self.nc[name][kn] = var_old[ko]
        else:
            copy_region(self.nc[name], var_old, kn, ko)


def _coordinate_maps(nc, old, gdims):
    """``{dim: (new index, old index)}`` (slices where contiguous) of the coordinate values
    of ``gdims`` found in both files; ``None`` if a dim has no value in common."""
    maps = {}
    for d in gdims:
        if d not in nc.variables or d not in old.variables:
            return None
        ov = np.asarray(old[d][:])
        nv = np.asarray(nc[d][:])
        pos = {float(x): i for i, x in enumerate(ov)}
        ni = [i for i, x in enumerate(nv) if float(x) in pos]
        if not ni:
            return None
        maps[d] = (as_slice(np.array(ni, dtype=np.int64)),
                   as_slice(np.array([pos[float(nv[i])] for i in ni], dtype=np.int64)))
    return maps
