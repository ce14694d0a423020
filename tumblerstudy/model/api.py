"""Validating public wrappers around the exact-map kernels.

Points are arrays of shape ``(n, 3)`` holding ``(x, y, z)`` in the filled half-ball
``|X| <= 1, y <= 0`` (sphere radius 1).  A single point of shape ``(3,)`` is also
accepted and the result then has the point's shape.
"""

from __future__ import annotations

import numpy as np

from ..protocol import FILL, FILL_HALF, YS, Protocol, _check_eps, surface_heights
from . import exact, integrators

#: Points may lie this far outside the half-ball (round-off of user input); they are
#: projected onto it (|X| scaled to 1, y set to 0) before any computation.
DOMAIN_TOL = 1e-10

_AXES = {"z": 0, "x": 1}


class DomainError(ValueError):
    """Points outside the filled half-ball, or not finite."""


def _fmt_rows(idx, pts, limit=5):
    shown = ", ".join(f"#{i} ({pts[i, 0]:.6g}, {pts[i, 1]:.6g}, {pts[i, 2]:.6g})" for i in idx[:limit])
    more = f" and {len(idx) - limit} more" if len(idx) > limit else ""
    return shown + more


def as_points(points, name="points", ys=0.0):
    """Validate ``points`` and return ``(array (n, 3) float64 C-contiguous, was_single)``.

    Raises :class:`DomainError` (a ``ValueError``) naming how many and which rows are
    not finite or lie outside the half-ball beyond :data:`DOMAIN_TOL`.  Rows within the
    tolerance are projected onto the domain (a copy; the input is never modified).
    """
    if np.iscomplexobj(points):  # float64 conversion would silently drop the imaginary part
        raise ValueError(f"{name} must be real; got a complex array")
    try:
        arr = np.array(points, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (n, 3): {exc}") from None
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3) or (3,), got shape {np.shape(points)}")
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if bad.size:
        raise DomainError(
            f"{bad.size} of {arr.shape[0]} {name} are not finite (NaN or inf): {_fmt_rows(bad, arr)}")
    r2 = np.einsum("ij,ij->i", arr, arr)
    out = np.flatnonzero((r2 > (1.0 + DOMAIN_TOL) ** 2) | (arr[:, 1] > ys + DOMAIN_TOL))
    if out.size:
        what = "half-ball |X| <= 1, y <= 0" if ys == 0.0 else f"ball |X| <= 1, y <= {ys:.6g}"
        raise DomainError(
            f"{out.size} of {arr.shape[0]} {name} lie outside the filled {what} "
            f"(tolerance {DOMAIN_TOL:g}): {_fmt_rows(out, arr)}")
    np.minimum(arr[:, 1], ys, out=arr[:, 1])
    over = r2 > 1.0
    if over.any():
        arr[over] /= np.sqrt(r2[over])[:, None]
    return np.ascontiguousarray(arr), single


def _surface_of(protocol):
    """``ys`` of a protocol's fill (0.0 when half full or not yet a valid protocol)."""
    f = protocol.get("fill") if isinstance(protocol, dict) else getattr(protocol, "fill", None)
    try:
        f = float(f)
    except (TypeError, ValueError):
        return 0.0
    return float(surface_heights([f])[0]) if 0.0 < f < 1.0 and f != FILL_HALF else 0.0


def _as_protocol(protocol):
    if isinstance(protocol, Protocol):
        return protocol
    if isinstance(protocol, dict):
        return Protocol(**protocol)
    if isinstance(protocol, (tuple, list)) and len(protocol) == 4:
        return Protocol(*protocol)
    raise TypeError("protocol must be a Protocol, a dict of its four fields, or a 4-tuple")


def _n_periods(n):
    if isinstance(n, (bool, np.bool_)) or int(n) != n:
        raise ValueError(f"n_periods must be an integer, got {n!r}")
    return int(n)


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
    """Apply the period map ``Phi`` (z rotation then x rotation) ``n_periods`` times.

    Negative ``n_periods`` applies the inverse ``Phi^{-1}``.  Returns an array of the
    same shape as ``points``.  ``parallel=True`` runs a numba ``prange`` kernel (do not
    use it inside dask workers: one level of parallelism at a time).

    ``method`` selects the integrator (:mod:`.integrators`: ``"exact"`` (default),
    ``"exact32"`` (returns float32), ``"rk4"`` (``dt``, ``interface``), ``"dopri5"``
    (``rtol``, ``atol``, ``max_steps``, ``interface``)); its settings are keyword
    arguments, e.g. ``iterate(pts, p, 10, method="rk4", dt=1e-3)``.

    ``device="cuda"`` runs the closed forms (``exact``, ``exact32``) on the GPU, one thread
    per point (:mod:`.backends.cuda`, ``docs/gpu.md``; ``parallel`` does not apply); without
    a GPU it raises :class:`~.backends.DeviceUnavailable` (a ``ValueError``).
    """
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
    """Positions after ``0, 1, ..., n_periods`` periods: array ``(n, |n_periods|+1, 3)``.

    Negative ``n_periods`` follows the inverse map.  ``method``, its settings and ``device``
    as in :func:`iterate`.
    """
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


def _axis(axis):
    try:
        return _AXES[axis]
    except KeyError:
        raise ValueError(f"axis must be 'z' or 'x', got {axis!r}") from None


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
    R2 = 1.0 - (1.0 - eps * eps) * st[:, 1]
    return _ret(np.sqrt(np.clip(R2, 0.0, None)), single)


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
