"""The summary printed by ``tumblerstudy info``, read with netCDF4 alone (issue 22).

Importing xarray, pandas and dask costs about 0.55 s of CPU, more than the rest of ``info``.
An archive written by tumblerstudy uses no CF encoding that xarray would decode (no scale
factors, no time units, no ``coordinates`` attribute) but two: ``_FillValue``, applied
here as xarray does (NaN; integers with a fill value become float32 up to two bytes, else
float64), and the char-array label coordinates (``coord = x y z``: ``_Encoding`` utf-8,
read here as strings along the coordinate's own dimension), so the values are the ones
xarray would show.
:func:`plain_view` reads such an archive as xarray would see it; for anything else (an
archive edited by another tool) it returns ``None`` and :func:`describe_archive` falls
back to xarray, so the printed text is the same either way.
"""

from __future__ import annotations

import json
import os

import numpy as np

#: variable attributes that make xarray's CF decoding change values, dtype or dims
_DECODED_ATTRS = ("scale_factor", "add_offset", "missing_value", "_Unsigned", "coordinates",
                  "calendar", "_Encoding", "dtype")
#: units that xarray decodes as time deltas
_TIME_UNITS = ("days", "hours", "minutes", "seconds", "milliseconds", "microseconds",
               "nanoseconds")
#: float variables of at most this many values get their range printed
RANGE_ELEMENTS = 10_000_000


class _Var:
    """What the summary needs of one variable: dims, dtype, size, attrs, values on demand."""

    def __init__(self, dims, dtype, size, attrs, read, shape=None):
        self.dims, self.dtype, self.size, self.attrs, self._read = dims, dtype, size, attrs, read
        self.shape = tuple(shape) if shape is not None else (size,) * len(dims)

    @property
    def values(self):
        return self._read()


class View:
    """An archive as the summary sees it: ``attrs``, ``sizes``, ``coords`` and ``data_vars``
    (name -> :class:`_Var`, in the file's order, as in xarray)."""

    def __init__(self, attrs, sizes, coords, data_vars):
        self.attrs, self.sizes, self.coords, self.data_vars = attrs, sizes, coords, data_vars

    def __getitem__(self, name):
        return self.coords[name] if name in self.coords else self.data_vars[name]


def _label_var(v, attrs):
    """``_Var`` of a char-array label coordinate (``NAME(NAME, NAME_strlen)``, utf-8)."""
    import netCDF4

    enc = attrs.pop("_Encoding")
    if len(v.dimensions) != 2 or v.dimensions[1] != f"{v.name}_strlen" or \
            any(k in attrs for k in _DECODED_ATTRS):
        return None

    def read(v=v):
        v.set_auto_chartostring(False)
        raw = netCDF4.chartostring(np.asarray(v[...]), encoding=enc)
        return np.array([str(s) for s in raw], dtype=object)

    return _Var((v.dimensions[0],), np.dtype(object), int(v.shape[0]), attrs, read,
                (int(v.shape[0]),))


def _plain_var(v):
    """``_Var`` of the netCDF4 variable ``v``, or ``None`` if xarray would decode it."""
    attrs = {k: v.getncattr(k) for k in v.ncattrs()}
    dt = v.dtype
    if isinstance(dt, np.dtype) and dt == np.dtype("S1") and attrs.get("_Encoding") == "utf-8":
        return _label_var(v, attrs)
    if not isinstance(dt, np.dtype) or dt.kind not in "iuf" or any(k in attrs for k in _DECODED_ATTRS):
        return None
    units = attrs.get("units")
    if isinstance(units, str) and (" since " in units or units.strip() in _TIME_UNITS):
        return None
    fill = attrs.pop("_FillValue", None)
    raw = dt
    if fill is not None:
        fill = np.asarray(fill, dtype=raw)
        if dt.kind != "f":                    # xarray's mask: integers become floats, fill NaN
            dt = np.dtype(np.float32 if dt.itemsize <= 2 else np.float64)

    def read(v=v, fill=fill):
        a = np.asarray(v[...])
        if fill is not None and not (raw.kind == "f" and np.isnan(fill)):
            a = np.where(a == fill, np.array(np.nan, dt), a.astype(dt))
        return a

    size = 1
    for n in v.shape:
        size *= int(n)
    return _Var(tuple(v.dimensions), dt, size, attrs, read, tuple(int(n) for n in v.shape))


def plain_view(nc):
    """:class:`View` of the open ``netCDF4.Dataset`` ``nc``, or ``None`` where xarray's
    decoding would show something else."""
    if nc.groups or "coordinates" in nc.ncattrs():
        return None
    nc.set_auto_maskandscale(False)
    names = set(nc.dimensions)
    coords, data_vars = {}, {}
    for name, v in nc.variables.items():
        pv = _plain_var(v)
        if pv is None:
            return None
        if name in names and pv.dims != (name,):
            return None                       # xarray would refuse or rename it
        (coords if name in names else data_vars)[name] = pv
    attrs = {k: nc.getncattr(k) for k in nc.ncattrs()}
    sizes = {}                  # xarray's order: first use by a data variable, then coords
    for pv in list(data_vars.values()) + list(coords.values()):
        for d, n in zip(pv.dims, pv.shape):
            sizes.setdefault(d, n)
    return View(attrs, sizes, coords, data_vars)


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


def summary(ds, path, params) -> str:
    """The text of ``tumblerstudy info`` for ``ds`` (a :class:`View` or an xarray Dataset)."""
    a = ds.attrs
    lines = [f"{os.path.basename(os.fspath(path))}: study {a.get('title', '?')!r}"]
    if a.get("description"):
        lines.append(f"  {a['description']}")
    order = {p: i for i, p in enumerate(("case",) + params)}
    dims = ", ".join(f"{d}={ds.sizes[d]}" for d in sorted(ds.sizes, key=lambda d: order.get(d, 99)))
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
        if v.dtype.kind == "f" and v.size <= RANGE_ELEMENTS:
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
