"""The closed form of :mod:`.closed_form` with fewer divisions: methods ``exact_fast``, ``exact32_fast``.

The same formulas, generic over float64/float32 as there, with the divisions by ``eps``,
``eps^2``, ``1 - eps^2`` and ``T`` replaced by products with reciprocals computed once per
rotation.  The stepper (:mod:`.stepper`, ``_FAST``) compiles the loops that inline these
with LLVM's ``contract`` (FMA) and ``arcp`` flags: results differ from ``exact`` in the last
bits and depend on the CPU (FMA or not); NaN and inf propagate as in ``exact`` (no flag
assumes finite values).  Kept apart from :mod:`.closed_form` so that ``exact`` stays
bit-identical to its tests.
"""

from __future__ import annotations

import numba
import numpy as np

from .closed_form import _radius, _section
from .fastmath import select
from .geometry import radius2
from .precision import atan2_xpos, consts, sincos

_INLINE = dict(cache=True, nogil=True, error_model="numpy", inline="always")


@numba.njit(**_INLINE)
def _streamline_fast(a, y, b, eps, ie, iom):
    """:func:`.closed_form.streamline_bf` with the divisions by ``eps``, ``eps^2`` and
    ``1 - eps^2`` replaced by products with ``ie = 1/eps`` and ``iom = 1/(1 - eps^2)``."""
    Z, O, TWO, H, PI, SNAP, _ = consts(a)
    epi = eps * PI
    e2 = eps * eps
    L2, a2, dlt, u, lay = _section(a, y, b, eps)
    # streamline label and wall distance, layer and bulk forms
    w_l = u * ie
    D_l = (-y) * (u + dlt) * (ie * ie)
    A2_l = a2 + w_l * w_l
    W = O - radius2(a, y, b)
    W = select(W < SNAP, Z, W)
    D_b = W * iom
    A2_b = a2 + (-y - dlt) * (-y + dlt) * iom
    D = select(lay, D_l, D_b)
    A2 = select(lay, A2_l, A2_b)
    D = select(D < Z, Z, D)
    D = select(D > L2, L2, D)
    A2 = select(A2 < Z, Z, A2)
    A2 = select(A2 > L2, L2, A2)
    A = np.sqrt(A2)
    alpha_e = atan2_xpos(A, eps * np.sqrt(D))
    T = epi + TWO * alpha_e
    # phase
    ang = atan2_xpos(a, select(lay, w_l, -y))   # w > 0 in the layer, -y >= 0 in the bulk
    s_l = eps * (ang + H * PI)
    s_l = select(s_l > epi, epi, s_l)
    s_b = epi + (alpha_e - ang)
    s_b = select(s_b < epi, epi, s_b)
    s_b = select(s_b > T, T, s_b)
    s = select(lay, s_l, s_b)
    return A, D, L2, s, T, lay, alpha_e, a2


@numba.njit(**_INLINE)
def advance_rb_fast(a, y, b, eps, theta):
    """:func:`.closed_form.advance_rb` with reciprocals computed once: ``1/eps``,
    ``1/(1 - eps^2)`` and ``1/T`` (the phase wrap), four divisions fewer per rotation.  Not
    bit-identical to ``advance_rb`` (each reciprocal adds a rounding); NaN/inf propagate alike."""
    Z, O, TWO, H, PI, SNAP, _ = consts(a)
    epi = eps * PI
    e2 = eps * eps
    ie = O / eps
    iom = O / (O - e2)
    A, D, L2, s, T, lay, alpha_e, a2 = _streamline_fast(a, y, b, eps, ie, iom)
    # advance along the streamline
    s = s + theta
    s = s - T * np.floor(s * (O / T))
    s = select((s >= T) | (s < Z), Z, s)     # the reciprocal may round floor either way
    # rebuild the position (layer: phi, bulk: alpha; both in [-pi/2, pi/2])
    inl = s < epi
    sn, cs = sincos(select(inl, s * ie - H * PI, alpha_e - (s - epi)))
    c = A * cs
    rt = np.sqrt(select(inl, D + c * c, A * A + e2 * D))
    den = c + rt
    pos = den > Z
    y_l = select(pos, -eps * D / select(pos, den, O), Z)
    a_new = select(inl, A, rt) * sn
    y_new = select(inl, y_l, -rt * cs)
    # degenerate section (|b| = 1) and theta == 0 (returned exactly)
    deg = L2 <= Z
    keep = theta == Z
    a_new = select(keep, a, select(deg, Z, a_new))
    y_new = select(keep, y, select(deg, Z, y_new))
    return a_new, y_new, _radius(lay, L2, D, e2, a2, y, b)
