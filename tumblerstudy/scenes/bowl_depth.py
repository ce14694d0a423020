"""Output ``bowl_depth``: depth of the period-one bowls on the column x = z = 0 (paper §4.4).

Numerics (independent of the closed form)
----------------------------------------
On the column ``x = z = 0`` a bulk point at depth ``d`` (``y = -d``, ``eps <= d <= 1``)
lies on the z-streamline of label ``A^2 = (d^2 - eps^2)/(1 - eps^2)``; its period
(Eq. period, Appendix A.4) is evaluated with the exact kernel
:func:`tumblerstudy.model.exact.streamline_state` and increases monotonically from
``eps*pi`` (the stagnation point, ``d = eps``) to ``(1 + eps)*pi`` (the wall, ``d = 1``).
The numeric bowl depth is the root of ``T(d) = theta`` found by bisection on
``[eps, 1]`` (to the last bit); the x-rotation bowl is the same with
``(eps_x, theta_x)`` (the column is symmetric under the formal exchange x <-> z).

A bulk point returns to itself after a rotation ``theta`` iff ``theta`` is a whole
number ``k`` of its periods, so the depths where ``T = theta/k`` for ``k = 2..kmax``
are also period-one bowls of the single-axis rotation.  The paper constructs only
``k = 1``; the resonant depths are reported on the ``resonance`` dimension.

Where no streamline has the required period (``theta/k`` outside
``[eps*pi, (1 + eps)*pi]``, e.g. every ``theta < eps*pi`` and, for ``k = 1``,
``theta > (1 + eps)*pi``) the numeric depth is NaN.  The analytic value
``sqrt(c(eps, theta))`` (Eq. c_bowls) is defined for every ``theta`` and is kept,
so the comparison shows where it describes no period-one point.

``theta = 0`` makes every point fixed (the rotation is the identity): no bowl, NaN.

Endpoint snapping: a target period within ``8 ulp`` (relative) of ``eps*pi`` or
``(1 + eps)*pi`` is taken to be at the end point (``d = eps`` or ``d = 1``), so that
``theta = eps*pi`` and ``theta = (1 + eps)*pi`` written in floating point are not lost to
rounding of the two expressions.

Methods: every ``[method] kind`` is accepted and none enters: the bowls are defined by
the streamline periods of the exact flow (no trajectory is integrated), so a study may
combine ``bowl_depth`` with outputs that honour an integrator, and gets the same values
as with ``kind = "exact"``.

Variables depend only on ``(eps_z, theta_z)`` (``*_z``) or ``(eps_x, theta_x)``
(``*_x``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..model.exact import streamline_state

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_SNAP = 8.0 * np.finfo(float).eps


@numba.njit(**_JIT)
def column_period(d, eps):
    """Exact z-streamline period of the bulk point ``(0, -d, 0)`` (Eq. period)."""
    return streamline_state(0.0, -d, 0.0, eps)[4]


@numba.njit(**_JIT)
def column_depth(eps, target):
    """Depth ``d`` in ``[eps, 1]`` of the column point whose period is ``target``; NaN if none.

    Bisection on the monotone exact period; terminates when the bracket can no longer
    be halved in floating point.
    """
    if not (target > 0.0) or not (eps > 0.0) or not (eps < 1.0):
        return math.nan
    lo = eps
    hi = 1.0
    flo = column_period(lo, eps) - target
    fhi = column_period(hi, eps) - target
    tol = 8.0 * 2.220446049250313e-16 * max(1.0, abs(target))
    if abs(flo) <= tol:
        return lo
    if abs(fhi) <= tol:
        return hi
    if flo > 0.0 or fhi < 0.0:
        return math.nan
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        fm = column_period(mid, eps) - target
        if fm == 0.0:
            return mid
        if fm < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@numba.njit(**_JIT)
def _depths_kernel(eps, theta, kmax, out):
    """``out[i, k-1]``: depth where the period is ``theta[i]/k``, ``k = 1..kmax``."""
    for i in range(eps.shape[0]):
        for k in range(1, kmax + 1):
            out[i, k - 1] = column_depth(eps[i], theta[i] / k)


def numeric_bowl_depths(eps, theta, kmax=1):
    """Numeric depths for ``k = 1..kmax``: array of shape ``broadcast(eps, theta).shape + (kmax,)``."""
    eps_b, theta_b = np.broadcast_arrays(np.asarray(eps, float), np.asarray(theta, float))
    shape = eps_b.shape
    e = np.ascontiguousarray(eps_b.ravel())
    t = np.ascontiguousarray(theta_b.ravel())
    out = np.empty((e.size, int(kmax)))
    _depths_kernel(e, t, int(kmax), out)
    return out.reshape(shape + (int(kmax),))


def numeric_bowl_depth(eps, theta):
    """Numeric ``k = 1`` bowl depth (NaN where no streamline has period ``theta``)."""
    return numeric_bowl_depths(eps, theta, 1)[..., 0]


# --------------------------------------------------------------------------- output

from .base import Knob, Output, Variable, all_methods, register_output  # noqa: E402

_Z = ("eps_z", "theta_z")
_X = ("eps_x", "theta_x")


def _resonance_coords(knobs):
    return {"resonance": (np.arange(2, knobs["kmax"] + 1),
                          {"long_name": "resonance order k (period theta/k)", "units": "1"})}


def _compute_chunk(params, knobs, method):
    from .. import analytic

    kmax = int(knobs["kmax"])
    out = {}
    for ax, (pe, pt) in (("z", _Z), ("x", _X)):
        eps = np.asarray(params[pe], float)
        theta = np.asarray(params[pt], float)
        d = numeric_bowl_depths(eps, theta, kmax)          # (m, kmax)
        with np.errstate(invalid="ignore"):
            c_an = np.asarray(analytic.bowl_depth(eps, theta), float)
            # sqrt(c(eps, theta/k)) where theta/k is a valid bowl angle (the same as
            # analytic.resonant_bowl_depths, evaluated per k)
            res_an = np.stack(
                [np.where(np.asarray(analytic.bowl_valid(eps, theta / k), bool),
                          np.asarray(analytic.bowl_depth(eps, theta / k), float), np.nan)
                 for k in range(1, kmax + 1)], axis=-1)
            valid = np.asarray(analytic.bowl_valid(eps, theta), bool)
        d1 = d[:, 0]
        T = np.array([column_period(di, ei) if np.isfinite(di) else np.nan
                      for di, ei in zip(d1, eps)])
        out[f"bowl_depth_{ax}"] = d1
        out[f"bowl_depth_{ax}_analytic"] = c_an.reshape(d1.shape)
        out[f"bowl_depth_{ax}_below_layer"] = d1 - eps
        out[f"bowl_depth_{ax}_below_layer_analytic"] = np.asarray(
            analytic.bowl_depth_below_layer(eps, theta), float).reshape(d1.shape)
        out[f"bowl_depth_{ax}_resonant"] = d[:, 1:]
        out[f"bowl_depth_{ax}_resonant_analytic"] = res_an.reshape(d.shape)[:, 1:]
        out[f"bowl_depth_{ax}_period_residual"] = np.abs(T - theta)
        out[f"bowl_{ax}_analytic_valid"] = valid.reshape(d1.shape).astype(np.int8)
    return out


def _vars():
    vs = []
    for ax, deps in (("z", _Z), ("x", _X)):
        e, t = deps
        vs += [
            Variable(f"bowl_depth_{ax}", f"numeric depth of the {ax}-rotation period-one bowl", "1",
                     f"depth d (y = -d) on the column x = z = 0 of the bulk point whose exact "
                     f"{ax}-streamline period equals {t} (bisection on Eq. period); NaN where no "
                     f"streamline has that period ({t} outside [{e}*pi, (1+{e})*pi])",
                     depends_on=deps),
            Variable(f"bowl_depth_{ax}_analytic", f"analytic depth sqrt(c) of the {ax} bowl", "1",
                     f"sqrt(c({e}, {t})), Eq. c_bowls (section 4.4); defined for every angle, "
                     f"describes period-one points only where bowl_{ax}_analytic_valid = 1",
                     depends_on=deps),
            Variable(f"bowl_depth_{ax}_below_layer", f"numeric depth of the {ax} bowl below the layer",
                     "1", f"bowl_depth_{ax} - {e} (the layer's deepest point is (0, -{e}, 0))",
                     depends_on=deps),
            Variable(f"bowl_depth_{ax}_below_layer_analytic",
                     f"analytic {ax} bowl depth below the layer", "1",
                     "Fig. bowl_depths(b)", depends_on=deps),
            Variable(f"bowl_depth_{ax}_resonant", f"numeric depths of the resonant {ax} bowls", "1",
                     f"depth on x = z = 0 of the bulk point whose {ax}-streamline period is {t}/k "
                     f"(it returns after k circuits, so the rotation fixes it); not in the paper; "
                     f"NaN where no streamline has that period",
                     dims=("resonance",), depends_on=deps),
            Variable(f"bowl_depth_{ax}_resonant_analytic",
                     f"sqrt(c(eps, theta/k)) of the resonant {ax} bowls", "1",
                     "Eq. c_bowls at theta/k, NaN where theta/k is outside the period range "
                     "(tumblerstudy.analytic.resonant_bowl_depths); an extension, not in the paper",
                     dims=("resonance",), depends_on=deps),
            Variable(f"bowl_depth_{ax}_period_residual",
                     f"|T(bowl_depth_{ax}) - {t}| of the numeric root", "radian",
                     "error estimate: exact period at the numeric depth minus the target",
                     depends_on=deps),
            Variable(f"bowl_{ax}_analytic_valid", f"1 where the {ax} bowl formula is valid", "1",
                     f"{e}*pi <= {t} <= (1+{e})*pi (tumblerstudy.analytic.bowl_valid)",
                     depends_on=deps, dtype="i1", flags={0: "not_valid", 1: "valid"}),
        ]
    return tuple(vs)


BOWL_DEPTH = register_output(Output(
    name="bowl_depth",
    description="Depth of the period-one bowls of each rotation on the column x = z = 0 "
                "(paper section 4.4, Fig. bowl_depths), numeric and analytic (exact streamline "
                "periods whatever the study's [method]: the method does not enter).",
    depends_on=("eps_z", "eps_x", "theta_z", "theta_x"),
    knobs=(Knob("kmax", 6, int, min=2, max=64,
                doc="largest resonance order k (depths where the period is theta/k, k = 2..kmax)"),),
    kernel="exact_period",
    methods=all_methods(),  # the method does not enter; accepted so studies can mix outputs
    variables=_vars(),
    extra_dims=lambda knobs: {"resonance": knobs["kmax"] - 1},
    extra_coords=_resonance_coords,
    cost=lambda knobs, method: float(2 * knobs["kmax"]),
    cost_unit="root searches",
    seconds_per_unit=2e-5,
    compute_chunk=_compute_chunk,
    version="1",
))
