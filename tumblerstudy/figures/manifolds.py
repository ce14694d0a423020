"""Figs. 3d_manifolds and barriers (paper §5): manifolds of the hyperbolic period-one points.

``manifolds``: stable (black) and unstable (red) manifolds of the forward (x, z > 0) and rear
(x, z < 0) hyperbolic points of the surface ``rbar = 0.62`` (``theta = pi``, ``eps = 0.15``),
(a, b) in the flowing layer, (c, d) in the bulk, each branch grown to arc length 10 (the
paper's 27 and 40 periods stop the bulk branches at arc length 0.02 from a first vertex at
1e-6: the periods reached are in the returned data).  Blue, with a label: the run of a branch
of ``W^s(forward)`` that lies within ``coincide`` (1e-4) of a branch of ``W^u(rear)`` over
more than ``coincide_length`` -- the coincidence Fig. 13 (c, d) marks with arrows, drawn where
the data show it (the bulk heteroclinic connection; none in the layer).  Computed from the model
(:func:`tumblerstudy.manifold`); an archive is not used.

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
# arc length 10 per branch (the tangle); the period limit only as a guard: the layer points
# reach it in 13-24 periods, the bulk ones in 56-59 (lambda_u 4.04 and 1.27).  The two branches
# of the bulk heteroclinic connection end at the other saddle at arc length 1.16 (stopped by
# the evaluation limit while crawling into it): that is the coincidence the caption points at.
MANIFOLDS_DEFAULT = dict(rbar=0.62, periods_layer=200, periods_bulk=200, arc_length_layer=10.0,
                         arc_length_bulk=10.0, alpha_layer=1e-6, alpha_bulk=1e-6,
                         max_evaluations=1_000_000, coincide=1e-4, coincide_length=0.05)
# (a): the heteroclinic barrier, intact on every surface; (b): the homoclinic connection,
# intact on 0.56 and broken from 0.58 (connections output; homoclinic_critical: 0.565)
BARRIERS_DEFAULT = dict(rbars=(0.58, 0.6, 0.62, 0.64), rbars_b=(0.56, 0.58, 0.6), arc_length=1.6,
                        capture=0.02, alpha=1e-3)


def _hyperbolic(theta_x, rbar):
    from ..dynamics.fp_search import hyperbolic_points

    return hyperbolic_points(EPS, PI, theta_x, rbar)


def _curve(ds, br):
    n = int(ds.n_vertices.sel(branch=br))
    return ds.position.sel(branch=br).values[:n]


def _grow(X, prot, kind, o, reg, others):
    """Both branches of ``W^s`` / ``W^u`` of ``X`` with the figure's limits.  A branch stopped
    short of the arc length is a connection when it ends within ``o["coincide"]`` of another
    hyperbolic point of its region (it crawls into that saddle: the length of a connection is
    finite); any other stop is warned about as :class:`GrowthStoppedWarning` says."""
    import warnings

    from .. import manifold
    from ..dynamics.grow import GrowthStoppedWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", GrowthStoppedWarning)
        ds = manifold(X, prot, kind, periods=o[f"periods_{reg}"], arc_length=o[f"arc_length_{reg}"],
                      alpha=o[f"alpha_{reg}"], max_evaluations=o["max_evaluations"])
    ends = {}
    for br in ("+", "-"):
        P = _curve(ds, br)
        d = [float(np.linalg.norm(P[-1] - Y)) for Y in others]
        ends[br] = str(ds.stopped_by.sel(branch=br).values) != "arc_length" and \
            bool(d) and min(d) < o["coincide"]
    for w in caught:
        if not (issubclass(w.category, GrowthStoppedWarning)
                and any(ends[br] and f"branch {br}" in str(w.message) for br in ends)):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return ds, ends


def _coincidence(Ws, Wu, tol):
    """``(run, max distance, length)`` of the longest run of vertices of ``Ws`` within ``tol``
    of the polyline ``Wu`` (None where shorter than 20 vertices)."""
    from ..dynamics.grow import polyline_distance

    close = polyline_distance(Ws, Wu) < tol
    best, i = (0, 0), 0
    while i < close.size:
        if close[i]:
            j = i
            while j < close.size and close[j]:
                j += 1
            best = max(best, (j - i, i))
            i = j
        else:
            i += 1
    n, i0 = best
    if n < 20:
        return None
    run = Ws[i0:i0 + n]
    return run, float(polyline_distance(run, Wu).max()), float(
        np.linalg.norm(np.diff(run, axis=0), axis=1).sum())


def manifolds(archive=None, **options):
    """Fig. 3d_manifolds (see the module docstring).  Returns ``(figure, data)``."""
    from .. import Protocol

    o = dict(MANIFOLDS_DEFAULT, **options)
    prot = Protocol(EPS, EPS, PI, PI)
    pts = _hyperbolic(PI, o["rbar"])
    fig = new_figure(FIGSIZE)
    data = {}
    titles = {(1, 0): "(a) forward (x, z > 0), flowing layer",
              (1, 1): "(b) rear (x, z < 0), flowing layer",
              (0, 0): "(c) forward (x, z > 0), bulk", (0, 1): "(d) rear (x, z < 0), bulk"}
    curves, axes = {}, {}
    for k, key in enumerate([(1, 0), (1, 1), (0, 0), (0, 1)]):
        ax = fig.add_subplot(2, 2, k + 1, projection="3d")
        axes[key] = ax
        hemisphere(ax, r=o["rbar"], n=13, alpha=0.3)
        setup_3d(ax, lim=o["rbar"], elev=25, azim=-60 if key[0] == 1 else 120)
        ax.set_title(titles[key], fontsize=9)
        if key not in pts:
            continue
        X = pts[key]
        reg = "layer" if key[0] == 1 else "bulk"
        others = [pts[q] for q in pts if q[0] == key[0] and q != key]
        entry = {"point": X}
        for kind, color in (("stable", "k"), ("unstable", "tab:red")):
            ds, ends = _grow(X, prot, kind, o, reg, others)
            for br in ("+", "-"):
                P = _curve(ds, br)
                plot3(ax, P, color=color, lw=0.4)
                entry[f"{kind}{br}"] = P
                curves[key + (kind, br)] = P
            entry[f"{kind}_periods_reached"] = ds.periods_reached.values.tolist()
            entry[f"{kind}_stopped_by"] = [str(v) for v in ds.stopped_by.values]
            entry[f"{kind}_ends_at_the_other_point"] = [ends["+"], ends["-"]]
            entry[f"{kind}_invariance_error"] = float(ds.invariance_error.max())
        scatter3(ax, X[None], marker="x", color="tab:green", s=40)
        data[f"{reg}_{'forward' if key[1] == 0 else 'rear'}"] = entry
    # the coincidence of the caption (arrows in the paper): a branch of W^s(forward) that runs
    # on a branch of W^u(rear), per region, where the data show it
    for reg_i, reg in ((1, "layer"), (0, "bulk")):
        for bs in ("+", "-"):
            for bu in ("+", "-"):
                a, b = curves.get((reg_i, 0, "stable", bs)), curves.get((reg_i, 1, "unstable", bu))
                if a is None or b is None:
                    continue
                hit = _coincidence(a, b, o["coincide"])
                if hit is None or hit[2] < o["coincide_length"]:
                    continue
                run, dmax, length = hit
                data[f"{reg}_coincidence_s{bs}_u{bu}"] = {"max_distance": dmax, "length": length}
                for key in ((reg_i, 0), (reg_i, 1)):
                    ax = axes[key]
                    plot3(ax, run, color="tab:blue", lw=2.5, alpha=0.6)
                    ax.text2D(0.0, 0.9, f"blue: $W^s$(forward) = $W^u$(rear) over arc length "
                              f"{length:.2f},\nwithin {dmax:.0e}", transform=ax.transAxes,
                              fontsize=7, color="tab:blue")
    fig.suptitle(paper_fig("3d_manifolds") + rf": $W^s$ (black), $W^u$ (red), blue: $W^s$(forward) "
                 rf"on $W^u$(rear); $\bar R$ = {o['rbar']}, $\theta$ = $\pi$, $\epsilon$ = {EPS}",
                 fontsize=10)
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
