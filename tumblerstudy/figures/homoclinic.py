"""The homoclinic critical point over ``(theta_z, theta_x)`` (paper §5, left open there).

``homoclinic_critical``: the critical ``rbar`` of the ``homoclinic_critical`` output (above
it no bulk homoclinic connection is intact) as a map over ``theta_z x theta_x``, each cell
labelled with its bisection bracket, beside the window ``sqrt(max(c1, c3)) .. sqrt(upper)``
of the normally hyperbolic curve (§4.2) where the bulk hyperbolic points exist.  The
default study is a coarse 2 x 2 grid (``scan = 4``, ``tol = 0.01``); ``studies/
homoclinic_critical.toml`` is the finer one.
"""

from __future__ import annotations

import math

import numpy as np

from ._common import FigureError, load, need, new_figure

PI = math.pi
FIGSIZE = (10.5, 4.6)
STUDY = """
[study]
name = "homoclinic_critical"
description = "critical rbar of the bulk homoclinic connection over (theta_z, theta_x), eps = 0.15"

[grid]
eps_z = 0.15
eps_x = 0.15
theta_z = ["0.975*pi", "pi"]
theta_x = ["0.95*pi", "0.975*pi"]

[outputs]
homoclinic_critical = {scan = 4, tol = 0.01}
"""


def homoclinic_critical(archive=None):
    """Draw the map; returns ``(figure, data)`` (``theta_z``, ``theta_x``, ``critical``,
    ``low``, ``high``, ``window`` as ``(theta_z, theta_x, 2)``)."""
    from .. import analytic

    ds, computed = load(archive, STUDY, "homoclinic_critical")
    need(ds, ("homoclinic_critical_rbar",), "homoclinic_critical", "homoclinic_critical")
    v = ds["homoclinic_critical_rbar"]
    for d in ("theta_z", "theta_x"):
        if d not in v.dims:
            raise FigureError("figure homoclinic_critical needs a grid over theta_z and theta_x")
    extra = [d for d in v.dims if d not in ("theta_z", "theta_x")]
    sel = {d: 0 for d in extra}
    crit = v.isel(sel).transpose("theta_z", "theta_x").values
    lo = ds["homoclinic_critical_low"].isel(sel).transpose("theta_z", "theta_x").values
    hi = ds["homoclinic_critical_high"].isel(sel).transpose("theta_z", "theta_x").values
    tz, tx = v.theta_z.values, v.theta_x.values
    eps = float(np.atleast_1d(ds["eps_z"].values)[0]) if "eps_z" in ds else 0.15
    win = np.full(crit.shape + (2,), np.nan)
    for i, a in enumerate(tz):
        for j, b in enumerate(tx):
            l2, u2 = (float(w) for w in analytic.shell_bounds(eps, a, b))
            if 0 <= l2 < u2:
                win[i, j] = math.sqrt(l2), math.sqrt(u2)
    data = {"theta_z": tz, "theta_x": tx, "critical": crit, "low": lo, "high": hi, "window": win}
    fig = new_figure(FIGSIZE)
    ax, bx = fig.subplots(1, 2)
    pm = ax.pcolormesh(tx / PI, tz / PI, crit, shading="nearest", cmap="viridis")
    fig.colorbar(pm, ax=ax, pad=0.02).set_label(r"critical $\bar R$ (homoclinic)", fontsize=8)
    for i, a in enumerate(tz):
        for j, b in enumerate(tx):
            txt = "none" if not np.isfinite(crit[i, j]) else f"{lo[i, j]:.3f}\n-{hi[i, j]:.3f}"
            ax.text(b / PI, a / PI, txt, ha="center", va="center", fontsize=7, color="w")
    ax.set_xlabel(r"$\theta_x/\pi$")
    ax.set_ylabel(r"$\theta_z/\pi$")
    ax.set_title("last / first surface with / without an intact bulk homoclinic pair",
                 fontsize=8)
    for i, a in enumerate(tz):
        line, = bx.plot(tx / PI, crit[i], "o-", label=rf"$\theta_z$ = {a / PI:.4g}$\pi$")
        bx.fill_between(tx / PI, win[i, :, 0], win[i, :, 1], color=line.get_color(), alpha=0.1)
    bx.set_xlabel(r"$\theta_x/\pi$")
    bx.set_ylabel(r"$\bar R$")
    bx.set_title("critical $\\bar R$ (dots) inside the window of bulk hyperbolic points "
                 "(shaded)", fontsize=8)
    bx.legend(fontsize=7)
    src = "computed here (default study)" if computed else "from the archive"
    fig.suptitle(rf"homoclinic critical point, $\epsilon$ = {eps:g}; {src}", fontsize=9)
    fig.subplots_adjust(left=0.07, right=0.97, top=0.86, bottom=0.13, wspace=0.25)
    return fig, data
