"""Reading archives back: :func:`open_archive`, :func:`open_family` (archives of one
study family as one dataset, provenance kept), error texts, combined status, and the
summary of ``tumblerstudy info``."""

from __future__ import annotations

import json
import os

import numpy as np

from ...scenes.base import PARAMS
from .info import RANGE_ELEMENTS, error_text, outputs_of, plain_view, summary  # noqa: F401

def open_archive(path, chunks=None, **kw):
    """Open a study archive lazily (values are read from disk on first use).

    ``chunks`` is passed to :func:`xarray.open_dataset` (``{}``: dask arrays in the file's
    own chunks, ``"auto"``, ``{"tracer": 100}`` ...; ``None``: lazy numpy arrays), as are
    the other keywords.  ``TypeError`` for a ``path`` that is not one,
    ``FileNotFoundError`` (one sentence) when there is no such file, ``IsADirectoryError``
    for a directory."""
    import xarray as xr

    if not isinstance(path, (str, bytes, os.PathLike)):
        raise TypeError(f"open_archive: path must be a str or os.PathLike, got {type(path).__name__}")
    p = os.fsdecode(path)
    if not os.path.exists(p):
        raise FileNotFoundError(2, f"open_archive: no archive at {p}", p)
    if os.path.isdir(p):
        raise IsADirectoryError(21, f"open_archive: {p} is a directory, not an archive", p)
    kw.setdefault("engine", "netcdf4")
    return xr.open_dataset(p, chunks=chunks, **kw)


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


#: Run counts of an archive: a combined dataset holds their sums over its archives.
COUNT_ATTRS = ("points_total", "points_computed", "points_reused", "points_failed", "tasks",
               "parts_rejected", "task_seconds")
#: Global attribute of a combined dataset naming the attributes held as JSON lists (one
#: value per archive, in order), so that combining combined datasets again stays right.
LISTS_ATTR = "combined_lists"


def combine_attrs(attrs_list, context=None) -> dict:
    """``combine_attrs`` for ``xr.combine_by_coords``/``open_mfdataset`` over archives of one
    study family that keeps the provenance: equal values once; the run counts
    (:data:`COUNT_ATTRS`) summed; ``history`` lines joined; ``error_table`` maps merged;
    other differing values as a JSON list (one per archive, in order; their names in
    ``combined_lists``); ``combined_archives`` the number of archives.  xarray may combine
    in several steps (a 2 x 2 family: two concatenations, then another): an input that is
    itself combined counts as its ``combined_archives`` archives, so the result is the same."""
    attrs_list = [dict(a) for a in attrs_list if a is not None]
    if not attrs_list:
        return {}
    family = any("study_fingerprint" in a for a in attrs_list)
    if len(attrs_list) == 1:
        return attrs_list[0]
    weights = [int(a.get("combined_archives", 1)) for a in attrs_list]
    listed = [set(str(a.get(LISTS_ATTR, "")).split()) for a in attrs_list]
    out, lists = {}, []
    keys = list(dict.fromkeys(k for a in attrs_list for k in a if k not in
                              ("combined_archives", LISTS_ATTR)))
    for k in keys:
        vals = [a[k] for a in attrs_list if k in a]
        if family and k in COUNT_ATTRS:
            tot = sum(_plain(v) for v in vals)
            out[k] = np.float64(tot) if isinstance(tot, float) else np.int32(tot)
        elif all(_eq(vals[0], v) for v in vals[1:]) and not any(k in li for li in listed):
            out[k] = vals[0]
        elif k == "history":
            out[k] = "\n".join(dict.fromkeys(line for v in vals for line in str(v).splitlines()))
        elif k == "error_table":
            merged = {}
            for v in vals:
                merged.update(json.loads(v))
            out[k] = json.dumps(merged)
        else:
            per = []
            for a, w, li in zip(attrs_list, weights, listed):
                if k not in a:
                    per += [None] * w
                elif k in li:
                    per += json.loads(a[k])
                else:
                    per += [_plain(a[k])] * w
            out[k] = json.dumps(per)
            lists.append(k)
    if family:
        out["combined_archives"] = np.int32(sum(weights))
        if lists:
            out[LISTS_ATTR] = " ".join(lists)
    return out


def _plain(v):
    return v.tolist() if isinstance(v, np.ndarray) else (v.item() if isinstance(v, np.generic) else v)


def _eq(a, b):
    try:
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    except Exception:
        return a == b


def open_family(paths, chunks=None, **kw):
    """Open archives of one study family (e.g. slices of one grid) as one dataset:
    ``xr.open_mfdataset(paths, combine="by_coords", combine_attrs=combine_attrs)``, so
    the provenance is kept and the run counts are the family's (:func:`combine_attrs`).

    ``chunks`` is passed to xarray (default ``None``: open_mfdataset's own, one dask chunk
    per file and variable), as are the other keywords."""
    import xarray as xr

    kw.setdefault("combine", "by_coords")
    kw.setdefault("combine_attrs", combine_attrs)
    kw.setdefault("engine", "netcdf4")
    if chunks is not None:
        kw["chunks"] = chunks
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
