import os
import sys

# make the test-only reference modules (naive.py, naive_mp.py) importable
sys.path.insert(0, os.path.dirname(__file__))

# Property tests: random exploration on developer machines; a fixed, reproducible set of
# examples in CI (CI=true), so that a landing never depends on the draw of the day.
try:
    from hypothesis import settings as _hyp_settings

    _hyp_settings.register_profile("ci", derandomize=True, print_blob=True)
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        _hyp_settings.load_profile("ci")
except ImportError:  # pragma: no cover
    pass

# ``ts.iterate``, ``ts.orbit`` and ``ts.bulk_radius`` run a small call in numpy on a budget of
# CPU time per process (tumblerstudy/api_numpy.py: the same numbers, bit for bit).  The tests
# that call them through the facade test the compiled kernels, so here the budget is 0 (every
# call compiled, as before that path existed); tests/test_api_numpy.py sets it where it tests
# the numpy path, and child processes started by tests get the default.
import tumblerstudy.api_numpy as _api_numpy  # noqa: E402

_api_numpy.BUDGET_S = 0.0
_api_numpy.NATIVE = False

import pytest  # noqa: E402

from tumblerstudy import native as _native  # noqa: E402


def fresh_native(monkeypatch, switch=None):
    """The process's state of :mod:`tumblerstudy.native` as before its first call, with
    ``TUMBLERSTUDY_NATIVE`` set to ``switch`` (``None``: unset); undone after the test."""
    if switch is None:
        monkeypatch.delenv(_native.ENV_SWITCH, raising=False)
    else:
        monkeypatch.setenv(_native.ENV_SWITCH, switch)
    monkeypatch.setattr(_native, "_state", dict(_native.FRESH))


@pytest.fixture(params=["native", "numpy"])
def lanes_backend(request, monkeypatch):
    """Run a test of the uncompiled lanes twice: the map from the shipped object
    (``tumblerstudy.native``, where the machine loads it: ``tests/test_native.py`` fails where
    it should and does not) and the numpy lanes (``TUMBLERSTUDY_NATIVE=0``)."""
    fresh_native(monkeypatch, None if request.param == "native" else "0")
    if request.param == "native" and not _native.available():
        pytest.skip(f"no shipped object loads here: {_native.status()['why']}")
    return request.param
