"""The study engine: study files -> plan -> executors -> labelled dataset -> netCDF archive.

Modules: :mod:`.spec` (the study file: a parser and one module per section),
:mod:`.plan` (tasks, cost model, budget), :mod:`.fingerprint` (what identifies a stored
result), :mod:`.executors` (inline, threads, dask: one contract, registered by name),
:mod:`.store` (the work directory, resume, atomic archive), :mod:`.archive` (layout,
writer, provenance, reading), :mod:`.runner` (``run_study``), :mod:`.progress`,
:mod:`.errors`.

The names below are imported on first use (the command line reads the executor registry
to build its options and must not pay for the runner, the archive and the plan then).
"""

__all__ = ["run_study", "open_archive", "describe_archive", "describe_plan", "make_plan",
           "Study", "StudyError", "StudyWarning", "StudySpec", "load_spec", "spec_from_text",
           "spec_from_dict", "parse_expr"]


def __getattr__(name):
    if name == "run_study":
        from .runner import run_study
        return run_study
    if name in ("open_archive", "describe_archive"):
        from . import archive
        return getattr(archive, name)
    if name in ("describe_plan", "make_plan"):
        from . import plan
        return getattr(plan, name)
    if name in ("Study", "StudyError", "StudyWarning", "StudySpec", "load_spec", "spec_from_text",
                "spec_from_dict", "parse_expr"):
        from . import spec
        return getattr(spec, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
