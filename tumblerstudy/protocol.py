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


# --------------------------------------------------------------------------- the registry
@dataclass(frozen=True)
class Param:
    """One study parameter: its role, allowed range and CF attributes (the one source of them).

    :class:`Protocol`'s validation, the study-file checks (:mod:`tumblerstudy.study.spec`)
    and the archive's coordinate attributes (:data:`tumblerstudy.scenes.base.PARAM_ATTRS`)
    all derive from :data:`PARAMETERS`.
    """

    name: str
    role: str                 # "protocol" (one period of the map) or "shell" (where evaluated)
    lo: float
    hi: float
    lo_open: bool
    hi_open: bool
    attrs: dict

    def allowed(self) -> str:
        lo = "(" if self.lo_open else "["
        hi = ")" if self.hi_open else "]"
        top = "inf" if math.isinf(self.hi) else f"{self.hi:g}"
        unit = " radians" if self.attrs.get("units") == "radian" else ""
        return f"{lo}{self.lo:g}, {top}{hi}{unit}"

    def bad(self, values):
        """The first value outside the range (or not finite), else ``None``."""
        for v in values:
            v = float(v)
            ok = (math.isfinite(v) and (v > self.lo if self.lo_open else v >= self.lo)
                  and (v < self.hi if self.hi_open else v <= self.hi))
            if not ok:
                return v
        return None


#: Largest rotation angle accepted (radians).  The phase of a rotation is taken modulo the
#: streamline period; at 1e6 rad the spacing of float64 numbers is 1.2e-10 rad, and past
#: ~1e15 it exceeds 0.1 rad, where the angle no longer means anything.
THETA_MAX = 1e6

PARAMETERS = {p.name: p for p in (
    Param("eps_z", "protocol", 0.0, 1.0, True, True, {
        "long_name": "z-layer depth eps_z", "units": "1",
        "description": "epsilon_z: maximal flowing-layer depth of the rotation about z, layer depth at the centre over the sphere radius (Eq. delta_z)"}),
    Param("eps_x", "protocol", 0.0, 1.0, True, True, {
        "long_name": "x-layer depth eps_x", "units": "1",
        "description": "epsilon_x: maximal flowing-layer depth of the rotation about x, layer depth at the centre over the sphere radius (Eq. delta_x)"}),
    Param("theta_z", "protocol", 0.0, THETA_MAX, False, False, {
        "long_name": "z rotation angle theta_z", "units": "radian",
        "description": "theta_z: angle of the first rotation of the protocol (about z), per period"}),
    Param("theta_x", "protocol", 0.0, THETA_MAX, False, False, {
        "long_name": "x rotation angle theta_x", "units": "radian",
        "description": "theta_x: angle of the second rotation of the protocol (about x), per period"}),
    Param("fill", "protocol", 0.0, 1.0, True, True, {
        "long_name": "fill fraction", "units": "1",
        "description": "f: volume share of the ball filled with granular material "
                       "(1/2: half full, the paper's case; docs/fill_fraction.md)"}),
    Param("rbar", "shell", 0.0, 1.0, False, False, {
        "long_name": "shell radius rbar", "units": "1",
        "description": "R-bar: radius in the bulk of the shell the output is evaluated on"}),
)}
#: The parameter names in the canonical dimension order of the archive.
PARAM_NAMES = tuple(PARAMETERS)

#: The rule for R-bar against the layer depths, stated once.  A shell of radius rbar
#: reaches below the deepest interface (has a bulk part in *both* rotations) iff
#: ``max(eps_z, eps_x) < rbar``: at ``rbar = max(eps)`` that part is the single point
#: on the interface, which counts as bulk for neither seeding.  Every study needs
#: ``rbar >= max(eps_z, eps_x)`` (a shell inside the layer has no bulk radius); outputs
#: that seed tracers on the bulk part of the shell (``escape_rate``, ``poincare``) need
#: the strict form and declare it (:attr:`tumblerstudy.scenes.base.Output.needs_bulk_shell`).
RBAR_RULE = "[max(eps_z, eps_x), 1]"
RBAR_RULE_STRICT = "(max(eps_z, eps_x), 1]"


def rbar_violation(rbar, eps_z, eps_x, strict=False):
    """Index of the first point breaking :data:`RBAR_RULE` (``strict``: :data:`RBAR_RULE_STRICT`),
    or ``None``; the arguments are arrays (or scalars) of equal length."""
    import numpy as np

    r = np.atleast_1d(np.asarray(rbar, dtype=float))
    e = np.maximum(np.atleast_1d(np.asarray(eps_z, dtype=float)),
                   np.atleast_1d(np.asarray(eps_x, dtype=float)))
    ok = (r > e) if strict else (r >= e)
    bad = np.flatnonzero(~(ok & (r <= 1.0)))
    return int(bad[0]) if bad.size else None


def rbar_message(rbar, eps_z, eps_x, strict=False, what=""):
    """One-line reason for a point breaking the R-bar rule."""
    rule = RBAR_RULE_STRICT if strict else RBAR_RULE
    need = f" ({what} seeds tracers on the bulk part of the shell)" if what else ""
    return (f"rbar = {float(rbar):g} at eps_z = {float(eps_z):g}, eps_x = {float(eps_x):g} is outside "
            f"the allowed range {rule}{need}")


# --------------------------------------------------------------------------- the record
#: Every model parameter, in the column order of the parameter record: the one form in which
#: kernels take the model (:func:`param_record`).  A new model parameter is a new column here.
MODEL_PARAMS = ("eps_z", "eps_x", "theta_z", "theta_x", "fill")
#: The record's columns: the model parameters, then ``ys``, the height of the free surface
#: derived from ``fill`` where the record is built (so no kernel solves the volume cubic).
RECORD_COLS = MODEL_PARAMS + ("ys",)
#: Column of each record entry (kernels index ``R[row, EPS_Z]``, never by number).
EPS_Z, EPS_X, THETA_Z, THETA_X, FILL, YS = range(len(RECORD_COLS))
NPARAM = len(RECORD_COLS)
#: The fill fraction of the tumbler (volume share of the granular bed): half full is the
#: paper's case and the default (docs/fill_fraction.md: the model at any fill).
FILL_HALF = 0.5


def surface_heights(fill):
    """``ys`` of each fill fraction (:func:`tumblerstudy.model.geometry.surface_height`; exactly
    ``0.0`` at ``fill = 1/2``), each distinct value computed once."""
    import math

    import numpy as np

    f = np.asarray(fill, dtype=float)
    out = np.zeros(f.shape)
    for v in np.unique(f):
        out[f == v] = 2.0 * math.sin(math.asin(2.0 * float(v) - 1.0) / 3.0)
    return out


def param_record(eps_z, eps_x, theta_z, theta_x, fill=FILL_HALF):
    """The parameter record: a float64 C-contiguous array ``(n, NPARAM)``, one row per protocol,
    columns :data:`RECORD_COLS` (read them with :data:`EPS_Z` ... :data:`YS`).

    Arguments are scalars or equal-length arrays (broadcast); every value is checked against
    :data:`PARAMETERS` once, here, with a one-line error naming the parameter and its range --
    kernels taking a record trust it.  The last column, ``ys``, is derived from ``fill``.
    """
    import numpy as np

    cols = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float))
                                 for v in (eps_z, eps_x, theta_z, theta_x, fill)))
    R = np.empty((cols[0].shape[0], NPARAM), dtype=np.float64)
    R[:, :YS] = np.stack(cols, axis=1)
    for k, name in enumerate(MODEL_PARAMS):
        par = PARAMETERS[name]
        v = par.bad(R[:, k])
        if v is not None:
            raise ValueError(f"{name} must be in {par.allowed()}, got {v!r}")
    R[:, YS] = surface_heights(R[:, FILL])
    return R


def record_from(params):
    """:func:`param_record` of a mapping ``{name: values}`` (a grid's columns; ``fill``
    defaults to :data:`FILL_HALF`; other keys, such as ``rbar``, are ignored)."""
    return param_record(*(params[k] for k in MODEL_PARAMS[:FILL]), params.get("fill", FILL_HALF))


class PhysicalLimitWarning(UserWarning):
    """A parameter is valid for the model but beyond the paper's physical range."""


def _check(name: str, value, like: str) -> float:
    par = PARAMETERS.get(name, PARAMETERS[like])
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in {par.allowed()}, got {value!r}") from None
    if par.bad([v]) is not None:
        raise ValueError(f"{name} must be in {par.allowed()}, got {value!r}")
    return v


def _check_eps(name: str, value) -> float:
    return _check(name, value, "eps_z")


def _check_theta(name: str, value) -> float:
    return _check(name, value, "theta_z")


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
    fill: float = FILL_HALF

    def __post_init__(self):
        from .validate import real_number

        for name in ("eps_z", "eps_x", "theta_z", "theta_x"):
            real_number(name, getattr(self, name))
        object.__setattr__(self, "eps_z", _check_eps("eps_z", self.eps_z))
        object.__setattr__(self, "eps_x", _check_eps("eps_x", self.eps_x))
        object.__setattr__(self, "theta_z", _check_theta("theta_z", self.theta_z))
        object.__setattr__(self, "theta_x", _check_theta("theta_x", self.theta_x))
        object.__setattr__(self, "fill", _check("fill", self.fill, "fill"))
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

    @property
    def record(self):
        """The parameter record of this protocol (:func:`param_record`, one row): the one
        argument through which kernels take the model."""
        return param_record(self.eps_z, self.eps_x, self.theta_z, self.theta_x, self.fill)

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
