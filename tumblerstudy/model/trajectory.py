"""Continuous trajectory of one tracer through whole periods (for Fig. radial_change).

The exact map (:mod:`.exact`) jumps from the start to the end of a rotation by
advancing the streamline phase ``s -> (s + theta) mod T``.  Here the same phase is
advanced in ``samples_per_rotation`` equal steps of rotation angle, and each
intermediate position is rebuilt with :func:`.exact.position`, so the path is exact
(no integration error).  The end point of each rotation is computed by
:func:`.exact.advance` itself, so it is bitwise what :func:`tumblerstudy.rotate` gives
(and what :func:`tumblerstudy.iterate` gives, up to the last bits its vectorised
kernels may differ by).

Region of a sample: flowing layer iff its phase lies strictly inside
``(0, eps*pi)`` (the layer arc of the streamline, Appendix A.4), the same partition
as :func:`tumblerstudy.in_layer` away from the interface (interface points count
as bulk there and here).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from . import exact
from .api import _as_protocol, _n_periods, as_points

_JIT = dict(cache=True, nogil=True, error_model="numpy")
PI = math.pi


@numba.njit(**_JIT)
def _rotation_path(a, y, b, eps, theta, n, out_a, out_y, out_lay, k0):
    """Samples ``k0 .. k0+n-1`` of one rotation; returns the end point ``(a, y)``."""
    A, D, L2, s0, T, lay0 = exact.streamline_state(a, y, b, eps)
    epi = eps * PI
    for k in range(n):
        if k == 0:
            out_a[k0] = a
            out_y[k0] = y
            out_lay[k0] = lay0
            continue
        s = s0 + theta * (k / n)
        s = s - T * math.floor(s / T)
        if s >= T:
            s = 0.0
        pa, py = exact.position(A, D, eps, s)
        out_a[k0 + k] = pa
        out_y[k0 + k] = py
        out_lay[k0 + k] = (s > 0.0) and (s < epi)
    # the end point by the map's own single-axis kernel: bitwise what rotate() gives
    return exact.advance(a, y, b, eps, theta)


@numba.njit(**_JIT)
def trajectory_kernel(x, y, z, ez, ex, tz, tx, n_periods, n, pos, lay):
    """Fill ``pos[(2n) * p + k]`` (and ``lay``) for periods ``p``; last row is the end point."""
    xa = np.empty(pos.shape[0])
    ya = np.empty(pos.shape[0])
    for p in range(n_periods):
        k0 = 2 * n * p
        # rotation about z: flow coordinate x, transverse z
        x1, y1 = _rotation_path(x, y, z, ez, tz, n, xa, ya, lay, k0)
        for k in range(n):
            pos[k0 + k, 0] = xa[k0 + k]
            pos[k0 + k, 1] = ya[k0 + k]
            pos[k0 + k, 2] = z
        x = x1
        y = y1
        # rotation about x: flow coordinate z, transverse x
        z1, y1 = _rotation_path(z, y, x, ex, tx, n, xa, ya, lay, k0 + n)
        for k in range(n):
            pos[k0 + n + k, 0] = x
            pos[k0 + n + k, 1] = ya[k0 + n + k]
            pos[k0 + n + k, 2] = xa[k0 + n + k]
        z = z1
        y = y1
    m = pos.shape[0] - 1
    pos[m, 0] = x
    pos[m, 1] = y
    pos[m, 2] = z


def trajectory(point, protocol, n_periods=1, samples_per_rotation=200):
    """Continuous path of ``point`` over ``n_periods`` periods (z rotation, then x rotation).

    Returns an :class:`xarray.Dataset` on the dimension ``sample`` (length
    ``2 * n_periods * samples_per_rotation + 1``) with

    * ``position`` (``sample``, ``coord``): ``(x, y, z)`` of each sample;
    * ``radius``: ``|X|``;
    * ``angle``: total rotation angle from the start (radian; the sum of all
      rotations so far, whatever the axis, as in Fig. radial_change's abscissa);
    * ``axis``: ``"z"`` or ``"x"``, the rotation in progress (the last sample gets
      the axis of the last rotation);
    * ``region``: ``"layer"`` or ``"bulk"`` with respect to that rotation's layer;
      ``in_layer`` the same as booleans;
    * ``period`` (int): the period the sample belongs to (0-based);
      ``rotation_end`` (bool): True where a rotation has just ended, i.e. the first
      sample of every rotation after the first, and the last sample.  Positions
      there equal :func:`tumblerstudy.rotate` bit for bit.

    Each rotation of angle ``theta`` is sampled at ``theta * k / samples_per_rotation``,
    ``k = 0 .. samples_per_rotation - 1``; the next rotation starts where it ends.
    """
    import xarray as xr

    pts, single = as_points(point, "point")
    if not single and pts.shape[0] != 1:
        raise ValueError("trajectory takes one point (shape (3,))")
    p = _as_protocol(protocol)
    n_per = _n_periods(n_periods)
    if n_per < 1:
        raise ValueError(f"n_periods must be >= 1, got {n_periods!r}")
    n = int(samples_per_rotation)
    if n < 1 or n != samples_per_rotation:
        raise ValueError(f"samples_per_rotation must be an integer >= 1, got {samples_per_rotation!r}")
    m = 2 * n * n_per + 1
    pos = np.empty((m, 3))
    lay = np.zeros(m, dtype=np.bool_)
    x0, y0, z0 = pts[0]
    trajectory_kernel(float(x0), float(y0), float(z0), p.eps_z, p.eps_x, p.theta_z, p.theta_x,
                      n_per, n, pos, lay)
    # region of the final sample with respect to the last (x) rotation's layer
    st = np.empty((1, 6))
    exact.streamline_kernel(np.ascontiguousarray(pos[-1:]), p.eps_x, 1, st)
    lay[-1] = st[0, 5] > 0.5
    k = np.arange(m - 1)
    rot = k // n                       # rotation index 0, 1, 2, ...
    frac = (k % n) / n
    is_x = rot % 2 == 1
    theta_rot = np.where(is_x, p.theta_x, p.theta_z)
    # total angle: whole periods done + (theta_z if in the x rotation) + fraction
    done = (rot // 2) * (p.theta_z + p.theta_x) + np.where(is_x, p.theta_z, 0.0)
    angle = np.append(done + frac * theta_rot, n_per * (p.theta_z + p.theta_x))
    axis = np.append(np.where(is_x, "x", "z"), "x")
    period = np.append(rot // 2, n_per - 1)
    end = np.zeros(m, dtype=bool)
    end[n::n] = True
    end[-1] = True
    ds = xr.Dataset(
        {
            "position": (("sample", "coord"), pos,
                         {"long_name": "tracer position", "units": "1"}),
            "radius": (("sample",), np.sqrt(np.einsum("ij,ij->i", pos, pos)),
                       {"long_name": "distance from the centre |X|", "units": "1"}),
            "angle": (("sample",), angle,
                      {"long_name": "total rotation angle", "units": "radian"}),
            "axis": (("sample",), axis, {"long_name": "axis of the rotation in progress"}),
            "region": (("sample",), np.where(lay, "layer", "bulk"),
                       {"long_name": "region w.r.t. the current rotation's flowing layer"}),
            "in_layer": (("sample",), lay,
                         {"long_name": "in the flowing layer of the current rotation"}),
            "period": (("sample",), period, {"long_name": "period index (0-based)", "units": "1"}),
            "rotation_end": (("sample",), end,
                             {"long_name": "a rotation ends at this sample"}),
        },
        coords={"coord": ["x", "y", "z"], "sample": np.arange(m)},
        attrs={"eps_z": p.eps_z, "eps_x": p.eps_x, "theta_z": p.theta_z, "theta_x": p.theta_x,
               "n_periods": n_per, "samples_per_rotation": n,
               "description": "exact continuous path (streamline phase advanced in equal steps)"},
    )
    return ds
