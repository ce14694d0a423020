"""High-precision reference of the exact single-axis advance, straight from Appendix A.

Written independently of :mod:`tumblerstudy.model.exact` (which uses a streamline
label/phase formulation): this module evaluates the paper's own closed forms with
mpmath at ``dps`` decimal digits (default 50), in the paper's case split:

* Case 1, bulk start (Eqs. x1_from_sbr, y_of_x_of_x, xoft_sb, yoft_sb): the bulk arc
  of radius ``r = sqrt(x0^2 + y0^2)`` reaches the layer at ``x1 < 0`` after
  ``t_b(x1) = asin(x0/r) - asin(x1/r)``;
* Case 2a, on the interface (Eqs. kappa, tf, xoft_fl, yoft_fl): from ``(x1, y1)`` the
  layer arc lasts ``eps*pi``;
* Case 2b, layer start (Eq. x1_from_fl and the ``t_fl so far`` relation);
* the period (Eq. period) ``T = -2 asin(x1/sqrt(x1^2 + y1^2)) + eps*pi``, after which
  the motion repeats.

Inputs are float64 numbers taken exactly; results are mpmath ``mpf`` (round with
``float``).  Rotation about x is the same with x and z exchanged: call
``mp_advance(z, y, x, eps, theta)``.  ``theta`` may be any real >= 0 (several
circuits); negative ``theta`` is not supported here.
"""

from __future__ import annotations

import mpmath as mp


def _delta(x, L2, eps):
    """Eq. delta_z in the section: ``delta(x) = eps sqrt(L^2 - x^2)``."""
    return eps * mp.sqrt(_pos(L2 - x * x))


def _pos(v):
    """``max(v, 0)``: guards square roots whose argument is >= 0 mathematically but can
    round to ``-1e-50`` at working precision (e.g. ``L^2 - x1^2`` with ``x1`` a root)."""
    return v if v > 0 else mp.mpf(0)


def _asin(v):
    """``asin`` of a ratio that is in ``[-1, 1]`` mathematically (clamped at 1e-50 level)."""
    return mp.asin(max(min(v, mp.mpf(1)), mp.mpf(-1)))


def _layer_from_entry(x1, L2, eps, t):
    """Eqs. xoft_fl, yoft_fl from the entry point ``(x1, -delta(x1))`` after time ``t``
    (``0 <= t <= eps*pi``)."""
    y1 = -_delta(x1, L2, eps)
    kappa = 2 / eps**2 * (_delta(x1, L2, eps) * y1 + y1 * y1 / 2)  # Eq. kappa
    R = mp.sqrt(_pos(L2 + kappa))  # = |x1|
    arg = t / eps + _asin(x1 / R)
    x = R * mp.sin(arg)
    y = -eps * mp.sqrt(_pos(L2 - (L2 + kappa) * mp.sin(arg) ** 2)) + eps * R * mp.cos(arg)
    return x, y


def _bulk(x0, r, t):
    """Eqs. xoft_sb, yoft_sb: solid-body rotation from ``x0`` on the circle of radius ``r``."""
    arg = -t + _asin(x0 / r)
    return r * mp.sin(arg), -r * mp.cos(arg)


def mp_advance(a, y, b, eps, theta, dps=50):
    """Advance ``(a, y)`` in the section ``b`` (``L^2 = 1 - b^2``) by a rotation of
    angle ``theta >= 0``; returns ``(a, y)`` as mpmath numbers at ``dps`` digits."""
    with mp.workdps(dps):
        a = mp.mpf(a)
        y = mp.mpf(y)
        b = mp.mpf(b)
        eps = mp.mpf(eps)
        theta = mp.mpf(theta)
        L2 = 1 - b * b
        if L2 <= 0:
            return mp.mpf(0), mp.mpf(0)
        if a * a > L2:  # round-off of the caller: the wall
            a = mp.sign(a) * mp.sqrt(L2)
        if theta < 0:
            raise ValueError("mp_advance: theta must be >= 0")
        in_layer = y > -_delta(a, L2, eps)
        if in_layer:
            # Case 2b: Eq. x1_from_fl and t_fl so far = eps (asin(x0/|x1|) + pi/2)
            x1sq = L2 + 2 / eps**2 * (_delta(a, L2, eps) * y + y * y / 2)
            x1 = -mp.sqrt(_pos(x1sq))
            if x1 == 0:
                return a, y  # the stagnation point (0, -eps L) is fixed
            t_in = eps * (_asin(a / (-x1)) + mp.pi / 2)  # time since entry
        else:
            # Case 1: Eq. x1_from_sbr; time to reach the layer from Eq. y_of_x_of_x
            r2 = a * a + y * y
            x1sq = (r2 - eps**2 * L2) / (1 - eps**2)
            x1 = -mp.sqrt(_pos(x1sq))
            r = mp.sqrt(r2)
            if x1 == 0:
                return a, y  # stagnation point
            t_enter = _asin(a / r) - _asin(x1 / r)
            if theta < t_enter:
                return _bulk(a, r, theta)
            t_in = -(t_enter)  # entry lies t_enter ahead: phase since entry is negative
        y1 = -_delta(x1, L2, eps)
        T = -2 * _asin(x1 / mp.sqrt(x1 * x1 + y1 * y1)) + eps * mp.pi  # Eq. period
        s = mp.fmod(t_in + theta, T)
        if s < 0:
            s += T
        if s <= eps * mp.pi:
            return _layer_from_entry(x1, L2, eps, s)
        # back in the bulk from the exit point (-x1, y1) on the circle through it
        r = mp.sqrt(x1 * x1 + y1 * y1)
        return _bulk(-x1, r, s - eps * mp.pi)


def mp_period_map(x, y, z, eps_z, eps_x, theta_z, theta_x, dps=50):
    """One period Phi at ``dps`` digits, no rounding between the two rotations."""
    with mp.workdps(dps):
        x, y = mp_advance(x, y, z, eps_z, theta_z, dps=dps)
        z, y = mp_advance(z, y, x, eps_x, theta_x, dps=dps)
        return x, y, z


def seam_points(eps, rng, n_random=400, n_seam=80):
    """Test points of the filled half-ball, by category, including every seam of the
    exact map for layer depth ``eps`` (both rotations share the interface surface when
    ``eps_z == eps_x``):

    ``random`` (uniform in the half-ball), ``interface`` (``y = -eps sqrt(1-x^2-z^2)``),
    ``free_surface`` (``y = 0``), ``wall`` (``|X| = 1``), ``corner`` (wall and free
    surface), ``stagnation`` (``(0, -eps L(z), z)`` and its x-rotation twin),
    ``pole`` (``|z| -> 1``: ``1 - |z|`` from ``1e-1`` down to ``1e-15``, and ``|x| -> 1``).
    Returns ``{category: array (n, 3)}`` of float64 points inside the domain.
    """
    import numpy as np

    def ball(n):
        p = rng.normal(size=(n, 3))
        p /= np.linalg.norm(p, axis=1)[:, None]
        p *= rng.random(n)[:, None] ** (1 / 3)
        p[:, 1] = -np.abs(p[:, 1])
        return p

    def disc(n):  # (x, z) uniform in the unit disc
        r = np.sqrt(rng.random(n))
        t = rng.uniform(0, 2 * np.pi, n)
        return r * np.cos(t), r * np.sin(t)

    out = {"random": ball(n_random)}
    x, z = disc(n_seam)
    out["interface"] = np.column_stack([x, -eps * np.sqrt(np.clip(1 - x * x - z * z, 0, None)), z])
    x, z = disc(n_seam)
    out["free_surface"] = np.column_stack([x, np.zeros(n_seam), z])
    w = ball(n_seam)
    w /= np.linalg.norm(w, axis=1)[:, None]
    out["wall"] = w
    t = rng.uniform(0, 2 * np.pi, n_seam)
    out["corner"] = np.column_stack([np.cos(t), np.zeros(n_seam), np.sin(t)])
    zz = rng.uniform(-0.999, 0.999, n_seam // 2)
    xx = rng.uniform(-0.999, 0.999, n_seam - n_seam // 2)
    out["stagnation"] = np.vstack([
        np.column_stack([np.zeros_like(zz), -eps * np.sqrt(1 - zz * zz), zz]),
        np.column_stack([xx, -eps * np.sqrt(1 - xx * xx), np.zeros_like(xx)])])
    k = np.arange(1, 16)
    poles = []
    for kk in k:
        d = 10.0 ** -kk
        Lp = np.sqrt(d * (2 - d))  # L for 1 - |z| = d
        for s in (1.0, -1.0):
            for fx, fy in ((0.0, 0.0), (0.5, -0.5), (-0.7, -0.1), (0.0, -eps)):
                poles.append((fx * Lp, fy * Lp, s * (1 - d)))
                poles.append((s * (1 - d), fy * Lp, fx * Lp))
    out["pole"] = np.array(poles)
    for key, p in out.items():  # guarantee the domain after rounding
        r = np.linalg.norm(p, axis=1)
        p[r > 1] /= r[r > 1, None]
        p[:, 1] = np.minimum(p[:, 1], 0.0)
    return out
