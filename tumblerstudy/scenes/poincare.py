"""Output ``poincare``: tracer positions once per flow period (paper §4.3, Figs. psecs_wns, psecs_dsnbf).

Seeds
    * ``seeding = "transect"`` (default, the paper's): ``tracers`` points on the
      transect ``z = -x`` of the shell ``|X| = rbar``, strictly in the bulk of *both*
      rotations -- the seeds of :mod:`tumblerstudy.scenes.escape` (same function), so a
      ``poincare`` and an ``escape_rate`` output of one study follow the same tracers.
    * ``seeding = "uniform"``: area-uniform over the bulk cap of the shell (as in
      ``escape_rate``).
    * ``seeding = "points"``: the knob ``points``, a list of ``[x, y, z]`` triples in
      the filled half-ball (``tracers`` is then ignored; ``rbar`` must still be on the
      grid, as for every output depending on it, but is not used).

Fill
    At a fill other than 1/2 the shell seeds lie below the free surface
    (:func:`tumblerstudy.dynamics.seeds.seed_row`), the bulk radius is the fill's
    (generalised Eq. r_final), and a tracer lost to the corner set (fill < 1/2) is NaN from the
    period it was lost in (not a failure).

Stored periods
    The map is applied ``periods`` times; the positions after ``n`` periods are stored
    for ``n = first, first + every, first + 2 every, ... <= periods`` (``n = 0`` is the
    seed).  ``periods = 500`` stores all 501 positions; ``every = 10`` every 10th.  Only
    the stored periods are kept in memory.

Variables (dims ``tracer``, ``period``, ``coord``)
    ``poincare_position``: ``(x, y, z)`` after ``n`` periods;
    ``poincare_bulk_radius``: the bulk-radius action of the z-streamline through the
    point (``|X|`` in the bulk, else ``sqrt(1 - (1 - eps_z^2) D)``), the quantity
    plotted in Fig. escape_rates and used by ``escape_rate``.

Methods
    Every method runs the one loop :func:`poincare_run`: the driver of
    :mod:`tumblerstudy.model.driver` with this module's accumulator (:data:`Poincare`; the
    bulk radius from the next period's streamline state), the method selected by the type of
    its stepper record, with the study's method settings (``dt``, ``interface``, ``rtol``,
    ``atol``, ``max_steps``); positions equal :meth:`Method.orbit
    <tumblerstudy.model.integrators.Method.orbit>`'s (for ``exact32`` the stored positions are
    rounded into the half-ball the same way, and the radii are those of the rounded points;
    for the ODE methods the radii are computed from the stored points).  A grid
    point whose settings are unfit (rk4's ``dt`` too large for the layer:
    ``StiffnessError``) or where some tracer's integration fails (dopri5 ``max_steps``
    exhausted or step-size underflow: ``NonConvergenceError``) is stored as failed with
    the method's message; the other grid points complete.  A small exact half-full output
    (at most ``escape_numpy.MAX_TRACER_PERIODS`` tracer-periods, the planner's choice for the
    whole output; a direct call decides on its own size) runs the same map in numpy,
    :mod:`.poincare_numpy`, with the same numbers bit for bit and nothing compiled; the
    kernels (:mod:`.poincare_kernels`) load on first use.

Knobs: ``tracers`` (20), ``periods`` (500), ``every`` (1), ``first`` (0), ``seeding``
(``"transect"``), ``points`` (``[]``).  The ``tracer`` dimension is shared with
``escape_rate`` (same seeds, so the two outputs describe the same tracers): a study with
both must give them the same ``tracers``, or the archive cannot be assembled.
"""

from __future__ import annotations

import math

import numpy as np

from ..method_names import METHOD_KINDS, is_plain_exact
from ..protocol import FILL_HALF, YS, param_record, rbar_message, rbar_violation
from . import escape_numpy, lazy_kernels, poincare_numpy
from .base import Knob, KnobError, Output, Variable, register_output, resolve_method

#: The Numba side of this output, imported on first use (PEP 562, as in :mod:`.escape`), so
#: that declaring it and running a small exact study through :mod:`.poincare_numpy` load no
#: Numba.
_KERNEL_NAMES = {
    "tumblerstudy.scenes.poincare_kernels": (
        "_JIT", "_INLINE", "_seeds", "_seed_all", "_store_block", "_store_rad", "Poincare",
        "_poincare_hit", "_poincare_init", "_poincare_update", "_poincare_finish",
        "poincare_run", "_bulk_radius_kernel", "_bulk_radius_fill_kernel", "LOST"),
}
#: the modules this output's kernels live in (the compile notice looks at those that define any)
KERNEL_MODULES = tuple(_KERNEL_NAMES)


__getattr__ = lazy_kernels(__name__, _KERNEL_NAMES)


SEEDINGS = ("transect", "uniform", "points")
#: The ``coord`` dimension holds the labels ``x y z`` in every output's archive (the
#: archive's encoding policy, :mod:`tumblerstudy.study.archive.encoding`).
COORD_LABELS = ("x", "y", "z")
COORD_ATTRS = {"long_name": "Cartesian component"}


class PointsKnob(Knob):
    """A knob holding a list of ``[x, y, z]`` points (possibly empty)."""

    def allowed(self) -> str:
        return "a list of [x, y, z] points in the filled half-ball |X| <= 1, y <= 0"

    def validate(self, value):
        bad = KnobError(f"got {value!r} (allowed: {self.allowed()})")
        if not isinstance(value, (list, tuple)):
            raise bad
        out = []
        for p in value:
            if (not isinstance(p, (list, tuple)) or len(p) != 3
                    or any(isinstance(c, bool) or not isinstance(c, (int, float)) for c in p)):
                raise bad
            v = [float(c) for c in p]
            if not all(math.isfinite(c) for c in v) or v[1] > 0.0 or sum(c * c for c in v) > 1.0:
                raise bad
            out.append(v)
        return out


def stored_periods(knobs) -> np.ndarray:
    """The period numbers stored for these knobs (``first, first+every, ... <= periods``)."""
    return np.arange(knobs["first"], knobs["periods"] + 1, knobs["every"], dtype=np.int64)


def n_tracers(knobs) -> int:
    return len(knobs["points"]) if knobs["seeding"] == "points" else knobs["tracers"]


def _raise_failed(P, nt, meth, status, what=""):
    """The method's error for the first row where a tracer failed."""
    from ..model.integrators import STATUS_TEXT, NonConvergenceError
    from .poincare_kernels import LOST

    status = np.where(np.isin(status, LOST), 0, status)
    bad = np.flatnonzero(status.any(axis=1))
    if bad.size:
        st = status[bad[0]]
        part = what
        what = ", ".join(f"{np.count_nonzero(st == c)} {STATUS_TEXT[c]}"
                         for c in sorted(set(st[st != 0].tolist())))
        raise NonConvergenceError(
            f"{meth!r} did not converge for {np.count_nonzero(st)} of {nt} tracers{part} ({what}) at "
            f"eps_z={P[bad[0], 0]:g}, eps_x={P[bad[0], 1]:g}; raise max_steps or loosen "
            f"rtol/atol, or use method='exact'")


def poincare_points(P, knobs, method=None, part=None, fill=None, lanes="auto"):
    """Run the kernel for rows of ``P`` (``(m, 5)``); returns ``(position, bulk_radius)``.

    ``method``: ``None``/``{"kind": "exact"}`` for the exact map, else a ``[method]`` dict
    (kind and settings) of the integrator registry.  ``part=(a, b)``: only tracers
    ``[a, b)`` (the engine's slices of a big point): every row is seeded in full, as
    without ``part``, and only the slice of seeds is advanced; each tracer's orbit does
    not depend on the others, so the result is the ``[a, b)`` slice of the unsplit one,
    bit for bit.

    ``fill``: the fill fraction (scalar or one per row; ``None``: half full).  At a fill other
    than 1/2 the shell seeds lie below ``y = ys``, the bulk radius is the fill's
    (``closed_form_fill.bulk_radius_fill``), and a tracer lost to the corner set (fill < 1/2)
    is NaN from the period it was lost in.

    ``lanes``: ``"auto"`` runs a small exact half-full call (:func:`.poincare_numpy.eligible`)
    in numpy, nothing compiled, with the same numbers bit for bit (tests/test_numpy_lanes.py);
    ``"numba"`` always the compiled kernel.
    """
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
    if not np.isfinite(P).all():
        raise ValueError("poincare: parameters must be finite")
    mode = SEEDINGS.index(knobs["seeding"])
    nt = n_tracers(knobs)
    if fill is not None:
        fill = np.broadcast_to(np.asarray(fill, dtype=np.float64), P.shape[:1]).copy()
        if np.all(fill == FILL_HALF):
            fill = None             # the half-full path, unchanged
    if mode < 2 and fill is not None:
        half = fill == FILL_HALF
        j = rbar_violation(P[half, 4], P[half, 0], P[half, 1], strict=True)
        if j is not None:
            raise ValueError("poincare: " + rbar_message(P[half][j, 4], P[half][j, 0],
                                                         P[half][j, 1], True,
                                                         "poincare seeding on the shell"))
        from ..dynamics.seeds import check_rbar_fill

        check_rbar_fill("poincare", P, fill)
        seeds = np.zeros((1, 3))
    elif mode < 2:
        j = rbar_violation(P[:, 4], P[:, 0], P[:, 1], strict=True)
        if j is not None:
            raise ValueError("poincare: " + rbar_message(P[j, 4], P[j, 0], P[j, 1], True,
                                                         "poincare seeding on the shell"))
        seeds = np.zeros((1, 3))
    else:
        seeds = np.ascontiguousarray(np.asarray(knobs["points"], dtype=float).reshape(-1, 3))
    if part is not None:
        a, b = int(part[0]), int(part[1])
        if not 0 <= a < b <= nt:
            raise ValueError(f"poincare: part [{a}, {b}) outside the {nt} tracers")
    store = stored_periods(knobs)
    if lanes == "auto" and poincare_numpy.eligible(P.shape[0], nt, store[-1] if store.size else 0,
                                                   method, fill):
        return poincare_numpy.points(P, seeds, nt, mode, store, part)
    if part is not None:
        return _poincare_part(P, seeds, nt, mode, a, b, knobs, method, fill)
    return _poincare_rows(P, seeds, nt, mode, knobs, method, fill=fill)


def _record(P, fill):
    if fill is None:
        return param_record(P[:, 0], P[:, 1], P[:, 2], P[:, 3])
    return param_record(P[:, 0], P[:, 1], P[:, 2], P[:, 3], fill)


def _poincare_rows(P, seeds, nt, mode, knobs, method, what="", fill=None):
    store = stored_periods(knobs)
    m = P.shape[0]
    out = np.empty((m, nt, store.size, 3))
    rad = np.empty((m, nt, store.size))
    meth = resolve_method(method)
    R = _record(P, fill)
    meth.check_record(R)                           # rk4: StiffnessError for a too large dt
    status = np.zeros(m * nt, dtype=np.int8)
    from .poincare_kernels import _bulk_radius_fill_kernel, _bulk_radius_kernel, poincare_run

    poincare_run(meth.kernel_for(R), R, P, seeds, nt, mode, store, out, rad, status)
    _raise_failed(P, nt, meth, status.reshape(m, nt), what)
    if meth.lane_dtype is None or meth.entry.round_positions is not None:
        if fill is None:
            meth.round_positions(out)        # e.g. exact32: into the half-ball, as orbit()
        elif meth.entry.round_positions is not None:
            _round_into_bed(out, R)          # exact32 at any fill: below each row's y = ys
        if fill is None:
            _bulk_radius_kernel(P[:, 0].copy(), out, rad)   # the radii of the stored points
        else:
            _bulk_radius_fill_kernel(P[:, 0].copy(), R[:, YS].copy(), out, rad)
    if fill is not None:
        rad[np.isnan(out[..., 0])] = np.nan  # a lost tracer: no radius either
    return out, rad


def _round_into_bed(out, R):
    """exact32's rounding of stored positions into the filled ball below ``y = R[j, YS]``."""
    from ..model.geometry import _into_domain32

    for j in range(out.shape[0]):
        o32 = out[j].reshape(-1, 3).astype(np.float32)
        _into_domain32(o32, np.float32(R[j, YS]))
        out[j] = o32.reshape(out[j].shape)


def _poincare_part(P, seeds_in, nt, mode, a, b, knobs, method, fill=None):
    """Tracers ``[a, b)`` of every row: seeds of the whole row, then the slice as explicit
    seeds (mode 2), one row at a time (a row's seeds depend on its rbar and eps)."""
    from .poincare_kernels import _seed_all

    store = stored_periods(knobs)
    m = P.shape[0]
    out = rad = None
    for j in range(m):
        row = np.ascontiguousarray(P[j:j + 1])
        fj = None if fill is None else fill[j:j + 1]
        full = _seed_all(row, _record(row, fj), seeds_in, nt, mode)   # the unsplit run's seeds
        sl = np.ascontiguousarray(full[a:b])
        o, r = _poincare_rows(row, sl, b - a, 2, knobs, method,
                              what=f" (tracers {a}..{b - 1} of {nt})", fill=fj)
        if m == 1:
            return o, r                 # the engine's case: no second copy of the part
        if out is None:
            out = np.empty((m, b - a, store.size, 3))
            rad = np.empty((m, b - a, store.size))
        out[j] = o[0]
        rad[j] = r[0]
    return out, rad


def _compute_chunk(params, knobs, method, part=None):
    P = np.column_stack([np.asarray(params[p], dtype=float)
                         for p in ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")])
    pos, rad = poincare_points(P, knobs, method, part, params.get("fill"))
    return {"poincare_position": pos, "poincare_bulk_radius": rad}


def _extra_dims(knobs):
    return {"tracer": n_tracers(knobs), "period": int(stored_periods(knobs).size), "coord": 3}


def _extra_coords(knobs):
    return {
        "tracer": (np.arange(n_tracers(knobs)), {"long_name": "tracer index", "units": "1"}),
        "period": (stored_periods(knobs), {"long_name": "number of flow periods applied",
                                           "units": "1"}),
        "coord": (np.array(COORD_LABELS), COORD_ATTRS),
    }


def _cost(knobs, method):
    """Tracer-periods times the method's cost factor, plus the stored points' rounding
    (``exact32``'s into-the-half-ball pass costs ~2 exact tracer-periods per stored point)."""
    periods = float(n_tracers(knobs) * max(knobs["periods"], 1))
    if is_plain_exact(method):
        return periods                  # the unit, and no rounding (no registry needed)
    meth = resolve_method(method)
    stored = n_tracers(knobs) * int(stored_periods(knobs).size)
    rounding = 2.0 * stored if meth.entry.round_positions is not None else 0.0
    return periods * meth.cost_factor + rounding


def _compiles(op):
    """Whether the planned output ``op`` calls the Numba kernels (:func:`.escape_numpy.
    output_compiles`, the periods run being the last stored one); a small one runs in
    :mod:`.poincare_numpy`."""
    def tracer_periods(knobs):
        st = stored_periods(knobs)
        return n_tracers(knobs) * (int(st[-1]) if st.size else 0)

    return escape_numpy.output_compiles(op, tracer_periods)


class _PoincareOutput(Output):
    """Adds the checks across knobs (a non-empty point list, ``first <= periods``)."""

    def validate_knobs(self, given):
        k = super().validate_knobs(given)
        if k["seeding"] == "points" and not k["points"]:
            raise KnobError("seeding = 'points' needs a non-empty list of [x, y, z] points", "points")
        if k["first"] > k["periods"]:
            raise KnobError(f"got {k['first']}; must be <= periods = {k['periods']}", "first")
        return k


POINCARE = register_output(_PoincareOutput(
    name="poincare",
    description="Tracer positions once per flow period (Poincare sections, paper §4.3, "
                "Figs. psecs_wns and psecs_dsnbf).",
    depends_on=("eps_z", "eps_x", "theta_z", "theta_x", "rbar"),
    knobs=(
        Knob("tracers", 20, int, min=1, max=100_000, doc="number of seeds on the shell"),
        Knob("periods", 500, int, min=0, max=10_000_000, doc="flow periods applied"),
        Knob("every", 1, int, min=1, max=10_000_000, doc="store every this many periods"),
        Knob("first", 0, int, min=0, max=10_000_000, doc="first stored period (0: the seed)"),
        Knob("seeding", "transect", str, choices=SEEDINGS,
             doc="'transect': z = -x on the shell rbar (paper); 'uniform': area-uniform on the "
                 "bulk cap; 'points': the knob points"),
        PointsKnob("points", [], doc="seeds for seeding = 'points'"),
    ),
    kernel="exact_map",
    methods=METHOD_KINDS,
    method_keys=("dt", "interface", "rtol", "atol", "max_steps"),
    variables=(
        Variable("poincare_position", "tracer position after n periods", "1",
                 "(x, y, z) of each tracer after the stored numbers of periods of Phi "
                 "(the study's [method]; exact map by default); the Poincare section of the flow",
                 dims=("tracer", "period", "coord")),
        Variable("poincare_bulk_radius", "bulk-radius action after n periods", "1",
                 "|X| where the point is in the bulk of the z rotation, else the bulk radius "
                 "sqrt(1 - (1 - eps_z^2) D) of its z-streamline (Fig. escape_rates)",
                 dims=("tracer", "period")),
    ),
    extra_dims=_extra_dims,
    extra_coords=_extra_coords,
    cost=_cost,
    cost_unit="tracer-periods",
    seconds_per_unit=6e-8,
    compute_chunk=_compute_chunk,
    compiles=_compiles,
    needs_bulk_shell=lambda knobs: knobs["seeding"] != "points",
    split_dim="tracer",             # each tracer's orbit is independent of the others
    # seeds below the free surface (dynamics/seeds.py seed_row), the fill's bulk radius; tracers
    # lost to the corner set of fill < 1/2 are NaN from that period (docs/fill_fraction.md 11)
    any_fill=True,
    version="1",
))
