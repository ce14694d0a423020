"""The tracer outputs on the GPU: ``escape_rate``, ``poincare`` and ``mixing`` as accumulators of
the CUDA driver (:mod:`tumblerstudy.model.backends.cuda`), reductions over tracers on the device.

Each output's per-tracer science is its CPU source, compiled for the device by
:func:`tumblerstudy.model.backends.cuda_source.device`:
the escape statistics' Welford update, slope and histogram bin
(:mod:`tumblerstudy.scenes.escape`), the mixing cell of a point and the intensity of a period
(:mod:`tumblerstudy.dynamics.mixing`).  What comes back per grid point:

* ``escape_rate``: the per-tracer numbers that are output variables themselves (slope, its
  standard error, max deviation, first passage); the window-change histogram and the MSD sums
  are reduced over tracers on the device (atomic adds).  The per-point finish (medians,
  quantiles, dispersion fit) is :func:`~tumblerstudy.scenes.escape_finish.finish_rows`,
  the CPU step of the CPU path, so both backends give the same variables from the same sums;
* ``poincare``: the stored positions (the output itself) and their bulk radii;
* ``mixing``: ``I(n)``, its floor and the count per period -- the bin counts of every period
  are atomic adds on the device and the intensity of each (point, period) is one thread.

Layer: the outputs' layer (it imports the outputs and :mod:`tumblerstudy.dynamics` at first
use, and the model's CUDA backend below it).  Not imported by the output registry's loader
(the leading underscore) nor by any CPU path: :mod:`tumblerstudy.scenes.gpu` is its light
facade (which outputs have a GPU path, ``compute_chunk``), importing it on first use.
"""

from __future__ import annotations

import types as pytypes

import numpy as np
from numba import cuda
from numba import float64 as f64     # numba's float() keeps float32: the sums are float64

from ..protocol import EPS_X, EPS_Z, THETA_X, THETA_Z, param_record
from ..model.closed_form import bulk_radius_bf
from ..model.stepper import ClosedForm
from ..model.backends.cuda import (THREADS, DeviceAccumulator, _period, blocks, launch, lane_dtype,
                                   require)
from ..model.backends.cuda_source import device

_SCI = {}
#: The outputs' functions the accumulators below call: bound in each accumulator's globals at
#: first use (:func:`_with_science`), so that importing this module imports no output.
_welford = _finish = _hist_bin = _cell_bf = _companions = _tangent_update = None


def _science():
    """The outputs' njit functions compiled for the device (imported at first use)."""
    if not _SCI:
        from ..dynamics import lyapunov as ly
        from ..dynamics import mixing as mx
        from . import escape as es

        _SCI.update(welford=es._welford, finish=es._finish, hist_bin=es._hist_bin,
                    cell=mx._cell_bf, intensity=mx.intensity, companions=ly._companions,
                    tangent=ly._tangent_update)
    return _SCI


# --- escape_rate -------------------------------------------------------------------------
# out = (rbar[row], slope[t], stderr[t], maxdev[t], fpt[t], hist[row, bin], msd[row, lag],
#        iconf = [window], fconf = [delta]);  st = (r0, md, cnd, m2d, dmax, fp, rw, k, mn, m2n)
def _esc_sample(out, st, row, n, r):
    """Fold ``r_n = r`` into the tracer's sums (escape._acc_update for one lane)."""
    r0, md, cnd, m2d, dmax, fp, rw, k, mn, m2n = st
    d = r - r0
    k, mn, md, cnd, m2n, m2d, dmax = _welford(k, mn, md, cnd, m2n, m2d, dmax, float(n), d)
    if fp < 0.0 and abs(r - out[0][row]) > out[8][0]:
        fp = float(n)
    msd = out[6]
    if n <= msd.shape[1]:
        cuda.atomic.add(msd, (row, n - 1), d * d)
    if n % out[7][0] == 0:
        cuda.atomic.add(out[5], (row, _hist_bin(abs(r - rw))), 1)
        rw = r
    return r0, md, cnd, m2d, dmax, fp, rw, k, mn, m2n


def _esc_init(out, t, row, x, y, z, ez):
    r0 = f64(bulk_radius_bf(x, y, z, ez))
    return r0, 0.0, 0.0, 0.0, 0.0, -1.0, r0, 1.0, 0.0, 0.0


def _esc_update(out, st, t, row, n, x, y, z, rb):
    if n >= 2:                     # rb = r_{n-1}: the bulk radius before this period
        st = _esc_sample(out, st, row, n - 1, f64(rb))
    return st


def _esc_finish(out, st, t, row, N, x, y, z, ez):
    if N >= 1:
        st = _esc_sample(out, st, row, N, f64(bulk_radius_bf(x, y, z, ez)))
    r0, md, cnd, m2d, dmax, fp, rw, k, mn, m2n = st
    b, se = _finish(k, cnd, m2n, m2d)
    out[1][t] = b
    out[2][t] = se
    out[3][t] = dmax
    out[4][t] = fp


# --- poincare ----------------------------------------------------------------------------
# out = (store[k], pos[t, k, 3], rad[t, k]);  st = the index of the next stored period
def _store_pos(out, st, t, n, x, y, z):
    store = out[0]
    if st < store.shape[0] and n == store[st]:
        out[1][t, st, 0] = x
        out[1][t, st, 1] = y
        out[1][t, st, 2] = z


def _poi_init(out, t, row, x, y, z, ez):
    _store_pos(out, 0, t, 0, x, y, z)
    return 0


def _poi_update(out, st, t, row, n, x, y, z, rb):
    store = out[0]
    if st < store.shape[0] and n - 1 == store[st]:   # rb = r(X_{n-1}) of the stored X_{n-1}
        out[2][t, st] = rb
        st += 1
    _store_pos(out, st, t, n, x, y, z)
    return st


def _poi_finish(out, st, t, row, N, x, y, z, ez):
    store = out[0]
    if st < store.shape[0] and N == store[st]:
        out[2][t, st] = bulk_radius_bf(x, y, z, ez)


# --- mixing ------------------------------------------------------------------------------
# out = (species[t], lay[row, 8], cnt[row, n, cell], cnt1[row, n, cell])
def _bin(out, t, row, n, x, y, z):
    L = out[1]
    c = _cell_bf(f64(x), f64(y), f64(z), L[row, 0], L[row, 1], L[row, 2], L[row, 3],
                 L[row, 4], L[row, 5], L[row, 6], L[row, 7])
    if c >= 0.0:
        cuda.atomic.add(out[2], (row, n, int(c)), 1)
        cuda.atomic.add(out[3], (row, n, int(c)), out[0][t])


def _mix_init(out, t, row, x, y, z, ez):
    _bin(out, t, row, 0, x, y, z)
    return 0


def _mix_update(out, st, t, row, n, x, y, z, rb):
    _bin(out, t, row, n, x, y, z)
    return st


def _mix_finish(out, st, t, row, N, x, y, z, ez):
    pass


# --- lyapunov -----------------------------------------------------------------------------
# out = (v0[t, 3], checkpoints[k], hist[t, k], final[t, 3], R[row, NPARAM], [h]);
# st = (X_{n-1}, v, log sum, next checkpoint).  The companions X_{n-1} +- h v advance by the
# same period as the tracer; lyapunov's own _companions and _tangent_update run on 1-lane
# local arrays (the same source as its CPU block loop).
def _lya_init(out, t, row, x, y, z, ez):
    v0 = out[0]
    return x, y, z, v0[t, 0], v0[t, 1], v0[t, 2], 0.0, 0


def _lya_update(out, st, t, row, n, x, y, z, rb):
    xp, yp, zp, vx, vy, vz, ls, k = st
    R = out[4]
    h = out[5][0]
    a = cuda.local.array(13, f64)
    a[0] = xp
    a[1] = yp
    a[2] = zp
    a[3] = vx
    a[4] = vy
    a[5] = vz
    a[12] = ls
    _companions(a[0:1], a[1:2], a[2:3], a[3:4], a[4:5], a[5:6], a[6:7], a[7:8], a[8:9],
                a[9:10], a[10:11], a[11:12], 1, h)
    ez, ex, tz, tx = R[row, EPS_Z], R[row, EPS_X], R[row, THETA_Z], R[row, THETA_X]
    a[6], a[7], a[8], r = _period(a[6], a[7], a[8], ez, ex, tz, tx)
    a[9], a[10], a[11], r = _period(a[9], a[10], a[11], ez, ex, tz, tx)
    _tangent_update(a[3:4], a[4:5], a[5:6], a[6:7], a[7:8], a[8:9], a[9:10], a[10:11],
                    a[11:12], 1, h, a[12:13])
    ck = out[1]
    while k < ck.shape[0] and ck[k] == n:
        out[2][t, k] = a[12] / n
        k += 1
    return x, y, z, a[3], a[4], a[5], a[12], k


def _lya_finish(out, st, t, row, N, x, y, z, ez):
    out[3][t, 0] = x
    out[3][t, 1] = y
    out[3][t, 2] = z


_ACCS = {}
_LOCAL = {}
#: The helpers above that the accumulators call (made device code with them).
_HELPERS = ("_esc_sample", "_store_pos", "_bin")


def _with_science(f):
    """``f`` as device code, with the outputs' functions and the helpers it calls bound."""
    if f.__name__ not in _LOCAL:
        g = dict(f.__globals__)
        sci = _science()
        g.update(_welford=sci["welford"], _finish=sci["finish"], _hist_bin=sci["hist_bin"],
                 _cell_bf=sci["cell"], _companions=sci["companions"],
                 _tangent_update=sci["tangent"], _period=device(_period))
        for h in _HELPERS:
            if h in f.__code__.co_names:
                g[h] = _with_science(globals()[h])
        _LOCAL[f.__name__] = device(pytypes.FunctionType(f.__code__, g, f.__name__,
                                                         f.__defaults__))
    return _LOCAL[f.__name__]


def accumulator(name):
    """The device accumulators of the outputs (``"escape"``, ``"poincare"``, ``"mixing"``)."""
    if not _ACCS:
        for nm, fns in (("escape", (_esc_init, _esc_update, _esc_finish)),
                        ("poincare", (_poi_init, _poi_update, _poi_finish)),
                        ("mixing", (_mix_init, _mix_update, _mix_finish)),
                        ("lyapunov", (_lya_init, _lya_update, _lya_finish))):
            _ACCS[nm] = DeviceAccumulator(nm, *(_with_science(f) for f in fns))
    return _ACCS[name]


# --- host side: the same inputs and results as the CPU functions --------------------------
def escape_chunk_statistics(P, tracers, periods, seeding, window, delta, lags, tolerance,
                            method=None):
    """:func:`tumblerstudy.scenes.escape.chunk_statistics` on the GPU: every variable of
    ``escape_rate`` except the estimator's choice, for the rows of ``P`` (``(m, 5)``)."""
    from . import escape as es
    from .escape_estimators import NBINS, NSTAT, STATS
    from .escape_finish import finish_rows

    require()
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
    es._check_points(P)
    k = es.resolve_method(method).kernel
    lane_dtype(k)                                   # the closed forms only, else one line
    m, nt, L = P.shape[0], int(tracers), int(min(lags, periods))
    seeds = es._seed_all(P, nt, es.SEEDINGS.index(seeding))
    rows = np.repeat(np.arange(m, dtype=np.int64), nt)
    flat = [np.empty(m * nt) for _ in range(4)]
    hist = np.zeros((m, NBINS), dtype=np.int64)
    msd = np.zeros((m, L))
    out = (P[:, 4].copy(), *flat, hist, msd, np.array([int(window)], dtype=np.int64),
           np.array([float(delta)]))
    launch(accumulator("escape"), k, param_record(*P[:, :4].T), rows, seeds, int(periods), out)
    stats = np.empty((NSTAT, m))
    msd_out = np.empty((m, int(lags)))
    fpt_out = np.empty(m * nt)
    finish_rows(0, nt, *flat, hist, msd, float(window), float(tolerance), 10.0, stats, msd_out,
                fpt_out, False)
    res = dict(zip(STATS, stats))
    res["escape_slope"] = flat[0].reshape(m, nt)
    res["escape_msd"] = msd_out
    res["escape_first_passage_tracer"] = fpt_out.reshape(m, nt)
    return res


def escape_compute_chunk(params, knobs, method=None):
    """``escape_rate``'s ``compute_chunk`` on the GPU (the engine's hook)."""
    from . import escape as es

    knobs, P, w, _fill = es._chunk_inputs(params, knobs)
    r = escape_chunk_statistics(P, knobs["tracers"], knobs["periods"], knobs["seeding"], w,
                                knobs["band"], knobs["dispersion_periods"], knobs["tolerance"],
                                method)
    return es._with_estimator(knobs, r)


def poincare_points(P, knobs, method=None):
    """:func:`tumblerstudy.scenes.poincare.poincare_points` on the GPU (no ``part``):
    ``(position (m, tracers, stored, 3), bulk_radius (m, tracers, stored))``, float64."""
    from ..protocol import rbar_message, rbar_violation
    from . import poincare as po

    require()
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
    if not np.isfinite(P).all():
        raise ValueError("poincare: parameters must be finite")
    mode, nt = po.SEEDINGS.index(knobs["seeding"]), po.n_tracers(knobs)
    seeds_in = np.zeros((1, 3))
    if mode < 2:
        j = rbar_violation(P[:, 4], P[:, 0], P[:, 1], strict=True)
        if j is not None:
            raise ValueError("poincare: " + rbar_message(P[j, 4], P[j, 0], P[j, 1], True,
                                                         "poincare seeding on the shell"))
    else:
        seeds_in = np.ascontiguousarray(np.asarray(knobs["points"], dtype=float).reshape(-1, 3))
    meth = po.resolve_method(method)
    dt = lane_dtype(meth.kernel)
    store = po.stored_periods(knobs)
    m, nk = P.shape[0], store.size
    seeds = po._seed_all(P, param_record(*P[:, :4].T), seeds_in, nt, mode)
    pos = np.empty((m * nt, nk, 3), dtype=dt)
    rad = np.empty((m * nt, nk), dtype=dt)
    launch(accumulator("poincare"), meth.kernel, param_record(*P[:, :4].T),
           np.repeat(np.arange(m, dtype=np.int64), nt), seeds, int(store[-1]) if nk else 0,
           (store, pos, rad))
    out = pos.reshape(m, nt, nk, 3).astype(np.float64)
    rad = rad.reshape(m, nt, nk).astype(np.float64)
    if meth.entry.round_positions is not None:        # exact32: as the CPU path does
        meth.round_positions(out)
        po._bulk_radius_kernel(P[:, 0].copy(), out, rad)
    return out, rad


def _mixing_inputs(row, tracers, bins, layout, split, domain, radial, seed):
    """Seeds, species, layout and bowl of one point: the inputs
    :func:`tumblerstudy.dynamics.mixing.segregation_curve` prepares (same checks, same draws)."""
    from ..dynamics import mixing as mx

    ez, ex, tz, tx, rbar = (float(v) for v in row)
    if domain not in mx.DOMAINS:
        raise ValueError(f"domain must be one of {mx.DOMAINS}, got {domain!r}")
    rng = np.random.default_rng(seed)
    if domain == "surface":
        if ez != ex:
            raise ValueError(f"domain='surface' needs the symmetric case eps_z == eps_x, got "
                             f"eps_z={ez:g}, eps_x={ex:g}; use domain='volume'")
        if not ez < rbar <= 1.0:
            raise ValueError(f"domain='surface' needs eps < rbar <= 1 (a bowl below the layer), "
                             f"got rbar={rbar}, eps={ez:g}")
        lay = mx.make_layout(bins, layout, h_min=mx.bowl_h_min(rbar, ez))
        pts, bowl = mx.seed_surface(tracers, rbar, ez, rng), ez
    else:
        lay = mx.make_layout(bins, layout, radial=radial)
        pts, bowl = mx.seed_volume(tracers, lay, rng), 0.0
    bm = lay.band_m
    K = bm.shape[0]
    tab = (lay.h_edges[0], float(K), float(bm[0]), float(bm[0] - bm[1]) if K > 1 else 0.0,
           float(lay.angular), float(lay.radial), float(lay.angular), bowl)
    return np.asarray(pts, dtype=np.float64), mx.species_of(pts, split), lay, np.array(tab)


_INTENSITY = []


def _intensity_kernel():
    if not _INTENSITY:
        intensity = device(_science()["intensity"])

        def intensity_kernel(cnt, cnt1, I, fl, count):
            i = cuda.grid(1)
            if i < cnt.shape[0] * cnt.shape[1]:
                row = i // cnt.shape[1]
                n = i - row * cnt.shape[1]
                a, b, B, N = intensity(cnt[row, n], cnt1[row, n])
                I[row, n] = a
                fl[row, n] = b
                count[row, n] = N

        _INTENSITY.append(cuda.jit(intensity_kernel))
    return _INTENSITY[0]


def segregation_curves(P, *, tracers=20000, bins=200, periods=100, layout="rings", split="x",
                       domain="surface", radial=5, seed=0, method="exact"):
    """:func:`tumblerstudy.dynamics.mixing.segregation_curve` of every row of ``P``
    (``eps_z, eps_x, theta_z, theta_x, rbar``) in one launch: ``{"I", "floor", "count"}``, each
    ``(m, periods + 1)``, and ``"layouts"``.  Bin counts and intensities stay on the device."""
    from ..model.integrators import get_method

    require()
    k = get_method(method).kernel
    lane_dtype(k)
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
    m = P.shape[0]
    ins = [_mixing_inputs(r, tracers, bins, layout, split, domain, radial, seed) for r in P]
    C = max(i[2].n_cells for i in ins)
    seeds = np.concatenate([i[0] for i in ins])
    species = np.concatenate([i[1] for i in ins]).astype(np.int32)
    cnt = np.zeros((m, periods + 1, C), dtype=np.int32)
    d = launch(accumulator("mixing"), k, param_record(*P[:, :4].T),
               np.repeat(np.arange(m, dtype=np.int64), tracers), seeds, int(periods),
               (species, np.stack([i[3] for i in ins]), cnt, cnt.copy()), copy_back=False)
    res = {"I": np.empty((m, periods + 1)), "floor": np.empty((m, periods + 1)),
           "count": np.empty((m, periods + 1), dtype=np.int64)}
    dres = [cuda.to_device(res[v]) for v in ("I", "floor", "count")]
    _intensity_kernel()[blocks(m * (periods + 1)), THREADS](d[2], d[3], *dres)
    for v, a in zip(("I", "floor", "count"), dres):
        a.copy_to_host(res[v])
    res["layouts"] = [i[2] for i in ins]
    return res


def shell_exponents(P, tracers, periods, seeding="uniform", h=None):
    """:func:`tumblerstudy.scenes.lyapunov.shell_exponents` on the GPU (method ``exact``):
    ``(history (m, tracers, k), checkpoints (k,))``, every row's tracers in one launch."""
    from ..dynamics import lyapunov as ly
    from . import escape as es
    from . import lyapunov as sl

    require()
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
    sl._check(P)
    h = ly.H_DEFAULT if h is None else float(h)
    ck = ly._checkpoints(periods, None)
    m, mode = P.shape[0], es.SEEDINGS.index(seeding)
    seeds = np.empty((m * tracers, 3))
    for j, (ez, ex, tz, tx, rb) in enumerate(P):
        es.seed_points(rb, max(ez, ex), tracers, mode, seeds[j * tracers:(j + 1) * tracers])
    R = param_record(*P[:, :4].T)
    hist = np.empty((m * tracers, ck.size))
    out = (np.tile(ly._start_vectors(tracers, None), (m, 1)), ck, hist,
           np.empty((m * tracers, 3)), R, np.array([h]))
    launch(accumulator("lyapunov"), ClosedForm(0), R,
           np.repeat(np.arange(m, dtype=np.int64), tracers), seeds, int(ck[-1]), out)
    return hist.reshape(m, tracers, ck.size), ck


# --- the engine's hook: an output's chunk on the GPU ---------------------------------------
def _columns(params):
    return np.column_stack([np.asarray(params[p], dtype=float)
                            for p in ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")])


def poincare_compute_chunk(params, knobs, method=None):
    """``poincare``'s ``compute_chunk`` on the GPU (no ``part``: a GPU task holds whole points)."""
    pos, rad = poincare_points(_columns(params), knobs, method)
    return {"poincare_position": pos, "poincare_bulk_radius": rad}


def mixing_compute_chunk(params, knobs, method=None):
    """``mixing``'s variables for a chunk of points, the curves of all points in one launch; the
    per-point fit is the CPU's (:func:`tumblerstudy.dynamics.mixing.fit_curve`), the variables
    those of :func:`tumblerstudy.scenes.mixing.point`."""
    from ..dynamics import mixing as mx
    from . import mixing as sm

    kind = dict(method or {}).get("kind", "exact")
    res = segregation_curves(_columns(params), tracers=knobs["tracers"], bins=knobs["bins"],
                             periods=knobs["periods"], layout=knobs["layout"],
                             split=knobs["split"], domain=knobs["domain"],
                             radial=knobs["radial"], seed=knobs["seed"], method=kind)
    rows = []
    for I, fl, cnt, lay in zip(res["I"], res["floor"], res["count"], res["layouts"]):
        fit = mx.fit_curve(I, knobs["fit_start"], knobs["fit_end"])
        rows.append({"segregation": I[sm.stored_periods(knobs)], "segregation_final": I[-1],
                     "segregation_floor": fl[-1], "tau": fit["tau"],
                     "tau_stderr": fit["tau_stderr"], "bias": fit["bias"],
                     "bias_stderr": fit["bias_stderr"], "mixing_fit_residual": fit["residual"],
                     "mixing_fit_status": np.int8(fit["status"]),
                     "mixing_counted": np.int64(cnt[-1]), "mixing_bins": np.int64(lay.n_cells)})
    return {k: np.stack([np.asarray(r[k]) for r in rows]) for k in rows[0]}


#: output name -> its chunk on the GPU, with the signature of ``Output.compute_chunk``
CHUNKS = {"escape_rate": escape_compute_chunk, "poincare": poincare_compute_chunk,
          "mixing": mixing_compute_chunk}


def compute_chunk(name, params, knobs, method=None):
    """The chunk of output ``name`` on the GPU (``method``: the ``[method]`` dict, its ``device``
    key ignored); an output without a GPU path is a one-line ``ValueError``."""
    from ._gpu_names import no_gpu_path

    if name not in CHUNKS:
        raise ValueError(no_gpu_path(name))
    fill = np.asarray(params.get("fill", 0.5), dtype=float)
    if np.any(fill != 0.5):
        raise ValueError(f"{name}: device='cuda': fill = {float(fill[fill != 0.5][0]):g} is not on "
                         f"the GPU (its kernels are half full only); use the CPU")
    method = {k: v for k, v in dict(method or {}).items() if k != "device"}
    return CHUNKS[name](params, knobs, method)
