"""Study files: TOML parsing and validation into a :class:`StudySpec`.

Every error is a :class:`StudyError` whose text is one line
``FILE: key: message (allowed range or offending value)``; nothing is computed or
written before the whole file validates.  The keys are documented in
``studies/README.md``.

Modules: :mod:`.parser` (the TOML document, ``[study]``), one per section --
:mod:`.run` (:class:`RunOptions`), :mod:`.grid` (``[grid]``, ``[[cases]]``,
:class:`Ties`, :class:`ProductPoints`), :mod:`.method`, :mod:`.outputs`
(:class:`Sweeps`) -- :mod:`.values` (expressions, ranges), :mod:`.records` (the typed
records), :mod:`.python` (:class:`Study`, dicts) and :mod:`.load` (:func:`load_spec`).
"""

from ...protocol import THETA_MAX
from ..errors import StudyError, StudyWarning
from .grid import ProductPoints, Ties, grid_ties, parse_grid, tied_dims
from .load import MAX_STUDY_BYTES, load_spec
from .method import method_kinds, method_with_sweeps
from .outputs import knob_sweeps_of, parse_outputs, study_sweeps
from .parser import MAX_NAME_LEN, SECTIONS, STUDY_KEYS, spec_from_text
from .python import Study, dict_to_toml, spec_from_dict
from .records import DEFAULT_MAX_TASK_SECONDS, RunOptions, StudySpec, Sweeps
from .run import COMPRESSION_CHOICES, RUN_KEYS, run_compression, run_executor
from .values import (DEFAULT_MAX_POINTS, MAX_EXPR_LEN, canonical, check_param, parse_expr,
                     parse_values)

__all__ = ["StudyError", "StudyWarning", "StudySpec", "Study", "load_spec", "spec_from_text",
           "spec_from_dict", "dict_to_toml", "parse_expr", "parse_values", "DEFAULT_MAX_POINTS",
           "THETA_MAX", "MAX_NAME_LEN", "canonical", "RunOptions", "Sweeps", "Ties",
           "ProductPoints", "tied_dims", "grid_ties", "parse_grid", "method_kinds",
           "method_with_sweeps", "knob_sweeps_of", "parse_outputs", "study_sweeps",
           "DEFAULT_MAX_TASK_SECONDS", "COMPRESSION_CHOICES", "RUN_KEYS", "SECTIONS",
           "STUDY_KEYS", "MAX_STUDY_BYTES", "MAX_EXPR_LEN", "check_param", "run_compression",
           "run_executor"]
