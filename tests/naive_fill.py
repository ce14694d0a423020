"""Slow reference for the fill-fraction model (test-only): scipy DOP853 on the stated field.

The field is written here from docs/fill_fraction.md, sharing no code with
``tumblerstudy.model``: in the section ``b`` of the ball filled below ``y = ys``
(``L^2 = 1 - b^2 - ys^2``, ``y' = y - ys``, ``delta = eps sqrt(L^2 - a^2)``)

* layer (``y' > -delta``): ``da/dt = (delta + y')/eps^2``, ``dy/dt = a y'/delta``;
* bulk: ``da/dt = y``, ``dy/dt = -a`` (solid-body rotation about the axis, unshifted y).

The region is switched at terminal events on ``g = y' + delta(a)``.  A section wholly
below the surface (``L^2 <= 0 < 1 - b^2``) turns rigidly.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def _delta(eps, L2, a):
    return eps * math.sqrt(max(L2 - a * a, 0.0))


def _layer(t, s, eps, L2, ys, sgn):
    a, y = s
    d = _delta(eps, L2, a)
    yp = y - ys
    return [sgn * (d + yp) / eps ** 2, sgn * (a * yp / d if d > 0 else 0.0)]


def _bulk(t, s, eps, L2, ys, sgn):
    return [sgn * s[1], -sgn * s[0]]


def _g(t, s, eps, L2, ys, sgn):
    return s[1] - ys + _delta(eps, L2, s[0])


def rotate_section(a, y, b, eps, ys, theta, rtol=1e-10, atol=1e-10, max_step=0.02):
    """One rotation of duration ``|theta|`` (negative: backwards) in section ``b``.

    ``max_step`` bounds the step so that a bulk circle that grazes the lens (it dips
    into the layer along an arc of angle ~ 2A/rho) cannot be stepped over: the events
    are found from sign changes at step ends only."""
    L2 = 1.0 - b * b - ys * ys
    sgn = 1.0 if theta >= 0 else -1.0
    T = abs(theta)
    if L2 <= 0.0:
        c, s = math.cos(theta), math.sin(theta)
        return a * c + y * s, y * c - a * s
    layer = _g(0, (a, y), eps, L2, ys, sgn) > 0.0
    t = 0.0
    state = np.array([a, y], dtype=float)
    for _ in range(200):
        if t >= T:
            break
        ev = lambda t, s, *args: _g(t, s, *args)  # noqa: E731
        ev.terminal = True
        # layer -> bulk is g + -> -, bulk -> layer - -> + (the reversed field runs forward in t)
        leaving = -1 if layer else 1
        ev.direction = leaving
        sol = solve_ivp(_layer if layer else _bulk, (t, T), state, args=(eps, L2, ys, sgn),
                        events=ev, rtol=rtol, atol=atol, method="DOP853",
                        max_step=max_step)
        state = sol.y[:, -1]
        t = sol.t[-1]
        if sol.status == 1:
            layer = not layer
            # nudge off the interface so that the new region's event does not re-fire
            # at t: one tiny step of the new field
            f = (_layer if layer else _bulk)(t, state, eps, L2, ys, sgn)
            h = min(1e-12, T - t)
            state = state + h * np.asarray(f)
            t += h
        else:
            break
    return float(state[0]), float(state[1])


def rotate(point, eps, ys, theta, axis, **kw):
    x, y, z = (float(v) for v in point)
    if axis == "z":
        x, y = rotate_section(x, y, z, eps, ys, theta, **kw)
    else:
        z, y = rotate_section(z, y, x, eps, ys, theta, **kw)
    return np.array([x, y, z])


def period_map(point, eps_z, eps_x, theta_z, theta_x, ys, **kw):
    """Phi: about z (flow along x) by theta_z, then about x (flow along z) by theta_x."""
    p = rotate(point, eps_z, ys, theta_z, "z", **kw)
    return rotate(p, eps_x, ys, theta_x, "x", **kw)


def random_filled(rng, n, ys, margin=0.0):
    """Uniform points of the filled domain ``|X| < 1 - margin``, ``y < ys - margin``."""
    out = np.empty((0, 3))
    r = 1.0 - margin
    while out.shape[0] < n:
        p = rng.uniform(-r, r, size=(8 * n, 3))
        p = p[(np.einsum("ij,ij->i", p, p) < r * r) & (p[:, 1] < ys - margin)]
        out = np.vstack([out, p])
    return out[:n]
