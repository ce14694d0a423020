"""Reading a study from any source: a study-file path, a :class:`~.python.Study`, a dict
shaped like the TOML document, or an already validated :class:`~.records.StudySpec`."""

from __future__ import annotations

import os
from collections.abc import Mapping

from ..errors import StudyError
from .parser import spec_from_text
from .python import Study, spec_from_dict
from .records import StudySpec

#: Largest study file read (bytes).
MAX_STUDY_BYTES = 1 << 20


def load_spec(source, *, max_points=None, label=None) -> StudySpec:
    """Read and validate a study: a path (``str``/``PathLike``) to a TOML file, a
    :class:`Study`, a plain ``dict`` shaped like the TOML document, or a :class:`StudySpec`."""
    if isinstance(source, StudySpec):
        return source
    if isinstance(source, Study):
        if max_points is None:
            return source.spec
        return spec_from_text(source.toml, label or source.spec.label, max_points=max_points)
    if isinstance(source, Mapping):
        return spec_from_dict(source, label or "<study dict>", max_points=max_points)
    if not isinstance(source, (str, bytes, os.PathLike)):
        raise StudyError(label or "<study>", None, f"got {type(source).__name__}; expected a study "
                         "file path, a tumblerstudy.Study or a dict shaped like a study file")
    path = os.fsdecode(source)
    label = label or path
    if os.path.isdir(path):
        raise StudyError(label, None, "is a directory; expected a study file (TOML)")
    if os.path.exists(path) and not os.path.isfile(path):
        raise StudyError(label, None, "is not a regular file; expected a study file (TOML)")
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_STUDY_BYTES + 1)
    except OSError as exc:
        raise StudyError(label, None, f"cannot read study file ({exc.strerror or exc})") from None
    if len(raw) > MAX_STUDY_BYTES:
        raise StudyError(label, None, f"study file larger than {MAX_STUDY_BYTES // 1024} KiB")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise StudyError(label, None, "study file is not UTF-8 text") from None
    return spec_from_text(text, label, max_points=max_points,
                          default_name=os.path.splitext(os.path.basename(path))[0])


