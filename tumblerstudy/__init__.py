"""tumblerstudy: parameter studies of the blinking spherical tumbler.

Model: Christov, Lueptow, Ottino & Sturman, "A study in three-dimensional chaotic
dynamics: granular flow and transport in a bi-axial spherical tumbler",
SIAM J. Appl. Dyn. Syst. 13 (2014).
"""

try:  # written by setuptools-scm when the package is built (pyproject.toml)
    from ._version import version as __version__
except ImportError:  # a source tree that was never built or installed
    __version__ = "0.1.0"


def _built_commit() -> str:
    """The git commit the build recorded (``node`` is ``g`` + the hash), ``+dirty`` when
    the tree had uncommitted changes; ``""`` for a build without git metadata."""
    try:
        from . import _version
    except ImportError:
        return ""
    node = str(getattr(_version, "node", None) or "")
    if node.startswith("g") and len(node) > 1 and all(c in "0123456789abcdef" for c in node[1:]):
        node = node[1:]
    return node + "+dirty" if node and getattr(_version, "dirty", False) else node


#: The commit this package was built from (see ``study.archive.provenance.package_commit``).
__commit__ = _built_commit()

__all__ = ["Protocol", "PhysicalLimitWarning", "DomainError", "iterate", "orbit", "rotate",
           "bulk_radius", "in_layer", "layer_entry_point", "streamline_period", "trajectory", "analytic",
           "__version__", "__commit__", "run_study", "open_archive", "open_family", "period_one_curves",
           "lyapunov", "kam_tube",
           "manifold", "island_intervals", "Study", "StudyError"]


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


#: name -> (module, attribute): imported on first use (PEP 562), so that ``import
#: tumblerstudy`` and the CLI's help, plan, info and compare load neither numba nor the kernels.
_LAZY = {
    "Protocol": (".protocol", "Protocol"), "PhysicalLimitWarning": (".protocol", "PhysicalLimitWarning"),
    "DomainError": (".points", "DomainError"), "bulk_radius": (".api_numpy", "bulk_radius"),
    "in_layer": (".model", "in_layer"), "iterate": (".api_numpy", "iterate"),
    "layer_entry_point": (".model", "layer_entry_point"), "orbit": (".api_numpy", "orbit"),
    "rotate": (".model", "rotate"), "streamline_period": (".model", "streamline_period"),
    "trajectory": (".model.trajectory", "trajectory"), "analytic": (".analytic", None),
    "Study": (".study.spec", "Study"), "StudyError": (".study.spec", "StudyError"),
    "run_study": (".study", "run_study"), "open_archive": (".study", "open_archive"),
    "open_family": (".study.archive", "open_family"),
    "period_one_curves": (".scenes.period_one_curves", "period_one_curves"),
    "lyapunov": (".dynamics.lyapunov", "lyapunov"), "kam_tube": (".dynamics.islands", "kam_tube"),
    "manifold": (".dynamics.manifolds", "manifold"),
    "island_intervals": (".dynamics.island_grid", "island_intervals"),
}


#: public functions whose first call compiles Numba kernels for several seconds: it says so
#: on stderr, once, when their kernels have no cache yet (their files and measured seconds:
#: :data:`tumblerstudy.compile_cache.API_COLD`).  ts.iterate and ts.orbit say it in api_numpy,
#: when a call goes to the kernels.
_ANNOUNCED = frozenset({"trajectory", "lyapunov", "manifold", "kam_tube", "period_one_curves"})


def _announcing(name, fn):
    """``fn`` saying before its first call that it compiles (:data:`_ANNOUNCED`)."""
    import functools

    @functools.wraps(fn)
    def first_call_says_it_compiles(*args, **kwargs):
        from .compile_cache import announce_first_call

        announce_first_call(name)
        return fn(*args, **kwargs)
    # pickled by reference as tumblerstudy.<name> (this object: cached in the module's globals)
    first_call_says_it_compiles.__module__ = __name__
    first_call_says_it_compiles.__qualname__ = name
    return first_call_says_it_compiles


def __getattr__(name):
    import importlib

    if name in _LAZY:
        mod, attr = _LAZY[name]
        m = importlib.import_module(mod, __name__)
        v = m if attr is None else getattr(m, attr)
        if name in _ANNOUNCED:
            v = globals()[name] = _announcing(name, v)   # one wrapper: ts.f is ts.f
        return v
    if not name.startswith("__"):
        try:                                   # a subpackage not imported yet: ts.model, ts.study
            return importlib.import_module("." + name, __name__)
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module 'tumblerstudy' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
