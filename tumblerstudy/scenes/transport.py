"""Output ``transport``: flux between regions of an invariant surface, by tracers (symmetric case).

Per grid point: :func:`tumblerstudy.dynamics.transport.transport` with the knob ``partition``
(``x=z``, ``x=-z``, ``x=0``, ``z=0``: sides of a plane; ``islands``: sea against the regular
regions of the Lyapunov grid; ``barrier``: the sides of the bulk heteroclinic curve;
``tangle``: those on the bowl, the sides of the layer pseudo-separatrix on the cap), ``layer``
(the flowing layer a region of its own; ``tangle``: its two sides), ``periods``, ``spacing``
(tracer grid), ``residence_bins``.  Variables over the dims ``transport_from``,
``transport_to`` (4 regions, NaN beyond the partition's): ``transport_exchange``
(probability per period), ``transport_flux`` (fraction of the invariant measure per period),
``transport_area``, ``transport_mean_residence``, ``transport_escaped``,
``transport_residence`` (distribution of completed stays), ``transport_memory`` (fraction in
the start region after ``n`` periods, dim ``transport_period``).

Every method of the registry: the tracers run on the driver with its stepper (an ODE method's
failed tracer is an error of the point); the barrier curve, the island grids and the lobes are
the exact map's.

Lobes (``lobes = true``): the ``connections`` output on the same surface gives the first lobe
area of the bulk heteroclinic pairs (forward <-> rear; 0 where intact: no turnstile, no flux)
and of the layer ones, ``transport_lobe_area`` (dim ``region``: bulk, layer), the flux lobe
dynamics predicts across the barrier they bound, beside the measured ``transport_flux``, and
``transport_lobe_measure``, the same as a fraction of the invariant measure (the unit of
``transport_flux``).  Version 2: 4 regions (``tangle``), ``transport_lobe_measure``.
"""

from __future__ import annotations

import numpy as np

from .base import (Knob, Output, Variable, all_methods, method_cost_factor, register_output,
                   resolve_method)

PARTS = ("x=z", "x=-z", "x=0", "z=0", "islands", "barrier", "tangle")
NREG = 4                     # the most regions of a partition ("tangle" with the layer)


def _lobes(params, measure=False):
    """First lobe areas (bulk, layer) of the forward <-> rear pairs; ``measure``: also as
    fractions of the invariant measure (:func:`~..dynamics.transport.lobe_measure`, at the
    region's forward hyperbolic point)."""
    from ..dynamics.transport import lobe_measure
    from .base import get_output

    conn = get_output("connections")
    r = conn.run_point(params, conn.validate_knobs({}), {"kind": "exact"})
    st, lobe = r["connection_status"], r["connection_lobe_area"]
    out = np.full(2, np.nan)
    for reg in (0, 1):
        s = np.concatenate([st[reg, 0, 1].ravel(), st[reg, 1, 0].ravel()])
        a = np.concatenate([lobe[reg, 0, 1].ravel(), lobe[reg, 1, 0].ravel()])
        if np.any(s == 1):
            out[reg] = 0.0
        elif np.any(np.isfinite(a)):
            out[reg] = float(np.nanmax(np.abs(a)))
    if not measure:
        return out
    meas = np.full(2, np.nan)
    for reg in (0, 1):
        P = r["connection_point"][reg, 0]
        if np.isfinite(out[reg]) and np.all(np.isfinite(P)):
            meas[reg] = lobe_measure(float(params["eps_z"]), float(params["rbar"]), out[reg], P)
    return out, meas


def _compute(params, knobs, method):
    meth = resolve_method(method, "transport")   # the registry's refusal, if any
    from ..dynamics.transport import transport

    ez, ex = float(params["eps_z"]), float(params["eps_x"])
    if ez != ex:
        raise ValueError(f"transport: symmetric case only (eps_z == eps_x), got eps_z={ez:g}, "
                         f"eps_x={ex:g}")
    if not (ez < float(params["rbar"]) <= 1.0):
        raise ValueError(f"transport: rbar must lie in (eps, 1], got {params['rbar']!r}")
    r = transport(ez, float(params["theta_z"]), float(params["theta_x"]), float(params["rbar"]),
                  knobs["partition"], knobs["periods"], knobs["spacing"], knobs["layer"],
                  knobs["residence_bins"], method=meth)
    if r.failed:
        raise RuntimeError(f"transport: the integration failed for {r.failed} tracer(s) (step "
                           f"limit or step-size underflow)")
    k = r.area.size
    pad = lambda a, shape: np.pad(a, [(0, s - n) for s, n in zip(shape, a.shape)],  # noqa: E731
                                  constant_values=np.nan)
    out = {
        "transport_exchange": pad(r.exchange, (NREG, NREG)),
        "transport_flux": pad(r.flux, (NREG, NREG)),
        "transport_area": pad(r.area, (NREG,)),
        "transport_mean_residence": pad(r.mean_residence, (NREG,)),
        "transport_escaped": pad(r.escaped, (NREG,)),
        "transport_residence": pad(r.residence, (NREG, knobs["residence_bins"])),
        "transport_memory": r.same,
        "transport_regions": np.int64(k),
    }
    lob, meas = _lobes(params, measure=True) if knobs["lobes"] else (np.full(2, np.nan),) * 2
    out["transport_lobe_area"], out["transport_lobe_measure"] = lob, meas
    return out


V = Variable
F, T = "transport_from", "transport_to"
TRANSPORT = register_output(Output(
    name="transport",
    description="Transport between regions of the invariant surface rbar measured by tracers "
                "(exchange per period, residence times), with the lobe areas of the connections.",
    depends_on=("eps_z", "eps_x", "theta_z", "theta_x", "rbar"),
    knobs=(
        Knob("partition", "x=z", str, choices=PARTS, doc="regions: sides of a plane or islands"),
        Knob("layer", True, bool, doc="the flowing layer (cap) is a region of its own"),
        Knob("periods", 200, int, min=1, max=1_000_000, doc="periods streamed"),
        Knob("spacing", 0.01, float, min=0.001, max=0.1, doc="tracer grid spacing in (x, z)"),
        Knob("residence_bins", 64, int, min=2, max=100_000,
             doc="residence histogram length (the last bin: longer stays)"),
        Knob("lobes", True, bool, doc="lobe areas from the connections output"),
    ),
    kernel="exact_map",
    methods=all_methods("transport"),
    method_keys=("dt", "interface", "rtol", "atol", "max_steps"),
    variables=(
        V("transport_exchange", "exchange probability per period", "1",
          "fraction of the tracers (invariant measure) of region from that are in region to one "
          "period later; rows sum to 1", dims=(F, T)),
        V("transport_flux", "flux per period", "1",
          "invariant measure going from -> to per period, fraction of the surface's", dims=(F, T)),
        V("transport_area", "measure of each region", "1", "at the start", dims=(F,)),
        V("transport_mean_residence", "mean stay in a region (periods)", "1",
          "mean length in periods of the completed stays in the region", dims=(F,)),
        V("transport_escaped", "fraction that ever left its start region", "1", "", dims=(F,)),
        V("transport_residence", "residence-time distribution", "1",
          "weight of completed stays of n periods (last bin: >=), normalised per region",
          dims=(F, "transport_stay")),
        V("transport_memory", "fraction in the start region", "1",
          "after n + 1 periods; sum_k area_k^2 for a partition that mixes",
          dims=("transport_period",)),
        V("transport_regions", "number of regions", "1", "2, or 3 with layer", dtype="i8"),
        V("transport_lobe_area", "first lobe area of the heteroclinic pairs", "1",
          "connections output: forward <-> rear pairs of the region (bulk, layer); 0 where "
          "intact (no turnstile), NaN where unresolved", dims=("transport_region",)),
        V("transport_lobe_measure", "first lobe as a fraction of the invariant measure", "1",
          "transport_lobe_area / |grad D| at the forward point over the surface's measure: the "
          "flux per period lobe dynamics predicts across the broken connection, in the unit of "
          "transport_flux", dims=("transport_region",)),
    ),
    extra_dims=lambda knobs: {F: NREG, T: NREG, "transport_stay": knobs["residence_bins"],
                              "transport_period": knobs["periods"], "transport_region": 2},
    extra_coords=lambda knobs: {
        "transport_period": (np.arange(1, knobs["periods"] + 1),
                             {"long_name": "periods", "units": "1"}),
        "transport_stay": (np.arange(knobs["residence_bins"]), {"long_name": "stay length (periods)"}),
        "transport_region": (np.array(["bulk", "layer"]), {"long_name": "region", "units": "1"})},
    cost=lambda knobs, method: float(2.0 * 3.0 / knobs["spacing"] ** 2 * knobs["periods"])
    * method_cost_factor(method),
    cost_unit="tracer-periods",
    seconds_per_unit=1e-7,
    compute=_compute,
    version="2",
))
