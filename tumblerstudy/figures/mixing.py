"""Figures of the ``mixing`` output (issue 13; cf. Christov et al. 2015).

* :func:`tau_bias`: the tau-bias scatter plot of every fitted grid point, coloured by
  a chosen parameter (``color="rbar"`` by default);
* :func:`mixing_map`: tau or bias over a (theta_z, theta_x) slice, with the optimum
  theta = eps pi of §4.5 (and 2 pi + eps pi) and the region where the shell carries the
  four bulk period-one points of §4.2 (its boundary, from
  :func:`tumblerstudy.analytic.shell_fixed_point_count` where both bowls are valid);
* :func:`mixing_curves`: I(n) for chosen grid points with the sampling floor and fit.

Without an archive each runs :data:`DEFAULT_STUDY` (small, seconds).
"""

from __future__ import annotations

import numpy as np

from ._common import FigureError, load, need, new_figure, plain_log_ticks, use_agg

PI = np.pi

DEFAULT_STUDY = """
[study]
name = "mixing-figure"
[grid]
eps_z = 0.15
eps_x = 0.15
theta_z = {start = "pi/3", stop = "2*pi", num = 6}
theta_x = [0.0, "pi/3", "2*pi/3", "pi", "4*pi/3", "5*pi/3", "2*pi"]
rbar = [0.4, 0.8]
[outputs]
mixing = {tracers = 1500, bins = 60, periods = 40, curve = true}
"""
FIGSIZE_TAU_BIAS = (6.0, 4.5)
FIGSIZE_MAP = (6.0, 5.0)
FIGSIZE_CURVES = (6.0, 4.2)

_VARS = ("tau", "bias", "mixing_fit_status", "segregation_floor")
_DEFAULT = {}


def _load(archive, name):
    """The archive, or the default study's dataset (run once per process, shared by the
    three figures)."""
    if archive is not None:
        return load(archive, DEFAULT_STUDY, name)[0]
    if "ds" not in _DEFAULT:
        _DEFAULT["ds"] = load(None, DEFAULT_STUDY, name)[0]
    return _DEFAULT["ds"]


def _broadcast_params(ds):
    tau = ds["tau"]
    grids = {}
    for p in ("eps_z", "eps_x", "theta_z", "theta_x", "rbar"):
        if p in tau.dims:
            grids[p] = (ds[p].broadcast_like(tau)).values.ravel()
        elif p in ds.coords:
            grids[p] = np.full(tau.size, float(ds[p].values.ravel()[0]))
    return grids


def tau_bias(archive=None, color="rbar", **options):
    """Scatter of (tau, bias) for every fitted point, coloured by ``color`` (a parameter)."""
    use_agg()
    ds = _load(archive, "tau_bias")
    need(ds, _VARS, "tau_bias", "mixing")
    grids = _broadcast_params(ds)
    if color not in grids:
        raise FigureError(f"figure tau_bias: color must be one of {', '.join(grids)}, got {color!r}")
    tau = ds["tau"].values.ravel()
    bias = ds["bias"].values.ravel()
    st = ds["mixing_fit_status"].values.ravel()
    ok = np.isfinite(tau) & np.isfinite(bias)
    fig = new_figure(FIGSIZE_TAU_BIAS)
    ax = fig.add_subplot(111)
    sc = ax.scatter(tau[ok], bias[ok], c=grids[color][ok], s=12, cmap="viridis")
    slow = ok & (st == 3)
    ax.scatter(tau[slow], bias[slow], facecolors="none", edgecolors="r", s=30, lw=0.7,
               label="status slow (bias extrapolated)")
    fl = np.nanmedian(ds["segregation_floor"].values)
    ax.axhline(fl, color="k", ls=":", lw=1, label=f"median sampling floor {fl:.3f}")
    ax.set_xscale("log")
    plain_log_ticks(ax.xaxis)
    ax.set_xlabel(r"$\tau$ (periods)")
    ax.set_ylabel("bias")
    ax.legend(loc="upper left", fontsize=8)
    fig.colorbar(sc, ax=ax, label=color)
    n_nofit = int(np.sum(~ok))
    ax.set_title(f"tau-bias: {int(ok.sum())} fitted points, {n_nofit} without a fit")
    return fig, {"tau": tau[ok], "bias": bias[ok], color: grids[color][ok], "status": st[ok],
                 "floor": fl, "no_fit": n_nofit}


def _fixed_point_region(eps, rbar, tz, tx):
    from ..analytic import bowl_valid, shell_fixed_point_count

    TZ, TX = np.meshgrid(tz, tx, indexing="ij")
    cnt = np.asarray(shell_fixed_point_count(eps, TZ, TX, rbar), dtype=float)
    valid = np.asarray(bowl_valid(eps, TZ)) & np.asarray(bowl_valid(eps, TX))
    return np.where(valid, (cnt >= 4).astype(float), 0.0)


def mixing_map(archive=None, variable="tau", eps=None, rbar=None, **options):
    """``variable`` (tau or bias) over theta_z x theta_x at one (eps, rbar), with the
    optimum theta = eps pi and the §4.2 region of shells with bulk period-one points."""
    use_agg()
    if variable not in ("tau", "bias", "segregation_final"):
        raise FigureError(f"figure mixing_map: variable must be tau, bias or segregation_final, "
                          f"got {variable!r}")
    ds = _load(archive, "mixing_map")
    need(ds, _VARS, "mixing_map", "mixing", grid=("theta_z", "theta_x"))
    sel = {}
    for p, v in (("eps_z", eps), ("eps_x", eps), ("rbar", rbar)):
        if p in ds[variable].dims:
            sel[p] = ds[p].values[0] if v is None else v
    da = ds[variable].sel(sel, method="nearest") if sel else ds[variable]
    st = ds["mixing_fit_status"].sel(sel, method="nearest") if sel else ds["mixing_fit_status"]
    for p in ("eps_z", "eps_x", "rbar"):
        if p in da.dims:
            da = da.isel({p: 0})
            st = st.isel({p: 0})
    e = float(ds["eps_z"].sel(eps_z=sel.get("eps_z", ds["eps_z"].values.ravel()[0]),
                              method="nearest").values) if "eps_z" in ds.dims else float(ds["eps_z"])
    rb = float(ds["rbar"].sel(rbar=sel.get("rbar", ds["rbar"].values.ravel()[0]),
                              method="nearest").values) if "rbar" in ds.dims else float(ds["rbar"])
    da = da.transpose("theta_z", "theta_x")
    tz = ds["theta_z"].values
    tx = ds["theta_x"].values
    fig = new_figure(FIGSIZE_MAP)
    ax = fig.add_subplot(111)
    vals = da.values
    norm = None
    if variable == "tau":
        from matplotlib.colors import LogNorm

        good = vals[np.isfinite(vals) & (vals > 0)]
        if good.size:
            norm = LogNorm(vmin=good.min(), vmax=good.max())
    im = ax.pcolormesh(tx / PI, tz / PI, vals, shading="nearest", cmap="magma_r", norm=norm)
    cb = fig.colorbar(im, ax=ax, label=variable)
    if norm is not None:
        plain_log_ticks(cb.ax.yaxis)
    nofit = ~np.isfinite(vals)
    if nofit.any():
        TZ, TX = np.meshgrid(tz, tx, indexing="ij")
        ax.plot(TX[nofit] / PI, TZ[nofit] / PI, "x", color="tab:cyan", ms=5,
                label="no fit (status no_decay/failed)")
    fine_z = np.linspace(tz.min(), tz.max(), 241)
    fine_x = np.linspace(tx.min(), tx.max(), 241)
    region = _fixed_point_region(e, rb, fine_z, fine_x)
    if region.any() and not region.all():
        ax.contourf(fine_x / PI, fine_z / PI, region, levels=[0.5, 1.5], colors="none",
                    hatches=["//"])
        ax.contour(fine_x / PI, fine_z / PI, region, levels=[0.5], colors="tab:blue",
                   linewidths=1.2)
        ax.plot([], [], color="tab:blue",
                label="§4.2: shell carries 4 bulk period-one points (hatched)")
    for k in (0, 1):
        t = (2 * k + e)
        if tz.min() / PI <= t <= tz.max() / PI:
            ax.axhline(t, color="tab:green", ls="--", lw=1)
        if tx.min() / PI <= t <= tx.max() / PI:
            ax.axvline(t, color="tab:green", ls="--", lw=1)
    ax.plot([], [], color="tab:green", ls="--", label=r"§4.5 optimum $\theta = \epsilon\pi$ (+2$\pi$)")
    ax.set_xlabel(r"$\theta_x / \pi$")
    ax.set_ylabel(r"$\theta_z / \pi$")
    ax.set_title(rf"{variable} over the two rotation angles, $\epsilon = {e:g}$, $\bar R = {rb:g}$")
    ax.legend(loc="lower right", fontsize=7)
    return fig, {"theta_z": tz, "theta_x": tx, variable: vals, "eps": e, "rbar": rb,
                 "fixed_point_region": region, "status": st.transpose("theta_z", "theta_x").values}


def mixing_curves(archive=None, points=None, **options):
    """I(n) of chosen grid points (``points``: list of dicts of parameter values; default:
    the best and the worst fitted point and one without a fit), with floor and fit."""
    use_agg()
    ds = _load(archive, "mixing_curves")
    need(ds, _VARS + ("segregation",), "mixing_curves", "mixing")
    if ds.sizes.get("period", 0) < 5:
        raise FigureError("figure mixing_curves needs the I(n) curves: run the study with "
                          "outputs.mixing.curve = true")
    tau = ds["tau"]
    if points is None:
        flat = tau.stack(pt=tau.dims)
        fin = flat.where(np.isfinite(flat), drop=True)
        points = []
        if fin.size:
            for idx in (int(np.argmin(fin.values)), int(np.argmax(fin.values))):
                points.append({d: float(fin["pt"].values[idx][i]) for i, d in enumerate(tau.dims)})
        nofit = flat.where(~np.isfinite(flat), drop=True)
        if nofit.size:
            points.append({d: float(nofit["pt"].values[0][i]) for i, d in enumerate(tau.dims)})
    fig = new_figure(FIGSIZE_CURVES)
    ax = fig.add_subplot(111)
    n = ds["period"].values
    data = []
    for k, p in enumerate(points):
        s = {d: v for d, v in p.items() if d in ds["segregation"].dims}
        pt = ds.sel(s, method="nearest")
        I = pt["segregation"].values
        label = ", ".join(f"{d}={v / PI:.3g}π" if d.startswith("theta") else f"{d}={v:g}"
                          for d, v in p.items() if d in tau.dims and ds.sizes[d] > 1)
        line, = ax.plot(n, I, lw=1.2, label=label or f"point {k}")
        t, b = float(pt["tau"]), float(pt["bias"])
        if np.isfinite(t) and np.isfinite(b):
            A = (I[0] - b)
            ax.plot(n, b + A * np.exp(-n / t), ls="--", color=line.get_color(), lw=0.8)
        ax.axhline(float(pt["segregation_floor"]), color=line.get_color(), ls=":", lw=0.8)
        data.append({"point": p, "I": I, "tau": t, "bias": b,
                     "floor": float(pt["segregation_floor"]), "status": int(pt["mixing_fit_status"])})
    ax.set_yscale("log")
    ax.set_xlabel("period n")
    ax.set_ylabel("intensity of segregation I(n)")
    ax.set_title("I(n): solid data, dashed fit, dotted sampling floor")
    ax.legend(fontsize=7)
    return fig, {"curves": data}
