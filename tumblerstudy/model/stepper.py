"""The stepper contract: advance a block of lanes one period (or its inverse) under a method.

    step(kernel, blk, m, forward)       step_rb(kernel, blk, m)

advance lanes ``0..m-1`` of the block ``blk`` by one period of the map (``forward``) or
of its inverse, in place, and set ``blk.status[j]`` (0 ok, else the first failure code of
lane ``j``; a failed lane stops moving).  :func:`step_rb` (forward only) also leaves in
``blk.br[j]`` the bulk radius of lane ``j``'s state *before* the period (the radius in the bulk of its z
rotation: ``|X|`` in the bulk, else ``sqrt(1 - (1 - eps_z^2) D)``, the semantics of
:func:`tumblerstudy.bulk_radius`); :func:`block_radius` gives it for the present state.

The method is the *type* of ``kernel``, a small record built by
:meth:`tumblerstudy.model.integrators.Method.kernel`:

* :class:`ClosedForm` -- the closed form of Appendix A on float64 lanes (``exact``);
* :class:`ClosedForm32` -- the same source on float32 lanes (``exact32``);
* :class:`ClosedFormFast` / :class:`ClosedFormFast32` -- the same closed form with
  reciprocals (``fast=True``, :mod:`.closed_form`), its lane loops compiled with LLVM's
  ``contract`` (FMA), ``arcp``, ``reassoc`` and ``nsz`` flags (``exact_fast``,
  ``exact32_fast``; :data:`_FAST`): no flag that
  assumes finite inputs, so NaN/inf propagate as in ``exact``; the last bits depend on the
  CPU (FMA or not), see ``docs/reproducibility.md``;
* :class:`RungeKutta` -- the explicit Runge--Kutta integrators of :mod:`.ode`, any tableau of
  :mod:`.tableaus` (``code``), fixed-step or adaptive, with their settings; one lane at a
  time (an adaptive step does not vectorise), with a status per lane.

numba resolves :func:`step` by that type at compile time (``@overload``), so a kernel
calling it is compiled once per method type and stays in numba's on-disk cache (no
function-valued argument).  A block (:class:`Block`, from :func:`new_block`) holds the
lanes' positions ``x, y, z`` (the method's dtype), ``br``, ``status`` and ``par``, the
lanes' rows of the parameter record (``par[EPS_Z, j]`` ...: :mod:`tumblerstudy.protocol`),
so the lanes of one block may belong to different protocols.  The closed-form loops are
branch-free and LLVM vectorises them.
"""

from __future__ import annotations

from collections import namedtuple
from types import FunctionType

import numba
import numpy as np
from numba import types
from numba.extending import overload

from ..protocol import EPS_X, EPS_Z, NPARAM, THETA_X, THETA_Z, YS
from .closed_form import advance_rb, bulk_radius_bf
from .closed_form_fill import advance_fill, bulk_radius_fill
from .fastmath import select
from .ode import OK, ode_inverse_period_map, ode_period_map

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: The fast closed forms: FMA contraction, reciprocal division, reassociation and no signed
#: zeros (LLVM ``contract``, ``arcp``, ``reassoc``, ``nsz``); not ``nnan``/``ninf`` (the status
#: contract needs NaN/inf to propagate).  ``reassoc`` undoes the compensated sums of the
#: ``sincos``/``atan2`` polynomials: one period moves ~1 ulp more (median 2e-16, max 1e-14
#: as before), for 1.4x of exact instead of 1.3x (benchmarks/TRADEOFF.md).
#: The inlined closed form (``inline="always"``) is lowered with the caller's flags.
_FAST = dict(_JIT, fastmath={"contract", "arcp", "reassoc", "nsz"})

#: Lanes per block: the block's coordinates stay in L1 while the period loop runs over it.
BLOCK = 256

#: ``exact``: the closed form on float64 lanes (``code``: the method code).
ClosedForm = namedtuple("ClosedForm", ("code",))
#: ``exact32``: the closed form on float32 lanes.
ClosedForm32 = namedtuple("ClosedForm32", ("code",))
#: ``exact_fast``: the closed form on float64 lanes, compiled with FMA contraction and reciprocals.
ClosedFormFast = namedtuple("ClosedFormFast", ("code",))
#: ``exact32_fast``: the same on float32 lanes.
ClosedFormFast32 = namedtuple("ClosedFormFast32", ("code",))
#: ``exact`` on a record whose rows are all half full (``ys == 0``): the same half-full loops
#: without the fill lanes, so a kernel compiles only what it can run (:func:`for_record`).
ClosedFormHalf = namedtuple("ClosedFormHalf", ("code",))
#: ``exact32`` on an all-half-full record.
ClosedFormHalf32 = namedtuple("ClosedFormHalf32", ("code",))
#: ``rk4``, ``dopri5`` and any tableau of :mod:`.tableaus`: ``code`` selects the tableau.
RungeKutta = namedtuple("RungeKutta", ("code", "dt", "rtol", "atol", "locate", "max_steps"))
#: A block of lanes (:func:`new_block`).
Block = namedtuple("Block", ("x", "y", "z", "br", "status", "par"))


def _is(kernel, cls):
    return isinstance(kernel, types.BaseNamedTuple) and kernel.instance_class is cls


def lane_dtype(kernel):
    """The numpy dtype of the lanes of ``kernel`` (Python and njit)."""
    return (np.float32 if isinstance(kernel, (ClosedForm32, ClosedFormFast32, ClosedFormHalf32))
            else np.float64)


def for_record(kernel, R):
    """``kernel`` for the parameter record ``R``: the half-full type of ``exact``/``exact32``
    (:class:`ClosedFormHalf`, :class:`ClosedFormHalf32`; no fill lanes compiled, ~4 s less
    cold compile per kernel) where every row has ``ys == 0``, else ``kernel`` itself.  The
    results are the same: the closed-form types run exactly these loops on half-full blocks."""
    R = np.atleast_2d(np.asarray(R))
    half = R.shape[0] > 0 and not np.any(R[:, YS] != 0.0)
    if half and type(kernel) is ClosedForm:
        return ClosedFormHalf(kernel.code)
    if half and type(kernel) is ClosedForm32:
        return ClosedFormHalf32(kernel.code)
    return kernel


def new_block(kernel):
    """An empty :class:`Block` of :data:`BLOCK` lanes in the dtype of ``kernel`` (njit only)."""
    raise NotImplementedError("new_block is for numba-compiled code")


def step(kernel, blk, m, forward):
    """One period (``forward``) or one inverse period of lanes ``0..m-1`` (njit only); ``blk.br``
    is not guaranteed (the closed form skips it)."""
    raise NotImplementedError("step is for numba-compiled code")


def step_rb(kernel, blk, m):
    """One forward period of lanes ``0..m-1`` that also leaves in ``blk.br`` the bulk radius of
    each lane's state before it (njit only)."""
    raise NotImplementedError("step_rb is for numba-compiled code")


@numba.njit(**_JIT)
def _block(dt):
    return Block(np.empty(BLOCK, dt), np.empty(BLOCK, dt), np.empty(BLOCK, dt),
                 np.empty(BLOCK, dt), np.zeros(BLOCK, np.int8), np.empty((NPARAM, BLOCK), dt))


@overload(new_block, jit_options=_JIT)
def _ov_new_block(kernel):
    if _is(kernel, ClosedForm32) or _is(kernel, ClosedFormFast32) or _is(kernel, ClosedFormHalf32):
        return lambda kernel: _block(np.float32)
    if (_is(kernel, ClosedForm) or _is(kernel, RungeKutta) or _is(kernel, ClosedFormFast)
            or _is(kernel, ClosedFormHalf)):
        return lambda kernel: _block(np.float64)
    return None


@numba.njit(**_JIT)
def load(blk, seeds, rows, R, start):
    """Copy tracers ``start ..`` (at most :data:`BLOCK`) into ``blk``: positions
    ``seeds[t]``, parameters ``R[rows[t]]`` (the record row of tracer ``t``), status 0.
    Returns the number of lanes ``m``."""
    m = min(BLOCK, seeds.shape[0] - start)
    for j in range(m):
        t = start + j
        r = rows[t]
        blk.x[j] = seeds[t, 0]
        blk.y[j] = seeds[t, 1]
        blk.z[j] = seeds[t, 2]
        blk.status[j] = OK
        for k in range(NPARAM):
            blk.par[k, j] = R[r, k]
    return m


@numba.njit(**_JIT)
def _half_full(par, m):
    """Whether every lane of the block is half full (``ys == 0``): the block then runs the
    half-full closed form itself (:func:`.closed_form.advance_rb`, today's operations)."""
    ys = par[YS]
    n = 0
    for j in range(m):
        n += ys[j] != 0.0
    return n == 0


@numba.njit(**_JIT)
def _fill_lanes(bx, by, bz, br, st, par, m, forward, radius):
    """One period (or inverse period) at any fill (:func:`.closed_form_fill.advance_fill`):
    branch-free over lanes; a lane whose rotation fails (CORNER, OUTSIDE) keeps its point
    and its first failure code, and stops moving."""
    ez = par[EPS_Z]
    ex = par[EPS_X]
    tz = par[THETA_Z]
    tx = par[THETA_X]
    ys = par[YS]
    for j in range(m):
        x0 = bx[j]
        y0 = by[j]
        z0 = bz[j]
        e1 = select(forward, ez[j], ex[j])
        e2 = select(forward, ex[j], ez[j])
        t1 = select(forward, tz[j], -tx[j])
        t2 = select(forward, tx[j], -tz[j])
        a, y, r, s1 = advance_fill(select(forward, x0, z0), y0, select(forward, z0, x0), e1, t1,
                                   ys[j])
        x = select(forward, a, x0)
        z = select(forward, z0, a)
        a, y, r2, s2 = advance_fill(select(forward, z, x), y, select(forward, x, z), e2, t2,
                                    ys[j])
        z = select(forward, a, z)
        x = select(forward, x, a)
        s = select(st[j] != 0, st[j], select(s1 != 0, s1, s2))
        bad = s != 0
        bx[j] = select(bad, x0, x)
        by[j] = select(bad, y0, y)
        bz[j] = select(bad, z0, z)
        st[j] = s
        if radius:
            br[j] = r


@numba.njit(**_JIT)
def _closed_forward(bx, by, bz, br, par, m, fast):
    """One forward period of lanes ``0..m-1`` and ``br``, the bulk radius before it; ``fast``:
    None (``exact``) or True (the reciprocal form, :mod:`.closed_form`)."""
    ez = par[EPS_Z]
    ex = par[EPS_X]
    tz = par[THETA_Z]
    tx = par[THETA_X]
    for j in range(m):
        x = bx[j]
        y = by[j]
        z = bz[j]
        x, y, r = advance_rb(x, y, z, ez[j], tz[j], fast)     # about z: a = x, b = z
        z, y, r2 = advance_rb(z, y, x, ex[j], tx[j], fast)    # about x: a = z, b = x
        bx[j] = x
        by[j] = y
        bz[j] = z
        br[j] = r


@numba.njit(**_JIT)
def _closed_plain(bx, by, bz, par, m, forward, fast):
    """One period or one inverse period without the bulk radius (``ts.iterate``, ``ts.orbit``):
    the direction is a select on a loop-invariant flag, so the loop body stays branch-free and
    two inlined copies of the closed form serve both directions.  ``fast``: as
    :func:`_closed_forward`."""
    ez = par[EPS_Z]
    ex = par[EPS_X]
    tz = par[THETA_Z]
    tx = par[THETA_X]
    for j in range(m):
        x = bx[j]
        y = by[j]
        z = bz[j]
        e1 = select(forward, ez[j], ex[j])
        e2 = select(forward, ex[j], ez[j])
        t1 = select(forward, tz[j], -tx[j])
        t2 = select(forward, tx[j], -tz[j])
        # first rotation: about z (a = x, b = z) forward, about x (a = z, b = x) inverse
        a, y, r = advance_rb(select(forward, x, z), y, select(forward, z, x), e1, t1, fast)
        x = select(forward, a, x)
        z = select(forward, z, a)
        # second rotation: the other axis
        a, y, r = advance_rb(select(forward, z, x), y, select(forward, x, z), e2, t2, fast)
        z = select(forward, a, z)
        x = select(forward, x, a)
        bx[j] = x
        by[j] = y
        bz[j] = z


def _twin(f, name, **options):
    """The njit function ``f`` (its Python source) compiled with other ``options`` under ``name``
    (its own dispatcher and cache files): the fast lane loops are exact's source, other flags."""
    py = f.py_func
    g = FunctionType(py.__code__, py.__globals__, name, py.__defaults__, py.__closure__)
    g.__qualname__ = name
    g.__doc__ = f"{py.__name__} compiled with other LLVM flags ({name})."
    return numba.njit(**options)(g)


#: ``exact_fast``/``exact32_fast``: :func:`_closed_forward` and :func:`_closed_plain` compiled
#: with :data:`_FAST`, called with ``fast=True`` (the reciprocal form of the closed form)
_fast_forward = _twin(_closed_forward, "_fast_forward", **_FAST)
_fast_plain = _twin(_closed_plain, "_fast_plain", **_FAST)


@numba.njit(**_JIT)
def _rk_lanes(k, bx, by, bz, br, st, par, m, forward):
    for j in range(m):
        ez = par[EPS_Z, j]
        if forward:
            br[j] = bulk_radius_bf(bx[j], by[j], bz[j], ez)
        if st[j] != OK:
            continue
        if forward:
            x, y, z, s = ode_period_map(bx[j], by[j], bz[j], ez, par[EPS_X, j], par[THETA_Z, j],
                                        par[THETA_X, j], k.code, k.dt, k.rtol, k.atol, k.locate,
                                        k.max_steps)
        else:
            x, y, z, s = ode_inverse_period_map(bx[j], by[j], bz[j], ez, par[EPS_X, j],
                                                par[THETA_Z, j], par[THETA_X, j], k.code, k.dt,
                                                k.rtol, k.atol, k.locate, k.max_steps)
        bx[j] = x          # a failing rotation leaves the point where it stopped
        by[j] = y
        bz[j] = z
        st[j] = s


# each entry point compiles one lane loop only (two inlined copies of the closed form): cold
# compile grows with every inlined copy
@overload(step, inline="always", jit_options=_JIT)
def _ov_step(kernel, blk, m, forward):
    if _is(kernel, ClosedForm) or _is(kernel, ClosedForm32):
        def closed(kernel, blk, m, forward):
            if not _half_full(blk.par, m):
                _fill_lanes(blk.x, blk.y, blk.z, blk.br, blk.status, blk.par, m, forward, False)
            else:
                _closed_plain(blk.x, blk.y, blk.z, blk.par, m, forward, None)
        return closed
    if _is(kernel, ClosedFormHalf) or _is(kernel, ClosedFormHalf32):
        def half(kernel, blk, m, forward):
            if not _half_full(blk.par, m):
                raise ValueError("a half-full kernel (for_record) got a row with fill != 1/2")
            _closed_plain(blk.x, blk.y, blk.z, blk.par, m, forward, None)
        return half
    if _is(kernel, ClosedFormFast) or _is(kernel, ClosedFormFast32):
        def fast(kernel, blk, m, forward):
            _fast_plain(blk.x, blk.y, blk.z, blk.par, m, forward, True)
        return fast
    if _is(kernel, RungeKutta):
        def rk(kernel, blk, m, forward):
            _rk_lanes(kernel, blk.x, blk.y, blk.z, blk.br, blk.status, blk.par, m, forward)
        return rk
    return None


@overload(step_rb, inline="always", jit_options=_JIT)
def _ov_step_rb(kernel, blk, m):
    if _is(kernel, ClosedForm) or _is(kernel, ClosedForm32):
        def closed(kernel, blk, m):
            if not _half_full(blk.par, m):
                _fill_lanes(blk.x, blk.y, blk.z, blk.br, blk.status, blk.par, m, True, True)
            else:
                _closed_forward(blk.x, blk.y, blk.z, blk.br, blk.par, m, None)
        return closed
    if _is(kernel, ClosedFormFast) or _is(kernel, ClosedFormFast32):
        def fast(kernel, blk, m):
            _fast_forward(blk.x, blk.y, blk.z, blk.br, blk.par, m, True)
        return fast
    if _is(kernel, ClosedFormHalf) or _is(kernel, ClosedFormHalf32):
        def half(kernel, blk, m):
            if not _half_full(blk.par, m):
                raise ValueError("a half-full kernel (for_record) got a row with fill != 1/2")
            _closed_forward(blk.x, blk.y, blk.z, blk.br, blk.par, m, None)
        return half
    if _is(kernel, RungeKutta):
        def rk(kernel, blk, m):
            _rk_lanes(kernel, blk.x, blk.y, blk.z, blk.br, blk.status, blk.par, m, True)
        return rk
    return None


@numba.njit(**_JIT)
def block_radius(blk, m):
    """``blk.br[j]``: the bulk radius (z rotation) of lane ``j``'s present state (no advance)."""
    ez = blk.par[EPS_Z]
    if _half_full(blk.par, m):
        for j in range(m):
            blk.br[j] = bulk_radius_bf(blk.x[j], blk.y[j], blk.z[j], ez[j])
    else:
        ys = blk.par[YS]
        for j in range(m):
            blk.br[j] = bulk_radius_fill(blk.x[j], blk.y[j], blk.z[j], ez[j], ys[j])


@numba.njit(**_JIT)
def flat_rows(n_rows, n_tracers):
    """Record row of each flat tracer ``t = row * n_tracers + i``."""
    row = np.empty(n_rows * n_tracers, dtype=np.int64)
    for j in range(n_rows):
        for i in range(n_tracers):
            row[j * n_tracers + i] = j
    return row
