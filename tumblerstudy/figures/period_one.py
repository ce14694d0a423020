"""Fig. p1_curv_exmpl (paper §4.1): period-one curves Upsilon for three parameter sets.

Green: normally hyperbolic, blue: normally elliptic (the paper's colours); solid: the
paper's Upsilon (bowls ∩ bowls in the bulk, caps ∩ caps in the layer); dotted: the
mixed intersections (bowl of one rotation ∩ cap of the other) that exist only in the
non-symmetric case and that the paper does not discuss (coloured by their Jacobian type:
the xz sign rule is reversed on them).  Drawn from the archive output
``period_one_curves`` (default: the three cases of the figure, computed here).
"""

from __future__ import annotations

import numpy as np

from ._common import (ELL_COLOR, HYP_COLOR, hemisphere, load, need, new_figure, paper_fig,
                      pi_label, plot3, protocol_of, setup_3d)

FIGSIZE = (9.0, 7.5)

DEFAULT_STUDY = """
[study]
name = "period_one_curves"
description = "Fig. p1_curv_exmpl: period-one curves for the paper's three parameter sets"

[[cases]]
eps_z = 0.15
eps_x = 0.15
theta_z = "pi"
theta_x = "pi"

[[cases]]
eps_z = 0.15
eps_x = 0.15
theta_z = "12*pi/11"
theta_x = "pi"

[[cases]]
eps_z = 0.2
eps_x = 0.1
theta_z = "12*pi/11"
theta_x = "pi"

[outputs]
period_one_curves = {}
"""

_VARS = ("p1_curve_position", "p1_curve_type", "p1_curve_region")


def _points(ds):
    """The parameter points of the archive as a list of 0-d datasets."""
    if "case" in ds.dims:
        return [ds.isel(case=i) for i in range(ds.sizes["case"])]
    grid = [d for d in ("eps_z", "eps_x", "theta_z", "theta_x") if d in ds[_VARS[0]].dims]
    st = ds.stack(_pt=grid)
    return [st.isel(_pt=i) for i in range(st.sizes["_pt"])]


def period_one_curves(archive=None, *, max_panels=3, elev=22, azim=-55):
    """Draw Fig. p1_curv_exmpl; returns ``(figure, data)``.

    ``data["curves"][k]``: list of ``(points (n, 3), type, region)`` drawn in panel ``k``;
    ``data["protocols"][k]``: its ``(eps_z, eps_x, theta_z, theta_x)``.
    """
    import mpl_toolkits.mplot3d  # noqa: F401

    ds, computed = load(archive, DEFAULT_STUDY, "period_one_curves")
    need(ds, _VARS, "period_one_curves", "period_one_curves")
    pts = _points(ds)[:max_panels]
    fig = new_figure(FIGSIZE)
    data = {"curves": [], "protocols": []}
    ncol = 2 if len(pts) > 1 else 1
    nrow = (len(pts) + ncol - 1) // ncol
    for k, pt in enumerate(pts):
        ez, ex, tz, tx = protocol_of(pt)
        ax = fig.add_subplot(nrow, ncol, k + 1, projection="3d")
        setup_3d(ax, elev=elev, azim=azim)
        hemisphere(ax, 1.0, n=17, color="0.8", lw=0.3, alpha=0.5)
        drawn = []
        P = pt["p1_curve_position"].values
        # colour: the xz rule on Upsilon (agrees with the Jacobian there), the Jacobian's
        # type on the mixed intersections (where the rule does not hold)
        typ = np.where(pt["p1_curve_region"].values > 2, pt["p1_curve_type_jacobian"].values,
                       pt["p1_curve_type"].values)
        reg = pt["p1_curve_region"].values
        for i in range(P.shape[0]):
            if reg[i] == 0:
                continue
            line = P[i][np.isfinite(P[i, :, 0])]
            col = HYP_COLOR if typ[i] == 1 else ELL_COLOR if typ[i] == 2 else "0.3"
            ls = "-" if reg[i] in (1, 2) else ":"
            plot3(ax, line, color=col, lw=2.0 if ls == "-" else 1.5, ls=ls)
            drawn.append((line, int(typ[i]), int(reg[i])))
        data["curves"].append(drawn)
        data["protocols"].append((ez, ex, tz, tx))
        ax.set_title(f"({'abcdef'[k]}) " + rf"$\theta_z={pi_label(tz)}$, $\epsilon_z={ez:g}$; "
                     rf"$\theta_x={pi_label(tx)}$, $\epsilon_x={ex:g}$", fontsize=9)
    from matplotlib.lines import Line2D

    fig.legend([Line2D([], [], color=HYP_COLOR, lw=2), Line2D([], [], color=ELL_COLOR, lw=2),
                Line2D([], [], color="0.3", ls=":")],
               ["normally hyperbolic", "normally elliptic",
                "mixed bowl/cap intersection (not in the paper)"],
               loc="lower right", fontsize=8, bbox_to_anchor=(0.95, 0.12))
    src = "computed here (default study)" if computed else "from the archive"
    fig.suptitle(paper_fig("p1_curv_exmpl") + ": period-one curves $\\Upsilon$ "
                 "(bowls $\\Sigma_1\\cap\\Sigma_2$, "
                 "caps $\\hat\\Sigma_1\\cap\\hat\\Sigma_2$), " + src, fontsize=10)
    fig.subplots_adjust(left=0.02, right=0.95, top=0.92, bottom=0.03, wspace=0.05, hspace=0.1)
    return fig, data
