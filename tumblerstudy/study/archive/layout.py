"""The archive's layout: every dimension, coordinate and variable of the archive of a
plan (:class:`Layout`), their chunking and compression, and CF attribute values.
The layout rules are in the package docstring (:mod:`tumblerstudy.study.archive`)."""

from __future__ import annotations

import json
import math

import numpy as np

from ...scenes.base import PARAM_ATTRS, PARAMS
from ..fingerprint import layout_fingerprint
from ..spec.grid import tied_dims
from ..spec.values import canonical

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


def cf_attr(v):
    """Attribute values as CF likes them: no int64, no bool, arrays as small ints."""
    if isinstance(v, (bool, np.bool_)):
        return np.int8(v)
    if isinstance(v, (int, np.integer)):
        return np.int32(v) if -2**31 <= int(v) < 2**31 else np.float64(v)
    if isinstance(v, np.ndarray) and v.dtype.kind in "iu" and v.dtype.itemsize > 4:
        return v.astype(np.int32)
    return v


def chunk_shape(shape, itemsize, n_lead, split=None):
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
        self.ties = dict(spec.ties) if spec.is_product else {}
        self.compression = spec.run.compression
        #: the ``coordinates`` attribute of every variable of a ``[[cases]]`` study
        self.aux = " ".join(p for p in spec.params) if not spec.is_product else None
        self._grid(spec)
        for op in plan.outputs:          # the order of the variables in the file
            self._sweeps(op)
            extra = self._extra_dims(op)
            for v in op.output.variables:
                self._data_var(op, v, extra, spec.is_product)
            self._bookkeeping(op)

    def _grid(self, spec):
        """The parameter coordinates: dimensions of a product grid (a tied parameter is a
        coordinate along its leader), or auxiliary coordinates along ``case``."""
        if spec.is_product:
            for p in spec.axes:
                self.dims[p] = len(spec.axes[p])
                self.coords[p] = ((p,), np.asarray(spec.axes[p], dtype=np.float64), dict(PARAM_ATTRS[p]))
            for f, lead in self.ties.items():
                self.coords[f] = ((lead,), np.asarray(spec.axes[lead], dtype=np.float64),
                                  {**PARAM_ATTRS[f], "comment": f"tied: {f} = {lead} at every grid point"})
            return
        self.dims["case"] = spec.n_points
        self.coords["case"] = (("case",), np.arange(spec.n_points, dtype=np.int32),
                               {"long_name": "case index", "units": "1"})
        for p in spec.params:
            self.coords[p] = (("case",), np.asarray(spec.points[p], dtype=np.float64),
                              dict(PARAM_ATTRS[p]))

    def _sweeps(self, op):
        """The sweep dimensions of ``op`` (swept knobs and ``[method]`` settings)."""
        for dim, (where, vals) in op.sweeps.items():
            arr = np.asarray(vals)
            arr = arr.astype(np.int32) if arr.dtype.kind in "iub" else arr.astype(np.float64)
            what = f"output {op.output.name} knob" if where == "knob" else "[method] setting"
            self._dim(dim, len(arr), (dim,), arr,
                      {"long_name": f"swept {what} {dim}", "units": "1",
                       "description": f"values of the {what} {dim} the study sweeps"})

    def _extra_dims(self, op) -> dict:
        """The output's extra dimensions (``tracer`` ...), with coordinates where it gives them."""
        out = op.output
        extra = out.extra_dims(op.knobs)
        ecoords = out.extra_coords(op.knobs)
        for dim, size in extra.items():
            if dim in ecoords:
                vals, cattrs = ecoords[dim]
                arr = np.asarray(vals)
                if arr.dtype.kind in "iu":
                    arr = arr.astype(np.int32)
                self._dim(dim, size, (dim,), arr, {k: cf_attr(v) for k, v in dict(cattrs).items()})
            else:
                self.dims.setdefault(dim, size)
        return extra

    def _data_var(self, op, v, extra, is_product):
        """Data variable ``v`` of ``op``: sweep dims, the parameter dims it depends on, its
        extra dims; NaN-filled if floating; chunked along the split dim of a split output."""
        out, ties, sw = op.output, self.ties, op.sweep_dims
        pd = tied_dims(out.variable_dims(v), ties) if is_product else ("case",)
        dims = sw + tuple(pd) + tuple(v.dims)
        attrs = v.attrs()
        attrs.update(output=out.name, output_knobs=json.dumps(canonical(op.knobs)),
                     ancillary_variables=f"{out.name}_status {out.name}_error")
        if self.aux:
            attrs["coordinates"] = self.aux
        elif any(lead in pd for lead in ties.values()):
            attrs["coordinates"] = " ".join(f for f, lead in ties.items() if lead in pd)
        dt = np.dtype(v.dtype)
        fill = np.nan if dt.kind == "f" else (v.fill_value if v.fill_value is not None else None)
        per_point = math.prod(extra[d] for d in v.dims)
        # zlib level 1 + shuffle writes ~50 MiB/s in the client against ~650 MiB/s
        # uncompressed, for 0.87x the size of Poincare positions (full-entropy floats):
        # floating-point data is compressed only when the study asks ([run] compression)
        self.vars[v.name] = dict(dims=dims, dtype=dt, fill=fill, attrs=attrs, output=out.name,
                                 zlib=_compress(dt, per_point, self.compression))
        if op.split and out.split_dim in v.dims:
            self.vars[v.name]["split"] = (dims.index(out.split_dim), op.split_chunk,
                                          len(sw) + len(pd))

    def _bookkeeping(self, op):
        """``NAME_part_status`` (a split output), ``NAME_status`` and ``NAME_error``."""
        out = op.output
        gdims = op.sweep_dims + tuple(op.param_dims)
        coords = {"coordinates": self.aux} if self.aux else {}
        zlib = self.compression != "none"
        if op.split:
            pdim = f"{out.name}_part"
            starts = np.arange(0, op.split_size, op.part_len, dtype=np.int32)
            self._dim(pdim, op.parts, (pdim,), starts,
                      {"long_name": f"first {out.split_dim} index of each part of output "
                                    f"{out.name}", "units": "1"})
            self.vars[f"{out.name}_part_status"] = dict(
                dims=gdims + (pdim,), dtype=np.dtype("i1"), fill=None, output=out.name,
                zlib=zlib, init=-1,
                attrs={"long_name": f"computation status of each part of output {out.name}",
                       "units": "1", "flag_values": STATUS_FLAGS,
                       "flag_meanings": STATUS_MEANINGS, "split_dim": out.split_dim,
                       "part_length": np.int32(op.part_len),
                       "description": f"each grid point is computed in parts of "
                                      f"{op.part_len} {out.split_dim}s (from index "
                                      f"{pdim}); a part's status is written after its "
                                      f"data, the point's status once every part has one",
                       **coords})
        self.vars[f"{out.name}_status"] = dict(
            dims=gdims, dtype=np.dtype("i1"), fill=None, output=out.name, zlib=zlib, init=-1,
            attrs={"long_name": f"computation status of output {out.name}", "units": "1",
                   "flag_values": STATUS_FLAGS, "flag_meanings": STATUS_MEANINGS,
                   "description": "-1: not computed yet (only in an unfinished work file); "
                                  "0: done; 1: failed (see the error code)",
                   "output_fingerprint": op.fingerprint, **coords})
        self.vars[f"{out.name}_error"] = dict(
            dims=gdims, dtype=np.dtype("i4"), fill=None, output=out.name, zlib=zlib, init=0,
            attrs={"long_name": f"error code of output {out.name}", "units": "1",
                   "description": "0: no error; else a code of the error text (a hash of it, "
                                  "the same in every archive): the attribute error_table "
                                  "maps codes to texts 'output: ExceptionType: message'",
                   **coords})

    def _dim(self, name, size, dims, values, attrs):
        if name in self.coords:
            old = self.coords[name][1]
            if len(old) != size or not np.array_equal(old, values):
                raise ValueError(f"dimension {name!r} has different coordinates in two outputs")
            return
        self.dims[name] = size
        self.coords[name] = (dims, values, attrs)

    def fingerprint(self) -> str:
        """The ``tumblerstudy_layout`` attribute (:func:`~..fingerprint.layout_fingerprint`)."""
        return layout_fingerprint(self.dims, self.coords, self.vars, self.output_fps)


def same_layout(path, layout: Layout) -> bool:
    """Whether the archive at ``path`` was written with exactly ``layout``."""
    import netCDF4

    try:
        with netCDF4.Dataset(path, "r") as nc:
            return getattr(nc, "tumblerstudy_layout", None) == layout.fingerprint()
    except Exception:
        return False

