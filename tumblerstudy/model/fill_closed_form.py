"""The exact single-axis advance at any fill fraction ``f`` (plain Python, scalars).

The model and every formula here are derived in ``docs/fill_fraction.md``; this is the
reference implementation the kernel's closed-form factory is to be ported from.  Plain
Python floats (``math``), no numba: one point at a time.

Section ``b`` (the transverse coordinate, held fixed) of the unit ball filled below the
free surface ``y = ys``: disc radius ``R^2 = 1 - b^2``, chord half-length
``L^2 = R^2 - ys^2``, depth below the surface ``y' = y - ys``, layer
``-delta(a) < y' <= 0`` with ``delta = eps sqrt(L^2 - a^2)``.

Streamline state ``(A, D, s)`` as in :mod:`.exact` (``A``: half-width at which the
streamline meets the interface, ``D = L^2 - A^2 = w^2``, ``w = delta(A)/eps``, ``s``: time
since entering the layer):

* layer: ``A^2 = a^2 + (u/eps)^2``, ``D = (-y')(u + delta)/eps^2`` with ``u = y' + delta``
  (the paper's formulas in the shifted depth);
* bulk (circle ``a^2 + y^2 = rho^2`` about the axis, ``W = 1 - |X|^2``): ``w`` is the
  non-negative root of ``(1 - eps^2) w^2 + 2 eps ys w - W = 0``, ``D = w^2``,
  ``A^2 = a^2 + [(-y' - delta)(-y' + delta) + 2 ys (y' + eps w)] / (1 - eps^2)``.

Period ``T = eps pi + 2 alpha_e`` with ``alpha_e = atan2(A, eps w - ys)`` in ``[0, pi]``.

At ``ys = 0`` every expression performs the operations of :mod:`.exact` (the ``ys``
terms are exact zeros), except that ``math.atan2``/``math.sin``/``math.cos`` replace the
kernel's inline polynomials (last-ulp differences).

Points the model does not cover get a status instead of a silent answer:

* :data:`CORE` is not an error: a bulk circle that never meets the layer (``f > 1/2``,
  ``ys > eps L``), or a section wholly below the surface; it turns rigidly.
* :data:`CORNER` (``f < 1/2`` only): a layer streamline with ``D < w*^2``,
  ``w* = 2 eps |ys| / (1 - eps^2)``.  The lens pokes through the wall near the chord
  ends and these streamlines cross the wall: the stated field has no closed circuit
  there.  The point is returned unchanged, with this status.
* :data:`OUTSIDE`: a section with no material (``f < 1/2``, ``b^2 > 1 - ys^2``).
"""

from __future__ import annotations

import math

PI = math.pi
#: as :data:`tumblerstudy.model.exact.WALL_SNAP`
WALL_SNAP = 1e-15

OK, CORE, CORNER, OUTSIDE = 0, 1, 2, 3
STATUS_TEXT = {OK: "ok", CORE: "rigid (never reaches the layer)",
               CORNER: "corner: layer streamline crosses the wall (f < 1/2)",
               OUTSIDE: "no material in this section"}


# --------------------------------------------------------------------------- fill level
def surface_height(fill):
    """``ys(f)``: the plane ``y = ys`` below which the unit ball holds the volume
    fraction ``f``.  Root in ``[-1, 1]`` of ``ys^3 - 3 ys + 4f - 2 = 0``:
    ``ys = 2 sin(asin(2f - 1)/3)`` (exactly 0.0 at ``f = 1/2``)."""
    f = float(fill)
    if not (0.0 < f < 1.0):
        raise ValueError(f"fill: must be in (0, 1), got {fill!r}")
    return 2.0 * math.sin(math.asin(2.0 * f - 1.0) / 3.0)


def fill_of_surface(ys):
    """Inverse of :func:`surface_height`: ``f = (2 + 3 ys - ys^3) / 4``."""
    return (2.0 + 3.0 * ys - ys ** 3) / 4.0


def corner_width(eps, ys):
    """``w*``: the layer streamlines with ``w < w*`` leave the ball (0 for ``ys >= 0``)."""
    return max(0.0, -2.0 * eps * ys / (1.0 - eps * eps))


def bulk_w(W, eps, ys):
    """Non-negative root ``w`` of ``(1 - eps^2) w^2 + 2 eps ys w = W`` (``W >= 0``),
    written without cancellation for either sign of ``ys``."""
    e2 = eps * eps
    q = math.sqrt(e2 * ys * ys + (1.0 - e2) * W)
    if ys > 0.0:
        return W / (eps * ys + q) if W > 0.0 else 0.0
    return (-eps * ys + q) / (1.0 - e2)


# --------------------------------------------------------------------------- state
def streamline_state(a, y, b, eps, ys):
    """``(A, D, L2, s, T, in_layer, status)`` of the point ``(a, y)`` in section ``b``.

    Rigid circles (:data:`CORE`) get ``A = 0``, ``D = L2``, ``T = 2 pi`` and the phase
    ``s = -atan2(a, -y)`` (the angle, decreasing in time).
    """
    R2 = (1.0 - b) * (1.0 + b)
    L2 = R2 - ys * ys
    if R2 <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, eps * PI, False, OUTSIDE
    if L2 <= 0.0:
        if ys > 0.0:  # the whole section lies below the surface: it turns rigidly
            return 0.0, 0.0, L2, -math.atan2(a, -y), 2.0 * PI, False, CORE
        return 0.0, 0.0, L2, 0.0, eps * PI, False, OUTSIDE
    e2 = eps * eps
    da = L2 - a * a
    if da < 0.0:
        da = 0.0
    dlt = eps * math.sqrt(da)
    yp = y - ys
    u = yp + dlt
    status = OK
    if u > 0.0:
        lay = True
        D = (-yp) * (u + dlt) / e2
        wl = u / eps
        A2 = a * a + wl * wl
        if ys < 0.0 and D < corner_width(eps, ys) ** 2:
            status = CORNER
    else:
        lay = False
        W = 1.0 - (a * a + y * y + b * b)
        if W < WALL_SNAP:
            W = 0.0
        w = bulk_w(W, eps, ys)
        if ys > 0.0:
            if w * w > L2:  # the circle passes below the lens: never sheared
                return 0.0, L2, L2, -math.atan2(a, -y), 2.0 * PI, False, CORE
            D = w * w
        else:
            D = (W - 2.0 * eps * ys * w) / (1.0 - e2)
        if a * a <= L2:
            P = (-yp - dlt) * (-yp + dlt)  # y'^2 - delta^2 (the form of exact.py)
        else:  # beyond the chord's end (f > 1/2): delta^2 = eps^2 (L^2 - a^2) < 0 here
            P = yp * yp + e2 * (a * a - L2)
        A2 = a * a + (P + 2.0 * ys * (yp + eps * w)) / (1.0 - e2)
    D = min(max(D, 0.0), L2)
    A2 = min(max(A2, 0.0), L2)
    A = math.sqrt(A2)
    alpha_e = math.atan2(A, eps * math.sqrt(D) - ys)
    T = eps * PI + 2.0 * alpha_e
    epi = eps * PI
    if lay:
        s = eps * (math.atan2(a, u / eps) + 0.5 * PI)
        s = min(s, epi)
    else:
        s = epi + (alpha_e - math.atan2(a, -y))
        s = min(max(s, epi), T)
    return A, D, L2, s, T, lay, status


def position(A, D, eps, ys, s):
    """Point ``(a, y)`` at phase ``s`` (``0 <= s <= T``) on the streamline ``(A, D)``."""
    epi = eps * PI
    if s < epi:
        phi = s / eps - 0.5 * PI
        c = A * math.cos(phi)
        den = c + math.sqrt(D + c * c)
        yp = -eps * D / den if den > 0.0 else 0.0
        return A * math.sin(phi), ys + yp
    sq = math.sqrt(D)
    alpha = math.atan2(A, eps * sq - ys) - (s - epi)
    rho = math.sqrt(A * A + (eps * eps * D + ys * (ys - 2.0 * eps * sq)))
    return rho * math.sin(alpha), -rho * math.cos(alpha)


def _rigid(a, y, theta):
    c, s = math.cos(theta), math.sin(theta)
    return a * c + y * s, y * c - a * s


def advance_status(a, y, b, eps, ys, theta):
    """Advance ``(a, y)`` in section ``b`` by a rotation of angle ``theta`` (any sign):
    ``(a_new, y_new, status)``.  :data:`CORNER` / :data:`OUTSIDE` points come back
    unchanged."""
    if theta == 0.0:
        return a, y, OK
    A, D, L2, s, T, lay, st = streamline_state(a, y, b, eps, ys)
    if st == CORE:
        a1, y1 = _rigid(a, y, theta)
        return a1, y1, CORE
    if st != OK:
        if st == OUTSIDE and ys == 0.0:
            return 0.0, 0.0, st  # as exact.py on the degenerate section |b| = 1
        return a, y, st
    s = s + theta
    s = s - T * math.floor(s / T)
    if s >= T:
        s = 0.0
    a1, y1 = position(A, D, eps, ys, s)
    return a1, y1, OK


def advance(a, y, b, eps, ys, theta):
    """:func:`advance_status` without the status."""
    a1, y1, _ = advance_status(a, y, b, eps, ys, theta)
    return a1, y1


def rotate_point(p, eps, ys, theta, axis):
    """One rotation of the 3D point ``p`` about ``axis`` (``"z"``: flow along x;
    ``"x"``: flow along z, the paper's axis exchange): ``((x, y, z), status)``."""
    x, y, z = (float(v) for v in p)
    if axis == "z":
        x, y, st = advance_status(x, y, z, eps, ys, theta)
    else:
        z, y, st = advance_status(z, y, x, eps, ys, theta)
    return (x, y, z), st


def period_map(p, eps_z, eps_x, theta_z, theta_x, ys):
    """Phi: about z by ``theta_z``, then about x by ``theta_x``: ``((x, y, z), status)``
    (status: the worse of the two rotations' other than :data:`CORE`)."""
    q, s1 = rotate_point(p, eps_z, ys, theta_z, "z")
    q, s2 = rotate_point(q, eps_x, ys, theta_x, "x")
    return q, max(s if s != CORE else OK for s in (s1, s2))


def inverse_period_map(p, eps_z, eps_x, theta_z, theta_x, ys):
    """Phi^{-1}: undo the x rotation, then the z rotation."""
    q, s1 = rotate_point(p, eps_x, ys, -theta_x, "x")
    q, s2 = rotate_point(q, eps_z, ys, -theta_z, "z")
    return q, max(s if s != CORE else OK for s in (s1, s2))


# --------------------------------------------------------------------------- derived
def in_layer(p, eps, ys, axis="z"):
    """Whether ``p`` is in the flowing layer of the rotation about ``axis``."""
    x, y, z = p
    a, b = (x, z) if axis == "z" else (z, x)
    L2 = 1.0 - b * b - ys * ys
    if L2 <= 0.0:
        return False
    return y - ys + eps * math.sqrt(max(L2 - a * a, 0.0)) > 0.0


def bulk_radius(p, eps, ys, axis="z"):
    """The radius ``|X|`` the point has (or will have) in the bulk of this rotation:
    ``|X|`` in the bulk, ``sqrt(1 - (1 - eps^2) D - 2 eps ys sqrt(D))`` in the layer."""
    x, y, z = p
    a, b = (x, z) if axis == "z" else (z, x)
    A, D, L2, s, T, lay, st = streamline_state(a, y, b, eps, ys)
    if not lay:
        return math.sqrt(x * x + y * y + z * z)
    return math.sqrt(max(0.0, 1.0 - (1.0 - eps * eps) * D - 2.0 * eps * ys * math.sqrt(D)))


def interface_factor(w, eps, ys):
    """``d psi_b / d psi_fl = 1 - eps^2 + eps ys / w`` at the interface point with
    ``sqrt(L^2 - a^2) = w``: the determinant of a bulk -> layer transit is its inverse."""
    return 1.0 - eps * eps + eps * ys / w


def volume_factor_rotation(p, eps, ys, theta, axis="z"):
    """det of one rotation's map at ``p`` implied by the model: 1 unless the point
    changes region, ``1/(1 - eps^2 + eps ys/w)`` bulk -> layer, the inverse layer ->
    bulk (``w = sqrt(D)`` of its streamline)."""
    q, _ = rotate_point(p, eps, ys, theta, axis)
    b0 = not in_layer(p, eps, ys, axis)
    b1 = not in_layer(q, eps, ys, axis)
    if b0 == b1:
        return 1.0
    x, y, z = p
    a, b = (x, z) if axis == "z" else (z, x)
    D = streamline_state(a, y, b, eps, ys)[1]
    g = interface_factor(math.sqrt(D), eps, ys)
    return 1.0 / g if b0 else g


def period_range(eps, ys, b=0.0):
    """``(T_min, T_sup)`` of the streamline periods in section ``b`` (docs, section 4).

    ``ys <= eps L``: ``[eps pi, eps pi + 2 atan2(L_top, eps w_top - ys)]`` with the outermost
    closed circuit (the wall, ``w_top = w*``).  ``ys > eps L``: the period is not monotone
    in the label; minimum ``eps pi + 2 pi - 2 atan(L / sqrt(ys^2 - eps^2 L^2))`` at
    ``w = eps L^2 / ys``, supremum ``(2 + eps) pi`` (circuits grazing the rigid core).
    """
    L2 = 1.0 - b * b - ys * ys
    if L2 <= 0.0:
        return 2.0 * PI, 2.0 * PI
    L = math.sqrt(L2)
    if ys > eps * L:
        tmin = eps * PI + 2.0 * PI - 2.0 * math.atan(L / math.sqrt(ys * ys - eps * eps * L2))
        return tmin, (2.0 + eps) * PI
    wt = corner_width(eps, ys)
    if wt >= L:
        return eps * PI, eps * PI  # no closed circuit through the bulk at all
    At = math.sqrt(L2 - wt * wt)
    return eps * PI, eps * PI + 2.0 * math.atan2(At, eps * wt - ys)


def bowl_radius(z, eps, theta, ys):
    """Radii ``rho`` (about the rotation axis) of the bulk period-one circles in section
    ``z``: the roots of ``k rho^2 + 2 ys cos(phi) rho + ys^2 - eps^2 L^2 = 0``,
    ``phi = (theta - eps pi)/2``, ``k = cos^2 phi + eps^2 sin^2 phi`` (at ``ys = 0``:
    ``rho^2 = c (1 - z^2)``, Eq. c_bowls).  Returns the roots that are admissible
    (``rho >= 0``, exit point on the interface: ``0 <= w <= L``, ``A >= 0``)."""
    L2 = 1.0 - z * z - ys * ys
    if L2 <= 0.0:
        return []
    phi = 0.5 * (theta - eps * PI)
    if not (0.0 <= phi <= PI):
        return []
    c, s = math.cos(phi), math.sin(phi)
    k = c * c + eps * eps * s * s
    disc = k * L2 - ys * ys * s * s
    if disc < 0.0:
        return []
    out = []
    for sign in (1.0, -1.0):
        rho = (-ys * c + sign * eps * math.sqrt(disc)) / k
        w = (rho * c + ys) / eps
        if rho >= 0.0 and corner_width(eps, ys) <= w <= math.sqrt(L2) + 1e-15:
            out.append(rho)
    return sorted(set(out))


def in_core(p, eps, ys, axis="z"):
    """Whether ``p`` never reaches the layer of the rotation about ``axis``: a bulk
    point whose circle about the axis passes below the lens (``w(|X|) > L``), or any
    point of a section wholly below the surface."""
    x, y, z = p
    a, b = (x, z) if axis == "z" else (z, x)
    L2 = 1.0 - b * b - ys * ys
    if ys <= 0.0:
        return False
    if L2 <= 0.0:
        return True
    if in_layer(p, eps, ys, axis):
        return False
    W = max(0.0, 1.0 - (x * x + y * y + z * z))
    w = bulk_w(W, eps, ys)
    return w * w > L2


def core_ball_radius(eps, ys):
    """``r_c = ys - eps sqrt(1 - ys^2)``: the ball ``|X| < r_c`` lies in the rigid core
    of both rotations and is never sheared, whatever the angles (0 if none)."""
    return max(0.0, ys - eps * math.sqrt(1.0 - ys * ys))


def shell_period_one_points(rbar, eps, theta_z, theta_x, ys):
    """Bulk period-one points on the shell ``|X| = rbar`` (symmetric case, paper 4.2
    generalised): ``z^2 = 1 - ys^2 - w^2 - (eps w - ys)^2 tan^2 phi_z`` and the same for
    ``x`` with ``phi_x``, ``w = w(rbar)``; ``y = -sqrt(rbar^2 - x^2 - z^2)``.  Returns the
    list of points (all four sign choices) that exist and lie in the bulk of both
    rotations; the sign condition ``sign(eps w - ys) = sign(cos phi)`` is checked."""
    w = bulk_w(max(0.0, 1.0 - rbar * rbar), eps, ys)
    c = eps * w - ys
    sq = []
    for th in (theta_x, theta_z):
        phi = 0.5 * (th - eps * PI)
        if not (0.0 < phi < PI) or c * math.cos(phi) < 0.0:
            return []
        sq.append(1.0 - ys * ys - w * w - (c * math.tan(phi)) ** 2)
    x2, z2 = sq
    y2 = rbar * rbar - x2 - z2
    if x2 < 0.0 or z2 < 0.0 or y2 < 0.0:
        return []
    pts = []
    for sx in (1.0, -1.0):
        for sz in (1.0, -1.0):
            p = (sx * math.sqrt(x2), -math.sqrt(y2), sz * math.sqrt(z2))
            if not in_layer(p, eps, ys, "z") and not in_layer(p, eps, ys, "x"):
                pts.append(p)
    return pts


def touches_layer(p, eps, ys, theta, axis="z"):
    """Whether the rotation of angle ``theta >= 0`` about ``axis`` takes ``p`` through
    the flowing layer (at its start, or by reaching the entry point, phase ``T``)."""
    x, y, z = p
    a, b = (x, z) if axis == "z" else (z, x)
    A, D, L2, s, T, lay, st = streamline_state(a, y, b, eps, ys)
    if st in (CORE, OUTSIDE):
        return False
    return lay or s + theta >= T


def shell_bounds(eps, theta_z, theta_x, ys):
    """``(rbar_lo, rbar_hi)``: the shells carrying four bulk period-one points (symmetric
    case).  The lower bound is the deeper of the two bowls' bottoms, ``max(rho_z(0),
    rho_x(0))`` (at f = 1/2: ``sqrt(max(c1, c3))``, paper 4.2 and slip S8); the upper one,
    where the points reach the lens, is the root of one scalar equation in ``w(rbar)``
    (no closed form for ``ys != 0``), found here by bisection.  ``None`` if no shell."""
    bz = bowl_radius(0.0, eps, theta_z, ys)
    bx = bowl_radius(0.0, eps, theta_x, ys)
    if not bz or not bx:
        return None
    lo = max(max(bz), max(bx))
    probe = [lo + (1.0 - lo) * k / 400.0 for k in range(1, 400)]
    inside = [r for r in probe if len(shell_period_one_points(r, eps, theta_z, theta_x, ys)) == 4]
    if not inside:
        return None
    a = inside[-1]
    b = min(1.0, a + (1.0 - lo) / 400.0)
    for _ in range(60):
        m = 0.5 * (a + b)
        if len(shell_period_one_points(m, eps, theta_z, theta_x, ys)) == 4:
            a = m
        else:
            b = m
    return lo, a
