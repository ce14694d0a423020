"""Python-first studies: :class:`Study` (validated on construction) and a study given as
a dict, both turned into the equivalent study-file TOML (which the archive stores)."""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 with the tomli backport
    import tomli as tomllib

import numpy as np

from ..errors import StudyError
from .parser import spec_from_text
from .records import StudySpec

def _toml_key(k):
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v, err):
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return repr(f) if math.isfinite(f) else ("nan" if f != f else ("inf" if f > 0 else "-inf"))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x, lambda m, i=i: err(f"item {i}: {m}"))
                               for i, x in enumerate(v)) + "]"
    if isinstance(v, Mapping):
        items = []
        for k, x in v.items():
            if not isinstance(k, str):
                raise err(f"key {k!r} is not a string")
            items.append(f"{_toml_key(k)} = {_toml_value(x, err)}")
        return "{" + ", ".join(items) + "}"
    raise err(f"got {v!r} ({type(v).__name__}); expected a number, a string, a list or a table")


def dict_to_toml(doc: Mapping, label="<study dict>") -> str:
    """The TOML text of a study given as a dict (``{"grid": {...}, "outputs": {...}, ...}``).

    Raises :class:`StudyError` naming the key whose value TOML cannot hold."""
    if not isinstance(doc, Mapping):
        raise StudyError(label, None, f"got {type(doc).__name__}; expected a dict")
    top, tables = [], []
    for k, v in doc.items():
        if not isinstance(k, str):
            raise StudyError(label, repr(k), "section names must be strings")
        E = lambda m, k=k: StudyError(label, k, m)  # noqa: E731
        if isinstance(v, Mapping):
            body = []
            for kk, vv in v.items():
                if not isinstance(kk, str):
                    raise StudyError(label, f"{k}.{kk!r}", "keys must be strings")
                body.append(f"{_toml_key(kk)} = "
                            f"{_toml_value(vv, lambda m, kk=kk: StudyError(label, f'{k}.{kk}', m))}")
            tables.append(f"[{_toml_key(k)}]\n" + "\n".join(body))
        elif (isinstance(v, (list, tuple)) and v and all(isinstance(c, Mapping) for c in v)):
            for i, c in enumerate(v):
                body = [f"{_toml_key(kk)} = "
                        f"{_toml_value(vv, lambda m, kk=kk, i=i: StudyError(label, f'{k}[{i}].{kk}', m))}"
                        for kk, vv in c.items()]
                tables.append(f"[[{_toml_key(k)}]]\n" + "\n".join(body))
        else:
            top.append(f"{_toml_key(k)} = {_toml_value(v, E)}")
    return "\n".join(top + [""] + ["\n\n".join(tables)]).strip() + "\n"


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


