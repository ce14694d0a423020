"""Python-first studies: :class:`Study` (validated on construction) and a study given as
a dict, both turned into the equivalent study-file TOML (which the archive stores)."""

from __future__ import annotations

import os
from collections.abc import Mapping

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 with the tomli backport
    import tomli as tomllib

import numpy as np
import tomli_w

from ..errors import StudyError
from .parser import spec_from_text
from .records import StudySpec

def _plain(v, err):
    """``v`` as the plain Python values TOML holds (numpy scalars and arrays unwrapped);
    ``err(message)`` builds the error naming the key of a value TOML cannot hold."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, str):
        return v
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return [_plain(x, lambda m, i=i: err(f"item {i}: {m}")) for i, x in enumerate(v)]
    if isinstance(v, Mapping):
        out = {}
        for k, x in v.items():
            if not isinstance(k, str):
                raise err(f"key {k!r} is not a string")
            out[k] = _plain(x, err)
        return out
    raise err(f"got {v!r} ({type(v).__name__}); expected a number, a string, a list or a table")


def dict_to_toml(doc: Mapping, label="<study dict>") -> str:
    """The TOML text of a study given as a dict (``{"grid": {...}, "outputs": {...}, ...}``),
    written by tomli-w.

    Raises :class:`StudyError` naming the key whose value TOML cannot hold."""
    if not isinstance(doc, Mapping):
        raise StudyError(label, None, f"got {type(doc).__name__}; expected a dict")
    plain = {}
    for k, v in doc.items():
        if not isinstance(k, str):
            raise StudyError(label, repr(k), "section names must be strings")
        if isinstance(v, Mapping):
            sec = {}
            for kk, vv in v.items():
                if not isinstance(kk, str):
                    raise StudyError(label, f"{k}.{kk!r}", "keys must be strings")
                sec[kk] = _plain(vv, lambda m, kk=kk: StudyError(label, f"{k}.{kk}", m))
            plain[k] = sec
        elif isinstance(v, (list, tuple)) and v and all(isinstance(c, Mapping) for c in v):
            rows = []
            for i, c in enumerate(v):
                row = {}
                for kk, vv in c.items():
                    if not isinstance(kk, str):
                        raise StudyError(label, f"{k}[{i}].{kk!r}", "keys must be strings")
                    row[kk] = _plain(vv, lambda m, kk=kk, i=i: StudyError(label, f"{k}[{i}].{kk}", m))
                rows.append(row)
            plain[k] = rows
        else:
            plain[k] = _plain(v, lambda m, k=k: StudyError(label, k, m))
    # top-level keys first: TOML puts a bare key after a table into that table
    ordered = {k: v for k, v in plain.items() if not _is_table(v)}
    ordered.update((k, v) for k, v in plain.items() if _is_table(v))
    return tomli_w.dumps(ordered)


def _is_table(v) -> bool:
    return isinstance(v, dict) or (isinstance(v, list) and bool(v) and all(isinstance(c, dict) for c in v))


def spec_from_dict(doc: Mapping, label: str = "<study dict>", *, max_points=None,
                   default_name="study") -> StudySpec:
    """Validate a study given as a dict shaped like the TOML document; same rules and
    the same one-line :class:`StudyError` messages as a study file."""
    return spec_from_text(dict_to_toml(doc, label), label, max_points=max_points,
                          default_name=default_name)


class Study:
    """A study built in Python; validated on construction (same rules as a study file).

    >>> s = Study("demo", grid={"eps_z": 0.15, "eps_x": 0.15, "theta_z": "pi",
    ...                         "theta_x": "pi/2", "rbar": [0.6, 0.8]},
    ...           outputs={"escape_rate": {"tracers": 4, "periods": 5}})
    >>> s.spec.n_points
    2

    ``grid``, ``cases``, ``outputs``, ``method`` and ``run`` take what the study-file
    tables of the same names take (``studies/README.md``).  :attr:`toml` is the
    equivalent study-file text (stored in the archive), :meth:`write` saves it, and
    :func:`tumblerstudy.run_study` accepts a ``Study`` (or the dict itself).
    """

    def __init__(self, name: str = "study", *, grid=None, cases=None, outputs=None, method=None,
                 run=None, description=None):
        doc = {"study": {"name": name}}
        if description is not None:
            doc["study"]["description"] = description
        for key, val in (("grid", grid), ("outputs", outputs), ("method", method), ("run", run)):
            if val is not None:
                doc[key] = val
        if cases is not None:
            doc["cases"] = list(cases)
        label = f"Study({name!r})" if isinstance(name, str) and len(name) <= 60 else "Study(...)"
        self.doc = doc
        self.toml = dict_to_toml(doc, label)
        self.spec = spec_from_text(self.toml, label)

    @property
    def name(self):
        return self.spec.name

    def to_dict(self) -> dict:
        return tomllib.loads(self.toml)

    def write(self, path):
        """Write the study as a TOML file (refuses to replace an existing file)."""
        with open(os.fspath(path), "x", encoding="utf-8") as fh:
            fh.write(self.toml)
        return os.fspath(path)

    def __repr__(self):
        return f"Study({self.spec.name!r}, {self.spec.n_points} points, outputs={list(self.spec.outputs)})"


