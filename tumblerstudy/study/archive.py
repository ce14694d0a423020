"""Assembling results into the labelled dataset, and reading archives back.

Layout (one netCDF4 file per study)
    * **Coordinates.**  Every parameter the study file names is a *dimension
      coordinate*, also when it holds a single value (size-1 dimension): the
      dimensions of a variable are then the same in every archive whatever the grid
      varies, so archives concatenate and ``ds.sel(eps_x=0.165, method="nearest")``
      always works (use ``ds.squeeze()`` before plotting).  Parameters the study
      does not name are absent.  With ``[[cases]]`` the dimension is ``case`` and
      the parameters are coordinates along it.  Coordinates carry CF ``units``
      (``radian`` for angles, ``1`` for the dimensionless ones), ``long_name`` and
      ``description`` (CF has no ``standard_name`` for these quantities).
    * **Data variables** carry exactly the parameter dimensions they depend on (in
      the order ``eps_z, eps_x, theta_z, theta_x, rbar``) followed by their extra
      dimensions, and the attributes ``long_name``, ``units``, ``description``,
      ``output`` and ``output_knobs`` (JSON).  Floating variables are NaN where their
      point failed.
    * ``status`` (every grid dimension; ``0`` done, ``1`` failed; CF ``flag_values``/
      ``flag_meanings``) and ``error`` (the error text of failed points, ``""``
      otherwise).
    * Global attributes: ``Conventions``, ``title``, versions
      (``tumblerstudy_version``, ``tumblerstudy_commit`` when known, numpy, numba,
      xarray, dask, distributed, netCDF4, python), ``study_text``, ``study_sha256``,
      ``study_fingerprint``, ``method`` (JSON), ``outputs`` (JSON of the knobs),
      ``start_time``/``end_time`` (UTC ISO 8601), ``host``, ``scheduler`` and the run
      counts ``points_total``, ``points_computed``, ``points_reused``,
      ``points_failed`` (these count computations of an output at one of its distinct
      points, summed over outputs), ``tasks``, ``parts_rejected`` and ``task_seconds`` (the
      summed time the tasks spent computing, on the workers).
"""

from __future__ import annotations

import json
import os
import platform
import socket
import subprocess

import numpy as np
import xarray as xr

from .. import __version__
from ..scenes.base import PARAM_ATTRS, PARAMS
from .spec import canonical


def versions() -> dict:
    import dask
    import distributed
    import netCDF4
    import numba

    return {"tumblerstudy_version": __version__, "numpy_version": np.__version__,
            "numba_version": numba.__version__, "xarray_version": xr.__version__,
            "dask_version": dask.__version__, "distributed_version": distributed.__version__,
            "netCDF4_version": netCDF4.__version__, "python_version": platform.python_version()}


def package_commit() -> str:
    """The git commit of the package source when it is a git checkout, else ``""``."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        r = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                           timeout=5)
        return r.stdout.strip() if r.returncode == 0 else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def param_coords(spec) -> tuple[dict, tuple]:
    """Coordinates and the grid dims of ``spec``."""
    coords = {}
    if spec.is_product:
        for p in spec.params:
            coords[p] = xr.Variable((p,), spec.axes[p], dict(PARAM_ATTRS[p]))
        return coords, tuple(spec.params)
    coords["case"] = xr.Variable(("case",), np.arange(spec.n_points), {"long_name": "case index",
                                                                        "units": "1"})
    for p in spec.params:
        coords[p] = xr.Variable(("case",), spec.points[p], dict(PARAM_ATTRS[p]))
    return coords, ("case",)


def assemble(spec, plans, values: dict, status: dict, errors: dict, attrs: dict) -> xr.Dataset:
    """Build the dataset.

    ``values[name][var]``: array ``(n_unique, *extra)`` over the output's distinct
    points; ``status[name]``: ``(n_unique,)`` int8; ``errors[name]``: list of str.
    """
    coords, grid_dims = param_coords(spec)
    data_vars = {}
    grid_status = np.zeros(spec.n_points, dtype=np.int8)
    grid_errors = [[] for _ in range(spec.n_points)]
    for op in plans:
        out = op.output
        extra = out.extra_dims(op.knobs)
        for dim, (vals, cattrs) in out.extra_coords(op.knobs).items():
            coords[dim] = xr.Variable((dim,), np.asarray(vals), dict(cattrs))
        st = status[op.name][op.inverse]
        grid_status = np.maximum(grid_status, st)
        for g in np.flatnonzero(st):
            grid_errors[g].append(errors[op.name][op.inverse[g]])
        for v in out.variables:
            arr = values[op.name][v.name][op.inverse]          # (n_grid, *extra)
            vattrs = v.attrs()
            vattrs.update(output=op.name, output_knobs=json.dumps(canonical(op.knobs)))
            if spec.is_product:
                arr = arr.reshape(spec.shape() + arr.shape[1:])
                vdims = out.variable_dims(v)
                sel = tuple(slice(None) if p in vdims else 0 for p in spec.params)
                arr = arr[sel]
                dims = tuple(p for p in spec.params if p in vdims) + tuple(v.dims)
            else:
                dims = ("case",) + tuple(v.dims)
            if np.dtype(v.dtype).kind != "f" and v.fill_value is not None:
                vattrs["_FillValue"] = v.fill_value
            data_vars[v.name] = xr.Variable(dims, arr.astype(v.dtype, copy=False), vattrs)
            for d in v.dims:
                if d not in extra:
                    raise ValueError(f"output {op.name}: variable {v.name} uses dim {d!r} "
                                     "that extra_dims does not size")
    shape = spec.shape()
    data_vars["status"] = xr.Variable(grid_dims, grid_status.reshape(shape), {
        "long_name": "computation status of the grid point", "units": "1",
        "flag_values": np.array([0, 1], dtype=np.int8), "flag_meanings": "done failed",
        "description": "0: every requested output computed; 1: at least one output failed (see error)"})
    err = np.array(["; ".join(e) for e in grid_errors], dtype=object).reshape(shape)
    data_vars["error"] = xr.Variable(grid_dims, err, {
        "long_name": "error text of failed grid points", "units": "1",
        "description": "empty where status is done; else 'output: ExceptionType: message'"})
    ds = xr.Dataset(data_vars, coords=coords, attrs=attrs)
    return ds


def global_attrs(spec, study_fp: str) -> dict:
    a = {"Conventions": "CF-1.8", "title": spec.name, "description": spec.description,
         "source": "tumblerstudy (blinking spherical tumbler; Christov, Lueptow, Ottino & Sturman, "
                   "SIAM J. Appl. Dyn. Syst. 2014)"}
    a.update(versions())
    a["tumblerstudy_commit"] = package_commit()
    a.update(study_file=os.path.basename(spec.label), study_text=spec.text,
             study_sha256=spec.sha256, study_fingerprint=study_fp,
             method=json.dumps(canonical(spec.method)), method_kind=spec.method["kind"],
             outputs=json.dumps(canonical(spec.outputs)), host=socket.gethostname())
    return a


def open_archive(path) -> xr.Dataset:
    """Open a study archive lazily (values are read from disk on first use)."""
    return xr.open_dataset(os.fspath(path), engine="netcdf4")


def describe_archive(path) -> str:
    """Human summary printed by ``tumblerstudy info``."""
    with open_archive(path) as ds:
        a = ds.attrs
        lines = [f"{os.path.basename(os.fspath(path))}: study {a.get('title', '?')!r}"]
        if a.get("description"):
            lines.append(f"  {a['description']}")
        order = {p: i for i, p in enumerate(("case",) + PARAMS)}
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
        lines.append("variables:")
        for name, v in ds.data_vars.items():
            if name in ("status", "error"):
                continue
            vals = v.values
            rng = ""
            if vals.dtype.kind == "f":
                fin = vals[np.isfinite(vals)]
                rng = f"  {fin.min():.4g} .. {fin.max():.4g}" if fin.size else "  all NaN"
            lines.append(f"  {name} ({', '.join(v.dims)}) [{v.attrs.get('units', '')}] "
                         f"{v.attrs.get('long_name', '')}{rng}")
        st = ds["status"].values
        nfail = int((st != 0).sum())
        lines.append(f"status: {st.size - nfail} done, {nfail} failed")
        if nfail:
            errs = ds["error"].values.ravel()[st.ravel() != 0]
            for e in list(dict.fromkeys(errs))[:5]:
                lines.append(f"  failed: {e}")
        lines.append(f"method: {a.get('method', '')}")
        lines.append(f"outputs: {a.get('outputs', '')}")
        lines.append(f"run: {a.get('start_time', '?')} .. {a.get('end_time', '?')} on {a.get('host', '?')} "
                     f"via {a.get('scheduler', '?')}; computed {a.get('points_computed', '?')}, "
                     f"reused {a.get('points_reused', '?')} points")
        lines.append(f"study sha256: {a.get('study_sha256', '')}")
        lines.append(f"tumblerstudy {a.get('tumblerstudy_version', '?')} "
                     f"{a.get('tumblerstudy_commit', '')[:12]}; numpy {a.get('numpy_version', '?')}, "
                     f"numba {a.get('numba_version', '?')}, xarray {a.get('xarray_version', '?')}, "
                     f"dask {a.get('dask_version', '?')}")
    return "\n".join(lines)
