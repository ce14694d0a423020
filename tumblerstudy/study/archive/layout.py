"""The archive's layout: every dimension, coordinate and variable of the archive of a
plan (:class:`Layout`), their chunking and compression, and CF attribute values.
The layout rules are in the package docstring (:mod:`tumblerstudy.study.archive`)."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from ...scenes.base import PARAM_ATTRS, PARAMS
from ..fingerprint import layout_fingerprint
from ..spec.grid import tied_dims
from ..spec.values import canonical
from .encoding import ENCODING_VERSION, cf_attr, coordinate, declare  # noqa: F401 (cf_attr re-exported)

STATUS_FLAGS = np.array([-1, 0, 1], dtype=np.int8)
STATUS_MEANINGS = "not_computed done failed"
CHUNK_BYTES = 1 << 20
#: Variables with at least this many values per grid point are zlib-compressed.
ZLIB_MIN_RECORD = 16
#: Coordinates that count flow periods (discrete time n of the map): the time axis ``T``.
#: CF-1.8 wants a time coordinate in units of time since a reference (there is none: time is
#: counted in protocol periods), so the file carries no ``axis`` attribute and cf_xarray
#: finds them through :data:`CF_CRITERIA` instead.
PERIOD_COORDS = ("period", "lag", "lyapunov_checkpoint", "transport_period", "transport_stay")
#: cf_xarray ``custom_criteria`` (docs/archive.md, "cf_xarray"): the parameter coordinates by
#: name (CF has no standard names for them) and the period counts as the ``T`` axis:
#: ``with cf_xarray.set_options(custom_criteria=CF_CRITERIA): ds.cf["eps_z"], ds.cf.axes``.
CF_CRITERIA = {**{p: {"name": f"^{p}$"} for p in PARAMS},
               "T": {"name": "^(" + "|".join(PERIOD_COORDS) + ")$"}}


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
                self.coords[p] = ((p,), *coordinate(p, np.asarray(spec.axes[p], dtype=np.float64),
                                                    PARAM_ATTRS[p]))
            for f, lead in self.ties.items():
                self.coords[f] = ((lead,), *coordinate(
                    f, np.asarray(spec.axes[lead], dtype=np.float64),
                    {**PARAM_ATTRS[f], "comment": f"tied: {f} = {lead} at every grid point"}))
            return
        self.dims["case"] = spec.n_points
        self.coords["case"] = (("case",), *coordinate("case", np.arange(spec.n_points),
                                                      {"long_name": "case index"}))
        for p in spec.params:
            self.coords[p] = (("case",), *coordinate(p, np.asarray(spec.points[p], dtype=np.float64),
                                                     PARAM_ATTRS[p]))

    def _sweeps(self, op):
        """The sweep dimensions of ``op`` (swept knobs and ``[method]`` settings)."""
        for dim, (where, vals) in op.sweeps.items():
            arr = np.asarray(vals)
            arr = arr if arr.dtype.kind in "iub" else arr.astype(np.float64)
            what = f"output {op.output.name} knob" if where == "knob" else "[method] setting"
            self._dim(dim, len(arr), (dim,), *coordinate(
                dim, arr, {"long_name": f"{dim} (swept)",
                           "description": f"values of the {what} {dim} the study sweeps"}))

    def _extra_dims(self, op) -> dict:
        """The output's extra dimensions (``tracer`` ...), with coordinates where it gives them."""
        out = op.output
        extra = out.extra_dims(op.knobs)
        ecoords = out.extra_coords(op.knobs)
        for dim, size in extra.items():
            if dim in ecoords:
                vals, cattrs = ecoords[dim]
                self._dim(dim, size, (dim,), *coordinate(dim, vals, cattrs))
            elif dim == "coord":               # the same labelled coord in every output
                self._dim(dim, size, (dim,), *coordinate(dim, range(size), {}))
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
        dt, attrs, fill = declare(v.name, v.dtype, attrs, flags=dict(v.flags or ()),
                                  fill=v.fill_value)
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
            self._dim(pdim, op.parts, (pdim,), *coordinate(
                pdim, starts, {"long_name": f"first {out.split_dim} of each part",
                               "description": f"first {out.split_dim} index of each part of "
                                              f"output {out.name}"}))
            self._book(f"{out.name}_part_status", "i1", gdims + (pdim,), out.name, zlib, -1, {
                "long_name": f"{out.name} part status", "flag_values": STATUS_FLAGS,
                "flag_meanings": STATUS_MEANINGS, "split_dim": out.split_dim,
                "part_length": np.int32(op.part_len),
                "description": f"computation status of each part of output {out.name}: each "
                               f"grid point is computed in parts of {op.part_len} "
                               f"{out.split_dim}s (from index {pdim}); a part's status is "
                               f"written after its data, the point's status once every part "
                               f"has one", **coords})
        self._book(f"{out.name}_status", "i1", gdims, out.name, zlib, -1, {
            "long_name": f"{out.name} status", "flag_values": STATUS_FLAGS,
            "flag_meanings": STATUS_MEANINGS,
            "description": f"computation status of output {out.name}: -1 not computed yet "
                           "(only in an unfinished work file); 0 done; 1 failed (see the "
                           "error code)",
            "output_fingerprint": op.fingerprint, **coords})
        self._book(f"{out.name}_error", "i4", gdims, out.name, zlib, 0, {
            "long_name": f"{out.name} error code",
            "description": f"error code of output {out.name}: 0 no error; else a code of the "
                           "error text (a hash of it, the same in every archive): the "
                           "attribute error_table maps codes to texts 'output: "
                           "ExceptionType: message'", **coords})

    def _book(self, name, dtype, dims, out, zlib, init, attrs):
        """A bookkeeping variable (status, part status, error code) through the policy."""
        dt, attrs, _ = declare(name, dtype, attrs)
        self.vars[name] = dict(dims=dims, dtype=dt, fill=None, output=out, zlib=zlib, init=init,
                               attrs=attrs)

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
        fp = layout_fingerprint(self.dims, self.coords, self.vars, self.output_fps)
        return hashlib.sha256(f"{fp}:{ENCODING_VERSION}".encode()).hexdigest()


def same_layout(path, layout: Layout) -> bool:
    """Whether the archive at ``path`` was written with exactly ``layout``."""
    import netCDF4

    try:
        with netCDF4.Dataset(path, "r") as nc:
            return getattr(nc, "tumblerstudy_layout", None) == layout.fingerprint()
    except Exception:
        return False

