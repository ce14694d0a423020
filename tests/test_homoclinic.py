"""The homoclinic critical point (output ``homoclinic_critical``) against ``connections``.

At theta_z = pi, theta_x = 19 pi / 20, eps = 0.15 the bulk homoclinic connection exists on
rbar = 0.56 and not on 0.58 (the connections output; docs/manifolds.md): the critical rbar
must lie between, with one change of existence along the scan, and the connections output
itself must say "intact" at the bracket's lower end and "not intact" at its upper end.
"""

import math

import numpy as np
import pytest

from tumblerstudy.scenes.base import get_output
from tumblerstudy.scenes.homoclinic import homoclinic_state

EPS = 0.15
TX = 19 * math.pi / 20


def _bulk_homoclinic_intact(rbar):
    conn = get_output("connections")
    r = conn.run_point({"eps_z": EPS, "eps_x": EPS, "theta_z": math.pi, "theta_x": TX,
                        "rbar": rbar}, conn.validate_knobs({}), {"kind": "exact"})
    st = r["connection_status"]
    return bool(np.any(st[0, 0, 0] == 1) or np.any(st[0, 1, 1] == 1))


def test_critical_point_at_19pi_20_agrees_with_connections():
    out = get_output("homoclinic_critical")
    knobs = out.validate_knobs({"scan": 4, "tol": 5e-3})
    r = out.run_point({"eps_z": EPS, "eps_x": EPS, "theta_z": math.pi, "theta_x": TX}, knobs,
                      {"kind": "exact"})
    lo, hi = float(r["homoclinic_critical_low"]), float(r["homoclinic_critical_high"])
    assert 0.56 <= lo < hi <= 0.58 and hi - lo <= 5e-3
    assert lo < r["homoclinic_critical_rbar"] < hi
    assert r["homoclinic_transitions"] == 1
    assert r["homoclinic_scan_state"][0] == 1 and np.all(r["homoclinic_scan_state"][1:] != 1)
    assert _bulk_homoclinic_intact(0.56) and not _bulk_homoclinic_intact(0.58)
    assert _bulk_homoclinic_intact(lo) and not _bulk_homoclinic_intact(hi)


def test_state_and_errors():
    st = np.full((2, 2, 2, 2, 2), -1)
    assert homoclinic_state(st) == -1
    st[0, 0, 1, 0, 0] = 1          # heteroclinic forward -> rear: not homoclinic
    st[1, 0, 0, 0, 0] = 1          # layer: not bulk
    assert homoclinic_state(st) == -1
    st[0, 1, 1, 1, 0] = 0
    assert homoclinic_state(st) == 0
    st[0, 0, 0, 0, 1] = 1
    assert homoclinic_state(st) == 1
    out = get_output("homoclinic_critical")
    with pytest.raises(ValueError, match="symmetric"):
        out.run_point({"eps_z": 0.15, "eps_x": 0.1, "theta_z": math.pi, "theta_x": TX},
                      out.validate_knobs({}), {"kind": "exact"})
    with pytest.raises(Exception, match=r"\[1e-05, 0.1\]"):
        out.validate_knobs({"tol": 1.0})
