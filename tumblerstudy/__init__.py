"""tumblerstudy: parameter studies of the blinking spherical tumbler.

Model: Christov, Lueptow, Ottino & Sturman, "A study in three-dimensional chaotic
dynamics: granular flow and transport in a bi-axial spherical tumbler",
SIAM J. Appl. Dyn. Syst. 13 (2014).
"""

__version__ = "0.1.0"

__all__ = ["Protocol", "PhysicalLimitWarning", "DomainError", "iterate", "orbit", "rotate",
           "bulk_radius", "in_layer", "layer_entry_point", "streamline_period", "trajectory", "analytic",
           "__version__", "run_study", "open_archive", "period_one_curves", "lyapunov", "kam_tube",
           "manifold", "Study", "StudyError"]


#: name -> (module, attribute): imported on first use (PEP 562), so that ``import
#: tumblerstudy`` and the CLI's help, plan, info and compare load neither numba nor the kernels.
_LAZY = {
    "Protocol": (".protocol", "Protocol"), "PhysicalLimitWarning": (".protocol", "PhysicalLimitWarning"),
    "DomainError": (".model", "DomainError"), "bulk_radius": (".model", "bulk_radius"),
    "in_layer": (".model", "in_layer"), "iterate": (".model", "iterate"),
    "layer_entry_point": (".model", "layer_entry_point"), "orbit": (".model", "orbit"),
    "rotate": (".model", "rotate"), "streamline_period": (".model", "streamline_period"),
    "trajectory": (".model.trajectory", "trajectory"), "analytic": (".analytic", None),
    "Study": (".study.spec", "Study"), "StudyError": (".study.spec", "StudyError"),
    "run_study": (".study", "run_study"), "open_archive": (".study", "open_archive"),
    "period_one_curves": (".scenes.period_one_curves", "period_one_curves"),
    "lyapunov": (".dynamics.lyapunov", "lyapunov"), "kam_tube": (".dynamics.islands", "kam_tube"),
    "manifold": (".dynamics.manifolds", "manifold"),
}


def __getattr__(name):
    import importlib

    if name in _LAZY:
        mod, attr = _LAZY[name]
        m = importlib.import_module(mod, __name__)
        return m if attr is None else getattr(m, attr)
    if not name.startswith("__"):
        try:                                   # a subpackage not imported yet: ts.model, ts.study
            return importlib.import_module("." + name, __name__)
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module 'tumblerstudy' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
