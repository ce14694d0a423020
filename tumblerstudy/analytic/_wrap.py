"""Broadcasting over numpy arrays and xarray objects for the closed forms.

Every public formula is written once as a numpy kernel of broadcastable ndarrays
(``np.*`` ufuncs and ``np.where`` only).  :func:`dispatch` calls the kernel on plain
arrays, or, when any argument is an xarray ``DataArray``/``Variable``, through
``xarray.apply_ufunc`` so that dimensions and coordinates are kept.  Outputs that
add trailing dimensions (the four shell points, the three components, the
resonance order ``k``) get named dimensions and coordinates.  Inputs are computed
eagerly: load dask-backed xarray objects (``.load()``) before calling.
"""

from __future__ import annotations

import numpy as np


def _is_xarray(obj) -> bool:
    mod = type(obj).__module__
    return mod.startswith("xarray.")


def _as_float(a):
    return np.asarray(a, dtype=np.float64)


def _unwrap0(r):
    """Return numpy scalars for 0-d results (so scalar in, scalar out)."""
    if isinstance(r, np.ndarray) and r.ndim == 0:
        return r[()]
    return r


def _broadcast_outputs(kernel, dims, single):
    """Wrap ``kernel`` so that every output has the inputs' full broadcast shape."""
    def run(*a):
        shape = np.broadcast_shapes(*(np.shape(v) for v in a))
        res = kernel(*a)
        outs = (res,) if single else tuple(res)
        fixed = []
        for o, d in zip(outs, dims):
            o = np.asarray(o)
            core = o.shape[o.ndim - len(d):] if d else ()
            want = shape + core
            fixed.append(o if o.shape == want else np.array(np.broadcast_to(o, want)))
        return fixed[0] if single else tuple(fixed)
    return run


def dispatch(kernel, args, out_dims=None, coords=None):
    """Apply ``kernel(*args)``; ``out_dims`` lists each output's new trailing dims.

    ``out_dims=None`` means one output with no new dims.  With several outputs the
    kernel returns a tuple and ``out_dims`` is a list of tuples (one per output);
    ``coords`` maps new dim names to coordinate values.
    """
    single = out_dims is None
    dims = [()] if single else list(out_dims)
    kernel = _broadcast_outputs(kernel, dims, single)
    if any(_is_xarray(a) for a in args):
        import xarray as xr

        func = kernel
        if not single and len(dims) == 1:  # apply_ufunc expects a bare array then
            def func(*a):
                return kernel(*a)[0]
        args = [a if _is_xarray(a) else _as_float(a) for a in args]
        res = xr.apply_ufunc(func, *args, output_core_dims=dims)
        if len(dims) == 1:
            res = (res,)
        outs = tuple(res)
        if coords:
            fixed = []
            for o in outs:
                new = {k: v for k, v in coords.items() if k in o.dims}
                fixed.append(o.assign_coords(new) if new else o)
            outs = tuple(fixed)
        return outs[0] if single else outs
    res = kernel(*[a if isinstance(a, str) else _as_float(a) for a in args])
    if single:
        return _unwrap0(res)
    return tuple(_unwrap0(r) for r in res)
