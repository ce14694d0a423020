"""The archive's one encoding policy: how every coordinate and variable is stored so that
the file is CF-1.8 (``compliance-checker --test cf:1.8``) and reads back, through xarray,
as the values the output computed.  :class:`~.layout.Layout` passes every declaration
through :func:`declare` / :func:`coordinate` and :class:`~.writer.ArchiveWriter` every write
through :func:`encode`; no output decides its own encoding (docs/archive.md, "Encoding").

* **Types.**  CF-1.8 knows byte, short, int, float, double and char.  Floating data are
  float64 (float32 kept), NaN where missing (``_FillValue = NaN``).  Integers are int8
  (category codes and flags), int16 or int32 as declared; any wider or unsigned integer
  type (``i8``, ``u4`` ...) is stored as int32, and a value outside int32 is an error
  naming the variable, never a silent wrap.  ``bool`` is int8 ``0 1`` with
  ``flag_values``/``flag_meanings = "false true"`` and xarray's ``dtype = "bool"``
  attribute (xarray decodes it back to bool).
* **Strings** (label coordinates: ``coord = x y z``, ``region = bulk layer`` ...) are
  fixed-length char arrays with a ``NAME_strlen`` dimension and ``_Encoding = "utf-8"``:
  xarray decodes them back into a string index (``.sel(coord="x")``); no variable-length
  strings anywhere (the checker crashes on vlen-string coordinates).
* **Categories.**  An int8 variable is a category code and must declare flags
  (``Variable.flags``: value -> meaning); it gets ``flag_values`` (int8) and
  ``flag_meanings`` (words joined by ``_``).
* **Fill values.**  Floats: ``_FillValue = NaN``.  An integer variable with a declared
  ``fill_value`` (the code written where its point failed) has it as ``_FillValue`` in
  its storage type, so xarray reads it as NaN there (the values read back are the ones
  the archive always gave); integers without one have no ``_FillValue``.  Coordinates
  never have one.
* **Units.**  A dimensionless quantity (declared ``units = "1"``) has no ``units``
  attribute (CF 3.1: a variable without units is dimensionless), so xarray labels read
  ``long_name`` alone instead of ``long_name [1]``; other units must be UDUNITS names
  (``radian``).  Flags and string labels carry no units.
* **Attributes** go through :func:`cf_attr` (no int64, no bool).
"""

from __future__ import annotations

import numpy as np

#: Changes of this policy change the layout fingerprint (a work file written under another
#: policy is not reopened).
ENCODING_VERSION = "cf-encoding-1"
#: The labels of every ``coord`` dimension (Cartesian components), in every output.
COORD_LABELS = ("x", "y", "z")
COORD_ATTRS = {"long_name": "Cartesian component",
               "description": "component of a position: x, y or z (sphere radius 1)"}
#: Longest ``long_name`` of a built-in variable (a label for xarray's plots: a few words; the
#: full sentence is the ``description``); tests/test_cf_compliance.py holds outputs to it.
LONG_NAME_MAX = 50
#: storage types CF-1.8 accepts (netCDF classic types without the unsigned and 64-bit ones)
ALLOWED = ("i1", "i2", "i4", "f4", "f8", "S1")
_INT32 = (-2**31, 2**31 - 1)


class EncodingError(ValueError):
    """A declaration or a value the archive cannot store CF-1.8-legally."""


def cf_attr(v):
    """Attribute values as CF likes them: no int64, no bool, arrays as small ints."""
    if isinstance(v, (bool, np.bool_)):
        return np.int8(v)
    if isinstance(v, (int, np.integer)):
        return np.int32(v) if -2**31 <= int(v) < 2**31 else np.float64(v)
    if isinstance(v, np.ndarray) and v.dtype.kind in "iu" and v.dtype.itemsize > 4:
        return _int32(v, "attribute")
    if isinstance(v, np.ndarray) and v.dtype.kind == "b":
        return v.astype(np.int8)
    return v


def storage_dtype(dtype) -> np.dtype:
    """The on-disk type of values of ``dtype``."""
    dt = np.dtype(dtype)
    if dt.kind == "b":
        return np.dtype("i1")
    if dt.kind == "f":
        return np.dtype("f4") if dt.itemsize <= 4 else np.dtype("f8")
    if dt.kind in "iu":
        if dt.kind == "i" and dt.itemsize <= 4:
            return dt
        if dt.kind == "u" and dt.itemsize == 1:
            return np.dtype("i2")
        if dt.kind == "u" and dt.itemsize == 2:
            return np.dtype("i4")
        return np.dtype("i4")
    if dt.kind in "USO":
        return np.dtype("S1")
    raise EncodingError(f"archive: values of type {dt} cannot be stored (allowed: "
                        "bool, integers, floats, strings)")


def _int32(a, name):
    a = np.asarray(a)
    if a.size and (a.min() < _INT32[0] or a.max() > _INT32[1]):
        bad = a.max() if a.max() > _INT32[1] else a.min()
        raise EncodingError(f"archive variable {name}: value {int(bad)} does not fit int32 "
                            f"(allowed range [{_INT32[0]}, {_INT32[1]}])")
    return a.astype(np.int32)


def encode(name, data, dtype) -> np.ndarray:
    """``data`` as stored in variable ``name`` of on-disk type ``dtype`` (values unchanged;
    an integer outside the type's range is an :class:`EncodingError`)."""
    dt = np.dtype(dtype)
    a = np.asarray(data)
    if a.dtype == dt:
        return a
    if dt.kind == "i" and a.dtype.kind in "iub":
        info = np.iinfo(dt)
        if a.size and a.dtype.kind != "b" and (a.min() < info.min or a.max() > info.max):
            bad = a.max() if a.max() > info.max else a.min()
            raise EncodingError(f"archive variable {name}: value {int(bad)} does not fit "
                                f"{dt.name} (allowed range [{info.min}, {info.max}])")
        return a.astype(dt)
    if dt.kind == "i" and a.dtype.kind == "f":     # integer results computed as floats
        return encode(name, a.astype(np.int64), dt)
    return a.astype(dt)


def out_of_range(data, dtype):
    """Per leading index (grid point), whether ``data`` holds an integer that does not fit
    the stored integer type ``dtype``; ``None`` when nothing can overflow."""
    dt, a = np.dtype(dtype), np.asarray(data)
    if dt.kind != "i" or a.dtype.kind not in "iuf" or not a.ndim or \
            (a.dtype.kind in "iu" and np.can_cast(a.dtype, dt)):
        return None
    info = np.iinfo(dt)
    with np.errstate(invalid="ignore"):
        over = (a < info.min) | (a > info.max)
    return over.reshape(len(a), -1).any(axis=1)


def _meanings(flags, name) -> str:
    words = []
    for m in flags.values():
        w = "_".join(str(m).split())
        if not w:
            raise EncodingError(f"archive variable {name}: empty flag meaning")
        words.append(w)
    return " ".join(words)


def _units(attrs):
    u = attrs.get("units")
    if u is None or str(u).strip() in ("", "1"):
        attrs.pop("units", None)


def declare(name, dtype, attrs, flags=None, fill=None):
    """``(storage dtype, attrs, fill value)`` of data variable ``name`` declared with
    ``dtype``, ``attrs`` and category ``flags`` ({value: meaning}), by the policy."""
    src = np.dtype(dtype)
    dt = storage_dtype(src)
    if dt.str[1:] not in ALLOWED or dt == np.dtype("S1"):
        raise EncodingError(f"archive variable {name}: type {src} cannot be a data variable "
                            "(allowed: bool, integers, floats)")
    attrs = {k: v for k, v in dict(attrs).items() if v is not None}
    if not attrs.get("description") and attrs.get("long_name"):
        attrs["description"] = attrs["long_name"]      # every variable says what it is
    if src.kind == "b":
        flags = flags or {0: "false", 1: "true"}
        attrs["dtype"] = "bool"                       # xarray decodes it back to bool
    if dt == np.dtype("i1") and not flags and "flag_values" not in attrs:
        raise EncodingError(f"archive variable {name}: an int8 variable is a category code "
                            "and must declare its flags (Variable.flags = {value: meaning})")
    if flags:
        attrs["flag_values"] = np.array(sorted(flags), dtype=dt)
        attrs["flag_meanings"] = _meanings(dict(sorted(flags.items())), name)
    if "flag_values" in attrs:
        attrs["flag_values"] = encode(name, np.asarray(attrs["flag_values"]), dt)
        attrs.pop("units", None)
    _units(attrs)
    if dt.kind == "f":
        fill = np.nan
    elif fill is not None:
        fill = encode(name, np.asarray(fill), dt)[()]
    return dt, {k: cf_attr(v) for k, v in attrs.items()}, fill


def coordinate(name, values, attrs):
    """``(values, attrs)`` of coordinate ``name`` by the policy: integers as int32, floats
    as float64, strings kept as strings (the writer stores them as char arrays);
    ``coord`` always holds :data:`COORD_LABELS`."""
    arr = np.asarray(values)
    attrs = {k: v for k, v in dict(attrs).items() if v is not None}
    if name == "coord":
        if arr.size != len(COORD_LABELS):
            raise EncodingError(f"archive dimension coord must have {len(COORD_LABELS)} entries "
                                f"(x, y, z), got {arr.size}")
        arr, attrs = np.array(COORD_LABELS), dict(COORD_ATTRS)
    if arr.dtype.kind in "USO":
        arr = np.array([str(s) for s in arr.ravel()]).reshape(arr.shape)
        attrs.pop("units", None)
        attrs.pop("flag_values", None)
        attrs.pop("flag_meanings", None)
    elif arr.dtype.kind in "iub":
        arr = _int32(arr, name)
    elif arr.dtype.kind == "f":
        arr = arr.astype(np.float64)
    else:
        raise EncodingError(f"archive coordinate {name}: type {arr.dtype} cannot be stored")
    if "flag_values" in attrs:
        attrs["flag_values"] = encode(name, np.asarray(attrs["flag_values"]), arr.dtype)
        attrs.pop("units", None)
    _units(attrs)
    return arr, {k: cf_attr(v) for k, v in attrs.items()}


def create_coordinate(nc, name, dims, values, attrs):
    """Create coordinate ``name`` in the netCDF4 dataset ``nc`` (char array for strings)."""
    import netCDF4

    vals = np.asarray(values)
    if vals.dtype.kind in "US":
        raw = np.array([s.encode("utf-8") for s in vals.ravel()])
        n = max(1, max((len(s) for s in raw), default=1))
        sdim = f"{name}_strlen"
        nc.createDimension(sdim, n)
        var = nc.createVariable(name, "S1", tuple(dims) + (sdim,))
        var.setncatts({**attrs, "_Encoding": "utf-8"})
        var.set_auto_chartostring(False)
        var[:] = netCDF4.stringtochar(raw.astype(f"S{n}"))
        var.set_auto_chartostring(True)
        return var
    var = nc.createVariable(name, vals.dtype, dims, fletcher32=True,
                            chunksizes=(max(1, len(vals)),))
    var.setncatts(attrs)
    var[:] = vals
    return var


def xarray_encoding(ds) -> dict:
    """``encoding`` for ``ds.to_netcdf`` by this policy, for an archive rewritten through
    xarray (``compare -o``): coordinates without ``_FillValue``, strings as char arrays,
    wide integers as int32 (range-checked), dimensionless ``units`` dropped.  Variables
    it does not change keep the encoding xarray read (their ``.encoding``)."""
    keep = ("dtype", "_FillValue", "zlib", "complevel", "shuffle", "fletcher32", "chunksizes",
            "contiguous", "endian")
    enc = {}
    for name, var in ds.variables.items():
        _units(var.attrs)
        for k, v in list(var.attrs.items()):
            var.attrs[k] = cf_attr(v)
        e = {}
        if name in ds.coords and var.dtype.kind in "iuf":
            e["_FillValue"] = None
        kind = var.dtype.kind
        if kind in "OUS":
            e["dtype"] = "S1"
            e["_FillValue"] = None
            var.attrs.pop("units", None)
        elif kind in "iu" and storage_dtype(var.dtype) != var.dtype and "dtype" not in var.encoding:
            if var.size:
                encode(name, np.asarray(var.values), storage_dtype(var.dtype))   # range check
            e["dtype"] = storage_dtype(var.dtype)
        if e:
            enc[name] = {**{k: v for k, v in var.encoding.items() if k in keep}, **e}
    return enc
