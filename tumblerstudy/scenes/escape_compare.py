"""``tumblerstudy compare`` hook of the ``escape_rate`` output: zero escape in the symmetric case.

Registered with :func:`tumblerstudy.scenes.comparing.register_comparison` (the engine's
``study/compare.py`` names no output); moved here from ``study/compare.py``.
"""

from __future__ import annotations

import numpy as np

from .comparing import Comparison, register_comparison
from .comparing import AGREE_ATTRS, rows_for, set_variable


def _compare_escape(ds, rows, escape_tol):
    """``tumblerstudy compare`` hook: in the symmetric case the bulk radius is conserved
    (paper §3), so ``escape_rate`` must be zero to round-off; elsewhere no prediction."""
    import xarray as xr

    if "escape_rate" not in ds:
        return
    er = ds["escape_rate"]
    sym = xr.broadcast(ds["eps_z"] == ds["eps_x"], er)[0]
    ok = sym & (er <= escape_tol)
    agree = xr.where(sym, xr.where(ok, 1, 0), -1).astype(np.int8)
    set_variable(ds, "escape_rate_agree", agree,
         dict(AGREE_ATTRS, long_name="symmetric-case escape rate is zero (paper section 3)",
              description=f"1 if eps_z == eps_x and escape_rate <= {escape_tol:g}; -1 where "
                          "non-symmetric (no analytic prediction)"))
    rows += rows_for(ds, "escape_rate", agree, [
        ("symmetric, zero to round-off (section 3)", ok, "agree"),
        ("DISAGREE: symmetric but nonzero", sym & ~ok & np.isfinite(er), "differ"),
        ("non-symmetric (no analytic prediction)", ~sym & np.isfinite(er), "info"),
        ("FAILED: symmetric, no value (the point failed)", sym & ~np.isfinite(er), "failed"),
        ("FAILED: non-symmetric, no value (the point failed)", ~sym & ~np.isfinite(er), "failed"),
    ])


register_comparison(Comparison("escape_rate", "escape_rate", _compare_escape, "escape_tol", 1e-12,
                               order=30))
