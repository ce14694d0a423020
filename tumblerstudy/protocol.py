"""The blinking protocol: one rotation about z by theta_z, then one about x by theta_x.

Parameters follow the paper (Christov, Lueptow, Ottino & Sturman 2014, section 2):
``eps_z``/``eps_x`` are the maximal dimensionless flowing-layer depths of the two
rotations (Eqs. delta_z, delta_x) and ``theta_z``/``theta_x`` the rotation angles
(radians, the rotation times in the nondimensionalisation of Eq. nd_vars_z).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

#: The paper's physical limit on the layer depth (section 2.1: "eps <~ 0.5").
PHYSICAL_EPS_LIMIT = 0.5


class PhysicalLimitWarning(UserWarning):
    """A parameter is valid for the model but beyond the paper's physical range."""


def _check_eps(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in (0, 1), got {value!r}") from None
    if not math.isfinite(v) or not (0.0 < v < 1.0):
        raise ValueError(f"{name} must be in the open interval (0, 1), got {value!r}")
    return v


def _check_theta(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}") from None
    if not math.isfinite(v) or v < 0.0:
        raise ValueError(f"{name} must be finite and >= 0 (radians), got {value!r}")
    return v


@dataclass(frozen=True)
class Protocol:
    """Parameters of one period of the blinking spherical tumbler.

    >>> p = Protocol(0.15, 0.15, math.pi, math.pi)
    >>> p.symmetric
    True

    Validation: ``0 < eps < 1`` (the layer must be thinner than the radius, and
    ``eps = 1`` makes the bulk empty), ``theta`` finite and ``>= 0``.  A
    :class:`PhysicalLimitWarning` is issued for ``eps > 0.5``, the paper's physical
    limit; the kinematics stay well defined up to ``eps < 1``.
    """

    eps_z: float
    eps_x: float
    theta_z: float
    theta_x: float

    def __post_init__(self):
        object.__setattr__(self, "eps_z", _check_eps("eps_z", self.eps_z))
        object.__setattr__(self, "eps_x", _check_eps("eps_x", self.eps_x))
        object.__setattr__(self, "theta_z", _check_theta("theta_z", self.theta_z))
        object.__setattr__(self, "theta_x", _check_theta("theta_x", self.theta_x))
        for name in ("eps_z", "eps_x"):
            v = getattr(self, name)
            if v > PHYSICAL_EPS_LIMIT:
                warnings.warn(
                    f"{name}={v:g} exceeds the paper's physical limit eps <~ {PHYSICAL_EPS_LIMIT} "
                    "(flowing layer thicker than half the radius)",
                    PhysicalLimitWarning,
                    stacklevel=3,
                )

    @property
    def symmetric(self) -> bool:
        """True in the paper's symmetric case eps_z == eps_x (invariant shells exist)."""
        return self.eps_z == self.eps_x

    @property
    def equal_angles(self) -> bool:
        return self.theta_z == self.theta_x

    def as_dict(self) -> dict:
        return {"eps_z": self.eps_z, "eps_x": self.eps_x,
                "theta_z": self.theta_z, "theta_x": self.theta_x}

    def __repr__(self) -> str:
        def ang(t):
            q = t / math.pi
            return f"{q:.6g}*pi" if t else "0"

        kind = "symmetric" if self.symmetric else "non-symmetric"
        return (f"Protocol(eps_z={self.eps_z:.6g}, eps_x={self.eps_x:.6g}, "
                f"theta_z={ang(self.theta_z)}, theta_x={ang(self.theta_x)}; {kind})")
