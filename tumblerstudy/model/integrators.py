"""Alternative integrators of the period map for the speed/accuracy trade (issue 5).

Every method advances points with the same protocol interface as :mod:`.exact`
(rotate about z by ``theta_z``, then about x by ``theta_x``; a negative number of
periods applies the inverse map).  Methods:

``exact``
    The piecewise-analytic map of :mod:`.exact` (float64, the reference).
``exact32``
    The exact map in float32 on the same vectorised lanes (:mod:`.exact32`: the
    branch-free formulation of :func:`.exact._advance_rb` with float32 polynomial
    ``atan2``/``sincos``), float32 state *and* arithmetic (every constant and
    intermediate is float32; ``tests/test_integrators.py`` checks the LLVM IR for
    ``double``).  Half the memory and ~2x the speed of ``exact``; error ~2e-7 per period
    (to ~1e-6 on the wall and the free surface, thanks to :data:`WALL_SNAP32`; up to
    ~1e-5 near the poles and the wall/free-surface corners, where the map itself is
    ill-conditioned).  Results are float32 arrays, rounded into the half-ball (see
    :func:`_into_domain32`).
``rk4``
    Classical fourth-order Runge--Kutta on the velocity field (Eq. vel_z and its
    x-axis twin) with fixed step ``dt``; the last step of each rotation is shortened
    so that the rotation lasts exactly ``theta``.  ``interface="step"`` evaluates the
    piecewise field pointwise and steps blindly across the bulk/layer interface
    (the field jumps there, so the method drops to first order);
    ``interface="locate"`` integrates each region with its own smooth field,
    finds the crossing of ``g = y + delta(x) = 0`` inside the step by an Illinois
    (safeguarded regula falsi) search on re-stepped RK4 sub-steps, stops on the
    interface and continues with the other region's field (fourth order kept).
``dopri5``
    Adaptive Dormand--Prince 5(4) (Hairer, Norsett & Wanner's DOPRI5 tableau and
    step-size controller) with ``rtol``, ``atol``, the same interface location,
    and ``max_steps`` trial steps per rotation; points that exhaust it, or whose step
    size underflows, are *flagged* (status 1 or 2) and frozen where they were.

Stiffness.  In the flowing layer the shear rate is ``1/eps^2`` but the layer is only
``eps`` deep, so velocities are ``O(1/eps)``; in the coordinates ``(x, (y+delta)/eps)``
the layer flow is a rigid rotation at rate ``1/eps`` (every streamline spends ``eps*pi``
in the layer).  The linearisation at the stagnation point has eigenvalues
``+-i/eps``.  An explicit step therefore needs ``dt = O(eps)`` -- not ``O(eps^2)`` --
to be stable and accurate: ``rk4`` *refuses* (``StiffnessError``, a ``ValueError``)
``dt > RK4_DT_PER_EPS * min(eps)`` (``RK4_DT_PER_EPS = 0.5``: at least ``2 pi`` steps
per layer transit, inside RK4's stability interval ``|h lambda| < 2.83``).
``dopri5`` adapts its step and reports non-convergence instead of refusing.
(The wall is a second, spatial, stiffness: ``d(dy/dt)/dy = x/delta`` grows without
bound as ``delta -> 0`` near ``|x| -> L``; fixed steps lose accuracy on streamlines
grazing the corners, adaptive steps shrink there.)

Domain.  The free surface ``y = 0`` (the layer streamline ``A = L``) and the wall
(the bulk circle of radius ``L``) are invariant sets of the exact flow, so a
discrete step can cross them only by its truncation error.  After every step the
ODE methods project the point back (``y -> min(y, 0)``, then ``(a, y)`` scaled onto
the circle of radius ``L`` if outside): this is the only clamp, it moves a point by
at most that step's local error, and it is what keeps every returned point in the
half-ball.  The corner ``(a, y) = (-L, 0)``, where the wall streamline enters the free
surface, is the one non-Lipschitz point of the field (``delta`` has infinite slope):
the layer field vanishes there and the bulk field points out of the domain, so the
ODE solution is not unique.  The integrators detect the resulting zero-progress
region ping-pong and leave the corner with one blind (pointwise-field) step; on
the ``A = L`` streamline they are therefore only low-order accurate.

Use from an output's kernel
---------------------------
``get_method(name, **settings)`` returns a :class:`Method`.  Chunk-level:
``m.iterate(pts, eps_z, eps_x, theta_z, theta_x, n)`` / ``m.iterate_record(pts, R, n)``
(float64 ``(n, 3)`` in, the method's dtype out; :class:`NonConvergenceError` if any point
was flagged, or ``(out, status)`` from ``iterate_record``).  Inside a numba kernel: the
stepper contract (:mod:`.stepper`, :mod:`.driver`, ``docs/contract.md``) with ``m.kernel``,
the method as a record whose type selects the stepper -- every tracer output runs on it.
The scalar entry points remain: ``generic_period_map(x, y, z, eps_z, eps_x, theta_z,
theta_x, m.params)`` (any method, returns ``(x, y, z, status)``) and ``m.period_map`` (a
scalar njit function with exactly :func:`.exact.period_map`'s signature).

Caching: numba's on-disk cache keys a function on its own source file only;
:mod:`.cache_guard` drops the package's caches whenever any kernel source changes, so no
manual step is needed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from ..method_names import METHOD_KINDS
from ..protocol import EPS_X, EPS_Z, FILL, FILL_HALF, THETA_X, THETA_Z, YS, param_record
from . import driver, exact
from .geometry import _into_domain32, _round32_positions  # noqa: F401  (re-exported)
from .stepper import (ClosedForm, ClosedForm32, ClosedFormFast, ClosedFormFast32, RungeKutta,
                      for_record, lane_dtype)

_JIT = dict(cache=True, nogil=True, error_model="numpy")

# method codes and status codes (defined with the kernels in .ode)
from .ode import (DOPRI5, EXACT, EXACT32, MAX_STEPS, OK, RK4,  # noqa: E402,F401
                  STATUS_TEXT, STEP_UNDERFLOW)

#: rk4 refuses ``dt > RK4_DT_PER_EPS * eps`` (see the module docstring).
RK4_DT_PER_EPS = 0.5


class StiffnessError(ValueError):
    """A fixed-step method was asked for a step too large for the flowing layer."""


class NonConvergenceError(RuntimeError):
    """An adaptive method could not finish some points (they are flagged, not NaN)."""

    def __init__(self, msg, out=None, status=None):
        super().__init__(msg)
        self.out = out
        self.status = status


# exact32: the float32 lanes of .exact32 (same bits in scalar and lane form)
from .exact32 import (F0, F1, F2, FH, FPI, WALL_SNAP32, advance32,  # noqa: E402,F401
                      inverse_period_map32, period_map32)


# ODE kernels and generic_period_map live in .ode (re-exported: integrators.X keeps working)
from .ode import (_BAD_TOL, _crossed, _depth, _field, _gfun, _locate,  # noqa: E402,F401
                  _outside, _project, _trial, rk_step, generic_period_map,
                  ode_advance, ode_inverse_period_map, ode_period_map,
                  ode_single_axis_kernel)


# ===========================================================================
# registry
# ===========================================================================
_INTERFACE = {"locate": True, "step": False}


def _num(method, name, value, lo, hi, lo_open=True, integer=False):
    try:
        v = int(value) if integer else float(value)
        if integer and v != value:
            raise ValueError
    except (TypeError, ValueError):
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{method}: setting {name!r} must be {kind}, got {value!r}") from None
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        br = "(" if lo_open else "["
        raise ValueError(f"{method}: setting {name!r} must be in {br}{lo:g}, {hi:g}], got {value!r}")
    return v


def _interface(method, value):
    if value not in _INTERFACE:
        raise ValueError(f"{method}: setting 'interface' must be one of {sorted(_INTERFACE)}, "
                         f"got {value!r}")
    return value


@dataclass(frozen=True)
class MethodEntry:
    """One integration method as data: everything an output or the engine needs of it.

    ``settings``: ``{setting: (default, validator)}``; ``code``: the integer of
    :func:`generic_period_map`; ``lane_dtype``: the dtype of the vectorised lane kernels
    (:mod:`.lanes`) that run it, or ``None`` (one tracer at a time through
    :func:`generic_period_map`, with a status per tracer); ``cost_factor(settings)``: CPU
    time of one tracer-period relative to the ``exact`` lanes (sizes dask tasks and
    ``tumblerstudy plan``; measured at eps = 0.15, theta = pi, ``benchmarks/TRADEOFF.md``);
    ``round_positions``: applied to stored positions (``exact32``: into the half-ball);
    ``kernel(method)``: the method as the stepper's record (:mod:`.stepper`), whose type
    selects the stepper (default: :class:`~.stepper.RungeKutta` with the method's settings);
    ``accurate``: ``{parameter: (lo, hi)}``, the range where the method is accurate (a
    study outside it is refused); ``accuracy``: the measurement behind it, for the message.
    ``refuses``: ``{output name: one-line reason}`` -- the outputs that cannot run this method,
    and why (:meth:`Method.refusal`; every other output runs it on the driver).
    """

    name: str
    description: str
    settings: dict
    code: int
    lane_dtype: object = None
    cost_factor: object = None
    round_positions: object = None
    kernel: object = None
    accurate: dict = field(default_factory=dict)
    accuracy: str = ""
    refuses: dict = field(default_factory=dict)


def _cost_one(settings):
    return 1.0


def _rk_kernel(m):
    s = m.settings
    return RungeKutta(m.code, float(s.get("dt", 0.0)), float(s.get("rtol", 0.0)),
                      float(s.get("atol", 0.0)), bool(_INTERFACE[s.get("interface", "locate")]),
                      int(s.get("max_steps", 0)))


def _exact_only(name, **more):
    """``refuses`` of a method other than ``exact``: the outputs whose search runs on the
    closed form's fixed points only (their criteria loops are on the driver, their point
    searches are not), plus ``more``."""
    return {"islands": f"{name}: islands finds elliptic points and island edges on the exact "
                       f"map only; use method exact",
            "connections": f"{name}: connections grows manifolds of the exact map's hyperbolic "
                           f"points only; use method exact",
            "homoclinic_critical": f"{name}: homoclinic_critical bisects on the connections "
                                   f"output, which runs the exact map only; use method exact",
            **more}


METHODS = {e.name: e for e in (
    MethodEntry("exact", "piecewise-analytic map, float64 (reference)", {}, EXACT,
                lane_dtype=np.float64, cost_factor=_cost_one, kernel=lambda m: ClosedForm(EXACT)),
    MethodEntry("exact32", "piecewise-analytic map, float32 state and arithmetic", {}, EXACT32,
                lane_dtype=np.float32, cost_factor=lambda s: 0.4,
                round_positions=_round32_positions, kernel=lambda m: ClosedForm32(EXACT32),
                # float32 phase theta: max |exact32 - exact| after one period (200 tracers,
                # eps = (0.15, 0.2), theta_x = theta_z / 2): 1.3e-6 at pi, 1.0e-5 at 10,
                # 4.7e-5 at 30, 8.4e-4 at 100, 9.5e-2 at 1e3, 1.1 at 1e4, 1.7 at 1e6
                accurate={"theta_z": (-30.0, 30.0), "theta_x": (-30.0, 30.0)},
                accuracy="its float32 phase gives |exact32 - exact| after one period of 4.7e-5 "
                         "at |theta| = 30, 8.4e-4 at 100, 9.5e-2 at 1e3",
                refuses=_exact_only("exact32", lyapunov="exact32: lyapunov's tangent stencil "
                                    "h <= 1e-3 is not resolved by float32 lanes (ulp 6e-8 at "
                                    "|X| ~ 0.5); use exact or rk4")),
    # exact_fast / exact32_fast: the same closed form with FMA contraction and reciprocals
    # (stepper._FAST); the lanes' last bits depend on the CPU (FMA or not): never in a gallery
    # or findings check (docs/reproducibility.md).  The scalar period_map / generic_period_map
    # (code EXACT, EXACT32) are exact's; only the lanes (driver, outputs) are fast.
    MethodEntry("exact_fast", "piecewise-analytic map, float64, FMA + reciprocals "
                "(CPU-dependent last bits)", {}, EXACT,
                lane_dtype=np.float64, cost_factor=lambda s: 0.7,
                kernel=lambda m: ClosedFormFast(EXACT),
                refuses=_exact_only("exact_fast")),
    MethodEntry("exact32_fast", "piecewise-analytic map, float32, FMA + reciprocals "
                "(CPU-dependent last bits)", {}, EXACT32,
                lane_dtype=np.float32, cost_factor=lambda s: 0.3,
                round_positions=_round32_positions, kernel=lambda m: ClosedFormFast32(EXACT32),
                accurate={"theta_z": (-30.0, 30.0), "theta_x": (-30.0, 30.0)},
                accuracy="its float32 phase, as exact32's",
                refuses=_exact_only("exact32_fast", lyapunov="exact32_fast: lyapunov's tangent "
                                    "stencil is not resolved by float32 lanes; use exact or rk4")),
    # TRADEOFF.md (CPU per tracer-period over exact's 0.05 us): dt = 1e-2, 3e-3, 1e-3 ->
    # 18, 55, 159 us, i.e. ~3.6/dt; interface = "step" costs the same to within 20 %
    MethodEntry("rk4", "classical RK4 of Eq. vel_z, fixed step dt",
                {"dt": (1e-3, lambda v: _num("rk4", "dt", v, 0.0, 1.0)),
                 "interface": ("locate", lambda v: _interface("rk4", v))}, RK4,
                cost_factor=lambda s: 3.6 / s["dt"], kernel=_rk_kernel,
                refuses=_exact_only("rk4")),
    # rtol = 1e-4, 1e-6, 1e-8, 1e-10 -> 6.9, 10.1, 19.1, 41 us: ~140 (1e-4/rtol)^0.13
    MethodEntry("dopri5", "adaptive Dormand-Prince 5(4) of Eq. vel_z",
                {"rtol": (1e-8, lambda v: _num("dopri5", "rtol", v, 1e-14, 0.1, lo_open=False)),
                 "atol": (1e-10, lambda v: _num("dopri5", "atol", v, 1e-16, 0.1, lo_open=False)),
                 "max_steps": (1_000_000,
                               lambda v: int(_num("dopri5", "max_steps", v, 1, 1e12,
                                                  lo_open=False, integer=True))),
                 "interface": ("locate", lambda v: _interface("dopri5", v))}, DOPRI5,
                cost_factor=lambda s: 140.0 * (1e-4 / s["rtol"]) ** 0.13, kernel=_rk_kernel,
                refuses=_exact_only("dopri5", lyapunov="dopri5: its step-size control makes the "
                                    "period map rough at the scale of rtol, which lyapunov's "
                                    "stencil h reads as stretching; use exact or rk4")),
)}
# what code without Numba knows of this registry (tumblerstudy/method_names.py) must be true
assert tuple(METHODS) == METHOD_KINDS, (tuple(METHODS), METHOD_KINDS)
assert not METHODS["exact"].settings and not METHODS["exact"].accurate
assert METHODS["exact"].cost_factor({}) == 1.0
#: name -> (description, {setting: (default, validator)}) (derived from :data:`METHODS`)
_SETTINGS = {k: (e.description, e.settings) for k, e in METHODS.items()}
_CODES = {k: e.code for k, e in METHODS.items()}


def available_methods():
    """``{name: description}`` of the registered methods."""
    return {k: v[0] for k, v in _SETTINGS.items()}


def method_settings(name):
    """``{setting: default}`` of method ``name``."""
    return {k: v[0] for k, v in _SETTINGS[_check_name(name)][1].items()}


def _check_name(name):
    if name not in _SETTINGS:
        raise ValueError(f"unknown method {name!r}; available methods: "
                         + ", ".join(f"{k} ({v[0]})" for k, v in _SETTINGS.items()))
    return name


@dataclass(frozen=True)
class Method:
    """A validated integration method (from :func:`get_method`)."""

    name: str
    settings: dict = field(default_factory=dict)

    @property
    def entry(self) -> MethodEntry:
        return METHODS[self.name]

    @property
    def code(self):
        return _CODES[self.name]

    @property
    def lane_dtype(self):
        """dtype of the vectorised lane kernels that run this method, or ``None``."""
        return self.entry.lane_dtype

    @property
    def cost_factor(self) -> float:
        """CPU time per tracer-period relative to the ``exact`` lanes (task sizing)."""
        return float(self.entry.cost_factor(self.settings))

    def round_positions(self, out):
        """Apply the method's rounding to stored float64 positions ``(..., 3)``, in place."""
        if self.entry.round_positions is not None:
            self.entry.round_positions(out)

    @property
    def dtype(self):
        return self.entry.lane_dtype if self.entry.lane_dtype is not None else np.float64

    @property
    def params(self):
        """Plain tuple for :func:`generic_period_map` (usable as a numba kernel argument)."""
        s = self.settings
        return (self.code, float(s.get("dt", 0.0)), float(s.get("rtol", 0.0)),
                float(s.get("atol", 0.0)), bool(_INTERFACE[s.get("interface", "locate")]),
                int(s.get("max_steps", 0)))

    @property
    def period_map(self):
        """Scalar njit ``(x, y, z, eps_z, eps_x, theta_z, theta_x) -> (x, y, z)``.

        Exact methods return the module-level cached function (``exact32``'s takes and
        returns float32 scalars: pass ``np.float32`` arguments); ODE methods a small
        closure over :func:`ode_period_map` (compiled on first use, not cached on
        disk; failures are not reported through it -- use :func:`generic_period_map`
        where status matters).
        """
        if self.name == "exact":
            return exact.period_map
        if self.name == "exact32":
            return period_map32
        return _closure(self.params)

    def check(self, eps_z, eps_x, theta_z=1.0, theta_x=1.0):
        """Raise :class:`StiffnessError` if the settings cannot serve these parameters."""
        if self.name != "rk4":
            return
        dt = self.settings["dt"]
        for nm, eps, th in (("eps_z", eps_z, theta_z), ("eps_x", eps_x, theta_x)):
            lim = RK4_DT_PER_EPS * eps
            if th != 0.0 and dt > lim:
                raise StiffnessError(
                    f"rk4: dt={dt:g} is too large for {nm}={eps:g}: the flowing layer turns at "
                    f"rate 1/eps (every streamline crosses it in time eps*pi), so fixed-step RK4 "
                    f"needs dt <= {RK4_DT_PER_EPS:g}*eps = {lim:g}; use a smaller dt, "
                    f"method='dopri5' (adaptive) or method='exact'")

    @property
    def kernel(self):
        """The method as the stepper's record (:mod:`.stepper`): its *type* selects the
        stepper at compile time, its fields are the settings (a numba kernel argument)."""
        return self.entry.kernel(self)

    def kernel_for(self, R):
        """:attr:`kernel` for the parameter record ``R`` (:func:`.stepper.for_record`): the
        half-full type where every row is half full, so a kernel compiles no fill lanes."""
        return for_record(self.kernel, R)

    def refusal(self, output):
        """The registry's one-line reason why ``output`` (a name) cannot run this method, or
        ``None`` (it runs)."""
        return self.entry.refuses.get(output)

    def check_record(self, R):
        """:meth:`check` for every row of the parameter record ``R``."""
        for row in np.atleast_2d(R):
            self.check(row[EPS_Z], row[EPS_X], row[THETA_Z], row[THETA_X])
            if row[FILL] != FILL_HALF and not isinstance(self.kernel, (ClosedForm, ClosedForm32)):
                raise ValueError(f"{self.name}: fill = {row[FILL]:g} is not modelled by its ODE field "
                                 f"(half full only, fill = 0.5); use method 'exact' or 'exact32'")

    def _run(self, kern, pts, R, n, shape):
        self.check_record(R)
        pts = np.ascontiguousarray(pts, dtype=np.float64)
        k = self.kernel_for(R)
        out = np.empty(shape, dtype=lane_dtype(k))
        status = np.zeros(pts.shape[0], dtype=np.int8)
        kern(k, R, np.zeros(pts.shape[0], np.int64), pts, int(n), out, status)
        if lane_dtype(k) == np.float32:                   # exact32, exact32_fast
            _into_domain32(out.reshape(-1, 3), np.float32(np.max(np.atleast_2d(R)[:, YS])))
        return out, status

    def iterate_record(self, pts, R, n, parallel=False):
        """``(Phi^n(pts), status)`` for the protocol of the one-row parameter record ``R``
        (:func:`tumblerstudy.protocol.param_record`), on the driver (:mod:`.driver`)."""
        kern = driver.iterate_records_parallel if parallel else driver.iterate_records
        return self._run(kern, pts, R, n, (np.shape(pts)[0], 3))

    def orbit_record(self, pts, R, n):
        """``(positions after 0..|n| periods (npts, |n|+1, 3), status)`` (as :meth:`iterate_record`)."""
        return self._run(driver.orbit_records, pts, R, n, (np.shape(pts)[0], abs(n) + 1, 3))

    def iterate_status(self, pts, eps_z, eps_x, theta_z, theta_x, n, parallel=False):
        """``(Phi^n(pts), status)``; ``pts`` float64 ``(n, 3)`` already validated."""
        return self.iterate_record(pts, param_record(eps_z, eps_x, theta_z, theta_x), n, parallel)

    def iterate(self, pts, eps_z, eps_x, theta_z, theta_x, n, parallel=False):
        """``Phi^n(pts)``; raises :class:`NonConvergenceError` if any point is flagged."""
        out, status = self.iterate_status(pts, eps_z, eps_x, theta_z, theta_x, n, parallel)
        _raise_failed(self, out, status)
        return out

    def orbit(self, pts, eps_z, eps_x, theta_z, theta_x, n):
        """Positions after ``0..|n|`` periods, ``(npts, |n|+1, 3)``."""
        out, status = self.orbit_record(pts, param_record(eps_z, eps_x, theta_z, theta_x), n)
        _raise_failed(self, out, status)
        return out

    def __hash__(self):
        return hash((self.name, tuple(sorted(self.settings.items()))))

    def __repr__(self):
        s = ", ".join(f"{k}={v!r}" for k, v in self.settings.items())
        return f"Method({self.name!r}{', ' if s else ''}{s})"


def _raise_failed(m, out, status):
    bad = np.flatnonzero(status)
    if bad.size:
        from .closed_form_fill import CORNER, OUTSIDE
        from .closed_form_fill import STATUS_TEXT as FILL_TEXT

        text = {**STATUS_TEXT, **FILL_TEXT}
        kinds = ", ".join(f"{np.count_nonzero(status == c)} {text[c]}"
                          for c in (MAX_STEPS, STEP_UNDERFLOW, CORNER, OUTSIDE) if np.any(status == c))
        raise NonConvergenceError(
            f"{m!r} did not converge for {bad.size} of {status.size} points ({kinds}); "
            f"first: #{bad[0]}. " + ("Raise max_steps or loosen rtol/atol, or use method='exact'. "
                                     if np.any((status > 0) & (status < CORNER)) else
                                     "The model has no closed streamline there "
                                     "(docs/fill_fraction.md, section 1.3). ") +
            "The partial result and per-point status are attached as .out/.status.",
            out=out, status=status)


_closures = {}


def _closure(params):
    if params not in _closures:
        c, dt, rtol, atol, loc, ms = params

        @numba.njit(nogil=True, error_model="numpy")
        def pm(x, y, z, eps_z, eps_x, theta_z, theta_x):
            x, y, z, _ = ode_period_map(x, y, z, eps_z, eps_x, theta_z, theta_x, c, dt, rtol,
                                        atol, loc, ms)
            return x, y, z

        _closures[params] = pm
    return _closures[params]


def get_method(name="exact", **settings):
    """Validated :class:`Method` ``name`` with ``settings`` (defaults filled in).

    Unknown names list the available methods; unknown or out-of-range settings name
    the setting and its allowed values.
    """
    if isinstance(name, Method):
        if settings:
            raise ValueError("pass settings either in the Method or as keywords, not both")
        return name
    _check_name(name)
    spec = _SETTINGS[name][1]
    unknown = sorted(set(settings) - set(spec))
    if unknown:
        allowed = ", ".join(spec) if spec else "none"
        raise ValueError(f"{name}: unknown setting(s) {', '.join(map(repr, unknown))}; "
                         f"allowed: {allowed}")
    vals = {k: (chk(settings[k]) if k in settings else default) for k, (default, chk) in spec.items()}
    return Method(name, vals)
