"""Say once, before a run, that Numba kernels are about to be compiled, and roughly how long.

Numba compiles a kernel on its first call and keeps it in its on-disk cache
(:mod:`tumblerstudy.compile_cache`).  An output none of whose kernel modules
(:func:`_kernel_files`) has an index file yet (a fresh install, or caches the cache guard just
dropped after an edit) is cold: :func:`notice` returns one line naming the outputs and an estimate from :data:`COLD_COMPILE_S` (measured cold CPU seconds per output
and method, issue 22, shared 2-core machine), or ``None`` when every needed module is warm.
A heuristic: a warm index may lack the one specialisation a study needs (another method);
only outputs the study runs are looked at, and Numba compiles only the specialisations called.
"""

from __future__ import annotations

from pathlib import Path

from ..compile_cache import is_cold

#: cold-compile CPU seconds (output, method) measured with a fresh NUMBA_CACHE_DIR (issue 22)
COLD_COMPILE_S = {("escape_rate", "exact"): 12.1, ("escape_rate", "exact32"): 16.2,
                  ("escape_rate", "rk4"): 25.0, ("poincare", "exact"): 10.0}
#: the estimate for a pair not in the table
DEFAULT_COLD_S = 12.0


#: the packages whose modules hold the outputs' kernels (the model's shared driver and stepper
#: are warm after any output, so they say nothing about this one)
_KERNEL_PACKAGES = ("tumblerstudy.scenes.", "tumblerstudy.dynamics.")


def _is_dispatcher(v) -> bool:
    return hasattr(v, "py_func") and hasattr(v, "signatures")   # a Numba dispatcher (duck-typed)


def _defines_kernels(mod) -> bool:
    name = getattr(mod, "__name__", "")
    return any(_is_dispatcher(v) and v.py_func.__module__ == name for v in vars(mod).values())


def _kernel_files(output) -> list:
    """The source files of an output's kernels: the modules of its functions (``compute``),
    the modules of the Numba dispatchers those hold (imported or re-exported), the modules
    they import whole (``from ..dynamics import mixing as mx``) and those they name in
    ``KERNEL_MODULES`` (imported here), where they define kernels."""
    import importlib
    import sys
    from types import ModuleType

    homes = {getattr(v, "__module__", None) for v in vars(output).values() if callable(v)}
    files = set()
    for home in homes:
        mod = sys.modules.get(home or "")
        if mod is None or not home.startswith(_KERNEL_PACKAGES):
            continue
        cands = {mod} | {v for v in vars(mod).values() if isinstance(v, ModuleType)}
        # a module that imports its kernels on first use names them (scenes/escape.py)
        cands |= {importlib.import_module(k) for k in getattr(mod, "KERNEL_MODULES", ())}
        cands |= {sys.modules.get(v.py_func.__module__) for v in vars(mod).values()
                  if _is_dispatcher(v)}
        for c in cands:
            if (c is not None and c.__name__.startswith(_KERNEL_PACKAGES) and _defines_kernels(c)
                    and getattr(c, "__file__", None)):
                files.add(Path(c.__file__))
    return sorted(files)


def notice(plan) -> str | None:
    """One line for stderr if a kernel of the plan's outputs will be compiled, else ``None``."""
    cold, secs = [], 0.0
    for op in plan.outputs:
        if op.output.compiles is not None and not op.output.compiles(op):
            continue                       # e.g. a small escape_rate study (scenes/escape_numpy)
        srcs = _kernel_files(op.output)
        if not srcs or not all(is_cold(src) for src in srcs):
            continue
        kind = (op.method or {}).get("kind", "exact")
        cold.append(f"{op.output.name} ({kind})")
        secs += COLD_COMPILE_S.get((op.output.name, kind), DEFAULT_COLD_S)
    if not cold:
        return None
    return (f"tumblerstudy: compiling Numba kernels for {', '.join(cold)} on first use: about "
            f"{secs:.0f} s of CPU, once (cached for later runs)")
