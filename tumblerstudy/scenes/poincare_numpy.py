"""``poincare`` of a small study in plain numpy: the Numba kernel's numbers, nothing compiled.

The paper's Poincare sections (``studies/figure_psecs_wns.toml``: 9 points x 20 tracers x 500
periods, notebook 05) cost the exact map ~0.01 s, and the first run after an install spent
~9 s compiling :func:`.poincare_kernels.poincare_run` for it (issue 22).  A small exact
half-full study runs here instead (:func:`eligible`), as ``escape_rate`` does in
:mod:`.escape_numpy`: every lane of the chunk at once through
:mod:`tumblerstudy.closed_form_numpy`, storing what the driver's accumulator stores:

* the seeds of :func:`.dynamics.seeds.seed_points` (:func:`.escape_numpy.seeds`, the same
  function as the kernel's) or the knob's points;
* after ``n`` periods, for ``n`` in the stored periods, the positions; their bulk radius is
  the next period's ``r`` (the z rotation's streamline state of the stored point), the last
  stored period's its own bulk radius (the kernel's ``block_radius``).

The map runs from the shipped object code where :mod:`tumblerstudy.native` loads (from one
stored period to the next in two calls: the first period with its bulk radius, then the
rest), else one numpy period at a time.

The same bits as the compiled path (``tests/test_numpy_lanes.py``: every seeding, ``every``
and ``first``, zero periods, parts of a split point, theta = 0).
"""

from __future__ import annotations

import numpy as np

from .. import closed_form_numpy as cfn
from .. import native
from . import escape_numpy


def eligible(m, nt, last, method, fill=None) -> bool:
    """Whether ``m`` rows of ``nt`` tracers over ``last`` periods run here
    (:func:`.escape_numpy.runs_here`: plain ``exact``, half full, and the planner's
    ``lanes = "numpy"`` or, a direct call, a small enough chunk)."""
    return escape_numpy.runs_here(int(m) * int(nt) * int(last), method, fill)


def points(P, seeds_in, nt, mode, store, part=None):
    """:func:`.poincare.poincare_points` (method ``exact``, half full) of the rows ``P``:
    ``(position (m, n, k, 3), bulk_radius (m, n, k))``, ``n = nt`` or the ``part = (a, b)``
    slice of every row's tracers (seeded in full, as the kernel's parts are)."""
    m = P.shape[0]
    if mode == 2:
        seeds = np.tile(np.asarray(seeds_in, dtype=np.float64).reshape(-1, 3), (m, 1))
    else:
        seeds = escape_numpy.seeds(P, nt, mode)
    a, b = (0, nt) if part is None else (int(part[0]), int(part[1]))
    n = b - a
    seeds = seeds.reshape(m, nt, 3)[:, a:b].reshape(m * n, 3)
    x, y, z = (np.ascontiguousarray(seeds[:, c]) for c in range(3))
    ez, ex, tz, tx = (np.repeat(P[:, c], n) for c in range(4))
    rz, rx = cfn.Rotation(ez, tz), cfn.Rotation(ex, tx)
    store = np.asarray(store, dtype=np.int64)
    nk = store.size
    out = np.empty((m, n, nk, 3))
    rad = np.empty((m, n, nk))
    k, pending = 0, False

    def hit(step):
        nonlocal pending
        if k < nk and step == store[k]:
            for c, v in enumerate((x, y, z)):
                out[:, :, k, c] = v.reshape(m, n)
            pending = True

    hit(0)
    last = int(store[-1]) if nk else 0
    step = 0
    while step < last:
        if native.available():                    # the map compiled (native.py), on to the
            nxt = k + 1 if pending else k         # next stored period
            ahead = int(store[nxt]) if nxt < nk else last
            br = np.empty((1, x.shape[0]))
            native.advance(x, y, z, ez, ex, tz, tx, 1, br=br)
            native.advance(x, y, z, ez, ex, tz, tx, ahead - step - 1)
            br = br[0]
            step = ahead
        else:
            x, y, z, br = cfn.period_rb(x, y, z, rz, rx)
            step += 1
        if pending:                               # br = r(X_{stored}), the stored period's
            rad[:, :, k] = br.reshape(m, n)
            k += 1
            pending = False
        hit(step)
    if pending:                                   # the last stored period: its own radius
        rad[:, :, k] = cfn.bulk_radius(x, y, z, ez).reshape(m, n)
    return out, rad
