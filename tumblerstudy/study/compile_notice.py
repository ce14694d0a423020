"""Say once, before a run, that Numba kernels are about to be compiled, and roughly how long.

Numba compiles a kernel on its first call and keeps it in its on-disk cache: an index file
(``*.nbi``) per cached function, beside the source's ``__pycache__`` or under
``NUMBA_CACHE_DIR``.  An output whose module has no index file yet (a fresh install, or caches
the cache guard just dropped after an edit) is cold: :func:`notice` returns one line naming
the outputs and an estimate from :data:`COLD_COMPILE_S` (measured cold CPU seconds per output
and method, issue 22, shared 2-core machine), or ``None`` when every needed module is warm.
A heuristic: a warm index may lack the one specialisation a study needs (another method);
only outputs the study runs are looked at, and Numba compiles only the specialisations called.
"""

from __future__ import annotations

import os
from pathlib import Path

#: cold-compile CPU seconds (output, method) measured with a fresh NUMBA_CACHE_DIR (issue 22)
COLD_COMPILE_S = {("escape_rate", "exact"): 12.1, ("escape_rate", "exact32"): 16.2,
                  ("escape_rate", "rk4"): 25.0, ("poincare", "exact"): 10.0}
#: the estimate for a pair not in the table
DEFAULT_COLD_S = 12.0


def _module_file(output):
    """The source file of the output's kernels: the module of its ``compute`` function, or
    the sibling ``<module>_kernels`` where an output keeps its kernels apart (escape_rate)."""
    import sys

    for v in vars(output).values():
        mod = getattr(v, "__module__", None)
        if callable(v) and mod and mod.startswith("tumblerstudy.scenes"):
            for name in (mod + "_kernels", mod):
                f = getattr(sys.modules.get(name), "__file__", None)
                if f:
                    return Path(f)
    return None


def _cache_dirs(src: Path):
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:               # Numba caches there only: a folder per source folder
        root = Path(user)  # (``<name>_<hash of its path>`` in Numba 0.6x, else a mirror)
        yield from root.glob(f"{src.parent.name}_*")
        yield root / Path(*src.resolve().parent.parts[1:])
    else:
        yield src.parent / "__pycache__"


def is_cold(src: Path) -> bool:
    """Whether no Numba index file of the module ``src`` exists in any cache folder."""
    stem = src.stem + "."
    for d in _cache_dirs(src):
        try:
            if any(p.name.startswith(stem) for p in d.glob("*.nbi")):
                return False
        except OSError:
            continue
    return True


def notice(plan) -> str | None:
    """One line for stderr if a kernel of the plan's outputs will be compiled, else ``None``."""
    cold, secs = [], 0.0
    for op in plan.outputs:
        src = _module_file(op.output)
        if src is None or not is_cold(src):
            continue
        kind = (op.method or {}).get("kind", "exact")
        cold.append(f"{op.output.name} ({kind})")
        secs += COLD_COMPILE_S.get((op.output.name, kind), DEFAULT_COLD_S)
    if not cold:
        return None
    return (f"tumblerstudy: compiling Numba kernels for {', '.join(cold)} on first use: about "
            f"{secs:.0f} s of CPU, once (cached for later runs)")
