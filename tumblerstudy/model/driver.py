"""The driver: the period loop over blocks of lanes, calling an output's accumulator.

    drive(kernel, R, rows, seeds, n_periods, acc)

runs every tracer ``t`` (start point ``seeds[t]``, protocol ``R[rows[t]]``, a row of the
parameter record of :mod:`tumblerstudy.protocol`) through ``|n_periods|`` periods of the
method ``kernel`` (:mod:`.stepper`; negative: the inverse map), in blocks of
:data:`~.stepper.BLOCK` lanes, and calls the accumulator ``acc``::

    for each block of m lanes (tracers start .. start + m - 1):
        acc_init(acc, blk, start, m)          # blk holds the seeds, status 0
        for n in 1 .. N:
            step(kernel, blk, m, forward)     # X_{n-1} -> X_n (step_rb: also blk.br = r(X_{n-1}))
            acc_update(acc, blk, start, m, n)
        acc_finish(acc, blk, start, m, N)

An accumulator is any numba-typable record (a ``namedtuple`` of arrays and scalars) of a
class registered with :func:`accumulator` together with its three njit functions; the
driver selects them by the record's type at compile time and inlines them.  Make the update
an ``inline="always"`` njit function (and what it calls once per period, if it passes the
record on): a numba call that passes a record of arrays increfs and decrefs every array, once
per period and block.  It reads the block
(``blk.x, blk.y, blk.z``, ``blk.br``, ``blk.status``, ``blk.par``) and writes its own arrays;
:func:`~.stepper.block_radius` gives the bulk radius of the present state (e.g. in
``acc_finish``).  ``docs/contract.md`` has a minimal example.

Caching: :func:`drive` (and the accumulator dispatch) is not cached by itself -- call it from
an ``@njit(cache=True)`` kernel of the output's own module (numba links it into that kernel's
cached code, so a second process loads it and does not recompile).  A cached function here
would record the accumulator classes of every output in this module's cache index, and loading
that index would import them all.  The CUDA backend (issue 21) reimplements this one
loop and the accumulators' three functions; everything else is shared.
"""

from __future__ import annotations

from collections import namedtuple

import numba
from numba import types
from numba.extending import overload

from .stepper import BLOCK, load, new_block, step, step_rb

_DRIVE = dict(nogil=True, error_model="numpy")
_JIT = dict(_DRIVE, cache=True)
#: an accumulator's update runs once per period and block: inlined at numba-IR level there is
#: no call, so no reference counting of the record's arrays per period (measured: a call that
#: passes a record of ~15 arrays costs ~10 % of escape_rate's float32 period)
_INLINE = dict(_JIT, inline="always")

#: accumulator class -> (init, update, finish, radius)
_ACCUMULATORS = {}


def accumulator(cls, init, update, finish, radius=True):
    """Register ``cls`` (a namedtuple class) as an accumulator with its njit functions
    ``init(acc, blk, start, m)``, ``update(acc, blk, start, m, n)``, ``finish(acc, blk, start, m, n)``.
    ``radius``: whether the update reads ``blk.br`` (the driver then steps with
    :func:`~.stepper.step_rb`, forward only; else with :func:`~.stepper.step`, which skips it).
    Returns ``cls``."""
    _ACCUMULATORS[cls] = (init, update, finish, radius)
    return cls


def _impl(acc, k):
    if isinstance(acc, types.BaseNamedTuple) and acc.instance_class in _ACCUMULATORS:
        return _ACCUMULATORS[acc.instance_class][k]
    return None


def acc_init(acc, blk, start, m):
    raise NotImplementedError("acc_init is for numba-compiled code")


def acc_update(acc, blk, start, m, n):
    raise NotImplementedError("acc_update is for numba-compiled code")


def acc_finish(acc, blk, start, m, n):
    raise NotImplementedError("acc_finish is for numba-compiled code")


def advance(acc, kernel, blk, m, forward):
    """The period of the driver's loop: :func:`~.stepper.step_rb` for an accumulator that reads
    ``blk.br`` (forward only), else :func:`~.stepper.step` -- chosen by the accumulator's type,
    so that a kernel compiles one lane loop (njit only)."""
    raise NotImplementedError("advance is for numba-compiled code")


@overload(advance, inline="always", jit_options=_DRIVE)
def _ov_advance(acc, kernel, blk, m, forward):
    if not (isinstance(acc, types.BaseNamedTuple) and acc.instance_class in _ACCUMULATORS):
        return None
    if _ACCUMULATORS[acc.instance_class][3]:
        def with_radius(acc, kernel, blk, m, forward):
            if not forward:
                raise ValueError("this accumulator reads the bulk radius: forward periods only")
            step_rb(kernel, blk, m)
        return with_radius

    def plain(acc, kernel, blk, m, forward):
        step(kernel, blk, m, forward)
    return plain


@overload(acc_init, inline="always", jit_options=_DRIVE)
def _ov_init(acc, blk, start, m):
    f = _impl(acc, 0)
    if f is not None:
        return lambda acc, blk, start, m: f(acc, blk, start, m)
    return None


@overload(acc_update, inline="always", jit_options=_DRIVE)
def _ov_update(acc, blk, start, m, n):
    f = _impl(acc, 1)
    if f is not None:
        return lambda acc, blk, start, m, n: f(acc, blk, start, m, n)
    return None


@overload(acc_finish, inline="always", jit_options=_DRIVE)
def _ov_finish(acc, blk, start, m, n):
    f = _impl(acc, 2)
    if f is not None:
        return lambda acc, blk, start, m, n: f(acc, blk, start, m, n)
    return None


@numba.njit(**_DRIVE)
def _block_run(kernel, R, rows, seeds, n_periods, acc, blk, start):
    m = load(blk, seeds, rows, R, start)
    acc_init(acc, blk, start, m)
    forward = n_periods >= 0
    N = abs(n_periods)
    for n in range(1, N + 1):
        advance(acc, kernel, blk, m, forward)
        acc_update(acc, blk, start, m, n)
    acc_finish(acc, blk, start, m, N)


@numba.njit(**_DRIVE)
def drive(kernel, R, rows, seeds, n_periods, acc):
    """Every tracer through ``|n_periods|`` periods of ``kernel``, block by block (module doc)."""
    blk = new_block(kernel)
    for start in range(0, seeds.shape[0], BLOCK):
        _block_run(kernel, R, rows, seeds, n_periods, acc, blk, start)


@numba.njit(parallel=True, **_DRIVE)
def drive_parallel(kernel, R, rows, seeds, n_periods, acc):
    """:func:`drive` with the blocks spread over threads (numba ``prange``): only for
    accumulators that write per tracer (no sums across tracers), and not inside dask workers."""
    nb = (seeds.shape[0] + BLOCK - 1) // BLOCK
    for b in numba.prange(nb):
        blk = new_block(kernel)
        _block_run(kernel, R, rows, seeds, n_periods, acc, blk, b * BLOCK)


# --- iterate and orbit: the accumulators of ts.iterate / ts.orbit ----------------------
#: ``out[t] = Phi^n(seeds[t])`` (``out``: the lanes' dtype), ``status[t]`` its failure code.
Final = namedtuple("Final", ("out", "status"))
#: ``out[t, k] = Phi^{±k}(seeds[t])``, ``k = 0..N``, and ``status[t]``.
Path = namedtuple("Path", ("out", "status"))


@numba.njit(**_INLINE)
def _nothing(acc, blk, start, m):
    pass


@numba.njit(**_INLINE)
def _nothing_n(acc, blk, start, m, n):
    pass


@numba.njit(**_INLINE)
def _final_finish(acc, blk, start, m, n):
    for j in range(m):
        acc.status[start + j] = blk.status[j]
        acc.out[start + j, 0] = blk.x[j]
        acc.out[start + j, 1] = blk.y[j]
        acc.out[start + j, 2] = blk.z[j]


@numba.njit(**_INLINE)
def _path_store(acc, blk, start, m, n):
    for j in range(m):
        acc.out[start + j, n, 0] = blk.x[j]
        acc.out[start + j, n, 1] = blk.y[j]
        acc.out[start + j, n, 2] = blk.z[j]


@numba.njit(**_INLINE)
def _path_init(acc, blk, start, m):
    _path_store(acc, blk, start, m, 0)


@numba.njit(**_INLINE)
def _path_finish(acc, blk, start, m, n):
    for j in range(m):
        acc.status[start + j] = blk.status[j]


accumulator(Final, _nothing, _nothing_n, _final_finish, radius=False)
accumulator(Path, _path_init, _path_store, _path_finish, radius=False)


@numba.njit(**_JIT)
def iterate_records(kernel, R, rows, seeds, n_periods, out, status):
    """``out[t] = Phi^n(seeds[t])`` under ``kernel`` with protocol ``R[rows[t]]``;
    ``status[t]`` the tracer's failure code (0 ok)."""
    drive(kernel, R, rows, seeds, n_periods, Final(out, status))


@numba.njit(cache=True, parallel=True, **_DRIVE)
def iterate_records_parallel(kernel, R, rows, seeds, n_periods, out, status):
    """:func:`iterate_records` on threads (:func:`drive_parallel`)."""
    drive_parallel(kernel, R, rows, seeds, n_periods, Final(out, status))


@numba.njit(**_JIT)
def orbit_records(kernel, R, rows, seeds, n_periods, out, status):
    """``out[t, k] = Phi^{±k}(seeds[t])`` for ``k = 0..|n_periods|``."""
    drive(kernel, R, rows, seeds, n_periods, Path(out, status))
