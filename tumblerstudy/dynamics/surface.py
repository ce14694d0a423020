"""Invariant surfaces of the symmetric case ``eps_z == eps_x`` (paper §3, §4.2).

Every point has a streamline label ``D = L^2 - A^2`` (:func:`tumblerstudy.model.exact.
streamline_state`), and in the symmetric case ``D`` is the same for the z and the x
rotation: in the bulk ``D = (1 - |X|^2)/(1 - eps^2)`` and in the layer
``D = (-y)(y + 2 delta)/eps^2`` with ``delta = eps sqrt(1 - x^2 - z^2)``, both functions of
``y`` and ``rho^2 = x^2 + z^2`` only.  Both rotations conserve ``D``, so ``Phi`` does, and the
invariant surface of bulk radius ``rbar`` is ``{D = D0}``, ``D0 = (1 - rbar^2)/(1 - eps^2)``.

It is two graphs over the disk ``rho^2 < rho_max^2 = 1 - D0 = (rbar^2 - eps^2)/(1 - eps^2)``
joined along its rim (where both meet the interface ``y = -delta``):

* the bulk sheet (sheet 0): ``y = -sqrt(rbar^2 - rho^2)`` (the hemispherical shell);
* the cap (sheet 1), in the flowing layer: ``y = -eps D0 / (sqrt(1 - rho^2) + sqrt(1 - rho^2 - D0))``
  (the layer root of ``y^2 + 2 delta y + eps^2 D0 = 0`` in a form that never cancels).
"""

from __future__ import annotations

import math

import numba
import numpy as np

_JIT = dict(cache=True, nogil=True, error_model="numpy")

BULK, LAYER = 0, 1
REGION_NAMES = {BULK: "bulk", LAYER: "layer"}


@numba.njit(**_JIT)
def surface_label(rbar, eps):
    """``D0`` of the invariant surface with bulk radius ``rbar``."""
    return (1.0 - rbar) * (1.0 + rbar) / ((1.0 - eps) * (1.0 + eps))


@numba.njit(**_JIT)
def sheet_y(x, z, rbar, eps, sheet):
    """``y`` of the bulk sheet (0) or the cap (1) above ``(x, z)`` (clamped at the rim)."""
    rho2 = x * x + z * z
    if sheet == 0:
        w = (rbar - math.sqrt(rho2)) * (rbar + math.sqrt(rho2))
        return -math.sqrt(max(w, 0.0))
    D0 = surface_label(rbar, eps)
    w = 1.0 - rho2
    if w < 0.0:
        w = 0.0
    v = w - D0
    if v < 0.0:
        v = 0.0
    den = math.sqrt(w) + math.sqrt(v)
    if den == 0.0:
        return 0.0
    return -eps * D0 / den


@numba.njit(**_JIT)
def label_of(x, y, z, eps):
    """Streamline label ``D`` of a point (either rotation, symmetric case)."""
    w = 1.0 - x * x - z * z
    if w < 0.0:
        w = 0.0
    delta = eps * math.sqrt(w)
    if y + delta > 0.0:
        return (-y) * (y + 2.0 * delta) / (eps * eps)
    return (1.0 - (x * x + y * y + z * z)) / ((1.0 - eps) * (1.0 + eps))


def rim_radius2(rbar, eps):
    """``rho_max^2`` of the surface's disk (<= 0: the surface has no bulk part)."""
    return (rbar - eps) * (rbar + eps) / ((1.0 - eps) * (1.0 + eps))


def region(points, eps):
    """``LAYER`` (1) where a point is in the flowing layer (``y > -delta``), else ``BULK`` (0)."""
    p = np.asarray(points, float).reshape(-1, 3)
    w = np.sqrt(np.clip(1.0 - p[:, 0] ** 2 - p[:, 2] ** 2, 0.0, None))
    return np.where(p[:, 1] + eps * w > 0.0, LAYER, BULK)


def interface_crossings(P, *eps):
    """Per segment of the polyline ``P``: True where its ends lie on two sides of the layer
    interface ``y = -e sqrt(1 - x^2 - z^2)`` of any ``e`` in ``eps`` (on an invariant surface
    of the symmetric case: the crease between the bulk sheet and the cap)."""
    out = np.zeros(max(len(P) - 1, 0), bool)
    for e in eps:
        r = region(P, e)
        out |= r[:-1] != r[1:]
    return out


def labels(points, eps):
    """``D`` of each row of ``points``."""
    p = np.asarray(points, float).reshape(-1, 3)
    return np.array([label_of(a, b, c, eps) for a, b, c in p])


def bulk_radius_of_label(D, eps):
    """``rbar`` of the surface ``{D}`` (inverse of :func:`surface_label`)."""
    return np.sqrt(np.clip(1.0 - (1.0 - eps * eps) * np.asarray(D, float), 0.0, None))


@numba.njit(**_JIT)
def _label_grad(x, y, z, eps):
    w = 1.0 - x * x - z * z
    if w < 1e-300:
        w = 1e-300
    sw = math.sqrt(w)
    delta = eps * sw
    if y + delta > 0.0:
        e2 = eps * eps
        c = 2.0 * (-y) / (eps * sw)  # d(2 delta)/d(x or z) = -2 eps x / sw, times -y/eps^2
        return -c * x, -2.0 * (y + delta) / e2, -c * z
    f = -2.0 / ((1.0 - eps) * (1.0 + eps))
    return f * x, f * y, f * z


@numba.njit(**_JIT)
def _project_kernel(p, D0, eps, out):
    for i in range(p.shape[0]):
        x, y, z = p[i, 0], p[i, 1], p[i, 2]
        for _ in range(8):
            r = label_of(x, y, z, eps) - D0
            gx, gy, gz = _label_grad(x, y, z, eps)
            g2 = gx * gx + gy * gy + gz * gz
            if g2 == 0.0 or r == 0.0:
                break
            x -= r * gx / g2
            y -= r * gy / g2
            z -= r * gz / g2
            if y > 0.0:
                y = 0.0
        out[i, 0], out[i, 1], out[i, 2] = x, y, z


def project(points, rbar, eps):
    """Move each point onto the surface ``rbar`` along the gradient of the label ``D``.

    A few Newton steps on ``D(X) = D0`` along ``grad D`` (the surface normal, one-sided at
    the interface).  Used for points that are built, not mapped (a seed segment, an
    interpolated midpoint): mapped points stay on the surface by themselves.
    """
    p = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
    out = np.empty_like(p)
    _project_kernel(p, surface_label(float(rbar), float(eps)), float(eps), out)
    return out


# --- the two sheets as graphs over the disk (fixed-point searches and classification) ----

@numba.njit(**_JIT)
def _shell_y(x, z, rbar):
    w = (rbar - math.sqrt(x * x + z * z)) * (rbar + math.sqrt(x * x + z * z))
    if w < 0.0:
        w = 0.0
    return -math.sqrt(w)


@numba.njit(**_JIT)
def _surf_y(x, z, rbar, eps_s, sheet):
    """``y`` on the bulk shell (sheet 0) or on the cap of the surface ``rbar`` (sheet 1)."""
    if sheet == 0:
        return _shell_y(x, z, rbar)
    return sheet_y(x, z, rbar, eps_s, 1)


def bulk_disk_radius2(rbar, eps_z, eps_x):
    """``rho_max^2`` of the bulk part of the shell (<= 0: the bulk part is empty)."""
    e = max(eps_z, eps_x)
    return (rbar - e) * (rbar + e) / ((1.0 - e) * (1.0 + e))


def _to_points(xz, rbar, eps=0.0, sheet=0):
    pts = np.empty((len(xz), 3))
    for i, (x, z) in enumerate(xz):
        pts[i] = (x, _surf_y(x, z, rbar, eps, sheet), z)
    return pts
