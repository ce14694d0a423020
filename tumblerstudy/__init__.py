"""tumblerstudy: parameter studies of the blinking spherical tumbler.

Model: Christov, Lueptow, Ottino & Sturman, "A study in three-dimensional chaotic
dynamics: granular flow and transport in a bi-axial spherical tumbler",
SIAM J. Appl. Dyn. Syst. 13 (2014).
"""

__version__ = "0.1.0"


def _check_numba_threads():
    """numba refuses a ``NUMBA_NUM_THREADS`` that is not a positive integer with a
    traceback at import; say so in one line and use the CPU count instead."""
    import os
    import sys

    raw = os.environ.get("NUMBA_NUM_THREADS")
    if raw is None or "numba" in sys.modules:
        return
    try:
        ok = int(raw) >= 1
    except ValueError:
        ok = False
    if not ok:
        n = os.cpu_count() or 1
        os.environ["NUMBA_NUM_THREADS"] = str(n)
        print(f"tumblerstudy: warning: NUMBA_NUM_THREADS={raw!r} is not a positive integer; "
              f"using {n} (the CPU count)", file=sys.stderr)


_check_numba_threads()

from .protocol import PhysicalLimitWarning, Protocol
from .model import (DomainError, bulk_radius, in_layer, iterate, layer_entry_point, orbit,
                    rotate, streamline_period)
from .model.trajectory import trajectory
from . import analytic

__all__ = ["Protocol", "PhysicalLimitWarning", "DomainError", "iterate", "orbit", "rotate",
           "bulk_radius", "in_layer", "layer_entry_point", "streamline_period", "trajectory", "analytic",
           "__version__", "run_study", "open_archive", "period_one_curves", "lyapunov", "kam_tube",
           "manifold", "island_intervals", "Study", "StudyError"]


def __getattr__(name):
    # The study engine (xarray, dask) is imported on first use, not with the package.
    if name in ("Study", "StudyError"):
        from .study import spec
        return getattr(spec, name)
    if name in ("run_study", "open_archive"):
        from . import study
        return getattr(study, name)
    if name == "period_one_curves":
        from .scenes.period_one_curves import period_one_curves
        return period_one_curves
    if name == "lyapunov":
        from .dynamics.lyapunov import lyapunov
        return lyapunov
    if name == "kam_tube":
        from .dynamics.islands import kam_tube
        return kam_tube
    if name == "island_intervals":
        from .dynamics.island_grid import island_intervals
        return island_intervals
    if name == "manifold":
        from .dynamics.manifolds import manifold
        return manifold
    raise AttributeError(f"module 'tumblerstudy' has no attribute {name!r}")
