"""Validating public wrappers around the exact-map kernels.

Points are arrays of shape ``(n, 3)`` holding ``(x, y, z)`` in the filled half-ball
``|X| <= 1, y <= 0`` (sphere radius 1).  A single point of shape ``(3,)`` is also
accepted and the result then has the point's shape.
"""

from __future__ import annotations

import numpy as np

from ..points import DOMAIN_TOL, DomainError, as_points  # noqa: F401  (re-exported)
from ..points import as_protocol as _as_protocol
from ..points import axis_index as _axis
from ..points import n_periods as _n_periods
from ..points import surface_of as _surface_of
from ..closed_form_numpy import radius_from_wall_distance
from ..protocol import FILL, FILL_HALF, _check_eps
from . import exact, integrators

def _on_device(device, name, m, pts, R, n):
    """``(out, status)`` of :mod:`.backends.cuda`'s ``name`` (``iterate_record`` /
    ``orbit_record``) for ``device="cuda"``, or ``None`` for ``"cpu"`` (the hook of issue 21)."""
    from .backends import check_device, cuda_backend

    if check_device(device) == "cpu":
        return None
    bad = np.flatnonzero(np.atleast_2d(R)[:, FILL] != FILL_HALF)
    if bad.size:
        raise ValueError(f"device='cuda': fill = {np.atleast_2d(R)[bad[0], FILL]:g} is not on the GPU "
                         "yet (half full only, fill = 0.5); use device='cpu'")
    return getattr(cuda_backend(), name)(m, pts, R, n)


def iterate(points, protocol, n_periods=1, *, parallel=False, method="exact", device="cpu",
            **settings):
    """The compiled path of ``ts.iterate`` (:func:`tumblerstudy.api_numpy.iterate`, whose
    docstring is the reference): every call on the Numba kernels, validated the same way."""
    from ..validate import period_count, plain_array

    pts, single = as_points(plain_array("points", points), ys=_surface_of(protocol))
    p = _as_protocol(protocol)
    n = _n_periods(period_count("n_periods", n_periods))
    m = integrators.get_method(method, **settings)
    res = _on_device(device, "iterate_record", m, pts, p.record, n)
    out, status = res if res is not None else m.iterate_record(pts, p.record, n, parallel=parallel)
    integrators._raise_failed(m, out, status)
    return out[0] if single else out


def orbit(points, protocol, n_periods, *, method="exact", device="cpu", **settings):
    """The compiled path of ``ts.orbit`` (:func:`tumblerstudy.api_numpy.orbit`, whose
    docstring is the reference)."""
    from ..validate import period_count, plain_array

    pts, single = as_points(plain_array("points", points), ys=_surface_of(protocol))
    p = _as_protocol(protocol)
    n = _n_periods(period_count("n_periods", n_periods))
    m = integrators.get_method(method, **settings)
    res = _on_device(device, "orbit_record", m, pts, p.record, n)
    out, status = res if res is not None else m.orbit_record(pts, p.record, n)
    integrators._raise_failed(m, out, status)
    return out[0] if single else out


def rotate(points, eps, theta, axis="z"):
    """One single-axis rotation (``axis`` 'z' or 'x') of angle ``theta`` (negative: backwards)."""
    pts, single = as_points(points)
    ax = _axis(axis)
    eps = _check_eps("eps", eps)
    theta = float(theta)
    if not np.isfinite(theta):
        raise ValueError(f"theta must be finite, got {theta!r}")
    out = np.empty_like(pts)
    exact.single_axis_kernel(pts, eps, theta, ax, out)
    return out[0] if single else out


def _state(points, eps, axis):
    pts, single = as_points(points)
    eps = _check_eps("eps", eps)
    out = np.empty((pts.shape[0], 6))
    exact.streamline_kernel(pts, eps, _axis(axis), out)
    return pts, out, single, eps


def _ret(v, single):
    return v[0] if single else v


def in_layer(points, eps, axis="z"):
    """True where a point is in the flowing layer of the ``axis`` rotation (``y > -delta``).

    Interface points (``y = -delta``) count as bulk, as in Eq. vel_z ("otherwise").
    """
    _, st, single, _ = _state(points, eps, axis)
    return _ret(st[:, 5] > 0.5, single)


def layer_depth(points, eps):
    """Interface depth ``delta(x, z) = eps sqrt(1 - x^2 - z^2)`` (Eqs. delta_z, delta_x)."""
    pts, single = as_points(points)
    w = np.clip(1.0 - pts[:, 0] ** 2 - pts[:, 2] ** 2, 0.0, None)
    return _ret(eps * np.sqrt(w), single)


def bulk_radius(points, eps, axis="z"):
    """Bulk-radius action of the ``axis`` streamline through each point.

    The radius ``|X|`` the point has (and keeps) while in the bulk of that rotation:
    ``R^2 = 1 - (1 - eps^2) (L^2 - A^2)`` with ``A = |x1|`` the layer-entry abscissa.
    For bulk points it is ``|X|``; it is conserved by the rotation about ``axis`` and, in
    the symmetric case ``eps_z == eps_x``, by the whole period map (paper section 3).
    """
    _, st, single, eps = _state(points, eps, axis)
    return _ret(radius_from_wall_distance(st[:, 1], eps), single)


def streamline_period(points, eps, axis="z"):
    """Period ``T`` of the ``axis`` streamline through each point (Eqs. period, T_y0_z).

    ``T = eps*pi + 2 atan(|x1| / |y1|)``, ranging from ``eps*pi`` (stagnation point
    ``(0, -eps L)``) to ``(1 + eps) pi`` (wall and free surface).
    """
    _, st, single, _ = _state(points, eps, axis)
    return _ret(st[:, 4], single)


def streamline_phase(points, eps, axis="z"):
    """Time since the streamline through each point last entered the flowing layer."""
    _, st, single, _ = _state(points, eps, axis)
    return _ret(st[:, 3], single)


def layer_entry_point(points, eps, axis="z"):
    """Point where each point's ``axis`` streamline enters the layer (Eqs. x1_from_sbr, x1_from_fl).

    Returns ``(n, 3)`` points: for z-rotation ``(x1, -delta(x1), z)`` with ``x1 = -A <= 0``;
    for x-rotation ``(x, -delta, z1)`` with ``z1 = -A``.
    """
    pts, st, single, eps = _state(points, eps, axis)
    A, D = st[:, 0], st[:, 1]
    out = pts.copy()
    out[:, 1] = -eps * np.sqrt(D)
    if _axis(axis) == 0:
        out[:, 0] = -A
    else:
        out[:, 2] = -A
    return _ret(out, single)
