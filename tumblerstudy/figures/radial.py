"""Fig. radial_change (paper §3): the necessary condition for radial transport.

One period of the tracer ``(-0.25, -0.5, -0.1)`` with ``theta_z = theta_x = 5 pi/12``:
3D path (blue: rotation about z, red: about x) over the shell of the seed's radius, and
``r = |X|`` against the total rotation angle with the flowing-layer intervals shaded.
Left: symmetric case, the tracer comes back to its shell; right: ``eps_x != eps_z``, the
switching point lies in the flowing layer and the radius changes.  The paper's caption
does not give the layer depths; the defaults ``eps_z = 0.15`` and ``eps_x in {0.15,
0.2}`` are ours.  Drawn from the model (:func:`tumblerstudy.trajectory`), no archive.
"""

from __future__ import annotations

import math

import numpy as np

from ._common import (FigureError, hemisphere, new_figure, paper_fig, pi_label, plot3, scatter3,
                      setup_3d)

POINT = (-0.25, -0.5, -0.1)
THETA = 5 * math.pi / 12
FIGSIZE = (9.0, 7.0)


def _shade(ax, angle_deg, lay, color="0.85"):
    edges = np.flatnonzero(np.diff(np.r_[0, lay.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        ax.axvspan(angle_deg[a], angle_deg[min(b, len(angle_deg) - 1)], color=color, lw=0)


def radial_change(archive=None, *, point=POINT, theta=THETA, eps_z=0.15, eps_x=(0.15, 0.2),
                  n_periods=1, samples_per_rotation=400):
    """Draw Fig. radial_change; returns ``(figure, data)``.

    ``data[eps_x]`` is the :func:`tumblerstudy.trajectory` dataset that was plotted.
    """
    import tumblerstudy as ts
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3d projection)

    if archive is not None:
        raise FigureError("figure radial_change is drawn from the model; it reads no archive")
    cols = list(eps_x)
    fig = new_figure(FIGSIZE)
    data = {}
    r0 = float(np.linalg.norm(point))
    gs = fig.add_gridspec(2, len(cols), height_ratios=[1.5, 1.0])
    for j, ex in enumerate(cols):
        p = ts.Protocol(eps_z, ex, theta, theta)
        tr = ts.trajectory(point, p, n_periods, samples_per_rotation)
        data[ex] = tr
        pos = tr.position.values
        ax = fig.add_subplot(gs[0, j], projection="3d")
        setup_3d(ax, lim=0.8, elev=15, azim=-50)
        hemisphere(ax, r0, n=17, color="0.7", lw=0.3)
        for axis, col in (("z", "tab:blue"), ("x", "tab:red")):
            sel = tr.axis.values == axis
            # break the line where the axis changes so the two colours do not join
            pts = np.where(sel[:, None], pos, np.nan)
            plot3(ax, pts, color=col, lw=1.4, label=f"rotation about {axis}")
        scatter3(ax, pos[:1], s=40, color="k", depthshade=False)
        scatter3(ax, pos[-1:], s=15, color="tab:orange", depthshade=False)
        kind = "symmetric" if ex == eps_z else "non-symmetric"
        ax.set_title(rf"({'abc'[j]}) {kind}: $\epsilon_z={eps_z:g}$, $\epsilon_x={ex:g}$", fontsize=9)
        if j == 0:
            ax.legend(fontsize=7, loc="upper left")
        ax2 = fig.add_subplot(gs[1, j])
        deg = np.degrees(tr.angle.values)
        _shade(ax2, deg, tr.in_layer.values)
        ax2.axhline(r0, ls="--", color="0.4", lw=1)
        for axis, col in (("z", "tab:blue"), ("x", "tab:red")):
            sel = tr.axis.values == axis
            # include the first sample of the next rotation so the curve is continuous
            sel = sel | np.r_[False, sel[:-1]]
            ax2.plot(deg, np.where(sel, tr.radius.values, np.nan), color=col, lw=1.4)
        ax2.set_xlabel(r"total rotation angle $\theta$ (degrees)")
        ax2.set_ylabel(r"$r=\sqrt{x^2+y^2+z^2}$")
        ax2.set_xlim(deg[0], deg[-1])
        dr = tr.radius.values[-1] - r0
        ax2.set_title(f"r after {n_periods} period(s): {tr.radius.values[-1]:.4f} (change {dr:+.4f});"
                      " shaded: flowing layer", fontsize=8)
    fig.suptitle(paper_fig("radial_change") + rf": tracer $({point[0]:g}, {point[1]:g}, {point[2]:g})$, "
                 rf"$\theta_z=\theta_x={pi_label(theta)}$" + "\n"
                 r"(layer depths not given in the paper's caption; $\epsilon$ values ours)",
                 fontsize=10)
    fig.subplots_adjust(left=0.08, right=0.97, top=0.90, bottom=0.08, hspace=0.12, wspace=0.25)
    return fig, data
