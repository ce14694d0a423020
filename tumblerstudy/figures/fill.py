"""The fill fraction against the paper's section 6 question (issue 25): each quantity against f.

:func:`fill_fraction` draws, for every protocol of the archive (colour: the angle pair;
line style: symmetric ``eps_x = eps_z`` solid, non-symmetric dashed), against the fill
fraction ``f``:

1. the chaotic fraction of the shell's seeds (``lyapunov``);
2. the median finite-time Lyapunov exponent of the chaotic seeds;
3. the escape rate from the shell (``escape_rate``, non-symmetric rows; the symmetric rows
   are round-off, invariant shells at every f);
4. the mixing time constant tau (``mixing``, ``domain = "bed"``);
5. the mixing bias, with the sampling floor;
6. the share of the bed that does not take part: never sheared above half full
   (:func:`tumblerstudy.dynamics.never_sheared.never_sheared_fraction`, computed here for each
   protocol, with the analytic ball ``|X| < r_c``), and tracers lost to the corner set below
   half full (the mixing run's ``1 - mixing_counted / tracers``).

Without an archive it runs :data:`DEFAULT_STUDY` (the same grid as
``studies/fill_fraction_sec6.toml`` on one shell with fewer tracers; tens of seconds cold,
a few warm).
"""

from __future__ import annotations

import numpy as np

from ._common import FigureError, load, need, new_figure, use_agg

PI = np.pi

DEFAULT_STUDY = """
[study]
name = "fill-fraction-figure"
[grid]
fill = {start = 0.3, stop = 0.7, num = 9}
eps_z = 0.15
eps_x = [0.15, 0.165]
theta_z = ["pi/2", "pi"]
theta_x = ["pi/2", "pi"]
rbar = 0.85
[outputs]
lyapunov = {tracers = 32, periods = 600}
escape_rate = {tracers = 32, periods = 3000}
mixing = {tracers = 3000, bins = 40, radial = 2, periods = 40, domain = "bed"}
"""
FIGSIZE = (11.0, 6.6)
_VARS = ("chaotic_fraction", "lyapunov_median", "escape_rate", "tau", "bias",
         "segregation_floor", "mixing_counted")
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _scalar(ds, p):
    return float(np.ravel(ds[p].values)[0])


def _angle(v):
    k = v / PI
    for num, txt in ((0.5, r"\pi/2"), (1.0, r"\pi"), (1.5, r"3\pi/2"), (2.0, r"2\pi")):
        if abs(k - num) < 1e-9:
            return txt
    return f"{k:.3g}\\pi"


def fill_fraction(archive=None, rbar=None, core_tracers=12000, core_periods=30, **options):
    """Escape rate, chaotic fraction, mixing tau / bias and the volume that never flows against
    the fill fraction, one line per protocol (module docstring).  ``rbar``: the shell of the
    lyapunov and escape panels (default: the archive's largest)."""
    use_agg()
    from ..dynamics.never_sheared import ball_fraction, never_sheared_fraction

    ds = load(archive, DEFAULT_STUDY, "fill_fraction")[0]
    need(ds, _VARS, "fill_fraction", "lyapunov, escape_rate and mixing (domain = 'bed')",
         grid=("fill",))
    if "rbar" in ds["chaotic_fraction"].dims:
        rb = float(ds["rbar"].values.max()) if rbar is None else float(rbar)
        if not np.any(np.isclose(ds["rbar"].values, rb)):
            raise FigureError(f"figure fill_fraction: rbar = {rb:g} is not on the archive's grid")
        ds = ds.sel(rbar=rb, method="nearest")
    else:
        rb = _scalar(ds, "rbar")
    f = ds["fill"].values
    ez = _scalar(ds, "eps_z")
    exs = np.atleast_1d(ds["eps_x"].values)
    tzs = np.atleast_1d(ds["theta_z"].values)
    txs = np.atleast_1d(ds["theta_x"].values)
    pairs = [(tz, tx) for tz in tzs for tx in txs]
    ntr = float(np.nanmax(ds["mixing_counted"].values))   # none is lost at f >= 1/2
    fig = new_figure(FIGSIZE)
    axs = fig.subplots(2, 3).ravel()
    data = {"fill": f, "rbar": rb}
    for ci, (tz, tx) in enumerate(pairs):
        col = _COLORS[ci % len(_COLORS)]
        for ex in exs:
            sel = {p: v for p, v in (("theta_z", tz), ("theta_x", tx), ("eps_x", ex))
                   if p in ds["chaotic_fraction"].dims}
            s = ds.sel(sel)
            for p in ("eps_z",):
                if p in s["chaotic_fraction"].dims:
                    s = s.isel({p: 0})
            sym = bool(np.isclose(ex, ez))
            ls = "-" if sym else "--"
            lab = (f"$\\theta_z={_angle(tz)}, \\theta_x={_angle(tx)}$"
                   + ("" if sym else f", $\\varepsilon_x={ex:g}$"))
            key = f"{tz / PI:.3g}pi_{tx / PI:.3g}pi_ex{ex:g}"
            cf = s["chaotic_fraction"].values
            lm = s["lyapunov_median"].values
            er = s["escape_rate"].values
            tau = s["tau"].values
            bias = s["bias"].values
            lost = 1.0 - s["mixing_counted"].values / ntr
            kw = dict(color=col, ls=ls, marker="o", ms=3, lw=1.2)
            axs[0].plot(f, cf, label=lab, **kw)
            axs[1].plot(f, lm, **kw)
            if not sym:
                axs[2].semilogy(f, np.where(er > 1e-12, er, np.nan), **kw)
            axs[3].plot(f, tau, **kw)
            axs[4].plot(f, bias, **kw)
            never = np.array([never_sheared_fraction(ez, ex, tz, tx, v, core_tracers,
                                                     core_periods)[0] for v in f])
            part = np.where(f > 0.5, never, np.where(f < 0.5, lost, 0.0))
            axs[5].plot(f, part, **kw)
            data[key] = {"chaotic_fraction": cf, "lyapunov_median": lm, "escape_rate": er,
                         "tau": tau, "bias": bias, "corner_lost": lost, "never_sheared": never}
            if ci == 0 and sym:
                axs[4].plot(f, s["segregation_floor"].values, color="k", ls=":", lw=1,
                            label="sampling floor")
    ball = np.array([ball_fraction(max(ez, float(exs.max())), v) for v in f])
    axs[5].plot(f, ball, color="k", ls=":", lw=1.2, label=r"ball $|X|<r_c$ (analytic)")
    data["ball"] = ball
    titles = (f"chaotic fraction of the shell $\\bar r={rb:g}$",
              "median Lyapunov exponent (chaotic seeds)",
              "escape rate per period (non-symmetric)",
              r"mixing time constant $\tau$ (periods), bed",
              "mixing bias (bed)",
              "share of the bed that never flows")
    ylabels = ("fraction", "per period", "rate", r"$\tau$", "bias", "fraction")
    for ax, t, yl in zip(axs, titles, ylabels):
        ax.set_title(t, fontsize=9)
        ax.set_ylabel(yl, fontsize=8)
        ax.axvline(0.5, color="0.6", lw=0.8, zorder=0)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
    for ax in axs[3:]:
        ax.set_xlabel("fill fraction $f$", fontsize=8)
    axs[5].text(0.32, 0.92, "f < 1/2: lost to the corner set\nf > 1/2: never sheared",
                transform=axs[5].transAxes, fontsize=7, va="top")
    from matplotlib.ticker import NullFormatter

    axs[2].yaxis.set_minor_formatter(NullFormatter())
    axs[0].set_ylim(-0.02, 1.05)
    axs[4].legend(fontsize=7, loc="upper left")
    axs[5].legend(fontsize=7, loc="center left")
    h, lab = axs[0].get_legend_handles_labels()
    fig.legend(h, lab, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"Fill fraction (paper §6): $\\varepsilon_z = {ez:g}$; solid: symmetric "
                 f"$\\varepsilon_x = \\varepsilon_z$, dashed: $\\varepsilon_x = {exs.max():g}$",
                 fontsize=10)
    fig.subplots_adjust(left=0.06, right=0.99, top=0.91, bottom=0.17, wspace=0.28, hspace=0.38)
    return fig, data
