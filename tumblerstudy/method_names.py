"""What code that must not import Numba needs to know of the method registry.

The registry itself (:data:`tumblerstudy.model.integrators.METHODS`) lives beside the kernels,
and importing :mod:`tumblerstudy.model` loads Numba (~0.25 s of CPU).  Reading a study file,
declaring an output and planning a run need only the names below, so a study that runs no
compiled kernel (a small ``escape_rate`` study: ``scenes/escape_numpy``) loads no Numba at
all.  The registry checks at its import that it agrees with this module.
"""

from __future__ import annotations

#: every ``[method] kind``, in the registry's order
METHOD_KINDS = ("exact", "exact32", "exact_fast", "exact32_fast", "rk4", "dopri5")
#: where the period loop runs (``[method] device``)
DEVICES = ("cpu", "cuda")


def is_plain_exact(method) -> bool:
    """Whether ``method`` (a validated ``[method]`` dict, ``None`` or ``{}``) is ``exact`` on
    the CPU without settings: the registry's ``exact`` has none, costs 1 (its cost factor is
    the unit) and has no accuracy range, so nothing about it needs the registry."""
    if method is None:
        return True
    if not isinstance(method, dict):
        return False
    rest = set(method) - {"kind", "device", "lanes"}
    return method.get("kind", "exact") == "exact" and not rest and method.get("device", "cpu") == "cpu"
