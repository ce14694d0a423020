"""The Numba side of output ``poincare`` (:mod:`tumblerstudy.scenes.poincare`): seeds, the
accumulator on the driver (:data:`Poincare`), the lane loop :func:`poincare_run` and the bulk
radii of stored points.  Imported on first use, so that declaring the output and running a
small exact study through :mod:`.poincare_numpy` load no Numba."""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np

from ..dynamics.actions import bulk_action
from ..dynamics.seeds import seed_row
from ..model.closed_form_fill import CORNER, OUTSIDE, bulk_radius_fill
from ..model.driver import accumulator, drive
from ..model.stepper import block_radius, flat_rows
from ..protocol import FILL, YS

_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: the per-period accumulator functions are inlined into the driver's loop (no call per period)
_INLINE = dict(_JIT, inline="always")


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
