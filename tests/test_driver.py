"""The kernel contract: the driver and its accumulators against plain Python loops over the
scalar maps (every method), the contract doc's minimal accumulator, and the on-disk cache.

References are computed here, tracer by tracer and period by period, from the scalar map of the
method (``exact.period_map``, ``exact32.period_map32`` on float32 scalars, the ODE method's
``Method.period_map``) and the bulk radius of ``dynamics.actions.bulk_action`` (float64) or the float32
closed form; the escape statistics are recomputed in Python with the streamed updates'
operations in their order, so every comparison is exact (bit for bit).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections import namedtuple

import numba
import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy.model import exact32
from tumblerstudy.model.closed_form import bulk_radius_bf
from tumblerstudy.model.driver import accumulator, drive
from tumblerstudy.model.integrators import get_method
from tumblerstudy.model.stepper import BLOCK, block_radius
from tumblerstudy.protocol import param_record
from tumblerstudy.dynamics.actions import bulk_action
from tumblerstudy.dynamics.seeds import seed_points
from tumblerstudy.scenes import escape, poincare

P = np.array([[0.15, 0.165, math.pi, math.pi, 0.9],
              [0.10, 0.12, 2.0, 2.5, 0.8]])
NT = 130                                   # 2 x 130 > BLOCK: a block boundary inside row 1
assert P.shape[0] * NT > BLOCK
METHODS = {"exact": ({}, 12), "exact32": ({}, 12), "rk4": ({"dt": 0.02}, 3)}


def scalar_map(name, settings):
    """``(map(x, y, z, row) -> (x, y, z), radius(x, y, z, row))`` of the method, in Python floats."""
    m = get_method(name, **settings)
    if name == "exact32":
        f = np.float32

        def step(x, y, z, row):
            return tuple(float(v) for v in exact32.period_map32(f(x), f(y), f(z), *map(f, row[:4])))

        def radius(x, y, z, row):
            return float(bulk_radius_bf(f(x), f(y), f(z), f(row[0])))
        return step, radius, f
    pm = m.period_map
    return (lambda x, y, z, row: pm(x, y, z, *row[:4]),
            lambda x, y, z, row: bulk_action(x, y, z, row[0]), float)


def plain(name, settings, nper, seeds_of_row):
    """Positions ``(rows, tracers, nper + 1, 3)`` and radii ``(rows, tracers, nper + 1)``."""
    step, radius, f = scalar_map(name, settings)
    pos = np.empty((P.shape[0], NT, nper + 1, 3))
    rad = np.empty((P.shape[0], NT, nper + 1))
    for j, row in enumerate(P):
        for i, s in enumerate(seeds_of_row(j)):
            x, y, z = (float(f(c)) for c in s)
            for n in range(nper + 1):
                if n:
                    x, y, z = step(x, y, z, row)
                pos[j, i, n] = x, y, z
                rad[j, i, n] = radius(x, y, z, row)
    return pos, rad


def seeds(j, mode=1):
    out = np.empty((NT, 3))
    seed_points(P[j, 4], max(P[j, 0], P[j, 1]), NT, mode, out)
    return out


def welford_reference(r, rbar, window, band):
    """The escape sums of one tracer's radii ``r[0..N]`` with the operations of the streamed
    update (``escape._count`` and ``escape._acc_update``) in their order."""
    k, mn, m2n, md, cnd, m2d, dmax, fp = 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0
    hist, rw = [], r[0]
    for n in range(1, len(r)):
        k += 1.0
        dn = n - mn
        mn += dn / k
        m2n += dn * (n - mn)
        d = r[n] - r[0]
        dd = d - md
        mnew = md + dd / k
        md = mnew
        cnd += dn * (d - mnew)
        m2d += dd * (d - mnew)
        dmax = max(dmax, abs(d))
        if fp < 0.0 and abs(r[n] - rbar) > band:
            fp = float(n)
        if n % window == 0:
            hist.append(escape._hist_bin(abs(r[n] - rw)))
            rw = r[n]
    b = cnd / m2n
    ss = max(m2d - b * cnd, 0.0)
    se = math.sqrt(ss / (k - 2.0) / m2n) if k > 2.0 else math.nan
    return b, se, dmax, fp, hist


@pytest.mark.parametrize("name", sorted(METHODS))
def test_escape_on_the_driver_equals_the_plain_loop_exactly(name):
    settings, nper = METHODS[name]
    window, band, lags = 4, 0.004, 5
    method = {"kind": name, **settings}
    res = escape._raw_statistics(P, NT, nper, "uniform", window, band, lags, method)
    pos, rad = plain(name, settings, nper, seeds)
    for j in range(P.shape[0]):
        hist = np.zeros(escape.NBINS, dtype=np.int64)
        for i in range(NT):
            b, se, dmax, fp, h = welford_reference(rad[j, i], P[j, 4], window, band)
            assert (res["slope"][j, i], res["maxdev"][j, i], res["fpt"][j, i]) == (b, dmax, fp)
            assert res["stderr"][j, i] == se or (math.isnan(se) and math.isnan(res["stderr"][j, i]))
            np.add.at(hist, h, 1)
        np.testing.assert_array_equal(res["hist"][j], hist)
        L = min(lags, nper)
        msd = np.zeros(L)
        for i in range(NT):                       # summed in tracer order, as the lanes do
            msd += (rad[j, i, 1:L + 1] - rad[j, i, 0]) ** 2
        np.testing.assert_array_equal(res["msd"][j], msd / NT)


@pytest.mark.parametrize("name", sorted(METHODS))
def test_poincare_on_the_driver_equals_the_plain_loop_exactly(name):
    settings, nper = METHODS[name]
    knobs = dict(tracers=NT, periods=nper, every=2, first=1, seeding="transect", points=[])
    store = poincare.stored_periods(knobs)
    out, r = poincare.poincare_points(P, knobs, {"kind": name, **settings})
    pos, rad = plain(name, settings, nper, lambda j: seeds(j, 0))
    ref = pos[:, :, store].copy()
    if name == "exact32":                         # stored points rounded into the half-ball,
        get_method(name).round_positions(ref)     # their radii those of the rounded points
        rad = np.array([[[bulk_action(*ref[j, i, k], P[j, 0]) for k in range(store.size)]
                         for i in range(NT)] for j in range(P.shape[0])])
    else:
        rad = rad[:, :, store]
    np.testing.assert_array_equal(out, ref)
    np.testing.assert_array_equal(r, rad)


# --- the minimal accumulator of docs/contract.md, as written there -------------------------
Spread = namedtuple("Spread", ("rmax",))         # rmax[t]: the largest bulk radius of tracer t


@numba.njit(cache=True)
def _spread_init(a, blk, start, m):
    block_radius(blk, m)                         # radius of the seeds
    for j in range(m):
        a.rmax[start + j] = blk.br[j]


@numba.njit(cache=True)
def _spread_update(a, blk, start, m, n):         # blk.br: the radius before period n
    for j in range(m):
        a.rmax[start + j] = max(a.rmax[start + j], blk.br[j])


@numba.njit(cache=True)
def _spread_finish(a, blk, start, m, n):
    block_radius(blk, m)                         # the radius after the last period
    _spread_update(a, blk, start, m, n)


accumulator(Spread, _spread_init, _spread_update, _spread_finish)


@numba.njit(cache=True)
def spread(kernel, R, rows, seeds, n_periods, rmax):
    drive(kernel, R, rows, seeds, n_periods, Spread(rmax))


@pytest.mark.parametrize("name", ["exact", "rk4"])
def test_minimal_accumulator_of_the_contract_doc(name):
    settings, nper = METHODS[name]
    R = param_record(P[:, 0], P[:, 1], P[:, 2], P[:, 3])
    s = np.concatenate([seeds(0), seeds(1)])
    rows = np.repeat(np.arange(2), NT)
    rmax = np.empty(s.shape[0])
    spread(get_method(name, **settings).kernel, R, rows, s, nper, rmax)
    pos, rad = plain(name, settings, nper, seeds)
    np.testing.assert_array_equal(rmax, rad.max(axis=2).ravel())


# --- the on-disk cache ------------------------------------------------------------------------
_CHILD = r"""
import json, math, numpy as np
import tumblerstudy as ts
from tumblerstudy.model import api, driver
from tumblerstudy.dynamics.actions import bulk_action
from tumblerstudy.dynamics.seeds import seed_points
from tumblerstudy.scenes import escape, poincare
P = np.array([[0.15, 0.165, math.pi, math.pi, 0.9]])
api.iterate(np.array([[0.1, -0.5, 0.2]]), (0.15, 0.165, 3.0, 2.0), 2)     # the compiled path
api.iterate(np.array([[0.1, -0.5, 0.2]]), (0.15, 0.165, 3.0, 2.0), 1, method="rk4", dt=0.01)
escape._raw_statistics(P, 3, 4, "transect", 2, 0.01, 2, {"kind": "exact32"})
poincare.poincare_points(P, dict(tracers=2, periods=3, every=1, first=0, seeding="transect",
                                 points=[]), lanes="numba")
stats = {}
for name, d in (("iterate_records", driver.iterate_records), ("escape_run", escape.escape_run),
                ("poincare_run", poincare.poincare_run)):
    stats[name] = [sum(d.stats.cache_hits.values()), sum(d.stats.cache_misses.values()),
                   len(d.signatures)]
print(json.dumps(stats))
"""


def test_a_second_process_loads_the_kernels_from_the_cache_and_does_not_recompile(tmp_path):
    """The method is a record type, not a function argument: numba caches the kernel per
    method type, so a fresh interpreter loads it (cache hits, no miss, nothing compiled).
    A cache folder of its own: a test run in parallel processes cannot rewrite its index."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba_cache"))
    env.pop("NUMBA_DISABLE_JIT", None)
    runs = []
    for _ in range(2):
        p = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True,
                           env=env, timeout=600)
        assert p.returncode == 0, p.stderr[-2000:]
        runs.append(json.loads(p.stdout.strip().splitlines()[-1]))
    second = runs[1]
    assert second["iterate_records"][2] == 2          # two method types: exact, rk4
    for name, (hits, misses, sigs) in second.items():
        assert misses == 0 and hits == sigs >= 1, (name, second, runs[0])
