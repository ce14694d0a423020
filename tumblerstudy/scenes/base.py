"""The output contract: what a study ``[outputs]`` key declares, and the registry.

An *output* is one key of a study file's ``[outputs]`` table (``escape_rate``,
``bowl_depth``, ``fixed_points`` ...).  It declares everything the study engine
(:mod:`tumblerstudy.study`) needs to validate, plan, dispatch, store and document
it; the engine knows nothing else about it.  Adding an output is one module in
``tumblerstudy/scenes/`` (every submodule there is imported by
:func:`tumblerstudy.scenes.load_builtin_outputs`) that builds an :class:`Output`
and calls :func:`register_output`.

Minimal example (an analytic-only output, vectorised)::

    import numpy as np
    from tumblerstudy.scenes.base import Knob, Output, Variable, register_output

    def _chunk(params, knobs, method):
        # params: dict name -> 1-D float array (one entry per grid point of this
        # chunk), holding exactly the parameters in ``depends_on``.
        eps, theta = params["eps_z"], params["theta_z"]
        return {"layer_time": eps * np.pi / np.maximum(theta, 1e-300)}

    register_output(Output(
        name="layer_fraction",
        description="Share of one z rotation a layer point spends in the layer.",
        depends_on=("eps_z", "theta_z"),
        variables=(Variable("layer_time", long_name="layer time over theta_z", units="1",
                            description="eps_z*pi/theta_z (Appendix A.4)"),),
        compute_chunk=_chunk,
        kernel=None,            # analytic: the engine computes it in the client, no dask task
    ))

Contract, field by field (see :class:`Output`):

``name``
    the ``[outputs]`` key.  Variable names must be unique across all outputs.
``knobs``
    accuracy knobs (:class:`Knob`: name, default, type, allowed range or choices).
    The engine fills defaults, rejects unknown keys and out-of-range values with a
    one-line error ``FILE: outputs.NAME.KNOB: message (allowed range)``, and passes
    ``compute`` a plain ``dict`` of validated values.
``depends_on``
    which of :data:`PARAMS` the output's variables depend on.  The engine computes
    the output once per *distinct* combination of those parameters in the grid (a
    bowl depth depending on ``eps_z, theta_z`` is not recomputed for every ``rbar``)
    and the archive variables carry only those parameter dimensions.  A
    :class:`Variable` may narrow it further with its own ``depends_on`` (it must be
    a subset; the engine then keeps the value at the first index of the dropped
    dimensions, so the compute function must not let it vary along them).
``kernel``
    ``None`` for analytic-only outputs (computed in the calling process, vectorised,
    no dask task, no trajectory); otherwise a short label of the kernel family it
    runs (``"exact_map"``, ...), shown by ``tumblerstudy plan``.
``methods``
    the ``[method] kind`` values this output honours (e.g. ``("exact",)``), and
    ``method_keys`` the ``[method]`` settings it reads (e.g. ``("dt",)``).  A study
    asking for another kind is rejected at validation.  Only the honoured settings
    enter the output's fingerprint, so changing an unrelated setting does not
    invalidate stored results.
``variables``
    :class:`Variable` metadata declared once (``long_name``, ``units``,
    ``description``, extra dims, dtype); it becomes the netCDF attributes.
``extra_dims(knobs) -> {dim: size}``
    sizes of the non-parameter dimensions (``tracer``, ``fixed_point``,
    ``resonance`` ...), derived from the knobs; ``extra_coords(knobs)`` optionally
    returns ``{dim: (values, attrs)}`` coordinates for them.
``cost(knobs, method) -> float``
    work per grid point in ``cost_unit`` (e.g. tracer-periods); with
    ``seconds_per_unit`` (a calibrated model, refined by ``tumblerstudy plan``'s pilot)
    it sizes the dask tasks.
``compute(params, knobs, method) -> {var: ndarray}``
    one grid point: ``params`` maps each ``depends_on`` name to a ``float``; returns
    each variable as an array of shape ``extra dims`` (``()`` for scalars).
``compute_chunk(params, knobs, method) -> {var: ndarray}``
    optional vectorised form: ``params`` maps names to 1-D arrays of length ``m``;
    returns arrays of shape ``(m, *extra dims)``.  The engine prefers it; if it
    raises, the engine retries the chunk point by point with ``compute`` (or with
    ``compute_chunk`` on single points) to isolate the failing points, which are
    stored as failed with their error text while the others complete.
``split_dim``
    optional: the name of one extra dimension (e.g. ``"tracer"``) along which a grid
    point may be computed in slices.  Declaring it promises: calling the compute
    function with ``part=(a, b)`` (a keyword argument, given only to outputs that
    declare ``split_dim``) returns, for every variable that has that dim, exactly the
    ``[a, b)`` slice of the unsplit result (bit for bit: e.g. seeds derived from the
    whole point, each tracer advanced alone), with the dim of length ``b - a``;
    variables without that dim are stored from the slice with ``a == 0``.  The engine
    then splits a point whose results exceed
    :data:`tumblerstudy.study.plan.SPLIT_TASK_BYTES` into tasks of slices (see
    ``docs/archive.md``).  An output whose per-point results mix the elements of the
    dim (statistics over tracers, like ``escape_rate``) must not declare it.  Outputs
    without it are called as before, with no ``part`` argument.
``version``
    bump it whenever results change for the same inputs: it is part of the
    fingerprint that decides whether stored part files may be reused.

Kernels must be serial ``@njit(cache=True, nogil=True, error_model="numpy")``
functions: the engine runs one thread per dask worker process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from ..protocol import PARAM_NAMES, PARAMETERS
from ..validate import did_you_mean

#: The five study parameters, in the canonical dimension order of the archive, and their
#: CF attributes: both derived from the one parameter registry,
#: :data:`tumblerstudy.protocol.PARAMETERS`.
PARAMS = PARAM_NAMES
PARAM_ATTRS = {name: dict(par.attrs) for name, par in PARAMETERS.items()}


def resolve_method(method, output=None):
    """The :class:`~tumblerstudy.model.integrators.Method` of a ``[method]`` dict (``None``:
    exact).  Outputs read what they need from it (``lane_dtype``, ``params``,
    ``cost_factor``, ``check``, ``round_positions``) instead of testing its name.
    ``output`` (a name): a method the registry says that output cannot run is a one-line
    ``ValueError`` with the registry's reason (``MethodEntry.refuses``)."""
    from ..model.integrators import get_method

    if hasattr(method, "entry"):             # already a Method
        m = method
    else:
        method = dict(method or {})
        kind = method.pop("kind", "exact")
        method.pop("device", None)        # where the loop runs, not a setting of the method
        method.pop("lanes", None)         # which lanes run it (the planner's, see Output.compiles)
        m = get_method(kind, **method)
    reason = m.refusal(output) if output is not None else None
    if reason:
        raise ValueError(reason)
    return m


def method_cost_factor(method) -> float:
    """CPU time per tracer-period of ``method`` relative to the exact lanes (cost models)."""
    from ..method_names import is_plain_exact

    if is_plain_exact(method):
        return 1.0                        # the unit (asserted by the registry at its import)
    return resolve_method(method).cost_factor


class KnobError(ValueError):
    """A knob or method value is invalid; ``str(err)`` is the one-line reason.

    ``key`` names the offending knob when known (the engine prefixes the file and
    the ``outputs.NAME.`` path).
    """

    def __init__(self, message, key=None):
        super().__init__(message)
        self.key = key


_TYPE_NAMES = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}


@dataclass(frozen=True)
class Knob:
    """One accuracy knob of an output (or one ``[method]`` setting).

    ``type`` is ``int``, ``float``, ``str`` or ``bool``; numeric knobs may give
    ``min``/``max`` (inclusive unless ``min_open``/``max_open``); strings may give
    ``choices``.
    """

    name: str
    default: Any
    type: type = float
    min: float | None = None
    max: float | None = None
    min_open: bool = False
    max_open: bool = False
    choices: tuple | None = None
    doc: str = ""

    def allowed(self) -> str:
        """Human description of the allowed values, e.g. ``an integer in [1, 100000]``."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        what = _TYPE_NAMES[self.type]
        if self.min is None and self.max is None:
            return what
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        lb = "(" if (self.min_open or self.min is None) else "["
        rb = ")" if (self.max_open or self.max is None) else "]"
        return f"{what} in {lb}{lo}, {hi}{rb}"

    def validate(self, value):
        """Return ``value`` converted to the knob's type; raise :class:`KnobError`."""
        bad = KnobError(f"got {value!r} (allowed: {self.allowed()})")
        if self.type is bool:
            if not isinstance(value, bool):
                raise bad
            return value
        if self.type is str:
            if not isinstance(value, str) or (self.choices is not None and value not in self.choices):
                raise bad
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise bad
        if self.type is int:
            if isinstance(value, float) and not value.is_integer():
                raise bad
            v = int(value)
        else:
            v = float(value)
            if not math.isfinite(v):
                raise bad
        if self.min is not None and (v < self.min or (self.min_open and v == self.min)):
            raise bad
        if self.max is not None and (v > self.max or (self.max_open and v == self.max)):
            raise bad
        if self.choices is not None and v not in self.choices:
            raise bad
        return v


@dataclass(frozen=True)
class Variable:
    """Metadata of one data variable, declared once and written as netCDF attributes.

    ``dims`` are the extra (non-parameter) dimensions, in order; ``depends_on``
    (default: the output's) the parameter dimensions.  ``dtype`` is a numpy dtype
    string; floating variables are NaN where a point failed, integer ones get
    ``fill_value``.  ``flags`` (``{value: meaning}``) declares a category code: every
    int8 (and bool) variable must give it; the archive writes CF ``flag_values`` and
    ``flag_meanings`` (:mod:`tumblerstudy.study.archive.encoding`, the one encoding
    policy).  ``units = "1"`` (dimensionless) is stored as no ``units`` attribute.
    """

    name: str
    long_name: str
    units: str
    description: str
    dims: tuple[str, ...] = ()
    depends_on: tuple[str, ...] | None = None
    dtype: str = "f8"
    fill_value: Any = None
    flags: Any = None

    def __post_init__(self):
        if self.flags is not None:          # a tuple of (value, meaning): hashable, ordered
            pairs = self.flags.items() if isinstance(self.flags, Mapping) else self.flags
            object.__setattr__(self, "flags", tuple((int(k), str(m)) for k, m in pairs))

    def attrs(self) -> dict:
        return {"long_name": self.long_name, "units": self.units, "description": self.description}

    def missing(self):
        """The value stored where the point failed or the variable is undefined."""
        if np.dtype(self.dtype).kind == "f":
            return np.nan
        return -1 if self.fill_value is None else self.fill_value


def _no_extra_dims(knobs):
    return {}


def _no_coords(knobs):
    return {}


def _zero_cost(knobs, method):
    return 0.0


@dataclass(frozen=True)
class Output:
    """Declaration of one study output; see the module docstring for the contract."""

    name: str
    description: str
    depends_on: tuple[str, ...]
    variables: tuple[Variable, ...]
    knobs: tuple[Knob, ...] = ()
    kernel: str | None = None
    methods: tuple[str, ...] = ("exact",)
    method_keys: tuple[str, ...] = ()
    extra_dims: Callable[[Mapping], dict] = _no_extra_dims
    extra_coords: Callable[[Mapping], dict] = _no_coords
    cost: Callable[[Mapping, Mapping], float] = _zero_cost
    cost_unit: str = "points"
    seconds_per_unit: float = 1e-6
    compute: Callable[[dict, dict, dict], dict] | None = None
    compute_chunk: Callable[[dict, dict, dict], dict] | None = None
    version: str = "1"
    #: ``needs_bulk_shell(knobs) -> bool``: the output seeds tracers on the bulk part of the
    #: shell ``rbar`` with these knobs, so the study needs the strict R-bar rule
    #: (:data:`tumblerstudy.protocol.RBAR_RULE_STRICT`, checked at validation).
    needs_bulk_shell: Callable[[Mapping], bool] | None = None
    #: an extra dim along which a point may be computed in slices (see the module docstring)
    split_dim: str | None = None
    #: the output is computed at any fill fraction (``grid.fill``); otherwise a study with a
    #: fill other than 1/2 is refused in one line (docs/fill_fraction.md: what holds at 1/2 only)
    any_fill: bool = False
    fill_refusal: Callable | None = None  #: knobs -> why they hold at fill = 1/2 only, or None
    #: ``compiles(op) -> bool``: whether the planned output ``op`` (its ``combos()``,
    #: ``n_param``, ``output.depends_on``) calls Numba kernels (``None``: whenever it has
    #: kernels).  Where it says no, the planner adds ``lanes = "numpy"`` to the method its
    #: tasks get (else ``"numba"``; not part of any fingerprint) and the compile notice is silent
    compiles: Callable | None = None

    def __post_init__(self):
        if not self.name.isidentifier():
            raise ValueError(f"output name {self.name!r} must be an identifier")
        bad = [p for p in self.depends_on if p not in PARAMS]
        if bad:
            raise ValueError(f"output {self.name}: unknown parameters {bad} in depends_on")
        if self.compute is None and self.compute_chunk is None:
            raise ValueError(f"output {self.name}: give compute or compute_chunk")
        for v in self.variables:
            if v.depends_on is not None and not set(v.depends_on) <= set(self.depends_on):
                raise ValueError(f"output {self.name}: variable {v.name} depends on parameters "
                                 f"outside the output's depends_on")
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise ValueError(f"output {self.name}: duplicate variable names")
        # the engine stores NAME_status / NAME_error per output (study/archive/layout.py)
        reserved = {f"{self.name}_status", f"{self.name}_error", f"{self.name}_part",
                    f"{self.name}_part_status"} & set(names)
        if reserved:
            raise ValueError(f"output {self.name}: variable name {sorted(reserved)[0]!r} is reserved "
                             "for the engine's per-output bookkeeping")
        if self.split_dim is not None and not any(self.split_dim in v.dims for v in self.variables):
            raise ValueError(f"output {self.name}: split_dim {self.split_dim!r} is not a dim of "
                             "any of its variables")
        # Keep depends_on in canonical order so dims and fingerprints are stable.
        object.__setattr__(self, "depends_on", tuple(p for p in PARAMS if p in self.depends_on))

    @property
    def needs_kernel(self) -> bool:
        return self.kernel is not None

    def knob(self, name) -> Knob:
        for k in self.knobs:
            if k.name == name:
                return k
        raise KeyError(name)

    def validate_knobs(self, given: Mapping) -> dict:
        """Defaults filled in, values checked; raises :class:`KnobError` with ``key`` set."""
        known = {k.name: k for k in self.knobs}
        for key in given:
            if key not in known:
                allowed = ", ".join(known) or "none"
                raise KnobError(f"unknown knob ({did_you_mean(key, [k.name for k in self.knobs])}"
                               f"knobs of {self.name}: {allowed})", key)
        out = {}
        for k in self.knobs:
            if k.name in given:
                try:
                    out[k.name] = k.validate(given[k.name])
                except KnobError as exc:
                    raise KnobError(str(exc), k.name) from None
            else:
                out[k.name] = k.default
        return out

    def variable_dims(self, var: Variable) -> tuple[str, ...]:
        """Parameter dims of ``var`` (canonical order), without the extra dims."""
        deps = self.depends_on if var.depends_on is None else var.depends_on
        return tuple(p for p in PARAMS if p in deps)

    def run_chunk(self, params: dict, knobs: dict, method: dict, part=None) -> dict:
        """Compute a chunk (``params``: name -> 1-D array); uses ``compute_chunk`` or loops.
        ``part=(a, b)``: only that slice of :attr:`split_dim` (outputs declaring it)."""
        kw = self._part_kw(part)
        if self.compute_chunk is not None:
            return self.compute_chunk(params, knobs, method, **kw)
        m = len(next(iter(params.values()))) if params else 1
        rows = [self.compute({k: float(v[i]) for k, v in params.items()}, knobs, method, **kw)
                for i in range(m)]
        return {v.name: np.stack([np.asarray(r[v.name]) for r in rows]) for v in self.variables}

    def run_point(self, params: dict, knobs: dict, method: dict, part=None) -> dict:
        """Compute one point (``params``: name -> float); returns arrays of the extra dims."""
        kw = self._part_kw(part)
        if self.compute is not None:
            return self.compute(dict(params), knobs, method, **kw)
        res = self.compute_chunk({k: np.array([v], dtype=float) for k, v in params.items()},
                                 knobs, method, **kw)
        return {k: np.asarray(v)[0] for k, v in res.items()}

    def _part_kw(self, part) -> dict:
        if part is None:
            return {}                  # the plain contract: no extra argument
        if self.split_dim is None:
            raise ValueError(f"output {self.name} declares no split_dim; it cannot compute a part")
        return {"part": (int(part[0]), int(part[1]))}

    def part_dims(self, knobs, part=None) -> dict:
        """:meth:`extra_dims` of a slice ``part=(a, b)`` (the split dim of length ``b - a``)."""
        extra = dict(self.extra_dims(knobs))
        if part is not None:
            extra[self.split_dim] = int(part[1]) - int(part[0])
        return extra


_REGISTRY: dict[str, Output] = {}


def all_methods(output=None) -> tuple[str, ...]:
    """Every ``[method] kind`` there is: ``exact`` and the integrator registry's methods
    (``output``: those the registry does not say that output refuses, ``refusal``)."""
    if output is None:
        from ..method_names import METHOD_KINDS     # the registry's names, without Numba

        return METHOD_KINDS
    try:
        from ..model.integrators import METHODS, available_methods
    except ImportError:  # pragma: no cover
        return ("exact",)
    return tuple(k for k in available_methods()
                 if output is None or output not in METHODS[k].refuses)


def refusal(output, kind):
    """The method registry's one-line reason why ``output`` cannot run method ``kind``, or
    ``None`` (the study file's check reads it to say why)."""
    from ..model.integrators import METHODS

    e = METHODS.get(kind)
    return None if e is None else e.refuses.get(output)


def register_output(output: Output, *, replace: bool = False) -> Output:
    """Add ``output`` to the registry (``replace=True`` to redefine one, e.g. in tests).

    The names of the built-in outputs cannot be taken by a plugin or an entry point,
    not even with ``replace=True``: the built-ins are loaded first, and a plugin's
    output of the same name is refused with a warning naming the plugin (the built-in
    stays)."""
    fn = output.compute_chunk if output.compute_chunk is not None else output.compute
    module = getattr(fn, "__module__", None) or "__main__"
    if not module.startswith("tumblerstudy."):
        from . import load_builtin_outputs

        load_builtin_outputs()
        old = _REGISTRY.get(output.name)
        if old is not None and old is not output and _is_builtin(old):
            import warnings

            warnings.warn(f"plugin {module!r} defines output {output.name!r}, the name of a "
                          "built-in output; refused (the built-in stays): give it another name",
                          RuntimeWarning, stacklevel=2)
            return old
    if output.name in _REGISTRY and not replace and _REGISTRY[output.name] is not output:
        raise ValueError(f"output {output.name!r} is already registered")
    taken = {v.name: o.name for o in _REGISTRY.values() if o.name != output.name for v in o.variables}
    for v in output.variables:
        if v.name in taken:
            raise ValueError(f"variable {v.name!r} of output {output.name!r} is already "
                             f"defined by output {taken[v.name]!r}")
    _REGISTRY[output.name] = output
    return output


def unregister_output(name: str) -> None:
    _REGISTRY.pop(name, None)


def _is_builtin(out: Output) -> bool:
    fn = out.compute_chunk if out.compute_chunk is not None else out.compute
    return (getattr(fn, "__module__", None) or "").startswith("tumblerstudy.")


def get_output(name: str) -> Output:
    """The registered output ``name`` (built-in modules are loaded on first use: a built-in
    name its own module only, :data:`~tumblerstudy.scenes.BUILTIN_OUTPUTS`)."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    from . import load_builtin_output, load_builtin_outputs

    if not (load_builtin_output(name) and name in _REGISTRY):
        load_builtin_outputs()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown output {name!r} ({did_you_mean(name, available_outputs())}available: "
                       f"{', '.join(available_outputs())})") from None


def available_outputs() -> list[str]:
    from . import load_builtin_outputs

    load_builtin_outputs()
    return sorted(_REGISTRY)
