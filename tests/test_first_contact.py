"""First contact (issue 22): the CLI's help, plan-free commands and ``import tumblerstudy`` load
no numba kernels they do not run.  Structural (what is in ``sys.modules`` in a fresh
interpreter), not a timing test."""

import subprocess
import sys
import textwrap

import pytest

CHECK = textwrap.dedent("""
    import sys
    sys.argv = ["tumblerstudy"] + sys.argv[1:]
    try:
        from tumblerstudy.cli import entry
        entry()
    except SystemExit:
        pass
    bad = [m for m in ("numba", "tumblerstudy.model", "tumblerstudy.model.stepper") if m in sys.modules]
    print("LOADED", bad)
""")


def _loaded(*args, cwd=None):
    r = subprocess.run([sys.executable, "-c", CHECK, *args], capture_output=True, text=True,
                       cwd=cwd, timeout=300)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("LOADED")]
    assert line, r.stdout + r.stderr
    return line[-1]


def test_import_loads_no_numba():
    r = subprocess.run([sys.executable, "-c", "import sys, tumblerstudy; print('numba' in sys.modules)"],
                       capture_output=True, text=True, timeout=300)
    assert r.stdout.strip() == "False", r.stderr


def test_help_loads_no_numba():
    assert _loaded("--help") == "LOADED []"


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    d = tmp_path_factory.mktemp("fc")
    study = d / "tiny.toml"
    study.write_text('[study]\nname = "tiny"\n[grid]\neps_z = 0.15\neps_x = [0.15, 0.16]\n'
                     'theta_z = "pi"\ntheta_x = "pi"\nrbar = 0.8\n'
                     '[outputs]\nescape_rate = {tracers = 4, periods = 20}\n')
    out = d / "tiny.nc"
    subprocess.run([sys.executable, "-m", "tumblerstudy", "run", str(study), "-o", str(out)],
                   check=True, capture_output=True, timeout=900)
    return out


def test_info_loads_no_numba(archive):
    assert _loaded("info", str(archive)) == "LOADED []"
