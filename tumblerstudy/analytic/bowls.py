"""Bowls and caps of period-one points of a single rotation (paper section 4.1, 4.4, App. B).

A rotation by ``theta`` about z fixes every point whose z-streamline has period
``theta`` (or ``theta/k``, see :func:`resonant_bowl_depths`).  In the section of
half-length ``L = sqrt(1 - z^2)`` the streamline entering the layer at ``x1 = -A``
has period (Eq. period / T_y0_z)

    ``T = eps*pi + 2*atan2(A, eps*sqrt(L^2 - A^2))``,  ``eps*pi <= T <= (1 + eps)*pi``,

and bulk radius ``x^2 + y^2 = A^2 + eps^2 (L^2 - A^2)``.  Setting ``T = theta`` gives
``A^2/L^2 = eps^2 tan^2(phi) / (1 + eps^2 tan^2(phi))``, ``phi = (theta - eps*pi)/2``,
independent of ``z``: the bulk arcs make the bowl ``x^2 + y^2 + c z^2 = c`` (Eq. sigma_1,
``c`` of Eq. c_bowls) and the layer arcs the cap (``d = 1 - A/L``).

Formulas are evaluated in the forms

    ``c = eps^2 / (cos^2 phi + eps^2 sin^2 phi)``,
    ``1 - c = (1 - eps^2) cos^2 phi / (cos^2 phi + eps^2 sin^2 phi)``,
    ``d = 1 - eps |sin phi| / sqrt(cos^2 phi + eps^2 sin^2 phi)``,

identical to the paper's ``tan`` forms where ``tan phi`` is finite, finite at
``phi = pi/2`` (``theta = (1+eps) pi``: ``c = 1``, ``d = 1 - 1 = 0``), and without
cancellation in ``1 - c``.

Domain: the formulas are 2*pi-periodic in ``theta``, but a bowl of streamlines with
period exactly ``theta`` exists only for ``eps*pi <= theta <= (1 + eps)*pi``
(:func:`bowl_valid`).  Outside, ``c(eps, theta)`` equals ``c`` at some angle inside the
range (``theta -> theta + 2 pi m`` or ``2 eps pi - theta``), i.e. it describes streamlines
of a *different* period, which a rotation by ``theta`` does not fix in general.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._wrap import dispatch

PI = np.pi
TWO_PI = 2.0 * np.pi


# ----------------------------------------------------------------------------- kernels
def _phi(eps, theta):
    return 0.5 * (theta - eps * PI)


def _den(eps, theta):
    p = _phi(eps, theta)
    co, s = np.cos(p), np.sin(p)
    return co * co + (eps * s) ** 2, co, s


def _c(eps, theta):
    den, _, _ = _den(eps, theta)
    return eps * eps / den


def _one_minus_c(eps, theta):
    den, co, _ = _den(eps, theta)
    return (1.0 - eps) * (1.0 + eps) * co * co / den


def _d(eps, theta):
    den, _, s = _den(eps, theta)
    return 1.0 - eps * np.abs(s) / np.sqrt(den)


def _valid(eps, theta):
    ok_eps = (eps > 0.0) & (eps < 1.0)
    return ok_eps & np.isfinite(theta) & (theta >= eps * PI) & (theta <= (1.0 + eps) * PI)


# ----------------------------------------------------------------------------- public
def phi(eps, theta):
    """``phi = (theta - eps*pi)/2`` (Eq. c_bowls; ``phi_z``, ``phi_x`` of section 4.1).

    ``0 <= phi <= pi/2`` exactly where a bowl of period-``theta`` streamlines exists
    (:func:`bowl_valid`).
    """
    return dispatch(_phi, (eps, theta))


def c(eps, theta):
    """Bowl constant ``c(eps, theta)`` (fraktur c; Eq. c_bowls = [smow08, Eqs. (C4), (C5)]).

    ``c = eps^2 (1 + tan^2 phi) / (1 + eps^2 tan^2 phi)``, evaluated as
    ``eps^2 / (cos^2 phi + eps^2 sin^2 phi)`` (equal where ``tan phi`` is finite, and
    ``= 1`` at ``phi = pi/2``).  The bowl of period-one points of the rotation is
    ``x^2 + y^2 + c z^2 = c`` (Eq. sigma_1; Eq. sigma_2 with x and z exchanged), so
    ``sqrt(c)`` is its depth.  ``eps^2 <= c <= 1`` for all ``theta``; 2*pi-periodic.

    Valid (describes period-``theta`` streamlines) only where
    :func:`bowl_valid` is true: ``eps*pi <= theta <= (1+eps)*pi``.
    """
    return dispatch(_c, (eps, theta))


def one_minus_c(eps, theta):
    """``1 - c(eps, theta)`` without cancellation (``(1 - eps^2) cos^2 phi / (...)``)."""
    return dispatch(_one_minus_c, (eps, theta))


def d(eps, theta):
    """Cap constant ``d(eps, theta)`` (fraktur d, section 4.1, after Eq. sigma_1).

    ``d = 1 - sqrt(eps^2 tan^2 phi / (1 + eps^2 tan^2 phi))``, evaluated as
    ``1 - eps |sin phi| / sqrt(cos^2 phi + eps^2 sin^2 phi)``; ``0 <= d <= 1``.
    ``d = 1 - A/L`` with ``A`` the layer-entry abscissa of the period-``theta``
    streamlines; the cap is ``y delta + y^2/2 = delta(0,z)^2 (d^2/2 - d)``.
    Same domain of validity as :func:`c`.
    """
    return dispatch(_d, (eps, theta))


def bowl_valid(eps, theta):
    """True where the bowl/cap formulas describe streamlines of period exactly ``theta``.

    That is ``eps*pi <= theta <= (1 + eps)*pi`` (the range of streamline periods,
    Eq. period: ``eps*pi`` at the stagnation line, ``(1+eps)*pi`` at the wall and free
    surface), with ``0 < eps < 1``.  At the lower end the bowl degenerates to the
    stagnation line ``x = 0, y = -eps L(z)`` (on the interface), at the upper end to
    the hemisphere ``|X| = 1``.
    """
    return dispatch(_valid, (eps, theta))


def bowl_depth(eps, theta):
    """Depth ``sqrt(c)`` of the bowl's lowest point ``(0, -sqrt(c), 0)`` (Eq. c_bowls, section 4.4).

    Fig. psecs_dsnbf: ``sqrt(c) = 0.5449...`` at ``theta = pi``, ``eps = 0.15``.
    Valid where :func:`bowl_valid`.
    """
    _check_eps_theta("bowl_depth", eps, theta)
    return dispatch(lambda e, t: np.sqrt(_c(e, t)), (eps, theta))


def bowl_depth_below_layer(eps, theta):
    """``sqrt(c) - eps``: how far the bowl reaches below the layer (Fig. bowl_depths(b)).

    The layer's deepest point is ``(0, -eps, 0)``.  ``>= 0`` always (``c >= eps^2``);
    ``0`` at the optimum ``theta = eps*pi``.  Valid where :func:`bowl_valid`.
    """
    _check_eps_theta("bowl_depth_below_layer", eps, theta)
    return dispatch(lambda e, t: np.sqrt(_c(e, t)) - e, (eps, theta))


def _check_eps_theta(who, eps, theta):
    """``0 < eps < 1`` and a finite ``theta >= 0`` (not NaN), else one sentence."""
    from ..validate import real_values

    real_values(f"{who}: eps", eps, 0.0, 1.0, lo_open=True, hi_open=True)
    real_values(f"{who}: theta", theta, 0.0, float("inf"), hi_open=True, allowed="[0, inf)")


def resonant_bowl_depths(eps, theta, kmax=8):
    """Depths ``sqrt(c(eps, theta/k))``, ``k = 1..kmax``, of bowls fixed by a rotation ``theta``.

    A streamline of period ``theta/k`` returns after ``k`` circuits, so the bowl of
    period-``theta/k`` streamlines is fixed by the rotation too.  It exists only where
    ``eps*pi <= theta/k <= (1+eps)*pi``; elsewhere the entry is NaN.  The result has a
    trailing axis of length ``kmax`` (dim ``"k"`` with coordinate ``1..kmax`` for
    xarray input); entry ``k = 1`` is the ordinary bowl (NaN where
    :func:`bowl_valid` is false), ``k >= 2`` the resonant ones.  Not in the paper,
    which only considers ``T = theta`` (section 4.1).
    """
    kmax = int(kmax)
    if kmax < 1:
        raise ValueError(f"kmax must be >= 1, got {kmax}")
    ks = np.arange(1, kmax + 1, dtype=np.float64)

    def kern(e, t):
        e = e[..., None]
        tk = t[..., None] / ks
        return (np.where(_valid(e, tk), np.sqrt(_c(e, tk)), np.nan),)

    return dispatch(kern, (eps, theta), out_dims=[("k",)], coords={"k": np.arange(1, kmax + 1)})[0]


def cap_y0(eps, theta, z=0.0):
    """Depth ``y0`` of the cap's period-one point at ``x = 0`` (Eq. y0_p1_fl, minus sign).

    ``y0 = -eps L(z) (1 - sqrt(eps^2 tan^2 phi / (1 + eps^2 tan^2 phi))) = -eps L(z) d``,
    ``L(z) = sqrt(1 - z^2)``; the layer point of the period-``theta`` streamline in the
    section ``z`` (the root with ``+`` in Eq. y0_p1_fl lies below the layer and is
    discarded, as in the paper).  ``-eps L <= y0 <= 0``.  Valid where
    :func:`bowl_valid` and ``|z| < 1``.
    """
    def kern(e, t, zz):
        L = np.sqrt(np.clip((1.0 - zz) * (1.0 + zz), 0.0, None))
        return -e * L * _d(e, t)

    return dispatch(kern, (eps, theta, z))


def optimal_theta(eps, n=0):
    """Rotation angle minimising the bowl depth: ``theta = (2n + eps) pi`` (section 4.4, App. B).

    There ``c = eps^2``: the bowl shrinks to the stagnation line on the interface
    and period-one curves of the section 4.1 type do not reach into the bulk.
    ``n = 0`` is the paper's recommendation ``theta = eps*pi``.
    """
    return dispatch(lambda e, k: (2.0 * k + e) * PI, (eps, n))


def worst_theta(eps, m=0):
    """Rotation angle maximising the bowl depth: ``theta = (2m + 1 + eps) pi`` (section 4.4).

    There ``c = 1``: every streamline of the wall/free surface has period ``theta``.
    """
    return dispatch(lambda e, k: (2.0 * k + 1.0 + e) * PI, (eps, m))


class AppendixB(NamedTuple):
    """Result of :func:`c1_less_than_c3_case` (arrays broadcast over the inputs)."""

    #: the paper's verdict "c1 <= c3" (True) or "c1 > c3" (False); False where undetermined
    verdict: object
    #: True where the angles fall in one of Appendix B's six listed cases
    determined: object
    #: the direct comparison ``c(eps, theta_z) <= c(eps, theta_x)``
    direct: object
    c1: object
    c3: object


def c1_less_than_c3_case(eps, theta_z, theta_x):
    """Appendix B (Eq. c2c4_inequal): is ``c1 = c(eps, theta_z) <= c3 = c(eps, theta_x)``?

    Appendix B shows that, for fixed ``eps`` (symmetric case ``eps_z = eps_x``),
    ``c`` decreases on ``[0, eps pi)``, increases on ``(eps pi, (1+eps) pi)`` and decreases
    on ``((1+eps) pi, 2 pi]``, whence

    * ``c1 <= c3`` if ``0 <= theta_x <= theta_z <= eps pi``, or
      ``eps pi <= theta_z <= theta_x <= (1+eps) pi``, or
      ``(1+eps) pi <= theta_x <= theta_z <= 2 pi``;
    * ``c1 > c3`` if the same chains hold with ``theta_z`` and ``theta_x`` swapped and
      strict inequality between them;
    * otherwise ("straddling" an extremum) undetermined: compare the values.

    Angles are reduced modulo ``2 pi`` into ``[0, 2 pi)`` first (``c`` is
    2*pi-periodic).  Note the paper's split at ``2 pi`` is not an extremum: ``c`` is
    monotone on the whole of ``[(1+eps) pi, (2+eps) pi]``, so some "straddling" pairs
    are in fact decidable; this function reports the paper's verdict as stated.
    Returns :class:`AppendixB` with the verdict, whether it is determined, and the
    direct comparison ``c1 <= c3``.  The paper derives nothing for ``eps_z != eps_x``.
    """
    def kern(e, tz, tx):
        tz = np.mod(tz, TWO_PI)
        tx = np.mod(tx, TWO_PI)
        lo, hi = e * PI, (1.0 + e) * PI
        le = (((0.0 <= tx) & (tx <= tz) & (tz <= lo))
              | ((lo <= tz) & (tz <= tx) & (tx <= hi))
              | ((hi <= tx) & (tx <= tz) & (tz <= TWO_PI)))
        gt = (((0.0 <= tz) & (tz < tx) & (tx <= lo))
              | ((lo <= tx) & (tx < tz) & (tz <= hi))
              | ((hi <= tz) & (tz < tx) & (tx <= TWO_PI)))
        c1, c3 = _c(e, tz), _c(e, tx)
        return le, le | gt, c1 <= c3, c1, c3

    return AppendixB(*dispatch(kern, (eps, theta_z, theta_x), out_dims=[()] * 5))
