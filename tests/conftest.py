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
