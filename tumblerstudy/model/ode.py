"""ODE integrators of the velocity field (rk4, dopri5) and the any-method period map.

The kernels behind the methods ``rk4`` and ``dopri5`` of :mod:`.integrators` (whose
docstring describes them: stiffness, interface location, status codes), and
:func:`generic_period_map`, the numba-level entry point for every method.  Split from
``integrators.py`` (issue 9: one idea per module); :mod:`.integrators` re-exports every
name, so ``integrators.ode_advance`` etc. keep working.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from . import exact
from .exact32 import period_map32
from .geometry import chord2, depth, outside, project
from .tableaus import (DOPRI5_TABLEAU, MAX_STAGES, RK4_TABLEAU, TAB_A, TAB_A_COL, TAB_A_NNZ,
                       TAB_ADAPTIVE, TAB_B, TAB_B_COL, TAB_B_NNZ, TAB_BDEN, TAB_E, TAB_E_COL,
                       TAB_E_NNZ, TAB_EXPONENT, TAB_STAGES)

_JIT = dict(cache=True, nogil=True, error_model="numpy")

# ---------------------------------------------------------------------------
# method codes and status codes
EXACT, EXACT32, RK4, DOPRI5 = 0, 1, 2, 3
OK, MAX_STEPS, STEP_UNDERFLOW = 0, 1, 2
STATUS_TEXT = {OK: "ok", MAX_STEPS: "max_steps exhausted", STEP_UNDERFLOW: "step size underflow"}


assert (RK4_TABLEAU.code, DOPRI5_TABLEAU.code) == (RK4, DOPRI5)


# ===========================================================================
# ODE integrators of the velocity field
# ===========================================================================
#: interface depth ``delta = eps sqrt(L^2 - a^2)`` (Eq. delta_z), 0 beyond the wall: the
#: shape of :mod:`.geometry`
_depth = depth


@numba.njit(**_JIT)
def _gfun(a, y, L2, eps):
    """Interface function ``g = y + delta(a)``: > 0 in the layer, <= 0 in the bulk."""
    return y + _depth(a, L2, eps)


@numba.njit(**_JIT)
def _field(a, y, L2, eps, region, sgn):
    """Velocity (Eq. vel_z in the section; x-rotation: a = z) times ``sgn`` (+1/-1).

    ``region`` 0: bulk field, 1: layer field (each extended smoothly past the
    interface, for interface location), -1: pointwise (the paper's piecewise field).
    Off-domain stage points get a bounded extension: the layer's ``y/delta`` is taken
    as 0 above the free surface and -1 where ``delta = 0`` (beyond the wall).
    """
    dl = _depth(a, L2, eps)
    if region < 0:
        region = 1 if y + dl > 0.0 else 0
    if region == 0:
        return sgn * y, -sgn * a
    va = (dl + y) / (eps * eps)
    if y >= 0.0:
        r = 0.0
    elif dl > 0.0:
        r = y / dl
    else:
        r = -1.0
    return sgn * va, sgn * a * r


@numba.njit(inline="always", **_JIT)
def rk_step(a, y, h, L2, eps, region, sgn, method, ks):
    """One explicit Runge--Kutta step of the tableau of ``method`` (:mod:`.tableaus`):
    ``(a1, y1, err_a, err_y)``, the error estimate 0 for a method without an embedded
    pair.  ``ks``: a ``(2, MAX_STAGES)`` work array for the stages.

    Zero coefficients are skipped and a stage with one coefficient is formed as
    ``a + (h a_ij) k_j``: the same floating-point operations, in the same order, as the
    hand-written RK4 and Dormand--Prince steps this replaced (bit-identical results,
    ``tests/test_tableaus.py`` checks it against a frozen copy of those steps).
    """
    s = TAB_STAGES[method]
    for i in range(MAX_STAGES):   # a constant trip count: LLVM unrolls the stage loop
        if i >= s:
            break
        sa = a
        sy = y
        nz = TAB_A_NNZ[method, i]
        if nz == 1:
            j = TAB_A_COL[method, i, 0]
            c = h * TAB_A[method, i, j]
            sa = a + c * ks[0, j]
            sy = y + c * ks[1, j]
        elif nz > 1:
            j = TAB_A_COL[method, i, 0]
            acc_a = TAB_A[method, i, j] * ks[0, j]
            acc_y = TAB_A[method, i, j] * ks[1, j]
            for k in range(1, nz):
                j = TAB_A_COL[method, i, k]
                acc_a += TAB_A[method, i, j] * ks[0, j]
                acc_y += TAB_A[method, i, j] * ks[1, j]
            sa = a + h * acc_a
            sy = y + h * acc_y
        ka, ky = _field(sa, sy, L2, eps, region, sgn)
        ks[0, i] = ka
        ks[1, i] = ky
    hb = h / TAB_BDEN[method]
    j = TAB_B_COL[method, 0]
    acc_a = TAB_B[method, j] * ks[0, j]
    acc_y = TAB_B[method, j] * ks[1, j]
    for k in range(1, TAB_B_NNZ[method]):
        j = TAB_B_COL[method, k]
        acc_a += TAB_B[method, j] * ks[0, j]
        acc_y += TAB_B[method, j] * ks[1, j]
    a1 = a + hb * acc_a
    y1 = y + hb * acc_y
    ea = 0.0
    ey = 0.0
    if TAB_ADAPTIVE[method]:
        j = TAB_E_COL[method, 0]
        acc_a = TAB_E[method, j] * ks[0, j]
        acc_y = TAB_E[method, j] * ks[1, j]
        for k in range(1, TAB_E_NNZ[method]):
            j = TAB_E_COL[method, k]
            acc_a += TAB_E[method, j] * ks[0, j]
            acc_y += TAB_E[method, j] * ks[1, j]
        ea = h * acc_a
        ey = h * acc_y
    return a1, y1, ea, ey


@numba.njit(inline="always", **_JIT)
def _trial(a, y, h, L2, eps, region, sgn, method, ks):
    return rk_step(a, y, h, L2, eps, region, sgn, method, ks)


#: projection onto the section's half-disc (see 'Domain' in :mod:`.integrators`)
_project = project


@numba.njit(**_JIT)
def _crossed(g1, region):
    if region == 1:
        return g1 <= 0.0
    return g1 > 0.0


@numba.njit(**_JIT)
def _locate(a, y, h, L2, eps, region, sgn, method, ks):
    """Time ``tau`` in ``(0, h]`` at which the region-``region`` trajectory from ``(a, y)``
    meets ``g = 0`` (Illinois on re-stepped sub-steps); returns ``(tau, a(tau), y(tau))``
    with the point on or just past the interface."""
    s = 1.0 if region == 1 else -1.0  # phi = s*g > 0 inside
    tlo = 0.0
    plo = s * _gfun(a, y, L2, eps)
    if plo < 0.0:
        plo = 0.0
    thi = h
    a1, y1, _, _ = _trial(a, y, h, L2, eps, region, sgn, method, ks)
    ahi, yhi = a1, y1
    phi_ = s * _gfun(a1, y1, L2, eps)
    side = 0
    for _ in range(200):
        w = thi - tlo
        if w <= 1e-15 * h or w <= 5e-324:
            break
        den = plo - phi_
        tm = tlo + w * plo / den if den > 0.0 else 0.5 * (tlo + thi)
        if not (tlo < tm < thi):
            tm = 0.5 * (tlo + thi)
        am, ym, _, _ = _trial(a, y, tm, L2, eps, region, sgn, method, ks)
        pm = s * _gfun(am, ym, L2, eps)
        inside = pm > 0.0 if region == 1 else pm >= 0.0
        if inside:
            tlo = tm
            plo = pm
            if side == -1:
                phi_ *= 0.5
            side = -1
        else:
            thi = tm
            phi_ = pm
            ahi, yhi = am, ym
            if side == 1:
                plo *= 0.5
            side = 1
            if pm == 0.0:
                break
    return thi, ahi, yhi


#: distance by which ``(a, y)`` lies outside the section's half-disc (0 inside)
_outside = outside


#: a trial step ending this far outside the domain, or an interface location this far
#: from g = 0, is retried with half the step (the wall singularity, see 'Stiffness').
_BAD_TOL = 1e-9


@numba.njit(**_JIT)
def ode_advance(a, y, b, eps, theta, method, dt, rtol, atol, locate, max_steps):
    """Integrate one single-axis rotation of angle ``theta`` (time ``|theta|``; negative
    runs the flow backwards).  Returns ``(a, y, status, n_trial_steps)``.

    Step logic: a trial step of the current region's field (``locate``) or of the
    pointwise field; a region-field trial ending outside the domain by more than ``_BAD_TOL``, or
    whose interface location misses ``g = 0`` by more than that (the field's
    extension past the wall is not smooth), is retried with half the step (``rk4``
    returns to ``dt`` after the next accepted step).  Accepted points are projected
    onto the domain (module docstring, 'Domain').
    """
    L2 = chord2(b)
    if L2 <= 0.0:
        return 0.0, 0.0, OK, 0
    a, y = _project(a, y, L2)
    if theta == 0.0:
        return a, y, OK, 0
    sgn = 1.0
    T = theta
    if theta < 0.0:
        sgn = -1.0
        T = -theta
    adaptive = TAB_ADAPTIVE[method]
    expo = TAB_EXPONENT[method]
    ks = np.empty((2, MAX_STAGES))
    region = -1
    if locate:
        region = 1 if _gfun(a, y, L2, eps) > 0.0 else 0
    if adaptive:
        h = min(T, 0.05 * eps)
        limit = max_steps
        hfloor = 1e-13 * T
    else:
        h = dt
        limit = 2 * int(math.ceil(T / dt)) + 200 * int(math.ceil(T / (eps * math.pi))) + 1000
        hfloor = 1e-7 * dt
    t = 0.0
    n = 0
    stall = 0
    last_rejected = False
    while True:
        rem = T - t
        if rem <= 1e-15 * T:
            break
        if n >= limit:
            return a, y, MAX_STEPS, n
        n += 1
        hh = h if h < rem else rem
        blind = region < 0 or stall > 2
        reg = -1 if blind else region
        a1, y1, ea, ey = _trial(a, y, hh, L2, eps, reg, sgn, method, ks)
        hnext = dt
        if adaptive:
            sa = atol + rtol * max(abs(a), abs(a1))
            sy = atol + rtol * max(abs(y), abs(y1))
            err = math.sqrt(0.5 * ((ea / sa) ** 2 + (ey / sy) ** 2))
            if not (err <= 1.0):  # also catches NaN
                fac = 0.2
                if err == err:
                    fac = 0.9 * err ** expo
                    if fac < 0.2:
                        fac = 0.2
                h = hh * fac
                last_rejected = True
                if h < hfloor:
                    return a, y, STEP_UNDERFLOW, n
                continue
            fac = 0.9 * err ** expo if err > 0.0 else 5.0
            if fac > 5.0:
                fac = 5.0
            if last_rejected and fac > 1.0:
                fac = 1.0
            last_rejected = False
            hnext = hh * fac
        crossing = False
        tau = hh
        if not blind:
            crossing = _crossed(_gfun(a1, y1, L2, eps), region)
            if crossing:
                if region == 1 and a1 == a and y1 == y and abs(a) <= 0.5 * math.sqrt(L2):
                    # the layer field vanishes here: the stagnation point (0, -eps L), an
                    # equilibrium of the flow (the exact map keeps it fixed too)
                    return a, y, OK, n
                tau, a1, y1 = _locate(a, y, hh, L2, eps, region, sgn, method, ks)
        # (blind steps are exempt: they are the pointwise-field mode, and the escape
        # from the corner, which must leave the domain and be projected back)
        bad = not blind and _outside(a1, y1, L2) > _BAD_TOL
        if crossing and abs(_gfun(a1, y1, L2, eps)) > _BAD_TOL:
            bad = True
        if bad and hh > hfloor:
            h = 0.5 * hh
            if adaptive and h < hfloor:
                return a, y, STEP_UNDERFLOW, n
            continue
        ap, yp = _project(a1, y1, L2)
        projected = ap != a1 or yp != y1
        moved = abs(ap - a) + abs(yp - y)
        a, y = ap, yp
        t += tau
        h = hnext
        if blind:
            stall = 0
            if region >= 0:
                region = 1 if _gfun(a, y, L2, eps) > 0.0 else 0
        elif crossing:
            region = 1 - region
            if moved <= 1e-15:
                stall += 1  # zero-progress ping-pong (the corner (-L, 0)): blind step soon
            else:
                stall = 0
        else:
            stall = 0
        if projected and region >= 0:
            # a point projected onto the wall is bulk (the wall lies below the
            # interface), one projected onto y = 0 is layer: re-derive the region so
            # that the field used next is tangent to the boundary it was put on
            region = 1 if _gfun(a, y, L2, eps) > 0.0 else 0
    return a, y, OK, n


@numba.njit(**_JIT)
def ode_period_map(x, y, z, eps_z, eps_x, theta_z, theta_x, method, dt, rtol, atol, locate,
                   max_steps):
    """Phi with an ODE method; returns ``(x, y, z, status)`` (status 0 = ok)."""
    x, y, s1, _ = ode_advance(x, y, z, eps_z, theta_z, method, dt, rtol, atol, locate, max_steps)
    if s1 != OK:
        return x, y, z, s1
    z, y, s2, _ = ode_advance(z, y, x, eps_x, theta_x, method, dt, rtol, atol, locate, max_steps)
    return x, y, z, s2


@numba.njit(**_JIT)
def ode_inverse_period_map(x, y, z, eps_z, eps_x, theta_z, theta_x, method, dt, rtol, atol,
                           locate, max_steps):
    z, y, s1, _ = ode_advance(z, y, x, eps_x, -theta_x, method, dt, rtol, atol, locate, max_steps)
    if s1 != OK:
        return x, y, z, s1
    x, y, s2, _ = ode_advance(x, y, z, eps_z, -theta_z, method, dt, rtol, atol, locate, max_steps)
    return x, y, z, s2


@numba.njit(**_JIT)
def generic_period_map(x, y, z, eps_z, eps_x, theta_z, theta_x, params):
    """Phi with any method: ``params = (code, dt, rtol, atol, locate, max_steps)`` as in
    :attr:`Method.params`.  Returns ``(x, y, z, status)`` in float64 (exact32 runs the
    period in float32; upcasting between periods is exact)."""
    code = params[0]
    if code == EXACT:
        x, y, z = exact.period_map(x, y, z, eps_z, eps_x, theta_z, theta_x)
        return x, y, z, OK
    if code == EXACT32:
        x3, y3, z3 = period_map32(np.float32(x), np.float32(y), np.float32(z), np.float32(eps_z),
                                  np.float32(eps_x), np.float32(theta_z), np.float32(theta_x))
        return float(x3), float(y3), float(z3), OK
    return ode_period_map(x, y, z, eps_z, eps_x, theta_z, theta_x, code, params[1], params[2],
                          params[3], params[4], params[5])


@numba.njit(**_JIT)
def ode_single_axis_kernel(pts, eps, theta, axis, method, dt, rtol, atol, locate, max_steps, out,
                           status, nsteps):
    """One rotation about ``axis`` (0: z, 1: x) for every point, with step counts."""
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        z = pts[i, 2]
        if axis == 0:
            x, y, st, n = ode_advance(x, y, z, eps, theta, method, dt, rtol, atol, locate,
                                      max_steps)
        else:
            z, y, st, n = ode_advance(z, y, x, eps, theta, method, dt, rtol, atol, locate,
                                      max_steps)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z
        status[i] = st
        nsteps[i] = n
