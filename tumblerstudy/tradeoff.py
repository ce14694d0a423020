"""``tumblerstudy tradeoff``: speed against accuracy of the integration methods (issue 5).

For every method of :mod:`tumblerstudy.model.integrators` and a ladder of its settings
(``dt`` of ``rk4``, ``rtol`` of ``dopri5``, the precision of the exact map) this
measures, side by side, in one run:

``err1_median`` / ``err1_max``, ``err100_median`` / ``err100_max``
    position error ``|Phi_m^n(X) - Phi^n(X)|`` (Euclidean) after 1 and 100 periods
    against the exact float64 map, over the same tracers (uniform in the half-ball),
    for two protocols (dimension ``protocol``): ``symmetric`` (0.15, 0.15, pi, pi) and
    ``nonsymmetric`` (0.15, 0.165, pi, pi; the paper's Fig. psecs_wns (iii)).  Both are
    chaotic on (or off) the shells, so the 100-period error is the 1-period error
    amplified by the map: ``growth100 = err100_median / err1_median`` is reported
    separately, next to ``amplification100``, the median finite-time amplification
    of a 1e-10 perturbation by the *exact* map (a property of the map, not of the
    method).
``drift_median`` / ``drift_max``
    symmetric case: the bulk radius (:func:`tumblerstudy.bulk_radius`, z streamline)
    is conserved by the exact map (paper section 3); per tracer the least-squares
    slope of ``R_n - R_0`` over ``n = 0..drift_periods`` (1000 periods) -- the
    method's spurious radial drift per period.
``escape_rate`` / ``escape_rate_error``
    the ``escape_rate`` output (its own kernel,
    :func:`tumblerstudy.scenes.escape.tracer_statistics`, which honours the method)
    run with each method at the ``escape_case`` grid points, and its absolute
    deviation from the exact value; ``escape_rate_noise`` is the statistical error of
    the exact value (errors below it are not resolved).
``fp_residual_max`` / ``fp_shift_max``
    at the period-one points of the ``fixed_points`` output (constructed type, exact
    map) at the ``fp_case`` grid points: ``|Phi_m(X*) - X*|`` and the shift of the
    period-one curve this implies, the minimum-norm solution ``d`` of
    ``(I - D Phi) d = Phi_m(X*) - X*`` (``D Phi`` the exact Jacobian; its null
    direction along the curve is dropped).
``time_per_tracer_period``
    wall time per tracer and period, median of ``repeats`` repeats, one thread.
``failed_fraction``
    share of tracer runs flagged non-converged (``dopri5`` ``max_steps``).

The dataset has dimensions ``method`` x ``setting`` (settings differ by method: the
2-D coordinates ``setting_label``, ``dt``, ``rtol`` say which; unused cells are NaN)
and is written to a netCDF archive, with a log-log Pareto plot (error against time)
next to it (same name, ``.png``).  ``--quick`` (about a minute on two cores) uses 300
tracers; the full run uses 10^4 tracers (about 20 minutes on one core).
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from .cli_parser import Parser


PI = math.pi

PROTOCOLS = {"symmetric": (0.15, 0.15, PI, PI), "nonsymmetric": (0.15, 0.165, PI, PI)}

#: (eps_z, eps_x, theta_z, theta_x, rbar) -- the same points as studies/speed_vs_accuracy.toml
ESCAPE_CASES = [(0.15, 0.15, PI, PI, 0.7), (0.15, 0.1515, PI, PI, 0.9), (0.15, 0.165, PI, PI, 0.9)]
FP_CASES = [(0.15, 0.15, PI, PI, 0.6), (0.15, 0.15, PI, PI, 0.65)]

METHODS = ("exact", "exact_fast", "exact32", "exact32_fast", "rk4", "rk4-step", "dopri5")


def ladder(quick):
    """``[(method label, registry name, setting label, settings)]``."""
    rows = [("exact", "exact", "float64", {}), ("exact_fast", "exact_fast", "float64 FMA", {}),
            ("exact32", "exact32", "float32", {}), ("exact32_fast", "exact32_fast", "float32 FMA", {})]
    dts = [1e-2, 3e-3, 1e-3]  # dt = 1e-3 already reaches ~1e-11 at ~0.2 ms per tracer-period
    rows += [("rk4", "rk4", f"dt={dt:g}", {"dt": dt, "interface": "locate"}) for dt in dts]
    dts = [1e-2, 1e-3]
    rows += [("rk4-step", "rk4", f"dt={dt:g}", {"dt": dt, "interface": "step"}) for dt in dts]
    rows += [("dopri5", "dopri5", f"rtol={rt:g}", {"rtol": rt, "atol": rt * 1e-2})
             for rt in (1e-4, 1e-6, 1e-8, 1e-10)]
    return rows


def sizes(quick):
    if quick:
        return dict(tracers=300, drift_tracers=8, drift_periods=1000, escape_tracers=10,
                    escape_periods=200, repeats=3, time_target=0.05)
    return dict(tracers=10_000, drift_tracers=100, drift_periods=1000, escape_tracers=20,
                escape_periods=500, repeats=5, time_target=0.3)


def _ball(rng, n):
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    p *= rng.random(n)[:, None] ** (1 / 3)
    p[:, 1] = -np.abs(p[:, 1])
    return np.ascontiguousarray(p)


def _run(m, pts, prot, n):
    # error runs may use the prange kernels (one level of parallelism, called from
    # this thread only); timings below use the serial kernels
    out, st = m.iterate_status(pts, *prot, n, parallel=True)
    return np.asarray(out, dtype=np.float64), st


def _slopes(r):
    """Least-squares slope of ``r[:, n] - r[:, 0]`` against ``n`` per row."""
    n = np.arange(r.shape[1], dtype=float)
    nc = n - n.mean()
    d = r - r[:, :1]
    return (d - d.mean(axis=1, keepdims=True)) @ nc / (nc @ nc)


def _bulk_radius_orbit(m, seeds, prot, periods):
    from .model import bulk_radius

    orb = np.asarray(m.orbit(seeds, *prot, periods), dtype=np.float64)
    flat = orb.reshape(-1, 3)
    return bulk_radius(flat, prot[0], axis="z").reshape(orb.shape[0], orb.shape[1])


def escape_seeds(case, n):
    from .dynamics.seeds import seed_points

    ez, ex, tz, tx, rb = case
    s = np.empty((n, 3))
    seed_points(float(rb), max(ez, ex), int(n), 0, s)
    return s


def _escape_output_rate(case, sz, method):
    """``escape_rate`` as the output computes it (its kernel, with ``method``)."""
    from .scenes.escape import tracer_statistics

    sl = tracer_statistics(np.array([case], dtype=float), sz["escape_tracers"],
                           sz["escape_periods"], method=method)[0][0]
    return float(np.median(np.abs(sl)))


def time_per_tracer_period(m, pts, prot, repeats, target):
    """Medians over ``repeats`` of the wall and of the thread CPU time per tracer-period
    (serial kernels; the CPU time is robust to other processes sharing the cores)."""
    m.iterate_status(pts[:2], *prot, 1)  # compile / warm
    t0 = time.perf_counter()
    m.iterate_status(pts, *prot, 1)
    t1 = max(time.perf_counter() - t0, 1e-6)
    n = max(1, int(round(target / t1)))
    ts, cs = [], []
    for _ in range(repeats):
        c0 = time.thread_time()
        t0 = time.perf_counter()
        m.iterate_status(pts, *prot, n)
        ts.append(time.perf_counter() - t0)
        cs.append(time.thread_time() - c0)
    k = pts.shape[0] * n
    return float(np.median(ts)) / k, float(np.median(cs)) / k


def measure(quick=True, seed=0, log=print, escape_cases=None, fp_cases=None, size_overrides=None,
            rows=None):
    """Run the trade-off measurements; returns an :class:`xarray.Dataset`.

    ``size_overrides`` (a dict updating :func:`sizes`) and ``rows`` (a subset of
    :func:`ladder`) shrink the run, e.g. for tests.
    """
    import xarray as xr

    from . import __version__
    from .model import get_method, jacobian
    from .model.integrators import StiffnessError

    escape_cases = list(escape_cases or ESCAPE_CASES)
    fp_cases = list(fp_cases or FP_CASES)
    sz = dict(sizes(quick), **(size_overrides or {}))
    rows = list(rows or ladder(quick))
    nset = max(sum(1 for r in rows if r[0] == mm) for mm in METHODS)
    rng = np.random.default_rng(seed)
    pts = _ball(rng, sz["tracers"])
    drift_pts = _ball(rng, sz["drift_tracers"])
    time_pts = _ball(rng, 64 if quick else 256)
    exact = get_method("exact")
    t_start = time.time()

    # references
    ref1 = {k: exact.iterate(pts, *p, 1) for k, p in PROTOCOLS.items()}
    ref100 = {k: exact.iterate(pts, *p, 100) for k, p in PROTOCOLS.items()}
    amp = {}
    for k, p in PROTOCOLS.items():
        d = rng.normal(size=pts.shape)
        d *= 1e-10 / np.linalg.norm(d, axis=1)[:, None]
        q = pts + d
        q[:, 1] = np.minimum(q[:, 1], 0.0)
        q /= np.maximum(1.0, np.linalg.norm(q, axis=1))[:, None]
        dq = np.linalg.norm(q - pts, axis=1)
        ok = dq > 0
        amp[k] = float(np.median(np.linalg.norm(exact.iterate(q, *p, 100) - ref100[k], axis=1)[ok]
                                 / dq[ok]))
    seeds = [escape_seeds(c, sz["escape_tracers"]) for c in escape_cases]
    from .scenes.escape import median_stderr, tracer_statistics

    # reference: the escape_rate output's own kernel with the exact map
    esc_sl = [np.abs(tracer_statistics(np.array([c]), sz["escape_tracers"], sz["escape_periods"])[0][0])
              for c in escape_cases]
    esc_ref = [float(np.median(a)) for a in esc_sl]
    esc_noise = [float(median_stderr(a[None])[0]) for a in esc_sl]
    # cross-check: the same statistic from exact orbits and api.bulk_radius
    esc_orb = [np.median(np.abs(_slopes(_bulk_radius_orbit(exact, s, c[:4], sz["escape_periods"]))))
               for s, c in zip(seeds, escape_cases)]
    esc_consistency = float(np.max(np.abs(np.array(esc_orb) - np.array(esc_ref))))
    from .scenes.fixed_points import constructed_fixed_points

    fps = []
    for c in fp_cases:
        found = constructed_fixed_points(*c)
        X = np.array([[d["x"], d["y"], d["z"]] for d in found]).reshape(-1, 3)
        J = jacobian(X, c[:4]) if len(X) else np.zeros((0, 3, 3))
        fps.append((X, J))

    P = len(PROTOCOLS)
    shape = (len(METHODS), nset)
    nan = lambda *extra: np.full(shape + extra, np.nan)  # noqa: E731
    v = {name: nan(P) for name in ("err1_median", "err1_max", "err100_median", "err100_max",
                                   "growth100")}
    v.update({name: nan() for name in ("drift_median", "drift_max", "time_per_tracer_period",
                                       "cpu_time_per_tracer_period",
                                       "failed_fraction", "dt", "rtol")})
    v["escape_rate"] = nan(len(escape_cases))
    v["escape_rate_error"] = nan(len(escape_cases))
    v["fp_residual_max"] = nan(len(fp_cases))
    v["fp_shift_max"] = nan(len(fp_cases))
    labels = np.full(shape, "", dtype=object)
    counter = {mm: 0 for mm in METHODS}
    for mlabel, name, slabel, settings in rows:
        i = METHODS.index(mlabel)
        j = counter[mlabel]
        counter[mlabel] += 1
        labels[i, j] = slabel
        m = get_method(name, **settings)
        v["dt"][i, j] = settings.get("dt", np.nan)
        v["rtol"][i, j] = settings.get("rtol", np.nan)
        t0 = time.time()
        nfail = 0
        ntot = 0
        for pi_, (pk, prot) in enumerate(PROTOCOLS.items()):
            o1, s1 = _run(m, pts, prot, 1)
            o100, s100 = _run(m, pts, prot, 100)
            nfail += int(np.count_nonzero(s1) + np.count_nonzero(s100))
            ntot += 2 * len(pts)
            e1 = np.linalg.norm(o1 - ref1[pk], axis=1)
            e100 = np.linalg.norm(o100 - ref100[pk], axis=1)
            v["err1_median"][i, j, pi_] = np.median(e1)
            v["err1_max"][i, j, pi_] = e1.max()
            v["err100_median"][i, j, pi_] = np.median(e100)
            v["err100_max"][i, j, pi_] = e100.max()
            v["growth100"][i, j, pi_] = np.median(e100) / max(np.median(e1), 1e-300)
        sym = PROTOCOLS["symmetric"]
        R = _bulk_radius_orbit(m, drift_pts, sym, sz["drift_periods"])
        sl = np.abs(_slopes(R))
        v["drift_median"][i, j] = np.median(sl)
        v["drift_max"][i, j] = sl.max()
        for k, c in enumerate(escape_cases):
            try:
                m.check(*c[:4])                 # e.g. rk4's dt too large for this eps
            except StiffnessError:
                continue
            rate = _escape_output_rate(c, sz, {"kind": name, **settings})
            v["escape_rate"][i, j, k] = rate
            v["escape_rate_error"][i, j, k] = abs(rate - esc_ref[k])
        for k, ((X, J), c) in enumerate(zip(fps, fp_cases)):
            if len(X) == 0:
                continue
            r = np.asarray(m.iterate(X, *c[:4], 1), dtype=np.float64) - X
            A = np.eye(3)[None] - J
            shift = [np.linalg.lstsq(A[q], r[q], rcond=1e-6)[0] for q in range(len(X))]
            v["fp_residual_max"][i, j, k] = np.abs(r).max()
            v["fp_shift_max"][i, j, k] = np.max(np.linalg.norm(shift, axis=1))
        v["time_per_tracer_period"][i, j], v["cpu_time_per_tracer_period"][i, j] = \
            time_per_tracer_period(m, time_pts, PROTOCOLS["nonsymmetric"], sz["repeats"],
                                   sz["time_target"])
        v["failed_fraction"][i, j] = nfail / ntot
        log(f"  {mlabel:9s} {slabel:11s} err1 {v['err1_median'][i, j, 1]:8.1e} "
            f"err100 {v['err100_median'][i, j, 1]:8.1e} drift {v['drift_median'][i, j]:8.1e} "
            f"t/tp {v['time_per_tracer_period'][i, j]:8.1e} s  [{time.time() - t0:.1f} s]")

    dims = ("method", "setting")
    attrs_err = lambda n, what: {"long_name": f"{what} position error after {n} period(s)",  # noqa
                                 "units": "1", "description":
                                 f"{what} over tracers of |Phi_m^{n}(X) - Phi^{n}(X)| against "
                                 "the exact float64 map (sphere radius 1)"}
    data = {
        "err1_median": (dims + ("protocol",), v["err1_median"], attrs_err(1, "median")),
        "err1_max": (dims + ("protocol",), v["err1_max"], attrs_err(1, "maximal")),
        "err100_median": (dims + ("protocol",), v["err100_median"], attrs_err(100, "median")),
        "err100_max": (dims + ("protocol",), v["err100_max"], attrs_err(100, "maximal")),
        "growth100": (dims + ("protocol",), v["growth100"], {
            "long_name": "finite-time growth of the method error over 100 periods", "units": "1",
            "description": "err100_median / err1_median"}),
        "amplification100": (("protocol",), np.array([amp[k] for k in PROTOCOLS]), {
            "long_name": "finite-time amplification of the exact map over 100 periods",
            "units": "1", "description": "median |Phi^100(X + d) - Phi^100(X)| / |d|, |d| = 1e-10"}),
        "drift_median": (dims, v["drift_median"], {
            "long_name": "median drift of the bulk radius per period (symmetric case)",
            "units": "1", "description": "median over tracers of |least-squares slope of R_n - R_0| "
            "over n = 0..drift_periods; the exact map conserves R (paper section 3)"}),
        "drift_max": (dims, v["drift_max"], {
            "long_name": "largest drift of the bulk radius per period (symmetric case)",
            "units": "1", "description": "max over tracers of the slope magnitude"}),
        "escape_rate": (dims + ("escape_case",), v["escape_rate"], {
            "long_name": "escape rate computed with the method", "units": "1",
            "description": "the escape_rate output (median over tracers of |d R / d n|) run "
                           "with the method"}),
        "escape_rate_error": (dims + ("escape_case",), v["escape_rate_error"], {
            "long_name": "error of the escape rate", "units": "1",
            "description": "|escape_rate(method) - escape_rate(exact)|"}),
        "escape_rate_noise": (("escape_case",), np.array(esc_noise), {
            "long_name": "statistical standard error of the exact escape rate", "units": "1",
            "description": "distribution-free standard error of the median over tracers "
                           "(escape.median_stderr): errors below it are not resolved"}),
        "fp_residual_max": (dims + ("fp_case",), v["fp_residual_max"], {
            "long_name": "largest |Phi_m(X*) - X*| at the exact period-one points", "units": "1",
            "description": "X*: constructed period-one points of the fixed_points output"}),
        "fp_shift_max": (dims + ("fp_case",), v["fp_shift_max"], {
            "long_name": "largest shift of the period-one curve", "units": "1",
            "description": "minimum-norm d with (I - D Phi) d = Phi_m(X*) - X*"}),
        "time_per_tracer_period": (dims, v["time_per_tracer_period"], {
            "long_name": "wall time per tracer-period", "units": "s",
            "description": "median of repeats, one thread, nonsymmetric protocol"}),
        "cpu_time_per_tracer_period": (dims, v["cpu_time_per_tracer_period"], {
            "long_name": "thread CPU time per tracer-period", "units": "s",
            "description": "median of repeats of time.thread_time (robust to shared cores)"}),
        "failed_fraction": (dims, v["failed_fraction"], {
            "long_name": "share of non-converged tracer runs", "units": "1"}),
    }
    coords = {
        "method": ("method", list(METHODS), {"long_name": "integration method"}),
        "setting": ("setting", np.arange(nset), {"long_name": "index in the method's ladder"}),
        "setting_label": (dims, labels.astype(str), {"long_name": "setting"}),
        "dt": (dims, v["dt"], {"long_name": "rk4 step", "units": "1"}),
        "rtol": (dims, v["rtol"], {"long_name": "dopri5 relative tolerance", "units": "1"}),
        "protocol": ("protocol", list(PROTOCOLS), {
            "description": "; ".join(f"{k}: (eps_z, eps_x, theta_z, theta_x) = {v_}"
                                     for k, v_ in PROTOCOLS.items())}),
        "escape_case": ("escape_case", np.arange(len(escape_cases)), {
            "description": "(eps_z, eps_x, theta_z, theta_x, rbar) = "
                           + "; ".join(str(tuple(round(x, 6) for x in c)) for c in escape_cases)}),
        "fp_case": ("fp_case", np.arange(len(fp_cases)), {
            "description": "(eps_z, eps_x, theta_z, theta_x, rbar) = "
                           + "; ".join(str(tuple(round(x, 6) for x in c)) for c in fp_cases)}),
    }
    import numba

    ds = xr.Dataset({k: (d, a, at) for k, (d, a, at) in data.items()}, coords=coords)
    ds.attrs.update({
        "title": "tumblerstudy speed/accuracy trade-off of the integration methods",
        "mode": "quick" if quick else "full",
        "tracers": sz["tracers"], "drift_tracers": sz["drift_tracers"],
        "drift_periods": sz["drift_periods"], "escape_tracers": sz["escape_tracers"],
        "escape_periods": sz["escape_periods"], "timing_repeats": sz["repeats"],
        "escape_exact_consistency": esc_consistency,
        "fixed_points_per_case": str([len(X) for X, _ in fps]),
        "seed": seed, "tumblerstudy_version": __version__, "numpy_version": np.__version__,
        "numba_version": numba.__version__, "xarray_version": xr.__version__,
        "elapsed_s": time.time() - t_start,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    })
    return ds


def pareto_plot(ds, path):
    """Log-log error against (thread CPU) time per tracer-period, one marker per setting."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend stays as it is

    fig = Figure(figsize=(11, 4.5))
    axes = fig.subplots(1, 2)
    marks = dict(zip(ds.method.values, "ovs^D*x"))
    panels = [("err1_median", "nonsymmetric", "median position error after 1 period"),
              ("drift_median", None, "median bulk-radius drift per period (symmetric)")]
    # thread CPU time: the wall time of a shared machine varies with the other load
    tvar = "cpu_time_per_tracer_period" if "cpu_time_per_tracer_period" in ds else \
        "time_per_tracer_period"
    for ax, (var, prot, title) in zip(axes, panels):
        da = ds[var].sel(protocol=prot) if prot else ds[var]
        xs, ys = [], []
        for mth in ds.method.values:
            t = ds[tvar].sel({"method": mth}).values
            e = da.sel({"method": mth}).values
            lab = ds.setting_label.sel({"method": mth}).values
            ok = np.isfinite(t) & np.isfinite(e)
            if not ok.any():
                continue
            ef = np.maximum(e[ok], 1e-18)  # exact is the reference: 0 error drawn at 1e-18
            ax.loglog(t[ok], ef, marks[mth], ls="-", label=str(mth))
            for tt, ee, ll, e0 in zip(t[ok], ef, lab[ok], e[ok]):
                ax.annotate(str(ll) + (" (error 0: the reference)" if e0 == 0 else ""), (tt, ee),
                            fontsize=7, xytext=(3, 3), textcoords="offset points")
            xs += list(t[ok])
            ys += list(ef)
        order = np.argsort(xs)
        front, best = [], np.inf
        for k in order:
            if ys[k] < best:
                best = ys[k]
                front.append((xs[k], ys[k]))
        if front:
            fx, fy = zip(*front)
            ax.step(fx, fy, where="post", color="k", lw=0.8, alpha=0.5, label="Pareto front")
        ax.set_xlabel(("CPU" if tvar.startswith("cpu") else "wall") +
                      " time per tracer-period [s] (one thread)")
        ax.set_ylabel(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"tumblerstudy tradeoff ({ds.attrs.get('mode')} mode, "
                 f"{ds.attrs.get('tracers')} tracers)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def table(ds):
    """Plain-text (Markdown) table of the main numbers."""
    head = ("| method | setting | err 1 period median / max | err 100 periods median | growth100 | "
            "drift/period (sym.) | escape-rate error (max over cases) | fixed-point shift (max) | "
            "wall (CPU) time/tracer-period |")
    lines = [head, "|" + "---|" * 9]
    for mth in ds.method.values:
        for s in ds.setting.values:
            lab = str(ds.setting_label.sel({"method": mth, "setting": s}).values)
            if not lab:
                continue
            c = ds.sel({"method": mth, "setting": s})
            nt = c.sel(protocol="nonsymmetric")
            lines.append(
                f"| {mth} | {lab} | {float(nt.err1_median):.1e} / {float(nt.err1_max):.1e} | "
                f"{float(nt.err100_median):.1e} | {float(nt.growth100):.2g} | "
                f"{float(c.drift_median):.1e} | {float(c.escape_rate_error.max()):.1e} | "
                f"{float(c.fp_shift_max.max()):.1e} | {float(c.time_per_tracer_period) * 1e6:.3g} "
                f"({float(c.cpu_time_per_tracer_period) * 1e6:.3g}) us |")
    return "\n".join(lines)


def main(argv=None):
    ap = Parser(prog="tumblerstudy tradeoff",
                                 description="Measure speed against accuracy of the integration "
                                             "methods (exact, exact32, rk4, dopri5).")
    ap.add_argument("--quick", action="store_true",
                    help="fewer tracers and a short ladder of settings: about 3 minutes of CPU time "
                         "(170 s measured, numba compilation of every method included; longer "
                         "in wall time on a loaded machine)")
    ap.add_argument("-o", "--output", default="tradeoff.nc", help="netCDF archive (default tradeoff.nc); "
                    "the Pareto plot goes next to it as .png")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random tracers (default 0)")
    ap.add_argument("--study", default=None,
                    help="a study file whose [[cases]] give the escape_rate / fixed_points points "
                         "(e.g. studies/speed_vs_accuracy.toml); default: the built-in ones")
    ap.add_argument("--quiet", action="store_true", help="no progress lines, no summary")
    a = ap.parse_args(argv)
    esc, fpc = None, None
    if a.study:
        esc, fpc = cases_from_study(a.study)
    log = (lambda *x: None) if a.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    log(f"tradeoff ({'quick' if a.quick else 'full'} mode) ...")
    ds = measure(quick=a.quick, seed=a.seed, log=log, escape_cases=esc, fp_cases=fpc)
    tmp = a.output + ".tmp"
    ds.to_netcdf(tmp, engine="netcdf4")
    os.replace(tmp, a.output)
    png = os.path.splitext(a.output)[0] + ".png"
    pareto_plot(ds, png)
    if not a.quiet:
        print(table(ds))
        print(f"wrote {a.output} and {png} ({ds.attrs['elapsed_s']:.0f} s)")
    return 0


def cases_from_study(path):
    """``(escape_cases, fp_cases)`` from a study file's points (engine's validated spec)."""
    from .study.spec import load_spec

    spec = load_spec(path)
    pts = spec.points
    n = spec.n_points
    rows = [tuple(float(np.asarray(pts[p]).reshape(-1)[i]) for p in
                  ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")) for i in range(n)]
    esc = [r for r in rows if r[4] > max(r[0], r[1])]
    fpc = [r for r in rows if r[0] == r[1]]
    return esc or None, fpc or None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
