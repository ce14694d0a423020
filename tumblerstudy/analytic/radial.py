"""Radial transport across an axis switch in the flowing layer (paper section 3).

A tracer starts in the bulk at radius ``r_i`` and enters the z-layer on the streamline
``psi_fl = (r_i^2 - 1) / (2 (1 - eps_z^2))`` (Eq. C_2).  If the z rotation stops while it
is at ``(x2, y2, z0)`` in the z-layer *and* that point is in the x-layer, the x rotation
carries it along ``psi_fl,x = kappa`` (Eq. psi_fl_x_rot) until it leaves the x-layer at
radius ``r_f`` (Eq. r_final).  In the symmetric case ``kappa`` is the z-layer value and
``r_f = r_i``.

Sign note: Eqs. exit state that the tracer leaves the x-layer at ``z3 < 0``.  With the
paper's own convention (Appendix A: material enters the layer at ``x1 < 0`` and moves
towards ``+x``; x rotation by the formal x<->z exchange) ``z3 = -sqrt(1 - x2^2 + 2 kappa)``
is where the x-streamline *enters* the layer; it leaves at ``+sqrt(...)``.  The radius
``r_f`` is the same at both ends.
"""

from __future__ import annotations

import numpy as np

from ._wrap import dispatch


def _kappa(x2, y2, z0, r_i, ez, ex):
    w = np.sqrt(np.clip(1.0 - x2 * x2 - z0 * z0, 0.0, None))
    return ((r_i * r_i - 1.0) / (2.0 * (1.0 - ez) * (1.0 + ez))
            + 0.5 * (1.0 / (ex * ex) - 1.0 / (ez * ez)) * y2 * y2
            + (1.0 / ex - 1.0 / ez) * y2 * w)


def kappa(x2, y2, z0, r_i, eps_z, eps_x):
    """Streamfunction value ``kappa`` of the x-layer streamline at the switch point (Eq. kappa_y2_ex_ez).

    ``kappa = (r_i^2 - 1)/(2 (1 - eps_z^2)) + (1/eps_x^2 - 1/eps_z^2) y2^2 / 2
    + (1/eps_x - 1/eps_z) y2 sqrt(1 - x2^2 - z0^2)``.

    Valid (equals the x-layer streamfunction of Eq. psi_fl_x_rot) where the switch point
    ``(x2, y2, z0)`` is in both flowing layers (:func:`kappa_valid`) and lies on the
    z-layer streamline of a tracer that entered from the bulk radius ``r_i``
    (Eq. psis_switch_pt1).  ``-(1 - x2^2)/2 <= kappa <= 0`` there.
    """
    return dispatch(_kappa, (x2, y2, z0, r_i, eps_z, eps_x))


def kappa_valid(x2, y2, z0, eps_z, eps_x):
    """True where ``(x2, y2, z0)`` is in the half-ball and in both flowing layers.

    ``y2 > -min(eps_z, eps_x) sqrt(1 - x2^2 - z0^2)`` (interface points, where the map
    counts the point as bulk, are included: the formulas are continuous there) and
    ``y2 <= 0``, ``x2^2 + y2^2 + z0^2 <= 1``.
    """
    def kern(x, y, z, ez, ex):
        w2 = 1.0 - x * x - z * z
        w = np.sqrt(np.clip(w2, 0.0, None))
        return ((w2 >= 0.0) & (y <= 0.0) & (x * x + y * y + z * z <= 1.0)
                & (y >= -np.minimum(ez, ex) * w))

    return dispatch(kern, (x2, y2, z0, eps_z, eps_x))


def kappa_from_point(x2, y2, z0, eps_x):
    """The x-layer streamfunction at a point (Eq. psi_fl_x_rot): ``(delta_x y2 + y2^2/2)/eps_x^2``.

    ``delta_x = eps_x sqrt(1 - x2^2 - z0^2)`` (Eq. delta_x).  Valid for points in the x-layer.
    """
    def kern(x, y, z, ex):
        w = np.sqrt(np.clip(1.0 - x * x - z * z, 0.0, None))
        return (ex * w * y + 0.5 * y * y) / (ex * ex)

    return dispatch(kern, (x2, y2, z0, eps_x))


def r_final(kappa, eps_x):
    """Radius at which the tracer leaves the x-layer into the bulk (Eq. r_final).

    ``r_f = sqrt(1 + 2 kappa (1 - eps_x^2))``.  This is the bulk-radius action of the
    x-streamline through the switch point, kept in the bulk until the next switch.
    Valid where ``-(1 - x2^2)/2 <= kappa <= 0`` (:func:`r_final_valid`), which gives
    ``eps_x^2 <= r_f^2 <= 1``; NaN where the radicand is negative.
    """
    def kern(k, ex):
        r2 = 1.0 + 2.0 * k * (1.0 - ex) * (1.0 + ex)
        with np.errstate(invalid="ignore"):
            return np.sqrt(np.where(r2 >= 0.0, r2, np.nan))

    return dispatch(kern, (kappa, eps_x))


def r_final_valid(kappa, x2):
    """True where the exit point of Eqs. exit is real: ``-(1 - x2^2)/2 <= kappa <= 0``.

    (``y3 = -sqrt(-2 eps_x^2 kappa)`` needs ``kappa <= 0``; ``z3^2 = 1 - x2^2 + 2 kappa >= 0``.)
    """
    return dispatch(lambda k, x: (k <= 0.0) & (1.0 - x * x + 2.0 * k >= 0.0), (kappa, x2))
