"""Figures of transport barriers and chaos: Figs. kam_tubes and spexplain, and a chaos map.

* ``kam_tubes`` (paper §4.5, Fig. kam_tubes): the island boundaries of the ``islands``
  output on the surfaces ``rbar`` stacked into the KAM tube around the normally
  elliptic period-one curve (black dots: boundaries, magenta: the tube meshed ring to
  ring, blue: the normally elliptic curve, green: the normally hyperbolic one, from
  §4.2's closed forms), and the island area against ``rbar`` with ``sqrt(c1)`` (the
  double saddle-node) and the upper bound of §4.2 marked.
* ``spexplain`` (§4.1, Fig. spexplain): bowls ``Sigma_1`` (dark) and ``Sigma_2`` (light)
  left, caps right, for the figure's two parameter sets, with the period-one curves
  (their intersections, :func:`tumblerstudy.period_one_curves`) drawn on them.  Purely
  analytic: no archive is read.
* ``chaos_map``: ``chaotic_fraction`` (output ``lyapunov``) and, if present,
  ``island_area`` (output ``islands``) over a 2-parameter slice ``theta_z`` or
  ``theta_x`` by ``rbar`` of an archive, with the analytic shell bounds of §4.2
  (``sqrt(max(c1, c3)) < rbar < sqrt(upper)``: the shells that carry bulk period-one
  points) drawn where both bowls are valid.
"""

from __future__ import annotations

import math

import numpy as np

from ._common import (ELL_COLOR, HYP_COLOR, FigureError, hemisphere, load, need, new_figure,
                      paper_fig, pi_label, plot3, setup_3d)

PI = math.pi
FIGSIZE_KAM = (10.0, 4.6)
FIGSIZE_SP = (9.0, 8.0)
FIGSIZE_MAP = (10.0, 4.4)

KAM_STUDY = """
[study]
name = "kam_tubes"
description = "Fig. kam_tubes: KAM islands on surfaces rbar, theta = pi, eps = 0.15"

[grid]
eps_z = 0.15
eps_x = 0.15
theta_z = "pi"
theta_x = "pi"
rbar = [0.55, 0.555, 0.565, 0.58, 0.6, 0.62, 0.64, 0.66]

[outputs]
islands = {rays = 16, seeds = 24, birkhoff_turns = 30, grid_spacing = 0}
"""

MAP_STUDY = """
[study]
name = "chaos_map"
description = "chaotic fraction and island area over (theta_z, rbar), theta_x = pi, eps = 0.15"

[grid]
eps_z = 0.15
eps_x = 0.15
theta_z = {start = "0.5*pi", stop = "1.15*pi", num = 10}
theta_x = "pi"
rbar = {start = 0.2, stop = 0.95, num = 12}

[outputs]
lyapunov = {tracers = 32, periods = 400}
islands = {rays = 12, seeds = 16, birkhoff_periods = 100, digits = 4.0, birkhoff_turns = 0, grid_spacing = 0}
"""

SP_SETS = ((0.15, 0.15, PI, PI), (0.2, 0.1, 12 * PI / 11, PI))


def _squeeze_to(da, keep):
    for d in list(da.dims):
        if d not in keep:
            if da.sizes[d] != 1:
                raise FigureError(f"the archive has {da.sizes[d]} values of {d}; this figure "
                                  f"needs one (slice the archive first)")
            da = da.isel({d: 0})
    return da


def _scalar(ds, name):
    v = ds[name].values
    return float(np.ravel(v)[0])


def _period_one_bulk(eps, tz, tx, lo2, up2, n=60):
    """Elliptic and hyperbolic bulk curves from §4.2's closed forms (``rbar`` in the bounds)."""
    from .. import analytic

    rb = np.sqrt(np.linspace(lo2, up2, n + 2)[1:-1])
    sf = analytic.shell_fixed_points(eps, tz, tx, rb)
    pos = np.asarray(sf.positions)
    types = np.asarray(sf.types)
    ex = np.asarray(sf.exists)
    out = {}
    for k in range(4):
        t = types[:, k]
        good = ex[:, k]
        kind = "elliptic" if (t[good] == "elliptic").all() and good.any() else "hyperbolic"
        out.setdefault(kind, []).append(np.where(good[:, None], pos[:, k], np.nan))
    return out


def kam_tubes(archive=None, *, elev=12, azim=45):
    """Draw Fig. kam_tubes from an ``islands`` archive over ``rbar``; returns ``(figure, data)``.

    ``data``: ``rbar``, ``area`` (divergence criterion), ``area_birkhoff``, ``rings``
    ``(m, 2, rays, 3)`` (the archive's ``island_boundary``), ``sqrt_c1``, ``sqrt_upper``;
    from version-2 archives also ``area_layer`` (islands of the cap elliptic points),
    ``area_bulk_followed`` (bulk islands not cut at the layer), both over ``2 pi rbar^2``,
    and ``layer_rings`` ``(m, 2, rays, 3)``.
    """
    from .. import analytic
    from ..dynamics.islands import ring_triangles

    ds, computed = load(archive, KAM_STUDY, "kam_tubes")
    need(ds, ("island_boundary", "island_area"), "kam_tubes", "islands", grid=("rbar",))
    bnd = _squeeze_to(ds.island_boundary, ("rbar", "island", "island_ray", "coord"))
    bnd = bnd.transpose("rbar", "island", "island_ray", "coord")
    area = _squeeze_to(ds.island_area, ("rbar",)).values
    area_b = _squeeze_to(ds.island_area_birkhoff, ("rbar",)).values
    rbar = bnd.rbar.values
    rings = bnd.values
    eps = _scalar(ds, "eps_z")
    tz, tx = _scalar(ds, "theta_z"), _scalar(ds, "theta_x")
    lo2, up2 = (float(v) for v in analytic.shell_bounds(eps, tz, tx))
    data = {"rbar": rbar, "area": area, "area_birkhoff": area_b, "rings": rings,
            "sqrt_c1": math.sqrt(lo2), "sqrt_upper": math.sqrt(up2)}
    if "island_region_area" in ds and "island_layer_boundary" in ds:
        # version-2 archives: the layer-cap islands and the bulk islands followed into the
        # layer, converted from fractions of the surface to fractions of 2 pi rbar^2
        ra = _squeeze_to(ds.island_region_area, ("rbar", "island_region"))
        ra = ra.transpose("rbar", "island_region").values
        S = _squeeze_to(ds.island_surface_area, ("rbar",)).values
        to_hemi = S / (2.0 * np.pi * rbar ** 2)
        lb = _squeeze_to(ds.island_layer_boundary, ("rbar", "island", "island_ray", "coord"))
        data["area_bulk_followed"] = ra[:, 0] * to_hemi
        data["area_layer"] = ra[:, 1] * to_hemi
        data["layer_rings"] = lb.transpose("rbar", "island", "island_ray", "coord").values
    fig = new_figure(FIGSIZE_KAM)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    setup_3d(ax, lim=0.75, elev=elev, azim=azim)
    hemisphere(ax, r=0.75, n=9, alpha=0.25)
    curves = _period_one_bulk(eps, tz, tx, lo2, up2)
    for kind, col in (("elliptic", ELL_COLOR), ("hyperbolic", HYP_COLOR)):
        for c in curves.get(kind, []):
            plot3(ax, c, color=col, lw=2)
    for isl in range(rings.shape[1]):
        R = rings[:, isl]
        have = np.isfinite(R).all(axis=(1, 2))
        if not have.any():
            continue
        Rh = R[have]
        for ring in Rh:
            plot3(ax, np.vstack([ring, ring[:1]]), ".-", color="k" if isl == 0 else "0.6",
                  ms=2, lw=0.4)
        if isl == 0 and Rh.shape[0] >= 2:
            V = Rh.reshape(-1, 3)
            tri = ring_triangles(Rh.shape[0], Rh.shape[1])
            ax.plot_trisurf(V[:, 0], V[:, 2], V[:, 1], triangles=tri, color="magenta",
                            alpha=0.35, linewidth=0)
    for ring in data.get("layer_rings", np.empty((0, 0, 0, 3))).reshape(-1, rings.shape[2], 3):
        if np.isfinite(ring).all():
            plot3(ax, np.vstack([ring, ring[:1]]), "-", color="tab:purple", lw=0.6)
    ax.set_title("KAM tube around the elliptic curve (blue, x > 0): rings black, mesh magenta;\n"
                 "grey: mirror across x = z; green: hyperbolic; purple: layer-cap islands",
                 fontsize=7)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.plot(rbar, area, "o-", color="k", label="divergence (paper's criterion)")
    ax2.plot(rbar, area_b, "s--", color="tab:orange", label="+ weighted Birkhoff")
    if "area_layer" in data:
        ax2.plot(rbar, data["area_bulk_followed"], "x:", color="0.4",
                 label="bulk islands followed into the layer")
        ax2.plot(rbar, data["area_layer"], "^-", color="tab:purple",
                 label="layer-cap islands (divergence)")
    ax2.axvline(math.sqrt(lo2), color="tab:red", ls=":", label=r"$\sqrt{\mathfrak{c}_1}$")
    ax2.axvline(math.sqrt(up2), color="0.5", ls=":", label="upper bound (§4.2)")
    ax2.set_xlabel(r"$\bar R$")
    ax2.set_ylabel(r"total island area / $2\pi\bar R^2$")
    ax2.legend(fontsize=7)
    src = "computed here (default study)" if computed else "from the archive"
    fig.suptitle(paper_fig("kam_tubes") + rf": $\theta_z={pi_label(tz)}$, $\theta_x={pi_label(tx)}$, "
                 rf"$\epsilon={eps:g}$; islands {src}", fontsize=9)
    fig.subplots_adjust(left=0.02, right=0.97, top=0.88, bottom=0.12, wspace=0.15)
    return fig, data


def spexplain(archive=None, *, n=61, elev=20, azim=-55):
    """Draw Fig. spexplain (analytic; ``archive`` is not used); returns ``(figure, data)``.

    ``data[(eps_z, eps_x, theta_z, theta_x)]``: the surfaces of
    :func:`tumblerstudy.dynamics.surfaces.bowls_and_caps` and ``"curves"`` (list of
    ``(region, type, points)``).
    """
    import tumblerstudy as ts

    from ..dynamics.surfaces import bowls_and_caps

    fig = new_figure(FIGSIZE_SP)
    data = {}
    for row, (ez, ex, tz, tx) in enumerate(SP_SETS):
        S = bowls_and_caps(ez, ex, tz, tx, n=n)
        cv = ts.period_one_curves(ts.Protocol(ez, ex, tz, tx), resolution=151, vertices=40,
                                  regions=("bulk", "layer"))
        S["curves"] = [(c.region, c.type, c.points) for c in cv.curves]
        data[(ez, ex, tz, tx)] = S
        for col, (k1, k2, region, lab) in enumerate(
                (("sigma1", "sigma2", "bulk", r"bowls $\Sigma_1$ (dark), $\Sigma_2$ (light)"),
                 ("cap1", "cap2", "layer", r"caps $\hat\Sigma_1$ (dark), $\hat\Sigma_2$ (light)"))):
            ax = fig.add_subplot(2, 2, 2 * row + col + 1, projection="3d")
            lim = 1.0
            setup_3d(ax, lim=lim, elev=elev, azim=azim)
            if col == 1:
                ax.set_zlim(-0.25, 0.02)
            for key, shade in ((k1, "0.35"), (k2, "0.8")):
                Y = np.ma.masked_invalid(S[key])
                ax.plot_surface(S["x"], S["z"], Y, color=shade, alpha=0.55, linewidth=0,
                                rstride=1, cstride=1, shade=False)
            for reg, typ, pts in S["curves"]:
                if reg == region:
                    plot3(ax, pts, color=ELL_COLOR if typ == "elliptic" else HYP_COLOR, lw=2)
            ax.set_title(rf"({'ab'[row]}) $\theta_z={pi_label(tz)}$, $\epsilon_z={ez:g}$, "
                         rf"$\theta_x={pi_label(tx)}$, $\epsilon_x={ex:g}$: " + lab, fontsize=7)
    fig.suptitle(paper_fig("spexplain") + r": surfaces of period-one points of $P_z$ (dark) and "
                 r"$P_x$ (light); "
                 "blue/green: their intersections (elliptic/hyperbolic)", fontsize=9)
    fig.subplots_adjust(left=0.02, right=0.96, top=0.92, bottom=0.03, hspace=0.12, wspace=0.05)
    return fig, data


def chaos_map(archive=None, *, variable="chaotic_fraction"):
    """Draw the chaos map of a ``theta_z`` (or ``theta_x``) x ``rbar`` slice; returns ``(figure, data)``.

    ``data``: ``theta`` (the swept angle), ``rbar``, ``chaotic_fraction`` and
    ``island_area`` (if present) as ``(theta, rbar)`` arrays, ``bounds`` (sqrt of the
    lower and upper bounds of §4.2 on a fine theta grid, NaN where a bowl is invalid).
    """
    from .. import analytic

    ds, computed = load(archive, MAP_STUDY, "chaos_map")
    need(ds, (variable,), "chaos_map", "lyapunov" if variable == "chaotic_fraction" else "islands")
    ang = [d for d in ("theta_z", "theta_x") if d in ds[variable].dims and ds.sizes[d] > 1]
    if len(ang) != 1 or "rbar" not in ds[variable].dims:
        raise FigureError("figure chaos_map needs a grid over exactly one of theta_z, theta_x "
                          "and over rbar")
    ang = ang[0]
    panels = [variable] + (["island_area"] if "island_area" in ds and variable != "island_area" else [])
    fields = {v: _squeeze_to(ds[v], (ang, "rbar")).transpose(ang, "rbar") for v in panels}
    th = fields[variable][ang].values
    rb = fields[variable].rbar.values
    ez, ex = _scalar(ds, "eps_z"), _scalar(ds, "eps_x")
    other = _scalar(ds, "theta_x" if ang == "theta_z" else "theta_z")
    tf = np.linspace(th.min(), th.max(), 300)
    bounds = None
    if ez == ex:
        tz, tx = (tf, other) if ang == "theta_z" else (other, tf)
        lo2, up2 = (np.asarray(v, float) for v in analytic.shell_bounds(ez, tz, tx))
        valid = np.asarray(analytic.bowl_valid(ez, tz) & analytic.bowl_valid(ez, tx), bool)
        valid = np.broadcast_to(valid, tf.shape)
        bounds = (np.where(valid, np.sqrt(lo2), np.nan), np.where(valid, np.sqrt(up2), np.nan))
    data = {"theta": th, "rbar": rb, "bounds": bounds, "theta_fine": tf,
            **{v: fields[v].values for v in panels}}
    fig = new_figure(FIGSIZE_MAP)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    labels = {"chaotic_fraction": "chaotic fraction of seeds (lyapunov)",
              "island_area": r"island area / $2\pi\bar R^2$ (islands)"}
    for ax, v in zip(axes, panels):
        pm = ax.pcolormesh(th / PI, rb, fields[v].values.T, shading="nearest",
                           cmap="magma" if v == "chaotic_fraction" else "viridis")
        fig.colorbar(pm, ax=ax, pad=0.02).set_label(labels.get(v, v), fontsize=8)
        if bounds is not None:
            ax.plot(tf / PI, bounds[0], "-", color="cyan", lw=1.5,
                    label=r"$\sqrt{\max(\mathfrak{c}_1,\mathfrak{c}_3)}$")
            ax.plot(tf / PI, bounds[1], "--", color="cyan", lw=1.5, label="upper bound §4.2")
            ax.legend(fontsize=7, loc="lower right")
        ax.set_xlabel(rf"$\{ang}/\pi$")
        ax.set_ylabel(r"$\bar R$")
        ax.set_ylim(rb.min(), rb.max())
    src = "computed here (default study)" if computed else "from the archive"
    fig.suptitle(rf"chaos map: $\epsilon_z={ez:g}$, $\epsilon_x={ex:g}$, other angle "
                 rf"${pi_label(other)}$; {src}; between the cyan lines the shells carry bulk "
                 "period-one points", fontsize=8)
    fig.subplots_adjust(left=0.06, right=0.97, top=0.88, bottom=0.13, wspace=0.2)
    return fig, data
