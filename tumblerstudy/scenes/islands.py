"""``islands``: KAM islands on the invariant surface ``rbar`` (paper §4.4-§4.5, symmetric case).

Per grid point the islands around the (up to two) bulk elliptic period-one points of the
shell ``rbar`` (§4.2), found by :func:`tumblerstudy.dynamics.islands.shell_islands`:
seeds on geodesic rays from each elliptic point, tracked on the exact-map lanes, edge
= last seed before the first one whose mean distance from the elliptic point over
``periods`` periods jumps (the paper's criterion, ``"divergence"``), or that in addition
fails a weighted-Birkhoff regularity test (``"birkhoff"``, sharper).  The criteria are
documented in that module.

**Symmetric case only**: the grid point must have ``eps_z == eps_x`` (the surfaces are
invariant only then); other points are stored as failed with that reason.  Sweeping
``rbar`` down to ``sqrt(max(c1, c3))`` shows the tube's cross-section shrinking to zero
at the double saddle-node (below it there is no elliptic point: count 0, area 0).

Variables
    ``island_count`` / ``island_count_birkhoff``: islands with positive area;
    ``island_area`` / ``island_area_birkhoff``: total island area as a fraction of the
    hemisphere ``2 pi rbar^2``;
    ``island_area_each``: per elliptic point (dimension ``island``, ordered by
    decreasing ``x``; NaN where the point does not exist);
    ``island_center``: the elliptic points (``island, coord``);
    ``island_boundary``: the divergence-criterion boundary, one point per ray
    (``island, island_ray, coord``), a closed curve ordered by angle;
    ``island_truncated``: rays whose edge is the end of the bulk part (or of the ray),
    not a detected edge;
    ``island_edge_resolution``: the seed spacing along the rays (geodesic);
    ``island_rotation_number``, ``island_birkhoff_periods``: the linearised rotation about
    each elliptic point and the Birkhoff window it implied.

Version 2 adds the whole invariant surface (bulk shell + layer cap,
:func:`tumblerstudy.dynamics.surface_islands.surface_islands`): the islands of the cap
elliptic points and the bulk islands followed across the interface on surface geodesics,
counted and measured by region of the elliptic point (dimension ``island_region``: 0 bulk,
1 layer) as fractions of the whole surface's area: ``island_region_count[_birkhoff]``,
``island_region_area[_birkhoff]``, ``island_region_area_in_layer``, ``island_surface_area``,
``island_bulk_area_each_surface``, ``island_layer_*`` (per cap point).  The version-1
variables keep their meaning (bulk islands cut at the layer, fractions of ``2 pi rbar^2``);
they come from the same orbits (rays cut at their first layer seed).

Version 3 brackets each region's area (:mod:`tumblerstudy.dynamics.island_grid`):
``island_region_area_lower`` / ``_upper`` from the ray criteria and a Lyapunov-classified
seed grid on each sheet (``island_region_area_lyapunov[_outer]``), and
``island_region_count_connected`` (regular regions that merge count once).

Methods: the exact map only.
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics.island_grid import intervals_of
from ..dynamics.surface_islands import surface_islands
from .base import Knob, Output, Variable, all_methods, register_output, resolve_method

KNOBS = (
    Knob("rays", 32, int, min=3, max=1024, doc="rays from each elliptic point"),
    Knob("seeds", 48, int, min=4, max=4096, doc="seeds per ray"),
    Knob("periods", 200, int, min=1, max=1_000_000, doc="periods of the mean-distance criterion"),
    Knob("jump", 0.1, float, min=0.0, max=10.0, min_open=True,
         doc="relative jump of mean distance / seed distance counted as divergence"),
    Knob("birkhoff_periods", 1000, int, min=10, max=1_000_000,
         doc="periods of each of the two weighted Birkhoff averages"),
    Knob("digits", 7.0, float, min=0.0, max=16.0, doc="agreement digits of a regular seed"),
    Knob("birkhoff_turns", 70.0, float, min=0.0, max=1e4,
         doc="Birkhoff averages run at least this many linearised turns about the point"),
    Knob("reach", 1.5, float, min=0.1, max=10.0,
         doc="ray length over the distance to the nearest hyperbolic point"),
    Knob("grid_spacing", 0.01, float, min=0.0, max=0.1,
         doc="spacing in (x, z) of the Lyapunov-classified seed grid on each sheet, at least "
             "0.001; 0: no grid (the intervals from the ray criteria alone)"),
    Knob("grid_periods", 1000, int, min=10, max=1_000_000,
         doc="periods of the grid seeds' finite-time Lyapunov exponent"),
    Knob("grid_threshold", 0.02, float, min=0.0, max=1.0, min_open=True, max_open=True,
         doc="a grid seed is regular when its exponent is at most this (per period)"),
)


def _point(params, knobs, method):
    resolve_method(method, "islands")          # the registry's refusal, if any
    ez, ex = params["eps_z"], params["eps_x"]
    if ez != ex:
        raise ValueError(f"islands: symmetric case only (eps_z == eps_x), got eps_z={ez:g}, "
                         f"eps_x={ex:g}")
    r = surface_islands(ez, params["theta_z"], params["theta_x"], params["rbar"], knobs["rays"],
                        knobs["seeds"], knobs["periods"], knobs["jump"], knobs["birkhoff_periods"],
                        knobs["digits"], knobs["reach"], knobs["birkhoff_turns"])
    rays = knobs["rays"]
    nb = sum(1 for g in r.region if g == 0)
    each = np.full(2, np.nan)
    center = np.full((2, 3), np.nan)
    bnd = np.full((2, rays, 3), np.nan)
    trunc = np.full(2, -1, dtype=np.int64)
    omega = np.full(2, np.nan)
    pb = np.full(2, -1, dtype=np.int64)
    res = np.nan
    div = r.cut["divergence"]
    order = sorted(range(len(div)), key=lambda i: -div[i].center[0])
    for slot, i in enumerate(order[:2]):
        isl = div[i]
        each[slot] = isl.area_fraction
        center[slot] = isl.center
        bnd[slot] = isl.boundary
        trunc[slot] = int(np.sum(isl.truncated))
        omega[slot] = r.diagnostics["rotation_number"][i]
        pb[slot] = r.diagnostics["birkhoff_periods"][i]
        res = isl.dr
    cut = r.cut

    def n_pos(lst):
        return np.int64(sum(1 for isl in lst if isl.area > 0))

    # whole surface, by region of the elliptic point (bulk islands followed into the layer)
    rc = {c: np.array([r.count(c, g) for g in (0, 1)], dtype=np.int64) for c in ("divergence",
                                                                              "birkhoff")}
    ra = {c: np.array([r.total_area_fraction(c, g) for g in (0, 1)]) for c in ("divergence",
                                                                             "birkhoff")}
    inl = np.zeros(2)
    for i, g in enumerate(r.region):
        inl[g] += r.diagnostics["layer_area"]["divergence"][i] / r.area
    lay = [i for i, g in enumerate(r.region) if g == 1]
    lay.sort(key=lambda i: -r.elliptic[i][0])
    l_each = np.full(2, np.nan)
    l_each_b = np.full(2, np.nan)
    l_center = np.full((2, 3), np.nan)
    l_bnd = np.full((2, rays, 3), np.nan)
    l_open = np.full(2, -1, dtype=np.int64)
    l_res = np.full(2, np.nan)
    l_omega = np.full(2, np.nan)
    for slot, i in enumerate(lay[:2]):
        isl = r.islands["divergence"][i]
        l_each[slot] = isl.area_fraction
        l_each_b[slot] = r.islands["birkhoff"][i].area_fraction
        l_center[slot] = isl.center
        l_bnd[slot] = isl.boundary
        l_open[slot] = int(np.sum(isl.truncated))
        l_res[slot] = isl.dr
        l_omega[slot] = r.diagnostics["rotation_number"][i]
    b_each = np.full(2, np.nan)
    bl = sorted(range(nb), key=lambda i: -r.elliptic[i][0])
    for slot, i in enumerate(bl[:2]):
        b_each[slot] = r.islands["divergence"][i].area_fraction
    extra = {
        "island_region_count": rc["divergence"],
        "island_region_count_birkhoff": rc["birkhoff"],
        "island_region_area": ra["divergence"],
        "island_region_area_birkhoff": ra["birkhoff"],
        "island_region_area_in_layer": inl,
        "island_surface_area": np.float64(r.area),
        "island_bulk_area_each_surface": b_each,
        "island_layer_area_each": l_each,
        "island_layer_area_each_birkhoff": l_each_b,
        "island_layer_center": l_center,
        "island_layer_boundary": l_bnd,
        "island_layer_open_rays": l_open,
        "island_layer_edge_resolution": l_res,
        "island_layer_rotation_number": l_omega,
    }
    # version 3: intervals from the ray criteria and the Lyapunov grid
    gs = knobs["grid_spacing"]
    if 0.0 < gs < 1e-3:
        raise ValueError(f"islands: grid_spacing must be 0 (off) or lie in [0.001, 0.1], "
                         f"got {gs!r}")
    if gs > 0:
        iv = intervals_of(r, gs, knobs["grid_periods"], knobs["grid_threshold"])
        inner = np.array([g.inner if g is not None else 0.0 for g in iv.grid])
        outer = np.array([g.outer if g is not None else 0.0 for g in iv.grid])
    else:
        iv = intervals_of(r, 0.0)
        inner = outer = np.full(2, np.nan)
    extra.update({
        "island_region_area_lower": iv.lower,
        "island_region_area_upper": iv.upper,
        "island_region_area_lyapunov": inner,
        "island_region_area_lyapunov_outer": outer,
        "island_region_count_connected": iv.count,
    })
    return {
        "island_count": n_pos(cut["divergence"]),
        "island_count_birkhoff": n_pos(cut["birkhoff"]),
        "island_area": np.float64(sum(isl.area_fraction for isl in cut["divergence"])),
        "island_area_birkhoff": np.float64(sum(isl.area_fraction for isl in cut["birkhoff"])),
        "island_area_each": each,
        "island_center": center,
        "island_boundary": bnd,
        "island_truncated": trunc,
        "island_edge_resolution": np.float64(res),
        "island_rotation_number": omega,
        "island_birkhoff_periods": pb,
        **extra,
    }


ISLANDS = register_output(Output(
    name="islands",
    description="KAM islands around the bulk and layer-cap elliptic period-one points of the "
                "invariant surface rbar (symmetric case; paper §4.5).",
    depends_on=("eps_z", "eps_x", "theta_z", "theta_x", "rbar"),
    knobs=KNOBS,
    kernel="exact_map",
    methods=all_methods("islands"),
    variables=(
        Variable("island_count", "number of KAM islands (divergence criterion)", "1",
                 "bulk elliptic period-one points of the shell with an island of positive area "
                 "(mean distance over `periods` periods does not jump)", dtype="i8"),
        Variable("island_count_birkhoff", "number of KAM islands (Birkhoff criterion)", "1",
                 "as island_count, seeds also regular by weighted Birkhoff averages to `digits` "
                 "digits over 2 x `birkhoff_periods` periods", dtype="i8"),
        Variable("island_area", "total KAM island area (divergence criterion)", "1",
                 "sum of the islands' areas on the sphere |X| = rbar over the hemisphere area "
                 "2 pi rbar^2; 0 where the shell has no elliptic point"),
        Variable("island_area_birkhoff", "total KAM island area (Birkhoff criterion)", "1",
                 "as island_area with the Birkhoff criterion"),
        Variable("island_area_each", "area of each KAM island (divergence criterion)", "1",
                 "per elliptic point (ordered by decreasing x), fraction of 2 pi rbar^2; NaN "
                 "where the point does not exist", dims=("island",)),
        Variable("island_center", "elliptic period-one point of each island", "1",
                 "analytic position (paper §4.2) of the elliptic point", dims=("island", "coord")),
        Variable("island_boundary", "outer boundary of each KAM island", "1",
                 "closed curve: the edge point on each ray from the elliptic point, ordered by "
                 "angle (divergence criterion)", dims=("island", "island_ray", "coord")),
        Variable("island_truncated", "rays whose edge is not a detected island edge", "1",
                 "rays that reached the end of the bulk part of the shell or the ray length; "
                 "-1 where there is no island", dims=("island",), dtype="i8"),
        Variable("island_edge_resolution", "seed spacing along the rays", "1",
                 "geodesic distance between seeds: the resolution of the island edge"),
        Variable("island_rotation_number", "rotation per period about the elliptic point", "1",
                 "turns per period of the linearised map about the elliptic point, "
                 "acos((tr DPhi - 1)/2)/(2 pi); tends to 0 at the pinch-off", dims=("island",)),
        Variable("island_birkhoff_periods", "length of each Birkhoff average", "1",
                 "max(birkhoff_periods, birkhoff_turns / rotation number), at most 20000; "
                 "-1 where there is no island", dims=("island",), dtype="i8"),
        # version 2: the whole invariant surface (bulk shell + layer cap)
        Variable("island_region_count", "KAM islands by region (divergence)", "1",
                 "islands of positive area around the elliptic points fixed by both rotations in "
                 "the bulk (island_region 0) and in the flowing-layer cap (1); bulk islands "
                 "followed across the interface on surface geodesics", dims=("island_region",),
                 dtype="i8"),
        Variable("island_region_count_birkhoff", "KAM islands by region (Birkhoff)", "1", "as island_region_count, Birkhoff criterion",
                 dims=("island_region",), dtype="i8"),
        Variable("island_region_area", "island area by region (divergence)", "1",
                 "sum of the island areas around the elliptic points of the region over the area "
                 "of the whole invariant surface (island_surface_area); bulk islands not cut at "
                 "the layer", dims=("island_region",)),
        Variable("island_region_area_birkhoff", "island area by region (Birkhoff)", "1", "as island_region_area, Birkhoff criterion",
                 dims=("island_region",)),
        Variable("island_region_area_in_layer", "part of island_region_area in the flowing layer",
                 "1", "area of the islands' seeds cells with y > -eps sqrt(1 - x^2 - z^2), over "
                 "island_surface_area (divergence criterion; to one seed cell)",
                 dims=("island_region",)),
        Variable("island_surface_area", "area of the invariant surface", "1",
                 "bulk shell (spherical cap of |X| = rbar) + layer cap (surface of revolution, "
                 "quadrature), sphere radius 1"),
        Variable("island_bulk_area_each_surface", "area of each bulk island, followed into the "
                 "layer", "1", "per bulk elliptic point (same order as island_area_each), over "
                 "island_surface_area (divergence criterion)", dims=("island",)),
        Variable("island_layer_area_each", "area of each layer-cap island (divergence)", "1",
                 "per elliptic point of the cap (ordered by decreasing x), over "
                 "island_surface_area; NaN where the point does not exist or is not elliptic",
                 dims=("island",)),
        Variable("island_layer_area_each_birkhoff", "area of each layer-cap island (Birkhoff)",
                 "1", "as island_layer_area_each, Birkhoff criterion", dims=("island",)),
        Variable("island_layer_center", "elliptic period-one point of the cap", "1",
                 "the (x, z) of the construction of paper §4.2 with y on the cap sheet, fixed by "
                 "the exact map, elliptic by its Jacobian", dims=("island", "coord")),
        Variable("island_layer_boundary", "outer boundary of each cap island", "1",
                 "edge seed on each surface geodesic ray from the cap elliptic point, ordered by "
                 "angle (divergence criterion)", dims=("island", "island_ray", "coord")),
        Variable("island_layer_open_rays", "cap-island rays regular up to their end", "1",
                 "rays whose every seed passed (no detected edge); -1 where there is no island",
                 dims=("island",), dtype="i8"),
        Variable("island_layer_edge_resolution", "seed spacing along the cap-island rays", "1",
                 "geodesic arc length between seeds (rays refined to ~3 island radii)",
                 dims=("island",)),
        Variable("island_layer_rotation_number", "rotation per period about the cap elliptic "
                 "point", "1", "acos((tr DPhi - 1)/2)/(2 pi), linearised", dims=("island",)),
        # version 3: intervals that bracket the area (docs/chaos.md)
        Variable("island_region_area_lower", "lower estimate of the regular area by region", "1",
                 "smallest of the divergence, Birkhoff and Lyapunov-grid (inner) areas, over "
                 "island_surface_area; 0 where the region has no elliptic point",
                 dims=("island_region",)),
        Variable("island_region_area_upper", "upper estimate of the regular area by region", "1",
                 "largest of the divergence, Birkhoff and Lyapunov-grid (outer: + the chaotic "
                 "cells next to the region) areas, over island_surface_area",
                 dims=("island_region",)),
        Variable("island_region_area_lyapunov", "regular area by region, Lyapunov grid", "1",
                 "area of the grid cells (spacing grid_spacing in x, z, on the sheet of the "
                 "region) with exponent <= grid_threshold after grid_periods periods, 4-connected "
                 "to a cell of an elliptic point, over island_surface_area",
                 dims=("island_region",)),
        Variable("island_region_area_lyapunov_outer", "regular area by region, with boundary", "1",
                 "island_region_area_lyapunov plus the chaotic cells 8-adjacent to the region",
                 dims=("island_region",)),
        Variable("island_region_count_connected", "connected regular regions by region", "1",
                 "distinct connected components of the Lyapunov grid's regular cells that hold "
                 "the region's elliptic points (islands that merge count once); -1 without "
                 "the grid",
                 dims=("island_region",), dtype="i8"),
    ),
    extra_dims=lambda knobs: {"island": 2, "island_region": 2, "island_ray": knobs["rays"],
                              "coord": 3},
    extra_coords=lambda knobs: {
        "island": (np.arange(2), {"long_name": "elliptic point index (decreasing x)", "units": "1"}),
        "island_region": (np.arange(2), {"long_name": "region of the elliptic point",
                                          "units": "1", "flag_values": np.array([0, 1]),
                                          "flag_meanings": "bulk layer"}),
        "island_ray": (2 * np.pi * np.arange(knobs["rays"]) / knobs["rays"],
                       {"long_name": "ray angle around the elliptic point", "units": "radian"}),
    },
    # Birkhoff periods grow near the pinch-off (up to 20000); the estimate uses ~70 turns
    # of 26 periods (rbar = 0.62), the typical mid-range value
    # two bulk and up to two cap points, the cap ones measured twice (ray refinement)
    # + the Lyapunov grid: two sheets of ~pi 0.3 / spacing^2 seeds, 3.3 lanes per period
    cost=lambda knobs, method: float(6 * knobs["rays"] * knobs["seeds"] * max(
        knobs["periods"], 2 * knobs["birkhoff_periods"], 2 * 26 * knobs["birkhoff_turns"])
        + (2 * 3.3 * math.pi * 0.3 / knobs["grid_spacing"] ** 2 * knobs["grid_periods"]
           if knobs["grid_spacing"] > 0 else 0.0)),
    cost_unit="tracer-periods",
    seconds_per_unit=9e-8,
    compute=_point,
    version="3",
))
