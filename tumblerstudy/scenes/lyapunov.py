"""``lyapunov``: how much of a shell is chaotic (finite-time Lyapunov exponents, paper §4.4).

Seeds
    ``tracers`` points on the bulk part of the shell ``|X| = rbar`` that lies in the bulk
    of *both* rotations (the seeds of ``escape_rate``,
    :func:`tumblerstudy.dynamics.seeds.seed_points`): ``seeding = "uniform"`` (default,
    area-uniform, deterministic golden-angle spiral) or ``"transect"`` (along ``z = -x``).
    ``rbar > max(eps_z, eps_x)`` is required.  In the symmetric case ``eps_z = eps_x``
    the shell is (the bulk part of) an invariant surface and every tracer stays on it.
    **In the non-symmetric case the seeds start on the shell and may leave it** (paper
    §3, §4.3): the fraction is then that of the tracers *started* on the shell, whose
    orbits explore a volume.

Fill
    At a fill other than 1/2 (``grid.fill``) the seeds lie on the bulk cap of the shell below
    the free surface (:func:`tumblerstudy.dynamics.seeds.seed_row`), with the fill-aware rule
    ``rbar > max(eps) sqrt(1 - ys^2) - ys``; a tracer lost to the corner set (fill < 1/2) has NaN
    exponents and is left out of every variable (``chaotic_fraction`` is over the survivors).

Indicator
    Per tracer the finite-time largest Lyapunov exponent ``lambda_n`` of ``Phi``
    (:func:`tumblerstudy.dynamics.lyapunov.lyapunov`: central-difference tangent,
    renormalised every period, on the exact-map lanes).  A tracer counts as chaotic when
    ``lambda_periods > threshold``.  The default ``threshold = 0.05`` per period with
    ``periods = 1000``: a regular orbit (invariant circle) has ``lambda_n ~ log(c n)/n``,
    at most 0.005-0.008 at ``n = 1000`` on the shells rbar = 0.58, 0.62 (theta = pi,
    eps = 0.15) and with theta_x = 0, 0.017 near the wall (rbar = 0.95, where the map is
    not Lipschitz); chaotic-sea tracers have 0.10-0.45 at rbar = 0.58-0.62 but only
    ~0.09-0.11 at rbar = 0.95 (slow chaos near the wall; still separated at n = 8000).
    Sticky tracers near island boundaries can sit in between for a long time (their
    ``lambda_n`` still grows with ``n``; see ``lyapunov_convergence``).  Threshold and
    periods are in each variable's ``output_knobs`` attribute.

Variables
    ``chaotic_fraction``: share of seeds with ``lambda > threshold``;
    ``lyapunov_median``: median exponent over the chaotic seeds (NaN if none);
    ``lyapunov_max``: largest exponent over all seeds;
    ``lyapunov_convergence``: median over the chaotic seeds of ``lambda_n`` at each
    checkpoint ``n = periods/8, /4, /2, periods`` (dimension ``lyapunov_checkpoint``,
    coordinate the period count): flat where converged;
    ``lyapunov_exponent``: per-tracer exponents on the ``lyapunov_tracer`` dimension (its
    own name, so a study may also ask for ``escape_rate``'s ``tracer`` of another size)
    when the knob ``store_tracers = true`` (otherwise the dimension has size 1 and holds
    NaN).

Methods: every method the registry does not refuse for ``lyapunov`` (the tangent needs the
map to be smooth between stencil points to ~1e-9: the exact map and fixed-step rk4 are;
``exact32`` and ``dopri5`` are refused with the registry's one-line reason).  The tracers of
all rows of a chunk run in one driver call.
"""

from __future__ import annotations

import numpy as np

from ..dynamics.lyapunov import H_DEFAULT, _checkpoints, _start_vectors, tangent_run
from ..dynamics.seeds import SEEDINGS, check_rbar_fill, seed_points, seed_row
from ..model.closed_form_fill import CORNER, OUTSIDE
from ..protocol import FILL, FILL_HALF, YS, param_record
from .base import (Knob, Output, Variable, all_methods, method_cost_factor, register_output,
                   resolve_method)

KERNEL_CALLS = 0


def _check(P, fill=None):
    if fill is not None and np.any(fill != FILL_HALF):
        half = fill == FILL_HALF
        if half.any():
            _check(P[half])
        check_rbar_fill("lyapunov", P, fill)
        return
    emax = np.maximum(P[:, 0], P[:, 1])
    bad = np.flatnonzero(~(P[:, 4] > emax) | ~(P[:, 4] <= 1.0))
    if bad.size:
        j = bad[0]
        raise ValueError(f"lyapunov needs max(eps_z, eps_x) < rbar <= 1 (no bulk part of the shell "
                         f"otherwise); got rbar={P[j, 4]:g} with eps_z={P[j, 0]:g}, eps_x={P[j, 1]:g}")


#: Lane statuses of a tracer lost below half full (its layer streamline crosses the wall,
#: docs/fill_fraction.md section 1.3): its exponent is NaN and it is left out of the fractions.
LOST = (CORNER, OUTSIDE)


def shell_exponents(P, tracers, periods, seeding="uniform", h=H_DEFAULT, method=None, fill=None):
    """Exponents at the checkpoints for the seeds of each row of ``P`` (``(m, 5)``) under
    ``method`` (the ``[method]`` dict or a Method; ``None``: exact), at the fill fraction
    ``fill`` (scalar or one per row; ``None``: half full).  At a fill other than 1/2 the seeds
    lie on the bulk cap below ``y = ys`` (:func:`~tumblerstudy.dynamics.seeds.seed_points_fill`)
    and a tracer lost to the corner set (any of its three lanes) has NaN exponents.

    Returns ``(history (m, tracers, k), checkpoints (k,))``.
    """
    global KERNEL_CALLS
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 5)
    if fill is not None:
        fill = np.broadcast_to(np.asarray(fill, dtype=np.float64), P.shape[:1]).copy()
    _check(P, fill)
    meth = resolve_method(method, "lyapunov")
    if fill is None:
        R = param_record(P[:, 0], P[:, 1], P[:, 2], P[:, 3])
    else:
        R = param_record(P[:, 0], P[:, 1], P[:, 2], P[:, 3], fill)
    meth.check_record(R)
    ck = _checkpoints(periods, None)
    mode = SEEDINGS.index(seeding)
    m = P.shape[0]
    seeds = np.empty((m * tracers, 3))
    for j, (ez, ex, tz, tx, rb) in enumerate(P):
        if R[j, FILL] != FILL_HALF:
            seed_row(rb, max(ez, ex), R[j, FILL], R[j, YS], tracers, mode,
                     seeds[j * tracers:(j + 1) * tracers])
        else:
            seed_points(rb, max(ez, ex), tracers, mode, seeds[j * tracers:(j + 1) * tracers])
    v0 = np.tile(_start_vectors(tracers, None), (m, 1))
    hist = np.empty((m * tracers, ck.size))
    final = np.empty((m * tracers, 3))
    status = np.zeros(m * tracers, dtype=np.int8)
    KERNEL_CALLS += 1
    tangent_run(meth.kernel_for(R), R, np.repeat(np.arange(m, dtype=np.int64), tracers), seeds, v0, ck,
                float(h), hist, final, status)
    failed = (status != 0) & ~np.isin(status, LOST)
    if failed.any():
        raise RuntimeError(f"lyapunov: {meth.name}: the integration failed for "
                           f"{np.count_nonzero(failed)} tracer(s) (step limit or step-size "
                           f"underflow)")
    lost = np.isin(status, LOST).reshape(m, tracers)
    gone = np.flatnonzero(lost.all(axis=1))
    if gone.size:
        raise RuntimeError(f"lyapunov: all {tracers} tracers of a point at fill = "
                           f"{R[gone[0], FILL]:g} were lost to the corner set (their layer "
                           f"streamline crosses the wall, fill < 1/2)")
    return hist.reshape(m, tracers, ck.size), ck


def _compute_chunk(params, knobs, method):
    P = np.column_stack([np.asarray(params[p], dtype=float)
                         for p in ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")])
    hist, ck = shell_exponents(P, knobs["tracers"], knobs["periods"], knobs["seeding"], knobs["h"],
                               method, params.get("fill"))
    lam = hist[:, :, -1]
    chaotic = lam > knobs["threshold"]
    m = P.shape[0]
    kept = np.isfinite(lam)
    if not kept.all():       # below half full: tracers lost to the corner set are left out
        frac = chaotic.sum(axis=1) / kept.sum(axis=1)
        lmax = np.nanmax(lam, axis=1)
    else:                    # the half-full expressions, unchanged
        frac = chaotic.mean(axis=1)
        lmax = lam.max(axis=1)
    med = np.full(m, np.nan)
    conv = np.full((m, ck.size), np.nan)
    for j in range(m):
        if chaotic[j].any():
            med[j] = np.median(lam[j, chaotic[j]])
            conv[j] = np.median(hist[j][chaotic[j]], axis=0)
    per = lam if knobs["store_tracers"] else np.full((m, 1), np.nan)
    return {
        "chaotic_fraction": frac,
        "lyapunov_median": med,
        "lyapunov_max": lmax,
        "lyapunov_convergence": conv,
        "lyapunov_exponent": per,
    }


def _checkpoint_coord(knobs):
    ck = _checkpoints(knobs["periods"], None)
    return {"lyapunov_tracer": (np.arange(knobs["tracers"] if knobs["store_tracers"] else 1),
                       {"long_name": "tracer index", "units": "1"}),
            "lyapunov_checkpoint": (ck, {"long_name": "periods after which the exponent is taken",
                                         "units": "1"})}


LYAPUNOV = register_output(Output(
    name="lyapunov",
    description="Chaotic fraction of the bulk shell rbar from finite-time Lyapunov exponents.",
    depends_on=("eps_z", "eps_x", "theta_z", "theta_x", "rbar"),
    knobs=(
        Knob("tracers", 64, int, min=1, max=100_000, doc="number of seeds on the shell"),
        Knob("periods", 1000, int, min=8, max=100_000_000, doc="flow periods per tracer"),
        Knob("threshold", 0.05, float, min=0.0, max=10.0,
             doc="exponent (per period) above which a seed counts as chaotic"),
        Knob("h", H_DEFAULT, float, min=1e-12, max=1e-3, doc="stencil half-width of the tangent"),
        Knob("seeding", "uniform", str, choices=SEEDINGS,
             doc="'uniform': area-uniform over the bulk cap; 'transect': along z = -x"),
        Knob("store_tracers", False, bool, doc="store every tracer's exponent (tracer dimension)"),
    ),
    kernel="exact_map_tangent",
    methods=all_methods("lyapunov"),
    method_keys=("dt", "interface", "rtol", "atol", "max_steps"),
    variables=(
        Variable("chaotic_fraction", "chaotic fraction of the seeds", "1",
                 "share of the seeds on the bulk shell whose largest finite-time Lyapunov exponent "
                 "after `periods` periods exceeds `threshold` (knobs in output_knobs); in the "
                 "non-symmetric case the seeds start on the shell and may leave it"),
        Variable("lyapunov_median", "median exponent of the chaotic seeds", "1",
                 "median over the chaotic seeds of the finite-time largest Lyapunov exponent "
                 "(natural log per flow period); NaN if no seed is chaotic"),
        Variable("lyapunov_max", "largest finite-time exponent of the seeds", "1",
                 "max over the seeds of the finite-time largest Lyapunov exponent (per period)"),
        Variable("lyapunov_convergence", "median exponent of the chaotic seeds against n", "1",
                 "median over the seeds chaotic at the end of lambda_n at the checkpoint "
                 "n (coordinate lyapunov_checkpoint): flat where the exponent has converged",
                 dims=("lyapunov_checkpoint",)),
        Variable("lyapunov_exponent", "finite-time Lyapunov exponent", "1",
                 "per tracer after `periods` periods (per period); size-1 NaN placeholder "
                 "unless store_tracers = true", dims=("lyapunov_tracer",)),
    ),
    extra_dims=lambda knobs: {"lyapunov_tracer": knobs["tracers"] if knobs["store_tracers"] else 1,
                              "lyapunov_checkpoint": len(_checkpoints(knobs["periods"], None))},
    extra_coords=_checkpoint_coord,
    cost=lambda knobs, method: float(knobs["tracers"] * knobs["periods"])
    * method_cost_factor(method),
    cost_unit="tracer-periods",
    seconds_per_unit=2.5e-7,
    compute_chunk=_compute_chunk,
    # seeds below the free surface (dynamics/seeds.py seed_row); tracers lost to the corner set
    # of fill < 1/2 are NaN and left out of the fractions (docs/fill_fraction.md section 11)
    any_fill=True,
    version="1",
))
