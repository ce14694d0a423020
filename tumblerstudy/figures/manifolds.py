"""Figs. 3d_manifolds and barriers (paper §5): manifolds of the hyperbolic period-one points.

``manifolds``: stable (black) and unstable (red) manifolds of the forward (x, z > 0) and rear
(x, z < 0) hyperbolic points of the surface ``rbar = 0.62`` (``theta = pi``, ``eps = 0.15``),
(a, b) in the flowing layer, grown for at most 27 periods, (c, d) in the bulk, at most 40
(the paper's counts; the arc length per branch is capped, and the periods reached are in the
returned data).  Computed from the model (:func:`tumblerstudy.manifold`); an archive is not
used.

``barriers``: (a) ``theta_z = theta_x = pi`` on 0.58-0.64, (b) ``theta_x = 19 pi / 20`` on 0.56
(where the bulk homoclinic connection is intact) and 0.58, 0.60 (where it is broken), each
surface labelled with its status from the ``connections`` output: on each surface,
the branches of ``W^s`` of the bulk hyperbolic points, followed until they come within
``capture`` of a hyperbolic point (thick: a heteroclinic (a) or homoclinic (b) trajectory
candidate; whether it is intact is the ``connections`` output's ``connection_status``), else
up to the arc length cap (thin).  Points: crosses.
"""

from __future__ import annotations

import math

import numpy as np

from ._common import hemisphere, new_figure, paper_fig, plot3, scatter3, setup_3d

PI = math.pi
EPS = 0.15
FIGSIZE = (10.0, 9.0)
FIGSIZE_BARRIERS = (11.0, 5.5)
MANIFOLDS_DEFAULT = dict(rbar=0.62, periods_layer=27, periods_bulk=40, arc_length=3.0,
                         alpha_layer=1e-6, alpha_bulk=1e-4)
# (a): the heteroclinic barrier, intact on every surface; (b): the homoclinic connection,
# intact on 0.56 and broken from 0.58 (connections output; homoclinic_critical: 0.565)
BARRIERS_DEFAULT = dict(rbars=(0.58, 0.6, 0.62, 0.64), rbars_b=(0.56, 0.58, 0.6), arc_length=1.6,
                        capture=0.02, alpha=1e-3)


def _hyperbolic(theta_x, rbar):
    from ..scenes.connections import hyperbolic_points

    return hyperbolic_points(EPS, PI, theta_x, rbar)


def _curve(ds, br):
    n = int(ds.n_vertices.sel(branch=br))
    return ds.position.sel(branch=br).values[:n]


def manifolds(archive=None, **options):
    """Fig. 3d_manifolds (see the module docstring).  Returns ``(figure, data)``."""
    from .. import Protocol, manifold

    o = dict(MANIFOLDS_DEFAULT, **options)
    prot = Protocol(EPS, EPS, PI, PI)
    pts = _hyperbolic(PI, o["rbar"])
    fig = new_figure(FIGSIZE)
    data = {}
    titles = {(1, 0): "(a) forward (x, z > 0), flowing layer",
              (1, 1): "(b) rear (x, z < 0), flowing layer",
              (0, 0): "(c) forward (x, z > 0), bulk", (0, 1): "(d) rear (x, z < 0), bulk"}
    for k, key in enumerate([(1, 0), (1, 1), (0, 0), (0, 1)]):
        ax = fig.add_subplot(2, 2, k + 1, projection="3d")
        hemisphere(ax, r=o["rbar"], n=13, alpha=0.3)
        setup_3d(ax, lim=o["rbar"], elev=25, azim=-60 if key[0] == 1 else 120)
        ax.set_title(titles[key], fontsize=9)
        if key not in pts:
            continue
        X = pts[key]
        reg = "layer" if key[0] == 1 else "bulk"
        per = o["periods_layer"] if key[0] == 1 else o["periods_bulk"]
        alpha = o["alpha_layer"] if key[0] == 1 else o["alpha_bulk"]
        entry = {"point": X}
        for kind, color in (("stable", "k"), ("unstable", "tab:red")):
            ds = manifold(X, prot, kind, periods=per, arc_length=o["arc_length"], alpha=alpha)
            for br in ("+", "-"):
                P = _curve(ds, br)
                plot3(ax, P, color=color, lw=0.6)
                entry[f"{kind}{br}"] = P
            entry[f"{kind}_periods_reached"] = ds.periods_reached.values.tolist()
            entry[f"{kind}_invariance_error"] = float(ds.invariance_error.max())
        scatter3(ax, X[None], marker="x", color="tab:green", s=40)
        data[f"{reg}_{'forward' if key[1] == 0 else 'rear'}"] = entry
    fig.suptitle(paper_fig("3d_manifolds") + rf": $W^s$ (black), $W^u$ (red), $\bar R$ = {o['rbar']}, $\theta$ = $\pi$, "
                 rf"$\epsilon$ = {EPS}", fontsize=10)
    return fig, data


def _truncate(P, targets, capture, exclude):
    """Cut ``P`` at its first vertex within ``capture`` of a target, after it has left the
    ``exclude`` ball of its start; returns ``(piece, index of the target or -1)``."""
    start = P[0]
    left = np.linalg.norm(P - start, axis=1) > exclude
    d = np.stack([np.linalg.norm(P - T, axis=1) for T in targets], axis=1)
    hit = left[:, None] & (d < capture)
    rows = np.flatnonzero(hit.any(axis=1))
    if rows.size == 0:
        return P, -1
    i = int(rows[0])
    return P[:i + 1], int(np.argmax(hit[i]))


def connection_labels(theta_x, rbar, homoclinic):
    """``(label, status)`` of the bulk connection of the surface from the ``connections``
    output: heteroclinic (source != target) or homoclinic (source == target) pairs; status 1
    where some pair is intact, 0 where resolved pairs are all broken, -1 none resolved."""
    from ..scenes.base import get_output

    conn = get_output("connections")
    r = conn.run_point({"eps_z": EPS, "eps_x": EPS, "theta_z": PI, "theta_x": theta_x,
                        "rbar": rbar}, conn.validate_knobs({}), {"kind": "exact"})
    st, sp = r["connection_status"][0], r["connection_split_max"][0]
    pairs = [(a, a) for a in (0, 1)] if homoclinic else [(0, 1), (1, 0)]
    s = np.concatenate([st[a, b].ravel() for a, b in pairs])
    m = np.concatenate([sp[a, b].ravel() for a, b in pairs])
    kind = "homoclinic" if homoclinic else "heteroclinic"
    if np.any(s == 1):
        return f"{rbar:g}: {kind} intact (split {np.nanmin(m[s == 1]):.0e})", 1
    if np.any(s == 0):
        return f"{rbar:g}: {kind} broken (split {np.nanmax(m[s == 0]):.2g})", 0
    return f"{rbar:g}: {kind} not resolved", -1


def barriers(archive=None, **options):
    """Fig. barriers (see the module docstring).  Returns ``(figure, data)``."""
    from .. import Protocol, manifold

    o = dict(BARRIERS_DEFAULT, **options)
    fig = new_figure(FIGSIZE_BARRIERS)
    data = {}
    panels = [(PI, r"(a) $\theta_z = \theta_x = \pi$", o["rbars"], False),
              (19 * PI / 20, r"(b) $\theta_z = \pi \neq \theta_x = 19\pi/20$", o["rbars_b"], True)]
    for k, (tx, title, rbars, homoclinic) in enumerate(panels):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        setup_3d(ax, lim=0.7, elev=20, azim=-50)
        prot = Protocol(EPS, EPS, PI, tx)
        rows, labels = [], []
        colors = ("k", "tab:blue", "tab:purple", "tab:brown")
        for i_r, rbar in enumerate(rbars):
            label, status = connection_labels(tx, rbar, homoclinic)
            labels.append(dict(rbar=rbar, status=status, label=label))
            col = colors[i_r % len(colors)]
            pts = _hyperbolic(tx, rbar)
            bulk = [pts[(0, r)] for r in (0, 1) if (0, r) in pts]
            for ip, X in enumerate(bulk):
                ds = manifold(X, prot, "stable", periods=400, arc_length=o["arc_length"],
                              alpha=o["alpha"], max_evaluations=1_000_000)
                for br in ("+", "-"):
                    P, hit = _truncate(_curve(ds, br), bulk, o["capture"], 0.05)
                    plot3(ax, P, color=col, lw=1.4 if hit >= 0 else 0.4,
                          label=label if (ip, br) == (0, "+") else None)
                    rows.append(dict(rbar=rbar, point=ip, branch=br, reaches=hit,
                                     length=float(np.linalg.norm(np.diff(P, axis=0),
                                                                 axis=1).sum())))
                scatter3(ax, X[None], marker="x", color="tab:green", s=30)
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=6, loc="upper left", title=r"$\bar R$ (connections output)",
                  title_fontsize=6)
        data["theta_x=%.6f" % tx] = rows
        data["labels theta_x=%.6f" % tx] = labels
    fig.suptitle(paper_fig("barriers") + r": $W^s$ of the bulk hyperbolic points ($\epsilon$ = " + f"{EPS}" +
                 "); thick: reaches a hyperbolic point; legend: the bulk connection's status",
                 fontsize=9)
    return fig, data


FIGSIZE_FIBRES = (11.0, 5.0)
FIBRES_DEFAULT = dict(eps_x=0.1515, rbars=(0.57, 0.59, 0.61, 0.63, 0.65), arc_length=1.5,
                      n_section=15, section_y=-0.3, alpha=1e-5)


def fibres(archive=None, **options):
    """Non-symmetric case: fibres of the bulk normally hyperbolic curve and a section trace.

    ``eps_z = 0.15 != eps_x`` (default ``0.1515``), ``theta = pi``.  (a) The curve of
    fixed points (polished from Eq. xyz_soln_case1's symmetric points, green) and the strong
    stable (black) and unstable (red) fibres of points on it (grown in 3D by
    :func:`tumblerstudy.dynamics.fibers.fiber`; the curve's 2D manifolds are the unions of
    these fibres).  (b) The trace of ``W^u`` and ``W^s`` of the curve on the plane
    ``y = section_y``, sampled by the crossings of the fibres of ``n_section`` curve points
    (points, not joined: the sampling is not adaptive across fibres).  Not a figure of the
    paper: its §6 leaves these manifolds open; its Fig. sepr_perturb is a template
    (Rayleigh-Benard cells), not the tumbler.  From the model; an archive is not used.
    """
    from .. import Protocol
    from ..dynamics.fibers import curve_point, fiber, section_trace

    o = dict(FIBRES_DEFAULT, **options)
    prot = Protocol(EPS, float(o["eps_x"]), PI, PI)
    t2 = math.tan(0.5 * (PI - EPS * PI)) ** 2
    c = EPS ** 2 * (1 + t2) / (1 + EPS ** 2 * t2)

    def guess(r):
        x = math.sqrt((r * r - c) / (1 - c))
        return np.array([x, -math.sqrt(c - (1 + c) / (1 - c) * (r * r - c)), x])

    fig = new_figure(FIGSIZE_FIBRES)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    hemisphere(ax, r=1.0, n=13, alpha=0.25)
    setup_3d(ax, lim=0.8, elev=20, azim=-60)
    ax.set_title(r"(a) curve (green), strong $W^{ss}$ (black), $W^{uu}$ (red)", fontsize=9)
    curve = np.array([curve_point(guess(r), prot)[0]
                      for r in np.linspace(c ** 0.5 + 1e-3, 0.67, 40)])
    plot3(ax, curve, color="tab:green", lw=1.5)
    data = {"curve": curve, "fibres": {}}
    for r in o["rbars"]:
        for kind, color in (("stable", "k"), ("unstable", "tab:red")):
            ds = fiber(guess(r), prot, kind, arc_length=o["arc_length"], periods=300,
                       alpha=o["alpha"], max_shift=0.05)
            for br in ("+", "-"):
                P = _curve(ds, br)
                plot3(ax, P, color=color, lw=0.5)
                data["fibres"][f"{r:g}/{kind}{br}"] = P
    ax2 = fig.add_subplot(1, 2, 2)
    rs = np.linspace(0.565, 0.66, int(o["n_section"]))
    for kind, color in (("stable", "k"), ("unstable", "tab:red")):
        tr = section_trace(np.array([guess(r) for r in rs]), prot, kind, normal=(0, 1, 0),
                           offset=o["section_y"], arc_length=o["arc_length"], periods=300,
                           alpha=o["alpha"], max_shift=0.05)
        Q = tr.position.values
        ax2.plot(Q[:, 0], Q[:, 2], ".", color=color, ms=3, label=f"$W^{kind[0]}$ crossings")
        data[f"section_{kind}"] = Q
        data[f"section_{kind}_invariance_error"] = float(np.nanmax(tr.invariance_error))
    k = np.flatnonzero(np.diff(np.sign(curve[:, 1] - o["section_y"])))
    if k.size:
        ax2.plot(curve[k, 0], curve[k, 2], "x", color="tab:green", ms=8, label="curve")
    th = np.linspace(0, 2 * PI, 200)
    rr = math.sqrt(1 - o["section_y"] ** 2)
    ax2.plot(rr * np.cos(th), rr * np.sin(th), color="0.6", lw=0.6)
    ax2.set_aspect("equal")
    ax2.set_xlabel("x")
    ax2.set_ylabel("z")
    ax2.legend(fontsize=7, loc="lower left")
    ax2.set_title(f"(b) section y = {o['section_y']:g}: fibres of {len(rs)} curve points",
                  fontsize=9)
    fig.suptitle(rf"Non-symmetric case $\epsilon_z$ = {EPS}, $\epsilon_x$ = {o['eps_x']:g}, "
                 rf"$\theta_z = \theta_x = \pi$: manifolds of the normally hyperbolic bulk curve",
                 fontsize=10)
    return fig, data
