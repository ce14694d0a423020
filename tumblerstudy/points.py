"""Validation of the points and protocols the public API takes (no Numba).

:mod:`tumblerstudy.model.api` (the compiled kernels' wrappers) and
:mod:`tumblerstudy.api_numpy` (a small call of ``ts.iterate``/``ts.orbit`` run in numpy)
check their arguments here, so both raise the same one-line errors; importing this module
loads no Numba.
"""

from __future__ import annotations

import numpy as np

from .protocol import FILL_HALF, Protocol, surface_heights

#: Points may lie this far outside the half-ball (round-off of user input); they are
#: projected onto it (|X| scaled to 1, y set to 0) before any computation.
DOMAIN_TOL = 1e-10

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


def surface_of(protocol):
    """``ys`` of a protocol's fill (0.0 when half full or not yet a valid protocol)."""
    f = protocol.get("fill") if isinstance(protocol, dict) else getattr(protocol, "fill", None)
    try:
        f = float(f)
    except (TypeError, ValueError):
        return 0.0
    return float(surface_heights([f])[0]) if 0.0 < f < 1.0 and f != FILL_HALF else 0.0


def as_protocol(protocol):
    if isinstance(protocol, Protocol):
        return protocol
    if isinstance(protocol, dict):
        return Protocol(**protocol)
    if isinstance(protocol, (tuple, list)) and len(protocol) == 4:
        return Protocol(*protocol)
    raise TypeError("protocol must be a Protocol, a dict of its four fields, or a 4-tuple")


def n_periods(n):
    if isinstance(n, (bool, np.bool_)) or int(n) != n:
        raise ValueError(f"n_periods must be an integer, got {n!r}")
    return int(n)


#: the rotation axes of the API's ``axis`` argument and their index in the kernels
AXES = {"z": 0, "x": 1}


def axis_index(axis):
    """``0`` for ``"z"``, ``1`` for ``"x"``, else a one-line ``ValueError``."""
    try:
        return AXES[axis]
    except KeyError:
        raise ValueError(f"axis must be 'z' or 'x', got {axis!r}") from None
