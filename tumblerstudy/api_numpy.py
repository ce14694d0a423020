"""``ts.iterate``, ``ts.orbit``, ``ts.bulk_radius``: a small call runs uncompiled (numpy, or the
shipped object code of the map), compiling nothing.

The README's first lines of Python (``ts.iterate`` of one point for 100 periods, ``ts.orbit``
of 500, ``ts.bulk_radius``) used to cost 9.4 s of CPU on a fresh install, almost all of it
Numba compiling kernels for computations of milliseconds, and 0.9 s on a warm cache (importing
Numba and loading the kernels); issue 22 asks for a first contact that is fast.  A call that
is small runs the exact map of :mod:`tumblerstudy.closed_form_numpy` here instead: the
compiled kernel's operations in its order, so its numbers bit for bit
(``tests/test_api_numpy.py`` compares them with :mod:`tumblerstudy.model.api`, forward and
inverse, at the seams of the closed form).  Which path ran is invisible in the result.

The map from the shipped object code
-----------------------------------
Where :mod:`tumblerstudy.native` loads (Linux x86-64, the objects built from the present
source) ``closed_form_numpy.iterate`` runs the lanes from machine code compiled ahead of time
from the kernels' own ``advance_rb``: the compiled kernel's speed (~0.06 us per point-period
with AVX2, ~0.13 us on the x86-64 baseline) without importing Numba.  Such calls have no
budget (:data:`NATIVE`): nothing is gained by moving to the Numba kernel (save ``parallel``,
which goes there anyway).  Elsewhere the numpy lanes run, on the budget below.

Which path runs (numpy lanes)
-----------------------------
Numpy pays ~0.2 ms per period whatever the number of points (its per-call overhead) plus
0.6-0.9 us per point-period (:func:`estimate` takes the upper end), against ~0.06 us per
point-period compiled after a one-off ~0.6 s (importing Numba, loading its cached kernel) or
~6-9 s (compiling it, cold).  A call runs here when

* it is what the numpy lanes compute: method ``exact`` without settings, ``device="cpu"``,
  not ``parallel``, the sphere half full (``bulk_radius``: any call);
* the compiled kernel has no specialisation loaded in this process yet (then a call costs it
  microseconds);
* its estimated cost fits in what is left of :data:`BUDGET_S`, the CPU seconds one process
  spends here in all.  As with renting skis until buying them would have been cheaper, a loop
  of small calls runs here until it has spent about what loading the kernel costs; that call
  and every later one then go to the compiled kernel.  A first contact compiles nothing, and
  no session pays more than ~1 s for having started uncompiled.

``TUMBLERSTUDY_NUMPY_LANES=0`` sends every call to the compiled kernels (as it does for the
studies' numpy lanes, :mod:`tumblerstudy.scenes.escape_numpy`).  The other functions of the
API (``rotate``, ``streamline_period``, ``lyapunov``, ...) are :mod:`tumblerstudy.model`'s and
the dynamics', compiled.  ``python benchmarks/bench_first_contact.py`` measures the README's
first lines both ways.
"""

from __future__ import annotations

import sys

import numpy as np

from . import closed_form_numpy as cfn
from . import native
from .points import as_points, as_protocol, axis_index, surface_of
from .points import n_periods as _n_periods
from .protocol import EPS_X, EPS_Z, FILL, FILL_HALF, THETA_X, THETA_Z, _check_eps

#: CPU seconds one process may spend on uncompiled calls (about what importing Numba and
#: loading a cached kernel costs: past it, the compiled path is the cheaper one)
BUDGET_S = 1.0
#: the cost model of :func:`estimate`: seconds per period, and per point-period (measured on
#: the shared 2-core machine with ``closed_form_numpy.iterate``: 0.19-0.23 ms per period for up
#: to 100 points; 0.6 us per point-period at 10^3-10^4 points, 0.9 us at 10^5)
PER_PERIOD_S = 2.0e-4
PER_POINT_PERIOD_S = 9.0e-7
#: :func:`bulk_radius`'s: seconds per call and per point
PER_CALL_S = 1.0e-4
PER_POINT_S = 1.0e-7
#: whether a call runs on the shipped object code (:mod:`tumblerstudy.native`) where it
#: loads, with no budget: it is the compiled kernel's code at the compiled kernel's speed
#: (``conftest.py`` sets ``False`` so that the facade's tests test the Numba path)
NATIVE = True
#: the switch of every numpy-lanes path (``"0"``: everything compiled)
ENV_SWITCH = cfn.ENV_SWITCH

_state = {"spent": 0.0, "compiled": False}


def estimate(n_points: int, n_periods: int) -> float:
    """Estimated CPU seconds of ``n_periods`` periods of ``n_points`` points in numpy."""
    return abs(int(n_periods)) * (PER_PERIOD_S + PER_POINT_PERIOD_S * int(n_points))


def spent() -> float:
    """Estimated CPU seconds this process has spent on uncompiled calls so far."""
    return _state["spent"]


def _eligible(method, device, parallel, settings, name) -> bool:
    """Whether a call may run here before its arguments are read: the numpy lanes are on,
    it is what they compute (``exact`` without settings, on the CPU, not ``parallel``) and the
    compiled kernel is not already in use in this process."""
    return (cfn.enabled() and not _state["compiled"]
            and method == "exact" and not settings and device == "cpu" and not parallel
            and not _loaded(name))


def _spend(cost) -> bool:
    """Charge ``cost`` CPU seconds to the process's budget if it fits; else the compiled
    kernel takes this call and every later one (it is loaded now: a call costs it little)."""
    if _state["spent"] + cost > BUDGET_S:
        _state["compiled"] = True
        return False
    _state["spent"] += cost
    return True


def _model(what=None, parallel=False):
    """:mod:`tumblerstudy.model.api`, the compiled path (imports Numba); a call of ``what``
    (iterate, orbit) whose driver function has no cache yet says first that it compiles
    (:func:`tumblerstudy.compile_cache.announce_first_call`)."""
    if what is not None:
        from .compile_cache import announce_first_call

        announce_first_call(what, [("model/driver.py", "iterate_records_parallel")]
                            if parallel else None)
    from .model import api
    return api


def lanes(pts, R, n, path=False):
    """``Phi^n`` (``n < 0``: the inverse) of the rows of ``pts`` (``(m, 3)`` float64, valid)
    under the one-row record ``R``: :func:`tumblerstudy.closed_form_numpy.iterate` (``path``:
    the positions after ``0..|n|`` periods)."""
    ez, ex, tz, tx = (np.full(pts.shape[0], R[0, k]) for k in (EPS_Z, EPS_X, THETA_Z, THETA_X))
    return cfn.iterate(pts, ez, ex, tz, tx, n, path=path)


def _args(points, protocol, n_periods):
    from .validate import period_count, plain_array

    pts, single = as_points(plain_array("points", points), ys=surface_of(protocol))
    p = as_protocol(protocol)
    n = _n_periods(period_count("n_periods", n_periods))
    return pts, single, p, n


def iterate(points, protocol, n_periods=1, *, parallel=False, method="exact", device="cpu",
            **settings):
    """Apply the period map ``Phi`` (z rotation then x rotation) ``n_periods`` times.

    Negative ``n_periods`` applies the inverse ``Phi^{-1}``.  Returns an array of the
    same shape as ``points``.  ``parallel=True`` runs a numba ``prange`` kernel (do not
    use it inside dask workers: one level of parallelism at a time).

    ``method`` selects the integrator (:mod:`.integrators`: ``"exact"`` (default),
    ``"exact32"`` (returns float32), ``"rk4"`` (``dt``, ``interface``), ``"dopri5"``
    (``rtol``, ``atol``, ``max_steps``, ``interface``)); its settings are keyword
    arguments, e.g. ``iterate(pts, p, 10, method="rk4", dt=1e-3)``.

    ``device="cuda"`` runs the closed forms (``exact``, ``exact32``) on the GPU, one thread
    per point (:mod:`.backends.cuda`, ``docs/gpu.md``; ``parallel`` does not apply); without
    a GPU it raises :class:`~.backends.DeviceUnavailable` (a ``ValueError``).
    """
    out = _uncompiled("iterate", points, protocol, n_periods, parallel, method, device, settings)
    if out is not None:
        return out
    return _model("iterate", parallel).iterate(points, protocol, n_periods, parallel=parallel,
                                               method=method, device=device, **settings)


def orbit(points, protocol, n_periods, *, method="exact", device="cpu", **settings):
    """Positions after ``0, 1, ..., n_periods`` periods: array ``(n, |n_periods|+1, 3)``.

    Negative ``n_periods`` follows the inverse map.  ``method``, its settings and ``device``
    as in :func:`iterate`.
    """
    out = _uncompiled("orbit", points, protocol, n_periods, False, method, device, settings)
    if out is not None:
        return out
    return _model("orbit").orbit(points, protocol, n_periods, method=method, device=device,
                                 **settings)


def _uncompiled(name, points, protocol, n_periods, parallel, method, device, settings):
    """The result of ``ts.<name>`` (iterate, orbit) on the numpy lanes, or ``None`` where the
    call is not theirs (:func:`_eligible`, a fill other than 1/2, over :data:`BUDGET_S`)."""
    if not _eligible(method, device, parallel, settings, name):
        return None
    pts, single, p, n = _args(points, protocol, n_periods)
    R = p.record
    if float(R[0, FILL]) != FILL_HALF:
        return None
    if not (NATIVE and native.available()) and not _spend(estimate(pts.shape[0], n)):
        return None
    out = lanes(pts, R, n, path=name == "orbit")
    return out[0] if single else out


def _loaded(name) -> bool:
    """Whether the compiled ``name`` (iterate, orbit, streamline) already has a specialisation in this
    process (then it costs microseconds; loading it again costs nothing)."""
    if name == "streamline":
        mod = sys.modules.get("tumblerstudy.model.exact")
        kern = getattr(mod, "streamline_kernel", None)
    else:
        mod = sys.modules.get("tumblerstudy.model.driver")
        kern = getattr(mod, "iterate_records" if name == "iterate" else "orbit_records", None)
    return bool(getattr(kern, "signatures", ()))


def bulk_radius(points, eps, axis="z"):
    """Bulk-radius action of the ``axis`` streamline through each point.

    The radius ``|X|`` the point has (and keeps) while in the bulk of that rotation:
    ``R^2 = 1 - (1 - eps^2) (L^2 - A^2)`` with ``A = |x1|`` the layer-entry abscissa.
    For bulk points it is ``|X|``; it is conserved by the rotation about ``axis`` and, in
    the symmetric case ``eps_z == eps_x``, by the whole period map (paper section 3).
    """
    if _eligible("exact", "cpu", False, None, "streamline"):
        pts, single = as_points(points)
        e = _check_eps("eps", eps)
        ax = axis_index(axis)
        if _spend(PER_CALL_S + PER_POINT_S * pts.shape[0]):
            a, b = (pts[:, 0], pts[:, 2]) if ax == 0 else (pts[:, 2], pts[:, 0])
            D = cfn.wall_distance(a, pts[:, 1], b, np.full(pts.shape[0], e))
            out = cfn.radius_from_wall_distance(D, e)       # model.api.bulk_radius's step
            return out[0] if single else out
    return _model().bulk_radius(points, eps, axis)
