"""Figs. psecs_wns and psecs_dsnbf (paper §4.3, §4.5): Poincare sections from ``poincare`` archives.

psecs_wns (:func:`poincare_sections`): rows are shells ``rbar`` (not pierced by the
period-one curves / pierced / enclosing them), columns the layer-depth ratio
``eps_x/eps_z = 1, 1.01, 1.1``; ``theta_z = theta_x = pi``, ``eps_z = 0.15``.  Tracers
start on the transect ``z = -x`` of the shell in the bulk; one colour per tracer.  The
paper states ``rbar = 0.9`` for row (c) (§4.3, Fig. escape_rates) and ``rbar = 0.62`` for
row (b) (§5 studies "the invariant surface ... of Fig. psecs_wns(b)(i)", and the caption of
Fig. 3d_manifolds gives it as ``rbar = 0.62``); ``0.45`` for row (a) is our choice in the
"not pierced" class (by Eq. case1_rb2_ineq the shells with ``0.5449 < rbar < 0.6716`` are
pierced).  The bulk period-one curves of each protocol are drawn (the paper omits the layer
ones "for clarity").

psecs_dsnbf (:func:`saddle_node`): the symmetric case ``eps = 0.15``, ``theta = pi``,
seen from below, as ``rbar -> sqrt(c1)+ = 0.5449...``: the KAM islands at the elliptic
points shrink and the elliptic/hyperbolic pairs merge (double saddle-node).  The default
panels are ``rbar = 0.6, 0.56`` and, for panel (c), the tangent shell ``rbar = sqrt(c1)``
itself (§4.2: "a single parabolic point"; the caption: "For rbar = sqrt(c1), there is only
a single parabolic period-one point").  The analytic shell fixed points (Eq.
xyz_soln_case1) are marked.
"""

from __future__ import annotations

import math

import numpy as np

from ._common import (ELL_COLOR, HYP_COLOR, FigureError, hemisphere, load, need, new_figure,
                      paper_fig, pi_label, plot3, protocol_of, scatter3, setup_3d)

FIGSIZE_WNS = (10.0, 10.0)
FIGSIZE_DSNBF = (11.0, 4.4)

_WNS_TEMPLATE = """
[study]
name = "psecs_wns"
description = "Fig. psecs_wns: Poincare sections, symmetric and weakly non-symmetric"

[grid]
eps_z = 0.15
eps_x = [0.15, 0.1515, 0.165]   # 100 %, 101 %, 110 % of eps_z
theta_z = "pi"
theta_x = "pi"
rbar = [0.45, 0.62, 0.9]   # (b): 0.62 as in §5 / Fig. 3d_manifolds

[outputs]
poincare = {{tracers = {tracers}, periods = {periods}}}
"""

_DSNBF_TEMPLATE = """
[study]
name = "psecs_dsnbf"
description = "Fig. psecs_dsnbf: sections seen from below as rbar -> sqrt(c1)+"

[grid]
eps_z = 0.15
eps_x = 0.15
theta_z = "pi"
theta_x = "pi"
rbar = [0.6, 0.56, 0.5449303627002884]   # (c): sqrt(c(0.15, pi)), the tangent shell

[outputs]
poincare = {{tracers = {tracers}, periods = {periods}}}
"""

#: Sizes of the defaults computed without an archive (the paper: 500 periods).
WNS_DEFAULT = dict(tracers=20, periods=500)
DSNBF_DEFAULT = dict(tracers=30, periods=500)


def wns_study(tracers=20, periods=500):
    return _WNS_TEMPLATE.format(tracers=tracers, periods=periods)


def dsnbf_study(tracers=30, periods=500):
    return _DSNBF_TEMPLATE.format(tracers=tracers, periods=periods)


def _curves(protocol, regions=("bulk",)):
    from ..scenes.period_one_curves import period_one_curves as p1c

    return p1c(protocol, resolution=301, vertices=80, regions=regions).curves


def _draw_curves(ax, curves, rmax=None, lw=2.0):
    """Draw the curves, cut at ``|X| <= rmax`` (matplotlib's 3D axes do not clip)."""
    for c in curves:
        col = HYP_COLOR if c.type == "hyperbolic" else ELL_COLOR
        pts = c.points
        if rmax is not None:
            pts = np.where((np.linalg.norm(pts, axis=1) <= rmax)[:, None], pts, np.nan)
        plot3(ax, pts, color=col, lw=lw)


def _tracer_colors(n):
    from matplotlib import colormaps

    cmap = colormaps["tab20"] if n <= 20 else colormaps["turbo"]
    return [cmap(i % 20 / 19.0 if n <= 20 else i / max(n - 1, 1)) for i in range(n)]


def _squeeze_point(ds, **sel):
    sub = ds.sel(**sel, method="nearest") if sel else ds
    for d in ("eps_z", "eps_x", "theta_z", "theta_x", "rbar"):
        if d in sub.dims:
            if sub.sizes[d] != 1:
                raise FigureError(f"the archive varies {d}; select one value first "
                                  f"(e.g. ds.sel({d}=...))")
            sub = sub.isel({d: 0})
    return sub


def _title_periods(ds, computed):
    n = int(ds.period.values.max())
    k = ds.sizes["period"]
    what = f"{n} periods" + ("" if k == n + 1 else f" ({k} stored)")
    return what + (" - computed here (default study)" if computed else "")


def poincare_sections(archive=None, *, periods=None, tracers=None, elev=-20, azim=-60,
                      markersize=0.4):
    """Draw Fig. psecs_wns (3 x 3 Poincare sections); returns ``(figure, data)``.

    The archive needs the ``poincare`` output on a grid with 3 (or fewer) ``rbar`` and
    ``eps_x`` values (rows, columns).  ``data[(rbar, eps_x)]`` is the ``(tracer, period,
    coord)`` array plotted in that panel.
    """
    import mpl_toolkits.mplot3d  # noqa: F401

    kw = dict(WNS_DEFAULT)
    kw.update({k: v for k, v in (("periods", periods), ("tracers", tracers)) if v is not None})
    ds, computed = load(archive, wns_study(**kw), "poincare_sections")
    need(ds, ("poincare_position",), "poincare_sections", "poincare", grid=("eps_x", "rbar"))
    rbars = np.atleast_1d(ds.rbar.values)[:3]
    exs = np.atleast_1d(ds.eps_x.values)[:3]
    fig = new_figure(FIGSIZE_WNS)
    data = {}
    colors = _tracer_colors(ds.sizes["tracer"])
    for i, rb in enumerate(rbars):
        for j, ex in enumerate(exs):
            pt = _squeeze_point(ds, rbar=rb, eps_x=ex)
            ez, ex_, tz, tx = protocol_of(pt)
            P = pt.poincare_position.values
            data[(float(rb), float(ex))] = P
            ax = fig.add_subplot(len(rbars), len(exs), i * len(exs) + j + 1, projection="3d")
            lim = max(0.5, float(rb) + 0.05)
            setup_3d(ax, lim=lim, elev=elev, azim=azim)
            for t in range(P.shape[0]):
                scatter3(ax, P[t], s=markersize, color=colors[t], depthshade=False, linewidths=0,
                         rasterized=True)
            _draw_curves(ax, _curves((ez, ex_, tz, tx)), rmax=lim, lw=1.6)
            ax.grid(False)
            pct = 100 * ex_ / ez
            ax.set_title(rf"({'abc'[i]})({'i' * (j + 1) if j < 2 else 'iii'}) $\bar R={rb:g}$, "
                         rf"$\epsilon_x={ex_:g}$ ({pct:.0f}% of $\epsilon_z$)", fontsize=8)
    pt0 = _squeeze_point(ds, rbar=rbars[0], eps_x=exs[0])
    ez, _, tz, tx = protocol_of(pt0)
    fig.suptitle(paper_fig("psecs_wns") + rf": Poincaré sections, $\epsilon_z={ez:g}$, "
                 rf"$\theta_z={pi_label(tz)}$, $\theta_x={pi_label(tx)}$; "
                 + _title_periods(ds, computed) + "\n"
                 "tracers on the transect z = -x of the shell (one colour each); "
                 "green/blue: normally hyperbolic/elliptic period-one curves (bulk)", fontsize=9)
    fig.subplots_adjust(left=0.0, right=1.0, top=0.91, bottom=0.02, wspace=0.0, hspace=0.12)
    return fig, data


def saddle_node(archive=None, *, periods=None, tracers=None, markersize=0.5):
    """Draw Fig. psecs_dsnbf (sections from below as ``rbar -> sqrt(c1)+``); ``(figure, data)``.

    ``data[rbar]`` is the ``(tracer, period, coord)`` array plotted, ``data["sqrt_c1"]``
    the critical radius.
    """
    import mpl_toolkits.mplot3d  # noqa: F401

    from .. import analytic

    kw = dict(DSNBF_DEFAULT)
    kw.update({k: v for k, v in (("periods", periods), ("tracers", tracers)) if v is not None})
    ds, computed = load(archive, dsnbf_study(**kw), "saddle_node")
    need(ds, ("poincare_position",), "saddle_node", "poincare", grid=("rbar",))
    rbars = sorted(np.atleast_1d(ds.rbar.values), reverse=True)[:4]
    fig = new_figure(FIGSIZE_DSNBF)
    pt0 = _squeeze_point(ds, rbar=rbars[0])
    ez, ex, tz, tx = protocol_of(pt0)
    sc = float(np.sqrt(analytic.c(ez, tz)))
    data = {"sqrt_c1": sc}
    curves = _curves((ez, ex, tz, tx), regions=("bulk", "layer"))
    colors = _tracer_colors(ds.sizes["tracer"])
    for k, rb in enumerate(rbars):
        pt = _squeeze_point(ds, rbar=rb)
        P = pt.poincare_position.values
        data[float(rb)] = P
        ax = fig.add_subplot(1, len(rbars), k + 1, projection="3d")
        setup_3d(ax, lim=0.65, elev=-90, azim=-90)
        ax.set_zticks([])
        ax.set_zlabel("")
        ax.grid(False)
        for t in range(P.shape[0]):
            scatter3(ax, P[t], s=markersize, color=colors[t], depthshade=False, linewidths=0,
                     rasterized=True)
        _draw_curves(ax, curves, rmax=0.7)
        fp = analytic.shell_fixed_points(ez, tz, tx, float(rb))
        xyz = np.asarray(fp.positions, float).reshape(-1, 3)
        ok = np.asarray(fp.exists, bool).reshape(-1)
        if ok.any():
            scatter3(ax, xyz[ok], s=25, facecolors="none", edgecolors="k", linewidths=0.8,
                     depthshade=False)
        if abs(rb - sc) <= 1e-12:
            head = (rf"({'abcd'[k]}) $\bar R=\sqrt{{\mathfrak{{c}}_1}}={sc:.4f}$: tangent shell, "
                    "one parabolic point")
        else:
            head = (rf"({'abcd'[k]}) $\bar R={rb:g}$ ($\bar R-\sqrt{{\mathfrak{{c}}_1}}"
                    rf"={rb - sc:.4f}$)")
        ax.set_title(head, fontsize=9)
    fig.suptitle(paper_fig("psecs_dsnbf") + rf": sections seen from below, $\epsilon_z=\epsilon_x={ez:g}$, "
                 rf"$\theta_z=\theta_x={pi_label(tz)}$, $\bar R\to\sqrt{{\mathfrak{{c}}_1}}^+={sc:.4f}$; "
                 + _title_periods(ds, computed) + "\n"
                 "green/blue: normally hyperbolic/elliptic period-one curves; "
                 "circles: analytic shell fixed points (§4.2, case 1)", fontsize=9)
    fig.subplots_adjust(left=0.0, right=1.0, top=0.84, bottom=0.02, wspace=0.0)
    return fig, data
