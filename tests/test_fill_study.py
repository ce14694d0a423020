"""``fill`` through the tool: the registry, ts.Protocol, the study file; every registered
output either runs at fill = 0.4 or refuses it in one line naming fill."""

from __future__ import annotations

import pytest

from tumblerstudy.protocol import PARAMETERS, YS, Protocol
from tumblerstudy.scenes.base import available_outputs, get_output
from tumblerstudy.study.spec import StudyError, spec_from_text

GRID = """
[study]
name = "f"
[grid]
eps_z = 0.15
eps_x = 0.15
theta_z = "pi"
theta_x = "pi"
rbar = 0.9
{fill}
[outputs]
{output} = {{}}
"""


def test_fill_parameter():
    par = PARAMETERS["fill"]
    assert par.allowed() == "(0, 1)" and par.attrs["units"] == "1"
    assert Protocol(0.1, 0.1, 1.0, 1.0).fill == 0.5
    assert Protocol(0.1, 0.1, 1.0, 1.0, fill=0.3).record[0, YS] < 0.0
    assert Protocol(0.1, 0.1, 1.0, 1.0).record[0, YS] == 0.0
    for bad in (0.0, 1.0, -0.2, float("nan")):
        with pytest.raises(ValueError, match=r"fill must be in \(0, 1\)"):
            Protocol(0.1, 0.1, 1.0, 1.0, fill=bad)


def test_study_file_checks_fill():
    with pytest.raises(StudyError, match="grid.fill.*allowed range"):
        spec_from_text(GRID.format(fill="fill = 1.5", output="escape_rate"), "f.toml")


@pytest.mark.parametrize("output", available_outputs())
def test_every_output_runs_or_refuses_fill(output):
    text = GRID.format(fill="fill = 0.4", output=output)
    out = get_output(output)
    refuses = out.fill_refusal is not None and out.fill_refusal(out.validate_knobs({}))
    if out.any_fill and not refuses:
        spec_from_text(text, "f.toml")
        return
    with pytest.raises(StudyError) as exc:
        spec_from_text(text, "f.toml")
    msg = str(exc.value)
    assert "\n" not in msg.strip() and "fill" in msg and output in msg


@pytest.mark.parametrize("output", available_outputs())
def test_half_full_fill_is_accepted(output):
    try:
        spec_from_text(GRID.format(fill="fill = 0.5", output=output), "f.toml")
    except StudyError as exc:          # another key of this minimal study, not fill
        assert "fill" not in str(exc)
