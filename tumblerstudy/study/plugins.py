"""User outputs: plugin modules, the ``tumblerstudy.outputs`` entry point group, and
making sure every dask worker has the outputs a run needs.

An output of your own is a module that calls
:func:`tumblerstudy.scenes.base.register_output` when imported (docs/plugins.md).
It reaches the registry in one of three ways:

* ``--plugin MODULE`` on the command line, or ``run_study(..., plugins=["MODULE"])``
  (:func:`load_plugin`; the current directory is on the import path, as for
  ``python -m``);
* an installed package that declares an entry point in the group
  ``tumblerstudy.outputs`` (``[project.entry-points."tumblerstudy.outputs"]
  my_output = "mypkg.outputs"``), loaded on first validation
  (:func:`load_entry_points`);
* defined in the running script or notebook (module ``__main__``).

Workers: :func:`worker_payload` lists, for the outputs of a run, the modules to
import on a worker and, for outputs defined in ``__main__`` (which a worker cannot
import), the :class:`~tumblerstudy.scenes.base.Output` objects themselves (pickled by
value by cloudpickle).  :func:`ensure_on_worker` runs before each task; an output
still missing raises :class:`OutputUnavailable`, which fails the run with one line
instead of marking points failed.
"""

from __future__ import annotations

import importlib
import os
import sys
import warnings

from .errors import StudyError, clip

ENTRY_POINT_GROUP = "tumblerstudy.outputs"
_entry_points_loaded = False
_BUILTIN_PREFIX = "tumblerstudy."


class OutputUnavailable(RuntimeError):
    """An output a task needs is not registered on the worker that runs it."""


def load_entry_points():
    """Import every module of the ``tumblerstudy.outputs`` entry point group (once)."""
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    try:
        from importlib.metadata import entry_points

        eps = entry_points(group=ENTRY_POINT_GROUP)
    except Exception:  # pragma: no cover - broken metadata of some installed package
        return
    for ep in eps:
        try:
            ep.load()
        except Exception as exc:
            warnings.warn(f"tumblerstudy: plugin {ep.name!r} ({ep.value}) of entry point group "
                          f"{ENTRY_POINT_GROUP} failed to load: {type(exc).__name__}: {exc}",
                          stacklevel=2)


def load_plugin(module: str, label: str = "tumblerstudy"):
    """Import plugin ``module`` (a dotted module name); :class:`StudyError` if it cannot be."""
    if not isinstance(module, str) or not module.strip():
        raise StudyError(label, "--plugin", f"got {module!r}; expected a module name such as my_outputs")
    module = module.strip()
    if module.endswith(".py") or os.sep in module:
        raise StudyError(label, "--plugin", f"{module!r} is a path; give the module name (file "
                         "my_outputs.py in the current directory -> --plugin my_outputs)")
    if "" not in sys.path and os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise StudyError(label, "--plugin", f"cannot import {module!r} ({exc}); it must be importable "
                         "from the current directory or the environment") from None
    except Exception as exc:
        raise StudyError(label, "--plugin", f"importing {module!r} failed: {type(exc).__name__}: "
                         + clip(exc, 200)) from None


def output_module(out) -> str:
    fn = out.compute_chunk if out.compute_chunk is not None else out.compute
    return getattr(fn, "__module__", None) or "__main__"


def worker_payload(names) -> dict:
    """What a worker needs to find the outputs ``names``: ``{"modules": [...], "objects": {...}}``."""
    from ..scenes.base import get_output

    modules, objects = [], {}
    for name in names:
        out = get_output(name)
        mod = output_module(out)
        if mod.startswith(_BUILTIN_PREFIX):
            continue
        if mod == "__main__" or mod == "__mp_main__":
            objects[name] = out
        elif mod not in modules:
            modules.append(mod)
    return {"modules": modules, "objects": objects}


def ensure_on_worker(name: str, payload: dict | None):
    """Make output ``name`` available in this (worker) process, or raise :class:`OutputUnavailable`."""
    from ..scenes.base import _REGISTRY, get_output, register_output

    try:
        return get_output(name)
    except KeyError:
        pass
    payload = payload or {}
    problems = []
    for mod in payload.get("modules", ()):
        try:
            importlib.import_module(mod)
        except Exception as exc:
            problems.append(f"import {mod}: {type(exc).__name__}: {exc}")
    obj = payload.get("objects", {}).get(name)
    if obj is not None and name not in _REGISTRY:
        register_output(obj)
    try:
        return get_output(name)
    except KeyError:
        import socket

        why = "; ".join(problems) or "no plugin module names it"
        raise OutputUnavailable(f"output {name!r} is not registered on worker "
                                f"{socket.gethostname()}:{os.getpid()} ({why}); pass its module "
                                "with --plugin MODULE / plugins=[...] and make it importable "
                                "on every worker") from None


__all__ = ["ENTRY_POINT_GROUP", "OutputUnavailable", "load_entry_points", "load_plugin",
           "worker_payload", "ensure_on_worker"]
