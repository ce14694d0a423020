"""Study-file parsing: TOML text -> a validated :class:`~.records.StudySpec`, section by
section (``[study]`` here; ``[run]``, ``[grid]``/``[[cases]]``, ``[method]`` and
``[outputs]`` in their own modules).  Nothing is computed or written before the whole
file validates."""

from __future__ import annotations

import hashlib
import re
import warnings

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 with the tomli backport
    import tomli as tomllib

from ..errors import StudyError, clip, did_you_mean, short
from .grid import parse_grid
from .method import check_method_range, method_with_sweeps
from .outputs import parse_outputs
from .records import StudySpec
from .run import run_limits, run_options
from .where import reemit

SECTIONS = ("study", "grid", "cases", "outputs", "method", "run")
STUDY_KEYS = ("name", "description")
#: Longest ``[study] name`` (the archive ``NAME.nc`` and its part and temporary files
#: must stay within the 255-byte file-name limit of common filesystems).
MAX_NAME_LEN = 100


def spec_from_text(text: str, label: str = "<study>", *, max_points=None,
                   default_name="study") -> StudySpec:
    """Validate study TOML ``text``; ``label`` names the file in error messages."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        line = getattr(exc, "lineno", None)
        if line is None:  # Python < 3.14: the position is only in the message
            m = re.search(r"at line (\d+)", msg)
            line = m.group(1) if m else None
        key = f"line {line}" if line else "TOML"
        raise StudyError(label, key, f"TOML syntax error: {msg}") from None
    except (ValueError, OverflowError, RecursionError) as exc:  # e.g. the int digit limit
        raise StudyError(label, "TOML", "a value cannot be read ("
                         + clip(exc, 160) + ")") from None
    return _from_doc(doc, text, label, max_points, default_name)


def _from_doc(doc, text, label, max_points, default_name) -> StudySpec:
    for sec in doc:
        if sec not in SECTIONS:
            raise StudyError(label, sec, f"unknown section or key ({did_you_mean(sec, SECTIONS)}allowed "
                             f"sections: {', '.join(SECTIONS)})")
    for sec in ("study", "grid", "outputs", "method", "run"):
        if sec in doc and not isinstance(doc[sec], dict):
            raise StudyError(label, sec, f"must be a table [{sec}], got {short(doc[sec])}")
    name, desc = _study_section(doc, label, default_name)
    limits = run_limits(doc, label, max_points)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        grid = parse_grid(doc, label, limits["max_points"])
    reemit(caught, label, text)               # at the user's line, not this one
    params, points, axes, ties = grid
    msettings, method_sweeps = method_with_sweeps(dict(doc.get("method", {})), label)
    check_method_range(msettings, points, axes, label)
    outputs, sweeps = parse_outputs(doc, label, grid, msettings["kind"], method_sweeps)
    return StudySpec(label=label, text=text, name=name, description=desc, params=params,
                     points=points, axes=axes, outputs=outputs, method=msettings,
                     run=run_options(doc, label, limits), sweeps=sweeps, ties=ties,
                     sha256=hashlib.sha256(text.encode("utf-8")).hexdigest())


def _study_section(doc, label, default_name):
    """``[study]``: ``(name, description)``."""
    st = doc.get("study", {})
    for k in st:
        if k not in STUDY_KEYS:
            raise StudyError(label, f"study.{k}", f"unknown key ({did_you_mean(k, STUDY_KEYS)}allowed: "
                             f"{', '.join(STUDY_KEYS)})")
    name = st.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise StudyError(label, "study.name", f"got {short(name)}; expected a non-empty string")
    n_chars, n_bytes = len(name.strip()), len(name.strip().encode("utf-8", "surrogateescape"))
    if n_chars > MAX_NAME_LEN or n_bytes > 2 * MAX_NAME_LEN:
        # the file-name limit is in bytes: say so where the bytes are what is too many
        got = (f"{n_bytes} bytes in UTF-8" if n_bytes > 2 * MAX_NAME_LEN
               else f"{n_chars} characters")
        raise StudyError(label, "study.name", f"{got}; at most {MAX_NAME_LEN} characters and "
                         f"{2 * MAX_NAME_LEN} bytes (the archive NAME.nc must fit the file-name limit)")
    desc = st.get("description", "")
    if not isinstance(desc, str):
        raise StudyError(label, "study.description", f"got {short(desc)}; expected a string")
    return name.strip(), desc
