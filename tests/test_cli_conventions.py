"""A conventional command line: --version, help on every option, human units, "did you
mean", warnings at the user's line, progress in logs; refusals in one clean line; the
build's version and commit in the archive; study dicts written by tomli-w."""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import textwrap
import tomllib
import warnings

import numpy as np
import pytest

import tumblerstudy as ts
from tumblerstudy import cli
from tumblerstudy.study.errors import clip
from tumblerstudy.study.spec import StudyError, StudyWarning, spec_from_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GRID = {"eps_z": 0.15, "eps_x": 0.2, "theta_z": "pi", "theta_x": "pi/2", "rbar": [0.6, 0.8]}
TOML = """[study]
name = "conv"
[grid]
eps_z = 0.15
eps_x = 0.2
theta_z = "pi"
theta_x = "pi/2"
rbar = [0.6, 0.8]
[outputs]
escape_rate = {tracers = 3, periods = 4}
"""


def _env():
    return dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))


# --------------------------------------------------------------------------- --version, help

def test_version_prints_the_version_and_the_commit(capsys):
    from tumblerstudy.study.archive.provenance import package_commit, package_version

    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0
    out = capsys.readouterr().out.strip()
    commit = package_commit()
    assert out.startswith(f"tumblerstudy {package_version()} (")
    assert (f"commit {commit}" in out) if commit else ("commit unknown" in out)


def _parsers():
    """Every subcommand's argparse parser, captured as it parses ``--help``."""
    seen = {}

    def grab(self, args=None, namespace=None):
        seen[self.prog] = self
        raise SystemExit(0)

    names = ["run", "plan", "info", *cli.EXTERNAL_COMMANDS]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(argparse.ArgumentParser, "parse_args", grab)
        for name in cli.EXTERNAL_COMMANDS:
            with pytest.raises(SystemExit):
                cli.main([name, "--help"])
    top = cli.build_parser()
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    for name in ("run", "plan", "info"):
        seen[f"tumblerstudy {name}"] = sub.choices[name]
    seen["tumblerstudy"] = top
    assert {f"tumblerstudy {n}" for n in names} <= set(seen)
    return seen


def test_every_option_of_every_subcommand_has_help():
    missing = [f"{prog} {a.option_strings or a.dest}" for prog, p in _parsers().items()
               for a in p._actions if not isinstance(a, argparse._SubParsersAction)
               and not (a.help and a.help.strip())]
    assert not missing, missing


def test_demo_help_is_not_raw_rest(capsys):
    with pytest.raises(SystemExit):
        cli.main(["demo", "--help"])
    out = capsys.readouterr().out
    assert "``" not in out and ":func:" not in out and "smoke test" in out.lower()


# --------------------------------------------------------------------------- human units

def test_durations_and_counts_in_human_units():
    from tumblerstudy.study.plan.units import fmt_count, fmt_duration

    assert fmt_duration(4 * 3600) == "4.0 h"
    assert fmt_duration(1.43e4) == "4.0 h"
    assert fmt_duration(12 * 60) == "12 min"
    assert fmt_duration(3.2) == "3.2 s"
    assert fmt_duration(0.0012) == "1.2 ms"
    assert fmt_duration(3 * 86400) == "3.0 d"
    assert fmt_count(14300) == "14,300" and fmt_count(24) == "24"


def test_plan_prints_human_units(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(TOML.replace("tracers = 3, periods = 4", "tracers = 1000, periods = 5000"))
    assert cli.main(["plan", str(f), "--no-pilot"]) == 0
    out = capsys.readouterr().out
    import re

    assert not re.search(r"\d[eE][+-]?\d", out), out          # no 1.43e+04 s
    assert re.search(r"\d,\d{3}(,\d{3})* tracer-periods/point", out), out
    assert re.search(r"estimated kernel time [\d.]+ (us|ms|s|min|h|d) on one core", out), out


# --------------------------------------------------------------------------- did you mean

@pytest.mark.parametrize("old,new,hint", [
    ("[grid]", "[gird]", "did you mean 'grid'?"),
    ("rbar =", "rbr =", "did you mean 'rbar'?"),
    ("escape_rate =", "escape_rates =", "did you mean 'escape_rate'?"),
    ("tracers = 3", "tracer = 3", "did you mean 'tracers'?"),
    ("[outputs]", '[method]\nkind = "rk5"\n[outputs]', "did you mean 'rk4'?"),
])
def test_did_you_mean_for_a_misspelt_name(old, new, hint):
    with pytest.raises(StudyError) as e:
        spec_from_text(TOML.replace(old, new, 1), "s.toml")
    assert hint in str(e.value) and "\n" not in str(e.value)


def test_did_you_mean_for_a_subcommand_and_an_option(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["rn", "x.toml"])
    assert e.value.code == 2
    assert "did you mean 'run'?" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["plan", "--wokers", "2", "x.toml"])
    assert "did you mean '--workers'?" in capsys.readouterr().err


# --------------------------------------------------------------------------- refusals

def test_clip_never_cuts_mid_word():
    text = "alpha beta gamma " * 20
    c = clip(text, 50)
    assert len(c) <= 50 and c.endswith("...") and c[:-3].split()[-1] in ("alpha", "beta", "gamma")
    assert clip("short") == "short"


def test_a_dimension_setting_sweep_is_refused_in_one_clean_line():
    with pytest.raises(StudyError) as e:
        spec_from_text(TOML.replace("tracers = 3", "tracers = [5, 10]"), "s.toml")
    msg = str(e.value)
    assert msg.count("outputs.escape_rate") == 1 and "invalid knob value" not in msg
    assert msg.startswith("s.toml: outputs.escape_rate.tracers: sets the size of dimension 'tracer'")
    assert msg.endswith("(e.g. tracers = 5, then tracers = 10)") and "\n" not in msg


@pytest.mark.timeout(120)
def test_cluster_executor_from_an_unguarded_script_refuses_in_one_line(tmp_path):
    """``executor="cluster"`` without a main guard: spawned workers would re-run the
    script; refused before anything starts or is written."""
    (tmp_path / "analysis.py").write_text(textwrap.dedent(f"""
        import tumblerstudy as ts
        ds = ts.run_study(ts.Study("script", grid={GRID!r},
                                   outputs={{"escape_rate": {{"tracers": 3, "periods": 4}}}}),
                          output="script.nc", executor="cluster")
    """))
    r = subprocess.run([sys.executable, "analysis.py"], cwd=tmp_path, env=_env(), capture_output=True,
                       text=True, timeout=100)
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert "executor: executor=\"cluster\" starts worker processes" in last
    assert 'if __name__ == "__main__":' in last and 'executor="threads"' in last
    assert "another run" not in r.stderr and "Nanny" not in r.stderr
    assert sorted(os.listdir(tmp_path)) == ["analysis.py"]       # nothing left behind


# --------------------------------------------------------------------------- warnings, progress

def test_degrees_warning_points_at_the_study_file_line(tmp_path):
    f = tmp_path / "deg.toml"
    f.write_text(TOML.replace('theta_z = "pi"', "theta_z = 180"))
    from tumblerstudy.study.spec import load_spec

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_spec(str(f))
    ws = [w for w in caught if issubclass(w.category, StudyWarning)]
    assert len(ws) == 1
    assert ws[0].filename == str(f)
    assert ws[0].lineno == TOML.splitlines().index('theta_z = "pi"') + 1


def test_degrees_warning_of_a_python_study_points_at_the_users_line():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ts.Study("deg", grid={**GRID, "theta_x": 90}, outputs={"escape_rate": {}}); line = sys._getframe().f_lineno  # noqa: E702,E501
    ws = [w for w in caught if issubclass(w.category, StudyWarning)]
    assert len(ws) == 1 and ws[0].filename == __file__ and ws[0].lineno == line


def test_progress_on_an_unsized_pty_is_log_lines_and_the_last_line_once():
    import fcntl
    import pty
    import struct
    import termios

    from tumblerstudy.study import progress

    master, slave = pty.openpty()
    try:
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 0, 0, 0, 0))
        with os.fdopen(os.dup(slave), "w") as stream:
            assert progress.Progress(10, stream=stream).mode == "log"
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
        with os.fdopen(os.dup(slave), "w") as stream:
            bar = progress.Progress(10, stream=stream)
            assert bar.mode == "terminal"
            bar.close()
    finally:
        os.close(master)
        os.close(slave)
    log = io.StringIO()
    bar = progress.Progress(4, stream=log)
    bar.every = 0.0
    bar.update(2)
    bar.update(2)
    bar.close()
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and lines[-1].startswith("tumblerstudy: 4/4 points (100%)")
    assert all(x.strip() for x in lines)


# --------------------------------------------------------------------------- provenance

def test_built_commit_from_the_version_file(monkeypatch):
    import types

    fake = types.ModuleType("tumblerstudy._version")
    fake.version, fake.node, fake.dirty = "1.2.3", "g" + "ab" * 20, False
    monkeypatch.setitem(sys.modules, "tumblerstudy._version", fake)
    monkeypatch.setattr(ts, "_version", fake, raising=False)
    assert ts._built_commit() == "ab" * 20
    fake.dirty = True
    assert ts._built_commit() == "ab" * 20 + "+dirty"
    fake.node = None
    assert ts._built_commit() == ""


def test_outside_a_checkout_the_archive_records_the_build_commit(monkeypatch):
    from tumblerstudy.study.archive import provenance

    monkeypatch.setattr(provenance, "_checkout_commit", lambda: None)
    monkeypatch.setattr(provenance, "_distribution", lambda: None)
    monkeypatch.setattr(provenance, "__commit__", "cd" * 20)
    assert provenance.package_commit() == "cd" * 20


def test_the_archive_records_the_installed_version_and_commit(tmp_path):
    from importlib import metadata

    from tumblerstudy.study.archive.provenance import package_commit, package_version

    ds = ts.run_study(ts.Study("prov", grid=GRID, outputs={"bowl_depth": {}}),
                      output=tmp_path / "p.nc", client="inline", quiet=True)
    a = ds.attrs
    assert a["tumblerstudy_version"] == package_version()
    assert a["tumblerstudy_commit"] == package_commit()
    try:
        dist = metadata.version("tumblerstudy")
    except metadata.PackageNotFoundError:
        dist = None
    if dist is not None and ts.__file__.startswith(ROOT):
        assert a["tumblerstudy_version"] == dist
    if os.path.isdir(os.path.join(ROOT, ".git")) or os.path.isfile(os.path.join(ROOT, ".git")):
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True)
        if head.returncode == 0 and ts.__file__.startswith(ROOT):
            assert a["tumblerstudy_commit"] == head.stdout.strip()


# --------------------------------------------------------------------------- tomli-w

def test_dict_study_text_is_tomli_w_and_reads_back():
    import tomli_w

    doc = {"study": {"name": "t", "description": 'quote " and \\ backslash'},
           "grid": {"eps_z": np.float64(0.15), "eps_x": 0.2, "theta_z": "pi", "theta_x": "pi/2",
                    "rbar": np.array([0.6, 0.8])},
           "outputs": {"escape_rate": {"tracers": np.int64(3), "periods": 4}}}
    s = ts.Study("t", grid=doc["grid"], outputs=doc["outputs"], description=doc["study"]["description"])
    back = tomllib.loads(s.toml)
    assert back["grid"]["rbar"] == [0.6, 0.8] and back["outputs"]["escape_rate"]["tracers"] == 3
    assert back["study"]["description"] == doc["study"]["description"]
    plain = {"study": back["study"], "grid": back["grid"], "outputs": back["outputs"]}
    assert s.toml == tomli_w.dumps(plain)


# --------------------------------------------------------------------------- figures

def test_package_figures_display_as_images_in_jupyter():
    from tumblerstudy.figures._common import new_figure

    fig = new_figure((2, 2))
    fig.subplots().plot([0, 1], [0, 1])
    png = fig._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_figure_titles_use_the_papers_numbers_not_its_labels():
    import re

    from tumblerstudy.figures import FIGURES
    from tumblerstudy.figures._common import PAPER_FIGURES, paper_fig

    assert sorted(PAPER_FIGURES.values()) == list(range(1, 16))
    assert paper_fig("p1_curv_exmpl") == "Fig. 5 of the paper"
    for name, (_, _, text) in FIGURES.items():
        assert not re.search(r"(Fig|Eq)\. [a-z_0-9]*[a-z_]", text), (name, text)


def test_escape_rates_figure_accepts_an_escape_rate_only_archive(tmp_path):
    from tumblerstudy.figures import figure

    s = ts.Study("q", grid={"eps_z": 0.15, "eps_x": [0.15, 0.165], "theta_z": "pi", "theta_x": "pi",
                            "rbar": [0.6, 0.9]},
                 outputs={"escape_rate": {"tracers": 3, "periods": 40}})
    path = tmp_path / "q.nc"
    ts.run_study(s, output=path, client="inline", quiet=True)
    fig, data = figure("escape_rates", archive=str(path))
    assert fig.axes[0].get_title().startswith("Escape rate against")
    assert set(data) >= {"eps_x", "rbar", "escape_rate/0.6", "escape_rate/0.9"}
    assert "poincare" in " ".join(t.get_text() for t in fig.texts)


@pytest.mark.timeout(300)
def test_a_wheel_built_from_a_checkout_records_its_version_and_commit(tmp_path):
    """``pip install .`` (non-editable) from a git checkout: the wheel's ``_version.py``
    holds the checkout's commit and the version of its metadata, which is what
    ``tumblerstudy.__commit__`` and the archive's provenance then read."""
    import zipfile

    if subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True).returncode:
        pytest.skip("not a git checkout")
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", ROOT, str(clone)], check=True)
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=clone, capture_output=True,
                          text=True, check=True).stdout.strip()
    # pip's build isolation installs pyproject.toml's build requirements (setuptools-scm)
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                        "-w", str(tmp_path / "dist"), str(clone)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    (whl,) = (tmp_path / "dist").glob("tumblerstudy-*.whl")
    with zipfile.ZipFile(whl) as z:
        ns = {}
        exec(z.read("tumblerstudy/_version.py").decode(), ns)
        meta = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        version = next(line.split(":", 1)[1].strip() for line in z.read(meta).decode().splitlines()
                       if line.startswith("Version:"))
    assert ns["node"] == "g" + head and ns["dirty"] is False
    assert ns["version"] == version and version != "0.1.0"


def test_dist_versions_read_without_importlib_metadata_agree_with_it():
    """provenance reads a distribution's version from its .dist-info directory (no
    importlib.metadata import on a small study's path): the same string as
    importlib.metadata for every dependency the archive records, and None for an absent one."""
    from importlib import metadata

    from tumblerstudy.study.archive import provenance

    for name in ("numba", "xarray", "dask", "distributed", "netCDF4", "numpy", "tumblerstudy"):
        try:
            want = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
        assert provenance._dist_version(name) == want, name
    assert provenance._find_dist("no-such-distribution-here") is None
    assert provenance._dist_version("no-such-distribution-here") == ""


def test_dist_version_follows_importlib_metadata_order(tmp_path, monkeypatch):
    """A distribution found first along sys.path wins, as in importlib.metadata; an .egg-info
    first (a source tree after ``pip install .``) is read through importlib.metadata."""
    from importlib import metadata

    from tumblerstudy.study.archive import provenance

    (tmp_path / "fake_dist_pkg-1.2.3.dist-info").mkdir()
    (tmp_path / "fake_dist_pkg-1.2.3.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: fake-dist-pkg\nVersion: 1.2.3\n\nVersion: 0.0 (body)\n")
    (tmp_path / "tumblerstudy.egg-info").mkdir()
    (tmp_path / "tumblerstudy.egg-info" / "PKG-INFO").write_text(
        "Metadata-Version: 2.1\nName: tumblerstudy\nVersion: 9.9.9\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for name in ("fake-dist-pkg", "fake_dist_pkg", "tumblerstudy"):
        assert provenance._dist_version(name) == metadata.version(name), name
    assert provenance._dist_version("fake-dist-pkg") == "1.2.3"
    assert provenance._dist_version("tumblerstudy") == "9.9.9"
