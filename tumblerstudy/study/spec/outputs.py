"""``[outputs]``: each requested output with its validated knobs; a knob given as a list
is a sweep (:class:`~.records.Sweeps`).  Checks that the outputs suit the grid, the
method and each other (one size per extra dimension of the archive)."""

from __future__ import annotations

import numpy as np

from ...protocol import FILL_HALF
from ...scenes import BUILTIN_OUTPUTS
from ...scenes.base import PARAMS, KnobError, Output, available_outputs, get_output
from ..errors import StudyError, clip, did_you_mean, short
from .grid import check_rbar
from .records import Sweeps
from .values import sweep_values


def _load_plugins():
    from ..plugins import load_entry_points

    load_entry_points()


def knob_sweeps_of(out: Output, knobs: dict, label):
    """Split list-valued knobs (except list-typed knobs such as ``points``) off ``knobs``.

    Returns ``(knobs with the first swept value, {knob: sorted values})``.  A swept knob
    may not change the size of an extra dimension (the archive has one size per dim).
    """
    if not isinstance(knobs, dict):
        return knobs, {}
    listy = {k.name for k in out.knobs if isinstance(k.default, (list, tuple))}
    swept = [k for k, v in knobs.items() if isinstance(v, list) and k not in listy]
    sweeps = {}
    base = dict(knobs)
    for k in swept:
        # each swept value is checked with the other knobs given as one value (the others'
        # lists are checked in their turn; a list would fail another knob's validation);
        # ``key`` arrives from sweep_values as ``outputs.NAME.KNOB[i]``
        def check(x, key, k=k):
            try:
                return out.validate_knobs({**{a: b for a, b in base.items() if a not in swept},
                                           k: x})[k]
            except KnobError as exc:
                raise StudyError(label, key, str(exc)) from None
        sweeps[k] = sweep_values(knobs[k], f"outputs.{out.name}.{k}", label, check)
    for k, vals in sweeps.items():
        base[k] = vals[0]
    for k, vals in sweeps.items():
        sizes = {}
        for x in vals:
            try:
                kn = out.validate_knobs({**base, k: x})
            except KnobError as exc:
                raise StudyError(label, f"outputs.{out.name}.{exc.key or k}", str(exc)) from None
            sizes.setdefault(tuple(sorted(out.extra_dims(kn).items())), x)
        if len(sizes) > 1:
            dims = sorted({d for key in sizes for d, _ in key
                           if len({dict(kk).get(d) for kk in sizes}) > 1})
            raise StudyError(label, f"outputs.{out.name}.{k}",
                             f"sets the size of dimension {', '.join(map(repr, dims))}, so it cannot "
                             f"be swept; give one value and run one study per value (e.g. "
                             f"{k} = {vals[0]!r}, then {k} = {vals[-1]!r})")
    return base, sweeps


def _one_output(oname, knobs, label, params, kind, in_cases):
    """``(validated knobs, {knob: swept values})`` of the output ``oname``."""
    try:
        out = get_output(oname)
    except KeyError:
        raise StudyError(label, f"outputs.{oname}",
                         f"unknown output ({did_you_mean(oname, available_outputs())}available: "
                         f"{', '.join(available_outputs())}; "
                         "an output of your own: --plugin MODULE, see docs/plugins.md)") from None
    if not isinstance(knobs, dict):
        raise StudyError(label, f"outputs.{oname}", f"got {short(knobs)}; expected a table of "
                         "knobs, e.g. {}")
    try:
        knobs, sweeps = knob_sweeps_of(out, knobs, label)
        knobs = out.validate_knobs(knobs)
    except KnobError as exc:
        raise StudyError(label, f"outputs.{oname}.{exc.key}", str(exc)) from None
    except StudyError:
        raise                       # already one line naming the file and the key
    except (OverflowError, TypeError, ValueError) as exc:
        raise StudyError(label, f"outputs.{oname}", "invalid knob value ("
                         + clip(exc, 160) + ")") from None
    missing = [p for p in out.depends_on if p not in params]
    if missing:
        where = "cases" if in_cases else f"grid.{missing[0]}"
        raise StudyError(label, where, f"{missing[0]} is missing; output {oname} depends on it")
    if kind not in out.methods:
        raise StudyError(label, "method.kind", f"output {oname} supports only "
                         f"{', '.join(repr(m) for m in out.methods)}, got {kind!r}")
    return knobs, sweeps


def _check_extra_dims(outputs, label):
    """Outputs share one archive: an extra dimension (e.g. ``tracer``) must have one size."""
    sizes = {}
    for oname, knobs in outputs.items():
        for dim, size in get_output(oname).extra_dims(knobs).items():
            if dim in sizes and sizes[dim][1] != size:
                other, osize = sizes[dim]
                raise StudyError(label, f"outputs.{oname}",
                                 f"dimension {dim!r} has size {size} here but {osize} in "
                                 f"outputs.{other}; outputs in one study must agree on it")
            sizes.setdefault(dim, (oname, size))


def parse_outputs(doc, label, grid, kind, method_sweeps):
    """``[outputs]`` of ``doc`` against ``grid = (params, points, axes, ties)`` and the
    method ``kind``: ``(outputs {name: knobs}, Sweeps)``."""
    params, points, axes, _ = grid
    outs = doc.get("outputs")
    if not isinstance(outs, dict) or any(o not in BUILTIN_OUTPUTS for o in outs):
        # the entry point group is scanned only for a name that is not built in (a plugin
        # cannot replace a built-in output): reading every installed distribution's metadata
        # costs ~0.04 s, a tenth of a small study's run (issue 22)
        _load_plugins()
    if not outs:
        raise StudyError(label, "outputs", "no outputs requested (available: "
                         f"{', '.join(available_outputs())})")
    outputs, knob_sweeps = {}, {}
    for oname, knobs in outs.items():
        outputs[oname], knob_sweeps[oname] = _one_output(oname, knobs, label, params, kind,
                                                         axes is None)
    shell = [o for o, k in outputs.items()
             if get_output(o).needs_bulk_shell is not None and get_output(o).needs_bulk_shell(k)]
    if shell:
        check_rbar(points, axes is not None or "rbar" in doc.get("grid", {}), label,
                   strict_for=shell)
    _check_extra_dims(outputs, label)
    _check_fill(outputs, params, points, axes, label)
    return outputs, study_sweeps(knob_sweeps, method_sweeps, outputs, label)


def _check_fill(outputs, params, points, axes, label) -> None:
    """A fill other than 1/2 only for outputs computed at any fill (``Output.any_fill``)."""
    if "fill" not in params:
        return
    vals = axes["fill"] if axes is not None and "fill" in axes else points["fill"]
    other = [float(v) for v in np.ravel(vals) if float(v) != FILL_HALF]
    if not other:
        return
    for o in outputs:
        out = get_output(o)
        if out.any_fill:
            why = out.fill_refusal(outputs[o]) if out.fill_refusal else None
        else:
            from ...scenes.fill_support import half_full_reason

            why = half_full_reason(o)
        if not out.any_fill or why:
            raise StudyError(label, "grid.fill" if axes is not None else "cases.fill",
                             f"output {o} is computed for a half-full tumbler only (fill = 0.5), "
                             f"got fill = {other[0]:g}" + (f": {why}" if why else ""))


def study_sweeps(knob_sweeps: dict, method_sweeps: dict, outputs: dict, label) -> Sweeps:
    """The :class:`~.records.Sweeps` of a study; a dim name must mean one thing."""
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
    return Sweeps(knobs={o: sw for o, sw in knob_sweeps.items() if sw}, method=dict(method_sweeps))
