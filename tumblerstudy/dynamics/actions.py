"""The bulk-radius action of a tracer (paper §3; escape_rate and poincare record it).

The radius the tracer has in the bulk of the coming z rotation: ``|X|`` when ``X`` is in the
bulk, else the bulk radius of its z-streamline, ``sqrt(1 - (1 - eps_z^2) D)`` with
``D = L^2 - A^2`` from :func:`tumblerstudy.model.exact.streamline_state` (the semantics of
:func:`tumblerstudy.bulk_radius` with ``axis="z"``).  In the symmetric case the whole map
conserves it.
"""

from __future__ import annotations

import math

import numba

from ..model.exact import streamline_state

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@numba.njit(**_JIT)
def bulk_action(x, y, z, ez):
    """Radius in the bulk of the coming z rotation: ``|X|`` in the bulk, else from ``D``."""
    A, D, L2, s, T, lay = streamline_state(x, y, z, ez)
    if lay:
        return math.sqrt(max(0.0, 1.0 - (1.0 - ez * ez) * D))
    return math.sqrt(x * x + y * y + z * z)
