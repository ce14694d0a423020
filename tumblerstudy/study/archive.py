"""The archive: its CF layout, the streaming writer, and reading archives back.

Layout (one netCDF4 file per study; details and the reasons in ``docs/archive.md``)
    * **Coordinates.**  Every parameter the study file names is a *dimension
      coordinate* (float64, ``units``, ``long_name``, no ``_FillValue``), also when it
      holds a single value (size-1 dimension), so archives of one study family
      concatenate and ``combine_by_coords``.  With ``[[cases]]`` the dimension is
      ``case`` (int32) and the parameters are auxiliary coordinates along it.
      Swept knobs and method settings (``periods = [100, 200]``, ``dt = [...]``) are
      dimension coordinates named after the knob.  Extra dimensions (``tracer`` ...)
      carry the output's coordinates, integers as int32.
    * **Data variables** carry the sweep dimensions, the parameter dimensions they
      depend on (order ``eps_z, eps_x, theta_z, theta_x, rbar``) and their extra
      dimensions; attributes ``long_name``, ``units``, ``description``, ``output``,
      ``output_knobs`` (JSON), ``ancillary_variables`` (the output's status and error
      code).  Floating variables are NaN where their point failed.
    * **Bookkeeping per output** ``NAME``: ``NAME_status`` (int8; CF ``flag_values``
      ``-1 0 1`` = ``not_computed done failed``) and ``NAME_error`` (int32 code, 0 = no
      error, else a hash of the text, the same in every archive) whose attribute
      ``error_table`` (JSON) maps codes to texts.  :func:`error_text` turns them back
      into strings; no vlen strings anywhere.
    * **Storage.**  Every data variable is chunked (chunks of about 1 MiB, whole
      extra dimensions first: one grid point's record is one read) with fletcher32
      checksums (a damaged chunk fails to read instead of returning garbage; resume
      relies on it); integer variables are zlib level 1 + shuffle compressed, floating
      ones only under ``[run] compression = "zlib"`` (:func:`_compress`).  The variables of a *split* output
      (its points computed in parts along ``split_dim``, :func:`~.plan.part_layout`)
      are chunked along that dim by a length that divides the part length (each part
      writes whole chunks), balanced between reading one element's record and one
      record entry across elements; ``NAME_part_status`` (int8, over the grid dims and
      ``NAME_part``) records each part (status after its data), ``NAME_part`` holds the
      first index of each part.
    * **Global attributes**: ``Conventions``, ``title``, ``history``, ``source``,
      ``references``, versions and the package commit (from the package's own
      metadata), the study text and fingerprints, the method, the outputs, the run
      times, ``host``, ``scheduler`` and the run counts (int32).

Writing (:class:`ArchiveWriter`)
    The variables are created up front in a work file; the client writes each
    finished task into its region (status last, after the data are synced), and
    renames the work file over the target when every point has a status.  See
    :mod:`tumblerstudy.study.store` for resume, locking and atomic completion.
"""

from __future__ import annotations

import json
import math
import os
import platform
import socket
import subprocess

import numpy as np

from .. import __version__
from ..scenes.base import PARAM_ATTRS, PARAMS
from .spec import canonical, tied_dims
from .store import fsync_path

STATUS_FLAGS = np.array([-1, 0, 1], dtype=np.int8)
STATUS_MEANINGS = "not_computed done failed"
CHUNK_BYTES = 1 << 20
#: Variables with at least this many values per grid point are zlib-compressed.
ZLIB_MIN_RECORD = 16
#: cf_xarray ``custom_criteria`` that find the parameter coordinates (CF has no
#: standard names for them): ``with cf_xarray.set_options(custom_criteria=CF_CRITERIA):
#: ds.cf["eps_z"]``.
CF_CRITERIA = {p: {"long_name": "^" + PARAM_ATTRS[p]["long_name"].replace("(", r"\(")
                   .replace(")", r"\)") + "$"} for p in PARAMS}
REFERENCES = ("M. F. Christov, R. M. Lueptow, J. M. Ottino, R. Sturman, A study in three-dimensional "
              "chaotic dynamics: granular flow and transport in a bi-axial spherical tumbler, "
              "SIAM J. Appl. Dyn. Syst. 13 (2014)")


# --------------------------------------------------------------------------- metadata

def _dist_version(name) -> str:
    """Installed version of ``name`` from its metadata (no import: dask and distributed
    cost ~0.5 s to import, and a small study on threads never needs them)."""
    try:
        from importlib import metadata

        return metadata.version(name)
    except Exception:
        return ""


def versions() -> dict:
    import netCDF4
    import numba

    return {"tumblerstudy_version": package_version(), "numpy_version": np.__version__,
            "numba_version": numba.__version__, "xarray_version": _dist_version("xarray"),
            "dask_version": _dist_version("dask"), "distributed_version": _dist_version("distributed"),
            "netCDF4_version": netCDF4.__version__, "python_version": platform.python_version()}


def _distribution():
    """The installed distribution whose files contain this package, else ``None``."""
    try:
        from importlib import metadata

        dist = metadata.distribution("tumblerstudy")
    except Exception:
        return None
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        direct = json.loads(dist.read_text("direct_url.json") or "{}")
    except Exception:
        direct = {}
    if direct.get("dir_info", {}).get("editable"):
        url = direct.get("url", "")
        src = url[7:] if url.startswith("file://") else ""
        if src and os.path.abspath(os.path.join(src, "tumblerstudy")) != here:
            return None                 # an editable install of another checkout
        return dist, direct
    try:
        loc = os.path.abspath(str(dist.locate_file("tumblerstudy")))
    except Exception:
        return None
    return (dist, direct) if loc == here else None


def package_version() -> str:
    d = _distribution()
    return d[0].version if d else __version__


def package_commit() -> str:
    """The commit this package was built from: the install's ``direct_url.json`` (pip
    records it for VCS installs), else -- only for a source checkout of tumblerstudy
    itself (``pyproject.toml`` naming it beside the package) -- ``git rev-parse``;
    never the commit of a repository that merely surrounds the install."""
    d = _distribution()
    if d and d[1].get("vcs_info", {}).get("commit_id"):
        return str(d[1]["vcs_info"]["commit_id"])
    pkg = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    root = os.path.dirname(pkg)
    try:
        with open(os.path.join(root, "pyproject.toml"), encoding="utf-8") as fh:
            if 'name = "tumblerstudy"' not in fh.read():
                return ""
        r = subprocess.run(["git", "rev-parse", "--show-toplevel", "HEAD"], cwd=root,
                           capture_output=True, text=True, timeout=5)
        if r.returncode != 0:
            return ""
        top, head = r.stdout.split()[:2]
        return head if os.path.realpath(top) == os.path.realpath(root) else ""
    except (OSError, ValueError, subprocess.SubprocessError):
        return ""


def _cf_attr(v):
    """Attribute values as CF likes them: no int64, no bool, arrays as small ints."""
    if isinstance(v, (bool, np.bool_)):
        return np.int8(v)
    if isinstance(v, (int, np.integer)):
        return np.int32(v) if -2**31 <= int(v) < 2**31 else np.float64(v)
    if isinstance(v, np.ndarray) and v.dtype.kind in "iu" and v.dtype.itemsize > 4:
        return v.astype(np.int32)
    return v


def global_attrs(spec, study_fp: str) -> dict:
    a = {"Conventions": "CF-1.8", "title": spec.name,
         "description": spec.description or spec.name,
         "source": "tumblerstudy (blinking spherical tumbler parameter study)",
         "references": REFERENCES}
    a.update(versions())
    a["tumblerstudy_commit"] = package_commit()
    a.update(study_file=os.path.basename(spec.label), study_text=spec.text,
             study_sha256=spec.sha256, study_fingerprint=study_fp,
             method=json.dumps(canonical(spec.method)), method_kind=spec.method["kind"],
             outputs=json.dumps(canonical(spec.outputs)), host=socket.gethostname())
    sweeps = {"method": spec.extra.get("method_sweeps", {}), "knobs": spec.extra.get("knob_sweeps", {})}
    if sweeps["method"] or sweeps["knobs"]:
        a["sweeps"] = json.dumps(canonical(sweeps))
    ties = spec.extra.get("ties") or {}
    if ties and spec.is_product:
        # e.g. "eps_x = eps_z": eps_x is a coordinate along the eps_z dimension
        a["tied_parameters"] = "; ".join(f"{f} = {lead}" for f, lead in sorted(ties.items()))
    return a


# --------------------------------------------------------------------------- layout

def _chunks(shape, itemsize, n_lead, split=None):
    """Chunk shape of about :data:`CHUNK_BYTES`: whole trailing (extra) dims first.

    ``split=(axis, length, first)``: that axis (a split output's split dim) is chunked by
    ``length`` (which divides the part length), the other extra dims (axes from
    ``first`` on) fill the rest of the budget, trailing dims first, and the grid dims are
    chunked by 1: a part's write covers whole chunks, and touches no other point's."""
    if not shape:
        return None
    ch = [1] * len(shape)
    budget = max(1, CHUNK_BYTES // itemsize)
    order = list(range(len(shape) - 1, -1, -1))
    if split is not None:
        ax, length, first = split
        ch[ax] = int(max(1, min(shape[ax], length)))
        budget = max(1, budget // ch[ax])
        order = [i for i in order if i != ax and i >= first]
    for i in order:
        if budget == 1:
            break
        take = max(1, min(shape[i], budget))
        ch[i] = take
        budget = max(1, budget // take)
    return tuple(int(c) for c in ch)


def _compress(dtype, per_point, compression) -> bool:
    """Whether a variable of ``dtype`` with ``per_point`` values per grid point is zlib
    compressed under ``[run] compression`` (:data:`~.spec.COMPRESSION_CHOICES`)."""
    if compression == "none":
        return False
    if dtype.kind != "f":
        return True                   # flags, counts, codes: small and very compressible
    return compression == "zlib" and per_point >= ZLIB_MIN_RECORD


class Layout:
    """Every dimension, coordinate and variable of the archive of a plan."""

    def __init__(self, plan):
        spec = plan.spec
        self.dims = {}
        self.coords = {}        # name -> (dims, values, attrs)
        self.vars = {}          # name -> dict(dims, dtype, fill, attrs, zlib, output)
        self.output_fps = {op.name: op.fingerprint for op in plan.outputs}
        ties = dict(spec.extra.get("ties") or {}) if spec.is_product else {}
        self.ties = ties
        compression = spec.extra.get("compression", "fast")
        if spec.is_product:
            for p in spec.axes:
                self.dims[p] = len(spec.axes[p])
                self.coords[p] = ((p,), np.asarray(spec.axes[p], dtype=np.float64), dict(PARAM_ATTRS[p]))
            for f, lead in ties.items():      # a tied parameter: a coordinate along its leader
                self.coords[f] = ((lead,), np.asarray(spec.axes[lead], dtype=np.float64),
                                  {**PARAM_ATTRS[f], "comment": f"tied: {f} = {lead} at every grid point"})
        else:
            self.dims["case"] = spec.n_points
            self.coords["case"] = (("case",), np.arange(spec.n_points, dtype=np.int32),
                                   {"long_name": "case index", "units": "1"})
            for p in spec.params:
                self.coords[p] = (("case",), np.asarray(spec.points[p], dtype=np.float64),
                                  dict(PARAM_ATTRS[p]))
        aux = " ".join(p for p in spec.params) if not spec.is_product else None
        for op in plan.outputs:
            out = op.output
            for dim, (where, vals) in op.sweeps.items():
                arr = np.asarray(vals)
                arr = arr.astype(np.int32) if arr.dtype.kind in "iub" else arr.astype(np.float64)
                what = f"output {out.name} knob" if where == "knob" else "[method] setting"
                self._dim(dim, len(arr), (dim,), arr,
                          {"long_name": f"swept {what} {dim}", "units": "1",
                           "description": f"values of the {what} {dim} the study sweeps"})
            extra = out.extra_dims(op.knobs)
            ecoords = out.extra_coords(op.knobs)
            for dim, size in extra.items():
                if dim in ecoords:
                    vals, cattrs = ecoords[dim]
                    arr = np.asarray(vals)
                    if arr.dtype.kind in "iu":
                        arr = arr.astype(np.int32)
                    self._dim(dim, size, (dim,), arr, {k: _cf_attr(v) for k, v in dict(cattrs).items()})
                else:
                    self.dims.setdefault(dim, size)
            sw = op.sweep_dims
            anc = f"{out.name}_status {out.name}_error"
            for v in out.variables:
                pd = tied_dims(out.variable_dims(v), ties) if spec.is_product else ("case",)
                dims = sw + tuple(pd) + tuple(v.dims)
                attrs = v.attrs()
                attrs.update(output=out.name, output_knobs=json.dumps(canonical(op.knobs)),
                             ancillary_variables=anc)
                if aux:
                    attrs["coordinates"] = aux
                elif any(lead in pd for lead in ties.values()):
                    attrs["coordinates"] = " ".join(f for f, lead in ties.items() if lead in pd)
                dt = np.dtype(v.dtype)
                fill = np.nan if dt.kind == "f" else (v.fill_value if v.fill_value is not None else None)
                per_point = math.prod(extra[d] for d in v.dims)
                # zlib level 1 + shuffle writes ~50 MiB/s in the client against ~650 MiB/s
                # uncompressed, for 0.87x the size of Poincare positions (full-entropy floats):
                # floating-point data is compressed only when the study asks ([run] compression)
                self.vars[v.name] = dict(dims=dims, dtype=dt, fill=fill, attrs=attrs, output=out.name,
                                         zlib=_compress(dt, per_point, compression))
                if op.split and out.split_dim in v.dims:
                    self.vars[v.name]["split"] = (dims.index(out.split_dim), op.split_chunk,
                                                  len(sw) + len(pd))
            gdims = sw + tuple(op.param_dims)
            if op.split:
                pdim = f"{out.name}_part"
                starts = np.arange(0, op.split_size, op.part_len, dtype=np.int32)
                self._dim(pdim, op.parts, (pdim,), starts,
                          {"long_name": f"first {out.split_dim} index of each part of output "
                                        f"{out.name}", "units": "1"})
                self.vars[f"{out.name}_part_status"] = dict(
                    dims=gdims + (pdim,), dtype=np.dtype("i1"), fill=None, output=out.name,
                    zlib=compression != "none", init=-1,
                    attrs={"long_name": f"computation status of each part of output {out.name}",
                           "units": "1", "flag_values": STATUS_FLAGS,
                           "flag_meanings": STATUS_MEANINGS, "split_dim": out.split_dim,
                           "part_length": np.int32(op.part_len),
                           "description": f"each grid point is computed in parts of "
                                          f"{op.part_len} {out.split_dim}s (from index "
                                          f"{pdim}); a part's status is written after its "
                                          f"data, the point's status once every part has one",
                           **({"coordinates": aux} if aux else {})})
            self.vars[f"{out.name}_status"] = dict(
                dims=gdims, dtype=np.dtype("i1"), fill=None, output=out.name, zlib=compression != "none", init=-1,
                attrs={"long_name": f"computation status of output {out.name}", "units": "1",
                       "flag_values": STATUS_FLAGS, "flag_meanings": STATUS_MEANINGS,
                       "description": "-1: not computed yet (only in an unfinished work file); "
                                      "0: done; 1: failed (see the error code)",
                       "output_fingerprint": op.fingerprint,
                       **({"coordinates": aux} if aux else {})})
            self.vars[f"{out.name}_error"] = dict(
                dims=gdims, dtype=np.dtype("i4"), fill=None, output=out.name, zlib=compression != "none", init=0,
                attrs={"long_name": f"error code of output {out.name}", "units": "1",
                       "description": "0: no error; else a code of the error text (a hash of it, "
                                      "the same in every archive): the attribute error_table "
                                      "maps codes to texts 'output: ExceptionType: message'",
                       **({"coordinates": aux} if aux else {})})

    def _dim(self, name, size, dims, values, attrs):
        if name in self.coords:
            old = self.coords[name][1]
            if len(old) != size or not np.array_equal(old, values):
                raise ValueError(f"dimension {name!r} has different coordinates in two outputs")
            return
        self.dims[name] = size
        self.coords[name] = (dims, values, attrs)

    def fingerprint(self) -> str:
        import hashlib

        h = hashlib.sha256()
        for k, v in self.dims.items():
            h.update(f"{k}={v};".encode())
        for k, (dims, vals, _) in self.coords.items():
            h.update(f"{k}{dims}".encode())
            h.update(np.ascontiguousarray(vals).tobytes())
        for k, v in self.vars.items():
            h.update(f"{k}{v['dims']}{v['dtype'].str}{v['attrs'].get('output_knobs', '')}".encode())
        # What produced each output's values (knobs, the method and its settings, sweeps,
        # ties, the output's version): without it a changed [method] would reopen the
        # old work file or finished archive and report the old method's numbers as new.
        for name, fp in self.output_fps.items():
            h.update(f"{name}:{fp};".encode())
        return h.hexdigest()


def same_layout(path, layout: Layout) -> bool:
    """Whether the archive at ``path`` was written with exactly ``layout``."""
    import netCDF4

    try:
        with netCDF4.Dataset(path, "r") as nc:
            return getattr(nc, "tumblerstudy_layout", None) == layout.fingerprint()
    except Exception:
        return False


# --------------------------------------------------------------------------- region writes

def _slabs(a, b, shape):
    """Split the C-order flat range ``[a, b)`` over ``shape`` into hyperslabs.

    Yields ``(slices, count)``: one slice per dim, ``count`` flat elements, in order.
    At most ``2 * len(shape) - 1`` slabs.
    """
    if a >= b:
        return
    if len(shape) == 0:
        yield (), 1
        return
    if len(shape) == 1:
        yield (slice(a, b),), b - a
        return
    inner = math.prod(shape[1:])
    i0, r0 = divmod(a, inner)
    i1, r1 = divmod(b, inner)
    if i0 == i1:
        for s, n in _slabs(r0, r1, shape[1:]):
            yield (slice(i0, i0 + 1),) + s, n
        return
    if r0:
        for s, n in _slabs(r0, inner, shape[1:]):
            yield (slice(i0, i0 + 1),) + s, n
        i0 += 1
    if i1 > i0:
        yield (slice(i0, i1),) + tuple(slice(0, k) for k in shape[1:]), (i1 - i0) * inner
    if r1:
        for s, n in _slabs(0, r1, shape[1:]):
            yield (slice(i1, i1 + 1),) + s, n


def _runs(idx):
    """Runs of consecutive integers in sorted ``idx``: ``[(start, stop, offset)]``."""
    idx = np.asarray(idx, dtype=np.int64)
    if idx.size == 0:
        return []
    cut = np.flatnonzero(np.diff(idx) != 1) + 1
    starts = np.concatenate(([0], cut))
    stops = np.concatenate((cut, [idx.size]))
    return [(int(idx[s]), int(idx[e - 1]) + 1, int(s)) for s, e in zip(starts, stops)]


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


class ArchiveWriter:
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
    def create(cls, path, plan, layout: Layout, study_fp: str):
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
                var = nc.createVariable(name, vals.dtype, dims, fletcher32=True,
                                        chunksizes=(max(1, len(vals)),))
                var.setncatts({k: _cf_attr(v) for k, v in attrs.items()})
                var[:] = vals
            for name, v in layout.vars.items():
                shape = tuple(layout.dims[d] for d in v["dims"])
                chunks = _chunks(shape, v["dtype"].itemsize, 0, v.get("split"))
                kw = dict(zlib=v["zlib"], complevel=1, shuffle=v["zlib"], fletcher32=True)
                if chunks:
                    kw["chunksizes"] = chunks
                else:
                    kw = {}
                fill = v["fill"]
                var = nc.createVariable(name, v["dtype"], v["dims"],
                                        fill_value=(fill if fill is not None else None), **kw)
                var.setncatts({k: _cf_attr(a) for k, a in v["attrs"].items()})
                _chunk_cache(var)
                if "init" in v:
                    _fill_var(var, shape, v["init"], v["dtype"])
            nc.setncatts({"tumblerstudy_layout": layout.fingerprint(),
                          "tumblerstudy_archive_format": plan_format(),
                          "study_fingerprint": study_fp, "tumblerstudy_complete": np.int8(0)})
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
                _chunk_cache(nc[name])
            return cls(path, plan, layout, nc)
        except Exception:
            nc.close()
            return None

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
            for key in _bad_chunks(var):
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
                for key in _read_blocks(var):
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
        total = 0
        try:
            old.set_auto_mask(False)
            for op in self.plan.outputs:
                sname = f"{op.name}_status"
                if sname not in old.variables or \
                        getattr(old[sname], "output_fingerprint", None) != op.fingerprint:
                    continue
                gdims = op.sweep_dims + tuple(op.param_dims)
                if tuple(old[sname].dimensions) != gdims:
                    continue
                maps = {}
                for d in gdims:
                    new_vals = self.nc[d][:] if d in self.nc.variables else None
                    if new_vals is None or d not in old.variables:
                        maps = None
                        break
                    ov = np.asarray(old[d][:])
                    nv = np.asarray(new_vals)
                    pos = {float(x): i for i, x in enumerate(ov)}
                    ni = [i for i, x in enumerate(nv) if float(x) in pos]
                    maps[d] = (_as_slice(np.array(ni, dtype=np.int64)),
                               _as_slice(np.array([pos[float(nv[i])] for i in ni], dtype=np.int64)))
                    if not ni:
                        maps = None
                        break
                if not maps:
                    continue
                ost = np.asarray(old[sname][tuple(maps[d][1] for d in gdims)])
                ost = ost.reshape(tuple(_len(maps[d][1], old[sname].shape[k])
                                        for k, d in enumerate(gdims)))
                ok = ost == 0
                if not ok.any():
                    continue
                names = [v.name for v in op.output.variables]
                for name in names + [f"{op.name}_error"]:
                    vdims = self.layout.vars[name]["dims"]
                    if name not in old.variables or tuple(old[name].dimensions) != vdims:
                        ok[...] = False
                        break
                if not ok.any():
                    continue
                for name in names + [f"{op.name}_error"]:
                    vdims = self.layout.vars[name]["dims"]
                    kn = tuple(maps[d][0] if d in maps else slice(None) for d in vdims)
                    ko = tuple(maps[d][1] if d in maps else slice(None) for d in vdims)
                    var_old = old[name]
                    nbytes = var_old.dtype.itemsize * math.prod(
                        _len(k, n) for k, n in zip(ko, var_old.shape))
                    if nbytes <= READ_BLOCK_BYTES or not var_old.shape:
                        self.nc[name][kn] = var_old[ko]
                        continue
                    _copy_region(self.nc[name], var_old, kn, ko)     # bounded blocks
                self._sync()
                st = np.where(ok, np.int8(0), np.int8(-1))
                psname = f"{op.name}_part_status"
                if psname in self.layout.vars:       # a split output: its parts are done too
                    self.nc[psname][tuple(maps[d][0] for d in gdims)] = np.repeat(
                        st[..., None], self.nc[psname].shape[-1], axis=-1)
                    self._sync()
                self.nc[sname][tuple(maps[d][0] for d in gdims)] = st
                self._sync()
                total += int(ok.sum())
        finally:
            old.close()
        return total

    # ---- region writes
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
        spec = self.plan.spec
        nsw = len(op.sweep_shape)
        for a, b, off in _runs(idx):
            if spec.is_product:
                dropped = ()
                if var_decl is not None:
                    keep = set(tied_dims(op.output.variable_dims(var_decl), op.ties))
                    dropped = tuple(nsw + k for k, p in enumerate(op.param_dims) if p not in keep)
                for sl, n in _slabs(a, b, op.shape):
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
                for sl, n in _slabs(a, b, op.shape):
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
        self.nc.setncatts({k: _cf_attr(v) for k, v in attrs.items()})
        self.nc.setncatts({"tumblerstudy_complete": np.int8(1)})
        self.nc.sync()

    def close(self):
        try:
            self.nc.close()
        except Exception:
            pass


def _as_slice(ix):
    """A contiguous ascending index array as a slice (netCDF reads slices much faster)."""
    if ix.size and (ix.size == 1 or (np.diff(ix) == 1).all()):
        return slice(int(ix[0]), int(ix[-1]) + 1)
    return ix


def _len(k, n):
    return len(range(*k.indices(n))) if isinstance(k, slice) else len(k)


def _as_index(k, n):
    return np.arange(*k.indices(n)) if isinstance(k, slice) else k


#: Largest read of the damage checks (:meth:`ArchiveWriter.verify`, ``done_mask``).
READ_BLOCK_BYTES = 64 * 2**20


def _read_blocks(var, limit=None):
    """Keys (tuples of slices) that cover ``var`` in chunk-aligned blocks of at most
    ``limit`` bytes (or one chunk); ``()`` once for a scalar or tiny variable."""
    limit = READ_BLOCK_BYTES if limit is None else limit
    shape = tuple(var.shape)
    if not shape or 0 in shape:
        yield ()
        return
    ch = var.chunking()
    chunks = tuple(shape) if not isinstance(ch, (list, tuple)) else tuple(int(c) for c in ch)
    isz = var.dtype.itemsize
    nd = len(shape)
    d = nd - 1
    for j in range(nd):
        if math.prod(chunks[:j + 1]) * math.prod(shape[j + 1:]) * isz <= limit:
            d = j
            break
    per = math.prod(chunks[:d + 1]) * math.prod(shape[d + 1:]) * isz
    steps = list(chunks[:d]) + [chunks[d] * max(1, limit // max(per, 1))]
    import itertools

    for start in itertools.product(*[range(0, shape[j], steps[j]) for j in range(d + 1)]):
        yield (tuple(slice(s, min(s + steps[j], shape[j])) for j, s in enumerate(start))
               + tuple(slice(0, shape[j]) for j in range(d + 1, nd)))


def _copy_region(dst, src, kn, ko, limit=None):
    """``dst[kn] = src[ko]`` (keys of slices or index arrays, one per dim, paired) in
    blocks of at most about ``limit`` bytes: one index at a time along the leading dims
    and a run of indices along the first dim where the rest fits."""
    import itertools

    limit = READ_BLOCK_BYTES if limit is None else limit
    idx_n = [_as_index(k, n) for k, n in zip(kn, dst.shape)]
    idx_o = [_as_index(k, n) for k, n in zip(ko, src.shape)]
    sizes = [len(i) for i in idx_o]
    isz = src.dtype.itemsize
    nd = len(sizes)
    d = nd - 1
    for j in range(nd):
        if math.prod(sizes[j + 1:]) * isz <= limit:
            d = j
            break
    step = max(1, limit // max(1, math.prod(sizes[d + 1:]) * isz))
    for combo in itertools.product(*[range(n) for n in sizes[:d]]):
        for s0 in range(0, sizes[d], step):
            key_n = tuple(slice(int(idx_n[j][c]), int(idx_n[j][c]) + 1) for j, c in enumerate(combo))
            key_o = tuple(slice(int(idx_o[j][c]), int(idx_o[j][c]) + 1) for j, c in enumerate(combo))
            key_n += (_as_slice(np.asarray(idx_n[d][s0:s0 + step])),) + tuple(kn[d + 1:])
            key_o += (_as_slice(np.asarray(idx_o[d][s0:s0 + step])),) + tuple(ko[d + 1:])
            dst[key_n] = src[key_o]


def _bad_chunks(var):
    """Keys of the chunks of ``var`` that fail to read (fletcher32), in bounded reads: a
    failing block is re-read one chunk at a time."""
    for key in _read_blocks(var):
        try:
            var[key] if key else var[...]
        except Exception:
            if not key:
                yield tuple(slice(0, n) for n in var.shape)
                continue
            ch = var.chunking()
            chunks = tuple(var.shape) if not isinstance(ch, (list, tuple)) else tuple(ch)
            import itertools

            starts = [range(s.start, s.stop, c) for s, c in zip(key, chunks)]
            for st in itertools.product(*starts):
                sub = tuple(slice(a, min(a + c, s.stop)) for a, c, s in zip(st, chunks, key))
                try:
                    var[sub]
                except Exception:
                    yield sub


MAX_MESSAGES = 200
MAX_MESSAGE_CHARS = 400


def error_code(text: str) -> int:
    """A stable positive int32 code of an error text (0 means no error)."""
    import zlib

    return int(zlib.crc32(text.encode("utf-8")) % 2147483646) + 1


#: HDF5 chunk cache per variable of the work file: a chunk that a task fills only in part
#: waits here for the next task instead of being compressed, evicted, re-read and
#: re-compressed (the cache holds uncompressed chunks: this bounds the client's extra memory).
CHUNK_CACHE_BYTES = 4 * 2**20


def _chunk_cache(var):
    try:
        if var.chunking() != "contiguous":
            var.set_var_chunk_cache(size=CHUNK_CACHE_BYTES, nelems=1009, preemption=0.75)
    except Exception:  # pragma: no cover - older netCDF4
        pass


def _fill_var(var, shape, value, dtype):
    if not shape:
        var[...] = value
        return
    lead = shape[0]
    inner = max(1, math.prod(shape[1:]))
    step = max(1, (8 << 20) // inner)
    for i in range(0, lead, step):
        n = min(step, lead - i)
        var[i:i + n] = np.full((n,) + tuple(shape[1:]), value, dtype=dtype)


def plan_format():
    from .plan import ARCHIVE_FORMAT

    return ARCHIVE_FORMAT


# --------------------------------------------------------------------------- reading

def open_archive(path):
    """Open a study archive lazily (values are read from disk on first use)."""
    import xarray as xr

    return xr.open_dataset(os.fspath(path), engine="netcdf4")


def outputs_of(ds) -> list:
    return [k[:-len("_status")] for k in ds.data_vars if k.endswith("_status")
            and f"{k[:-len('_status')]}_error" in ds.data_vars]


def error_text(ds, output) -> np.ndarray:
    """Error text of each point of ``output`` (``""`` where it is done), shaped like its status."""
    var = ds[f"{output}_error"]
    code = np.asarray(var.values).astype(np.int64)
    table = {int(k): v for k, v in json.loads(var.attrs.get("error_table", "{}")).items()}
    table[0] = ""
    flat = [table.get(int(c), f"{output}: error code {int(c)} (text not stored)") for c in code.ravel()]
    return np.array(flat, dtype=object).reshape(code.shape)


def combined_status(ds):
    """Status over all outputs (``max``: 1 where any output failed), on the grid dims."""
    import xarray as xr

    outs = outputs_of(ds)
    arrs = [ds[f"{o}_status"] for o in outs]
    return xr.concat(xr.broadcast(*arrs), "output").max("output").astype(np.int8)


def combined_error(ds):
    """Error texts of all outputs at each grid point, joined by ``"; "`` (``""`` if none)."""
    import xarray as xr

    outs = outputs_of(ds)
    parts = xr.broadcast(*[ds[f"{o}_status"] for o in outs])
    texts = [xr.DataArray(error_text(ds, o), dims=ds[f"{o}_status"].dims).broadcast_like(p).values
             for o, p in zip(outs, parts)]
    joined = np.empty(parts[0].shape, dtype=object)
    for ix in np.ndindex(joined.shape):
        joined[ix] = "; ".join(t[ix] for t in texts if t[ix])
    return xr.DataArray(joined, dims=parts[0].dims, coords=parts[0].coords)


def combine_attrs(attrs_list, context=None) -> dict:
    """``combine_attrs`` for ``xr.combine_by_coords``/``open_mfdataset`` over archives of one
    study family that keeps the provenance: equal values once; ``history`` lines joined;
    ``error_table`` maps merged; other differing values as a JSON list (one per archive,
    in order)."""
    attrs_list = [dict(a) for a in attrs_list if a is not None]
    if not attrs_list:
        return {}
    out = {}
    keys = list(dict.fromkeys(k for a in attrs_list for k in a))
    for k in keys:
        vals = [a[k] for a in attrs_list if k in a]
        same = all(_eq(vals[0], v) for v in vals[1:])
        if same:
            out[k] = vals[0]
        elif k == "history":
            out[k] = "\n".join(dict.fromkeys(str(v) for v in vals))
        elif k == "error_table":
            merged = {}
            for v in vals:
                merged.update(json.loads(v))
            out[k] = json.dumps(merged)
        else:
            out[k] = json.dumps([v.tolist() if isinstance(v, np.ndarray) else
                                 (v.item() if isinstance(v, np.generic) else v) for v in vals])
    if len(attrs_list) > 1 and "study_fingerprint" in out:
        out["combined_archives"] = np.int32(len(attrs_list))
    return out


def _eq(a, b):
    try:
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    except Exception:
        return a == b


def open_family(paths, **kw):
    """Open archives of one study family as one dataset (``combine_by_coords``), provenance kept."""
    import xarray as xr

    kw.setdefault("combine", "by_coords")
    kw.setdefault("combine_attrs", combine_attrs)
    kw.setdefault("engine", "netcdf4")
    return xr.open_mfdataset([os.fspath(p) for p in paths], **kw)


def describe_archive(path) -> str:
    """Human summary printed by ``tumblerstudy info``."""
    with open_archive(path) as ds:
        a = ds.attrs
        lines = [f"{os.path.basename(os.fspath(path))}: study {a.get('title', '?')!r}"]
        if a.get("description"):
            lines.append(f"  {a['description']}")
        order = {p: i for i, p in enumerate(("case",) + PARAMS)}
        dims = ", ".join(f"{d}={ds.sizes[d]}" for d in sorted(ds.sizes, key=lambda d: order.get(d, 99))
                         )
        lines.append(f"dims: {dims}")
        lines.append("coordinates:")
        for c in ds.coords:
            v = ds[c].values
            if v.dtype.kind not in "iuf":
                rng = f"{v.size} values"
            elif v.size > 1:
                rng = f"{v.min():.6g} .. {v.max():.6g}"
            else:
                rng = f"{v.ravel()[0]:.6g}"
            lines.append(f"  {c:<10} [{ds[c].attrs.get('units', '')}] {rng}")
        outs = outputs_of(ds)
        book = {f"{o}{s}" for o in outs for s in ("_status", "_error")}
        lines.append("variables:")
        for name, v in ds.data_vars.items():
            if name in book:
                continue
            rng = ""
            if v.dtype.kind == "f" and v.size <= 10_000_000:
                vals = v.values
                fin = vals[np.isfinite(vals)]
                rng = f"  {fin.min():.4g} .. {fin.max():.4g}" if fin.size else "  all NaN"
            lines.append(f"  {name} ({', '.join(v.dims)}) [{v.attrs.get('units', '')}] "
                         f"{v.attrs.get('long_name', '')}{rng}")
        for o in outs:
            st = np.asarray(ds[f"{o}_status"].values)
            nfail = int((st == 1).sum())
            nnot = int((st == -1).sum())
            lines.append(f"status {o}: {int((st == 0).sum())} done, {nfail} failed"
                         + (f", {nnot} not computed" if nnot else ""))
            if nfail:
                errs = error_text(ds, o).ravel()[st.ravel() == 1]
                for e in list(dict.fromkeys(errs))[:5]:
                    lines.append(f"  failed: {e}")
        lines.append(f"method: {a.get('method', '')}")
        lines.append(f"outputs: {a.get('outputs', '')}")
        lines.append(f"run: {a.get('start_time', '?')} .. {a.get('end_time', '?')} on {a.get('host', '?')} "
                     f"via {a.get('scheduler', '?')}; computed {a.get('points_computed', '?')}, "
                     f"reused {a.get('points_reused', '?')} points")
        lines.append(f"study sha256: {a.get('study_sha256', '')}")
        lines.append(f"tumblerstudy {a.get('tumblerstudy_version', '?')} "
                     f"{str(a.get('tumblerstudy_commit', ''))[:12]}; numpy {a.get('numpy_version', '?')}, "
                     f"numba {a.get('numba_version', '?')}, xarray {a.get('xarray_version', '?')}, "
                     f"dask {a.get('dask_version', '?')}")
    return "\n".join(lines)
