"""Fig. bowl_depths (paper §4.4): depth of the period-one bowls against (eps, theta).

(a) contours of ``c(eps, theta)`` (Eq. c_bowls, the square of the depth) with the lines
of minima ``theta = eps pi`` (dark dashed) and maxima ``theta = (1 + eps) pi`` (light
dashed); (b) ``sqrt(c) - eps``, how far the bowl reaches below the layer.  Filled
contours: the closed form on a fine grid.  Black contour lines and the grey dots on the
same levels: the numeric bowl depths of the ``bowl_depth`` output (bisection on the
exact streamline period, z rotation), drawn only where a bowl exists
(``eps pi <= theta <= (1 + eps) pi``); elsewhere the analytic ``c`` describes no
period-one streamline (hatched).
"""

from __future__ import annotations

import math

import numpy as np

from ._common import load, need, new_figure

FIGSIZE = (10.0, 4.4)
PI = math.pi

DEFAULT_STUDY = """
[study]
name = "bowl_depths"
description = "Fig. bowl_depths: numeric bowl depths on a grid of (eps_z, theta_z)"

[grid]
eps_z = {start = 0.02, stop = 0.98, num = 49}
eps_x = 0.15
theta_z = {start = 0, stop = "2*pi", num = 73}
theta_x = "pi"

[outputs]
bowl_depth = {kmax = 2}
"""

LEVELS_C = np.linspace(0, 1, 11)
LEVELS_D = np.linspace(0, 1, 11)


def bowl_depths(archive=None, *, n=241):
    """Draw Fig. bowl_depths; returns ``(figure, data)``.

    ``data["numeric_depth"]``: the archive's ``bowl_depth_z`` (``eps_z`` x ``theta_z``)
    that was contoured; ``data["eps"]``, ``data["theta"]`` its axes;
    ``data["analytic_c"]`` the fine-grid closed form.
    """
    from .. import analytic

    ds, computed = load(archive, DEFAULT_STUDY, "bowl_depths")
    need(ds, ("bowl_depth_z",), "bowl_depths", "bowl_depth", grid=("eps_z", "theta_z"))
    num = ds.bowl_depth_z
    for d in ("eps_x", "theta_x"):
        if d in num.dims:
            num = num.isel({d: 0})
    num = num.transpose("eps_z", "theta_z")
    eps_n = num.eps_z.values
    th_n = num.theta_z.values
    D = num.values
    e = np.linspace(0.005, 0.995, n)
    t = np.linspace(0.0, 2 * PI, n)
    E, T = np.meshgrid(e, t, indexing="ij")
    C = np.asarray(analytic.c(E, T), float)
    Dbelow = np.sqrt(C) - E
    data = {"eps": eps_n, "theta": th_n, "numeric_depth": D, "analytic_c": C}
    fig = new_figure(FIGSIZE)
    axes = fig.subplots(1, 2)
    En, Tn = np.meshgrid(eps_n, th_n, indexing="ij")
    for ax, Z, Zn, lev, lab, cmap in (
            (axes[0], C, D ** 2, LEVELS_C, r"$\mathfrak{c}(\epsilon,\theta)$", "viridis"),
            (axes[1], Dbelow, D - En, LEVELS_D, r"$\sqrt{\mathfrak{c}}-\epsilon$", "magma_r")):
        cf = ax.contourf(E, T / PI, Z, levels=lev, cmap=cmap)
        cb = fig.colorbar(cf, ax=ax, pad=0.02)
        cb.set_label(lab + " (analytic, Eq. c_bowls)", fontsize=8)
        if np.isfinite(Zn).any():
            cs = ax.contour(En, Tn / PI, np.ma.masked_invalid(Zn), levels=lev, colors="k",
                            linewidths=0.7)
            ax.clabel(cs, fontsize=6, fmt="%.2g")
        nob = ~np.isfinite(D)
        ax.contourf(En, Tn / PI, nob.astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["////"])
        ax.plot(e, e, "--", color="k", lw=1.3, label=r"minima $\theta=\epsilon\pi$")
        ax.plot(e, 1 + e, "--", color="0.85", lw=1.3, label=r"maxima $\theta=(1+\epsilon)\pi$")
        ax.set_xlabel(r"layer depth $\epsilon$")
        ax.set_ylabel(r"rotation angle $\theta/\pi$")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 2)
    axes[0].legend(fontsize=7, loc="upper left", framealpha=0.8)
    axes[0].set_title(r"(a) $\mathfrak{c}(\epsilon,\theta)$; black: numeric depth$^2$", fontsize=9)
    axes[1].set_title(r"(b) $\sqrt{\mathfrak{c}}-\epsilon$; black: numeric depth $-\ \epsilon$",
                      fontsize=9)
    src = "numeric bowls computed here (default study)" if computed else "numeric bowls from the archive"
    fig.suptitle("Fig. bowl_depths: depth of the period-one bowls; hatched: no bowl of period "
                 r"$\theta$ ($\theta<\epsilon\pi$ or $\theta>(1+\epsilon)\pi$); " + src, fontsize=9)
    fig.subplots_adjust(left=0.06, right=0.97, top=0.86, bottom=0.12, wspace=0.18)
    return fig, data
