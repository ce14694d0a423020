"""Study files: TOML parsing and validation into a :class:`StudySpec`.

Every error is a :class:`StudyError` whose text is one line
``FILE: key: message (allowed range or offending value)``; nothing is computed or
written before the whole file validates.  The keys are documented in
``studies/README.md``.
"""

from __future__ import annotations

import ast
import hashlib
import json
import math
import operator
import os
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 with the tomli backport
    import tomli as tomllib

import numpy as np

from ..protocol import PARAMETERS, RBAR_RULE, THETA_MAX, rbar_message, rbar_violation
from ..scenes.base import METHODS, PARAMS, KnobError, Output, get_output, available_outputs

#: Default upper limit on the number of grid points (``[run] max_points`` overrides it).
DEFAULT_MAX_POINTS = 100_000

SECTIONS = ("study", "grid", "cases", "outputs", "method", "run")
STUDY_KEYS = ("name", "description")
RUN_KEYS = ("max_points", "chunk_size", "executor", "max_task_seconds", "max_memory_gb",
            "compression")
MAX_EXPR_LEN = 200
#: Longest ``[study] name`` (the archive ``NAME.nc`` and its part and temporary files
#: must stay within the 255-byte file-name limit of common filesystems).
MAX_NAME_LEN = 100
#: Default limit on the estimated time of the smallest task (one grid point), seconds;
#: ``[run] max_task_seconds`` overrides it.
DEFAULT_MAX_TASK_SECONDS = 3600.0
#: The memory limit of one task is a worker's share of this machine's memory unless
#: ``[run] max_memory_gb`` (GiB) sets it (e.g. for a cluster of bigger workers); both
#: limits are checked by :func:`tumblerstudy.study.plan.check_budget`.


class StudyWarning(UserWarning):
    """Valid but suspicious study input (e.g. an angle that looks like degrees)."""


class StudyError(ValueError):
    """Invalid study input; ``str()`` is the one-line message ``FILE: key: message``."""

    def __init__(self, file, key, message):
        self.file = file
        self.key = key
        self.message = message
        super().__init__(f"{file}: {key}: {message}" if key else f"{file}: {message}")


# --------------------------------------------------------------------------- expressions

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNOPS = {ast.UAdd: operator.pos, ast.USub: operator.neg}
_NAMES = {"pi": math.pi}


def parse_expr(text: str) -> float:
    """Value of an arithmetic expression in numbers and ``pi`` (``"5*pi/12"``), without eval.

    Allowed: decimal numbers, ``pi``, ``+ - * / **``, unary ``+ -`` and parentheses.
    Raises ``ValueError`` with a short reason otherwise.
    """
    if len(text) > MAX_EXPR_LEN:
        raise ValueError(f"expression longer than {MAX_EXPR_LEN} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        raise ValueError(f"{text!r} is not an expression in numbers and pi") from None

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id in _NAMES:
            return _NAMES[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            a, b = ev(node.left), ev(node.right)
            if isinstance(node.op, ast.Pow) and abs(b) > 64:
                raise ValueError("exponent too large")
            return _BINOPS[type(node.op)](a, b)
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNOPS:
            return _UNOPS[type(node.op)](ev(node.operand))
        if isinstance(node, ast.Name):
            raise ValueError(f"unknown name {node.id!r} in {text!r} (only pi is allowed)")
        raise ValueError(f"{text!r} is not an expression in numbers and pi")

    try:
        v = float(ev(tree))
    except ZeroDivisionError:
        raise ValueError(f"division by zero in {text!r}") from None
    except (OverflowError, TypeError):
        raise ValueError(f"{text!r} does not evaluate to a finite number") from None
    if not math.isfinite(v):
        raise ValueError(f"{text!r} does not evaluate to a finite number")
    return v


def _scalar(value, err):
    """A number or an expression string -> float; ``err(msg)`` builds the StudyError."""
    if isinstance(value, (bool, np.bool_)):
        raise err(f"got {value!r}; expected a number or an expression such as \"5*pi/12\"")
    if isinstance(value, (int, float, np.integer, np.floating)):
        try:
            v = float(value)
        except OverflowError:
            raise err(f"got an integer of {len(str(abs(int(value))))} digits; expected a finite "
                      "number (at most ~1.8e308)") from None
        if not math.isfinite(v):
            raise err(f"got {value!r}; expected a finite number")
        return v + 0.0  # -0.0 -> 0.0: one value, one grid point
    if isinstance(value, str):
        try:
            return parse_expr(value) + 0.0
        except ValueError as exc:
            raise err(str(exc)) from None
    raise err(f"got {value!r}; expected a number or an expression such as \"5*pi/12\"")


def parse_values(value, err, max_num=DEFAULT_MAX_POINTS) -> np.ndarray:
    """One ``[grid]`` entry -> sorted 1-D float array (number, list, {start, stop, num}, string).

    A range with ``num > max_num`` is refused before anything is allocated.
    """
    if isinstance(value, list):
        if not value:
            raise err("empty list (give at least one value)")
        vals = []
        for i, item in enumerate(value):
            if isinstance(item, (list, dict)):
                raise err(f"item {i} is {item!r}; list items must be numbers or expressions")
            vals.append(_scalar(item, lambda m, i=i: err(f"item {i}: {m}")))
    elif isinstance(value, dict):
        unknown = sorted(set(value) - {"start", "stop", "num"})
        if unknown:
            raise err(f"unknown key {unknown[0]!r} in range (allowed: start, stop, num)")
        missing = [k for k in ("start", "stop", "num") if k not in value]
        if missing:
            raise err(f"range is missing {missing[0]!r} (give start, stop, num)")
        num = value["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise err(f"num = {num!r}; num must be an integer >= 1")
        if num > max_num:
            raise err(f"num = {num} exceeds the maximum of {max_num} points "
                      "(run.max_points or --max-points)")
        start = _scalar(value["start"], lambda m: err(f"start: {m}"))
        stop = _scalar(value["stop"], lambda m: err(f"stop: {m}"))
        if num == 1 and start != stop:
            raise err("num = 1 needs start == stop (use a single value instead)")
        vals = list(np.linspace(start, stop, num))
    else:
        vals = [_scalar(value, err)]
    arr = np.asarray(vals, dtype=np.float64)
    uniq, counts = np.unique(arr, return_counts=True)
    if (counts > 1).any():
        raise err(f"duplicate value {float(uniq[counts > 1][0])!r} (each value must appear once)")
    return uniq


def check_param(name, values, err):
    """Range check of one parameter's values against the registry
    (:data:`tumblerstudy.protocol.PARAMETERS`; rbar against the layer depths: :func:`_check_rbar`)."""
    par = PARAMETERS[name]
    bad = par.bad(np.asarray(values, dtype=float).ravel())
    if bad is not None:
        rng = f"allowed range {RBAR_RULE if name == 'rbar' else par.allowed()}"
        raise err(f"{bad!r} is out of range ({rng})")


# --------------------------------------------------------------------------- the spec


@dataclass
class StudySpec:
    """A validated study.

    ``points`` maps each parameter the study names to a 1-D array over all grid
    points (for a product grid, the C-order flattening of the product of ``axes``
    in the canonical order :data:`PARAMS`).  ``axes`` is ``None`` for ``[[cases]]``.
    """

    label: str
    text: str
    name: str
    description: str
    params: tuple
    points: dict
    axes: dict | None
    outputs: dict
    method: dict
    max_points: int
    chunk_size: int | None
    sha256: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def n_points(self) -> int:
        if isinstance(self.points, ProductPoints):
            return len(self.points)
        return int(len(next(iter(self.points.values())))) if self.points else 1

    @property
    def is_product(self) -> bool:
        return self.axes is not None

    def shape(self):
        return tuple(len(v) for v in self.axes.values()) if self.is_product else (self.n_points,)

    def output(self, name) -> Output:
        return get_output(name)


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


#: Largest study file read (bytes).
MAX_STUDY_BYTES = 1 << 20


# --------------------------------------------------------------------------- Python-first studies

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


def _degree_like(raw):
    """The first plain number in a raw grid/case value that looks like degrees: a whole
    number in (2*pi, 720] (``theta_z = 180``); expressions (``"pi"``) never warn."""
    if isinstance(raw, bool):
        return None
    if isinstance(raw, (int, float)):
        f = float(raw)
        return raw if (math.isfinite(f) and 2 * math.pi < f <= 720 and f.is_integer()) else None
    if isinstance(raw, list):
        for x in raw:
            d = _degree_like(x)
            if d is not None:
                return d
    if isinstance(raw, dict):
        for k in ("start", "stop"):
            d = _degree_like(raw.get(k))
            if d is not None:
                return d
    return None


def _warn_degrees(label, key, raw):
    try:
        d = _degree_like(raw)
    except (OverflowError, ValueError):
        return
    if d is not None:
        warnings.warn(StudyWarning(
            f"{label}: {key}: {d!r} is read as radians (it looks like degrees); for {d:g} degrees "
            f"write \"{d / 180:g}*pi\""), stacklevel=3)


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
                         + " ".join(str(exc).split())[:120] + ")") from None
    return _from_doc(doc, text, label, max_points, default_name)


def _from_doc(doc, text, label, max_points, default_name) -> StudySpec:
    def E(key):
        return lambda msg: StudyError(label, key, msg)

    for sec in doc:
        if sec not in SECTIONS:
            raise StudyError(label, sec, f"unknown section or key (allowed sections: {', '.join(SECTIONS)})")
    for sec in ("study", "grid", "outputs", "method", "run"):
        if sec in doc and not isinstance(doc[sec], dict):
            raise StudyError(label, sec, f"must be a table [{sec}], got {_short(doc[sec])}")

    # [study]
    st = doc.get("study", {})
    for k in st:
        if k not in STUDY_KEYS:
            raise StudyError(label, f"study.{k}", f"unknown key (allowed: {', '.join(STUDY_KEYS)})")
    name = st.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise StudyError(label, "study.name", f"got {_short(name)}; expected a non-empty string")
    if len(name.strip()) > MAX_NAME_LEN or len(name.strip().encode("utf-8")) > 2 * MAX_NAME_LEN:
        raise StudyError(label, "study.name", f"{len(name.strip())} characters; at most {MAX_NAME_LEN} "
                         "(the archive NAME.nc must fit the file-name limit)")
    desc = st.get("description", "")
    if not isinstance(desc, str):
        raise StudyError(label, "study.description", f"got {_short(desc)}; expected a string")

    # [run]
    run = doc.get("run", {})
    for k in run:
        if k not in RUN_KEYS:
            raise StudyError(label, f"run.{k}", f"unknown key (allowed: {', '.join(RUN_KEYS)})")
    mp = run.get("max_points", DEFAULT_MAX_POINTS)
    if isinstance(mp, bool) or not isinstance(mp, int) or mp < 1:
        raise StudyError(label, "run.max_points", f"got {_short(mp)}; expected an integer >= 1")
    if max_points is not None:
        if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 1:
            raise StudyError(label, "--max-points", f"got {max_points!r}; expected an integer >= 1")
        mp = int(max_points)
    cs = run.get("chunk_size")
    if cs is not None and (isinstance(cs, bool) or not isinstance(cs, int) or cs < 1):
        raise StudyError(label, "run.chunk_size", f"got {_short(cs)}; expected an integer >= 1")
    max_task_s = _positive(run, "max_task_seconds", DEFAULT_MAX_TASK_SECONDS, label)
    max_mem_gb = _positive(run, "max_memory_gb", None, label) if "max_memory_gb" in run else None

    # [grid] and [[cases]]
    grid = doc.get("grid", {})
    for k in grid:
        if k not in PARAMS:
            raise StudyError(label, f"grid.{k}", f"unknown key (allowed: {', '.join(PARAMS)})")
    ties = grid_ties(grid, label, "cases" in doc)
    axes = {p: parse_values(grid[p], E(f"grid.{p}"), mp) for p in PARAMS if p in grid and p not in ties}
    for p, v in axes.items():
        check_param(p, v, E(f"grid.{p}"))
        if p.startswith("theta"):
            _warn_degrees(label, f"grid.{p}", grid[p])
    for p, lead in ties.items():
        check_param(p, axes[lead], E(f"grid.{p}"))      # the leader's values must suit p too
    if "cases" in doc:
        points, axes_out = _cases(doc["cases"], axes, label, E)
    else:
        if not axes:
            raise StudyError(label, "grid", "no parameters given (give [grid] values or [[cases]])")
        params = tuple(p for p in PARAMS if p in axes)
        n = math.prod(len(axes[p]) for p in params)
        if n > mp:
            raise StudyError(label, "grid", f"{n} grid points exceed the maximum of {mp} "
                             "(run.max_points or --max-points)")
        points = ProductPoints({p: axes[p] for p in params}, ties)  # columns built only on access
        axes_out = {p: axes[p] for p in params}
    params = tuple(p for p in PARAMS if p in points)
    npts = len(points) if isinstance(points, ProductPoints) else len(next(iter(points.values())))
    if npts > mp:
        raise StudyError(label, "cases", f"{npts} cases exceed the maximum of {mp} "
                         "(run.max_points or --max-points)")
    _check_rbar(points, axes_out is not None or "rbar" in grid, label)

    # [method]
    msettings, method_sweeps = method_with_sweeps(dict(doc.get("method", {})), label)
    kind = msettings["kind"]

    # [outputs]
    _load_plugins()
    outs = doc.get("outputs")
    if not outs:
        raise StudyError(label, "outputs", "no outputs requested (available: "
                         f"{', '.join(available_outputs())})")
    outputs = {}
    knob_sweeps = {}
    for oname, knobs in outs.items():
        try:
            out = get_output(oname)
        except KeyError:
            raise StudyError(label, f"outputs.{oname}",
                             f"unknown output (available: {', '.join(available_outputs())}; "
                             "an output of your own: --plugin MODULE, see docs/plugins.md)") from None
        if not isinstance(knobs, dict):
            raise StudyError(label, f"outputs.{oname}", f"got {_short(knobs)}; expected a table of "
                             "knobs, e.g. {}")
        try:
            knobs, knob_sweeps[oname] = knob_sweeps_of(out, knobs, label)
            outputs[oname] = out.validate_knobs(knobs)
        except KnobError as exc:
            raise StudyError(label, f"outputs.{oname}.{exc.key}", str(exc)) from None
        except (OverflowError, TypeError, ValueError) as exc:
            raise StudyError(label, f"outputs.{oname}", "invalid knob value ("
                             + " ".join(str(exc).split())[:120] + ")") from None
        missing = [p for p in out.depends_on if p not in params]
        if missing:
            where = "cases" if axes_out is None else f"grid.{missing[0]}"
            raise StudyError(label, where, f"{missing[0]} is missing; output {oname} depends on it")
        if kind not in out.methods:
            raise StudyError(label, "method.kind", f"output {oname} supports only "
                             f"{', '.join(repr(m) for m in out.methods)}, got {kind!r}")

    shell = [o for o, k in outputs.items()
             if get_output(o).needs_bulk_shell is not None and get_output(o).needs_bulk_shell(k)]
    if shell:
        _check_rbar(points, axes_out is not None or "rbar" in grid, label, strict_for=shell)

    # outputs share one archive: an extra dimension (e.g. ``tracer``) must have one size
    sizes = {}
    for oname, knobs in outputs.items():
        for dim, size in get_output(oname).extra_dims(knobs).items():
            if dim in sizes and sizes[dim][1] != size:
                other, osize = sizes[dim]
                raise StudyError(label, f"outputs.{oname}",
                                 f"dimension {dim!r} has size {size} here but {osize} in "
                                 f"outputs.{other}; outputs in one study must agree on it")
            sizes.setdefault(dim, (oname, size))

    extra = sweep_extra(knob_sweeps, method_sweeps, outputs, label)
    extra["executor"] = run_executor(run, label)
    extra["compression"] = run_compression(run, label)
    extra.update(max_task_seconds=max_task_s, max_memory_gb=max_mem_gb, ties=dict(ties))
    return StudySpec(label=label, text=text, name=name.strip(), description=desc, params=params,
                     points=points, axes=axes_out, outputs=outputs, method=msettings,
                     max_points=mp, chunk_size=cs,
                     sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(), extra=extra)


def _short(v, n=60):
    r = repr(v)
    return r if len(r) <= n else r[:n] + "..."


def _positive(run, key, default, label):
    v = run.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise StudyError(label, f"run.{key}", f"got {_short(v)}; expected a positive number")
    try:
        f = float(v)
    except OverflowError:
        raise StudyError(label, f"run.{key}", "number too large; expected a positive finite number") from None
    if not (math.isfinite(f) and f > 0):
        raise StudyError(label, f"run.{key}", f"got {_short(v)}; expected a positive finite number")
    return f


def _load_plugins():
    from .plugins import load_entry_points

    load_entry_points()


def _integrator_registry():
    try:
        from ..model import integrators
    except ImportError:  # pragma: no cover
        return None
    return integrators


def method_kinds() -> list:
    """``[method] kind`` values: the scenes' :data:`METHODS` plus the integrator registry's."""
    kinds = list(METHODS)
    reg = _integrator_registry()
    if reg is not None:
        kinds += [k for k in reg.available_methods() if k not in kinds]
    return kinds


def _method(method, label):
    kind = method.pop("kind", "exact")
    kinds = method_kinds()
    if not isinstance(kind, str) or kind not in kinds:
        raise StudyError(label, "method.kind", f"unknown method {kind!r} (allowed: {', '.join(kinds)})")
    out = {"kind": kind}
    reg = _integrator_registry()
    if kind in METHODS and METHODS[kind]:
        knobs = {k.name: k for k in METHODS[kind]}
        defaults = {k: kn.default for k, kn in knobs.items()}
        check = lambda k, v: knobs[k].validate(v)  # noqa: E731
    elif reg is not None and kind in reg.available_methods():
        defaults = reg.method_settings(kind)
        check = lambda k, v: reg.get_method(kind, **{k: v}).settings[k]  # noqa: E731
    else:
        defaults, check = {}, None
    for k, v in method.items():
        if k not in defaults:
            allowed = ", ".join(["kind", *defaults])
            raise StudyError(label, f"method.{k}", f"unknown setting for kind {kind!r} (allowed: {allowed})")
        d = defaults[k]
        if isinstance(v, bool) and not isinstance(d, bool):
            raise StudyError(label, f"method.{k}", f"got {v!r}; expected "
                             f"{'a number' if isinstance(d, (int, float)) else 'a ' + type(d).__name__}")
        if isinstance(d, (int, float)) and not isinstance(d, bool) and isinstance(v, (list, dict)):
            raise StudyError(label, f"method.{k}", f"got {_short(v)}; expected a number")
        try:
            out[k] = check(k, v)
        except (ValueError, TypeError, OverflowError) as exc:
            raise StudyError(label, f"method.{k}", " ".join(str(exc).split())[:200]) from None
    for k, d in defaults.items():
        out.setdefault(k, d)
    return out


def _cases(cases, shared, label, E):
    if not isinstance(cases, list) or not cases or not all(isinstance(c, dict) for c in cases):
        raise StudyError(label, "cases", "expected one or more [[cases]] tables")
    for p, v in shared.items():
        if len(v) != 1:
            raise StudyError(label, f"grid.{p}", "only single values may be combined with [[cases]] "
                             f"(got {len(v)} values)")
    keys = None
    rows = []
    for i, case in enumerate(cases):
        if not case:
            raise StudyError(label, f"cases[{i}]", f"empty case (give parameters: {', '.join(PARAMS)})")
        for k in case:
            if k not in PARAMS:
                raise StudyError(label, f"cases[{i}].{k}", f"unknown key (allowed: {', '.join(PARAMS)})")
            if k in shared:
                raise StudyError(label, f"cases[{i}].{k}", f"{k} is also given in [grid]")
        if keys is None:
            keys = set(case)
        elif set(case) != keys:
            diff = sorted(keys ^ set(case))[0]
            raise StudyError(label, f"cases[{i}].{diff}",
                             "every case must give the same parameters as cases[0]")
        row = {}
        for k, v in case.items():
            row[k] = _scalar(v, E(f"cases[{i}].{k}"))
            check_param(k, [row[k]], E(f"cases[{i}].{k}"))
            if k.startswith("theta"):
                _warn_degrees(label, f"cases[{i}].{k}", v)
        rows.append(row)
    params = [p for p in PARAMS if p in keys or p in shared]
    points = {p: np.array([r[p] if p in r else shared[p][0] for r in rows], dtype=float) for p in params}
    stacked = np.column_stack([points[p] for p in params])
    seen = {}
    for i, row in enumerate(map(bytes, stacked)):
        if row in seen:
            raise StudyError(label, f"cases[{i}]", f"duplicates cases[{seen[row]}] (each case must appear once)")
        seen[row] = i
    return points, None


def _check_rbar(points, in_grid, label, strict_for=None):
    """The R-bar rule (:data:`tumblerstudy.protocol.RBAR_RULE`), strict when an output in
    ``strict_for`` seeds tracers on the bulk part of the shell."""
    if "rbar" not in points or not any(p in points for p in ("eps_z", "eps_x")):
        return
    if isinstance(points, ProductPoints):
        points = points.rbar_check_columns()
    ez = points.get("eps_z", points.get("eps_x"))
    ex = points.get("eps_x", points.get("eps_z"))
    strict = bool(strict_for)
    j = rbar_violation(points["rbar"], ez, ex, strict=strict)
    if j is not None:
        key = "grid.rbar" if in_grid else f"cases[{j}].rbar"
        raise StudyError(label, key, rbar_message(points["rbar"][j], ez[j], ex[j], strict,
                                                  " and ".join(strict_for or ())))


def canonical(obj):
    """JSON-ready form used in fingerprints and attributes (floats kept exact via repr)."""
    if isinstance(obj, dict):
        return {str(k): canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, (list, tuple)):
        return [canonical(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


# --------------------------------------------------------------------------- product points (engine)

class ProductPoints(dict):
    """``StudySpec.points`` of a product grid without materialising it: the column of a
    parameter over all grid points (C order of ``axes``) is built when it is read, and
    not kept.  ``len()`` is the number of grid points.  The engine itself never reads
    the columns of a product grid (it decodes points from their flat index), so a
    10^7-point grid costs only its axes."""

    def __init__(self, axes: dict, ties: dict | None = None):
        super().__init__()
        self._axes = {p: np.asarray(v, dtype=np.float64) for p, v in axes.items()}
        self._ties = {f: lead for f, lead in (ties or {}).items() if lead in self._axes}
        self._shape = tuple(len(v) for v in self._axes.values())
        for p in PARAMS:
            if p in self._axes or p in self._ties:
                dict.__setitem__(self, p, None)

    def __len__(self):
        return int(math.prod(self._shape))

    def __bool__(self):
        return bool(self._axes)

    def _column(self, p):
        p = self._ties.get(p, p)         # a tied parameter reads its leader's column
        names = list(self._axes)
        k = names.index(p)
        shape = [1] * len(names)
        shape[k] = self._shape[k]
        return np.broadcast_to(self._axes[p].reshape(shape), self._shape).ravel()

    def __getitem__(self, p):
        if not dict.__contains__(self, p):
            raise KeyError(p)
        return self._column(p)

    def get(self, p, default=None):
        return self[p] if dict.__contains__(self, p) else default

    def values(self):
        return [self._column(p) for p in dict.keys(self)]

    def items(self):
        return [(p, self._column(p)) for p in dict.keys(self)]

    def rbar_check_columns(self):
        """Columns over the sub-grid of (eps_z, eps_x, rbar) only: the rbar check needs no more."""
        keep = [p for p in ("eps_z", "eps_x", "rbar") if p in self._axes]
        keep += [lead for f, lead in self._ties.items() if f in ("eps_z", "eps_x", "rbar")
                 and lead not in keep]
        return dict(ProductPoints({p: self._axes[p] for p in PARAMS if p in keep}, self._ties).items())


def grid_ties(grid, label, with_cases=False) -> dict:
    """``{follower: leader}`` of the ``[grid]`` ties: ``eps_x = "eps_z"`` makes eps_x take
    eps_z's value at every grid point (no dimension of its own; see studies/README.md)."""
    ties = {p: v for p, v in grid.items() if isinstance(v, str) and v.strip() in PARAMS}
    for p, v in ties.items():
        lead = v.strip()
        key = f"grid.{p}"
        if with_cases:
            raise StudyError(label, key, f"a tie ({p} = {v!r}) needs a product [grid]; with [[cases]] "
                             f"give {p} in every case")
        if lead == p:
            raise StudyError(label, key, f"{p} cannot follow itself; give values or another parameter")
        if lead not in grid:
            raise StudyError(label, key, f"{p} follows {lead}, which is not in [grid]; give {lead} values")
        if lead in ties:
            raise StudyError(label, key, f"{p} follows {lead}, which itself follows "
                             f"{ties[lead].strip()}; tie both to {ties[lead].strip()}")
    return {p: v.strip() for p, v in ties.items()}


def tied_dims(deps, ties) -> tuple:
    """Grid dimensions of parameters ``deps``: a tied parameter lies along its leader's."""
    got = {ties.get(p, p) for p in deps}
    return tuple(p for p in PARAMS if p in got)


# --------------------------------------------------------------------------- sweeps (engine)
# A knob or [method] setting given as a list is a sweep dimension (see study/plan.py).

EXECUTOR_CHOICES = ("auto", "threads", "cluster", "inline")


def run_executor(run, label):
    """``[run] executor``: how the study runs (``auto`` lets the plan decide)."""
    ex = run.get("executor", "auto")
    if ex not in EXECUTOR_CHOICES:
        raise StudyError(label, "run.executor", f"got {ex!r}; allowed: {', '.join(EXECUTOR_CHOICES)}")
    return ex


#: ``[run] compression``: ``"fast"`` (default) compresses the integer and flag variables
#: (zlib level 1 + shuffle) and stores floating-point data uncompressed; ``"zlib"`` also
#: compresses floating-point records of at least ``archive.ZLIB_MIN_RECORD`` values per
#: point (on a Poincare study: 0.67x the archive of ``"fast"`` for 3.1x the client's CPU,
#: ``benchmarks/bench_study_scale.py compression``); ``"none"`` compresses nothing.
COMPRESSION_CHOICES = ("fast", "zlib", "none")


def run_compression(run, label):
    """``[run] compression``: how the archive's variables are compressed."""
    c = run.get("compression", "fast")
    if c not in COMPRESSION_CHOICES:
        raise StudyError(label, "run.compression",
                         f"got {_short(c)}; allowed: {', '.join(COMPRESSION_CHOICES)}")
    return c


def _sweep_values(values, key, label, validate):
    if not values:
        raise StudyError(label, key, "empty list (give at least one value to sweep)")
    out = []
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise StudyError(label, key, f"item {i} is {v!r}; a swept value must be a number")
        out.append(validate(v, f"{key}[{i}]"))
    if len(set(out)) != len(out):
        raise StudyError(label, key, "duplicate value in the sweep (each value must appear once)")
    return sorted(out)


def knob_sweeps_of(out: Output, knobs: dict, label):
    """Split list-valued knobs (except list-typed knobs such as ``points``) off ``knobs``.

    Returns ``(knobs with the first swept value, {knob: sorted values})``.  A swept knob
    may not change the size of an extra dimension (the archive has one size per dim).
    """
    if not isinstance(knobs, dict):
        return knobs, {}
    listy = {k.name for k in out.knobs if isinstance(k.default, (list, tuple))}
    sweeps = {}
    base = dict(knobs)
    for k, v in knobs.items():
        if isinstance(v, list) and k not in listy:
            def check(x, key, k=k):
                try:
                    return out.validate_knobs({**{a: b for a, b in base.items() if a not in sweeps
                                                   and a != k}, k: x})[k]
                except KnobError as exc:
                    raise StudyError(label, f"outputs.{out.name}.{key}", str(exc)) from None
            sweeps[k] = _sweep_values(v, f"outputs.{out.name}.{k}", label, check)
    for k, vals in sweeps.items():
        base[k] = vals[0]
    for k, vals in sweeps.items():
        sizes = set()
        for x in vals:
            try:
                kn = out.validate_knobs({**base, k: x})
            except KnobError as exc:
                raise StudyError(label, f"outputs.{out.name}.{exc.key or k}", str(exc)) from None
            sizes.add(tuple(sorted(out.extra_dims(kn).items())))
        if len(sizes) > 1:
            raise StudyError(label, f"outputs.{out.name}.{k}", "this knob sets the size of a "
                             "dimension of the output's variables and cannot be swept (run one "
                             "study per value)")
    return base, sweeps


def method_with_sweeps(method: dict, label):
    """``_method`` with list-valued settings as sweeps: ``(settings, {setting: values})``."""
    raw = dict(method)
    sweeps = {k: v for k, v in raw.items() if isinstance(v, list) and k != "kind"}
    base_raw = {k: (v[0] if k in sweeps and v else v) for k, v in raw.items()}
    settings = _method(dict(base_raw), label)
    out = {}
    for k, vals in sweeps.items():
        def check(x, key, k=k):
            return _method({**base_raw, k: x}, label)[k]
        out[k] = _sweep_values(vals, f"method.{k}", label, check)
        settings[k] = out[k][0]
    return settings, out


def sweep_extra(knob_sweeps: dict, method_sweeps: dict, outputs: dict, label) -> dict:
    """``StudySpec.extra`` entries of the sweeps; a dim name must mean one thing."""
    seen = {}
    for oname, sw in knob_sweeps.items():
        for k, vals in sw.items():
            if k in PARAMS:
                raise StudyError(label, f"outputs.{oname}.{k}", "a swept knob may not be named "
                                 "like a grid parameter")
            if k in seen and seen[k][1] != vals:
                raise StudyError(label, f"outputs.{oname}.{k}", f"swept with other values in "
                                 f"{seen[k][0]}; give the same list or sweep one output only")
            seen[k] = (f"outputs.{oname}", vals)
    for k, vals in method_sweeps.items():
        if k in seen:
            raise StudyError(label, f"method.{k}", f"also swept as a knob in {seen[k][0]}")
        readers = [o for o in outputs if k in get_output(o).method_keys]
        if not readers:
            raise StudyError(label, f"method.{k}", "swept, but no requested output reads this setting")
    return {"knob_sweeps": {o: sw for o, sw in knob_sweeps.items() if sw},
            "method_sweeps": dict(method_sweeps)}


__all__ = ["StudyError", "StudyWarning", "StudySpec", "Study", "load_spec", "spec_from_text",
           "spec_from_dict", "dict_to_toml", "parse_expr", "parse_values", "DEFAULT_MAX_POINTS",
           "THETA_MAX", "MAX_NAME_LEN", "canonical"]
