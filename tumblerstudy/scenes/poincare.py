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
    the method's message; the other grid points complete.

Knobs: ``tracers`` (20), ``periods`` (500), ``every`` (1), ``first`` (0), ``seeding``
(``"transect"``), ``points`` (``[]``).  The ``tracer`` dimension is shared with
``escape_rate`` (same seeds, so the two outputs describe the same tracers): a study with
both must give them the same ``tracers``, or the archive cannot be assembled.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from collections import namedtuple

from ..dynamics.actions import bulk_action
from ..dynamics.seeds import check_rbar_fill, seed_row
from ..model.closed_form_fill import CORNER, OUTSIDE, bulk_radius_fill
from ..model.driver import accumulator, drive
from ..model.stepper import block_radius, flat_rows
from ..protocol import FILL, FILL_HALF, YS, param_record, rbar_message, rbar_violation
from .base import Knob, KnobError, Output, Variable, all_methods, register_output, resolve_method

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: the per-period accumulator functions are inlined into the driver's loop (no call per period)
_INLINE = dict(_JIT, inline="always")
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


@numba.njit(**_JIT)
def _seeds(rbar, eps, fill, ys, seeds_in, n_tracers, mode, seeds):
    """Fill ``seeds``: transect/uniform on the shell ``rbar`` (mode 0/1; below ``y = ys`` at a
    fill other than 1/2, :func:`~tumblerstudy.dynamics.seeds.seed_row`) or ``seeds_in`` (2)."""
    if mode == 2:
        for i in range(n_tracers):
            for c in range(3):
                seeds[i, c] = seeds_in[i, c]
    else:
        seed_row(rbar, eps, fill, ys, n_tracers, mode, seeds)


@numba.njit(**_JIT)
def _seed_all(P, R, seeds_in, n_tracers, mode):
    """Flat seeds of every row of ``P`` (tracer ``i`` of row ``j`` at ``j * n_tracers + i``;
    row ``j``'s fill from the parameter record ``R``)."""
    seeds = np.empty((P.shape[0] * n_tracers, 3))
    for j in range(P.shape[0]):
        _seeds(P[j, 4], max(P[j, 0], P[j, 1]), R[j, FILL], R[j, YS], seeds_in, n_tracers, mode,
               seeds[j * n_tracers:(j + 1) * n_tracers])
    return seeds


@numba.njit(**_JIT)
def _store_block(bx, by, bz, status, start, m, n_tracers, k, out):
    """Positions of the ``m`` lanes at stored period ``k`` (NaN for a lane that has failed)."""
    for j in range(m):
        t = start + j
        jr = t // n_tracers
        i = t - jr * n_tracers
        ok = status[j] == 0
        out[jr, i, k, 0] = bx[j] if ok else np.nan
        out[jr, i, k, 1] = by[j] if ok else np.nan
        out[jr, i, k, 2] = bz[j] if ok else np.nan


@numba.njit(**_JIT)
def _store_rad(br, start, m, n_tracers, k, rad):
    for j in range(m):
        t = start + j
        jr = t // n_tracers
        rad[jr, t - jr * n_tracers, k] = br[j]


#: The poincare accumulator on the driver (:mod:`tumblerstudy.model.driver`): ``store`` the
#: sorted stored periods, ``out``/``rad`` the results, ``status`` per flat tracer, and the
#: block's state ``kp = (k, pending)``: the next stored index, and whether the positions of
#: stored period ``k`` wait for their bulk radius (the next period's ``br``).
Poincare = namedtuple("Poincare", ("store", "n_tracers", "out", "rad", "status", "kp"))


@numba.njit(**_INLINE)
def _poincare_hit(a, blk, start, m, n):
    k = a.kp[0]
    if k < a.store.shape[0] and n == a.store[k]:
        _store_block(blk.x, blk.y, blk.z, blk.status, start, m, a.n_tracers, k, a.out)
        a.kp[1] = 1


@numba.njit(**_JIT)
def _poincare_init(a, blk, start, m):
    a.kp[0] = 0
    a.kp[1] = 0
    _poincare_hit(a, blk, start, m, 0)


@numba.njit(**_INLINE)
def _poincare_update(a, blk, start, m, n):
    if a.kp[1] == 1:                            # blk.br = r(X_{n-1}), the stored period's radius
        _store_rad(blk.br, start, m, a.n_tracers, a.kp[0], a.rad)
        a.kp[0] += 1
        a.kp[1] = 0
    _poincare_hit(a, blk, start, m, n)


@numba.njit(**_JIT)
def _poincare_finish(a, blk, start, m, n):
    if a.kp[1] == 1:                            # the last stored period: its own radius
        block_radius(blk, m)
        _store_rad(blk.br, start, m, a.n_tracers, a.kp[0], a.rad)
    for j in range(m):
        a.status[start + j] = blk.status[j]


accumulator(Poincare, _poincare_init, _poincare_update, _poincare_finish)


@numba.njit(**_JIT)
def poincare_run(kernel, R, P, seeds_in, n_tracers, mode, store, out, rad, status):
    """Per grid row of ``P`` (``eps_z, eps_x, theta_z, theta_x, rbar``; parameter record ``R``),
    iterate under the method ``kernel`` (:mod:`tumblerstudy.model.stepper`) and store, on the
    driver (blocks mix the rows' tracers).

    ``mode`` 0/1: transect/uniform seeds on the shell rbar; 2: ``seeds_in``.
    ``store``: sorted period numbers; ``out[j, i, k]`` the position of tracer ``i`` of
    row ``j`` after ``store[k]`` periods (NaN from the period a tracer's integration failed
    in; ``status[j * n_tracers + i]`` its failure code) and ``rad[j, i, k]`` its bulk radius
    (z rotation), taken from the streamline state of the next period's z rotation.
    """
    seeds = _seed_all(P, R, seeds_in, n_tracers, mode)
    rows = flat_rows(P.shape[0], n_tracers)
    nk = store.shape[0]
    last = store[nk - 1] if nk > 0 else 0
    drive(kernel, R, rows, seeds, last, Poincare(store, n_tracers, out, rad, status,
                                                 np.zeros(2, dtype=np.int64)))


@numba.njit(**_JIT)
def _bulk_radius_kernel(eps_z, pos, rad):
    """``rad[j, i, k]``: z bulk-radius action of ``pos[j, i, k]`` (a separate pass over the
    stored points, for methods whose stored positions are rounded or may be NaN)."""
    for j in range(pos.shape[0]):
        for i in range(pos.shape[1]):
            for k in range(pos.shape[2]):
                rad[j, i, k] = bulk_action(pos[j, i, k, 0], pos[j, i, k, 1], pos[j, i, k, 2], eps_z[j])


@numba.njit(**_JIT)
def _bulk_radius_fill_kernel(eps_z, ys, pos, rad):
    """:func:`_bulk_radius_kernel` at the free surface ``ys[j]`` of each row (any fill)."""
    for j in range(pos.shape[0]):
        for i in range(pos.shape[1]):
            for k in range(pos.shape[2]):
                rad[j, i, k] = bulk_radius_fill(pos[j, i, k, 0], pos[j, i, k, 1], pos[j, i, k, 2],
                                                eps_z[j], ys[j])


#: Lane statuses of a tracer lost below half full (docs/fill_fraction.md section 1.3): its
#: positions are NaN from the period it was lost in; not an integration failure.
LOST = (CORNER, OUTSIDE)


def _raise_failed(P, nt, meth, status, what=""):
    """The method's error for the first row where a tracer failed."""
    from ..model.integrators import STATUS_TEXT, NonConvergenceError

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


def poincare_points(P, knobs, method=None, part=None, fill=None):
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
    meth = resolve_method(method)
    stored = n_tracers(knobs) * int(stored_periods(knobs).size)
    rounding = 2.0 * stored if meth.entry.round_positions is not None else 0.0
    return float(n_tracers(knobs) * max(knobs["periods"], 1)) * meth.cost_factor + rounding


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
    methods=all_methods(),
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
    needs_bulk_shell=lambda knobs: knobs["seeding"] != "points",
    split_dim="tracer",             # each tracer's orbit is independent of the others
    # seeds below the free surface (dynamics/seeds.py seed_row), the fill's bulk radius; tracers
    # lost to the corner set of fill < 1/2 are NaN from that period (docs/fill_fraction.md 11)
    any_fill=True,
    version="1",
))
