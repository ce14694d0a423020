"""Reading archives back: :func:`open_archive`, :func:`open_family` (archives of one
study family as one dataset, provenance kept), error texts, combined status, and the
summary of ``tumblerstudy info``."""

from __future__ import annotations

import json
import os

import numpy as np

from ...scenes.base import PARAMS
from .info import RANGE_ELEMENTS, error_text, outputs_of, plain_view, summary  # noqa: F401

def open_archive(path):
    """Open a study archive lazily (values are read from disk on first use).

    ``TypeError`` for a ``path`` that is not one, ``FileNotFoundError`` (one sentence)
    when there is no such file, ``IsADirectoryError`` for a directory."""
    import xarray as xr

    if not isinstance(path, (str, bytes, os.PathLike)):
        raise TypeError(f"open_archive: path must be a str or os.PathLike, got {type(path).__name__}")
    p = os.fsdecode(path)
    if not os.path.exists(p):
        raise FileNotFoundError(2, f"open_archive: no archive at {p}", p)
    if os.path.isdir(p):
        raise IsADirectoryError(21, f"open_archive: {p} is a directory, not an archive", p)
    return xr.open_dataset(p, engine="netcdf4")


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


#: Most bytes ``tumblerstudy info`` reads (coordinates, status and error tables, ranges
#: of float variables of at most :data:`INFO_RANGE_ELEMENTS` values).
INFO_READ_BYTES = 1 << 30
INFO_RANGE_ELEMENTS = RANGE_ELEMENTS


def info_read_bytes(path) -> int:
    """Bytes :func:`describe_archive` would read from the archive at ``path``, from the
    declared sizes alone (nothing read): a crafted file of a few KB can claim dimensions
    of terabytes."""
    import netCDF4

    total = 0
    with netCDF4.Dataset(path, "r") as nc:
        dims = set(nc.dimensions)
        for name, var in nc.variables.items():
            n = 1
            for d in var.shape:
                n *= int(d)
            item = var.dtype.itemsize if hasattr(var.dtype, "itemsize") else 64
            if (name in dims or name.endswith(("_status", "_error"))
                    or (var.dtype.kind == "f" and n <= INFO_RANGE_ELEMENTS)):
                total += n * max(int(item), 1)
    return total


def describe_archive(path) -> str:
    """Human summary printed by ``tumblerstudy info``: read with netCDF4 alone
    (:mod:`.info`), through xarray only for an archive whose CF encoding xarray would decode."""
    import netCDF4

    with netCDF4.Dataset(os.fspath(path), "r") as nc:
        view = plain_view(nc)
        if view is not None:
            return summary(view, path, PARAMS)
    with open_archive(path) as ds:
        return summary(ds, path, PARAMS)
