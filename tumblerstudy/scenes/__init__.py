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
           "load_builtin_outputs"]

_loaded = False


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
