"""Study outputs ("scenes"): one module per output family, registered by name.

The contract every output follows is documented in :mod:`tumblerstudy.scenes.base`.
Every submodule of this package is imported on first use of the registry, so a new
output only needs its own module here that calls :func:`register_output`.
"""

from __future__ import annotations

import importlib
import pkgutil
import warnings

from .base import (PARAMS, PARAM_ATTRS, Knob, KnobError, Output, Variable, available_outputs,
                   get_output, register_output, unregister_output)

__all__ = ["PARAMS", "PARAM_ATTRS", "Knob", "KnobError", "Output", "Variable",
           "available_outputs", "get_output", "register_output", "unregister_output",
           "load_builtin_outputs", "load_builtin_output", "BUILTIN_OUTPUTS", "lazy_kernels"]

_loaded = False

#: output name -> the module of this package that defines it: :func:`~.base.get_output` of a
#: built-in name imports that module alone (a study of one output does not import the others,
#: nor Numba where its output runs without it); anything else loads them all
#: (tests/test_numpy_lanes.py checks the table against what the modules register)
BUILTIN_OUTPUTS = {
    "bowl_depth": "bowl_depth", "connections": "connections", "escape_rate": "escape",
    "fixed_points": "fixed_points", "homoclinic_critical": "homoclinic", "islands": "islands",
    "lyapunov": "lyapunov", "mixing": "mixing", "poincare": "poincare",
    "period_one_curves": "period_one_curves", "transport": "transport",
}


def load_builtin_output(name: str) -> bool:
    """Import the module of the built-in output ``name``; ``False`` if there is none."""
    mod = BUILTIN_OUTPUTS.get(name)
    if mod is None:
        return False
    importlib.import_module(f"{__name__}.{mod}")
    return True


def load_builtin_outputs() -> None:
    """Import every submodule of :mod:`tumblerstudy.scenes` once (they self-register).

    A module that fails to import is reported with a warning and skipped, so one
    broken output does not take the others down.
    """
    global _loaded
    if _loaded:
        return
    _loaded = True
    for info in pkgutil.iter_modules(__path__):
        if info.name == "base" or info.name.startswith("_"):
            continue
        try:
            importlib.import_module(f"{__name__}.{info.name}")
        except Exception as exc:  # pragma: no cover - depends on other engineers' modules
            warnings.warn(f"tumblerstudy.scenes.{info.name} failed to import: {exc}", RuntimeWarning)


def lazy_kernels(module: str, table: dict):
    """A module ``__getattr__`` (PEP 562) that imports, on first use, the names of ``table``
    (``{module name: (attribute names)}``) from their modules: an output module declares
    itself and runs its uncompiled path without Numba, and ``module.kernel_name`` still works
    (:mod:`.escape`, :mod:`.poincare`)."""
    def __getattr__(name):
        import importlib

        for mod, names in table.items():
            if name in names:
                return getattr(importlib.import_module(mod), name)
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__
