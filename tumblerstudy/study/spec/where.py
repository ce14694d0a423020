"""Where a study-file warning points: the line of the key in the user's study file
(``warnings.warn_explicit`` with that file and line), or -- for a study built in Python
(a dict or :class:`~.python.Study`) -- the user's line that built it, never the parser."""

from __future__ import annotations

import os
import re
import sys
import warnings

#: (file, line, message) already shown: once each, like warnings' default action for a
#: source line (warnings' own registry is reset whenever the filters change)
_SHOWN: set = set()

_PKG = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def key_line(text: str, key: str):
    """The 1-based line of ``key`` (``grid.theta_z``, ``cases[2].theta_x``) in the TOML
    ``text``, else ``None``."""
    m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?\.(\w+)", key)
    if not m:
        return None
    sec, index, name = m.group(1), m.group(2), m.group(3)
    lines = text.splitlines()
    header = re.compile(r"\s*\[\[\s*%s\s*\]\]" % sec if index is not None else r"\s*\[\s*%s\s*\]" % sec)
    want = int(index or 0)
    seen = -1
    inside = False
    keyre = re.compile(r"\s*[\"']?%s[\"']?\s*=" % re.escape(name))
    for i, line in enumerate(lines, 1):
        if re.match(r"\s*\[", line):
            inside = bool(header.match(line)) and (seen := seen + 1) == want
            continue
        if inside and keyre.match(line):
            return i
    for i, line in enumerate(lines, 1):       # inline tables, a dict study's text, ...
        if re.search(r"(^|[\s{,])%s\s*=" % re.escape(name), line):
            return i
    return None


def _user_frame():
    """``(filename, lineno)`` of the innermost caller outside this package."""
    f = sys._getframe(1)
    while f is not None:
        fn = os.path.abspath(f.f_code.co_filename)
        if not fn.startswith(_PKG + os.sep):
            return f.f_code.co_filename, f.f_lineno
        f = f.f_back
    return "<study>", 1  # pragma: no cover


def reemit(caught, label: str, text: str):
    """Show the ``caught`` warnings again, each study-file warning (one with a ``key``)
    pointing at ``label``'s line of that key -- or, when ``label`` is no file, at the
    user's code -- and every other warning where it was raised."""
    is_file = os.path.isfile(label)
    for w in caught:
        key = getattr(w.message, "key", None)
        if key is None:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            continue
        if is_file:
            filename, lineno = label, key_line(text, key) or 1
        else:
            filename, lineno = _user_frame()
        seen = (filename, lineno, str(w.message))
        if seen in _SHOWN:
            continue
        _SHOWN.add(seen)
        warnings.warn_explicit(w.message, w.category, filename, lineno,
                               module=os.path.splitext(os.path.basename(filename))[0])
