"""escape_rate's final step in numba (finish_rows) against the numpy reference (finish_numpy).

The numpy functions of ``tumblerstudy.scenes.escape_estimators`` (window_rate, dispersion_fit,
median_stderr, first_passage_median) were the output's final step up to this change; they stay
as the independent reference.  Where both sides do the same arithmetic (medians, the histogram
quantiles, fractions, the NaN padding) the numbers must be equal bit for bit.  The two least-
squares fits differ in method -- LAPACK's SVD (np.linalg.lstsq, np.polyfit) against closed-form
centred sums -- and both are backward stable, so they agree to a few ulps times the condition
number of the design (the lags 1..L, L <= 60 here): rtol 1e-12, with an absolute floor on the
fit's own scale (max MSD for D, 1 for R^2, the size of log MSD for the exponent) because a flat
MSD has D and exponent 0 +- round-off.
"""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from tumblerstudy.scenes import escape
from tumblerstudy.scenes.escape_estimators import NBINS, NSTAT, STATS, finish_numpy, hist_quantile
from tumblerstudy.scenes.escape_finish import finish_rows

PNAMES = ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")
FITS = ("escape_diffusion", "escape_diffusion_r2", "escape_msd_exponent")


def _assert_same(new, ref, msd, where=""):
    """Bit-equality except the three least-squares numbers (see the module docstring)."""
    for k, v in ref.items():
        a, b = np.asarray(new[k]), np.asarray(v)
        assert a.shape == b.shape, (where, k)
        if k not in FITS:
            np.testing.assert_array_equal(a, b, err_msg=f"{where} {k}")
            continue
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=f"{where} {k} NaN")
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = {"escape_diffusion": np.nanmax(np.abs(msd), axis=1, initial=0.0),
                     "escape_diffusion_r2": np.ones(len(b)),
                     "escape_msd_exponent": np.nanmax(np.abs(np.log(np.where(msd > 0, msd, 1.0))),
                                                      axis=1, initial=1.0)}[k]
        ok = ~np.isnan(b)
        err = np.abs(a[ok] - b[ok])
        tol = 1e-12 * np.maximum(np.abs(b[ok]), scale[ok])
        assert np.all(err <= tol), (where, k, float(np.max(err / np.maximum(tol, 1e-300))))


def _run_finish(slope, stderr, maxdev, fpt, hist, msd_sum, window, tol, lags):
    m, nt = slope.shape
    stats = np.empty((NSTAT, m))
    msd_out = np.empty((m, lags))
    fpt_out = np.empty(m * nt)
    h, s = hist.copy(), msd_sum.copy()
    finish_rows(0, nt, slope.ravel(), stderr.ravel(), maxdev.ravel(), fpt.ravel(), h, s,
                float(window), tol, 10.0, stats, msd_out, fpt_out, True)
    assert not h.any() and not s.any()                 # cleared for the next slice
    out = dict(zip(STATS, stats))
    out.update(escape_slope=slope, escape_msd=msd_out,
               escape_first_passage_tracer=fpt_out.reshape(m, nt))
    return out


def _random_hist(rng, m):
    """Histograms of every shape the lanes can produce, and the awkward ones."""
    hist = np.zeros((m, NBINS), dtype=np.int64)
    for j in range(m):
        kind = j % 8
        n = int(rng.choice([1, 2, 3, 4, 5, 10, 11, 99, 100, 1000, 12345]))
        if kind == 0:
            continue                                        # no windows at all
        if kind == 1:
            hist[j, 0] = n                                  # all below 1e-20 (symmetric case)
        elif kind == 2:
            hist[j, int(rng.integers(1, NBINS))] = n        # one bin
        elif kind == 3:                                     # two bins, n/2 each: tie at the median
            b = np.sort(rng.choice(np.arange(1, NBINS), 2, replace=False))
            hist[j, b[0]] += n
            hist[j, b[1]] += n
        elif kind == 4:                                     # part round-off, part real
            hist[j, 0] = n
            hist[j, rng.integers(1400, 1900, n)] += 1
        elif kind == 5:
            hist[j, NBINS - 1] = n                          # the top bin
            hist[j, rng.integers(1, NBINS, 3)] += 1
        else:                                               # a spread around a centre
            c = rng.integers(200, NBINS - 200)
            b = np.clip(np.round(rng.normal(c, rng.uniform(1, 80), n)), 0, NBINS - 1)
            np.add.at(hist[j], b.astype(int), 1)
    return hist


def _random_msd(rng, m, L, nt):
    n = np.arange(1, L + 1, dtype=float)
    msd = np.empty((m, L))
    for j in range(m):
        kind = j % 6
        if kind == 0:
            msd[j] = rng.uniform(0, 1e-32, L)               # round-off only (symmetric case)
        elif kind == 1:
            msd[j] = 0.0                                    # exact zeros
        elif kind == 2:                                     # onset: zero for a few lags
            msd[j] = np.where(n > rng.integers(0, L + 1), 1e-6 * n ** rng.uniform(1, 2), 0.0)
        elif kind == 3:                                     # levels off
            msd[j] = 2.5e-2 * (1 - np.exp(-n / rng.uniform(1, 30)))
        elif kind == 4:                                     # just above the round-off limit
            msd[j] = 1e-24 * (1 + rng.uniform(0, 2, L))
        else:
            msd[j] = rng.uniform(0, 1, L) * 10.0 ** rng.uniform(-10, 0)
    return msd * nt                                         # the lanes hand over sums


@pytest.mark.parametrize("nt", [1, 2, 3, 4, 5, 20, 33])
@pytest.mark.parametrize("L", [0, 1, 2, 3, 7, 50])
def test_finish_rows_equals_numpy_reference_on_random_inputs(nt, L):
    rng = np.random.default_rng(1000 * nt + L)
    m = 48
    slope = rng.normal(0, 1e-3, (m, nt)) * 10.0 ** rng.integers(-12, 1, (m, 1))
    slope[::7, 0] = 0.0
    stderr = np.abs(rng.normal(0, 1e-4, (m, nt)))
    if nt > 2:
        slope[5, 1] = np.nan                                # a failed tracer poisons its row
        stderr[11, 2] = np.nan
    maxdev = np.abs(slope) * rng.uniform(0, 1000, (m, nt))
    tol = 1e-6
    maxdev[3, 0] = tol                                      # on the tolerance: not an escape
    fpt = rng.integers(0, 500, (m, nt)).astype(float)
    leave = rng.uniform(0, 1, (m, 1))                       # share that never leave, per row
    fpt[rng.uniform(0, 1, (m, nt)) < leave] = -1.0
    fpt[0] = -1.0                                           # none leaves
    fpt[1, : (nt + 1) // 2] = -1.0                          # half (or more) never leave
    fpt[1, (nt + 1) // 2:] = 3.0
    hist = _random_hist(rng, m)
    msd = _random_msd(rng, m, L, nt)
    for window in (1, 10, 7):
        new = _run_finish(slope, stderr, maxdev, fpt, hist, msd, window, tol, max(L, 3) + 2)
        ref = finish_numpy(slope, stderr, maxdev, fpt, hist, msd / nt, window, tol, max(L, 3) + 2)
        _assert_same(new, ref, msd / nt, f"nt={nt} L={L} w={window}")


def test_histogram_quantiles_are_the_reference_bit_for_bit():
    """The median and the standard-error ranks read from the histogram: same bin, same
    geometric interpolation inside it, same pow (10.0 ** x) as hist_quantile."""
    rng = np.random.default_rng(5)
    hist = _random_hist(rng, 400)
    new = _run_finish(np.zeros((400, 1)), np.zeros((400, 1)), np.zeros((400, 1)),
                      np.zeros((400, 1)), hist, np.zeros((400, 0)), 1, 1.0, 3)
    for j in range(400):
        n = int(hist[j].sum())
        if n == 0:
            assert np.isnan(new["escape_window_rate"][j])
            continue
        assert new["escape_window_rate"][j] == hist_quantile(hist[j], [(n - 1) / 2.0])[0]


CASES = [  # (knobs, grid) -- grid: (eps_z, eps_x/eps_z ratios, rbar)
    ({"tracers": 2, "periods": 4}, (0.15, [1.0, 1.05, 1.2], 0.9)),
    ({"tracers": 1, "periods": 40, "window": 3}, (0.15, [1.1], 0.9)),
    ({"tracers": 3, "periods": 6, "window": 10, "dispersion_periods": 50}, (0.15, [1.02, 1.1],
                                                                             0.7)),
    ({"tracers": 20, "periods": 120, "band": 0.02, "estimator": "slope"}, (0.15, [1.0, 1.01, 1.1],
                                                                           0.9)),
    ({"tracers": 4, "periods": 2, "dispersion_periods": 3}, (0.3, [1.0, 1.3], 0.8)),
    ({"tracers": 7, "periods": 60, "seeding": "uniform", "band": 0.05}, (0.15, [1.05, 1.2], 0.6)),
]


def _grid(ez, ratios, rbar):
    m = len(ratios)
    return {"eps_z": np.full(m, ez), "eps_x": ez * np.asarray(ratios, dtype=float),
            "theta_z": np.full(m, math.pi), "theta_x": np.full(m, math.pi),
            "rbar": np.full(m, rbar)}


@pytest.mark.parametrize("knobs, grid", CASES)
def test_compute_chunk_equals_the_numpy_path(knobs, grid):
    """Real lane outputs: the symmetric case (round-off MSD, nobody leaves the band), periods
    shorter than a window and than dispersion_periods, 1..20 tracers, both estimators."""
    params = _grid(*grid)
    new = escape._compute_chunk(params, knobs, None)
    ref = escape._compute_chunk_numpy(params, knobs, None)
    assert set(new) == set(ref)
    _assert_same(new, ref, ref["escape_msd"], str(knobs))


def test_symmetric_case_exercises_the_round_off_rules():
    new = escape._compute_chunk(_grid(0.15, [1.0], 0.9), {"tracers": 5, "periods": 80}, None)
    assert np.nanmax(new["escape_msd"]) <= 1e-24
    assert np.isnan(new["escape_msd_exponent"][0]) and np.isnan(new["escape_diffusion_r2"][0])
    assert new["escape_never_left"][0] == 1.0 and np.isnan(new["escape_first_passage"][0])


@pytest.mark.parametrize("method,lanes", [(None, "auto"), (None, "numba"), ({"kind": "exact32"}, "auto"),
                                          ({"kind": "dopri5", "rtol": 1e-6, "atol": 1e-8}, "auto")])
def test_row_slices_are_bit_identical_to_one_call(method, lanes):
    """(exact at this size runs the numpy lanes with lanes="auto", the Numba driver with "numba")"""
    params = _grid(0.15, np.linspace(1.0, 1.2, 7), 0.9)
    P = np.column_stack([params[p] for p in PNAMES])
    args = (3, 12, "transect", 5, 0.01, 8, 1e-6, method)
    one = escape.chunk_statistics(P, *args, slice_rows=len(P), lanes=lanes)
    for rows in (1, 2, 3):
        sl = escape.chunk_statistics(P, *args, slice_rows=rows, lanes=lanes)
        for k in one:
            np.testing.assert_array_equal(sl[k], one[k], err_msg=f"{k} slice_rows={rows}")


def test_working_memory_is_per_slice_not_per_chunk():
    """4000 grid points: one histogram for the whole chunk would be 65 MB; the slices keep
    the peak at the outputs plus one slice's histogram (SLICE_ROWS x NBINS int64, 8 MB)."""
    params = _grid(0.15, np.full(4000, 1.1), 0.9)
    kn = {"tracers": 1, "periods": 2, "dispersion_periods": 3}
    escape._compute_chunk({k: v[:2] for k, v in params.items()}, kn, None)
    tracemalloc.start()
    try:
        escape._compute_chunk(params, kn, None)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    hist_slice = escape.SLICE_ROWS * NBINS * 8
    assert peak < hist_slice + 2e6, peak                    # outputs: ~20 x 4000 float64
    assert 4000 * NBINS * 8 > 5 * peak
