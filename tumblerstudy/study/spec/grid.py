"""``[grid]`` and ``[[cases]]``: the points of a study, the ties between parameters
(``eps_x = "eps_z"``), the product grid that is never materialised, and the R-bar rule."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ...protocol import rbar_message, rbar_violation
from ...scenes.base import PARAMS
from ..errors import StudyError, did_you_mean
from .values import check_param, parse_values, scalar, warn_degrees


class Ties(Mapping):
    """``{follower: leader}`` of the ``[grid]`` ties, read-only: ``eps_x = "eps_z"`` makes
    eps_x take eps_z's value at every grid point (no dimension of its own)."""

    def __init__(self, pairs=None):
        self._pairs = dict(pairs or {})

    def __getitem__(self, follower):
        return self._pairs[follower]

    def __iter__(self):
        return iter(self._pairs)

    def __len__(self):
        return len(self._pairs)

    def __repr__(self):
        return f"Ties({self._pairs!r})"

    def __eq__(self, other):
        return isinstance(other, Mapping) and dict(self) == dict(other)

    def dims(self, deps) -> tuple:
        """Grid dimensions of parameters ``deps`` (:func:`tied_dims`)."""
        return tied_dims(deps, self)

    def among(self, deps) -> dict:
        """The ties whose follower is in ``deps`` (e.g. an output's ``depends_on``)."""
        return {f: lead for f, lead in self._pairs.items() if f in deps}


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


def grid_ties(grid, label, with_cases=False) -> Ties:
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
    return Ties({p: v.strip() for p, v in ties.items()})


def tied_dims(deps, ties) -> tuple:
    """Grid dimensions of parameters ``deps``: a tied parameter lies along its leader's."""
    got = {ties.get(p, p) for p in deps}
    return tuple(p for p in PARAMS if p in got)


def _cases(cases, shared, label, E):
    """``[[cases]]`` (with the single-valued ``[grid]`` entries ``shared``): their columns."""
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
                raise StudyError(label, f"cases[{i}].{k}", f"unknown key ({did_you_mean(k, PARAMS)}"
                                 f"allowed: {', '.join(PARAMS)})")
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
            row[k] = scalar(v, E(f"cases[{i}].{k}"))
            check_param(k, [row[k]], E(f"cases[{i}].{k}"))
            if k.startswith("theta"):
                warn_degrees(label, f"cases[{i}].{k}", v)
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


def check_rbar(points, in_grid, label, strict_for=None):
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


def parse_grid(doc, label, max_points):
    """``[grid]`` and ``[[cases]]`` of ``doc``: ``(params, points, axes, ties)``; ``axes`` is
    ``None`` for ``[[cases]]``, ``points`` a :class:`ProductPoints` for a product grid."""
    def E(key):
        return lambda msg: StudyError(label, key, msg)

    grid = doc.get("grid", {})
    for k in grid:
        if k not in PARAMS:
            raise StudyError(label, f"grid.{k}", f"unknown key ({did_you_mean(k, PARAMS)}allowed: "
                             f"{', '.join(PARAMS)})")
    ties = grid_ties(grid, label, "cases" in doc)
    axes = {p: parse_values(grid[p], E(f"grid.{p}"), max_points) for p in PARAMS
            if p in grid and p not in ties}
    for p, v in axes.items():
        check_param(p, v, E(f"grid.{p}"))
        if p.startswith("theta"):
            warn_degrees(label, f"grid.{p}", grid[p])
    for p, lead in ties.items():
        check_param(p, axes[lead], E(f"grid.{p}"))      # the leader's values must suit p too
    if "cases" in doc:
        points, axes_out = _cases(doc["cases"], axes, label, E)
    else:
        if not axes:
            raise StudyError(label, "grid", "no parameters given (give [grid] values or [[cases]])")
        params = tuple(p for p in PARAMS if p in axes)
        n = math.prod(len(axes[p]) for p in params)
        if n > max_points:
            raise StudyError(label, "grid", f"{n} grid points exceed the maximum of {max_points} "
                             "(run.max_points or --max-points)")
        points = ProductPoints({p: axes[p] for p in params}, ties)  # columns built only on access
        axes_out = {p: axes[p] for p in params}
    params = tuple(p for p in PARAMS if p in points)
    npts = len(points) if isinstance(points, ProductPoints) else len(next(iter(points.values())))
    if npts > max_points:
        raise StudyError(label, "cases", f"{npts} cases exceed the maximum of {max_points} "
                         "(run.max_points or --max-points)")
    check_rbar(points, axes_out is not None or "rbar" in grid, label)
    return params, points, axes_out, ties
