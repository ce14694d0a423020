"""Slow, obviously-correct references for the exact map (test-only).

``ode_rotate`` integrates the velocity field of Eq. vel_z (paper section 2.1) with
scipy's DOP853 at tight tolerances, switching right-hand side at the bulk/layer
interface through terminal events.  It shares no code with ``tumblerstudy.model``:
region, interface and velocity are written here from the paper.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def _delta(eps, L2, a):
    return eps * math.sqrt(max(L2 - a * a, 0.0))


def _rhs_layer(t, s, eps, L2):
    a, y = s
    d = _delta(eps, L2, a)
    # Eq. vel_z, first cases: dx/dt = (delta + y)/eps^2, dy/dt = x y / delta
    return [(d + y) / eps ** 2, a * y / d if d > 0 else 0.0]


def _rhs_bulk(t, s, eps, L2):
    a, y = s
    return [y, -a]  # Eq. vel_z, "otherwise": solid-body rotation


def _interface(t, s, eps, L2):
    return s[1] + _delta(eps, L2, s[0])


def ode_rotate_section(a, y, b, eps, theta, rtol=1e-13, atol=1e-15):
    """Integrate one rotation of duration ``theta`` in the section ``b`` fixed."""
    L2 = 1.0 - b * b
    layer = y > -_delta(eps, L2, a)
    t = 0.0
    state = np.array([a, y], dtype=float)
    for _ in range(1000):
        if t >= theta:
            break
        ev = lambda t, s, eps, L2: _interface(t, s, eps, L2)  # noqa: E731
        ev.terminal = True
        # leaving the layer: g goes + -> -; entering it from the bulk: - -> +
        ev.direction = -1 if layer else 1
        sol = solve_ivp(_rhs_layer if layer else _rhs_bulk, (t, theta), state,
                        args=(eps, L2), events=ev, rtol=rtol, atol=atol, method="DOP853")
        state = sol.y[:, -1]
        t = sol.t[-1]
        if sol.status == 1:  # event: switch region
            layer = not layer
        else:
            break
    return float(state[0]), float(state[1])


def ode_period_map(point, eps_z, eps_x, theta_z, theta_x, **kw):
    """Phi by ODE integration: z rotation (flow along x) then x rotation (flow along z)."""
    x, y, z = (float(v) for v in point)
    x, y = ode_rotate_section(x, y, z, eps_z, theta_z, **kw)
    z, y = ode_rotate_section(z, y, x, eps_x, theta_x, **kw)
    return np.array([x, y, z])


def random_half_ball(rng, n, rmax=1.0):
    """Uniform points in the half ball ``|X| < rmax``, ``y < 0`` (rejection sampling)."""
    out = np.empty((0, 3))
    while out.shape[0] < n:
        p = rng.uniform(-rmax, rmax, size=(4 * n, 3))
        p[:, 1] = -np.abs(p[:, 1])
        p = p[np.einsum("ij,ij->i", p, p) < rmax * rmax]
        out = np.vstack([out, p])
    return out[:n]
