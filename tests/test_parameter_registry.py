"""One parameter registry: Protocol, study-file validation and archive attributes agree;
the R-bar rule is applied at validation, not discovered in a kernel."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy.model import exact
from tumblerstudy.protocol import PARAMETERS, Protocol
from tumblerstudy.scenes.base import PARAM_ATTRS, PARAMS
from tumblerstudy.study.spec import StudyError, spec_from_text

GRID = """
[study]
name = "r"
[grid]
eps_z = 0.15
eps_x = {ex}
theta_z = "pi"
theta_x = "pi"
rbar = {rbar}
[outputs]
{outputs}
"""


def _spec(ex="0.165", rbar="0.9", outputs="escape_rate = {tracers = 2, periods = 4}"):
    return spec_from_text(GRID.format(ex=ex, rbar=rbar, outputs=outputs), "r.toml")


def test_registry_is_the_source_of_params_and_attrs():
    assert PARAMS == tuple(PARAMETERS) == ("eps_z", "eps_x", "theta_z", "theta_x", "fill", "rbar")
    for name, par in PARAMETERS.items():
        assert PARAM_ATTRS[name] == par.attrs and {"long_name", "units"} <= set(par.attrs)


@pytest.mark.parametrize("name, value", [("eps_z", 0.0), ("eps_x", 1.0), ("theta_z", -0.1),
                                         ("theta_x", -2.0)])
def test_protocol_and_study_file_reject_the_same_values(name, value):
    args = dict(eps_z=0.15, eps_x=0.15, theta_z=1.0, theta_x=1.0)
    args[name] = value
    with pytest.raises(ValueError, match=name):
        Protocol(**args)
    text = GRID.format(ex="0.15", rbar="0.9", outputs="escape_rate = {}")
    line = {"eps_z": "eps_z = 0.15", "eps_x": "eps_x = 0.15", "theta_z": 'theta_z = "pi"',
            "theta_x": 'theta_x = "pi"'}[name]
    lit = repr(value)
    with pytest.raises(StudyError, match=f"grid.{name}.*allowed range"):
        spec_from_text(text.replace(line, f"{name} = {lit}"), "r.toml")


def test_rbar_equal_to_max_eps_is_rejected_at_validation_for_shell_outputs():
    with pytest.raises(StudyError) as exc:
        _spec(rbar="0.165")
    msg = str(exc.value)
    assert "\n" not in msg and "grid.rbar" in msg and "allowed range (max(eps_z, eps_x), 1]" in msg
    assert "escape_rate" in msg
    with pytest.raises(StudyError, match="grid.rbar"):
        _spec(rbar="0.165", outputs="poincare = {tracers = 2, periods = 3}")


def test_rbar_equal_to_max_eps_is_fine_where_no_tracer_is_seeded_on_the_shell():
    _spec(rbar="0.165", outputs="fixed_points = {}")
    _spec(rbar="0.165", outputs='poincare = {seeding = "points", points = [[0.1, -0.5, 0.2]]}')
    with pytest.raises(StudyError, match=r"grid.rbar.*\[max\(eps_z, eps_x\), 1\]"):
        _spec(rbar="0.16", outputs="fixed_points = {}")          # inside the layer: never


def test_protocol_record_is_the_kernel_argument():
    """One record carries every model parameter (named columns, fill included) and is what
    the driver's kernels take; it is validated once, where it is built."""
    from tumblerstudy.model import driver, stepper
    from tumblerstudy.protocol import EPS_X, FILL, MODEL_PARAMS, NPARAM, param_record

    p = Protocol(0.15, 0.165, math.pi, 0.7 * math.pi)
    rec = p.record
    assert rec.shape == (1, NPARAM) and rec.dtype == np.float64 and rec.flags.c_contiguous
    assert MODEL_PARAMS[EPS_X] == "eps_x" and rec[0, EPS_X] == 0.165 and rec[0, FILL] == 0.5
    pts = np.array([[0.2, -0.5, 0.1], [-0.3, -0.3, 0.4]])
    out = np.empty_like(pts)
    st = np.zeros(2, np.int8)
    driver.iterate_records(stepper.ClosedForm(0), rec, np.zeros(2, np.int64), pts, 3, out, st)
    x = pts[0]
    for _ in range(3):
        x = exact.period_map(*x, p.eps_z, p.eps_x, p.theta_z, p.theta_x)
    assert tuple(out[0]) == tuple(x) and not st.any()
    with pytest.raises(ValueError, match=r"^eps_z must be in \(0, 1\), got 1\.5$"):
        param_record([0.1, 1.5], 0.1, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"^fill must be in \(0, 1\), got 1\.0$"):
        Protocol(0.1, 0.1, 1.0, 1.0, fill=1.0)
