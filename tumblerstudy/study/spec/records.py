"""The validated study and its typed sections: :class:`StudySpec` with its
:class:`RunOptions` (``[run]``) and :class:`Sweeps` (list-valued knobs and ``[method]``
settings); the ``[grid]`` ties are a :class:`~.grid.Ties`."""

from __future__ import annotations

from dataclasses import dataclass, field

from ...scenes.base import Output, get_output
from .grid import ProductPoints, Ties

#: Default limit on the estimated time of the smallest task (one grid point), seconds;
#: ``[run] max_task_seconds`` overrides it.
DEFAULT_MAX_TASK_SECONDS = 3600.0
#: The memory limit of one task is a worker's share of this machine's memory unless
#: ``[run] max_memory_gb`` (GiB) sets it (e.g. for a cluster of bigger workers); both
#: limits are checked by :func:`tumblerstudy.study.plan.check_budget`.


@dataclass(frozen=True)
class RunOptions:
    """``[run]``: how the study runs (``studies/README.md``); validated by :mod:`.run`."""

    max_points: int
    chunk_size: int | None = None
    executor: str = "auto"
    compression: str = "fast"
    max_task_seconds: float = DEFAULT_MAX_TASK_SECONDS
    max_memory_gb: float | None = None
    #: ``[run] task_timeout`` (seconds): a task running longer has its points marked
    #: failed (:mod:`tumblerstudy.study.executors.timeout`); ``None``: no limit
    task_timeout: float | None = None


@dataclass(frozen=True)
class Sweeps:
    """The sweep dimensions of a study: a knob given as a list (``periods = [100, 200]``)
    or a ``[method]`` setting given as a list (``dt = [...]``), values sorted.

    ``knobs``: ``{output: {knob: values}}`` (only outputs that sweep something);
    ``method``: ``{setting: values}``."""

    knobs: dict = field(default_factory=dict)
    method: dict = field(default_factory=dict)

    def __bool__(self):
        return bool(self.knobs or self.method)

    def of(self, out: Output) -> dict:
        """``{dim: (where, values)}`` for ``out``: its swept knobs (``where = "knob"``),
        then the swept method settings it reads (``"method"``)."""
        sw = {}
        for k, vals in self.knobs.get(out.name, {}).items():
            sw[k] = ("knob", list(vals))
        for k, vals in self.method.items():
            if k in out.method_keys:
                sw[k] = ("method", list(vals))
        return sw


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
    run: RunOptions
    sweeps: Sweeps = field(default_factory=Sweeps)
    ties: Ties = field(default_factory=Ties)
    sha256: str = ""

    @property
    def max_points(self) -> int:
        return self.run.max_points

    @property
    def chunk_size(self) -> int | None:
        return self.run.chunk_size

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
