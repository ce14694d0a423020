"""``[method]``: the method kind and its settings, validated against the method registry
(:mod:`tumblerstudy.model.integrators`); a setting given as a list is a sweep."""

from __future__ import annotations

from ..errors import StudyError, short
from .values import sweep_values


def method_kinds() -> list:
    """``[method] kind`` values: the method registry's (:data:`~tumblerstudy.model.integrators.METHODS`)."""
    from ...model import integrators     # on use: reading a study file loads no kernels

    return list(integrators.available_methods())


def _method(method, label):
    kind = method.pop("kind", "exact")
    kinds = method_kinds()
    if not isinstance(kind, str) or kind not in kinds:
        raise StudyError(label, "method.kind", f"unknown method {kind!r} (allowed: {', '.join(kinds)})")
    out = {"kind": kind}
    from ...model import integrators

    defaults = integrators.method_settings(kind)

    def check(k, v):
        return integrators.get_method(kind, **{k: v}).settings[k]

    for k, v in method.items():
        if k not in defaults:
            allowed = ", ".join(["kind", *defaults])
            raise StudyError(label, f"method.{k}", f"unknown setting for kind {kind!r} (allowed: {allowed})")
        d = defaults[k]
        if isinstance(v, bool) and not isinstance(d, bool):
            raise StudyError(label, f"method.{k}", f"got {v!r}; expected "
                             f"{'a number' if isinstance(d, (int, float)) else 'a ' + type(d).__name__}")
        if isinstance(d, (int, float)) and not isinstance(d, bool) and isinstance(v, (list, dict)):
            raise StudyError(label, f"method.{k}", f"got {short(v)}; expected a number")
        try:
            out[k] = check(k, v)
        except (ValueError, TypeError, OverflowError) as exc:
            raise StudyError(label, f"method.{k}", " ".join(str(exc).split())[:200]) from None
    for k, d in defaults.items():
        out.setdefault(k, d)
    return out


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
        out[k] = sweep_values(vals, f"method.{k}", label, check)
        settings[k] = out[k][0]
    return settings, out


