"""Study files: parsing, safe expressions, and bad input (exit 2, one line, archive untouched)."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from tumblerstudy import cli
from tumblerstudy.study.spec import StudyError, parse_expr, spec_from_text

GOOD = """
[study]
name = "t"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.165]
theta_z = "pi"
theta_x = "5*pi/12"
rbar = {start = 0.5, stop = 0.9, num = 3}
[outputs]
escape_rate = {tracers = 3, periods = 10}
"""


def test_expressions():
    assert parse_expr("pi") == math.pi
    assert parse_expr("5*pi/12") == 5 * math.pi / 12
    assert parse_expr("12*pi/11") == 12 * math.pi / 11
    assert parse_expr("-(1 + 2) * 2**3") == -24.0
    assert parse_expr(" 1e-3 ") == 1e-3
    for bad in ["__import__('os')", "pi pi", "sin(pi)", "x", "1/0", "", "[1]", "2**10000", "pi.real"]:
        with pytest.raises(ValueError):
            parse_expr(bad)


def test_good_spec_grid():
    s = spec_from_text(GOOD, "g.toml")
    assert s.params == ("eps_z", "eps_x", "theta_z", "theta_x", "rbar")
    assert s.n_points == 6 and s.shape() == (1, 2, 1, 1, 3)
    np.testing.assert_array_equal(s.axes["rbar"], [0.5, 0.7, 0.9])
    assert s.axes["theta_x"][0] == 5 * math.pi / 12
    assert s.outputs["escape_rate"] == {"tracers": 3, "periods": 10, "seeding": "transect",
                                        "tolerance": 1e-6, "estimator": "window", "window": 10,
                                        "band": 0.01, "dispersion_periods": 50}
    assert s.method == {"kind": "exact"}
    # product in C order over the canonical parameter order
    assert list(s.points["eps_x"]) == [0.15] * 3 + [0.165] * 3
    assert list(s.points["rbar"]) == [0.5, 0.7, 0.9] * 2


def test_cases_with_shared_values():
    s = spec_from_text("""
[grid]
theta_z = "pi"
theta_x = "pi"
rbar = 0.9
[[cases]]
eps_z = 0.15
eps_x = 0.1515
[[cases]]
eps_z = 0.2
eps_x = "0.2*1.01"
[outputs]
escape_rate = {}
""", "c.toml")
    assert not s.is_product and s.n_points == 2
    np.testing.assert_array_equal(s.points["eps_x"], [0.1515, 0.2 * 1.01])
    np.testing.assert_array_equal(s.points["rbar"], [0.9, 0.9])


BASE = GOOD.replace("[outputs]\nescape_rate = {tracers = 3, periods = 10}\n", "")
OUT = "[outputs]\nescape_rate = {tracers = 3, periods = 10}\n"


def _grid(**over):
    g = {"eps_z": "0.15", "eps_x": "[0.15, 0.165]", "theta_z": '"pi"', "theta_x": '"pi"',
         "rbar": "[0.5, 0.9]"}
    g.update(over)
    return "[grid]\n" + "".join(f"{k} = {v}\n" for k, v in g.items() if v is not None) + OUT


# (study text, key that the one-line message must name, a fragment it must contain)
BAD = [
    ("[grid\neps_z = 0.1\n", "line 1", "TOML syntax error"),
    (_grid() + "[plot]\nx = 1\n", "plot", "unknown section"),
    (_grid(eps_y="0.1"), "grid.eps_y", "unknown key"),
    (_grid().replace("escape_rate", "escape_rat"), "outputs.escape_rat", "unknown output"),
    (_grid(eps_z="0.0"), "grid.eps_z", "(0, 1)"),
    (_grid(eps_z="-0.1"), "grid.eps_z", "(0, 1)"),
    (_grid(eps_x="[0.15, 1.0]"), "grid.eps_x", "(0, 1)"),
    (_grid(theta_z="-0.5"), "grid.theta_z", "[0, 1e+06]"),
    (_grid(theta_x='"-pi"'), "grid.theta_x", "[0, 1e+06]"),
    (_grid(rbar="0.1"), "grid.rbar", "[max(eps_z, eps_x), 1]"),
    (_grid(rbar="1.2"), "grid.rbar", "[max(eps_z, eps_x), 1]"),
    (_grid(eps_x="[]"), "grid.eps_x", "empty list"),
    (_grid(rbar="{start = 0.5, stop = 0.9, num = 0}"), "grid.rbar", "num = 0"),
    (_grid(theta_z='"half a turn"'), "grid.theta_z", "not an expression"),
    (_grid(theta_z='"5*pi/"'), "grid.theta_z", "'5*pi/'"),
    (_grid(theta_z='"5*e/12"'), "grid.theta_z", "only pi"),
    (_grid(eps_x="[0.15, 0.15]"), "grid.eps_x", "duplicate value 0.15"),
    (_grid(rbar="{start = 0.5, stop = 0.9, num = 60}") + "[run]\nmax_points = 100\n", "grid",
     "120 grid points exceed the maximum of 100"),
    (_grid(rbar="{start = 0.5, stop = 0.9, num = 1000000000000}"), "grid.rbar",
     "num = 1000000000000 exceeds the maximum of 100000"),
    (_grid().replace("tracers = 3", "tracers = 0"), "outputs.escape_rate.tracers", "[1, 100000]"),
    (_grid().replace("tracers = 3", "tracer = 3"), "outputs.escape_rate.tracer", "unknown knob"),
    (_grid().replace("periods = 10", 'seeding = "random"'), "outputs.escape_rate.seeding",
     "'transect', 'uniform'"),
    (_grid() + '[method]\nkind = "euler"\n', "method.kind", "unknown method 'euler'"),
    (_grid() + '[method]\nkind = "exact"\ndt = 0.1\n', "method.dt", "unknown setting"),
    (_grid(rbar=None), "grid.rbar", "depends on it"),
    (_grid(eps_x="true"), "grid.eps_x", "got True"),
    (_grid(rbar="{start = 0.5, stop = 0.9}"), "grid.rbar", "missing 'num'"),
    (_grid().replace(OUT, "[outputs]\n"), "outputs", "no outputs requested"),
    (_grid() + "poincare = {tracers = 5, periods = 10}\n", "outputs.poincare",
     "dimension 'tracer' has size 5 here but 3 in outputs.escape_rate"),
]


@pytest.fixture()
def archive(tmp_path):
    """An existing archive whose bytes must survive every failed run."""
    p = tmp_path / "existing.nc"
    p.write_bytes(b"\x89HDF\r\n\x1a\n" + os.urandom(2048))
    return p


@pytest.mark.parametrize("text,key,fragment", BAD, ids=[b[1] + ":" + b[2][:18] for b in BAD])
def test_bad_input_exit_2_one_line(text, key, fragment, tmp_path, archive, capsys):
    study = tmp_path / "bad.toml"
    study.write_text(text)
    before = archive.read_bytes()
    rc = cli.main(["run", str(study), "-o", str(archive), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"{study}: {key}: "), lines[0]
    assert fragment in lines[0], lines[0]
    assert archive.read_bytes() == before
    assert not (tmp_path / "existing.nc.parts").exists() or not any(
        p.suffix == ".npz" for p in (tmp_path / "existing.nc.parts").iterdir())


def test_plan_rejects_bad_input_too(tmp_path, capsys):
    study = tmp_path / "bad.toml"
    study.write_text(_grid(eps_z="1.5"))
    assert cli.main(["plan", str(study)]) == 2
    assert capsys.readouterr().err.strip().startswith(f"{study}: grid.eps_z: ")


def test_unwritable_output_path(tmp_path, capsys):
    study = tmp_path / "ok.toml"
    study.write_text(_grid())
    out = tmp_path / "no" / "such" / "dir" / "a.nc"
    assert cli.main(["run", str(study), "-o", str(out), "--quiet"]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith(f"{study}: output: cannot write") and "\n" not in line
    afile = tmp_path / "plain-file"
    afile.write_text("x")
    assert cli.main(["run", str(study), "-o", str(afile / "a.nc"), "--quiet"]) == 2
    assert capsys.readouterr().err.strip().startswith(f"{study}: output: cannot write")
    assert cli.main(["run", str(study), "-o", str(tmp_path), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == f"{study}: output: {tmp_path} is a directory"
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):  # running as root: permissions do not bind
            pytest.skip("directory permissions are not enforced for this user")
        assert cli.main(["run", str(study), "-o", str(ro / "a.nc"), "--quiet"]) == 2
        assert "output: cannot write" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)


@pytest.mark.timeout(60)
def test_unreachable_scheduler(tmp_path, archive, capsys):
    study = tmp_path / "ok.toml"
    study.write_text(_grid())
    before = archive.read_bytes()
    rc = cli.main(["run", str(study), "-o", str(archive), "--quiet", "--overwrite",
                   "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"])
    line = capsys.readouterr().err.strip()
    assert rc == 2
    assert line.startswith(f"{study}: --scheduler: cannot connect to 'tcp://127.0.0.1:9'"), line
    assert "\n" not in line
    assert archive.read_bytes() == before


@pytest.mark.timeout(60)
def test_exit_status_2_from_a_real_process(tmp_path, archive):
    study = tmp_path / "bad.toml"
    study.write_text(_grid(theta_z="-1"))
    before = archive.read_bytes()
    r = subprocess.run([sys.executable, "-m", "tumblerstudy.cli", "run", str(study), "-o", str(archive)],
                       capture_output=True, text=True, timeout=50)
    assert r.returncode == 2
    assert r.stderr.strip() == f"{study}: grid.theta_z: -1.0 is out of range (allowed range [0, 1e+06] radians)"
    assert archive.read_bytes() == before


def test_study_error_is_one_line():
    with pytest.raises(StudyError) as ei:
        spec_from_text(_grid(eps_z='"0.1 +"'), "f.toml")
    assert "\n" not in str(ei.value) and str(ei.value).startswith("f.toml: grid.eps_z: ")


def test_two_knob_sweeps_in_one_output():
    """Two swept knobs of one output: each value is checked with the other knobs at one value
    (a list-valued neighbour used to fail the check, reported under the wrong key)."""
    text = ('[study]\nname = "s"\n[grid]\neps_z = 0.15\neps_x = [0.15, 0.165]\ntheta_z = "pi"\n'
            'theta_x = "pi"\nrbar = 0.9\n[outputs]\n'
            'escape_rate = {tracers = 4, periods = [100, 200], window = [5, 10]}\n')
    spec = spec_from_text(text, "s.toml")
    assert spec.sweeps.knobs["escape_rate"] == {"periods": [100, 200], "window": [5, 10]}
    with pytest.raises(StudyError) as e:
        spec_from_text(text.replace("window = [5, 10]", "window = [5, 0]"), "s.toml")
    assert str(e.value).startswith("s.toml: outputs.escape_rate.window[1]: got 0"), str(e.value)
