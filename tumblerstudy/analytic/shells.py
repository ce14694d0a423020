"""Period-one points on the bulk shell of radius ``rbar`` (paper section 4.2), symmetric case.

**Only the symmetric case ``eps_z = eps_x = eps`` is treated by the paper** (and here):
only then are the invariant surfaces hemispherical shells of radius ``rbar`` in the
bulk (section 3), and only then is the bulk ``y < -delta`` the same region for both
rotations (``delta_z = delta_x``), which the existence bounds use.  The stability
types (hyperbolic at ``xz > 0``, elliptic at ``xz < 0``, parabolic at ``xz = 0``) are
quoted from a symmetry argument [smow08, Appendix E], not proved in the paper; the
tests confirm them with finite-difference Jacobians of the exact map (Appendix C).

A bulk point is a fixed point of ``Phi = P_x o P_z`` when it lies on both bowls
(Eqs. sigma_1, sigma_2) and on the shell:

    ``x^2 + y^2 + c1 z^2 = c1``,  ``c3 x^2 + y^2 + z^2 = c3``,  ``x^2 + y^2 + z^2 = rbar^2``,

``c1 = c(eps, theta_z)``, ``c3 = c(eps, theta_x)``.  Subtracting gives
``z^2 = (rbar^2 - c1)/(1 - c1)``, ``x^2 = (rbar^2 - c3)/(1 - c3)`` (Eqs. xyz_soln_case1,
xyz_soln_case2) and ``y^2 = rbar^2 - x^2 - z^2``; the four sign combinations of
``x, z`` with ``y < 0`` are the candidates, in the paper's order
``(x+, z+), (x+, z-), (x-, z+), (x-, z-)`` (Eq. xyz_list_case1).

Where the paper is imprecise (checked against the exact map in the tests):

* Degenerate radius.  ``x`` is real only for ``rbar^2 >= c3`` and ``z`` only for
  ``rbar^2 >= c1``, so the degenerate (tangent) shell is ``rbar^2 = max(c1, c3)``.
  Section 4.2, case 2, writes "let rbar = sqrt(c1)" without a condition and then "if
  c1 > c3, then let rbar = sqrt(c3)": the conditions are swapped.  With ``c1 > c3``,
  ``rbar^2 = c3`` makes ``z^2 = (c3 - c1)/(1 - c1) < 0`` (no real point); the two
  parabolic points ``(+-x, y, 0)`` occur at ``rbar^2 = c1 > c3``, and ``(0, y, +-z)``
  at ``rbar^2 = c3 > c1``.  At ``rbar^2 = min(c1, c3) < max(c1, c3)`` there are none.
* The justification of the strict bounds in case 2 uses "eps^2 < eps <= c1, c3"; in
  fact only ``eps^2 <= c <= 1`` holds (``c = eps^2 < eps`` at ``theta = eps pi``).  The
  conclusion (the coefficient in Eq. case2_inequality_intermediate is negative) still
  holds whenever ``(c1, c3) != (1, 1)``.
* Case 1's condition ``2 eps^2 - (1 + c1) < 0`` holds for every ``eps < 1`` because
  ``c1 >= eps^2`` (``1 + c1 - 2 eps^2 >= 1 - eps^2 > 0``), not only for ``eps <~ 0.5``.
* All of this presumes the bowls are valid (``eps pi <= theta <= (1+eps) pi``,
  :func:`~tumblerstudy.analytic.bowls.bowl_valid`): outside, the same formulas give
  points that the map does not fix.  The results carry that flag as ``valid``.
* Between the bounds ``max(c) < rbar^2 < U`` the interval is never empty unless
  ``min(c) = eps^2`` or ``max(c) = 1``: ``U - c1 = (1-c1)^2 (c3 - eps^2)/(-D)`` for
  ``c1 >= c3`` and ``U - c3 = (1-c3)^2 (c1 - eps^2)/(-D)`` for ``c3 >= c1``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._wrap import dispatch
from .bowls import _c, _den, _one_minus_c, _valid

#: default tolerance on ``|rbar^2 - max(c1, c3)|`` (and ``|c1 - c3|``) for degeneracy
DEGENERATE_TOL = 1e-12

TYPE_NONE = ""
HYPERBOLIC = "hyperbolic"
ELLIPTIC = "elliptic"
PARABOLIC = "parabolic"
_TYPE_DTYPE = "<U10"


# ----------------------------------------------------------------------------- bounds
# The paper's upper bounds are evaluated as ``lower + gap`` with the gap in factored
# form (algebraically identical to Eqs. case1_rb2_ineq and case2_inequality_final):
#   case 1:            U - c1 = (1 - c1)(c1 - eps^2) / (1 + c1 - 2 eps^2)
#   case 2, c1 >= c3:  U - c1 = (1 - c1)^2 (c3 - eps^2) / (-D)
#   case 2, c3 >= c1:  U - c3 = (1 - c3)^2 (c1 - eps^2) / (-D)
#   -D = (c1 - eps^2)(1 - c3) + (1 - eps^2)(1 - c1)  (> 0 unless c1 = c3 = 1)
# with ``1 - c`` and ``c - eps^2 = eps^2 (1 - eps^2) sin^2 phi / den`` free of
# cancellation, so that the interval is exactly empty at theta = eps pi (c = eps^2)
# and at theta = (1 + eps) pi (c = 1) instead of a round-off sliver.
def _c_minus_e2(e, theta):
    den, _, s = _den(e, theta)
    return e * e * (1.0 - e) * (1.0 + e) * s * s / den


def _gap_case1(e, c1, omc1, cme1):
    return omc1 * cme1 / ((1.0 - e) * (1.0 + e) + cme1)


def _gap_case2(e, c1, c3, omc1, omc3, cme1, cme3):
    mD = cme1 * omc3 + (1.0 - e) * (1.0 + e) * omc1
    num = np.where(c1 >= c3, omc1 * omc1 * cme3, omc3 * omc3 * cme1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return num / mD


def _bounds(e, tz, tx, tol):
    c1, c3 = _c(e, tz), _c(e, tx)
    omc1, omc3 = _one_minus_c(e, tz), _one_minus_c(e, tx)
    cme1, cme3 = _c_minus_e2(e, tz), _c_minus_e2(e, tx)
    equal = np.abs(c1 - c3) <= tol
    lower = np.maximum(c1, c3)
    gap = np.where(equal, _gap_case1(e, c1, omc1, cme1),
                   _gap_case2(e, c1, c3, omc1, omc3, cme1, cme3))
    return c1, c3, omc1, omc3, equal, lower, gap


def shell_bounds_case1(eps, theta):
    """Bounds ``(lower, upper)`` on ``rbar^2`` for ``theta_z = theta_x = theta`` (Eq. case1_rb2_ineq).

    Period-one points of the section 4.1 type lie on the bulk shell of radius
    ``rbar`` (four of them) iff ``c1 < rbar^2 < (eps^2 (1 + c1) - 2 c1)/(2 eps^2 - (1 + c1))``,
    ``c1 = c(eps, theta)``.  The interval is empty only at ``c1 = eps^2`` and ``c1 = 1``.
    Symmetric case only; describes real fixed points of the map only where
    ``bowl_valid(eps, theta)``.
    """
    def kern(e, t):
        c1 = _c(e, t)
        return c1, c1 + _gap_case1(e, c1, _one_minus_c(e, t), _c_minus_e2(e, t))

    return dispatch(kern, (eps, theta), out_dims=[(), ()])


def shell_bounds_case2(eps, theta_z, theta_x):
    """Bounds ``(lower, upper)`` on ``rbar^2`` from Eq. case2_inequality_final.

    ``max(c1, c3) < rbar^2 < N/D`` with ``D = (eps^2 - c1)(1 - c3) + (eps^2 - 1)(1 - c1)``,
    ``N = (eps^2 - c1)(1 - c3) + (eps^2 - 1)(1 - c1) c3`` (evaluated in the factored form
    noted in the source; it reduces to Eq. case1_rb2_ineq when ``c1 = c3``; NaN when
    ``c1 = c3 = 1``).  The interval is empty when ``min(c1, c3) = eps^2`` or
    ``max(c1, c3) = 1``.  Symmetric case ``eps_z = eps_x = eps`` only; real fixed points
    only where both bowls are valid.
    """
    def kern(e, tz, tx):
        c1, c3 = _c(e, tz), _c(e, tx)
        gap = _gap_case2(e, c1, c3, _one_minus_c(e, tz), _one_minus_c(e, tx),
                         _c_minus_e2(e, tz), _c_minus_e2(e, tx))
        lower = np.maximum(c1, c3)
        return lower, lower + gap

    return dispatch(kern, (eps, theta_z, theta_x), out_dims=[(), ()])


def shell_bounds(eps, theta_z, theta_x, degenerate_tol=DEGENERATE_TOL):
    """Bounds ``(lower, upper)`` on ``rbar^2``: case 1 where ``|c1 - c3| <= tol``, else case 2."""
    def kern(e, tz, tx, tol):
        out = _bounds(e, tz, tx, tol)
        return out[5], out[5] + out[6]

    return dispatch(kern, (eps, theta_z, theta_x, degenerate_tol), out_dims=[(), ()])


# ----------------------------------------------------------------------------- count
def _count(e, tz, tx, rbar, tol):
    _, _, _, _, equal, lower, gap = _bounds(e, tz, tx, tol)
    R2 = rbar * rbar
    dR = R2 - lower
    open_ = gap > tol                      # an interval narrower than tol counts as empty
    inside = open_ & (dR > tol) & (dR < gap)
    degen = open_ & (np.abs(dR) <= tol)
    return np.where(inside, 4, np.where(degen, np.where(equal, 1, 2), 0)).astype(np.int64)


def shell_fixed_point_count(eps, theta_z, theta_x, rbar, degenerate_tol=DEGENERATE_TOL):
    """Number (4, 2, 1 or 0) of bulk period-one points on the shell ``rbar`` (section 4.2).

    From the inequalities (Eqs. case1_rb2_ineq, case2_inequality_final, strict as in
    the paper; ``lower = max(c1, c3)``):

    * ``lower + tol < rbar^2 < upper``: 4 (two hyperbolic, two elliptic);
    * ``|rbar^2 - lower| <= tol`` and ``rbar^2 < upper``: the tangent shell, 1 parabolic
      point if ``c1 = c3`` (case 1, ``(0, -sqrt(c1), 0)``), 2 if ``c1 != c3`` (case 2);
    * otherwise 0 (including ``rbar^2 = upper``: the points lie on the interface).

    ``rbar^2 < upper`` is tested as ``rbar^2 - lower < gap`` with the gap in factored
    form, so the interval is exactly empty where the paper's is: at ``min(c) = eps^2``
    (a bowl shrunk to the stagnation line ``(0, -eps L, z)`` on the interface) and at
    ``max(c) = 1`` (``theta = (1 + eps) pi``: that bowl is the whole hemisphere
    ``|X| = 1``, the bound formulas lose their meaning and the count reported is 0;
    the map then fixes every bulk point of the wall shell under that rotation).
    A gap ``<= degenerate_tol`` counts as empty.

    Symmetric case only.  Computed for any angles; it counts real fixed points of the
    map only where both bowls are valid (see ``shell_fixed_points(...).valid``).
    """
    return dispatch(_count, (eps, theta_z, theta_x, rbar, degenerate_tol))


# ----------------------------------------------------------------------------- points
class ShellFixedPoints(NamedTuple):
    """Result of :func:`shell_fixed_points`; arrays broadcast over the inputs.

    ``positions``: ``(..., 4, 3)`` candidate points (NaN where a coordinate would be
    imaginary, and NaN padding after the 1 or 2 degenerate points); ``types``:
    ``(..., 4)`` strings 'hyperbolic', 'elliptic', 'parabolic' or '' (no point);
    ``exists``: ``(..., 4)`` True where the point is real and strictly in the bulk
    (``y < -eps sqrt(1 - x^2 - z^2)``); ``count``: :func:`shell_fixed_point_count`;
    ``lower``, ``upper``: the bounds on ``rbar^2``; ``c1``, ``c3``; ``valid``: both
    bowls valid, i.e. the formulas describe real fixed points of the map.

    ``types`` labels every real candidate (also those beyond the upper bound, which
    lie in the layer); use ``exists`` (or ``count``) to know whether it is a bulk
    point.  ``exists`` tests the computed coordinates, ``count`` the inequalities:
    they can differ only at ``rbar^2 = upper`` within round-off, where the points lie
    on the interface (the map treats the interface as bulk and does fix them there;
    the paper's strict inequality excludes them).
    """

    positions: object
    types: object
    exists: object
    count: object
    lower: object
    upper: object
    c1: object
    c3: object
    valid: object


def _points(e, tz, tx, rbar, tol):
    c1, c3, omc1, omc3, equal, lower, gap = _bounds(e, tz, tx, tol)
    upper = lower + gap
    R2 = rbar * rbar
    shape = np.broadcast_shapes(np.shape(c1), np.shape(c3), np.shape(R2), np.shape(e))
    c1, c3, omc1, omc3, equal, lower, upper, R2, e = (
        np.broadcast_to(v, shape) for v in (c1, c3, omc1, omc3, equal, lower, upper, R2, e))
    degen = np.abs(R2 - lower) <= tol
    with np.errstate(invalid="ignore", divide="ignore"):
        z2 = (R2 - c1) / omc1  # Eq. xyz_soln_case2 (case 1: c3 = c1)
        x2 = (R2 - c3) / omc3
    # degenerate shell: the coordinate that vanishes is set to 0 exactly (avoids 0/0 at
    # c = 1 and round-off of R2 - c); the other one follows from the formulas.
    z2 = np.where(degen & (equal | (c1 >= c3)), 0.0, z2)
    x2 = np.where(degen & (equal | (c3 >= c1)), 0.0, x2)
    y2 = R2 - x2 - z2
    real = (x2 >= 0.0) & (z2 >= 0.0) & (y2 >= 0.0)
    with np.errstate(invalid="ignore"):
        xs, zs = np.sqrt(np.where(real, x2, np.nan)), np.sqrt(np.where(real, z2, np.nan))
        ys = -np.sqrt(np.where(real, y2, np.nan))
    sx = np.array([1.0, 1.0, -1.0, -1.0])
    sz = np.array([1.0, -1.0, 1.0, -1.0])
    pos = np.stack([xs[..., None] * sx, np.broadcast_to(ys[..., None], shape + (4,)),
                    zs[..., None] * sz], axis=-1)
    # which of the 4 slots hold distinct points
    keep = np.ones(shape + (4,), dtype=bool)
    d1 = degen & equal                      # one point (0, -sqrt(c1), 0)
    d_x = degen & ~equal & (c1 > c3)        # rbar^2 = c1: (+-x, y, 0) -> slots 0, 2
    d_z = degen & ~equal & (c3 > c1)        # rbar^2 = c3: (0, y, +-z) -> slots 0, 1
    keep[d1] = [True, False, False, False]
    keep[d_x] = [True, False, True, False]
    keep[d_z] = [True, True, False, False]
    keep &= real[..., None]
    pos = np.where(keep[..., None], pos, np.nan)
    # reorder degenerate pairs into slots 0, 1
    pos_dx = pos[..., [0, 2, 1, 3], :]
    pos = np.where(d_x[..., None, None], pos_dx, pos)
    keep = np.where(d_x[..., None], keep[..., [0, 2, 1, 3]], keep)
    types = np.full(shape + (4,), TYPE_NONE, dtype=_TYPE_DTYPE)
    types = np.where(keep, np.array([HYPERBOLIC, ELLIPTIC, ELLIPTIC, HYPERBOLIC]), types)
    types = np.where(keep & degen[..., None], PARABOLIC, types)
    X2 = pos[..., 0] ** 2 + pos[..., 2] ** 2
    with np.errstate(invalid="ignore"):
        bulk = pos[..., 1] < -e[..., None] * np.sqrt(np.clip(1.0 - X2, 0.0, None))
    exists = keep & bulk
    count = _count(e, tz, tx, rbar, tol)
    count = np.broadcast_to(count, shape)
    valid = np.broadcast_to(_valid(e, tz) & _valid(e, tx), shape)
    return pos, types, exists, count, lower, upper, c1, c3, valid


def shell_fixed_points(eps, theta_z, theta_x, rbar, degenerate_tol=DEGENERATE_TOL):
    """Bulk period-one points on the shell of radius ``rbar`` (Eqs. xyz_soln_case1, xyz_soln_case2).

    Symmetric case ``eps_z = eps_x = eps`` (the only case the paper treats).  Case 1
    (``theta_z = theta_x``, detected as ``|c1 - c3| <= degenerate_tol``) and case 2 use
    the same expressions ``x^2 = (rbar^2 - c3)/(1 - c3)``, ``z^2 = (rbar^2 - c1)/(1 - c1)``,
    ``y = -sqrt(rbar^2 - x^2 - z^2)``; the paper's ``y*`` forms are algebraically equal.

    Types: slots ``(x+, z+)`` and ``(x-, z-)`` hyperbolic (``xz > 0``), ``(x+, z-)`` and
    ``(x-, z+)`` elliptic (``xz < 0``).  On the degenerate shell
    ``|rbar^2 - max(c1, c3)| <= degenerate_tol`` the points are parabolic: one,
    ``(0, -sqrt(c1), 0)``, in case 1; two in case 2, ``(+-x, y, 0)`` if ``c1 > c3`` or
    ``(0, y, +-z)`` if ``c3 > c1`` (see the module notes: the paper swaps these
    conditions), stored in slots 0 and 1.

    Returned for any input; ``exists`` marks the points that are real and strictly in
    the bulk, ``valid`` whether both bowls are valid (only then are they fixed points
    of the map).  See :class:`ShellFixedPoints`.
    """
    outs = dispatch(_points, (eps, theta_z, theta_x, rbar, degenerate_tol),
                    out_dims=[("point", "component"), ("point",), ("point",)] + [()] * 6,
                    coords={"point": np.arange(1, 5), "component": ["x", "y", "z"]})
    return ShellFixedPoints(*outs)
