"""The study engine: study files -> plan -> dask -> labelled dataset -> netCDF archive.

Modules: :mod:`.spec` (the study file: a parser and one module per section),
:mod:`.plan` (tasks, cost model, budget), :mod:`.fingerprint` (what identifies a stored
result), :mod:`.executors` (inline, threads, dask: one contract, registered by name),
:mod:`.store` (the work directory, resume, atomic archive), :mod:`.archive` (layout,
writer, provenance, reading), :mod:`.runner` (``run_study``), :mod:`.progress`,
:mod:`.errors`.
"""

from .archive import describe_archive, open_archive
from .plan import describe_plan, make_plan
from .runner import run_study
from .spec import (Study, StudyError, StudySpec, StudyWarning, load_spec, parse_expr, spec_from_dict,
                   spec_from_text)

__all__ = ["run_study", "open_archive", "describe_archive", "describe_plan", "make_plan",
           "Study", "StudyError", "StudyWarning", "StudySpec", "load_spec", "spec_from_text",
           "spec_from_dict", "parse_expr"]
