"""``[method]``: the method kind and its settings, validated against the method registry
(:mod:`tumblerstudy.model.integrators`); a setting given as a list is a sweep.

``device`` (``"cpu"``, the default, or ``"cuda"``: docs/gpu.md) says where the period loop
runs.  It is kept in the method settings only when it is not the default, so a CPU study's
settings, fingerprints and archive are what they were before the key existed; a ``"cuda"``
study's outputs get fingerprints of their own (the engine never reuses a CPU result as a GPU
one or back: :func:`tumblerstudy.study.fingerprint.output_method`).  Whether a GPU is there,
and whether each output has a GPU path, is checked when the study is planned."""

from __future__ import annotations

from ...method_names import DEVICES, METHOD_KINDS, is_plain_exact
from ..errors import StudyError, clip, did_you_mean, short
from .values import sweep_values

def method_kinds() -> list:
    """``[method] kind`` values: the method registry's (:data:`~tumblerstudy.model.integrators.METHODS`,
    whose names :mod:`tumblerstudy.method_names` holds without loading it)."""
    return list(METHOD_KINDS)

def _method(method, label):
    kind = method.pop("kind", "exact")
    kinds = method_kinds()
    if not isinstance(kind, str) or kind not in kinds:
        raise StudyError(label, "method.kind", f"unknown method {kind!r} ({did_you_mean(kind, kinds)}"
                         f"allowed: {', '.join(kinds)})")
    out = {"kind": kind}
    if kind == "exact" and not method:
        return out                       # no settings to check: the registry is not loaded
    from ...model import integrators     # on use: reading a study file loads no kernels

    defaults = integrators.method_settings(kind)

    def check(k, v):
        return integrators.get_method(kind, **{k: v}).settings[k]

    for k, v in method.items():
        if k not in defaults:
            allowed = ", ".join(["kind", *defaults])
            raise StudyError(label, f"method.{k}", f"unknown setting for kind {kind!r} "
                             f"({did_you_mean(k, allowed.split(', '))}allowed: {allowed})")
        d = defaults[k]
        if isinstance(v, bool) and not isinstance(d, bool):
            raise StudyError(label, f"method.{k}", f"got {v!r}; expected "
                             f"{'a number' if isinstance(d, (int, float)) else 'a ' + type(d).__name__}")
        if isinstance(d, (int, float)) and not isinstance(d, bool) and isinstance(v, (list, dict)):
            raise StudyError(label, f"method.{k}", f"got {short(v)}; expected a number")
        try:
            out[k] = check(k, v)
        except (ValueError, TypeError, OverflowError) as exc:
            raise StudyError(label, f"method.{k}", clip(exc, 200)) from None
    for k, d in defaults.items():
        out.setdefault(k, d)
    return out

def method_device(value, label, key="method.device") -> str:
    """A ``device`` value validated (``key`` names it in the one-line error)."""
    if not isinstance(value, str) or value not in DEVICES:
        raise StudyError(label, key, f"got {short(value)}; allowed: {', '.join(DEVICES)}")
    return value

def with_device(settings: dict, device: str) -> dict:
    """``settings`` (validated ``[method]``) with ``device`` set (absent when ``"cpu"``)."""
    out = {k: v for k, v in settings.items() if k != "device"}
    if device != "cpu":
        out["device"] = device
    return out

def method_with_sweeps(method: dict, label):
    """``_method`` with list-valued settings as sweeps: ``(settings, {setting: values})``;
    ``device`` is validated here (it cannot be swept) and kept unless it is ``"cpu"``."""
    raw = dict(method)
    device = method_device(raw.pop("device", "cpu"), label)
    sweeps = {k: v for k, v in raw.items() if isinstance(v, list) and k != "kind"}
    base_raw = {k: (v[0] if k in sweeps and v else v) for k, v in raw.items()}
    settings = _method(dict(base_raw), label)
    out = {}
    for k, vals in sweeps.items():
        def check(x, key, k=k):
            return _method({**base_raw, k: x}, label)[k]
        out[k] = sweep_values(vals, f"method.{k}", label, check)
        settings[k] = out[k][0]
    return with_device(settings, device), out

def check_method_range(settings: dict, points, axes, label):
    """Refuse (one line naming the key and the allowed range) a grid outside the range
    where the method is accurate (the registry's ``accurate``; e.g. ``exact32``'s float32
    phase limits |theta|): it would be silently wrong there."""
    import numpy as np

    if is_plain_exact(settings):
        return                           # exact is accurate everywhere (no registry needed)
    from ...model import integrators

    entry = integrators.METHODS.get(settings.get("kind", "exact"))
    if entry is None or not entry.accurate:
        return
    src = axes if axes is not None else points
    for p, (lo, hi) in entry.accurate.items():
        if src is None or p not in src:
            continue
        v = np.asarray(src[p], dtype=float)
        if v.size and (v.min() < lo or v.max() > hi):
            bad = v.max() if v.max() > hi else v.min()
            raise StudyError(label, f"grid.{p}", f"{bad:g} is outside [{lo:g}, {hi:g}], where method "
                             f"{entry.name!r} is accurate ({entry.accuracy}); use kind = \"exact\"")

def spec_with_device(spec, device, key="--device"):
    """``spec`` (a :class:`~.records.StudySpec`) with its method's ``device`` replaced
    (``--device`` on the command line, ``run_study(device=...)``)."""
    import dataclasses

    method_device(device, spec.label, key)
    return dataclasses.replace(spec, method=with_device(spec.method, device))
