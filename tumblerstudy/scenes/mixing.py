"""Output ``mixing``: intensity of segregation, its time constant and bias (Christov et al. 2015).

Two species split by a plane (``split``: ``x = 0`` or ``z = 0``), seeded on the
invariant surface of bulk radius ``rbar`` (``domain = "surface"``, symmetric case
``eps_z = eps_x`` only) or in the whole filled half-ball (``domain = "volume"``, any
``eps_z, eps_x``; ``rbar`` must be on the grid but is not used), or in the granular bed below
the free surface at any fill fraction (``domain = "bed"``: exact equal-volume cells of the bed,
:mod:`tumblerstudy.dynamics.mixing_bed`; the only domain a study with ``fill != 0.5`` may use).  After every period
the tracers are binned on an exact equal-area (surface: the bowl ``|X| = rbar``
below the layer) or equal-volume partition and the intensity of segregation
``I(n) = var_b c_b / (m (1 - m))`` is computed (``I(0) = 1``); the curve is fitted by
``A exp(-n / tau) + bias``.  Everything -- bins, seeding, the sampling floor and the
fit -- is documented in :mod:`tumblerstudy.dynamics.mixing`; ``docs/mixing.md``
compares the results with the 2015 study.

Knobs
    ``tracers`` (20000), ``bins`` (200: angular cells requested; the layouts round it,
    see ``mixing_bins``), ``periods`` (100), ``layout`` (``"rings"`` | ``"balanced"``),
    ``split`` (``"x"`` | ``"z"``), ``domain`` (``"surface"`` | ``"volume"`` | ``"bed"``),
    ``radial`` (5: equal-volume shells in the volume domain), ``fit_start`` (0),
    ``fit_end`` (0 = ``periods``), ``curve`` (false: ``segregation`` holds the last
    period only; true: every period ``0..periods``), ``seed`` (0, the random seeding).

Variables
    ``segregation`` (dim ``period``), ``segregation_final``, ``segregation_floor``
    (the sampling floor at the last period), ``tau``, ``tau_stderr``, ``bias``,
    ``bias_stderr``, ``mixing_fit_residual`` (rms), ``mixing_fit_status`` (0 ok,
    1 no_decay, 2 fast, 3 slow, 4 failed; tau and bias are NaN for 1 and 4),
    ``mixing_counted`` (tracers binned at the last period), ``mixing_bins`` (cells).

A point that cannot be computed (surface domain with ``eps_z != eps_x``, or
``rbar <= eps``) is stored as failed with a one-line reason.  At a fill other than 1/2 only
``domain = "bed"`` runs (the others are refused at validation, ``Output.fill_refusal``); there a
tracer lost to the corner set is not binned from then on (``mixing_counted`` drops).  Every method: the tracers
run on the driver of the kernel contract with the method's stepper (an ODE method's point
whose integration fails for a tracer is stored as failed).
"""

from __future__ import annotations

import numpy as np

from ..dynamics import mixing as mx
from ..dynamics import mixing_bed as mb
from ..model.closed_form_fill import CORNER, OUTSIDE
from ..protocol import FILL_HALF, param_record
from .base import (Knob, Output, Variable, all_methods, method_cost_factor, register_output,
                   resolve_method)

PARAM_ORDER = ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")


def stored_periods(knobs) -> np.ndarray:
    if knobs["curve"]:
        return np.arange(knobs["periods"] + 1, dtype=np.int64)
    return np.array([knobs["periods"]], dtype=np.int64)


def point(params: dict, knobs: dict, method=None) -> dict:
    """All variables of one grid point (``params``: name -> float; ``method``: the
    ``[method]`` dict, ``None``: exact)."""
    domain = knobs["domain"]
    fill = float(params.get("fill", FILL_HALF))
    why = _fill_refusal(knobs)
    if fill != FILL_HALF and why:
        raise ValueError(f"mixing at fill = {fill:g}: {why}")
    if domain == "bed":
        return _bed_point(params, knobs, method, fill)
    if domain == "surface" and params["eps_z"] != params["eps_x"]:
        raise ValueError(f"mixing domain='surface' needs eps_z == eps_x (invariant surfaces exist "
                         f"only in the symmetric case), got eps_z={params['eps_z']:g}, "
                         f"eps_x={params['eps_x']:g}; use domain='volume'")
    res = mx.segregation_curve(params["eps_z"], params["eps_x"], params["theta_z"],
                               params["theta_x"], params["rbar"], tracers=knobs["tracers"],
                               bins=knobs["bins"], periods=knobs["periods"],
                               layout=knobs["layout"], split=knobs["split"], domain=domain,
                               radial=knobs["radial"], seed=knobs["seed"],
                               method=resolve_method(method, "mixing"))
    bad = np.count_nonzero(res["status"])
    if bad:
        raise RuntimeError(f"mixing: the integration failed for {bad} tracer(s) (step limit or "
                           f"step-size underflow)")
    return _variables(res, knobs, res["layout"].n_cells)


def _fill_refusal(knobs):
    """Why these knobs hold at fill = 1/2 only (``None`` for ``domain = "bed"``)."""
    if knobs["domain"] == "bed":
        return None
    return (f"domain = {knobs['domain']!r} bins the half-full tumbler (the half-ball, or the "
            f"half-full invariant shell); use domain = 'bed' (equal-volume cells below y = ys)")


def _bed_point(params, knobs, method, fill):
    """One grid point in the bed below ``y = ys`` (:mod:`tumblerstudy.dynamics.mixing_bed`)."""
    meth = resolve_method(method, "mixing")
    R = param_record(params["eps_z"], params["eps_x"], params["theta_z"], params["theta_x"], fill)
    meth.check_record(R)
    res = mb.bed_curve(R, meth.kernel, fill=fill, tracers=knobs["tracers"], bins=knobs["bins"],
                       radial=knobs["radial"], periods=knobs["periods"], split=knobs["split"],
                       seed=knobs["seed"])
    st = res["status"]
    bad = np.count_nonzero((st != 0) & ~np.isin(st, (CORNER, OUTSIDE)))
    if bad:
        raise RuntimeError(f"mixing: the integration failed for {bad} tracer(s) (step limit or "
                           f"step-size underflow)")
    return _variables(res, knobs, res["n_cells"])


def _variables(res, knobs, n_cells):
    I = res["I"]
    fit = mx.fit_curve(I, knobs["fit_start"], knobs["fit_end"])
    return {
        "segregation": I[stored_periods(knobs)],
        "segregation_final": np.float64(I[-1]),
        "segregation_floor": np.float64(res["floor"][-1]),
        "tau": np.float64(fit["tau"]),
        "tau_stderr": np.float64(fit["tau_stderr"]),
        "bias": np.float64(fit["bias"]),
        "bias_stderr": np.float64(fit["bias_stderr"]),
        "mixing_fit_residual": np.float64(fit["residual"]),
        "mixing_fit_status": np.int8(fit["status"]),
        "mixing_counted": np.int64(res["count"][-1]),
        "mixing_bins": np.int64(n_cells),
    }


def _compute(params, knobs, method):
    return point(params, knobs, method)


_STATUS_DOC = ", ".join(f"{k} {v}" for k, v in mx.STATUS.items())

MIXING = register_output(Output(
    name="mixing",
    description="Intensity of segregation of two species over the periods, its time constant "
                "tau and asymptote bias (Christov, Lueptow, Ottino & Sturman 2015)",
    depends_on=PARAM_ORDER,
    knobs=(
        Knob("tracers", 20000, int, min=16, max=10_000_000, doc="number of tracers"),
        Knob("bins", 200, int, min=4, max=1_000_000, doc="angular cells requested (rounded)"),
        Knob("periods", 100, int, min=5, max=1_000_000, doc="flow periods"),
        Knob("layout", "rings", str, choices=mx.LAYOUTS, doc="equal-area angular partition"),
        Knob("split", "x", str, choices=mx.SPLITS, doc="species 1 on the side x < 0 or z < 0"),
        Knob("domain", "surface", str, choices=mx.DOMAINS + ("bed",),
             doc="'surface': invariant surface rbar (symmetric case); 'volume': half-ball"),
        Knob("radial", 5, int, min=1, max=1000, doc="equal-volume shells (volume domain)"),
        Knob("fit_start", 0, int, min=0, max=1_000_000, doc="first period of the fit window"),
        Knob("fit_end", 0, int, min=0, max=1_000_000, doc="last period of the fit (0: periods)"),
        Knob("curve", False, bool, doc="store I at every period (else the last period only)"),
        Knob("seed", 0, int, min=0, max=2**32 - 1, doc="seed of the random seeding"),
    ),
    kernel="exact_map",
    methods=all_methods("mixing"),
    method_keys=("dt", "interface", "rtol", "atol", "max_steps"),
    variables=(
        Variable("segregation", "intensity of segregation", "1",
                 "I(n) = var over bins of the species-1 concentration / (m (1 - m)), m its "
                 "mean over bins; 1 when every bin holds one species, the sampling floor when "
                 "perfectly mixed up to sampling (not subtracted)", dims=("period",)),
        Variable("segregation_final", "intensity of segregation after the last period", "1",
                 "I(periods)"),
        Variable("segregation_floor", "sampling floor of the intensity of segregation", "1",
                 "expected I of a randomly labelled (perfectly mixed) state with the bin "
                 "occupations of the last period: (B-1)/B^2 N/(N-1) sum_b 1/n_b"),
        Variable("tau", "mixing time constant", "1",
                 "tau of the least-squares fit I(n) ~ A exp(-n/tau) + bias over the fit "
                 "window, in periods; NaN where mixing_fit_status is no_decay or failed"),
        Variable("tau_stderr", "standard error of tau", "1",
                 "from the fit's Jacobian, assuming independent residuals (a lower bound)"),
        Variable("bias", "asymptotic intensity of segregation", "1",
                 "bias of the fit I(n) ~ A exp(-n/tau) + bias; compare with "
                 "segregation_floor; NaN where mixing_fit_status is no_decay or failed"),
        Variable("bias_stderr", "standard error of bias", "1",
                 "from the fit's Jacobian, assuming independent residuals (a lower bound)"),
        Variable("mixing_fit_residual", "rms residual of the exponential fit", "1",
                 "root-mean-square of I(n) - fit over the window"),
        Variable("mixing_fit_status", "status of the mixing fit", "1",
                 f"{_STATUS_DOC}: no_decay = I drops by less than max(0.02, 3 rms residual); "
                 "fast = tau < 0.5 period (unresolved); slow = tau > window/3 (bias "
                 "extrapolated)", dtype="i1", fill_value=-1,
                 flags={-1: "not_computed", **mx.STATUS}),
        Variable("mixing_counted", "tracers binned at the last period", "1",
                 "surface domain: tracers on the bowl (those in the flowing layer are in "
                 "transit and not counted); volume: all", dtype="i8", fill_value=-1),
        Variable("mixing_bins", "number of bins", "1",
                 "cells of the equal-area / equal-volume partition actually used", dtype="i8",
                 fill_value=-1),
    ),
    extra_dims=lambda knobs: {"period": len(stored_periods(knobs))},
    extra_coords=lambda knobs: {"period": (stored_periods(knobs),
                                           {"long_name": "flow periods applied", "units": "1"})},
    cost=lambda knobs, method: float(knobs["tracers"] * (knobs["periods"] + 1))
    * method_cost_factor(method),
    cost_unit="tracer-periods",
    seconds_per_unit=8e-8,
    compute=_compute,
    # domain = "bed" at any fill (dynamics/mixing_bed.py); "surface" / "volume" refuse f != 1/2
    any_fill=True,
    fill_refusal=_fill_refusal,
    version="2",
))


def summary(ds, by=("rbar", "eps_z", "eps_x"), worst=6) -> str:
    """Text summary of a ``mixing`` archive (used by ``docs/mixing.md``).

    Status counts; per value of each gridded parameter in ``by``: median tau, median
    bias, median floor, the share of points with ``bias < 2 floor`` ("complete") and
    ``tau < 10`` ("fast"), the largest bias; then the ``worst`` points by bias.
    Points without a fit (NaN tau) are counted in the status line only; points where
    the computation failed (e.g. surface domain off the symmetric diagonal) are left out.
    Run as ``python -m tumblerstudy.scenes.mixing ARCHIVE``.
    """
    st = ds["mixing_fit_status"]
    lines = [f"points {int(np.isfinite(st).sum())}: " + ", ".join(
        f"{name} {int((st == code).sum())}" for code, name in mx.STATUS.items())]
    fit = ds[["tau", "bias", "segregation_floor"]].where(np.isfinite(ds["tau"]))
    for d in by:
        if d not in ds["tau"].dims or ds.sizes[d] < 2:
            continue
        for v in ds[d].values:
            s = fit.sel({d: v})
            n = int(np.isfinite(s.tau).sum())
            if n == 0:
                continue
            lines.append(
                f"{d}={v:g}: n={n}, median tau {float(s.tau.median()):.3g}, median bias "
                f"{float(s.bias.median()):.3g}, median floor {float(s.segregation_floor.median()):.3g}, "
                f"bias<2*floor {float((s.bias < 2 * s.segregation_floor).sum()) / n:.2f}, "
                f"tau<10 {float((s.tau < 10).sum()) / n:.2f}, max bias {float(s.bias.max()):.3g}")
    flat = fit.stack(_pt=fit["tau"].dims) if fit["tau"].dims else fit.expand_dims("_pt")
    order = np.argsort(-np.nan_to_num(flat["bias"].values, nan=-np.inf))
    lines.append(f"largest bias (theta in units of pi):")
    for i in order[:worst]:
        if not np.isfinite(flat["bias"].values[i]):
            break
        pt = flat.isel(_pt=i)
        where = ", ".join(f"{p}={float(pt[p]) / np.pi:.3g}" if p.startswith("theta") else
                          f"{p}={float(pt[p]):g}" for p in PARAM_ORDER if p in pt.coords)
        lines.append(f"  {where}: bias {float(pt.bias):.3g}, tau {float(pt.tau):.3g}")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - command line
    import sys

    import tumblerstudy as ts

    for path in sys.argv[1:]:
        print(f"{path}:")
        print(summary(ts.open_archive(path).load()))
