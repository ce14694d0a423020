"""The volume that never flows: the share of the bed never sheared by either rotation.

Above half full a core about each rotation axis stays in solid-body rotation (its circles pass
below the lens); material in both cores at every switch is never sheared
(docs/fill_fraction.md section 5).  Inside the cores the period map is the fixed rotation
``Q = R_x(theta_x) R_z(theta_z)``, so a tracer has never been sheared after ``n`` periods iff
each period moved it by ``Q`` exactly: a passage through a flowing layer shifts its phase along
the streamline (the layer is crossed in ``eps pi``, not in the arc's angle), which moves it off
``Q X``.  This module runs uniform tracers in the bed on the driver and counts those that moved
rigidly every period (to ``tol``).

The count is an upper estimate that decreases with ``periods`` (a tracer that would reach a
layer later is still counted) and converges to the never-sheared set ``N``; it lies between
the analytic bounds of section 5: the ball ``|X| < r_c = ys - max(eps) sqrt(1 - ys^2)`` (never
sheared for every protocol) and ``Core_z`` intersected with ``Core_x``.  Below or at half full
there is no core and the share is 0 (a corner-set tracer has flowed: counted as sheared).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.integrators import get_method
from ..protocol import param_record, surface_heights


def bed_points(n, fill, rng):
    """``n`` points uniform in the bed (the unit ball below ``y = ys``), by rejection."""
    ys = float(surface_heights(fill))
    out = np.empty((0, 3))
    while len(out) < n:
        p = rng.uniform(-1.0, 1.0, size=(2 * (n - len(out)) + 64, 3))
        p = p[(np.einsum("ij,ij->i", p, p) < 1.0) & (p[:, 1] < ys)]
        out = np.concatenate([out, p])
    return out[:n]


def rigid_period(theta_z, theta_x):
    """The matrix of one period in solid-body rotation: about z by ``theta_z`` (clockwise:
    ``x' = x cos + y sin``, ``y' = y cos - x sin``), then about x by ``theta_x`` (the same
    with ``z`` in place of ``x``)."""
    cz, sz = math.cos(theta_z), math.sin(theta_z)
    cx, sx = math.cos(theta_x), math.sin(theta_x)
    Rz = np.array([[cz, sz, 0.0], [-sz, cz, 0.0], [0.0, 0.0, 1.0]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return Rx @ Rz


def never_sheared(points, eps_z, eps_x, theta_z, theta_x, fill, periods=50, tol=1e-9,
                  method="exact"):
    """Per point, whether it moved rigidly (by :func:`rigid_period`) in each of ``periods``
    periods of the map at fill ``fill`` (bool array)."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    R = param_record(eps_z, eps_x, theta_z, theta_x, fill)
    m = get_method(method)
    path, status = m.orbit_record(pts, R, int(periods))
    Q = rigid_period(theta_z, theta_x)
    ok = status == 0
    step = path[:, 1:] - path[:, :-1] @ Q.T
    ok &= np.all(np.abs(step) <= tol, axis=(1, 2))
    return ok


def never_sheared_fraction(eps_z, eps_x, theta_z, theta_x, fill, tracers=20000, periods=50,
                           seed=0, tol=1e-9):
    """``(fraction, stderr)``: the share of the bed's volume never sheared in ``periods``
    periods, from ``tracers`` uniform points (binomial standard error)."""
    if float(fill) <= 0.5:
        return 0.0, 0.0            # no rigid core at or below half full (section 5)
    pts = bed_points(tracers, fill, np.random.default_rng(seed))
    k = never_sheared(pts, eps_z, eps_x, theta_z, theta_x, fill, periods, tol)
    p = float(k.mean())
    return p, math.sqrt(max(p * (1.0 - p), 1.0 / tracers) / tracers)


def ball_fraction(eps, fill):
    """The analytic lower bound: the volume share of the ball ``|X| < r_c`` of the bed."""
    ys = float(surface_heights(fill))
    rc = max(0.0, ys - eps * math.sqrt(1.0 - ys * ys))
    return rc ** 3 / float(fill)
