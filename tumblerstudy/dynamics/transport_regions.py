"""Regions of the ``transport`` partitions bounded by manifolds, and lobes as measure.

:func:`layer_polygon`: the cap's side of the layer pseudo-separatrix (partition ``tangle``);
:func:`polygon_bands`: its edges per band of ``v`` for the lanes' point-in-polygon test
(:func:`.transport_lookup._inside`); :func:`lobe_measure`: a lobe's area as a fraction of the
invariant measure (the unit of the measured flux).  ``(u, v) = ((x + z), (x - z)) / sqrt 2``.
"""

from __future__ import annotations

import math

import numpy as np

from . import surface as sf

SQ2 = math.sqrt(2.0)


def layer_polygon(eps, theta_z, theta_x, rbar, arc_length=3.0, capture=0.02, n=2048):
    """The x < z side of the cap bounded by the layer pseudo-separatrix, as a closed polygon in
    ``(u, v) = ((x + z), (x - z)) / sqrt 2``: the branch of ``W^s`` of one layer hyperbolic point
    that comes within ``capture`` of the other and stays on the cap, cut at its closest approach
    and joined to that point (the broken connection's gap, at most ``capture``), then the line
    ``v = 0`` out to beyond the rim on both sides, closed around the ``v < 0`` half; the curve
    resampled to ``n`` vertices along its length.  ``ValueError`` where there is none."""
    import warnings

    from ..protocol import Protocol
    from .fp_search import hyperbolic_points
    from .grow import GrowthStoppedWarning
    from .manifolds import manifold

    pts = hyperbolic_points(eps, theta_z, theta_x, rbar)
    lay = {r: pts[(1, r)] for r in (0, 1) if (1, r) in pts}
    prot = Protocol(eps, eps, theta_z, theta_x)
    best = None
    for r, X in lay.items():
        if 1 - r not in lay:
            continue
        Y = lay[1 - r]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GrowthStoppedWarning)
            ds = manifold(X, prot, "stable", arc_length=arc_length, alpha=1e-6)
        for br in ("+", "-"):
            k = int(ds.n_vertices.sel(branch=br))
            P = ds.sel(branch=br).position.values[:k]
            d = np.where(np.linalg.norm(P - X, axis=1) > 0.05, np.linalg.norm(P - Y, axis=1),
                         np.inf)
            i = int(np.argmin(d))
            if d[i] > capture or np.any(sf.region(P[:i + 1], eps) != sf.LAYER):
                continue
            if best is None or d[i] < best[0]:
                best = (d[i], np.vstack([P[:i + 1], Y[None]]))
    if best is None:
        raise ValueError(f"tangle: no layer W^s branch between the layer hyperbolic points of "
                         f"rbar = {rbar:g} (theta_z = {theta_z:g}, theta_x = {theta_x:g})")
    C = best[1]
    u, v = (C[:, 0] + C[:, 2]) / SQ2, (C[:, 0] - C[:, 2]) / SQ2
    if u[0] > u[-1]:
        u, v = u[::-1], v[::-1]                     # from the low-u point to the high-u one
    seg = np.r_[0.0, np.cumsum(np.hypot(np.diff(u), np.diff(v)))]
    q = np.linspace(0.0, seg[-1], n)                # the curve resampled along its length
    u, v = np.interp(q, seg, u), np.interp(q, seg, v)
    R = 1.5
    t = np.linspace(0.0, -np.pi, 64)                # around the v < 0 half, high u to low u
    pu = np.concatenate([u, [R], R * np.cos(t)[1:-1], [-R]])
    pv = np.concatenate([v, [0.0], R * np.sin(t)[1:-1], [0.0]])
    return np.ascontiguousarray(pu), np.ascontiguousarray(pv)


def lobe_measure(eps, rbar, area, point, spacing=0.01):
    """A lobe's surface ``area`` as a fraction of the surface's invariant measure (the unit of
    ``transport_flux``): ``area / |grad D|`` at ``point`` (the lobe is small: the density is
    taken constant on it) over the surface's ``sum dA / |grad D|`` (tracer grid ``spacing``)."""
    from .island_grid import sheet_grid

    total = 0.0
    for sheet in (0, 1):
        p, w, _ij, _shape = sheet_grid(rbar, eps, sheet, spacing)
        g = np.linalg.norm(np.array([sf._label_grad(*q, eps) for q in p]), axis=1)
        total += float((w / g).sum())
    return float(area) / float(np.linalg.norm(sf._label_grad(*point, eps))) / total


def polygon_bands(pu, pv, bands=4096):
    """``(pb, pe, v0, dv)``: the edges of the closed polygon per band of ``v`` (CSR) for
    :func:`_inside`."""
    v0 = float(pv.min()) - 1e-9
    dv = (float(pv.max()) + 1e-9 - v0) / bands
    j = np.r_[pu.size - 1, np.arange(pu.size - 1)]
    lo = np.floor((np.minimum(pv, pv[j]) - v0) / dv).astype(np.int64)
    hi = np.floor((np.maximum(pv, pv[j]) - v0) / dv).astype(np.int64)
    lo, hi = np.clip(lo, 0, bands - 1), np.clip(hi, 0, bands - 1)
    cnt = np.zeros(bands, np.int64)
    for a, b in zip(lo, hi):
        cnt[a:b + 1] += 1
    pb = np.r_[0, np.cumsum(cnt)].astype(np.int64)
    pe = np.empty(pb[-1], np.int64)
    fill = pb[:-1].copy()
    for i, (a, b) in enumerate(zip(lo, hi)):
        for k in range(a, b + 1):
            pe[fill[k]] = i
            fill[k] += 1
    return pb, pe, v0, dv
