"""Tasks: each output's point set (:class:`OutputPlan`: sweep dims x its projection of
the grid, decoded from flat indices), the split of a big point into parts along its
``split_dim`` (:func:`part_layout`), and :class:`Task`, a run of flat indices (or one
part of one point) that one call of the task function computes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...scenes.base import Output
from ..archive.layout import CHUNK_BYTES

#: A point of an output with ``split_dim`` whose results exceed this is split into parts
#: of at most about this size (one task each); tests patch it to split tiny points.
SPLIT_TASK_BYTES = 32 * 2**20


@dataclass
class OutputPlan:
    """One requested output: its point set (sweep dims x parameter projection)."""

    output: Output
    knobs: dict
    method: dict
    fingerprint: str
    sweeps: dict                # {dim: (where, values)}, in order
    param_dims: tuple           # archive dims of the parameter part: depends_on (product) or ("case",)
    param_shape: tuple          # sizes over the projected parameters (product) or (n_unique,)
    axes: dict | None           # product: {param: values}
    points: np.ndarray | None   # cases: (n_unique, len(depends_on))
    inverse: np.ndarray | None  # cases: (n_cases,) index into points
    spp: list                   # seconds per point of each sweep combination
    todo: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    ties: dict = field(default_factory=dict)   # {follower: leader} (product grids)
    parts: int = 1              # parts per point along output.split_dim (1: not split)
    part_len: int = 0           # elements of the split dim per part (the last may be shorter)
    split_chunk: int = 0        # archive chunk length along the split dim (divides part_len)
    part_todo: np.ndarray | None = None    # (n, parts) bool: parts to compute (runner)

    @property
    def split(self) -> bool:
        return self.parts > 1

    @property
    def split_size(self) -> int:
        """Length of the split dim (0 when the output is not split)."""
        return int(self.output.extra_dims(self.knobs)[self.output.split_dim]) if self.split else 0

    def part_bounds(self, k: int) -> tuple:
        """``(a, b)``: the range of the split dim that part ``k`` covers."""
        a = int(k) * self.part_len
        return a, min(a + self.part_len, self.split_size)

    def bytes_per_task(self, knobs=None) -> int:
        """Result bytes of the largest task of one point: the whole point, or one part."""
        if not self.split:
            return self.bytes_per_point(knobs)
        return part_bytes(self.output, knobs or self.knobs, self.part_len)

    @property
    def name(self):
        return self.output.name

    @property
    def sweep_dims(self) -> tuple:
        return tuple(self.sweeps)

    @property
    def sweep_shape(self) -> tuple:
        return tuple(len(v) for _, v in self.sweeps.values())

    @property
    def shape(self) -> tuple:
        return self.sweep_shape + self.param_shape

    @property
    def n_param(self) -> int:
        return int(math.prod(self.param_shape))

    @property
    def n(self) -> int:
        return int(math.prod(self.shape))

    @property
    def seconds_per_point(self) -> float:
        return float(np.mean(self.spp)) if self.spp else 0.0

    def combo(self, block: int):
        """Knobs and method of sweep block ``block`` (flat index // n_param)."""
        knobs, method = dict(self.knobs), dict(self.method)
        if self.sweeps:
            idx = np.unravel_index(block, self.sweep_shape)
            for (dim, (where, vals)), i in zip(self.sweeps.items(), idx):
                (knobs if where == "knob" else method)[dim] = vals[int(i)]
        return knobs, method

    def combos(self):
        return [self.combo(b) for b in range(int(math.prod(self.sweep_shape)))]

    def columns(self, idx) -> dict:
        """Parameter columns of flat indices ``idx`` (all in one sweep block)."""
        idx = np.asarray(idx, dtype=np.int64) % self.n_param
        deps = self.output.depends_on
        if self.points is not None:
            return {p: np.ascontiguousarray(self.points[idx, k]) for k, p in enumerate(deps)}
        if not deps:
            return {}
        sub = np.unravel_index(idx, self.param_shape)
        cols = {p: np.ascontiguousarray(self.axes[p][s]) for p, s in zip(self.param_dims, sub)}
        return {p: cols[self.ties.get(p, p)] for p in deps}

    def bytes_per_point(self, knobs=None) -> int:
        extra = self.output.extra_dims(knobs or self.knobs)
        return int(sum(np.dtype(v.dtype).itemsize * math.prod(extra[d] for d in v.dims)
                       for v in self.output.variables)) + 16


def part_bytes(out: Output, knobs: dict, length: int) -> int:
    """Result bytes of a slice of ``length`` elements of ``out.split_dim`` of one point
    (the variables without the dim counted whole: they travel with part 0)."""
    extra = out.extra_dims(knobs)
    tot = 16
    for v in out.variables:
        n = math.prod(length if d == out.split_dim else extra[d] for d in v.dims)
        tot += np.dtype(v.dtype).itemsize * n
    return int(tot)


def part_layout(out: Output, knobs_list) -> tuple:
    """``(parts, part_len, chunk_len)`` of an output over its sweep combinations' knobs.

    ``(1, 0, 0)`` unless ``out`` declares ``split_dim`` and one point's results exceed
    :data:`SPLIT_TASK_BYTES`.  Else the split dim (length ``T``) is cut into ``parts``
    equal slices of ``part_len`` elements (the last may be shorter), each at most about
    :data:`SPLIT_TASK_BYTES`, and ``part_len`` is a multiple of ``chunk_len``, the archive
    chunk length along the dim.  ``chunk_len`` balances the two reading patterns of a
    chunk of :data:`~.archive.CHUNK_BYTES` (``C`` values) over an element's record of
    ``R`` values: one element's record (e.g. a tracer's orbit: ``R / (C / chunk_len)``
    chunks) and one record entry across all elements (e.g. a period of every tracer:
    ``T / chunk_len`` chunks) cost about the same, ``chunk_len ~ sqrt(C T / R)``.
    Depends on the knobs only, so a resumed run finds the same layout."""
    if out.split_dim is None or not out.needs_kernel:
        return 1, 0, 0
    T = per = other = 0
    big = (1, 8)                 # (R, itemsize) of the variable with the largest record
    bpp = 0
    for knobs in knobs_list:
        extra = out.extra_dims(knobs)
        T = int(extra[out.split_dim])
        if T <= 1:
            return 1, 0, 0
        p_k = o_k = 0
        for v in out.variables:
            isz = np.dtype(v.dtype).itemsize
            n = math.prod(extra[d] for d in v.dims)
            if out.split_dim in v.dims:
                r = n // T
                p_k += isz * r
                if isz * r > big[0] * big[1]:
                    big = (r, isz)
            else:
                o_k += isz * n
        per, other = max(per, p_k), max(other, o_k)
        bpp = max(bpp, p_k * T + o_k + 16)
    if bpp <= SPLIT_TASK_BYTES or per == 0:
        return 1, 0, 0
    ideal = max(1, (SPLIT_TASK_BYTES - other) // per)
    nparts = math.ceil(T / ideal)
    part_len = math.ceil(T / nparts)
    R, isz = big
    C = max(1, CHUNK_BYTES // isz)
    ct0 = min(max(math.sqrt(C * T / R), C / R), C)
    k = max(1, round(part_len / max(ct0, 1.0)))
    ct = math.ceil(part_len / k)
    part_len = ct * k
    nparts = math.ceil(T / part_len)
    if nparts <= 1:
        return 1, 0, 0
    return int(nparts), int(part_len), int(ct)


@dataclass
class Task:
    output: str
    index: np.ndarray           # flat indices into OutputPlan.shape (one sweep block)
    part: int | None = None     # split outputs: the part of the (single) point

    @property
    def size(self):
        return int(self.index.size)


