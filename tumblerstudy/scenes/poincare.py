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
    A method with lanes (``exact``, ``exact32``) runs :func:`poincare_kernel` on the lane
    driver (:mod:`tumblerstudy.model.lanes`; the bulk radius from the next period's
    streamline state).  The others (``rk4``, ``dopri5``) run :func:`_generic_kernel` built on
    :func:`tumblerstudy.model.integrators.generic_period_map` with the study's method
    settings (``dt``, ``interface``, ``rtol``, ``atol``, ``max_steps``); its positions
    equal :meth:`Method.orbit <tumblerstudy.model.integrators.Method.orbit>`'s (for
    ``exact32`` the stored positions are rounded into the half-ball the same way).  A grid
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

from ..dynamics.actions import bulk_action
from ..dynamics.seeds import seed_points
from ..model.exact import BLOCK
from ..protocol import rbar_message, rbar_violation
from ..model.lanes import block_arrays, flat_rows, lane_radius, lane_step, load_block
from .base import Knob, KnobError, Output, Variable, all_methods, register_output, resolve_method

_JIT = dict(cache=True, nogil=True, error_model="numpy")
SEEDINGS = ("transect", "uniform", "points")
#: The ``coord`` dimension is numbered (0 x, 1 y, 2 z): string coordinates are awkward in
#: netCDF and in the engine's summaries (``tumblerstudy info``).
COORD_ATTRS = {"long_name": "Cartesian coordinate index", "units": "1",
               "flag_values": np.array([0, 1, 2], dtype=np.int64), "flag_meanings": "x y z"}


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
def _seeds(rbar, eps, seeds_in, n_tracers, mode, seeds):
    """Fill ``seeds``: transect/uniform on the shell ``rbar`` (mode 0/1) or ``seeds_in`` (2)."""
    if mode == 2:
        for i in range(n_tracers):
            for c in range(3):
                seeds[i, c] = seeds_in[i, c]
    else:
        seed_points(rbar, eps, n_tracers, mode, seeds)


@numba.njit(**_JIT)
def _seed_all(P, seeds_in, n_tracers, mode):
    """Flat seeds of every row of ``P`` (tracer ``i`` of row ``j`` at ``j * n_tracers + i``)."""
    seeds = np.empty((P.shape[0] * n_tracers, 3))
    for j in range(P.shape[0]):
        _seeds(P[j, 4], max(P[j, 0], P[j, 1]), seeds_in, n_tracers, mode,
               seeds[j * n_tracers:(j + 1) * n_tracers])
    return seeds


@numba.njit(**_JIT)
def _store_block(bx, by, bz, start, m, n_tracers, k, out):
    for j in range(m):
        t = start + j
        jr = t // n_tracers
        i = t - jr * n_tracers
        out[jr, i, k, 0] = bx[j]
        out[jr, i, k, 1] = by[j]
        out[jr, i, k, 2] = bz[j]


@numba.njit(**_JIT)
def _store_rad(br, start, m, n_tracers, k, rad):
    for j in range(m):
        t = start + j
        jr = t // n_tracers
        rad[jr, t - jr * n_tracers, k] = br[j]


@numba.njit(**_JIT)
def poincare_kernel(P, seeds_in, n_tracers, mode, store, out, rad, like):
    """Per grid row of ``P`` (``eps_z, eps_x, theta_z, theta_x, rbar``), iterate and store,
    on the exact lanes (:mod:`tumblerstudy.model.lanes`; blocks mix the rows' tracers).

    ``mode`` 0/1: transect/uniform seeds on the shell rbar; 2: ``seeds_in``.
    ``store``: sorted period numbers; ``out[j, i, k]`` the position of tracer ``i`` of
    row ``j`` after ``store[k]`` periods and ``rad[j, i, k]`` its bulk radius (z rotation),
    taken from the streamline state of the next period's z rotation.  ``like``: an array
    of the lanes' dtype (float64: ``exact``, float32: ``exact32``).
    """
    seeds = _seed_all(P, seeds_in, n_tracers, mode)
    row = flat_rows(P.shape[0], n_tracers)
    bx, by, bz, br, ez, ex, tz, tx = block_arrays(like)
    nk = store.shape[0]
    last = store[nk - 1] if nk > 0 else 0
    for start in range(0, seeds.shape[0], BLOCK):
        m = load_block(seeds, row, P, start, bx, by, bz, ez, ex, tz, tx)
        k = 0
        n = 0
        while k < nk:
            hit = n == store[k]
            if hit:
                _store_block(bx, by, bz, start, m, n_tracers, k, out)
            if n >= last:
                lane_radius(bx, by, bz, br, m, ez)
                _store_rad(br, start, m, n_tracers, k, rad)
                break
            lane_step(bx, by, bz, br, m, ez, ex, tz, tx)       # br = r(X_n)
            if hit:
                _store_rad(br, start, m, n_tracers, k, rad)
                k += 1
            n += 1


@numba.njit(**_JIT)
def _bulk_radius_kernel(eps_z, pos, rad):
    """``rad[j, i, k]``: z bulk-radius action of ``pos[j, i, k]`` (a separate pass, so the
    iteration loop is the same code as :func:`tumblerstudy.orbit`'s)."""
    for j in range(pos.shape[0]):
        for i in range(pos.shape[1]):
            for k in range(pos.shape[2]):
                rad[j, i, k] = bulk_action(pos[j, i, k, 0], pos[j, i, k, 1], pos[j, i, k, 2], eps_z[j])


_GENERIC = None


def _generic_kernel():
    """Twin of :func:`poincare_kernel` for the integrator registry's methods (compiled on first use).

    Kept apart (as in :mod:`.escape`) so that the exact kernel's cache does not depend on
    the integrators.  ``status[j, i]`` is the failure code of tracer ``i`` of row ``j``
    (0 ok); a failing tracer stops there and its later stored periods are NaN.
    """
    global _GENERIC
    if _GENERIC is not None:
        return _GENERIC
    from ..model.integrators import OK, generic_period_map

    @numba.njit(**_JIT)
    def poincare_kernel_method(P, seeds_in, n_tracers, mode, store, mparams, out, status):
        seeds = np.empty((n_tracers, 3))
        nk = store.shape[0]
        last = store[nk - 1] if nk > 0 else 0
        for j in range(P.shape[0]):
            ez = P[j, 0]
            ex = P[j, 1]
            tz = P[j, 2]
            tx = P[j, 3]
            _seeds(P[j, 4], max(ez, ex), seeds_in, n_tracers, mode, seeds)
            for i in range(n_tracers):
                x = seeds[i, 0]
                y = seeds[i, 1]
                z = seeds[i, 2]
                st = OK
                k = 0
                n = 0
                while k < nk:
                    if n == store[k]:
                        out[j, i, k, 0] = x
                        out[j, i, k, 1] = y
                        out[j, i, k, 2] = z
                        k += 1
                    if n >= last:
                        break
                    x, y, z, st = generic_period_map(x, y, z, ez, ex, tz, tx, mparams)
                    if st != OK:
                        break
                    n += 1
                while k < nk:
                    out[j, i, k, 0] = np.nan
                    out[j, i, k, 1] = np.nan
                    out[j, i, k, 2] = np.nan
                    k += 1
                status[j, i] = st

    _GENERIC = poincare_kernel_method
    return _GENERIC


def _method_points(P, seeds, nt, mode, store, meth, out, what=""):
    """Fill ``out`` with the method's positions; raise the method's error on failure."""
    from ..model.integrators import STATUS_TEXT, NonConvergenceError

    for row in P:
        meth.check(row[0], row[1], row[2], row[3])     # rk4: StiffnessError for a too large dt
    status = np.zeros((P.shape[0], nt), dtype=np.int8)
    _generic_kernel()(P, seeds, nt, mode, store, meth.params, out, status)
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
    meth.round_positions(out)


def poincare_points(P, knobs, method=None, part=None):
    """Run the kernel for rows of ``P`` (``(m, 5)``); returns ``(position, bulk_radius)``.

    ``method``: ``None``/``{"kind": "exact"}`` for the exact map, else a ``[method]`` dict
    (kind and settings) of the integrator registry.  ``part=(a, b)``: only tracers
    ``[a, b)`` (the engine's slices of a big point): every row is seeded in full, as
    without ``part``, and only the slice of seeds is advanced; each tracer's orbit does
    not depend on the others, so the result is the ``[a, b)`` slice of the unsplit one,
    bit for bit.
    """
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
    if not np.isfinite(P).all():
        raise ValueError("poincare: parameters must be finite")
    mode = SEEDINGS.index(knobs["seeding"])
    nt = n_tracers(knobs)
    if mode < 2:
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
        return _poincare_part(P, seeds, nt, mode, a, b, knobs, method)
    return _poincare_rows(P, seeds, nt, mode, knobs, method)


def _poincare_rows(P, seeds, nt, mode, knobs, method, what=""):
    store = stored_periods(knobs)
    m = P.shape[0]
    out = np.empty((m, nt, store.size, 3))
    rad = np.empty((m, nt, store.size))
    meth = resolve_method(method)
    if meth.lane_dtype is not None:              # vectorised lanes (exact, exact32)
        poincare_kernel(P, seeds, nt, mode, store, out, rad, np.empty(0, dtype=meth.lane_dtype))
        if meth.entry.round_positions is not None:
            meth.round_positions(out)            # e.g. exact32: into the half-ball, as orbit()
            _bulk_radius_kernel(P[:, 0].copy(), out, rad)   # the radii of the stored points
    else:
        _method_points(P, seeds, nt, mode, store, meth, out, what)
        _bulk_radius_kernel(P[:, 0].copy(), out, rad)
    return out, rad


def _poincare_part(P, seeds_in, nt, mode, a, b, knobs, method):
    """Tracers ``[a, b)`` of every row: seeds of the whole row, then the slice as explicit
    seeds (mode 2), one row at a time (a row's seeds depend on its rbar and eps)."""
    store = stored_periods(knobs)
    m = P.shape[0]
    out = rad = None
    for j in range(m):
        row = np.ascontiguousarray(P[j:j + 1])
        full = _seed_all(row, seeds_in, nt, mode)           # the seeds of the unsplit run
        sl = np.ascontiguousarray(full[a:b])
        o, r = _poincare_rows(row, sl, b - a, 2, knobs, method,
                              what=f" (tracers {a}..{b - 1} of {nt})")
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
    pos, rad = poincare_points(P, knobs, method, part)
    return {"poincare_position": pos, "poincare_bulk_radius": rad}


def _extra_dims(knobs):
    return {"tracer": n_tracers(knobs), "period": int(stored_periods(knobs).size), "coord": 3}


def _extra_coords(knobs):
    return {
        "tracer": (np.arange(n_tracers(knobs)), {"long_name": "tracer index", "units": "1"}),
        "period": (stored_periods(knobs), {"long_name": "number of flow periods applied",
                                           "units": "1"}),
        "coord": (np.arange(3), COORD_ATTRS),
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
    version="1",
))
