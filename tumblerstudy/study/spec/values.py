"""Values of a study file: arithmetic expressions in ``pi``, ``[grid]`` entries, range
checks of parameters, and the canonical JSON form used in fingerprints."""

from __future__ import annotations

import ast
import math
import operator
import re
import warnings

import numpy as np

from ...protocol import PARAMETERS, RBAR_RULE
from ..errors import StudyError, StudyWarning

#: Default upper limit on the number of grid points (``[run] max_points`` overrides it).
DEFAULT_MAX_POINTS = 100_000
MAX_EXPR_LEN = 200

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNOPS = {ast.UAdd: operator.pos, ast.USub: operator.neg}
_NAMES = {"pi": math.pi}
#: Python literals that are not decimal numbers ("0x10" would be 16, "1_0" 10, "1j" complex)
_NOT_DECIMAL = re.compile(r"(?<![\w.])0[xXoObB]|\d_|_\d|\d[jJ]\b")


def parse_expr(text: str) -> float:
    """Value of an arithmetic expression in numbers and ``pi`` (``"5*pi/12"``), without eval.

    Allowed: decimal numbers, ``pi``, ``+ - * / **``, unary ``+ -`` and parentheses.
    Raises ``ValueError`` with a short reason otherwise.
    """
    if len(text) > MAX_EXPR_LEN:
        raise ValueError(f"expression longer than {MAX_EXPR_LEN} characters")
    if _NOT_DECIMAL.search(text):
        raise ValueError(f"{text!r}: numbers must be decimal (no 0x, 0o, 0b, _ or j)")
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


def scalar(value, err):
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
            vals.append(scalar(item, lambda m, i=i: err(f"item {i}: {m}")))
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
        start = scalar(value["start"], lambda m: err(f"start: {m}"))
        stop = scalar(value["stop"], lambda m: err(f"stop: {m}"))
        if num == 1 and start != stop:
            raise err("num = 1 needs start == stop (use a single value instead)")
        vals = list(np.linspace(start, stop, num))
    else:
        vals = [scalar(value, err)]
    arr = np.asarray(vals, dtype=np.float64)
    uniq, counts = np.unique(arr, return_counts=True)
    if (counts > 1).any():
        raise err(f"duplicate value {float(uniq[counts > 1][0])!r} (each value must appear once)")
    return uniq


def check_param(name, values, err):
    """Range check of one parameter's values against the registry
    (:data:`tumblerstudy.protocol.PARAMETERS`; rbar against the layer depths: :func:`.grid.check_rbar`)."""
    par = PARAMETERS[name]
    bad = par.bad(np.asarray(values, dtype=float).ravel())
    if bad is not None:
        rng = f"allowed range {RBAR_RULE if name == 'rbar' else par.allowed()}"
        raise err(f"{bad!r} is out of range ({rng})")


def degree_like(raw):
    """The first plain number in a raw grid/case value that looks like degrees: a whole
    number in (2*pi, 720] (``theta_z = 180``); expressions (``"pi"``) never warn."""
    if isinstance(raw, bool):
        return None
    if isinstance(raw, (int, float)):
        f = float(raw)
        return raw if (math.isfinite(f) and 2 * math.pi < f <= 720 and f.is_integer()) else None
    if isinstance(raw, list):
        for x in raw:
            d = degree_like(x)
            if d is not None:
                return d
    if isinstance(raw, dict):
        for k in ("start", "stop"):
            d = degree_like(raw.get(k))
            if d is not None:
                return d
    return None


def warn_degrees(label, key, raw):
    try:
        d = degree_like(raw)
    except (OverflowError, ValueError):
        return
    if d is not None:
        w = StudyWarning(f"{label}: {key}: {d!r} is read as radians (it looks like degrees); for "
                         f"{d:g} degrees write \"{d / 180:g}*pi\"")
        w.key = key          # the parser points the warning at this key's line (spec/where.py)
        warnings.warn(w, stacklevel=3)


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

def sweep_values(values, key, label, validate):
    """The sorted values of a sweep (a list-valued knob or ``[method]`` setting), each checked by ``validate(value, key)``."""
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


