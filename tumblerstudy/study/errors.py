"""The engine's errors: invalid study input (one line naming the file and the key) and
valid but suspicious input.  A module of its own so that every layer of the engine
(the study file, executors, the store) raises them without importing the parser."""

from __future__ import annotations

from ..validate import did_you_mean  # noqa: F401 - re-exported for the engine


class StudyWarning(UserWarning):
    """Valid but suspicious study input (e.g. an angle that looks like degrees)."""


class StudyError(ValueError):
    """Invalid study input; ``str()`` is the one-line message ``FILE: key: message``."""

    def __init__(self, file, key, message):
        self.file = file
        self.key = key
        self.message = message
        super().__init__(f"{file}: {key}: {message}" if key else f"{file}: {message}")


def short(v, n=60) -> str:
    """``repr(v)`` cut to ``n`` characters (for the offending value in a message)."""
    r = repr(v)
    return r if len(r) <= n else r[:n] + "..."


def clip(text, n=200) -> str:
    """``text`` on one line, cut to at most ``n`` characters at a word boundary (``...``
    marks the cut); a message is never cut mid-word."""
    one = " ".join(str(text).split())
    if len(one) <= n:
        return one
    cut = one[:n - 3]
    if " " in cut and not one[n - 3].isspace():
        cut = cut.rsplit(" ", 1)[0]
    return cut.rstrip(" ,;:") + "..."

