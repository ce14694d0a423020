"""``tumblerstudy compare`` hook of the ``bowl_depth`` output: numeric bowl depths against sqrt(c) (Eq. c_bowls).

Registered with :func:`tumblerstudy.scenes.comparing.register_comparison` (the engine's
``study/compare.py`` names no output); moved here unchanged from ``study/compare.py``.
"""

from __future__ import annotations

import numpy as np

from .comparing import Comparison, register_comparison
from .comparing import AGREE_ATTRS, rows_for, set_variable


def _compare_bowls(ds, rows, bowl_tol):
    import xarray as xr

    for ax in ("z", "x"):
        num, an = f"bowl_depth_{ax}", f"bowl_depth_{ax}_analytic"
        if num not in ds or an not in ds:
            continue
        eps, theta = ds[f"eps_{ax}"], ds[f"theta_{ax}"]
        d, a = ds[num], ds[an]
        err = abs(d - a)
        fin = np.isfinite(d) & np.isfinite(a)
        ok = fin & (err <= bowl_tol)
        below = theta < eps * np.pi
        above = theta > (1 + eps) * np.pi
        agree = xr.where(ok, 1, 0).astype(np.int8)
        agree, ok, fin = xr.broadcast(agree, ok, fin)
        set_variable(ds, f"bowl_depth_{ax}_abs_error", err,
             {"long_name": f"|bowl_depth_{ax} - bowl_depth_{ax}_analytic|", "units": "1",
              "description": "NaN where the numerics find no streamline with period theta"})
        set_variable(ds, f"bowl_{ax}_agree", agree,
             dict(AGREE_ATTRS, long_name=f"numeric and analytic {ax} bowl depth agree",
                  description=f"1 if both finite and |difference| <= {bowl_tol:g}, else 0"))
        nan_num = ~np.isfinite(d) & np.isfinite(a)
        rows += rows_for(ds, f"bowl_{ax}", agree, [
            ("agree", ok, "agree"),
            ("no streamline of period theta (theta < eps*pi)", nan_num & below, "differ"),
            ("no streamline of period theta (theta > (1+eps)*pi)", nan_num & above, "differ"),
            ("no streamline of period theta (other)", nan_num & ~below & ~above, "differ"),
            ("depth differs", fin & ~ok, "differ"),
        ])
        res = f"bowl_depth_{ax}_resonant"
        if res in ds:
            cnt = np.isfinite(ds[res]).sum("resonance").astype(np.int32)
            set_variable(ds, f"bowl_{ax}_resonant_count", cnt,
                 {"long_name": f"number of resonant {ax} bowls (period theta/k, k >= 2)",
                  "units": "1", "description": "fixed by the rotation, not described by the paper"})
            rows += rows_for(ds, f"resonant_bowls_{ax}", cnt, [
                ("none (k = 2..kmax)", cnt == 0, "agree"),
                ("resonant bowls the analytic result misses", cnt > 0, "differ"),
            ])


register_comparison(Comparison("bowls", "bowl_depth", _compare_bowls, "bowl_tol", 1e-10, order=10))
