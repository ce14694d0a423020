"""The public helpers of comparison hooks (``tumblerstudy compare``): what a hook
registered with :func:`register_comparison` (here, with :class:`Comparison`) uses to add its agreement variables
to the archive and its rows to the summary table.

* :data:`AGREE_ATTRS` -- the flag attributes of an agreement variable
  (``-1 0 1`` = ``not_comparable disagree agree``);
* :func:`set_variable` -- add a variable with its attributes to the dataset;
* :func:`rows_for` -- the summary rows of one comparison, one per non-empty category,
  each with the parameter ranges it spans (:class:`Row`).

They live beside the comparison contract (the outputs' layer), so a hook never imports
the engine; :mod:`tumblerstudy.study.compare` runs the hooks and prints the rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .base import PARAMS


@dataclass(frozen=True)
class Comparison:
    """An output's comparison with the paper's analytic results (``tumblerstudy compare``).

    ``hook(ds, rows, tol)`` adds its agreement variables to the archive ``ds`` (in place,
    only where ``ds`` holds its output's variables) and appends summary rows
    (:class:`tumblerstudy.scenes.comparing.Row`, built with :func:`~.comparing.rows_for`);
    ``tolerance`` is the keyword of :func:`tumblerstudy.study.compare.compare_dataset`
    that sets ``tol`` (``default`` otherwise).  ``order`` sorts the hooks.
    """

    name: str
    output: str
    hook: Callable
    tolerance: str
    default: float
    order: int = 100


_COMPARISONS: dict[str, Comparison] = {}


def register_comparison(comparison: Comparison) -> Comparison:
    """Register an output's comparison hook (re-registering a name replaces it)."""
    _COMPARISONS[comparison.name] = comparison
    return comparison


def comparisons() -> list[Comparison]:
    """The registered comparison hooks in their order."""
    return sorted(_COMPARISONS.values(), key=lambda c: (c.order, c.name))

AGREE_ATTRS = {"units": "1", "flag_values": np.array([-1, 0, 1], dtype=np.int8),
               "flag_meanings": "not_comparable disagree agree"}

#: verdicts of a summary row: agreement, disagreement, a region the analytic results do
#: not cover (counts as disagreement for --strict), information only, points that failed
#: (no value to compare; also counted by --strict)
VERDICTS = ("agree", "differ", "uncovered", "info", "failed")


class Row:
    """One line of the summary table."""

    def __init__(self, comparison, category, verdict, n, ranges):
        if verdict not in VERDICTS:
            raise ValueError(verdict)
        self.comparison = comparison
        self.category = category
        self.verdict = verdict
        self.n = int(n)
        self.ranges = ranges

    def as_dict(self):
        return {"comparison": self.comparison, "category": self.category,
                "verdict": self.verdict, "n": self.n, "ranges": self.ranges}


def param_values(ds, da):
    """Parameter values broadcast to ``da``'s shape: ``{param: ndarray}``."""
    import xarray as xr

    out = {}
    for p in PARAMS:
        if p in ds.coords and set(ds.coords[p].dims) <= set(da.dims):
            out[p] = xr.broadcast(ds.coords[p], da)[0].transpose(*da.dims).values
    return out


def param_ranges(ds, mask) -> dict:
    """``{param: (min, max, number of distinct values)}`` over the points of ``mask``."""
    vals = param_values(ds, mask)
    m = np.asarray(mask.values, bool)
    r = {}
    for p, v in vals.items():
        sel = np.asarray(v)[m]
        if sel.size == 0:
            continue
        lo, hi = float(sel.min()), float(sel.max())
        n = np.unique(sel).size
        r[p] = (lo, hi, n)
    return r


def rows_for(ds, name, agree_da, categories) -> list:
    """The rows of comparison ``name``: ``categories`` is a list of ``(label, mask
    DataArray, verdict)``; a category without points gives no row."""
    rows = []
    for label, mask, flag in categories:
        mask = mask.fillna(False).astype(bool) if mask.dtype.kind == "f" else mask.astype(bool)
        n = int(mask.sum())
        if n:
            rows.append(Row(name, label, flag, n, param_ranges(ds, mask)))
    return rows


def set_variable(ds, name, da, attrs):
    """``ds[name] = da`` (a copy) with exactly the attributes ``attrs``."""
    da = da.copy()
    da.attrs = dict(attrs)
    ds[name] = da
