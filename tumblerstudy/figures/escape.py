"""Fig. escape_rates (paper §4.3): bulk radius against the period count, three panels.

20 tracers on the transect ``z = -x`` of the shell ``rbar = 0.9``; ``eps_z = 0.15`` and
``eps_x = 0.15, 0.1515, 0.165`` (100 %, 101 %, 110 %), ``theta_z = theta_x = pi``.  The
radius is the bulk-radius action ``poincare_bulk_radius`` of the ``poincare`` output
(``|X|`` in the bulk); the dashed line is ``r_min = max(eps_x, eps_z)``.  Where the
archive also holds ``escape_rate`` (same tracers), its windowed rate
``escape_window_rate`` is printed (the median |dr/dn| for archives of version 1).

An archive with ``escape_rate`` but no ``poincare`` (``studies/quickstart.toml``) has no
trajectories to draw: :func:`rates_only` plots its escape rates against eps_x/eps_z
instead, one line per shell, and the title says how to get the trajectories.
"""

from __future__ import annotations

import numpy as np

from ._common import load, need, new_figure, paper_fig, pi_label, protocol_of
from .sections import _squeeze_point, _tracer_colors

FIGSIZE = (11.0, 4.0)

_TEMPLATE = """
[study]
name = "escape_rates"
description = "Fig. escape_rates: bulk radius against the period count on the shell rbar = 0.9"

[grid]
eps_z = 0.15
eps_x = [0.15, 0.1515, 0.165]
theta_z = "pi"
theta_x = "pi"
rbar = 0.9

[outputs]
poincare = {{tracers = {tracers}, periods = {periods}}}
escape_rate = {{tracers = {tracers}, periods = {periods}}}
"""

DEFAULT = dict(tracers=20, periods=500)


def escape_study(tracers=20, periods=500):
    return _TEMPLATE.format(tracers=tracers, periods=periods)


def escape_rates(archive=None, *, periods=None, tracers=None):
    """Draw Fig. escape_rates; returns ``(figure, data)``; ``data[eps_x]`` is the
    ``(tracer, period)`` radius array plotted, ``data["period"]`` the abscissa."""
    kw = dict(DEFAULT)
    kw.update({k: v for k, v in (("periods", periods), ("tracers", tracers)) if v is not None})
    ds, computed = load(archive, escape_study(**kw), "escape_rates")
    if "poincare_bulk_radius" not in ds and "escape_rate" in ds:
        return rates_only(ds)     # e.g. studies/quickstart.toml: rates, no trajectories
    need(ds, ("poincare_bulk_radius",), "escape_rates", "poincare", grid=("eps_x",))
    if "rbar" in ds.dims and ds.sizes["rbar"] > 1:
        ds = ds.sel(rbar=0.9, method="nearest")
    exs = np.atleast_1d(ds.eps_x.values)[:3]
    fig = new_figure(FIGSIZE)
    n = ds.period.values
    data = {"period": n}
    colors = _tracer_colors(ds.sizes["tracer"])
    axes = fig.subplots(1, len(exs), sharey=True)
    axes = np.atleast_1d(axes)
    for j, ex in enumerate(exs):
        pt = _squeeze_point(ds, eps_x=ex)
        ez, ex_, tz, tx = protocol_of(pt)
        r = pt.poincare_bulk_radius.values
        data[float(ex)] = r
        ax = axes[j]
        for t in range(r.shape[0]):
            ax.plot(n, r[t], ".", ms=1.2, color=colors[t])
        ax.axhline(max(ez, ex_), ls="--", lw=2, color="k")
        ax.set_xlabel("flow periods n")
        ax.set_xlim(n[0], n[-1])
        ax.set_ylim(0, 1)
        title = (rf"({'i' * (j + 1) if j < 3 else j + 1}) $\epsilon_x={ex_:g}$ "
                 rf"({100 * ex_ / ez:.0f}% of $\epsilon_z$)")
        if "escape_window_rate" in pt:   # escape_rate is this one or the slope (knob)
            title += f"\nwindowed rate = {float(pt.escape_window_rate):.2e} per period"
        elif "escape_rate" in pt:        # an archive of escape_rate version 1 (the slope)
            title += f"\nmedian |dr/dn| = {float(pt.escape_rate):.2e} per period"
        ax.set_title(title, fontsize=9)
    axes[0].set_ylabel(r"bulk radius $r=\sqrt{x^2+y^2+z^2}$")
    pt0 = _squeeze_point(ds, eps_x=exs[0])
    ez, _, tz, tx = protocol_of(pt0)
    rb = float(pt0.rbar)
    extra = " - computed here (default)" if computed else ""
    fig.suptitle(paper_fig("escape_rates") + rf": $\bar R={rb:g}$, $\epsilon_z={ez:g}$, "
                 rf"$\theta_z=\theta_x={pi_label(tz)}$, {ds.sizes['tracer']} tracers on z = -x"
                 + extra + r"; dashed: $r_{min}=\max(\epsilon_x,\epsilon_z)$", fontsize=9)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.80, bottom=0.13, wspace=0.08)
    return fig, data


def rates_only(ds):
    """The escape rate against eps_x/eps_z, one line per ``rbar`` (an archive of the
    ``escape_rate`` output alone); returns ``(figure, data)``."""
    from ._common import FigureError

    need(ds, ("escape_rate",), "escape_rates", "escape_rate", grid=("eps_x",))
    rate = ds.escape_rate.squeeze(drop=False)
    extra = [d for d in rate.dims if d not in ("eps_x", "rbar")]
    if extra:
        raise FigureError(f"figure escape_rates draws escape_rate over eps_x (and rbar) only; this "
                          f"archive also varies {', '.join(extra)}: select one value first, e.g. "
                          f"ds.isel({extra[0]}=0)")
    err = ds.escape_rate_stderr.squeeze(drop=False) if "escape_rate_stderr" in ds else None
    ez = float(np.atleast_1d(ds.eps_z.values)[0])
    ratio = ds.eps_x.values / ez
    fig = new_figure((6.4, 4.4))
    ax = fig.subplots()
    rbars = np.atleast_1d(ds.rbar.values) if "rbar" in rate.dims else [None]
    data = {"eps_x": ds.eps_x.values, "rbar": np.asarray(rbars, dtype=float)}
    for rb in rbars:
        r = rate.sel(rbar=rb) if rb is not None else rate
        y = r.transpose("eps_x").values
        e = (err.sel(rbar=rb) if rb is not None else err).transpose("eps_x").values if err is not None else None
        ax.errorbar(ratio, y, yerr=e, marker="o", ms=4, capsize=2,
                    label=rf"$\bar R={rb:g}$" if rb is not None else None)
        data[f"escape_rate/{rb}"] = y
    ax.set_xlabel(r"layer-depth asymmetry $\epsilon_x/\epsilon_z$")
    ax.set_ylabel("escape rate (per period)")
    if rbars[0] is not None:
        ax.legend(fontsize=8, title="shell")
    tz, tx = (float(np.atleast_1d(ds[p].values)[0]) for p in ("theta_z", "theta_x"))
    ax.set_title(rf"Escape rate against $\epsilon_x/\epsilon_z$ ($\epsilon_z={ez:g}$, "
                 rf"$\theta_z={pi_label(tz)}$, $\theta_x={pi_label(tx)}$)", fontsize=10)
    fig.text(0.5, 0.01, "this archive has escape_rate only; the radius-against-period panels "
             "need the poincare output too\n(add poincare = {tracers = ..., periods = ...} to "
             "[outputs] and rerun)",
             ha="center", va="bottom", fontsize=7, color="0.3")
    fig.subplots_adjust(left=0.14, right=0.97, top=0.9, bottom=0.24)
    return fig, data
