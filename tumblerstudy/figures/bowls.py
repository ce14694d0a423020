"""Fig. bowl_depths (paper §4.4): depth of the period-one bowls against (eps, theta).

(a) the square of the depth, (b) how far the bowl reaches below the layer (depth - eps),
with the lines of minima ``theta = eps pi`` (dark dashed) and maxima
``theta = (1 + eps) pi`` (light dashed) of ``c`` (Eq. c_bowls).

Filled contours: the closed form on a fine grid, where it describes a bowl:

* ``eps pi <= theta <= (1 + eps) pi``: the paper's bowl, ``c(eps, theta)``;
* ``theta > (1 + eps) pi``: no streamline has period ``theta`` (Eq. period), so Eq. c_bowls
  describes nothing there (its value there, deep just above ``(1 + eps) pi`` and shallow
  towards ``2 pi``, is drawn only as thin dotted contours).  The period-one bowls there are the *resonant* ones, streamlines of period
  ``theta/k`` that close after ``k`` circuits; the deepest (smallest ``k``, here
  ``k = 2``) is filled, ``c(eps, theta/k)``, and back-hatched.  At ``theta = 2 pi``,
  ``eps = 0.15`` it reaches ``sqrt(c(0.15, pi)) - 0.15 = 0.39`` below the layer;
* ``theta < eps pi``: no bowl at all (hatched).

Black contour lines: the numeric depths of the ``bowl_depth`` output (bisection on the
exact streamline period, z rotation): ``bowl_depth_z`` where the paper's bowl exists and
the deepest of ``bowl_depth_z_resonant`` where it does not.  So the figure shows the
bowls the map has, not the formula's value where it has none.
"""

from __future__ import annotations

import math

import numpy as np

from ._common import load, need, new_figure, paper_fig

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


def _deepest_closed_form(E, T, kmax):
    """``(depth, k)``: ``sqrt(c(eps, theta/k))`` for the smallest ``k <= kmax`` whose period
    ``theta/k`` a streamline has (NaN, 0 where none)."""
    from .. import analytic

    R = np.asarray(analytic.resonant_bowl_depths(E, T, kmax=kmax), float)   # (..., kmax)
    have = np.isfinite(R)
    k = np.where(have.any(axis=-1), np.argmax(have, axis=-1) + 1, 0)
    depth = np.take_along_axis(R, np.clip(k - 1, 0, None)[..., None], axis=-1)[..., 0]
    return np.where(k > 0, depth, np.nan), k


def bowl_depths(archive=None, *, n=241):
    """Draw Fig. bowl_depths; returns ``(figure, data)``.

    ``data["numeric_depth"]``: the archive's ``bowl_depth_z`` (``eps_z`` x ``theta_z``);
    ``data["numeric_deepest"]``: the depth contoured in black (``bowl_depth_z``, or where
    it is NaN the deepest resonant depth ``bowl_depth_z_resonant``); ``data["eps"]``,
    ``data["theta"]`` their axes; ``data["analytic_c"]`` the fine-grid Eq. c_bowls;
    ``data["filled_depth"]`` the fine-grid depth filled (closed form of the deepest bowl
    that exists) and ``data["filled_k"]`` its order ``k`` (0: no bowl).
    """
    from .. import analytic

    ds, computed = load(archive, DEFAULT_STUDY, "bowl_depths")
    need(ds, ("bowl_depth_z",), "bowl_depths", "bowl_depth", grid=("eps_z", "theta_z"))

    def plane(v):
        for d in ("eps_x", "theta_x"):
            if d in v.dims:
                v = v.isel({d: 0})
        return v

    num = plane(ds.bowl_depth_z).transpose("eps_z", "theta_z")
    eps_n = num.eps_z.values
    th_n = num.theta_z.values
    D = num.values
    if "bowl_depth_z_resonant" in ds:
        res = plane(ds.bowl_depth_z_resonant).transpose("eps_z", "theta_z", "resonance").values
        have = np.isfinite(res)
        first = np.take_along_axis(res, np.argmax(have, axis=-1)[..., None], axis=-1)[..., 0]
        Dn = np.where(np.isfinite(D), D, np.where(have.any(axis=-1), first, np.nan))
    else:
        Dn = D
    kmax = int(ds.sizes.get("resonance", 0)) + 1
    e = np.linspace(0.005, 0.995, n)
    t = np.linspace(0.0, 2 * PI, n)
    E, T = np.meshgrid(e, t, indexing="ij")
    C = np.asarray(analytic.c(E, T), float)
    Fd, Fk = _deepest_closed_form(E, T, max(kmax, 2))
    data = {"eps": eps_n, "theta": th_n, "numeric_depth": D, "numeric_deepest": Dn,
            "analytic_c": C, "filled_depth": Fd, "filled_k": Fk}
    fig = new_figure(FIGSIZE)
    axes = fig.subplots(1, 2)
    En, Tn = np.meshgrid(eps_n, th_n, indexing="ij")
    invalid = Fk != 1
    for ax, Z, Zc, Zn, lev, lab, cmap in (
            (axes[0], Fd ** 2, C, Dn ** 2, LEVELS_C, r"depth$^2$ ($\mathfrak{c}$)", "viridis"),
            (axes[1], Fd - E, np.sqrt(C) - E, Dn - En, LEVELS_D,
             r"depth $-\ \epsilon$ ($\sqrt{\mathfrak{c}}-\epsilon$)", "magma_r")):
        cf = ax.contourf(E, T / PI, np.ma.masked_invalid(Z), levels=lev, cmap=cmap)
        cb = fig.colorbar(cf, ax=ax, pad=0.02)
        cb.set_label(lab + ", closed form", fontsize=8)
        # Eq. c_bowls where it describes no streamline: thin dotted, for comparison
        ax.contour(E, T / PI, np.ma.masked_where(~invalid, Zc), levels=lev, colors="0.55",
                   linewidths=0.5, linestyles=":")
        if np.isfinite(Zn).any():
            cs = ax.contour(En, Tn / PI, np.ma.masked_invalid(Zn), levels=lev, colors="k",
                            linewidths=0.7)
            ax.clabel(cs, fontsize=6, fmt="%.2g")
        ax.contourf(E, T / PI, (Fk == 0).astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["////"])
        ax.contourf(E, T / PI, (Fk >= 2).astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["\\\\"])
        ax.plot(e, e, "--", color="k", lw=1.3, label=r"minima of $\mathfrak{c}$: $\theta=\epsilon\pi$")
        ax.plot(e, 1 + e, "--", color="0.85", lw=1.3,
                label=r"maxima of $\mathfrak{c}$: $\theta=(1+\epsilon)\pi$")
        ax.set_xlabel(r"layer depth $\epsilon$")
        ax.set_ylabel(r"rotation angle $\theta/\pi$")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 2)
    axes[0].legend(fontsize=7, loc="upper left", framealpha=0.8)
    axes[0].set_title(r"(a) depth$^2$; black: numeric depth$^2$", fontsize=9)
    axes[1].set_title(r"(b) reach below the layer, depth $-\ \epsilon$; black: numeric",
                      fontsize=9)
    src = "numeric bowls computed here (default study)" if computed else "numeric bowls from the archive"
    fig.suptitle(f"{paper_fig('bowl_depths')}: deepest period-one bowl of one rotation; {src}\n"
                 r"hatched /: no bowl ($\theta<\epsilon\pi$); hatched \: resonant bowl of period "
                 r"$\theta/2$ ($\theta>(1+\epsilon)\pi$: no streamline has period $\theta$; "
                 r"the closed form for $\mathfrak{c}$ of §4.1 dotted there)", fontsize=8)
    fig.subplots_adjust(left=0.06, right=0.97, top=0.84, bottom=0.12, wspace=0.18)
    return fig, data
